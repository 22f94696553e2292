"""Work-size limits are checked when a study file is read, and `--bootstrap` before any fit
(a walk-through found a 7 TiB allocation traceback and a bootstrap the kernel killed)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.fit.bootstrap import MAX_DRAWS, check_bootstrap_args
from gonio.study.schema import load_study

runner = CliRunner()
STUDY = """[[sample]]
name = "g"
nbrdf = "gold-metallic-paint"
options = {{ {option} }}
[[fits]]
models = ["abc"]
subsets = ["full"]
"""


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("full_points = 1e12", "options.full_points: 1e+12 samples exceed the limit"),
        ("capture_points = 0.5", "options.capture_points: must be a whole number"),
        ("capture_points = 1e10", "options.capture_points: 1e+10 samples exceed the limit"),
    ],
)
def test_sampling_options_beyond_the_limits_are_refused_on_reading(
    tmp_path: Path, option: str, message: str
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(STUDY.format(option=option))
    with pytest.raises(GonioError, match=re.escape(message)):
        load_study(path)
    res = runner.invoke(app, ["study", str(path), "-o", str(tmp_path / "out"), "-q"])
    assert res.exit_code == 2 and message in res.stderr and not (tmp_path / "out").exists()


def test_bootstrap_arguments_are_checked_before_the_fit() -> None:
    check_bootstrap_args(200, seed=3)
    with pytest.raises(GonioError, match="over the limit"):
        check_bootstrap_args(MAX_DRAWS + 1)
    with pytest.raises(GonioError, match="bootstrap seed must be an integer >= 0"):
        check_bootstrap_args(10, seed=-1)


def test_a_scheduler_address_of_unknown_form_is_refused_on_reading(tmp_path: Path) -> None:
    """Given in the file it was checked only after the data were prepared (files left)."""
    path = tmp_path / "s.toml"
    path.write_text('scheduler = "foo://bar"\n' + STUDY.format(option="full_points = 100"))
    res = runner.invoke(app, ["study", str(path), "-o", str(tmp_path / "out"), "-q"])
    assert res.exit_code == 2 and "unknown scheme 'foo://'" in res.stderr
    assert not (tmp_path / "out").exists()


def test_a_title_that_is_not_text_and_a_folder_as_study_file(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text("title = [1]\n" + STUDY.format(option="full_points = 100"))
    with pytest.raises(GonioError, match=r"title: must be a string, got \[1\]"):
        load_study(path)
    with pytest.raises(GonioError, match="is a folder, not a study file"):
        load_study(tmp_path)


def test_a_population_over_the_memory_budget_is_refused_before_any_job(tmp_path: Path) -> None:
    """It was refused only inside each job, after the data were prepared and the pool started
    (one failed job per fit); now the study stops at preparation and leaves no folder."""
    path = tmp_path / "s.toml"
    path.write_text("[fit]\npopulation = 5000000\n" + STUDY.format(option="full_points = 100"))
    res = runner.invoke(app, ["study", str(path), "-o", str(tmp_path / "out"), "-q"])
    assert res.exit_code == 2, res.output
    assert "fit 'g--abc--m2--full--ga--s1': population 5000000 x 100 samples" in res.stderr
    assert "over the memory budget" in res.stderr and not (tmp_path / "out").exists()
