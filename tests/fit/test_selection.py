"""Model selection by leave-one-capture-out (gonio.fit.selection, Eq. SEL.1)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fitdata import PER_CHANNEL_ABC

from gonio.color.colorimetry import color_space, delta_e00
from gonio.color.evaluation import color_summary
from gonio.errors import GonioError
from gonio.fit import selection
from gonio.fit.selection import (
    BIN_DEG,
    ModelScore,
    cross_validate,
    rank,
    select_model,
)
from gonio.material import Material, sample_material
from gonio.models import get_model

TRUTH = PER_CHANNEL_ABC


@pytest.fixture(scope="module")
def truth() -> Material:
    return Material(get_model("abc_rgb"), TRUTH, channels="srgb_linear")


@pytest.fixture(scope="module")
def table(truth):
    return sample_material(truth, geometry="in-plane", step=1.0, noise=0.02, seed=3)


def test_bins_are_the_mean_of_each_theta_r_bin(table) -> None:
    """Against a loop over the bins' edges (the rows of one capture)."""
    held = table.select(np.abs(table.theta_l - 20.0) <= 0.5)
    got = selection._bin_means(held, held.rgb)
    lo = np.floor(held.theta_r / BIN_DEG)
    want = [held.rgb[lo == k].mean(axis=0) for k in np.unique(lo)]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert len(got) == len(np.unique(lo)) > 10


def test_binning_takes_the_noise_out_of_the_truths_own_score(truth, table) -> None:
    """The truth predicting its own noisy capture (the paper's 0.5° sweep): per sample 2 %
    noise alone reads ΔE00 0.68; averaged over 4° bins (8 samples) it reads 0.31 (0.45 of it,
    not 1/sqrt(8): ΔE00 is not linear in the noise near neutral), must read at most 0.6 of
    it, and 0 without noise."""
    fine = sample_material(truth, geometry="in-plane", theta_i=[30.0], noise=0.02, seed=4)
    held = fine.select(np.abs(fine.theta_l - 30.0) <= 0.5)
    per_sample = color_summary(truth, held)["dE00_mean"]
    binned = selection.held_out_score(truth, held, 30.0)
    assert per_sample > 0.3
    assert binned.dE00_mean < 0.6 * per_sample
    clean = sample_material(truth, geometry="in-plane", step=1.0)
    clean_held = clean.select(np.abs(clean.theta_l - 30.0) <= 0.5)
    assert selection.held_out_score(truth, clean_held, 30.0).dE00_max < 1e-6
    # and it is ΔE00 of the bins' mean colours, computed here a second way
    space = color_space("srgb_linear")
    bins = np.floor(held.theta_r / BIN_DEG)
    pred = truth.evaluate(held.wi, held.wo)
    de = [
        delta_e00(
            space.to_lab(np.pi * held.rgb[bins == k].mean(axis=0)[None]),
            space.to_lab(np.pi * pred[bins == k].mean(axis=0)[None]),
        )[0]
        for k in np.unique(bins)
    ]
    assert binned.dE00_mean == pytest.approx(np.mean(de), rel=1e-9)


def test_the_data_choose_the_model_that_can_shift_hue(table) -> None:
    """ABC shares one lobe across R, G, B and cannot hold the truth's hue shift; abc_rgb can.
    The selection, which sees only the table, must rank abc_rgb first, by a wide margin, and
    fit it to the whole table with its scores in the provenance; a second run with the same
    seed repeats every figure bit for bit."""
    sel = select_model(table, ["abc", "abc_rgb"], seed=1)
    assert sel.best == "abc_rgb"
    by = {s.model: s for s in sel.scores}
    assert by["abc_rgb"].worst < 0.5 < 2.0 < by["abc"].worst
    assert [c.theta_l for c in by["abc"].captures] == table.theta_l_values()
    assert sel.result.model == "abc_rgb"
    prov = sel.result.material.provenance["selection"]
    assert prov["best"] == "abc_rgb" and prov["rule"] == selection.RULE
    # Eq. SEL.2 over the two: both fitted to the whole table, so ABC's missing hue shift
    # shows as a spread at every geometry
    assert prov["spread"]["models"] == ["abc_rgb", "abc"]
    assert len(prov["spread"]["dE00"]) == 6 and min(prov["spread"]["dE00"]) > 0.5
    again = cross_validate(table, "abc_rgb", seed=1)
    assert [c.dE00_mean for c in again.captures] == [c.dE00_mean for c in by["abc_rgb"].captures]
    assert ModelScore.from_dict(json.loads(json.dumps(by["abc"].to_dict()))).captures == (
        by["abc"].captures
    )


