"""The elliptical sample profile (issue 13): geometry, rig file, render, measure and plan.

Independent checks: the closed-form normal against a numerical derivative of the profile
``z(x) = b sqrt(1 - x^2 / a^2)``; the separable column geometry against the per-pixel quadric
reference; the circle limit ``a = b``; Mitsuba's own normals (AOV) on the scaled cylinder; the
measured BRDF against the BSDF's ``eval`` on a render; the planner's column counts near
grazing against the far-field closed form.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.measure.cylinder import ColumnGeometry, fit_cylinder, pixel_geometry
from gonio.measure.extract import measure_rig
from gonio.measure.plan import grazing_gain, plan_rig
from gonio.measure.rig import Capture, Rig, RigError, load_rig, rig_to_toml
from gonio.measure.simulate import Band, SimulateOptions, band_rows, bsdf_fr, simulate

AXES = (56.0, 112.0)  # b = 2a: the deep ellipse, elongated toward the camera
GOLD = {"type": "roughconductor", "material": "Au", "alpha": 0.3}
WHITE = {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.7866}}


def _caps(*thetas: float) -> tuple[Capture, ...]:
    return tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate(thetas)
    )


def _geom(axes: tuple[float, float] | None, theta: float = -30.0, w: int = 600) -> ColumnGeometry:
    rig = Rig.paper(_caps(theta))
    cam = rig.camera(w, 400)
    return ColumnGeometry.build(cam, 56.0, rig.captures[0].light_position(), axes)


def test_normal_matches_numerical_derivative_of_the_profile() -> None:
    a, b = AXES
    g = _geom(AXES)
    m = g.hit
    px, pz = g.px[m], g.pz[m]
    np.testing.assert_allclose(px**2 / a**2 + pz**2 / b**2, 1.0, atol=1e-12)
    h = 1e-5 * a
    z = lambda x: b * np.sqrt(1.0 - (x / a) ** 2)  # noqa: E731  (the front branch, z > 0)
    inner = np.abs(px) < a - 2 * h
    dzdx = (z(px[inner] + h) - z(px[inner] - h)) / (2 * h)
    n_num = np.stack([-dzdx, np.ones_like(dzdx)], 1) / np.hypot(dzdx, 1.0)[:, None]
    np.testing.assert_allclose(g.nx[m][inner], n_num[:, 0], atol=1e-7)
    np.testing.assert_allclose(g.nz[m][inner], n_num[:, 1], atol=1e-7)


@pytest.mark.parametrize("theta", [0.0, -40.0])
def test_column_geometry_matches_the_per_pixel_quadric(theta: float) -> None:
    rig = Rig.paper(_caps(theta))
    cam = rig.camera(600, 400)
    light = rig.captures[0].light_position()
    geom = ColumnGeometry.build(cam, 56.0, light, AXES)
    rows = np.array([3, 150, 399])
    cols = np.nonzero(geom.hit)[0]
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    ref = pixel_geometry(cam, 56.0, light, rr.ravel(), cc.ravel(), AXES)
    assert ref["hit"].all()
    wi = geom.local_wi(rows)[:, cols].reshape(-1, 3)
    wo = geom.local_wo(rows)[:, cols].reshape(-1, 3)
    np.testing.assert_allclose(wi, ref["wi"], atol=1e-9)
    np.testing.assert_allclose(wo, ref["wo"], atol=1e-9)
    r = geom.light_distance(rows)[:, cols].ravel()
    np.testing.assert_allclose(r, ref["r_light"], rtol=1e-12)
    assert np.array_equal(
        geom.hit, pixel_geometry(cam, 56.0, light, np.zeros(600), np.arange(600), AXES)["hit"]
    )


def test_circle_limit_and_default_circle_unchanged() -> None:
    circ = _geom(None)
    same = _geom((56.0, 56.0))
    assert np.array_equal(circ.hit, same.hit) and np.array_equal(circ.covered, same.covered)
    for k in ("s", "px", "pz", "nx", "nz"):
        np.testing.assert_allclose(getattr(same, k), getattr(circ, k), rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        same.predicted_axis_and_radius(), circ.predicted_axis_and_radius(), atol=1e-9
    )
    # the deep ellipse of the same half-width looks (almost) as wide: the near-field
    # silhouette moves by the parallax of its depth only
    deep = _geom(AXES)
    c0, r0 = deep.predicted_axis_and_radius()
    idx = np.nonzero(deep.hit)[0]
    assert abs(c0 - 300.0) < 1e-9
    assert idx[0] - 1 <= c0 - r0 - 0.5 <= idx[0] and idx[-1] <= c0 + r0 - 0.5 <= idx[-1] + 1


def test_rig_file_profile_keys_and_round_trip(tmp_path: Path) -> None:
    body = (
        '[cylinder]\nprofile = "ellipse"\nsemi_axes_mm = [56.0, 112.0]\n'
        "[camera]\ndistance_mm = 1000.0\nfov_deg = 8.5\n[white]\nreflectance = 0.7866\n"
        '[[capture]]\ntheta_l_deg = 0.0\nlight_distance_mm = 1000.0\nsample = "s.tiff"\n'
        'white = "w.tiff"\n'
    )
    p = tmp_path / "rig.toml"
    p.write_text(body)
    rig = load_rig(p, check_files=False)
    assert rig.profile == "ellipse" and rig.semi_axes_mm == AXES and rig.radius_mm == 56.0
    q = tmp_path / "again.toml"
    q.write_text(rig_to_toml(rig, tmp_path))
    assert load_rig(q, check_files=False).semi_axes_mm == AXES
    axes = "semi_axes_mm = [56.0, 112.0]\n"
    bad = [
        (axes, axes + "radius_mm = 56.0\n", "not radius_mm"),
        (axes, "semi_axes_mm = [56.0, -1]\n", "two positive lengths"),
        (axes, "semi_axes_mm = [56.0]\n", "semi_axes_mm = \\[56.0\\] must be a list of 2"),
        (axes, "", "two positive lengths"),
        ('"ellipse"', '"oval"', 'must be "circle" or "ellipse"'),
        (axes, "semi_axes_mm = [56.0, 2000.0]\n", "must exceed"),
    ]
    for old, new, msg in bad:
        p.write_text(body.replace(old, new))
        with pytest.raises(RigError, match=msg):
            load_rig(p, check_files=False)
    p.write_text(body.replace('profile = "ellipse"\n', ""))
    with pytest.raises(RigError, match='needs profile = "ellipse"'):
        load_rig(p, check_files=False)


def test_mitsuba_normals_of_the_scaled_cylinder() -> None:
    """The scaled unit cylinder that simulate renders has the ellipse's normals (AOV)."""
    from gonio.measure.simulate import _band_shape, _load_quietly, _mitsuba

    mi = _mitsuba()
    rig = Rig.paper(semi_axes_mm=(40.0, 90.0))
    shape = _band_shape(mi, rig, Band("x", {"type": "diffuse"}, -50.0, 50.0))
    T = mi.ScalarTransform4f
    scene = {
        "type": "scene",
        "integrator": {"type": "aov", "aovs": "n:sh_normal,p:position,g:geo_normal"},
        "sensor": {
            "type": "perspective",
            "fov": 8.0,
            "to_world": T().look_at(origin=[0, 0, 1000], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": 64, "height": 4, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": 1},
        },
        "c": shape,
    }
    img = np.array(mi.render(_load_quietly(mi, scene, True)), dtype=np.float64)[2]
    n, p, gn = img[:, 0:3], img[:, 3:6], img[:, 6:9]
    m = np.linalg.norm(n, axis=1) > 0.5
    assert m.sum() > 30
    np.testing.assert_allclose(p[m, 0] ** 2 / 40**2 + p[m, 2] ** 2 / 90**2, 1.0, atol=5e-5)
    g = np.stack([p[m, 0] / 40**2, 0 * p[m, 0], p[m, 2] / 90**2], 1)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    np.testing.assert_allclose(n[m], g, atol=1e-5)
    np.testing.assert_allclose(gn[m], g, atol=1e-5)


