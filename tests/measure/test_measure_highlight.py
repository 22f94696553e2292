"""The lamp direction from a glossy sample's specular highlight (issue 13, self-calibration).

Closed forms for the two steps (a Gaussian lobe's peak, the far-field mirror condition), an
independent per-pixel geometry for the near-field solve, and a Mitsuba render of the paper's
rig with a glossy aluminium sample (roughconductor, alpha 0.05) whose rig file misstates
theta_l by 1.5 deg: the truth is the render's own lamp, not gonio's model.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.measure.calibrate import DEFAULT_FIT, calibrate_rig
from gonio.measure.cylinder import pixel_geometry
from gonio.measure.highlight import highlight_theta_l, mirror_theta_l, peak_column
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate

GLOSSY = {"type": "roughconductor", "material": "Al", "alpha": 0.05}
TRUE_THETA = (0.0, -20.0, -30.0, -40.0)
STATED_THETA = (1.5, -21.5, -31.5, -38.5)
OPTS = SimulateOptions(
    layout="separate", width=240, height=180, spp=16, seed=5, noise=True, dark_offset=64.0
)
runner = CliRunner()


def _captures(thetas: tuple[float, ...], distance: float = 1000.0) -> tuple[Capture, ...]:
    return tuple(
        Capture(i, t, 4.6 if i == 0 else 0.0, distance, Path("x"), Path("x"))
        for i, t in enumerate(thetas)
    )


@pytest.fixture(scope="module")
def glossy_rig(tmp_path_factory) -> Path:
    true = Rig.paper(_captures(TRUE_THETA))
    stated = Rig.paper(_captures(STATED_THETA))
    return simulate(true, GLOSSY, tmp_path_factory.mktemp("glossy"), OPTS, stated=stated)


# ---------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("clip", [None, 0.6])
def test_peak_column_of_a_gaussian_lobe_is_exact(clip: float | None) -> None:
    x = np.arange(80) + 0.5
    mu, sd = 37.31, 2.4
    v = 5.0 + 1000.0 * np.exp(-0.5 * ((x - mu) / sd) ** 2)
    lobe = v - 5.0
    if clip is not None:  # a clipped top (NaN) between two unclipped flanks
        lobe[lobe > clip * lobe.max()] = np.nan
        assert np.isnan(lobe).sum() >= 3
    u, width, run = peak_column(lobe)
    assert u == pytest.approx(mu, abs=1e-9)
    assert width == pytest.approx(sd, rel=1e-9)
    assert run == (0 if clip is None else np.isnan(lobe).sum())


def test_peak_column_without_a_peak_is_nan() -> None:
    assert math.isnan(peak_column(np.linspace(1.0, 2.0, 50))[0])  # the maximum at the edge
    assert math.isnan(peak_column(np.zeros(50))[0])


def test_mirror_solve_far_field_matches_the_bisector() -> None:
    """Camera 1e8 mm and lamp 1e10 mm away: theta_l = 2 alpha_n, alpha_n = asin(x / R)."""
    d, w, h = 1e8, 400, 300
    fov = math.degrees(2 * math.atan(80.0 / d))
    cap = Capture(0, 0.0, 0.0, 1e10, Path("x"), Path("x"))
    rig = Rig.paper((cap,), distance_mm=d, fov_deg=fov)
    f_px = rig.camera(w, h).f_px
    for u in (125.3, 160.0, 200.0, 231.7, 270.9):  # |theta_l| < 80 deg
        x = (u - w / 2) / f_px * d  # the ray's lateral position (parallel rays)
        expect = math.degrees(2 * math.asin(x / rig.radius_mm))
        assert mirror_theta_l(rig, cap, w, h, u, 150.0) == pytest.approx(expect, abs=1e-4)


@pytest.mark.parametrize("phi", [0.0, 4.6])
def test_mirror_solve_near_field_against_pixel_geometry(phi: float) -> None:
    """At the solved theta_l the half-vector of the independent per-pixel geometry has no
    tangential part (the mirror condition), whatever the lamp's elevation and the row."""
    w, h = 240, 180
    rig = Rig.paper(_captures((-30.0,), 700.0))
    cap = replace(rig.captures[0], phi_l_deg=phi)
    for row, col in ((30, 90), (90, 105), (150, 130), (90, 150)):
        th = mirror_theta_l(rig, cap, w, h, col + 0.5, row + 0.5)
        assert math.isfinite(th)
        lamp = replace(cap, theta_l_deg=th).light_position()
        g = pixel_geometry(rig.camera(w, h), rig.radius_mm, lamp, np.array([row]), np.array([col]))
        half = g["wi"][0] + g["wo"][0]
        assert abs(half[0] / np.linalg.norm(half)) < 1e-9


# ---------------------------------------------------------------------- render
def test_highlight_recovers_a_misstated_theta_l(glossy_rig: Path) -> None:
    rig = load_rig(glossy_rig)
    cal = calibrate_rig(rig, ("highlight",))
    for k, (truth, stated) in enumerate(zip(TRUE_THETA, STATED_THETA, strict=True)):
        e = cal.estimate(f"theta_l_highlight_deg[{k + 1}]")
        assert e.before == stated
        assert 0 < e.expanded < 0.5
        assert abs(e.after - truth) <= e.expanded, e.as_dict()
        assert abs(e.before - truth) > 3 * e.expanded, e.as_dict()
        assert cal.rig.captures[k].theta_l_deg == e.after  # no shading estimate: it is used
    est = [cal.estimate(f"theta_l_highlight_deg[{k + 1}]") for k in range(len(TRUE_THETA))]
    err = [abs(e.after - t) for e, t in zip(est, TRUE_THETA, strict=True)]
    u95 = [e.expanded for e in est]
    stat = [e.sigma_stat for e in est]
    k = int(np.argmax(err))
    print(
        f"\nhighlight: errors {min(err):.3f}-{max(err):.3f} deg, U95 {min(u95):.3f}-"
        f"{max(u95):.3f} deg, statistical sigma {min(stat):.4f}-{max(stat):.4f}; the largest"
        f" error at theta_L {TRUE_THETA[k]:g} is {err[k] / stat[k]:.1f} statistical sigma"
    )


