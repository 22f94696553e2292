"""Photographs that must not be measured quietly: monochrome, NaN/inf, an overexposed
white; the warning for a clipped specular peak; errors that name the capture."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import tifffile
from measure_helpers import RIG_TEXT, capture_text, lambert_image
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.measure.extract import measure_images, measure_rig
from gonio.measure.images import Image, ImageError, write_tiff16
from gonio.measure.rig import Capture, Rig, load_rig

W, H = 600, 400
RHO_W = 0.7866
ROWS = {"sample_rows": [40, 110], "white_rows": [290, 360]}


def _rig() -> Rig:
    return Rig.paper(white_reflectance=(RHO_W,) * 3)


def _photo(theta: float = -20.0, rho_s: float = 0.3) -> np.ndarray:
    """Sample strip (rows < 200) above the white, as counts (H, W, 3)."""
    return lambert_image(_rig(), theta, 0.0, W, H, [(0, 200, rho_s), (200, H, RHO_W)])


def _image(data: np.ndarray, saturation: float = 65535.0) -> Image:
    return Image(Path("p.tiff"), np.round(data).clip(0, 65535).astype(np.uint16), saturation)


def _capture(theta: float = -20.0) -> Capture:
    p = Path("p.tiff")
    return Capture(0, theta, 0.0, 1000.0, p, p, sample_rows=(40, 110), white_rows=(290, 360))


def _files(tmp_path: Path, write_rig, data: np.ndarray, theta: float = -20.0) -> Rig:
    tifffile.imwrite(tmp_path / "p.tiff", data, photometric="rgb" if data.ndim == 3 else None)
    return load_rig(write_rig(capture_text(theta, 0.0, sample="p.tiff", **ROWS)))


def test_a_monochrome_photograph_is_refused(tmp_path: Path, write_rig) -> None:
    """The red channel alone was read as grey (R = G = B): gonio has no monochrome mode."""
    rgb = _photo()
    rgb[:200] *= np.array([1.0, 0.7, 0.3])  # a coloured sample over the grey white
    rgb = np.round(rgb).astype(np.uint16)
    rig = _files(tmp_path, write_rig, rgb[..., 0])
    with pytest.raises(ImageError, match=r"capture 1 \(theta_l -20\): .*p\.tiff: a 1-channel"):
        measure_rig(rig)
    tifffile.imwrite(tmp_path / "p.tiff", rgb, photometric="rgb")
    fr = measure_rig(rig).table.rgb
    np.testing.assert_allclose(np.median(fr, axis=0) / np.median(fr[:, 0]), [1, 0.7, 0.3], 2e-3)


def test_nan_pixels_are_refused_not_counted_as_clipped(tmp_path: Path, write_rig, caplog) -> None:
    data = _photo().astype(np.float32)
    data[50:60, 100:200] = np.nan  # in the sample strip
    data[300:305, 100:200] = np.inf  # in the white strip
    rig = _files(tmp_path, write_rig, data)
    with pytest.raises(ImageError, match=r"p\.tiff: 1500 NaN/inf .* 1000 in the sample strip"):
        measure_rig(rig)
    data = _photo().astype(np.float32)
    data[150:160, 100:200] = np.nan  # between the strips: not used
    rig = _files(tmp_path, write_rig, data)
    with caplog.at_level(logging.WARNING, logger="gonio"):
        res = measure_rig(rig)
    assert res.captures[0].report["clipped_sample_pixels"] == 0
    assert "1000 NaN/inf pixel(s) outside the sample and white strips" in caplog.text


def test_an_overexposed_white_is_called_clipped(caplog) -> None:
    """28 % of the white at full scale was 'cylinder not found (relative rms 0.7)'."""
    cap = _capture()
    over = _image(_photo() * 3.0)
    for img in (over, _image(np.full((H, W, 3), 65535.0)), _image(_photo(), saturation=10.0)):
        with pytest.raises(GonioError, match=r"p\.tiff: the white strip is clipped in \d+ of"):
            measure_images(_rig(), cap, img, img)
    with pytest.raises(GonioError, match=r"at or above 9\.8: saturation 10 .*lower the exposure"):
        measure_images(_rig(), cap, img, img)
    # a few clipped pixels: measured with a warning; with a white that is not the cylinder's,
    # "cylinder not found" also names them
    data = _photo()
    data[300:302, 290:300] = 65535.0
    with caplog.at_level(logging.WARNING, logger="gonio"):
        res = measure_images(_rig(), cap, _image(data), _image(data))
    assert res.report["clipped_white_pixels"] == 20
    assert "20 clipped white pixel(s)" in caplog.text
    data[200:] = 20000.0
    data[300:302, 290:300] = 65535.0
    with pytest.raises(GonioError, match=r"cylinder not found: .*; also, the white strip is"):
        measure_images(_rig(), cap, _image(data), _image(data))


def test_a_clipped_highlight_warns(caplog) -> None:
    """Clipped sample columns were dropped with only a count in the table's meta."""
    cap = _capture()
    data = _photo()
    data[40:110, 250:260] = 65535.0  # every row of 10 columns: lost
    data[40:45, 270:280] = 65535.0  # 5 rows of 10 more: averaged over the others
    with caplog.at_level(logging.WARNING, logger="gonio"):
        res = measure_images(_rig(), cap, _image(data), _image(data))
    assert 250 not in res.table.extra["column"] and 275 in res.table.extra["column"]
    (msg,) = [r.getMessage() for r in caplog.records]
    assert msg.startswith("capture 1 (theta_l -20): p.tiff: 750 clipped sample pixel(s)")
    assert "10 column(s) lost from the table, 10 averaged over their unclipped rows" in msg
    assert "miss the specular peak" in msg and "HDR bracket" in msg
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_images(_rig(), cap, _image(_photo()), _image(_photo()))
    assert not caplog.records


