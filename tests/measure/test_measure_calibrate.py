"""Self-calibration and a real rig end to end (issue 13, "Done means").

One Mitsuba render of the paper's rig with every imperfection at once: the camera rolled by
1 deg, its axis 5 mm off, lens distortion k1 = -0.05, 20 % vignetting at the corners, a 30 mm
sphere lamp, a 2-exposure bracket (x1, x16) whose long frame clips the gold highlight, shot
and read noise. The rig file states the distances 2 % off (camera 1020 mm, lamps 980 mm), no
roll and no offset; distortion and vignetting are stated (checkerboard / flat field).

The truth is the render's own rig, and the material is checked against Mitsuba's BSDF
``eval``, so neither check uses gonio's model of the white.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.measure.calibrate import DEFAULT_FIT, CalibrationError, calibrate_rig
from gonio.measure.extract import measure_rig
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, bsdf_fr, simulate

GOLD = {"type": "roughconductor", "material": "Au", "alpha": 0.3}
LENS = {"distortion": (-0.05, 0.0, 0.0, 0.0), "vignetting": (-0.2,)}  # V = 0.8 at corners
THETAS = (0.0, -20.0, -30.0, -40.0)
OPTS = SimulateOptions(width=600, height=400, spp=16, seed=3, brackets=(1.0, 16.0), noise=True)
TRUE = {"roll_deg": 1.0, "distance_mm": 1000.0, "offset_x_mm": 5.0, "light_distance_mm": 1000.0}
runner = CliRunner()


def _captures(distance: float) -> tuple[Capture, ...]:
    return tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, distance, Path("x"), Path("x"), lamp_diameter_mm=30.0)
        for i, t in enumerate(THETAS)
    )


@pytest.fixture(scope="module")
def real_rig(tmp_path_factory) -> Path:
    true = Rig.paper(_captures(1000.0)).with_changes(
        roll_deg=1.0, camera_offset_mm=(5.0, 0.0), **LENS
    )
    stated = Rig.paper(_captures(980.0)).with_changes(distance_mm=1020.0, **LENS)
    return simulate(true, GOLD, tmp_path_factory.mktemp("real"), OPTS, stated=stated)


@pytest.fixture(scope="module")
def calibrated(real_rig: Path):
    return calibrate_rig(load_rig(real_rig))


def _errors(rig: Rig) -> tuple[float, float]:
    """Median and 90th percentile of |fr / eval - 1| over all captures and channels."""
    t = measure_rig(rig, check=True).table.valid_only()
    ref = bsdf_fr(GOLD, t.wi, t.wo)
    ok = ref > 1e-4 * ref.max(axis=0)
    rel = np.abs(t.rgb / np.where(ok, ref, 1.0) - 1.0)[ok]
    return float(np.median(rel)), float(np.percentile(rel, 90))


def test_calibration_recovers_each_perturbed_quantity(calibrated) -> None:
    seen = set()
    for e in calibrated.estimates:
        key = e.name.split("[")[0]
        truth = TRUE.get(key)
        if truth is None:  # theta_l: stated right, must stay right
            truth = e.before
        assert abs(e.after - truth) <= e.expanded, e.as_dict()
        assert e.expanded > 0 and np.isfinite(e.expanded)
        if key in TRUE:
            seen.add(key)
            # the rig file's value lies outside the interval: calibration did something
            assert abs(e.before - truth) > 2 * e.expanded, e.as_dict()
    assert seen == set(TRUE)
    lamps = [e for e in calibrated.estimates if e.name.startswith("light_distance_mm")]
    print(  # the figures docs/rig.md quotes, under pytest -s
        f"\nlamp distances {min(e.after for e in lamps):.1f}-{max(e.after for e in lamps):.1f} mm,"
        f" U95 {min(e.expanded for e in lamps):.1f}-{max(e.expanded for e in lamps):.1f} mm;"
        f" misfit / noise {min(calibrated.report['misfit_over_noise']):.2f}-"
        f"{max(calibrated.report['misfit_over_noise']):.2f}"
    )
    # the misfit is the pixel noise (row-to-row estimate): nothing left unmodelled
    assert calibrated.report["warnings"] == []
    assert max(calibrated.report["misfit_over_noise"]) < 1.1
    after = calibrated.report["rms_after"]
    assert max(after) < 0.02 < min(calibrated.report["rms_before"])


def test_measure_after_calibration_meets_the_issue_limits(real_rig: Path, calibrated) -> None:
    with pytest.raises(GonioError, match="cylinder not where"):
        measure_rig(load_rig(real_rig), check=True)
    med, p90 = _errors(calibrated.rig)
    assert med <= 0.01 and p90 <= 0.05, (med, p90)
    # the long frame clips the highlight; the merge leaves no sample pixel clipped
    from gonio.measure.images import read_image

    for cap, res in zip(calibrated.rig.captures, measure_rig(calibrated.rig).captures, strict=True):
        r0, r1 = cap.sample_rows
        long = read_image(cap.sample_frames[1]).data[r0:r1]
        assert (long >= 0.98 * 65535).any(axis=2).sum() > 100
        assert res.report["clipped_sample_pixels"] == 0
    # as well as the exact rig file on the same photographs
    stated = load_rig(real_rig)
    caps = tuple(dataclasses.replace(c, light_distance_mm=1000.0) for c in stated.captures)
    exact = stated.with_changes(
        distance_mm=1000.0, roll_deg=1.0, camera_offset_mm=(5.0, 0.0), captures=caps
    )
    med_x, p90_x = _errors(exact)
    print(f"\ncalibrated: median {100 * med:.2f} %, p90 {100 * p90:.2f} %; exact rig file:"
          f" {100 * med_x:.2f} %, {100 * p90_x:.2f} %")  # fmt: skip
    assert med <= med_x + 0.001 and p90 <= p90_x + 0.005, (med, p90, med_x, p90_x)


def test_a_misfit_calibration_cannot_explain_stays_an_error(real_rig: Path) -> None:
    rig = load_rig(real_rig)  # point the "white" rows at the gold band: not Lambertian
    caps = tuple(dataclasses.replace(c, white_rows=c.sample_rows) for c in rig.captures[:1])
    with pytest.raises(CalibrationError, match="does not fit a Lambertian cylinder"):
        calibrate_rig(rig.with_changes(captures=caps))


def test_calibrate_cli_writes_a_rig_that_measures(
    real_rig: Path, calibrated, tmp_path: Path, monkeypatch
) -> None:
    """The CLI's wiring (table, JSON, the written rig file); calibrate_rig itself is the
    fixture's, already checked above, so it is not run a second time."""
    import gonio.measure.calibrate as cal_mod

    monkeypatch.setattr(cal_mod, "calibrate_rig", lambda *a, **k: calibrated)
    out = tmp_path / "cal.toml"
    res = runner.invoke(app, ["calibrate", str(real_rig), "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    names = {e["name"] for e in report["estimates"]}
    assert {"roll_deg", "distance_mm", "offset_x_mm"} <= names
    rig = load_rig(out)  # the written file round-trips, photographs and all
    assert rig.roll_deg == pytest.approx(calibrated.rig.roll_deg, abs=1e-12)
    assert rig.camera_offset_mm == pytest.approx(calibrated.rig.camera_offset_mm, abs=1e-12)
    assert [c.sample_frames for c in rig.captures] == [
        c.sample_frames for c in calibrated.rig.captures
    ]
    res = runner.invoke(app, ["calibrate", str(real_rig), "-o", str(out)])
    assert res.exit_code == 0 and "U95" in res.output, res.output
    csv = tmp_path / "m.csv"
    res = runner.invoke(app, ["measure", str(real_rig), "-o", str(csv), "--calibrate", "--json"])
    assert res.exit_code == 0, res.output
    assert "calibration" in json.loads(res.output) and csv.exists()


def test_calibrate_cli_bad_input_exit_2_nothing_written(real_rig: Path, tmp_path: Path) -> None:
    out = tmp_path / "cal.toml"
    for args in (
        ["--fit", "roll,zoom"],
        ["--fit", "radius,distance"],
    ):
        res = runner.invoke(app, ["calibrate", str(real_rig), "-o", str(out), *args])
        assert res.exit_code == 2, res.output
        assert "gonio: error:" in res.output and len(res.output.strip().splitlines()) <= 2
        assert not out.exists()


def test_vignetting_from_the_white_and_the_bias_it_leaves(real_rig: Path, calibrated) -> None:
    """The strips sit symmetrically about the principal point's row, so in the Eq. 7 ratio
    the vignetting cancels (to the roll): dropping it from a well calibrated rig leaves a
    small bias. Left out of the calibration, it is absorbed into the geometry and biases fr
    by several percent; fitted from the white (``v1``), it is recovered."""
    med, _ = _errors(calibrated.rig.with_changes(vignetting=()))
    assert med < 0.005, med
    rig = load_rig(real_rig).with_changes(vignetting=())
    rig = rig.with_changes(captures=rig.captures[:2])
    blind = calibrate_rig(rig)
    med, _ = _errors(blind.rig)
    assert med > 0.03, med
    assert len(blind.report["warnings"]) >= 1  # misfit above the pixel noise: warned
    m = blind.report["misfit_over_noise"]
    print(f"\nwithout its vignetting: median bias {100 * med:.1f} %, misfit / noise"
          f" {min(m):.2f}-{max(m):.2f}")  # fmt: skip
    cal = calibrate_rig(rig, (*DEFAULT_FIT, "vignetting"))
    v1 = cal.estimate("vignetting_v1")
    assert abs(v1.after - LENS["vignetting"][0]) <= v1.expanded, v1.as_dict()
    med, p90 = _errors(cal.rig)
    assert med <= 0.01 and p90 <= 0.05, (med, p90)


@pytest.mark.parametrize("weight", [0.0, -0.1, 1.5, float("nan")])
def test_an_edge_weight_outside_zero_to_one_is_refused(weight: float) -> None:
    """Before any photograph is read: 0 would drop the silhouette, which alone fixes the
    camera distance and offset; above 1 trusts its systematic error more than its noise."""
    with pytest.raises(GonioError, match=r"edge_weight must lie in \(0, 1\]"):
        calibrate_rig(Rig.paper(_captures(1000.0)), edge_weight=weight)
