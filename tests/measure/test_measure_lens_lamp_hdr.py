"""The lens, lamp and bracket models against independent checks: OpenCV's own projection
and calibration, closed-form and Monte Carlo irradiance, and a bracket of known radiance."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gonio.measure.hdr import merge_bracket
from gonio.measure.images import Image, ImageError, write_tiff16
from gonio.measure.lamp import irradiance_ratio, point_lamp_error
from gonio.measure.lens import CheckerboardError, Lens, calibrate_checkerboard
from gonio.measure.rig import Camera

cv2 = pytest.importorskip("cv2")

LENS = Lens((-0.05, 0.02, 0.001, -0.0015))


# ---------------------------------------------------------------------- lens
def test_distortion_matches_opencv_projectpoints() -> None:
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.4, 0.4, 200), rng.uniform(-0.3, 0.3, 200)
    pts = np.stack([x, y, np.ones_like(x)], axis=1)
    k = np.eye(3)
    img, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, np.array(LENS.distortion))
    xd, yd = LENS.distort(x, y)
    np.testing.assert_allclose(np.stack([xd, yd], 1), img[:, 0, :], atol=1e-12)
    xu, yu = LENS.undistort(xd, yd)
    np.testing.assert_allclose(np.stack([xu, yu], 1), np.stack([x, y], 1), atol=1e-11)


def test_roll_turns_the_image_x_axis_counter_clockwise() -> None:
    cam = Camera(width=400, height=300, f_px=2000.0, cx=200.0, cy=150.0, position=(0, 0, 1000))
    lens = Lens(roll_deg=10.0)
    a, b = lens.pixel_rays(cam, np.array([300.0]), np.array([150.0]))  # 100 px right
    # the image's x axis is the world direction (cos rho, sin rho)
    assert math.degrees(math.atan2(b[0], a[0])) == pytest.approx(10.0, abs=1e-9)
    u, v = lens.project(cam, a, b)
    assert (u[0], v[0]) == pytest.approx((300.0, 150.0), abs=1e-9)


def _board_photo(k: np.ndarray, dist: np.ndarray, rvec, tvec, size=(480, 360)) -> np.ndarray:
    """A 9 x 6 (inner corners) board of 20 mm squares seen through ``dist``, 2x2 supersampled:
    every sub-pixel is undistorted and traced to the board plane."""
    w, h = size
    s = 2
    uu, vv = np.meshgrid((np.arange(w * s) + 0.5) / s - 0.5, (np.arange(h * s) + 0.5) / s - 0.5)
    lens = Lens(tuple(float(c) for c in dist[:4]))  # distort() is checked against OpenCV
    xu, yu = lens.undistort((uu.ravel() - k[0, 2]) / k[0, 0], (vv.ravel() - k[1, 2]) / k[1, 1])
    und = np.stack([xu, yu], 1)
    rays = np.concatenate([und, np.ones((und.shape[0], 1))], 1)
    rot, _ = cv2.Rodrigues(np.asarray(rvec, float))
    n, t = rot[:, 2], np.asarray(tvec, float)
    lam = (n @ t) / (rays @ n)
    local = (rays * lam[:, None] - t) @ rot  # board coordinates (mm)
    sq = np.floor(local[:, 0] / 20.0) + np.floor(local[:, 1] / 20.0)
    inside = (local[:, 0] > -20) & (local[:, 0] < 180) & (local[:, 1] > -20) & (local[:, 1] < 120)
    val = np.where(inside, np.where(sq % 2 == 0, 0.1, 0.9), 0.9)
    g = val.reshape(h * s, w * s).reshape(h, s, w, s).mean(axis=(1, 3))
    return np.repeat((g * 60000)[..., None], 3, axis=2).astype(np.uint16)


def test_checkerboard_calibration_recovers_the_distortion(tmp_path: Path) -> None:
    k = np.array([[700.0, 0, 239.5], [0, 700.0, 179.5], [0, 0, 1]])
    dist = np.array([-0.05, 0.0, 0.0, 0.0, 0.0])
    poses = [
        ((0.1, -0.2, 0.05), (-80, -60, 420)),
        ((-0.25, 0.15, -0.1), (-90, -50, 450)),
        ((0.3, 0.2, 0.2), (-70, -80, 480)),
        ((-0.1, -0.3, 0.3), (-100, -40, 430)),
    ]
    paths = []
    for i, (r, t) in enumerate(poses):
        p = tmp_path / f"board_{i}.tiff"
        write_tiff16(p, _board_photo(k, dist, r, t))
        paths.append(p)
    res = calibrate_checkerboard(paths, (9, 6), 20.0)
    assert res["rms_px"] < 0.2
    assert res["distortion"][0] == pytest.approx(-0.05, abs=0.01)
    assert res["f_px"] == pytest.approx(700.0, rel=0.01)
    # OpenCV's 239.5 (pixel centres at integers) is gonio's 240; four views fix it to a few px
    assert res["principal_point_px"][0] == pytest.approx(240.0, abs=5.0)


def test_checkerboard_not_found_names_the_file(tmp_path: Path) -> None:
    p = tmp_path / "blank.tiff"
    write_tiff16(p, np.full((120, 160, 3), 3000, np.uint16))
    with pytest.raises(CheckerboardError, match=r"blank\.tiff: checkerboard of 9x6"):
        calibrate_checkerboard([p], (9, 6))


# ---------------------------------------------------------------------- lamp
def test_disc_lamp_on_axis_closed_form() -> None:
    """On the axis of a Lambertian disc: E = L pi a^2 / (d^2 + a^2), so E / E_pt =
    d^2 / (d^2 + a^2)."""
    d, diam = 200.0, 120.0
    ratio = irradiance_ratio("disc", diam, np.array([0, 0, d]), np.zeros((1, 3)), [[0, 0, 1.0]])
    assert ratio[0] == pytest.approx(d * d / (d * d + (diam / 2) ** 2), rel=1e-6)


def test_sphere_lamp_is_a_point_above_the_horizon_and_matches_monte_carlo_below() -> None:
    """A uniform sphere fully above the horizon gives exactly the point's irradiance; near the
    terminator the cone quadrature must match a Monte Carlo over the sphere's surface."""
    a, dist = 30.0, 200.0
    centre = np.array([0.0, 0.0, dist])
    ti = np.radians([0.0, 60.0, 80.0, 89.0, 92.0, 95.0])
    normals = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)], 1)
    ratio = irradiance_ratio("sphere", 2 * a, centre, np.zeros((ti.size, 3)), normals)
    np.testing.assert_allclose(ratio[:3], 1.0, atol=1e-12)
    rng = np.random.default_rng(1)
    s = rng.normal(size=(400_000, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    q = centre + a * s  # points on the sphere, normals s
    v = -q  # from the surface point to P = 0
    dd = np.linalg.norm(v, axis=1)
    cos_e = np.maximum(np.einsum("ij,ij->i", s, v) / dd, 0.0)
    area = 4 * math.pi * a * a
    radiance = 1.0 / (math.pi * a * a)  # I = 1
    for t, n, r in zip(ti[3:], normals[3:], ratio[3:], strict=True):
        cos_p = np.maximum((q @ n) / dd, 0.0)
        e = radiance * area * np.mean(cos_p * cos_e / dd**2)
        e_pt = max(math.cos(t), 1e-6) / dist**2
        assert r * e_pt == pytest.approx(
            e, rel=0.01, abs=2e-3 * radiance * math.pi * (a / dist) ** 2
        )


def test_point_lamp_error_reports_the_grazing_limit() -> None:
    """Paper rig: a 30 mm sphere at 1 m errs by > 1 % only within its half-angle (0.86 deg)
    of the terminator."""
    ti = np.radians(np.linspace(0, 89.9, 900))
    normals = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)], 1)
    rep = point_lamp_error(
        "sphere", 30.0, np.array([0, 0, 1000.0]), np.zeros((ti.size, 3)), normals, np.cos(ti)
    )
    print(f"\npoint lamp errs > 1 % from theta_i = {rep['theta_i_over_tol_deg']:.1f} deg")
    # within the half-angle of 90 deg (the bound was 89 deg minus it, 1.86 deg from 90)
    assert 90.0 - math.degrees(math.asin(0.015)) < rep["theta_i_over_tol_deg"] < 89.9


