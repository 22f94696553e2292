"""Image readers: 16-bit TIFF/PNG, float EXR, camera RAW options, clipping, EXIF exposure."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from gonio.measure.images import (
    ImageError,
    clipped_mask,
    exif_exposure,
    raw_options,
    read_image,
    write_png16,
    write_tiff16,
)


@pytest.fixture
def counts(rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, 65536, size=(7, 9, 3), dtype=np.uint16)


def test_tiff16_round_trip(tmp_path: Path, counts: np.ndarray) -> None:
    p = tmp_path / "a.tiff"
    write_tiff16(p, counts)
    img = read_image(p)
    assert img.data.dtype == np.uint16 and np.array_equal(img.data, counts)
    assert img.saturation == 65535.0 and img.exposure is None


def test_planar_tiff_is_read_as_rgb(tmp_path: Path, counts: np.ndarray) -> None:
    """A TIFF with one plane per channel (PlanarConfiguration 2, as scientific cameras and
    ImageJ write) was refused: 'image of shape (3, 7, 9) is not grey or RGB'."""
    import tifffile

    p = tmp_path / "planar.tiff"
    tifffile.imwrite(p, np.moveaxis(counts, 2, 0), photometric="rgb", planarconfig="separate")
    img = read_image(p)
    assert img.data.shape == (7, 9, 3) and np.array_equal(img.data, counts)
    assert img.meta["file_channels"] == 3


def test_a_tiff_stack_says_only_its_first_photograph_is_read(
    tmp_path: Path, counts: np.ndarray, caplog: pytest.LogCaptureFixture
) -> None:
    """A bracket saved as one multi-page TIFF was read as its first page, without a word; a
    smaller second page (a preview) is no second photograph."""
    import logging

    import tifffile

    p, q = tmp_path / "stack.tiff", tmp_path / "preview.tiff"
    with tifffile.TiffWriter(p) as tw:
        for k in range(3):
            tw.write(counts * (k + 1), photometric="rgb")
    with tifffile.TiffWriter(q) as tw:
        tw.write(counts, photometric="rgb")
        tw.write(counts[:3, :4], photometric="rgb")
    with caplog.at_level(logging.WARNING, logger="gonio"):
        img = read_image(p)
        assert np.array_equal(img.data, counts)
        assert "stack.tiff: holds 2 more image(s) of the first one's size" in caplog.text
        caplog.clear()
        read_image(q)
    assert "holds" not in caplog.text


def test_png16_keeps_16_bits(tmp_path: Path, counts: np.ndarray) -> None:
    p = tmp_path / "a.png"
    write_png16(p, counts)
    img = read_image(p)
    assert img.data.dtype == np.uint16 and np.array_equal(img.data, counts)


def test_grey_tiff_is_broadcast_and_12_bit_saturation(tmp_path: Path) -> None:
    import tifffile

    grey = (np.arange(20, dtype=np.uint16).reshape(4, 5) * 200) & 0x0FFF
    p = tmp_path / "g.tif"
    tifffile.imwrite(p, grey, bitspersample=12)
    img = read_image(p)
    assert img.data.shape == (4, 5, 3) and np.array_equal(img.data[..., 2], grey)
    assert img.saturation == 4095.0


def test_exr_float(tmp_path: Path, rng: np.random.Generator) -> None:
    import OpenEXR

    a = rng.random((6, 5, 3)).astype(np.float32) * 10
    p = tmp_path / "a.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": a}).write(str(p))
    img = read_image(p)
    assert img.data.dtype == np.float32 and np.allclose(img.data, a)
    assert img.saturation is None and not clipped_mask(img, 0.02).any()
    assert read_image(p, saturation=5.0).saturation == 5.0


def test_clip_mask_margin(tmp_path: Path) -> None:
    data = np.zeros((2, 3, 3), np.uint16)
    data[0, 0, 1] = 65535
    data[0, 1, 2] = 64300  # within 2 % of 65535
    data[0, 2, 0] = 64000  # not within 2 %
    p = tmp_path / "c.tiff"
    write_tiff16(p, data)
    m = clipped_mask(read_image(p), 0.02)
    assert m.tolist() == [[True, True, False], [False, False, False]]
    assert clipped_mask(read_image(p), 0.0).sum() == 1


def test_exif_exposure_time(tmp_path: Path, counts: np.ndarray) -> None:
    p = tmp_path / "e.tiff"
    write_tiff16(p, counts, exposure_time=1 / 125)
    assert exif_exposure(read_image(p)) == pytest.approx(1 / 125)
    q = tmp_path / "n.tiff"
    write_tiff16(q, counts)
    with pytest.raises(ImageError, match="no EXIF ExposureTime"):
        exif_exposure(read_image(q))


def test_raw_exif_exposure_is_read(tmp_path: Path) -> None:
    """A RAW file's EXIF ExposureTime was never read: a RAW bracket without stated exposures,
    or exposure_ratio = "exif", failed with 'the file has no EXIF ExposureTime'."""
    pytest.importorskip("rawpy")
    from gonio.measure.images import write_dng16

    p = tmp_path / "a.dng"
    write_dng16(p, np.full((40, 60, 3), 1000, np.uint16), black_level=64, exposure_time=0.01)
    assert exif_exposure(read_image(p)) == pytest.approx(0.01)
    write_dng16(p, np.full((40, 60, 3), 1000, np.uint16), black_level=64)
    assert read_image(p).exposure is None


def test_raw_orientation_is_applied(tmp_path: Path) -> None:
    """rawpy was told user_flip = 0: a RAW file from a camera mounted upside down
    (Orientation 3) was read with its rows and columns reversed, as its TIFF was."""
    pytest.importorskip("rawpy")
    from gonio.measure.images import write_dng16

    yy, xx = np.mgrid[0:40, 0:60]
    d = np.stack([1000 + 20 * xx, 2000 + 10 * yy, 3000 + 5 * xx + 5 * yy], -1).astype(np.uint16)
    write_dng16(tmp_path / "up.dng", d)
    write_dng16(tmp_path / "down.dng", np.ascontiguousarray(d[::-1, ::-1]), orientation=3)
    up, down = (read_image(tmp_path / f"{n}.dng").data for n in ("up", "down"))
    inner = (slice(2, -2), slice(2, -2))  # the demosaic's border depends on the CFA phase
    np.testing.assert_array_equal(down[inner], up[inner])
    assert np.abs(up.astype(float) - up[::-1, ::-1]).max() > 500


def test_raw_options_are_linear() -> None:
    """rawpy is driven for linear data; a real NEF is not available here, so the option
    mapping is what can be checked (and that rawpy accepts these options)."""
    import rawpy

    opts = raw_options()
    assert opts["gamma"] == (1.0, 1.0)
    assert opts["no_auto_bright"] is True
    assert opts["use_camera_wb"] is False and opts["use_auto_wb"] is False
    assert opts["user_wb"] == [1.0, 1.0, 1.0, 1.0]
    assert opts["output_bps"] == 16 and opts["output_color"] == rawpy.ColorSpace.raw
    rawpy.Params(**opts)  # accepted by rawpy


def test_raw_reader_rejects_a_non_raw_file(tmp_path: Path) -> None:
    p = tmp_path / "fake.nef"
    p.write_bytes(b"not a raw file" * 100)
    with pytest.raises(ImageError, match=r"fake\.nef"):
        read_image(p)


def test_unreadable_and_missing_images(tmp_path: Path) -> None:
    with pytest.raises(ImageError, match="no such image file"):
        read_image(tmp_path / "none.tiff")
    bad = tmp_path / "bad.tiff"
    bad.write_bytes(b"II*\x00garbage")
    with pytest.raises(ImageError, match=r"bad\.tiff: cannot read image"):
        read_image(bad)
    bad_png = tmp_path / "bad.png"
    bad_png.write_bytes(b"\x89PNG\r\n\x1a\n broken")
    with pytest.raises(ImageError, match=r"bad\.png"):
        read_image(bad_png)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"", "not a readable TIFF, PNG, EXR or camera RAW image (empty file)"),
        (b"junk junk", "not a readable TIFF, PNG, EXR or camera RAW image (unrecognised"),
        (b"II*\x00garbage", "cannot read image: corrupt or truncated TIFF"),
    ],
)
def test_an_unreadable_image_is_one_line(
    tmp_path: Path, content: bytes, needle: str, caplog
) -> None:
    """An empty file was 'Could not find a backend ... pip install imageio[pyav]' (3 lines);
    a corrupt TIFF also had tifffile's own log record printed before the error."""
    p = tmp_path / "capture_1.tiff"
    p.write_bytes(content)
    with caplog.at_level(logging.DEBUG), pytest.raises(ImageError) as err:
        read_image(p)
    assert str(err.value).startswith(f"{p}: ") and needle in str(err.value)
    assert "\n" not in str(err.value) and "pip" not in str(err.value)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text