def test_unreadable_image_in_measure_names_file_and_capture(tmp_path: Path, write_rig) -> None:
    """One line on stderr (tifffile's own log record is not printed) with the capture."""
    good = _photo()
    write_tiff16(tmp_path / "a.tiff", good)
    (tmp_path / "b.tiff").write_bytes(b"II*\x00garbage")
    caps = capture_text(-20.0, 0.0, sample="a.tiff", **ROWS)
    caps += capture_text(-30.0, 0.0, sample="b.tiff", **ROWS)
    rig = write_rig(caps)
    r = CliRunner().invoke(app, ["measure", str(rig), "-o", str(tmp_path / "t.csv")])
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "capture 2 (theta_l -30): " in lines[0] and "b.tiff: cannot read image" in lines[0]
    assert not (tmp_path / "t.csv").exists()


def test_cylinder_not_found_names_the_capture(tmp_path: Path, write_rig) -> None:
    """A capture pointing at another capture's photograph (as gonio plan -o wrote them) was
    blamed on the file alone, with no capture number."""
    write_tiff16(tmp_path / "a.tiff", _photo())
    caps = capture_text(-20.0, 0.0, sample="a.tiff", **ROWS)
    caps += capture_text(-99.96, 0.0, sample="a.tiff", **ROWS)
    rig = load_rig(write_rig(caps))
    with pytest.raises(GonioError, match=r"^capture 2 \(theta_l -99\.96\): .*a\.tiff: cylinder"):
        measure_rig(rig)


def test_a_dark_frame_brighter_than_the_photograph_is_refused(tmp_path: Path, write_rig) -> None:
    """A dark frame 8x too bright (another exposure or ISO) was subtracted silently: fr was
    biased by up to 25 % in the dim columns (exit 0). The right dark frame measures."""
    rng = np.random.default_rng(7)
    photo = np.round(_photo() + 64.0 + rng.normal(0.0, 3.0, (H, W, 3))).astype(np.uint16)
    tifffile.imwrite(tmp_path / "p.tiff", photo, photometric="rgb")
    dark = np.round(64.0 + rng.normal(0.0, 3.0, (H, W, 3))).clip(0).astype(np.uint16)
    tifffile.imwrite(tmp_path / "d.tiff", dark, photometric="rgb")
    rig = load_rig(write_rig(capture_text(-20.0, 0.0, sample="p.tiff", dark="d.tiff", **ROWS)))
    fr = measure_rig(rig).table.rgb
    lit = fr[:, 1] > 0.2 * fr[:, 1].max()
    np.testing.assert_allclose(np.median(fr[lit], axis=0), 0.3 / np.pi, rtol=2e-3)
    tifffile.imwrite(tmp_path / "d.tiff", dark * 8, photometric="rgb")
    with pytest.raises(ImageError, match=r"d\.tiff: dark frame is brighter than .*p\.tiff in"):
        measure_rig(rig)


def test_a_12_bit_camera_in_a_16_bit_file_is_told_its_clip_level(tmp_path: Path, write_rig) -> None:
    """A 12-bit camera's 16-bit TIFF clips at 4095, but clipping was judged at 65535: the
    clipped highlight was measured as data (exit 0, no warning). With [camera] saturation =
    4095 the clipped pixels are dropped with the usual warning."""
    data = _photo()
    data *= 4000.0 / data.max()  # a 12-bit camera
    data[40:110, 250:260] = 4095.0  # a clipped highlight in the sample strip
    rig = _files(tmp_path, write_rig, np.round(data).astype(np.uint16))
    with pytest.raises(ImageError, match=r"p\.tiff: 700 pixels of the strips sit at 4095 = 2\^12"):
        measure_rig(rig)
    rig = load_rig(
        write_rig(
            capture_text(-20.0, 0.0, sample="p.tiff", **ROWS),
            RIG_TEXT.replace("fov_deg = 8.5", "fov_deg = 8.5\nsaturation = 4095"),
        )
    )
    res = measure_rig(rig)
    assert res.captures[0].report["clipped_sample_pixels"] == 700