def test_a_fold_that_fails_ranks_the_model_last(table, monkeypatch) -> None:
    real = selection._fold_fit

    def flaky(t, model, seed, options):
        if model == "ggx" and not np.any(np.abs(t.theta_l - 40.0) <= 0.5):
            raise GonioError("no basin")
        return real(t, model, seed, options)

    monkeypatch.setattr(selection, "_fold_fit", flaky)
    bad = cross_validate(table, "ggx", seed=1)
    assert bad.error == "without theta_l 40: no basin" and bad.worst == float("inf")
    good = ModelScore("abc", (selection.CaptureScore(0.0, 10, 9.0, 9.0),))
    assert [s.model for s in rank([bad, good])] == ["abc", "ggx"]
    assert bad.to_dict()["worst"] is None


def test_uncharacterised_camera_rgb_is_compared_by_held_out_m2(truth) -> None:
    cam = sample_material(truth, geometry="in-plane", step=2.0)
    cam.meta["channels"] = "camera_rgb"  # no characterisation: no colour space
    held = cam.select(np.abs(cam.theta_l - 20.0) <= 0.5)
    s = selection.held_out_score(truth, held, 20.0)
    assert s.dE00_mean is None and s.m2 == pytest.approx(0.0, abs=1e-20)


@pytest.mark.parametrize(
    ("models", "message"),
    [
        ([], "at least one model"),
        (["abc", "abc"], "named twice"),
        (["abc", "nope"], "unknown model 'nope'"),
    ],
)
def test_bad_candidate_lists_fail_before_any_fit(table, models, message, monkeypatch) -> None:
    monkeypatch.setattr(selection, "_fold_fit", lambda *a: pytest.fail("fitted"))
    with pytest.raises(GonioError, match=message):
        select_model(table, models)


def test_too_few_captures_is_a_clear_error(table) -> None:
    two = table.subset_theta_l([0.0, 20.0])
    with pytest.raises(GonioError, match=r"at least 3 captures .* has 2 \(0, 20\)"):
        select_model(two, ["abc"])


def test_a_prediction_without_colour_ranks_last(truth, table) -> None:
    """A NaN prediction has no ΔE00: the capture has no figure and counts as infinite, and
    is not silently replaced by another unit."""

    class Broken:
        channels = "srgb_linear"

        def evaluate(self, wi, wo):
            out = np.asarray(truth.evaluate(wi, wo)).copy()
            out[3] = np.nan
            return out

    held = table.select(np.abs(table.theta_l - 20.0) <= 0.5)
    s = selection.held_out_score(Broken(), held, 20.0)
    assert s.dE00_mean is None and s.m2 is None and s.value == float("inf")
    assert selection.held_out_score(truth, held, 20.0).value < 1.0


def test_the_spread_is_the_largest_pairwise_de00_of_the_predictions(truth) -> None:
    """Eq. SEL.2 against compare_colors, pair by pair: one material against itself is 0; of
    three, the spread is each geometry's largest pairwise ΔE00."""
    from gonio.color import compare_colors, material_colors

    other = Material(get_model("abc_rgb"), {**TRUTH, "B": [900.0, 300.0, 30.0]}, "srgb_linear")
    third = Material(
        get_model("abc"),
        {"kd": [0.05, 0.1, 0.08], "A": [4.0, 3.0, 2.0], "B": 300.0, "C": 0.8, "eta": 1.5},
        "srgb_linear",
    )
    assert max(selection.prediction_spread([truth, truth])["dE00"]) == 0.0
    mats = [truth, other, third]
    pairs = [
        compare_colors(material_colors(a), material_colors(b)).de00
        for i, a in enumerate(mats)
        for b in mats[i + 1 :]
    ]
    got = selection.prediction_spread(mats)
    np.testing.assert_allclose(got["dE00"], np.max(pairs, axis=0), rtol=1e-12)
    assert got["geometries"][0] == "45as-15" and min(got["dE00"]) > 0.1
    with pytest.raises(GonioError, match="two materials or more"):
        selection.prediction_spread([truth])


def test_a_capture_masked_whole_is_not_held_out(table) -> None:
    """All of the 40° sweep invalid (e.g. clipped): only the other captures are held out,
    and with two left the selection says it cannot run."""
    valid = np.abs(table.theta_l - 40.0) > 0.5
    masked = table.select(np.ones(len(table), dtype=bool))
    masked.valid = valid
    assert selection.held_out_captures(masked) == [0.0, 20.0, 30.0]
    masked.valid = valid & (np.abs(table.theta_l - 30.0) > 0.5)
    with pytest.raises(GonioError, match=r"with valid samples; the table has 2 \(0, 20\)"):
        selection.held_out_captures(masked)
