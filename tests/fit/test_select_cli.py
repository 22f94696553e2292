"""`gonio select` through the real typer app: a choice, its table, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fitdata import known_table, published
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.material import load_material
from gonio.samples import read_table

runner = CliRunner()


@pytest.fixture(scope="module")
def table(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("sel") / "t.csv"
    return known_table("abc", published("abc", "red-plastic"), points=40).write(path)


def test_select_writes_the_winner_and_prints_the_held_out_table(table: Path, tmp_path: Path):
    out = tmp_path / "best.json"
    res = runner.invoke(app, ["select", str(table), "-m", "lafortune,abc", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "without -40°" in res.output and "* abc" in res.output
    assert "ΔE00 between the predictions of abc, lafortune (Eq. SEL.2): 45as-15" in res.output
    # the rig's captures reach theta_d <= 21 deg: 45as-15 (52.5) is named beyond the data,
    # whatever the spread says, as the fit's coverage calls it
    from gonio.color.tables import geometry_coverage

    reach = geometry_coverage(read_table(table))
    assert reach[0] == "extrapolated" and "beyond the data's reach: 45as-15" in res.output
    assert load_material(out).provenance["selection"]["spread"]["reach"] == reach
    mat = load_material(out)
    assert mat.model.name == "abc"
    sel = mat.provenance["selection"]
    assert sel["best"] == "abc" and [s["model"] for s in sel["scores"]] == ["abc", "lafortune"]
    # the red plastic is ABC's own data: its held-out error is far below Lafortune's
    assert sel["scores"][0]["worst"] < 0.5 * sel["scores"][1]["worst"]


def test_select_json_holds_the_scores_and_the_material(table: Path) -> None:
    res = runner.invoke(
        app, ["select", str(table), "-m", "abc,ggx", "--json", "--geometries", "astm-e2539"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["best"] in ("abc", "ggx") and doc["output"] is None
    assert doc["material"]["model"] == doc["best"]
    keys = [c["theta_l"] for c in doc["scores"][0]["captures"]]
    assert keys == read_table(table).theta_l_values()
    spread = doc["spread"]  # Eq. SEL.2 at the eleven E2539 geometries, both models
    assert spread["models"] == [s["model"] for s in doc["scores"]]
    assert (
        len(spread["dE00"]) == len(spread["geometries"]) == 11 and "15as-45" in spread["geometries"]
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-m", "abc,nope"], "unknown model 'nope'"),
        (["-m", "abc,abc"], "named twice"),
        (["-m", "abc", "-o", "best.csv"], "written as .json"),
        (["-m", "abc,ggx", "--geometries", "bogus"], "unknown geometry 'bogus'"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_file(table: Path, tmp_path: Path, args, message):
    args = [a if a != "best.csv" else str(tmp_path / "best.csv") for a in args]
    out = tmp_path / "best.json"
    res = runner.invoke(
        app, ["select", str(table), *args, *(["-o", str(out)] if "-o" not in args else [])]
    )
    assert res.exit_code == 2 and message in res.output
    assert not out.exists() and not (tmp_path / "best.csv").exists()


def test_a_table_of_two_captures_is_refused(table: Path, tmp_path: Path) -> None:
    t = read_table(table)
    two = t.select(np.isin(np.round(t.theta_l), [0.0, -40.0]))
    path = two.write(tmp_path / "two.csv")
    res = runner.invoke(app, ["select", str(path), "-m", "abc", "-o", str(tmp_path / "b.json")])
    assert res.exit_code == 2 and "at least 3 captures" in res.output
    assert not (tmp_path / "b.json").exists()


def test_the_report_shows_the_selection(table: Path, tmp_path: Path) -> None:
    """`gonio report` of the chosen material: the held-out table, its models in the ranked
    order, the winner marked, one column per capture."""
    out = tmp_path / "best.json"
    assert (
        runner.invoke(app, ["select", str(table), "-m", "lafortune,abc", "-o", str(out)]).exit_code
        == 0
    )
    res = runner.invoke(app, ["report", str(out), str(table), "-o", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    page = (tmp_path / "r" / "index.html").read_text(encoding="utf-8")
    block = page[page.index("Model selection") :]
    assert block.index("abc (chosen)") < block.index("lafortune")
    assert block.count("<th>without ") == len(read_table(table).theta_l_values())
    assert "ΔE00 between the predictions of abc, lafortune (Eq. SEL.2" in block
    assert "Beyond the data's reach: 45as-15" in block