def test_a_photograph_stored_upside_down_is_turned_by_its_orientation_tag(
    tmp_path: Path, write_rig
) -> None:
    """A camera mounted upside down stores its pixels rotated by 180 degrees and says so with
    Orientation = 3. The tag was ignored: sample and white strips swapped places, left and
    right too: 'cylinder not where the rig says' here, and at theta_l = 0 (symmetric) fr 1.4x
    to 5.8x too high with exit 0. Turned, it measures like the upright one."""
    upright = np.round(_photo()).astype(np.uint16)
    rig = _files(tmp_path, write_rig, upright)
    want = measure_rig(rig).table.rgb
    stored = np.ascontiguousarray(upright[::-1, ::-1])
    tifffile.imwrite(tmp_path / "p.tiff", stored, photometric="rgb", extratags=[(274, "H", 1, 3)])
    np.testing.assert_array_equal(measure_rig(rig).table.rgb, want)
    # the other orientations, as EXIF defines them (row 0 / column 0 of the stored image)
    from gonio.measure.images import read_image

    a = np.arange(2 * 3 * 3, dtype=np.uint16).reshape(2, 3, 3)
    turned = {2: a[:, ::-1], 4: a[::-1], 5: a.swapaxes(0, 1), 6: np.rot90(a, -1)}
    turned |= {7: a.swapaxes(0, 1)[::-1, ::-1], 8: np.rot90(a, 1)}
    for o, view in turned.items():
        tifffile.imwrite(tmp_path / "o.tiff", a, photometric="rgb", extratags=[(274, "H", 1, o)])
        np.testing.assert_array_equal(read_image(tmp_path / "o.tiff").data, view)


def test_captures_that_disagree_at_the_same_half_angle_warn(
    tmp_path: Path, write_rig, caplog
) -> None:
    """A photograph flipped upside down in an editor (no Orientation tag) swaps the sample
    and white strips: at theta_l = 0 nothing else shows it, and fr came out 1.4x to 5.8x too
    high with exit 0. Neighbouring captures then disagree at the same theta_h (here 0.145x)."""
    caps = ""
    for i, theta in enumerate((-20.0, -30.0)):
        photo = np.round(_photo(theta)).astype(np.uint16)
        tifffile.imwrite(tmp_path / f"p{i}.tiff", photo, photometric="rgb")
        caps += capture_text(theta, 0.0, sample=f"p{i}.tiff", **ROWS)
    rig = load_rig(write_rig(caps))
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_rig(rig)
    assert not caplog.records
    flipped = np.ascontiguousarray(tifffile.imread(tmp_path / "p1.tiff")[::-1])
    tifffile.imwrite(tmp_path / "p1.tiff", flipped, photometric="rgb")
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_rig(rig)
    (msg,) = [r.getMessage() for r in caplog.records]
    assert msg.startswith("capture 2 (theta_l -30) and capture 1 (theta_l -20) disagree")
    assert "fr_G of the second is 0.145x the first's" in msg and "a photograph flipped" in msg


def test_a_sample_photograph_of_another_capture_warns(tmp_path: Path, write_rig, caplog) -> None:
    """Separate photographs: the sample of theta_l -30 given for the capture at -20. The
    white is right, so the cylinder is found, and the median fr_G at the same theta_h moves
    little; the columns near the terminator are off by far more than the factor 2."""
    caps = ""
    for i, theta in enumerate((-20.0, -30.0, -40.0)):
        for name, rho in (("s", 0.3), ("w", RHO_W)):
            photo = lambert_image(_rig(), theta, 0.0, W, H, [(0, H, rho)])
            tifffile.imwrite(tmp_path / f"{name}{i}.tiff", _image(photo).data, photometric="rgb")
        caps += capture_text(theta, 0.0, sample=f"s{i}.tiff", white=f"w{i}.tiff")
    rig = load_rig(write_rig(caps))
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_rig(rig)
    assert not caplog.records
    (tmp_path / "s0.tiff").write_bytes((tmp_path / "s1.tiff").read_bytes())
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_rig(rig)
    (msg,) = [r.getMessage() for r in caplog.records]
    assert msg.startswith("capture 2 (theta_l -30) and capture 1 (theta_l -20) disagree")
    assert "is 0.793x the first's (median over 35 bins of 2 deg; 14% of the bins off" in msg


@pytest.mark.parametrize(("rho", "warns"), [(0.0005, True), (0.01, False)])
def test_a_sample_strip_off_the_sample_warns(
    tmp_path: Path, write_rig, caplog, rho: float, warns: bool
) -> None:
    """Sample rows on the background or the gap between the bands measured fr ~ 0 with
    exit 0 and no word; a black ink (1 %) is still a sample and does not warn."""
    for name, r in (("s", rho), ("w", RHO_W)):
        photo = lambert_image(_rig(), -20.0, 0.0, W, H, [(0, H, r)])
        tifffile.imwrite(tmp_path / f"{name}.tiff", _image(photo).data, photometric="rgb")
    rig = load_rig(write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="w.tiff")))
    with caplog.at_level(logging.WARNING, logger="gonio"):
        measure_rig(rig)
    found = [r.getMessage() for r in caplog.records if "darker than any print" in r.getMessage()]
    assert bool(found) == warns, caplog.text
    if warns:
        assert found[0].startswith("capture 1 (theta_l -20): the sample strip measures beta")