def _icc(trc: bytes) -> bytes:
    """A minimal ICC profile: the header and one gTRC tag."""
    import struct

    table = struct.pack(">I", 1) + struct.pack(">4sII", b"gTRC", 144, len(trc))
    return bytes(128) + table + trc


def _png_with_chunk(data: np.ndarray, name: bytes, body: bytes) -> bytes:
    import struct
    import zlib

    import imagecodecs

    png = imagecodecs.png_encode(data)
    at = png.index(b"IHDR") + 4 + 13 + 4  # after IHDR's data and CRC
    chunk = struct.pack(">I", len(body)) + name + body
    return png[:at] + chunk + struct.pack(">I", zlib.crc32(name + body)) + png[at:]


def test_a_gamma_encoded_tiff_or_png_is_refused(tmp_path: Path, counts: np.ndarray) -> None:
    """A raw converter's 16-bit TIFF export with an sRGB profile (or a PNG with an sRGB or
    gAMA chunk) was measured as linear: 'cylinder not where the rig says ... check radius_mm'
    on a simulated set, wrong fr with --no-check. Linear declarations are read."""
    import struct

    import tifffile

    from gonio.measure.transfer import icc_gamma

    para = b"para" + bytes(4) + struct.pack(">HH", 0, 0) + struct.pack(">i", round(2.4 * 65536))
    gamma22 = b"curv" + bytes(4) + struct.pack(">IH", 1, round(2.2 * 256)) + bytes(2)
    linear = b"curv" + bytes(4) + struct.pack(">I", 0)
    ramp = np.round(np.linspace(0, 1, 256) ** 2.2 * 65535).astype(">u2").tobytes()
    table = b"curv" + bytes(4) + struct.pack(">I", 256) + ramp
    assert icc_gamma(_icc(para)) == pytest.approx(2.4, abs=1e-4)
    assert icc_gamma(_icc(gamma22)) == pytest.approx(2.2, abs=0.01)
    assert icc_gamma(_icc(table)) == pytest.approx(2.2, abs=0.01)
    assert icc_gamma(_icc(linear)) == 1.0
    p = tmp_path / "a.tiff"
    for trc in (para, gamma22, table):
        tifffile.imwrite(p, counts, photometric="rgb", iccprofile=_icc(trc))
        with pytest.raises(ImageError, match=r"a\.tiff: the file declares an ICC profile with"):
            read_image(p)
        assert read_image(p, linear=False).data.shape == counts.shape  # a checkerboard
    tifffile.imwrite(p, counts, photometric="rgb", iccprofile=_icc(linear))
    assert np.array_equal(read_image(p).data, counts)
    q = tmp_path / "a.png"
    for name, body, bad in (
        (b"sRGB", b"\0", True),
        (b"gAMA", struct.pack(">I", 45455), True),
        (b"gAMA", struct.pack(">I", 100000), False),
    ):
        q.write_bytes(_png_with_chunk(counts, name, body))
        if bad:
            with pytest.raises(ImageError, match=r"a\.png: the file declares .*gamma-encoded"):
                read_image(q)
        else:
            assert np.array_equal(read_image(q).data, counts)


def test_8_bit_photographs_warn_once_that_they_are_read_as_linear(
    tmp_path: Path, counts: np.ndarray, caplog: pytest.LogCaptureFixture
) -> None:
    """An 8-bit PNG or TIFF without a tone curve (most software writes them sRGB-encoded
    without saying so) was read as linear without a word; one warning per command."""
    import tifffile

    from gonio.backend import _WARNED

    _WARNED.discard("8-bit photograph")
    eight = (counts % 256).astype(np.uint8)
    for name in ("a.tiff", "b.tiff"):
        tifffile.imwrite(tmp_path / name, eight, photometric="rgb")
    write_png16(tmp_path / "c.png", counts)
    with caplog.at_level(logging.WARNING, logger="gonio"):
        read_image(tmp_path / "c.png")
        assert not caplog.records  # 16 bit: no warning
        read_image(tmp_path / "a.tiff")
        read_image(tmp_path / "b.tiff")
    (msg,) = [r.getMessage() for r in caplog.records]
    assert "a.tiff: an 8-bit photograph (and any others), read as linear" in msg
