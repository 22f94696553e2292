"""Eq. 7 extraction on analytic Lambertian photographs (reference per-pixel geometry):
flat grey = rho/pi, strips at different heights, exposure ratio, dark frames, clipping,
weights, bad input."""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pytest
from measure_helpers import capture_text, lambert_image

from gonio.errors import GonioError
from gonio.measure.extract import measure_images, measure_rig
from gonio.measure.images import Image, ImageError, write_tiff16
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.samples import read_table

W, H = 600, 400
RHO_W = 0.7866


def _rig() -> Rig:
    return Rig.paper(white_reflectance=(RHO_W,) * 3)


def _strip_capture(theta: float, phi: float) -> Capture:
    return Capture(
        0,
        theta,
        phi,
        1000.0,
        Path("p.tiff"),
        Path("p.tiff"),
        sample_rows=(40, 110),
        white_rows=(290, 360),
    )


@functools.cache
def _cached_photo(theta: float, phi: float, rho_s: float) -> np.ndarray:
    return lambert_image(_rig(), theta, phi, W, H, [(0, 200, rho_s), (200, H, RHO_W)])


def _photo(theta: float, phi: float, rho_s: float) -> np.ndarray:
    return _cached_photo(theta, phi, rho_s).copy()


def _image(data: np.ndarray, name: str = "p.tiff") -> Image:
    return Image(Path(name), np.round(data).clip(0, 65535).astype(np.uint16), 65535.0)


@pytest.mark.parametrize(("theta", "phi"), [(0.0, 4.6), (-40.0, 0.0), (-20.0, 3.0)])
def test_flat_grey_measures_rho_over_pi(theta: float, phi: float) -> None:
    """Sample strip above, white strip below (different heights, so different lamp distance
    and incidence): the per-pixel irradiance normalisation must give rho/pi everywhere."""
    cap = _strip_capture(theta, phi)
    img = _image(_photo(theta, phi, 0.3))
    res = measure_images(_rig(), cap, img, img)
    fr = res.table.rgb
    assert len(res.table) > 300
    np.testing.assert_allclose(fr, 0.3 / math.pi, rtol=2e-3)
    assert np.median(np.abs(fr[:, 1] * math.pi / 0.3 - 1)) < 2e-4
    # the correction matters: the plain ratio of strip means is biased by the height change
    rows_s, rows_w = np.arange(40, 110), np.arange(290, 360)
    cols = res.table.extra["column"]
    raw = img.data[..., 1].astype(float)
    naive = RHO_W / math.pi * raw[rows_s][:, cols].mean(0) / raw[rows_w][:, cols].mean(0)
    if phi != 0.0:
        assert np.median(np.abs(naive * math.pi / 0.3 - 1)) > 5 * np.median(
            np.abs(fr[:, 1] * math.pi / 0.3 - 1)
        )
    assert res.table.theta_i.max() > 80
    assert np.all(res.table.theta_l == theta)


def test_coloured_white_reflectance_per_channel() -> None:
    rig = dataclasses.replace(_rig(), white_reflectance=(0.8, 0.7866, 0.6))
    cap = _strip_capture(-30.0, 0.0)
    data = _photo(-30.0, 0.0, 0.3)
    data[200:, :, 0] *= 0.8 / RHO_W
    data[200:, :, 2] *= 0.6 / RHO_W
    img = _image(data)
    fr = measure_images(rig, cap, img, img).table.rgb
    np.testing.assert_allclose(fr, 0.3 / math.pi, rtol=3e-3)


def test_exposure_ratio_and_dark_frames() -> None:
    cap = Capture(
        0,
        -20.0,
        0.0,
        1000.0,
        Path("s.tiff"),
        Path("w.tiff"),
        sample_rows=(150, 250),
        white_rows=(150, 250),
    )
    sample = lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, 0.3)])
    white = lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, RHO_W)])
    dark = np.full((H, W, 3), 3000.0)
    s_img = _image(2.5 * sample + 3000, "s.tiff")  # sample shot at 2.5x the exposure
    w_img = _image(white + 3000, "w.tiff")
    d_img = _image(dark, "d.tiff")
    fr = measure_images(_rig(), cap, s_img, w_img, d_img, d_img, 2.5).table.rgb
    np.testing.assert_allclose(fr, 0.3 / math.pi, rtol=2e-3)
    wrong = measure_images(_rig(), cap, s_img, w_img, d_img, d_img, 1.0).table.rgb
    assert np.median(wrong) == pytest.approx(2.5 * 0.3 / math.pi, rel=3e-3)
    no_dark = measure_images(_rig(), cap, s_img, w_img, None, None, 2.5).table.rgb
    assert np.max(np.abs(no_dark * math.pi / 0.3 - 1)) > 0.02