@pytest.fixture(scope="module")
def ellipse_set(tmp_path_factory) -> Path:
    rig = Rig.paper(_caps(0.0, -30.0), semi_axes_mm=AXES)
    bands = [Band("gold", GOLD, 6.0, 30.0), Band("white", WHITE, -30.0, -6.0)]
    opts = SimulateOptions(width=300, height=120, spp=16, seed=5)
    return simulate(rig, bands, tmp_path_factory.mktemp("ellipse"), opts)


def test_render_of_the_ellipse_measures_as_the_bsdf_eval(ellipse_set: Path) -> None:
    rig = load_rig(ellipse_set)
    assert rig.semi_axes_mm == AXES
    gold = Band("gold", GOLD, 6.0, 30.0)
    rig = rig.with_changes(
        captures=tuple(
            dataclasses.replace(c, sample_rows=band_rows(rig, c, gold, 300, 120))
            for c in rig.captures
        )
    )
    res = measure_rig(rig)
    t = res.table.valid_only()
    ref = bsdf_fr(GOLD, t.wi, t.wo)
    for tl in t.theta_l_values():
        m = t.theta_l == tl
        r, f = ref[m], t.rgb[m]
        ok = r > 1e-4 * r.max(axis=0)
        rel = np.abs(f[ok] / r[ok] - 1.0)
        print(f"\ntheta_L {tl:g}: median {100 * np.median(rel):.2f} %,"
              f" p90 {100 * np.percentile(rel, 90):.2f} %")  # fmt: skip
        assert np.median(rel) <= 2e-3, (tl, np.median(rel))
        assert np.percentile(rel, 90) <= 0.012, (tl, np.percentile(rel, 90))
    # the grazing columns the planner promised are measured: at theta_L = 0 (lamp at the
    # camera) more than twice the circle's columns past theta_i = 60 deg
    gain = plan_rig(rig, (), 300, 120).versus_circle
    assert gain is not None
    n_meas = int(np.sum(t.theta_i[t.theta_l == 0.0] >= 60.0))
    print(f"columns past theta_i = 60 deg at theta_L = 0: {n_meas} measured, the circle's"
          f" plan {gain['circle'][0]['columns_past_start']}")  # fmt: skip
    assert n_meas >= 0.9 * gain["ellipse"][0]["columns_past_start"]
    assert n_meas > 2 * gain["circle"][0]["columns_past_start"]
    for cap in res.captures:
        assert abs(cap.report["cylinder"]["radius_error"]) < 0.01
        assert abs(cap.report["cylinder"]["axis_error_px"]) < 0.5
    # measuring the same photographs as a circle of the same width is wrong and says so
    with pytest.raises(GonioError, match="cylinder not"):
        measure_rig(rig.with_changes(semi_axes_mm=None))


