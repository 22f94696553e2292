"""What a new user meets first (issue 15): help text, `gonio models`, `gonio fit` without -o,
no progress bar before a validation error, no wrapping of piped output."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.data import published_fit, shipped_nbrdf_names
from gonio.material import Material, load_material
from gonio.models import get_model
from gonio.samples import PAPER_THETA_L, SampleTable, capture_geometry

runner = CliRunner()
FAST = ["--population", "8", "--max-generations", "3", "--stall-generations", "3"]


@pytest.fixture
def table(tmp_path: Path) -> Path:
    mat = Material(get_model("abc"), published_fit("abc", "red-plastic"), name="red")
    wi, wo, tl = capture_geometry(PAPER_THETA_L, points=20)
    return SampleTable.from_vectors(wi, wo, mat.evaluate(wi, wo), theta_l=tl).write(
        tmp_path / "t.csv"
    )


@pytest.mark.parametrize("command", ["study", "fit", "models", "render", "measure", "plot"])
def test_help_shows_no_bool_type_on_flags(command: str) -> None:
    res = runner.invoke(app, [command, "--help"])
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output
    assert "--help" in res.output


def test_help_shows_no_docstring_markup() -> None:
    """Every command's help is plain text: no reStructuredText ``literals`` from docstrings."""
    import typer.main

    names = sorted(typer.main.get_command(app).commands)  # type: ignore[attr-defined]
    assert len(names) > 15 and "fit" in names
    for name in names:
        res = runner.invoke(app, [name, "--help"])
        assert res.exit_code == 0, (name, res.output)
        assert "``" not in res.output, (name, res.output)


def test_study_has_one_way_to_ask_for_the_builtin_study() -> None:
    res = runner.invoke(app, ["study", "--help"])
    assert "--builtin" not in res.output and "'builtin'" in res.output
    res = runner.invoke(app, ["study", "--builtin", "-o", "x"])
    assert res.exit_code == 2  # no such option


def test_models_lists_the_shipped_neural_materials() -> None:
    res = runner.invoke(app, ["models", "--json"])
    assert res.exit_code == 0, res.output
    entries = json.loads(res.output)
    neural = [e for e in entries if e["kind"] == "neural"]
    assert [e["name"] for e in neural] == [f"nbrdf:{n}" for n in shipped_nbrdf_names()]
    assert len(neural) >= 7 and all(e["database"] in ("MERL", "RGL") for e in neural)
    for e in neural:  # every listed name is a material every command accepts
        assert load_material(e["name"]).name == e["name"]
    text = runner.invoke(app, ["models"]).output
    for e in neural:
        assert e["name"] in text


def test_fit_without_output_prints_the_material(table: Path) -> None:
    res = runner.invoke(app, ["fit", str(table), "--seed", "2", *FAST])
    assert res.exit_code == 0, res.output
    mat = Material.from_dict(json.loads(res.stdout), "stdout")
    assert mat.model.name == "abc" and "stdout (no -o given)" in res.stderr
    res = runner.invoke(app, ["fit", str(table), "--seed", "2", "--json", *FAST])
    summary = json.loads(res.stdout)
    again = Material.from_dict(summary["material"], "summary")
    wi, wo = np.array([[0.0, 0.0, 1.0]]), np.array([[0.3, 0.0, 0.954]])
    assert np.array_equal(again.evaluate(wi, wo), mat.evaluate(wi, wo))  # same seed, same fit


def test_no_progress_bar_before_a_validation_error(table: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["fit", str(table), "-o", str(tmp_path / "m.json"), "-m", "nope"])
    assert res.exit_code == 2
    assert res.output.strip().splitlines() == [res.output.strip()]  # the error line only
    assert res.output.startswith("gonio: error:")


def test_piped_output_is_not_wrapped(table: Path, tmp_path: Path) -> None:
    deep = tmp_path / ("a-rather-long-folder-name-" * 4) / ("and-another-one-" * 3) / "m.json"
    deep.parent.mkdir(parents=True)
    res = runner.invoke(app, ["fit", str(table), "-o", str(deep), *FAST])
    assert res.exit_code == 0, res.output
    assert len(str(deep)) > 120
    assert any(line.endswith(f"-> {deep}") for line in res.stdout.splitlines()), res.stdout


def test_calibrate_warnings_have_the_gonio_prefix_on_stderr(capsys) -> None:
    """`gonio calibrate` printed `warning: ...` on stdout; every other warning is
    `gonio: warning: ...` on stderr."""
    from types import SimpleNamespace

    from gonio.cli.measure import _print_calibration

    report = {"rms_before": [0.1], "rms_after": [0.05], "warnings": ["misfit [x] above noise"]}
    _print_calibration(SimpleNamespace(estimates=[], report=report))
    out, err = capsys.readouterr()
    assert "warning" not in out
    assert err.strip() == "gonio: warning: misfit [x] above noise"