def test_highlight_agrees_with_the_shading_estimate(glossy_rig: Path) -> None:
    cal = calibrate_rig(load_rig(glossy_rig), (*DEFAULT_FIT, "highlight"))
    rows = cal.report["highlight"]
    assert [r["capture"] for r in rows] == [1, 2, 3, 4]
    for k, r in enumerate(rows):
        sh = cal.estimate(f"theta_l_deg[{k + 1}]")
        assert r["consistent"], r
        assert abs(sh.after - TRUE_THETA[k]) <= sh.expanded
        hl = cal.estimate(f"theta_l_highlight_deg[{k + 1}]")
        comb = cal.estimate(f"theta_l_combined_deg[{k + 1}]")
        # inverse-variance mean: between the two, tighter than either, and it holds the truth
        assert min(sh.after, hl.after) <= comb.after <= max(sh.after, hl.after)
        assert comb.expanded < min(sh.expanded, hl.expanded)
        assert abs(comb.after - TRUE_THETA[k]) <= comb.expanded, comb.as_dict()
        assert r["theta_l_combined_deg"] == comb.after
        assert cal.rig.captures[k].theta_l_deg == comb.after  # the rig takes the combination
    assert not any("highlight" in w for w in cal.report["warnings"])
    diff = [r["difference"] for r in rows]
    u_diff = [r["U95_difference"] for r in rows]
    u_sh = [cal.estimate(f"theta_l_deg[{k + 1}]").expanded for k in range(len(rows))]
    print(f"\nhighlight - shading {min(diff):+.3f} to {max(diff):+.3f} deg, U95 of the"
          f" difference {min(u_diff):.3f}-{max(u_diff):.3f}, shading's U95"
          f" {min(u_sh):.3f}-{max(u_sh):.3f}")  # fmt: skip


def test_a_matte_sample_has_no_highlight(glossy_rig: Path, tmp_path: Path) -> None:
    rig = load_rig(glossy_rig)
    cap = replace(rig.captures[1], sample=rig.captures[1].white)  # the white as "sample"
    with pytest.raises(GonioError, match="no specular highlight"):
        highlight_theta_l(rig, cap)
    folder = tmp_path / "matte"
    folder.mkdir()
    for f in glossy_rig.parent.glob("*.tiff"):
        (folder / f.name).write_bytes(f.read_bytes())
    (folder / "sample_1.tiff").write_bytes((folder / "white_1.tiff").read_bytes())
    bad = folder / "rig.toml"
    bad.write_text(glossy_rig.read_text())
    out = tmp_path / "out.toml"
    res = runner.invoke(app, ["calibrate", str(bad), "--fit", "highlight", "-o", str(out)])
    assert res.exit_code == 2 and "no specular highlight" in res.output
    assert len(res.output.strip().splitlines()) == 1 and not out.exists()


def test_calibrate_cli_reports_the_highlight(glossy_rig: Path, tmp_path: Path) -> None:
    out = tmp_path / "cal.toml"
    res = runner.invoke(
        app, ["calibrate", str(glossy_rig), "--fit", "highlight", "-o", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    names = [e["name"] for e in doc["estimates"]]
    assert names == [f"theta_l_highlight_deg[{k}]" for k in (1, 2, 3, 4)]
    assert doc["highlight"][2]["U95"] > 0
    got = [c.theta_l_deg for c in load_rig(out).captures]
    assert np.allclose(got, [e["after"] for e in doc["estimates"]])


def test_a_clipped_highlight_is_bridged_by_its_flanks(tmp_path: Path) -> None:
    """The brightest pixel 30 x full scale: some 16 columns of each row clip (NaN), the fit
    rests on the flanks, and the estimate still holds the truth within its (wider) U95."""
    true = Rig.paper(_captures((-30.0,)))
    stated = Rig.paper(_captures((-31.5,)))
    opts = replace(OPTS, peak=30.0, seed=7)
    rig = load_rig(simulate(true, GLOSSY, tmp_path, opts, stated=stated))
    e = highlight_theta_l(rig, rig.captures[0])
    assert e.lobe_px > 10  # the clipped run, longer than the lobe's 3 px
    assert abs(e.theta_l_deg + 30.0) <= 2 * e.sigma < 1.5


def test_measure_calibrate_fit_highlight(glossy_rig: Path, tmp_path: Path) -> None:
    """``gonio measure --calibrate-fit highlight``: the stated lamps are 1.5 deg off; the
    calibration in the report recovers them and the table is written."""
    out = tmp_path / "al.csv"
    args = ["measure", str(glossy_rig), "-o", str(out), "--calibrate-fit", "highlight", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    got = [e["after"] for e in doc["calibration"]["estimates"]]
    assert np.allclose(got, TRUE_THETA, atol=0.1)
    assert out.exists() and doc["rows"] > 0


def test_highlight_with_lamp_distance_needs_theta_l() -> None:
    rig = Rig.paper(_captures((-30.0,)))
    with pytest.raises(GonioError, match="light_distance with theta_l"):
        calibrate_rig(rig, ("light_distance", "highlight"))
