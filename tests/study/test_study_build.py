"""A study resumed by another gonio build says that it reuses that build's data and fits."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import gonio
from gonio.build import build_digest, source_digest
from gonio.cli.main import app
from gonio.samples import read_table
from study.study_helpers import study_text, write_inputs

runner = CliRunner()
PACKAGE = Path(gonio.__file__).resolve().parent


def test_build_digest_follows_the_code_not_its_location(tmp_path: Path) -> None:
    copy = tmp_path / "elsewhere" / "gonio"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    here = source_digest(PACKAGE)  # build_digest() is this, taken once per process
    assert source_digest(copy) == here
    (copy / "metrics.py").write_text((copy / "metrics.py").read_text() + "\n# edited\n")
    assert source_digest(copy) != here
    (copy / "metrics.py").unlink()
    (copy / "renamed.py").write_text((PACKAGE / "metrics.py").read_text())
    assert source_digest(copy) != here  # same bytes under another name


def _as_if_made_by_another_build(out: Path) -> None:
    for path in (out / "jobs").glob("*.json"):
        d = json.loads(path.read_text())
        assert d["gonio_build"] == build_digest()  # this build recorded itself
        d["gonio_build"] = "0123456789ab"
        path.write_text(json.dumps(d))
    for path in (out / "data").glob("*.npz"):
        table = read_table(path)
        assert table.meta["gonio_build"] == build_digest()
        table.meta = {**table.meta, "gonio_build": "0123456789ab"}
        table.write(path)


def test_resumed_study_says_it_reuses_another_builds_results(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    write_inputs(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(study_text())
    out = tmp_path / "out"
    assert runner.invoke(app, ["study", str(study), "-o", str(out), "--quiet"]).exit_code == 0
    with caplog.at_level(logging.WARNING, logger="gonio"):
        again = runner.invoke(app, ["study", str(study), "-o", str(out), "--quiet"])
    assert again.exit_code == 0, again.output
    assert "another gonio build" not in caplog.text  # the same build: nothing to say
    _as_if_made_by_another_build(out)
    materials = {p.name: p.read_bytes() for p in (out / "materials").glob("*.json")}
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="gonio"):
        old = runner.invoke(app, ["study", str(study), "-o", str(out), "--quiet"])
    assert old.exit_code == 0, old.output
    assert "4 of the 4 fits were made by another gonio build" in caplog.text
    assert "sample data made by another gonio build" in caplog.text
    assert caplog.text.count("sample data made by another gonio build") == 1  # once per folder
    # reused, not refitted: the materials are those of the first run
    assert {p.name: p.read_bytes() for p in (out / "materials").glob("*.json")} == materials


def test_changed_report_settings_redraw_the_report_of_a_finished_study(tmp_path: Path) -> None:
    """No fit is new, but the [report] section changed: the report is drawn again (it kept
    the old title and figures, exit 0)."""
    write_inputs(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(study_text())
    out = tmp_path / "out"
    assert runner.invoke(app, ["study", str(study), "-o", str(out), "--quiet"]).exit_code == 0
    jobs = {p.name: p.read_bytes() for p in (out / "jobs").glob("*.json")}
    study.write_text(study_text().replace("[report]\n", '[report]\ntitle = "Lot 7 check"\n'))
    again = runner.invoke(app, ["study", str(study), "-o", str(out), "--quiet"])
    assert again.exit_code == 0, again.output
    assert "Lot 7 check" in (out / "index.html").read_text()
    assert {p.name: p.read_bytes() for p in (out / "jobs").glob("*.json")} == jobs  # no refit


def test_the_e2194_table_names_the_seed_as_the_err_table_does(capsys) -> None:
    from gonio.cli.study import _print_angles
    from gonio.study.colors import GEOMETRY_NAMES

    rows = [
        {"sample": "gold", "model": "abc", "metric": "m2", "optimizer": "hybrid", "seed": s,
         "subset": "theta0", "coverage": ["measured"] * 6, "dE00_E2194_mean": m,
         "dE00_E2194_max": m, **{f"dE00_{n}": m for n in GEOMETRY_NAMES}}
        for s, m in ((1, 10.38), (2, 4.93))
    ]  # fmt: skip
    _print_angles(rows)
    text = capsys.readouterr().out
    assert "abc M2 hybrid s1" in text and "abc M2 hybrid s2" in text