def test_clipped_pixels_are_masked_and_counted() -> None:
    cap = _strip_capture(0.0, 4.6)
    data = _photo(0.0, 4.6, 0.3)
    data[50:60, 250:300] = 65535.0  # a clipped patch in the sample strip
    data[300:305, 100:110, 1] = 64800.0  # within the 2 % margin, one channel
    img = _image(data)
    res = measure_images(_rig(), cap, img, img)
    assert res.report["clipped_sample_pixels"] == 10 * 50
    assert res.report["clipped_white_pixels"] == 5 * 10
    np.testing.assert_allclose(res.table.rgb, 0.3 / math.pi, rtol=2e-3)
    n = dict(zip(res.table.extra["column"], res.table.extra["n_pixels"], strict=True))
    assert n[260] == 70 - 10 and n[200] == 70


def test_entirely_clipped_capture_fails() -> None:
    cap = _strip_capture(0.0, 4.6)
    data = _photo(0.0, 4.6, 0.3)
    data[:200] = 65535.0
    img = _image(data)
    with pytest.raises(GonioError, match=r"p\.tiff: capture 1 .* entirely clipped"):
        measure_images(_rig(), cap, img, img)


def test_standard_error_and_pixel_count_weight(rng: np.random.Generator) -> None:
    """With Gaussian pixel noise, (fr - truth) / SE has unit spread; weight = pixels averaged."""
    cap = _strip_capture(-30.0, 0.0)
    base = _photo(-30.0, 0.0, 0.3)
    noisy = _image(base + rng.normal(0, 150.0, base.shape))
    t = measure_images(_rig(), cap, noisy, noisy).table
    z = (t.rgb[:, 1] - 0.3 / math.pi) / t.extra["se_G"]
    assert 0.8 < np.std(z) < 1.25
    np.testing.assert_array_equal(t.weight, t.extra["n_pixels"])


def test_cylinder_not_where_the_rig_says() -> None:
    cap = _strip_capture(-30.0, 0.0)
    img = _image(np.roll(_photo(-30.0, 0.0, 0.3), 25, axis=1))
    with pytest.raises(GonioError, match=r"p\.tiff: cylinder not where .* axis at column"):
        measure_images(_rig(), cap, img, img)
    res = measure_images(_rig(), cap, img, img, check=False)
    assert res.report["cylinder"]["axis_error_px"] == pytest.approx(25, abs=1)


def test_cylinder_not_found() -> None:
    cap = _strip_capture(-30.0, 0.0)
    data = _photo(-30.0, 0.0, 0.3)
    data[200:] = 20000.0  # a flat white frame: no cylinder
    img = _image(data)
    with pytest.raises(GonioError, match="cylinder not found"):
        measure_images(_rig(), cap, img, img)


def test_measure_rig_from_files(tmp_path: Path, write_rig) -> None:
    for i, theta in enumerate((0.0, -30.0)):
        phi = 4.6 if theta == 0 else 0.0
        write_tiff16(tmp_path / f"p{i}.tiff", _image(_photo(theta, phi, 0.25)).data)
    caps = capture_text(0.0, 4.6, sample="p0.tiff", sample_rows=[40, 110], white_rows=[290, 360])
    caps += capture_text(-30.0, 0.0, sample="p1.tiff", sample_rows=[40, 110], white_rows=[290, 360])
    rig = load_rig(write_rig(caps))
    res = measure_rig(rig)
    assert res.table.theta_l_values() == [-30.0, 0.0]
    out = tmp_path / "t.csv"
    res.table.write(out)
    back = read_table(out)
    np.testing.assert_allclose(back.rgb, 0.25 / math.pi, rtol=3e-3)
    assert "out_of_plane_deg" in back.extra and back.weight is not None
    assert back.meta["captures"][1]["theta_l_deg"] == -30.0