# ---------------------------------------------------------------------- HDR
def _frame(x: np.ndarray, t: float, rng: np.random.Generator, name: str) -> Image:
    counts = rng.poisson(x * t) + rng.normal(0, 3.0, x.shape)
    return Image(Path(name), np.clip(np.round(counts), 0, 65535), 65535.0, exposure=t)


def test_bracket_merge_is_unbiased_across_the_clip_level() -> None:
    """Radiance from 200 to 60000 counts of the long frame / 16: the merge of x1 and x16
    frames must be unbiased everywhere, including just below the long frame's clip level,
    and use the long frame where it is not clipped."""
    rng = np.random.default_rng(5)
    levels = np.geomspace(200.0, 60000.0, 40) / 16.0
    x = np.repeat(levels[None, :, None], 4000, axis=0) * np.ones((1, 1, 3))
    merged = merge_bracket([_frame(x, 1.0, rng, "a"), _frame(x, 16.0, rng, "b")], [1.0, 16.0])
    m = merged.data.astype(np.float64)
    bias = m.mean(axis=(0, 2)) / levels - 1.0
    se = m.std(axis=(0, 2)) / np.sqrt(m.shape[0] * 3) / levels
    assert np.all(np.abs(bias) < 4 * se + 1e-4), np.c_[levels, bias, se]
    # the noise where the long frame is usable is the long frame's, not the short one's
    low = m[:, 0, 1]
    assert low.std() < 0.5 * math.sqrt(levels[0] + 9.0)


