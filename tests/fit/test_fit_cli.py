"""`gonio fit` through the real typer app: a fit, and bad input -> one line, exit 2, no file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fitdata import known_table, published
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color.geometry import parse_geometries
from gonio.material import load_material
from gonio.samples import SampleTable

runner = CliRunner()


@pytest.fixture
def table(tmp_path: Path) -> Path:
    return known_table("abc", published("abc", "red-plastic"), points=20).write(tmp_path / "t.csv")


def test_fit_writes_a_material(table: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.json"
    res = runner.invoke(
        app,
        [
            "fit",
            str(table),
            "--model",
            "abc",
            "--metric",
            "m1",
            "--optimizer",
            "ga",
            "--seed",
            "3",
            "--max-generations",
            "30",
            "--bounds",
            "merl,C=0.5:2.5",
            "--theta-l",
            "0,-40",
            "-o",
            str(out),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    mat = load_material(out)
    assert mat.model.name == "abc"
    prov = mat.provenance
    assert prov["metric"] == "m1" and prov["optimizer"] == "ga" and prov["seed"] == 3
    assert prov["subset_theta_l"] == [0.0, -40.0] and prov["cost"] == summary["fun"]
    assert 0.5 <= mat.params["C"] <= 2.5
    assert prov["bounds_set"] == "merl+overrides" and max(mat.params["kd"]) <= 0.410883
    assert prov["bounds"]["C"] == [0.5, 2.5] and prov["bounds"]["kd_r"] == [0.0, 0.410883]
    assert np.allclose(mat.vector, summary["x"])
    assert str(table) in prov["data"]
    # where the fitted captures (0 and -40 only) reach, in the JSON and the material
    assert summary["coverage"] == prov["coverage"]
    names = [g.name for g in parse_geometries("astm-e2194")]
    assert list(prov["coverage"]["astm-e2194"]) == names
    assert "45as-15" in prov["coverage"]["extrapolated_geometries"]


def test_fit_says_where_a_colour_table_is_extrapolated(tmp_path: Path) -> None:
    from gonio.material import Material, sample_material
    from gonio.models import get_model

    truth = Material(
        get_model("ggx"), {"kd": [0.2, 0.3, 0.4], "ks": [1, 1, 1], "alpha": 0.2, "eta": 1.5}
    )
    path = sample_material(truth, geometry="in-plane", noise=0.0, seed=0).write(tmp_path / "t.csv")
    res = runner.invoke(
        app, ["fit", str(path), "--model", "ggx_table2", "-o", str(tmp_path / "m.json")]
    )
    assert res.exit_code == 0, res.output
    cov = load_material(tmp_path / "m.json").provenance["coverage"]
    k, n = cov["table_cells_with_data"], cov["table_cells"]
    assert 0 < k < n
    assert f"colour table: {k} of {n} cells have data" in res.stdout
    assert "extrapolated): 45as-15" in res.stdout


def _bad_tables(tmp_path: Path, good: Path) -> dict[str, Path]:
    header = good.read_text().splitlines()[0]
    empty = tmp_path / "empty.csv"
    empty.write_text(header + "\n")
    t = known_table("abc", published("abc", "red-plastic"), points=10)
    masked = SampleTable.from_vectors(
        t.wi, t.wo, t.rgb, theta_l=t.theta_l, valid=np.zeros(len(t), bool)
    ).write(tmp_path / "mask.csv")
    nan = tmp_path / "nan.csv"
    lines = good.read_text().splitlines()
    cells = lines[3].split(",")
    cells[header.split(",").index("G")] = "nan"
    nan.write_text("\n".join([*lines[:3], ",".join(cells), *lines[4:]]) + "\n")
    return {"empty": empty, "masked": masked, "nan": nan}


@pytest.mark.parametrize(
    ("case", "extra", "match"),
    [
        ("empty", [], "no rows"),
        ("masked", [], "masked"),
        ("nan", [], "row 3, column G"),
        ("good", ["--bounds", "B=1e6:10"], "lower bound"),
        ("good", ["--optimizer", "simplex"], "unknown optimizer"),
        ("good", ["--metric", "m9"], "unknown metric"),
        ("good", ["--model", "phong"], "unknown model"),
        ("good", ["--theta-l", "-75"], "no samples at theta_l -75; the table has theta_l -40"),
        ("good", ["--theta-l", "0,40"], "no samples at theta_l 40; the table has theta_l -40"),
        ("good", ["--bounds", "merl"], "no published MERL fits of model 'ward'"),
    ],
)
def test_bad_input(case: str, extra: list[str], match: str, table: Path, tmp_path: Path) -> None:
    path = table if case == "good" else _bad_tables(tmp_path, table)[case]
    out = tmp_path / "out.json"
    res = runner.invoke(
        app,
        ["fit", str(path), "-o", str(out), "--quiet", "--max-generations", "5", *extra]
        + (["--model", "ward"] if "MERL" in match else []),
    )
    assert res.exit_code == 2, res.output
    assert match in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()