def test_images_of_different_sizes(tmp_path: Path, write_rig) -> None:
    write_tiff16(tmp_path / "s.tiff", np.zeros((40, 60, 3), np.uint16))
    write_tiff16(tmp_path / "w.tiff", np.zeros((40, 61, 3), np.uint16))
    rig = load_rig(write_rig(capture_text(0.0, 4.6, sample="s.tiff", white="w.tiff")))
    with pytest.raises(GonioError, match=r"w\.tiff: image is 61x40 pixels but .*s\.tiff"):
        measure_rig(rig)


def test_exif_exposure_ratio_from_files(tmp_path: Path, write_rig) -> None:
    sample = lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, 0.3)])
    white = lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, RHO_W)])
    write_tiff16(tmp_path / "s.tiff", _image(4 * sample).data, exposure_time=1 / 30)
    write_tiff16(tmp_path / "w.tiff", _image(white).data, exposure_time=1 / 120)
    rig = load_rig(
        write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="w.tiff", exposure_ratio="exif"))
    )
    res = measure_rig(rig)
    assert res.captures[0].report["exposure_ratio"] == pytest.approx(4.0)
    np.testing.assert_allclose(res.table.rgb, 0.3 / math.pi, rtol=3e-3)


def test_same_input_gives_bit_identical_tables(rng: np.random.Generator) -> None:
    cap = _strip_capture(-30.0, 0.0)
    base = _photo(-30.0, 0.0, 0.3)
    noisy = _image(base + rng.normal(0, 150.0, base.shape))
    a = measure_images(_rig(), cap, noisy, noisy).table
    b = measure_images(_rig(), cap, noisy, noisy).table
    for k, v in a.columns().items():
        assert np.array_equal(v, b.columns()[k]), k


def test_float_exr_photographs(tmp_path: Path, write_rig) -> None:
    """Float EXR: no clipping level unless the rig gives [camera] saturation; an infinite
    patch in the sample strip is a broken file, refused (not counted as clipped)."""
    import OpenEXR

    sample = lambert_image(_rig(), -40.0, 0.0, W, H, [(0, H, 0.3)]).astype(np.float32) / 1e4
    white = lambert_image(_rig(), -40.0, 0.0, W, H, [(0, H, RHO_W)]).astype(np.float32) / 1e4
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for name, data in (("s.exr", sample), ("w.exr", white)):
        OpenEXR.File(header, {"RGB": data}).write(str(tmp_path / name))
    rig = load_rig(write_rig(capture_text(-40.0, 0.0, sample="s.exr", white="w.exr")))
    res = measure_rig(rig)
    np.testing.assert_allclose(res.table.rgb, 0.3 / math.pi, rtol=1e-4)
    assert res.captures[0].report["clipped_sample_pixels"] == 0
    sample[190:200, 300:310] = np.inf  # a broken patch
    OpenEXR.File(header, {"RGB": sample}).write(str(tmp_path / "s.exr"))
    with pytest.raises(GonioError, match=r"s\.exr: 100 NaN/inf pixel\(s\), 100 in the sample"):
        measure_rig(rig)


def test_a_bracket_without_exposures_or_exif_names_the_missing_key(
    tmp_path: Path, write_rig
) -> None:
    """A bracket of PNGs (no EXIF) without sample_exposures said 'exposure_ratio = "exif" but
    the file has no EXIF ExposureTime', a key the rig did not have."""
    from gonio.measure.images import write_png16

    img = _image(lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, RHO_W)])).data
    for name in ("a.png", "b.png", "w.png"):
        write_png16(tmp_path / name, img)
    rig = load_rig(write_rig(capture_text(-20.0, 0.0, sample=["a.png", "b.png"], white="w.png")))
    with pytest.raises(ImageError) as exc:
        measure_rig(rig)
    msg = str(exc.value)
    assert "a.png: sample_exposures is not given, so the bracket's exposures come from EXIF" in msg
    assert "exposure_ratio" not in msg