def test_bracket_frames_of_different_size_are_an_error() -> None:
    a = Image(Path("a.tiff"), np.zeros((10, 12, 3)), 65535.0)
    b = Image(Path("b.tiff"), np.zeros((10, 14, 3)), 65535.0)
    with pytest.raises(ImageError, match=r"b\.tiff: bracket frame is 14x10 pixels but a\.tiff"):
        merge_bracket([a, b], [1.0, 4.0])


def test_bracket_dark_frame_and_depths_must_match_the_frames() -> None:
    """A dark frame of another size was a raw numpy broadcast error, and a dark frame or a
    frame of another bit depth was merged silently (an 8-bit frame in a 16-bit bracket put
    fr off by up to 100 %)."""
    rng = np.random.default_rng(2)
    x = np.full((30, 40, 3), 500.0)
    a, b = _frame(x, 1.0, rng, "a.tiff"), _frame(x, 4.0, rng, "b.tiff")
    a.data, b.data = a.data.astype(np.uint16), b.data.astype(np.uint16)
    small = Image(Path("d.tiff"), np.zeros((30, 38, 3), np.uint16), 65535.0)
    with pytest.raises(ImageError, match=r"d\.tiff: dark frame is 38x30 pixels but a\.tiff"):
        merge_bracket([a, b], [1.0, 4.0], small)
    dark8 = Image(Path("d8.tiff"), np.zeros((30, 40, 3), np.uint8), 255.0)
    with pytest.raises(ImageError, match=r"d8\.tiff: dark frame depth uint8 differs"):
        merge_bracket([a, b], [1.0, 4.0], dark8)
    b8 = Image(Path("b8.tiff"), (b.data // 257).astype(np.uint8), 255.0)
    with pytest.raises(ImageError, match=r"b8\.tiff: bracket frame depth uint8 differs"):
        merge_bracket([a, b8], [1.0, 4.0])


def test_a_merged_bracket_has_its_frames_depth() -> None:
    """A sample bracket with a single white photograph (what the clipped-sample warning
    advises) was refused: the merge's float32 'differs' from the white's uint16, although
    the merge is in the first frame's counts."""
    from gonio.measure.images import bit_depth
    from gonio.measure.photo_checks import same_depth

    rng = np.random.default_rng(3)
    x = np.full((30, 40, 3), 500.0)
    frames = [_frame(x, t, rng, f"{t}.tiff") for t in (1.0, 4.0)]
    for f in frames:
        f.data = f.data.astype(np.uint16)
    merged = merge_bracket(frames, [1.0, 4.0])
    assert bit_depth(merged) == "uint16"
    white = Image(Path("w.tiff"), frames[0].data.copy(), 65535.0)
    same_depth(merged, white, None, None)  # no error


def test_bracket_exposures_must_agree_with_the_pixels() -> None:
    """Exposures in the wrong order, or wrong, were merged silently (stated 1, 4 for a x1/x16
    bracket: fr up to 13 % off, exit 0)."""
    rng = np.random.default_rng(4)
    x = np.repeat(np.geomspace(50.0, 30000.0, 60)[None, :, None], 50, axis=0) * np.ones(3)
    frames = [_frame(x, 1.0, rng, "x1.tiff"), _frame(x, 16.0, rng, "x16.tiff")]
    merge_bracket(frames, [1.0, 16.0])  # right: no error
    merge_bracket(frames, [1.0, 14.0])  # nominal vs real shutter times: within tolerance
    brighter = r"x16\.tiff: bracket frame is 1[56][.\d]*x as bright as x1"
    with pytest.raises(ImageError, match=brighter):
        merge_bracket(frames, [1.0, 4.0])
    with pytest.raises(ImageError, match=r"x16\.tiff: bracket frame is clipped in \d+ pixels"):
        merge_bracket(frames, [16.0, 1.0])


def test_a_float_bracket_needs_a_clip_level() -> None:
    """EXR frames have no clip level, so a clipped plateau of the long frame was merged as a
    measurement (an EXR x1/x16 bracket: 'cylinder not where the rig says'); with the rig's
    saturation the clipped pixels are dropped."""
    rng = np.random.default_rng(6)
    x = np.repeat(np.geomspace(200.0, 60000.0, 40)[None, :, None], 200, axis=0) / 16.0 * np.ones(3)
    frames = [_frame(x, t, rng, f"x{t:g}.exr") for t in (1.0, 16.0)]
    for f in frames:
        f.data, f.saturation = f.data.astype(np.float32), None
    with pytest.raises(ImageError, match=r"x1\.exr: a bracket frame with no clip level"):
        merge_bracket(frames, [1.0, 16.0])
    for f in frames:
        f.saturation = 65535.0  # [camera] saturation
    m = merge_bracket(frames, [1.0, 16.0]).data.mean(axis=(0, 2))
    np.testing.assert_allclose(m, x[0, :, 0], rtol=0.02)


# ---------------------------------------------------------------------- bad input (CLI)
def test_cli_bad_rigs_exit_2_one_line_nothing_written(tmp_path: Path, write_rig) -> None:
    from measure_helpers import capture_text
    from typer.testing import CliRunner

    from gonio.cli.main import app

    write_tiff16(tmp_path / "a.tiff", np.full((40, 60, 3), 100, np.uint16))
    write_tiff16(tmp_path / "b.tiff", np.full((40, 64, 3), 100, np.uint16))
    write_tiff16(tmp_path / "c.tiff", np.full((40, 60, 3), 100, np.uint16))
    lamp = capture_text(-30.0, 0.0, sample="a.tiff", white="c.tiff") + "lamp_diameter_mm = 1500.0\n"
    bracket = capture_text(-30.0, 0.0, sample="c.tiff", white_exposures=[1.0, 4.0]).replace(
        "light_distance_mm", 'white = ["a.tiff", "b.tiff"]\nlight_distance_mm'
    )
    cases = {
        "lamp.toml": (lamp, "lamp_diameter_mm = 1500 must be >= 0 and smaller"),
        "bracket.toml": (bracket, "bracket frame is 64x40 pixels"),
    }
    for name, (text, msg) in cases.items():
        rig = write_rig(text, name=name)
        out = tmp_path / f"{name}.csv"
        for cmd in (["measure", str(rig), "-o", str(out)], ["calibrate", str(rig)]):
            res = CliRunner().invoke(app, cmd)
            assert res.exit_code == 2, (name, res.output)
            assert msg in " ".join(res.output.split()), res.output
            assert not out.exists() and not rig.with_name(rig.stem + ".calibrated.toml").exists()
    rig = write_rig(capture_text(-30.0, 0.0, sample="a.tiff", white="c.tiff"), name="s.toml")
    for bad in ("1", "1,-4", "1,x"):
        res = CliRunner().invoke(
            app,
            [
                "simulate",
                str(rig),
                "-m",
                '{"type": "diffuse"}',
                "-o",
                str(tmp_path / "sim"),
                "--brackets",
                bad,
            ],
        )
        assert res.exit_code == 2 and "--brackets" in res.output, res.output
        assert not (tmp_path / "sim").exists()


# ---------------------------------------------------------------------- flat field (render)
def test_flat_field_frame_instead_of_the_polynomial(tmp_path: Path) -> None:
    """A render with 20 % corner vignetting and a flat-field frame; the rig file states only
    the flat field. Measured fr against the BSDF's eval, with and without the frame."""
    from gonio.measure.extract import measure_rig
    from gonio.measure.rig import Capture, Rig, load_rig
    from gonio.measure.simulate import SimulateOptions, bsdf_fr, simulate

    plastic = {
        "type": "roughplastic",
        "alpha": 0.2,
        "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.4, 0.6]},
    }
    caps = (Capture(0, -30.0, 0.0, 1000.0, Path("x"), Path("x")),)
    true = Rig.paper(caps).with_changes(vignetting=(-0.2,), roll_deg=2.0)
    stated = Rig.paper(caps).with_changes(roll_deg=2.0)
    opts = SimulateOptions(width=400, height=300, spp=8, seed=6, flat_field=True)
    rig = load_rig(simulate(true, plastic, tmp_path, opts, stated=stated))
    assert rig.flat_field is not None and not rig.vignetting

    def median_error(r: Rig) -> float:
        t = measure_rig(r).table.valid_only()
        return float(np.median(np.abs(t.rgb / bsdf_fr(plastic, t.wi, t.wo) - 1.0)))

    framed, bare = median_error(rig), median_error(rig.with_changes(flat_field=None))
    print(f"\nmedian error with the frame {100 * framed:.3f} %, without {100 * bare:.3f} %")
    assert framed < 3e-4  # measured 0.008 %
    # the roll tilts the strips, so without the frame the fall-off no longer cancels
    assert bare > 10 * framed  # measured 0.118 %, 15x
