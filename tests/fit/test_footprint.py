"""Pixel-footprint correction (Eq. FP.1) and the retry of a GA run that ends on a bound.

The truth is Mitsuba: a noise-free render of MERL red-plastic's published ABC fit through the
simulated paper rig, measured by ``gonio measure``'s code; the material's own ``eval`` at the
reported directions is the point value the footprint is compared with.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gonio.data import published_fit
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.fit.footprint import _neighbours, correct_table, footprint_bias, has_footprint
from gonio.material import Material, sample_material
from gonio.measure.extract import measure_rig
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate
from gonio.models import get_model
from gonio.render.plugins import mitsuba_bsdf_dict

pytest.importorskip("mitsuba")

THETA_L = (0.0, -20.0, -30.0, -40.0)
BAND_MM = 24.0  # SimulateOptions.band_mm: the sample strip's height


@pytest.fixture(scope="module")
def truth() -> Material:
    return Material(get_model("abc"), published_fit("abc", "red-plastic"), name="red-plastic")


@pytest.fixture(scope="module")
def measured(truth: Material, tmp_path_factory: pytest.TempPathFactory):
    caps = tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate(THETA_L)
    )
    rig = Rig.paper(caps, channels="srgb_linear")
    out = tmp_path_factory.mktemp("footprint") / "r"
    opts = SimulateOptions(width=600, height=400, spp=64, seed=5, band_mm=BAND_MM)
    return measure_rig(load_rig(simulate(rig, mitsuba_bsdf_dict(truth), out, opts))).table


def theta_h_deg(table) -> np.ndarray:
    h = table.wi + table.wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(h[:, 2], -1.0, 1.0)))


def test_row_footprint_is_the_strip_height_over_the_distance(measured) -> None:
    """Rows spread uniformly over the band: std(wi_y) = band / sqrt(12) / 1000 mm."""
    expected = BAND_MM / np.sqrt(12.0) / 1000.0
    assert has_footprint(measured)
    for key in ("footprint_i", "footprint_o"):
        assert np.median(measured.extra[key]) == pytest.approx(expected, rel=0.05)


def test_footprint_average_explains_the_highlight_bias(measured, truth) -> None:
    """Near the highlight the pixels average to less than the point value; Eq. FP.1 accounts
    for it (the render could have shown otherwise)."""
    near = theta_h_deg(measured) < 4.0
    point = truth.evaluate(measured.wi, measured.wo)
    averaged = point + footprint_bias(truth, measured)
    bias_point = np.mean((measured.rgb[near] - point[near]) / point[near], axis=0)
    bias_fp = np.mean((measured.rgb[near] - averaged[near]) / averaged[near], axis=0)
    assert bias_point[2] < -5e-4  # B, the sharpest relative to its diffuse level
    assert np.all(np.abs(bias_fp) < 1e-4)
    assert np.all(np.abs(bias_fp) < np.abs(bias_point) / 5)


def test_corrected_fit_recovers_the_ridge_parameters(measured, truth) -> None:
    """A and eta lie on a ridge; the footprint bias moves them, the correction puts them back."""
    true = truth.params
    on = fit(measured, "abc", "m2", "hybrid", seed=1)
    off = fit(measured, "abc", "m2", "hybrid", seed=1, footprint=False)
    assert on.material.provenance["footprint"]["corrected"] is True
    assert "footprint" not in off.material.provenance
    err_on = abs(on.params["A"][0] / true["A"][0] - 1.0)
    err_off = abs(off.params["A"][0] / true["A"][0] - 1.0)
    assert err_on < 0.005 < 0.02 < err_off
    assert abs(on.params["eta"] - true["eta"]) < 0.005 < abs(off.params["eta"] - true["eta"])


def test_pure_ga_keeps_the_paper_model_unless_asked(measured) -> None:
    ga = fit(measured, "abc", "m2", "ga", seed=1, max_generations=5, uncertainty=False)
    assert "footprint" not in ga.material.provenance
    forced = fit(
        measured, "abc", "m2", "ga", seed=1, max_generations=5, uncertainty=False, footprint=True
    )
    assert forced.material.provenance["footprint"]["polish"] == "lm"


def test_neighbours_are_found_by_capture_and_column_in_any_order(measured) -> None:
    rng = np.random.default_rng(0)
    shuffled = measured.select(rng.permutation(len(measured)))
    left, right, ok = _neighbours(shuffled)
    col, cap = shuffled.extra["column"], shuffled.extra["capture"]
    assert ok.mean() > 0.9
    assert np.all(col[left[ok]] == col[ok] - 1) and np.all(col[right[ok]] == col[ok] + 1)
    assert np.all(cap[left[ok]] == cap[ok]) and np.all(cap[right[ok]] == cap[ok])


def test_correct_table_subtracts_and_marks(measured) -> None:
    bias = np.full(measured.rgb.shape, 1e-4)
    fixed = correct_table(measured, bias)
    assert np.allclose(fixed.rgb, np.maximum(measured.rgb - 1e-4, 0.0))
    assert fixed.meta["footprint_corrected"] is True and "footprint_corrected" not in measured.meta


def test_footprint_needs_the_columns(truth) -> None:
    table = sample_material(truth, step=5.0)
    with pytest.raises(GonioError, match="footprint_i"):
        fit(table, "abc", "m2", "hybrid", footprint=True)


def test_retry_at_bound_is_one_more_run_of_the_same_stream(measured) -> None:
    """eta bounded below its truth (1.67) ends on the bound: the retry adds exactly the run that
    ``restarts=2`` would have made, bit for bit."""
    small = measured.select(np.arange(0, len(measured), 4))
    small = replace(small, extra={})
    kw = dict(seed=3, bounds="eta=1.2:1.5", uncertainty=False)
    retried = fit(small, "abc", "m2", "hybrid", **kw)
    two = fit(small, "abc", "m2", "hybrid", restarts=2, retry_at_bound=0, **kw)
    once = fit(small, "abc", "m2", "hybrid", retry_at_bound=0, **kw)
    assert retried.extra["retried_at_bound"] == 1 and len(retried.extra["restarts"]) == 2
    assert np.array_equal(retried.x, two.x)
    assert "restarts" not in once.extra and "retried_at_bound" not in once.extra
    with pytest.raises(GonioError, match="retry_at_bound"):
        fit(small, "abc", "m2", "hybrid", retry_at_bound=-1)


def test_kd_on_its_bound_is_not_a_reason_to_retry(truth) -> None:
    """A projected linear scale at 0 (a metal's kd) is an answer, not a failure."""
    metal = Material(get_model("abc"), {**truth.params, "kd": [0.0, 0.0, 0.0]})
    res = fit(sample_material(metal, step=5.0), "abc", "m2", "hybrid", seed=1, uncertainty=False)
    assert np.allclose(res.params["kd"], 0.0, atol=1e-6)
    assert "retried_at_bound" not in res.extra


def test_gonio_fit_applies_it_to_a_measured_csv(measured, tmp_path: Path) -> None:
    """The columns survive the CSV that gonio measure writes; gonio fit says what it did."""
    import json

    from typer.testing import CliRunner

    from gonio.cli.main import app

    measured.write(tmp_path / "t.csv")
    out = tmp_path / "m.json"
    args = ["fit", str(tmp_path / "t.csv"), "-m", "abc", "--optimizer", "hybrid", "-o", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "pixel footprint (Eq. FP.1)" in res.output
    assert json.loads(out.read_text())["provenance"]["footprint"]["corrected"] is True
    res = CliRunner().invoke(app, [*args, "--no-footprint"])
    assert res.exit_code == 0 and "pixel footprint" not in res.output
    assert "footprint" not in json.loads(out.read_text())["provenance"]