def test_silhouette_fit_finds_a_misstated_ellipse() -> None:
    """The white-profile check works for the ellipse: a 4 % wrong ``a`` is detected."""
    rig = Rig.paper(_caps(-20.0))
    cam = rig.camera(600, 400)
    light = rig.captures[0].light_position()
    rows = np.arange(150, 250)
    from gonio.measure.cylinder import predicted_white_profile

    true = ColumnGeometry.build(cam, 56.0, light, AXES)
    prof = predicted_white_profile(true, rows)
    ok = fit_cylinder(prof, true, rows)
    assert abs(ok.radius_error) < 1e-3 and abs(ok.axis_error_px) < 0.1
    wrong = ColumnGeometry.build(cam, 56.0, light, (56.0 * 1.04, 112.0))
    fit = fit_cylinder(prof, wrong, rows)
    # the stretch is not exactly 1 / 1.04 (a wider ellipse of the same depth has another
    # profile shape), but it is past the 3 % radius tolerance that measure refuses
    assert 0.03 < -fit.radius_error < 0.06


def test_plan_reports_the_grazing_gain_against_the_circle() -> None:
    rig = Rig.paper(_caps(0.0, -20.0, -40.0), semi_axes_mm=AXES)
    plan = plan_rig(rig, (), 600, 400)
    s = plan.summary()
    assert s["profile"] == "ellipse" and len(s["captures"]) == 3
    gain = s["versus_circle"]
    for e, c in zip(gain["ellipse"], gain["circle"], strict=True):
        assert e["columns_theta_r_past_start"] > 1.5 * c["columns_theta_r_past_start"]
        assert e["theta_i_max_deg"] >= c["theta_i_max_deg"]
    retro_e, retro_c = (
        gain["ellipse"][0]["columns_past_start"],
        gain["circle"][0]["columns_past_start"],
    )
    # far field, lamp at the camera: theta_i = alpha, and the columns of alpha in
    # [60, acos(min_cos)] on both sides are 2 (x(top) - x(60)) px_per_mm with x = a sin alpha
    # (circle), x = a k t / sqrt(1 + k^2 t^2), k = a / b, t = tan alpha (ellipse)
    a, b = AXES
    top, k = math.acos(rig.min_cos), a / b
    px_mm = rig.camera(600, 400).f_px / rig.distance_mm
    x_e = lambda al: a * k * math.tan(al) / math.sqrt(1 + (k * math.tan(al)) ** 2)  # noqa: E731
    n_c = 2 * a * (math.sin(top) - math.sin(math.radians(60))) * px_mm
    n_e = 2 * (x_e(top) - x_e(math.radians(60))) * px_mm
    assert retro_c == pytest.approx(n_c, rel=0.1) and retro_e == pytest.approx(n_e, rel=0.1)
    print(f"\ntheta_L = 0: {retro_e} columns past 60 deg against the circle's {retro_c}"
          f" ({retro_e / retro_c:.1f}x)")  # fmt: skip
    assert retro_e > 2 * retro_c
    assert len(plan.circle_captures) == 3
    ti = np.concatenate([c.theta_i for c in plan.captures])
    ti_c = np.concatenate([c.theta_i for c in plan.circle_captures])
    assert np.sum(ti >= 80) > 1.5 * np.sum(ti_c >= 80)
    with pytest.raises(GonioError, match="elliptical"):
        grazing_gain(Rig.paper(_caps(0.0)), 600, 400)
    assert "versus_circle" not in plan_rig(Rig.paper(_caps(0.0)), (), 600, 400).summary()


