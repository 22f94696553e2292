"""The optional self-calibration fits ``principal_point_x`` and ``radius`` (issue 13).

One small Mitsuba render (300x200, two captures, shot and read noise) of the paper's rig
whose camera has its principal point 6 px right of the image centre. Two rig files describe
it: one that does not state the principal point (so gonio assumes the centre), and one that
states it but gives the cylinder radius 2 % too large. ``gonio calibrate --fit`` with the
optional quantity (instead of offset_x, resp. distance) must recover the render's value
within its U95, with the rig file's value outside it. The truth is the render's own camera
and cylinder, not gonio's model of the white.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.measure.rig import Capture, Rig, load_rig, rig_to_toml
from gonio.measure.simulate import SimulateOptions, simulate

W, H = 300, 200
PP_SHIFT_PX = 6.0  # the render's principal point: (W / 2 + 6, H / 2)
RADIUS_MM = 56.0
OPTS = SimulateOptions(width=W, height=H, spp=4, seed=5, noise=True, dark_offset=64.0)
WHITE = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.8, 0.8, 0.8]}}
runner = CliRunner()


@pytest.fixture(scope="module")
def render(tmp_path_factory) -> tuple[Path, Rig]:
    """The rendered rig file (principal point not stated) and the true rig."""
    caps = tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate((0.0, -30.0))
    )
    true = Rig.paper(caps).with_changes(principal_point_px=(W / 2 + PP_SHIFT_PX, H / 2))
    stated = true.with_changes(principal_point_px=None)
    path = simulate(true, WHITE, tmp_path_factory.mktemp("pp"), OPTS, stated=stated)
    return path, true


def _calibrate(rig_file: Path, fit: str, out: Path) -> dict:
    res = runner.invoke(app, ["calibrate", str(rig_file), "--fit", fit, "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    # the white fits to about its noise (capture 2's lit misfit is ~1.6 x the row-to-row
    # noise at this size, with or without the shift: a small-render effect, not the fit)
    assert max(report["rms_after"]) < 0.02, report["rms_after"]
    return {e["name"]: e for e in report["estimates"]}


def test_calibrate_recovers_an_unstated_principal_point(render, tmp_path: Path) -> None:
    path, true = render
    assert load_rig(path).principal_point_px is None  # the file assumes the image centre
    fit = "roll,distance,principal_point_x,theta_l,light_distance"
    est = _calibrate(path, fit, tmp_path / "c.toml")
    assert "offset_x_mm" not in est
    pp = est["principal_point_x_px"]
    truth = W / 2 + PP_SHIFT_PX
    assert pp["before"] == W / 2
    assert abs(pp["after"] - truth) <= pp["U95"], pp
    assert abs(pp["before"] - truth) > 2 * pp["U95"], pp
    d = est["distance_mm"]  # stated right: must stay right
    print(f"\nprincipal point {pp['after']:.3f} +- {pp['U95']:.3f} px (truth {truth:g}),"
          f" distance {d['after']:.3f} +- {d['U95']:.2f} mm")  # fmt: skip
    assert abs(d["after"] - true.distance_mm) <= d["U95"], d
    cal = load_rig(tmp_path / "c.toml")  # the written rig carries it; the offset is untouched
    assert cal.principal_point_px == pytest.approx((pp["after"], H / 2), abs=1e-9)
    assert cal.camera_offset_mm == (0.0, 0.0)


def test_calibrate_recovers_a_misstated_radius(render, tmp_path: Path) -> None:
    path, true = render
    wrong = load_rig(path).with_changes(
        principal_point_px=true.principal_point_px, radius_mm=1.02 * RADIUS_MM
    )
    rig_file = path.parent / "radius_off.toml"
    rig_file.write_text(rig_to_toml(wrong, path.parent))
    est = _calibrate(rig_file, "roll,radius,offset_x,theta_l,light_distance", tmp_path / "c.toml")
    assert "distance_mm" not in est
    r = est["radius_mm"]
    assert r["before"] == pytest.approx(1.02 * RADIUS_MM)
    assert abs(r["after"] - RADIUS_MM) <= r["U95"], r
    assert abs(r["before"] - RADIUS_MM) > 2 * r["U95"], r
    print(f"\nradius {r['after']:.4f} +- {r['U95']:.4f} mm (truth {RADIUS_MM:g})")
    off = est["offset_x_mm"]  # stated right (0): must stay right
    assert abs(off["after"]) <= off["U95"], off
    assert load_rig(tmp_path / "c.toml").radius_mm == pytest.approx(r["after"], abs=1e-9)


def test_the_shift_fitted_as_an_offset_biases_theta_l(render, tmp_path: Path) -> None:
    """The same photographs with ``offset_x`` in place of ``principal_point_x``: the fit puts
    the 6 px shift into a lateral offset of the cylinder and biases the lamps' theta_L, so the
    two are told apart through the lamp geometry (docs/rig.md quotes the printed figures)."""
    path, true = render
    est = _calibrate(path, "roll,distance,offset_x,theta_l,light_distance", tmp_path / "c.toml")
    off = est["offset_x_mm"]
    tl = [e for name, e in est.items() if name.startswith("theta_l")]
    bias = max(abs(e["after"] - c.theta_l_deg) for e, c in zip(tl, true.captures, strict=True))
    print(f"\noffset {off['after']:.2f} +- {off['U95']:.2f} mm, theta_L biased by {bias:.3f} deg")
    assert abs(off["after"]) > 2 * off["U95"], off  # the shift went into the offset ...
    assert bias > max(e["U95"] for e in tl), (bias, tl)  # ... and moved theta_L beyond its U95
