"""`gonio --version`, `models`, `sample`, `eval` through the real typer app."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio import __version__
from gonio.cli.main import app
from gonio.data import published_fit
from gonio.material import Material
from gonio.models import get_model
from gonio.samples import read_table

runner = CliRunner()
BMP = published_fit("abc", "blue-metallic-paint")


@pytest.fixture
def material(tmp_path: Path) -> Path:
    return Material(get_model("abc"), BMP, name="bmp").save(tmp_path / "bmp.json")


def test_version_and_help() -> None:
    assert runner.invoke(app, ["--version"]).output.strip() == f"gonio {__version__}"
    assert runner.invoke(app, ["--help"]).exit_code == 0


def test_python_dash_m_gonio() -> None:
    """``python -m gonio`` said 'No module named gonio.__main__'."""
    import subprocess
    import sys

    res = subprocess.run(
        [sys.executable, "-m", "gonio", "--version"], capture_output=True, text=True, check=False
    )
    assert res.returncode == 0 and res.stdout.strip() == f"gonio {__version__}", res.stderr


def test_info_reports_the_engines() -> None:
    res = runner.invoke(app, ["info", "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.output)
    assert info["gonio"] == __version__ and isinstance(info["llvm_fast_path"], bool)


def test_models_json() -> None:
    res = runner.invoke(app, ["models", "--json"])
    assert res.exit_code == 0
    names = {m["name"] for m in json.loads(res.output)}
    assert {"abc", "lafortune", "cook_torrance", "cook_torrance_cf", "ward", "ggx"} <= names


def test_sample_then_eval_is_zero_error(tmp_path: Path, material: Path) -> None:
    out = tmp_path / "t.csv"
    res = runner.invoke(app, ["sample", str(material), "-o", str(out), "--step", "1"])
    assert res.exit_code == 0, res.output
    table = read_table(out)
    assert set(table.theta_l_values()) == {0.0, 20.0, 30.0, 40.0}
    res = runner.invoke(app, ["eval", str(material), str(out), "--json"])
    assert res.exit_code == 0, res.output
    scores = json.loads(res.output)
    assert scores["M1"] == 0 and scores["M2"] == 0 and scores["Err"] == 0


def test_eval_predict_keeps_other_columns(tmp_path: Path, material: Path) -> None:
    out = tmp_path / "t.csv"
    runner.invoke(app, ["sample", "nbrdf:blue-metallic-paint", "-o", str(out), "--step", "2"])
    pred = tmp_path / "p.csv"
    res = runner.invoke(app, ["eval", str(material), str(out), "--predict", str(pred), "--json"])
    assert res.exit_code == 0, res.output
    a, b = read_table(out), read_table(pred)
    np.testing.assert_array_equal(a.wi, b.wi)
    np.testing.assert_array_equal(a.extra["retro"], b.extra["retro"])
    expected = get_model("abc").evaluate(a.wi, a.wo, BMP)
    np.testing.assert_allclose(b.rgb, expected, rtol=1e-12)
    scores = json.loads(res.output)
    # the published ABC fit and the neural fit of the same MERL material differ by a fit error
    assert 0 < scores["Err"] < 0.1


def test_capture_geometry_and_noise_are_reproducible(tmp_path: Path, material: Path) -> None:
    args = [
        "sample",
        str(material),
        "--capture",
        "--points",
        "300",
        "--noise",
        "0.02",
        "--seed",
        "4",
    ]
    runner.invoke(app, [*args, "-o", str(tmp_path / "a.csv")])
    runner.invoke(app, [*args, "-o", str(tmp_path / "b.csv")])
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert read_table(tmp_path / "a.csv").theta_l_values() == [-40.0, -30.0, -20.0, 0.0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--theta-l", "0,-10"], "--theta-l: applies only to --capture, not to the in-plane"),
        (["--points", "5"], "--points: applies only to --capture"),
        (["--in-plane", "--theta-l", "0", "--points", "5"], "--theta-l, --points: apply only"),
        (["--capture", "--theta-i", "0,10"], "--theta-i: applies only to the in-plane sweeps, "
         "not to --capture"),
        (["--capture", "--no-retro"], "--retro/--no-retro: applies only to the in-plane"),
        (["--capture", "--step", "2"], "--step: applies only to the in-plane sweeps"),
        (["--seed", "3"], "--seed is the seed of the noise: it needs --noise"),
    ],
)  # fmt: skip
def test_sample_options_of_the_other_geometry_are_errors(
    tmp_path: Path, material: Path, args: list[str], message: str
) -> None:
    """They were ignored (exit 0, a table the option did not shape)."""
    out = tmp_path / "x.csv"
    res = runner.invoke(app, ["sample", str(material), "-o", str(out), *args])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["sample", "missing.json", "-o", "{out}"], "no such material file"),
        (["sample", "nbrdf:no-such-thing", "-o", "{out}"], "no-such-thing"),
        (["sample", "{mat}", "-o", "{out}", "--theta-i", "0,x"], "not a comma-separated"),
        (["sample", "{mat}", "-o", "{out}", "--theta-i", "95"], "outside"),
        (["sample", "{mat}", "-o", "{tmp}/no/such/dir/t.csv"], "does not exist"),
        (["eval", "{mat}", "{tmp}/none.csv"], "no such file"),
    ],
)
def test_bad_input_exits_2_without_output(
    tmp_path: Path, material: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "out.csv"
    argv = [a.format(out=out, mat=material, tmp=tmp_path) for a in args]
    res = runner.invoke(app, argv)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert not out.exists()