def test_calibrate_refuses_the_ellipse() -> None:
    from gonio.measure.calibrate import calibrate_rig

    with pytest.raises(GonioError, match="elliptical profile"):
        calibrate_rig(Rig.paper(_caps(0.0), semi_axes_mm=AXES))


def test_render_bands_of_the_circle_is_unchanged() -> None:
    """Default profile: the scene has no to_world on the band (the circle code path)."""
    from gonio.measure.simulate import _band_shape, _mitsuba

    shape = _band_shape(_mitsuba(), Rig.paper(), Band("w", WHITE, -1.0, 1.0))
    assert "to_world" not in shape and shape["radius"] == 56.0


def test_plan_cli_prints_the_ellipse_against_the_circle(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from gonio.cli.main import app

    caps = tuple(
        dataclasses.replace(c, sample_rows=(90, 180), white_rows=(220, 310))
        for c in _caps(0.0, -30.0)
    )
    rig_path = tmp_path / "rig.toml"
    rig_path.write_text(rig_to_toml(Rig.paper(caps, semi_axes_mm=AXES), tmp_path))
    res = CliRunner().invoke(app, ["plan", str(rig_path), "--size", "600x400"])
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.output.splitlines() if "ellipse vs circle" in ln]
    assert len(lines) == 2 and "θL 0:" in lines[0]
    assert "columns past 60°" in lines[0]
    png = tmp_path / "cov.png"
    args = ["plan", str(rig_path), "--json", "--size", "600x400", "--plot", str(png)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert png.stat().st_size > 1000
    data = json.loads(res.output)
    assert data["profile"] == "ellipse" and len(data["versus_circle"]["circle"]) == 2
    rig_path.write_text(rig_path.read_text().replace("112.0", "-112.0"))
    res = CliRunner().invoke(app, ["plan", str(rig_path), "--plot", str(tmp_path / "n.png")])
    assert res.exit_code == 2 and "semi_axes_mm" in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1 and not (tmp_path / "n.png").exists()


def test_ellipse_with_roll_distortion_and_a_finite_lamp(tmp_path: Path) -> None:
    """The real-rig effects compose with the ellipse: roll 1 deg, k1 = -0.05 and a 30 mm disc
    lamp rendered on the elliptical cylinder measure as the BSDF's eval (achieved median
    0.05 %, p90 0.24 % at 240x160); the rig without its roll or with a wrong ``b`` does
    not."""
    plastic = {
        "type": "roughplastic",
        "alpha": 0.2,
        "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.4, 0.6]},
    }
    caps = (dataclasses.replace(_caps(-30.0)[0], lamp_diameter_mm=30.0, lamp_shape="disc"),)
    true = Rig.paper(caps, semi_axes_mm=AXES, roll_deg=1.0, distortion=(-0.05, 0.0, 0.0, 0.0))
    opts = SimulateOptions(width=240, height=160, spp=8, seed=2)
    rig = load_rig(simulate(true, plastic, tmp_path, opts))
    assert rig.semi_axes_mm == AXES and rig.roll_deg == 1.0

    def errors(r: Rig) -> tuple[float, float]:
        t = measure_rig(r, check=False).table.valid_only()
        rel = np.abs(t.rgb / bsdf_fr(plastic, t.wi, t.wo) - 1.0)
        return float(np.median(rel)), float(np.percentile(rel, 90))

    med, p90 = errors(rig)
    no_roll, short_b = (
        errors(rig.with_changes(roll_deg=0.0))[0],
        errors(rig.with_changes(semi_axes_mm=(56.0, 84.0)))[0],
    )
    print(f"\nmedian {100 * med:.2f} %, p90 {100 * p90:.2f} %; without the roll"
          f" {100 * no_roll:.1f} %, b = 84 mm {100 * short_b:.1f} %")  # fmt: skip
    assert med <= 2e-3 and p90 <= 0.01, (med, p90)
    # without the roll (median 1.8 %) or with b = 84 instead of 112 mm (4.5 %) it is wrong;
    # k1 = -0.05 at this 8.5 deg field moves pixels by < 0.1 px: dropping it changes little
    assert no_roll > 10 * med and short_b > 10 * med
