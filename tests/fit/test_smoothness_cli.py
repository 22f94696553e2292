"""``gonio fit --smoothness`` and ``gonio select --smoothness`` through the real typer app."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.fit.table_smoothness import SMOOTHNESS_GRID
from gonio.material import load_material, reciprocal_material, sample_material
from gonio.samples import read_table

runner = CliRunner()


@pytest.fixture(scope="module")
def table(tmp_path_factory: pytest.TempPathFactory) -> Path:
    truth = reciprocal_material(load_material("nbrdf:pearl-paint"))
    t = sample_material(
        truth, geometry="in-plane", theta_i=(0.0, 20.0, 30.0, 40.0), step=2.0, noise=0.02, seed=0
    )
    return t.write(tmp_path_factory.mktemp("lam") / "pearl.csv")


def test_fit_auto_prints_and_records_the_choice_and_the_report_shows_it(table, tmp_path):
    out = tmp_path / "m.json"
    res = runner.invoke(
        app, ["fit", str(table), "-m", "abc_table2c", "--smoothness", "auto", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    choice = load_material(out).provenance["table_fit"]["smoothness_choice"]
    assert choice["grid"] == list(SMOOTHNESS_GRID)
    best = min(choice["scores"], key=lambda s: (s["worst"], s["mean"]))
    assert choice["smoothness"] == best["smoothness"]
    assert f"smoothness {choice['smoothness']:g} chosen by held-out capture (Eq. CT.7" in res.output
    assert f"*{choice['smoothness']:g}: " in res.output
    # the bar names the table's estimator and counts the folds' GA generations to the end
    assert "fit abc_table2c/m2/varpro" in res.output and "done, cost" in res.output
    rep = runner.invoke(app, ["report", str(out), str(table), "-o", str(tmp_path / "r")])
    assert rep.exit_code == 0, rep.output
    page = (tmp_path / "r" / "index.html").read_text(encoding="utf-8")
    block = page[page.index("Colour-table smoothness") :]
    assert f"<th>{choice['smoothness']:g} (chosen)</th>" in block
    assert block.count("<th>without ") == len(read_table(table).theta_l_values())


def test_select_shows_each_tables_lambda(table, tmp_path):
    out = tmp_path / "best.json"
    res = runner.invoke(app, ["select", str(table), "-m", "abc,abc_table2c", "-o", str(out)])
    assert res.exit_code == 0, res.output
    sel = load_material(out).provenance["selection"]
    lam = {s["model"]: s["smoothness"] for s in sel["scores"]}
    assert lam["abc"] is None and lam["abc_table2c"] in SMOOTHNESS_GRID
    assert "lambda" in res.output
    if sel["best"] == "abc_table2c":  # the winner is fitted at the lambda it was scored at
        assert load_material(out).provenance["table_fit"]["smoothness"] == lam["abc_table2c"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["fit", "-m", "abc_table2c", "--smoothness", "bogus"], "smoothness 'bogus'"),
        (["fit", "-m", "abc_table2c", "--smoothness", "-1"], "positive number"),
        (["fit", "-m", "abc", "--smoothness", "auto"], "applies to the colour-table models"),
        (["select", "-m", "abc,abc_table2c", "--smoothness", "0"], "smoothness '0'"),
    ],
)
def test_bad_smoothness_is_one_line_exit_2_and_no_file(table, tmp_path, args, message):
    out = tmp_path / "m.json"
    res = runner.invoke(app, [args[0], str(table), *args[1:], "-o", str(out)])
    assert res.exit_code == 2 and message in res.output
    assert not out.exists()


def test_auto_on_two_captures_is_refused_before_any_fit(table, tmp_path):
    t = read_table(table)
    two = t.select(np.isin(np.round(np.abs(t.theta_l)), [0.0, 40.0])).write(tmp_path / "two.csv")
    out = tmp_path / "m.json"
    res = runner.invoke(
        app, ["fit", str(two), "-m", "abc_table2c", "--smoothness", "auto", "-o", str(out)]
    )
    assert res.exit_code == 2 and "at least 3 captures" in res.output
    assert not out.exists()


def test_a_fixed_lambda_is_printed_with_the_way_to_choose_it(table, tmp_path):
    out = tmp_path / "m.json"
    res = runner.invoke(
        app, ["fit", str(table), "-m", "abc_table2", "--smoothness", "3e-6", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "smoothness 3e-06 (Eq. CT.2; --smoothness auto chooses it" in res.output
    assert load_material(out).provenance["table_fit"]["smoothness"] == 3e-6
