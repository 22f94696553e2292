"""A colour table's smoothness chosen by leave-one-capture-out (Eq. CT.7)."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.color import compare_colors, material_colors
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.fit.color_table import fit_color_table
from gonio.fit.selection import cross_validate, held_out_captures, held_out_score, rank
from gonio.fit.table_smoothness import (
    SMOOTHNESS_GRID,
    choose_smoothness,
    parse_smoothness,
    smoothness_scores,
)
from gonio.material import Material, load_material, reciprocal_material, sample_material

PAPER_THETA_I = (0.0, 20.0, 30.0, 40.0)


def paint_table(name: str, step: float = 0.5, seed: int = 0):
    """``(in-plane table on the paper's sweeps with 2 % noise, reciprocal truth)`` of a
    packaged neural BRDF: data no colour table made (as ``bench_goniochromatic.py``)."""
    truth = reciprocal_material(load_material(f"nbrdf:{name}"))
    table = sample_material(
        truth, geometry="in-plane", theta_i=PAPER_THETA_I, step=step, noise=0.02, seed=seed
    )
    return table, truth


@pytest.fixture(scope="module")
def pearl():
    return paint_table("pearl-paint", step=1.0)


def test_the_choice_is_the_rule_over_independent_fits(pearl) -> None:
    """Each lambda's held-out captures, computed here a second way: a whole fit (its own base
    fit) per lambda and capture, against the folds' shared base fit. The same figures, bit
    for bit; the choice is the rule's minimum; a second run repeats it exactly."""
    table, _ = pearl
    grid = (1e-8, 1e-5)
    choice = choose_smoothness(table, "abc_table2c", grid)
    for score, lam in zip(choice.scores, grid, strict=True):
        assert score.smoothness == lam and not score.error
        for cap in score.captures:
            held = np.abs(table.theta_l - cap.theta_l) <= 0.5
            alone = fit_color_table(
                table.select(~held), "abc_table2c", smoothness=lam, uncertainty=False
            )
            want = held_out_score(alone.material, table.select(held), cap.theta_l)
            assert (cap.dE00_mean, cap.dE00_max) == (want.dE00_mean, want.dE00_max)
        assert [c.theta_l for c in score.captures] == held_out_captures(table)
    assert choice.smoothness == rank(choice.scores)[0].smoothness
    again = choose_smoothness(table, "abc_table2c", grid)
    assert again.smoothness == choice.smoothness
    assert [s.captures for s in again.scores] == [s.captures for s in choice.scores]


@pytest.mark.parametrize(
    ("name", "smooth"),
    [("pearl-paint", True), ("irid-flake-paint1", False)],
)
def test_the_data_choose_the_lambda_that_predicts_the_multi_angle_colours(name, smooth) -> None:
    """The pearl paint's colour changes slowly with angle, the flakes' fast: on their own
    tables Eq. CT.7 picks a large lambda for the first and a small one for the second, and at
    ASTM E2194 the chosen lambda beats the grid's other end by ΔE00 (max) > 1 against the truth
    (measured: 1.36 against 6.18, 1.22 against 5.62; bench_goniochromatic.py --smoothness)."""
    table, truth = paint_table(name)
    fitted = fit_color_table(table, "abc_table2c", smoothness="auto", uncertainty=False)
    lam = fitted.material.provenance["table_fit"]["smoothness"]
    assert (lam >= 1e-6) if smooth else (lam <= 1e-7)
    other = SMOOTHNESS_GRID[0] if smooth else SMOOTHNESS_GRID[-1]
    rival = fit_color_table(table, "abc_table2c", smoothness=other, uncertainty=False)
    colors = material_colors(truth)

    def worst(res) -> float:
        mat = Material(res.material.model, res.material.params, channels=truth.channels)
        return float(compare_colors(colors, material_colors(mat)).de00.max())

    assert worst(fitted) + 1.0 < worst(rival)


def test_auto_records_its_choice_and_the_final_fit_uses_it(pearl) -> None:
    table, _ = pearl
    res = fit(table, "ggx_table2c", smoothness="auto", uncertainty=False)
    record = res.material.provenance["table_fit"]
    choice = record["smoothness_choice"]
    assert choice["grid"] == list(SMOOTHNESS_GRID) and choice["judged_by"] == "dE00"
    assert record["smoothness"] == choice["smoothness"]
    again = fit(table, "ggx_table2c", smoothness=choice["smoothness"], uncertainty=False)
    assert again.params == res.params  # the same fit as at the chosen lambda, bit for bit


def test_selection_scores_each_table_at_its_own_lambda(pearl) -> None:
    """``cross_validate(..., smoothness="auto")`` is the best of the grid's scores; models
    without a table have no lambda."""
    table, _ = pearl
    auto = cross_validate(table, "abc_table2c", smoothness="auto")
    grid = smoothness_scores(table, "abc_table2c")
    best = rank(grid)[0]
    assert (auto.captures, auto.smoothness) == (best.captures, best.smoothness)
    assert auto.smoothness in SMOOTHNESS_GRID
    assert cross_validate(table, "abc", smoothness="auto").smoothness is None
    fixed = cross_validate(table, "abc_table2c", smoothness=1e-6)
    assert fixed.captures == next(s for s in grid if s.smoothness == 1e-6).captures


@pytest.mark.parametrize(
    ("value", "want"),
    [(None, None), ("default", None), (" AUTO ", "auto"), ("1e-7", 1e-7), (3e-6, 3e-6)],
)
def test_smoothness_values_read(value, want) -> None:
    assert parse_smoothness(value) == want


@pytest.mark.parametrize("value", ["fast", "0", "-1e-7", "nan", "inf", ""])
def test_bad_smoothness_is_an_error_naming_it(value) -> None:
    if value == "":  # empty is the default, not an error
        assert parse_smoothness(value) is None
        return
    with pytest.raises(GonioError, match="smoothness"):
        parse_smoothness(value)


def test_smoothness_is_refused_for_a_model_without_a_table(pearl) -> None:
    with pytest.raises(GonioError, match="has none"):
        fit(pearl[0], "abc", smoothness=1e-7)


@pytest.mark.parametrize("grid", [(), (1e-7, 1e-7), (1e-7, -1.0)])
def test_a_bad_grid_is_refused_before_any_fit(pearl, grid) -> None:
    with pytest.raises(GonioError, match="smoothness grid"):
        smoothness_scores(pearl[0], "abc_table2c", grid)


def test_auto_needs_three_captures(pearl) -> None:
    table = pearl[0]
    two = table.select(np.isin(np.round(table.theta_l), [0.0, 40.0]))
    with pytest.raises(GonioError, match="at least 3 captures"):
        fit(two, "abc_table2c", smoothness="auto")
