"""Reading photographs as linear camera values: TIFF, PNG, camera RAW, EXR; dark frames, clipping.

Every reader returns an :class:`Image`: ``data`` of shape ``(H, W, 3)`` in the file's own
numeric type (``uint16`` for 16-bit files, ``float32`` for EXR; grey images are broadcast to
three channels, ``meta["file_channels"]`` keeps the file's count, which ``gonio measure``
checks) and ``saturation``, the value at which the sensor or file clips. A file that cannot
be decoded is one :class:`ImageError` line naming it (and never a decoder's own advice).

* TIFF (``.tif``, ``.tiff``): :mod:`tifffile`, interleaved or planar (one plane per
  channel), turned as its ``Orientation`` tag says; EXIF exposure tags are read for
  ``exposure_ratio = "exif"``.
* PNG: :mod:`imagecodecs` (Pillow, behind imageio, silently reduces 16-bit RGB PNG to 8 bit).
* Camera RAW (``.nef``, ``.cr2``, ``.arw``, ``.dng``, ...): :mod:`rawpy` with the linear
  options of :func:`raw_options`: no gamma, no white balance, no automatic brightening, the
  camera's own colour space, 16 bit, turned by the file's orientation; the EXIF exposure
  of TIFF-based RAW files via :mod:`tifffile`.
* OpenEXR (``.exr``): the ``OpenEXR`` package; float data has no natural clipping level, so
  the rig's ``[camera] saturation`` is used when given (else nothing is treated as clipped).
* Anything else imageio can read (8-bit PNG is not linear: avoid it).

The format is taken from the file's first bytes, not its name (a 16-bit TIFF called
``photo`` or ``photo.png`` is read as a TIFF); only camera RAW files, which are TIFF
containers, are recognised by their suffix. JPEG photographs are refused: they are lossy and
gamma-encoded, so their values are not proportional to radiance. So are TIFF and PNG files
that declare a gamma-encoded tone curve (:mod:`.transfer`), unless ``linear=False``.
"""

from __future__ import annotations

import io
import logging
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError
from .transfer import declared_gamma

_log = logging.getLogger("gonio")

__all__ = [
    "RAW_SUFFIXES",
    "Image",
    "ImageError",
    "bit_depth",
    "check_alike",
    "clipped_mask",
    "exif_exposure",
    "image_format",
    "raw_options",
    "read_image",
    "write_dng16",
    "write_png16",
    "write_tiff16",
]

RAW_SUFFIXES = (".nef", ".nrw", ".cr2", ".cr3", ".arw", ".dng", ".raf", ".orf", ".rw2", ".pef")


class ImageError(GonioError):
    """An image cannot be read or does not fit the others (names the file)."""


@dataclass
class Image:
    """A photograph as linear values ``data`` (H, W, 3) and its clipping level."""

    path: Path
    data: np.ndarray
    saturation: float | None
    exposure: float | None = None  # relative exposure from EXIF (t * ISO / N^2), if known
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.data.shape[0]), int(self.data.shape[1])


def raw_options() -> dict[str, Any]:
    """rawpy ``postprocess`` keywords for linear camera values (no gamma, WB, brightening);
    the file's own orientation is applied, as for a TIFF's ``Orientation`` tag."""
    import rawpy

    return {
        "gamma": (1.0, 1.0),
        "no_auto_bright": True,
        "use_camera_wb": False,
        "use_auto_wb": False,
        "user_wb": [1.0, 1.0, 1.0, 1.0],
        "output_color": rawpy.ColorSpace.raw,
        "output_bps": 16,
        "bright": 1.0,
        "adjust_maximum_thr": 0.0,
        "highlight_mode": rawpy.HighlightMode.Clip,
        "demosaic_algorithm": rawpy.DemosaicAlgorithm.AHD,
    }


def read_image(path: str | Path, saturation: float | None = None, *, linear: bool = True) -> Image:
    """Read one photograph as linear values; ``saturation`` overrides the clipping level.
    With ``linear`` (the default) a file that declares a gamma-encoded tone curve (an ICC
    profile, PNG sRGB/gAMA: :mod:`.transfer`) is refused; a checkerboard needs no linearity."""
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such image file")
    if path.stat().st_size == 0:
        raise ImageError(f"{path}: {_READABLE} (empty file)")
    kind = image_format(path)
    if kind == "jpeg":
        raise ImageError(
            f"{path}: JPEG photographs are lossy and gamma-encoded, not linear camera values; "
            "use the camera's RAW file or a 16-bit TIFF/PNG"
        )
    try:
        with _quiet("tifffile"):
            img = _READERS.get(kind, _read_other)(path)
    except GonioError:
        raise
    except Exception as exc:  # corrupt or unsupported file: one line, no decoder's advice
        raise ImageError(f"{path}: {_unreadable(path, kind, exc)}") from None
    curve = img.meta.get("tone_curve")
    if linear and curve:
        raise ImageError(
            f"{path}: the file declares {curve}: its values are gamma-encoded, not linear "
            "camera values; export it linear (gamma 1.0, no tone curve) or give the RAW file"
        )
    if linear and img.data.dtype == np.uint8:
        from ..backend import warn_once

        warn_once(  # once per command: a rig's photographs are usually all of one kind
            "8-bit photograph",
            f"{path}: an 8-bit photograph (and any others), read as linear: 256 levels, and "
            "most software writes 8-bit files gamma-encoded (sRGB) without saying so; give "
            "16-bit linear TIFF or PNG files, or the camera's RAW files",
        )
    img.meta["file_channels"] = 1 if img.data.ndim == 2 else int(img.data.shape[2])
    img.data = _as_rgb(img.data, path)
    img.meta["depth"] = bit_depth(img)
    if saturation is not None:
        img.saturation = float(saturation)
    return img


_READABLE = "not a readable TIFF, PNG, EXR or camera RAW image"


@contextmanager
def _quiet(logger: str) -> Iterator[None]:
    """Silence a decoder's own log records (tifffile logs a corrupt file's details as
    errors, which the CLI would print as extra lines before gonio's one-line error)."""
    log = logging.getLogger(logger)
    level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        log.setLevel(level)


def _unreadable(path: Path, kind: str, exc: Exception) -> str:
    """Why a file could not be decoded, in one line."""
    if kind == "other":
        with open(path, "rb") as fh:
            head = fh.read(4).hex(" ")
        return f"{_READABLE} (unrecognised format, first bytes {head})"
    reason = (str(exc).strip().splitlines() or [""])[0][:200]
    return (
        f"cannot read image: corrupt or truncated {kind.upper()} ({type(exc).__name__}: {reason})"
    )


_MAGIC = (
    (b"II*\x00", "tiff"),
    (b"MM\x00*", "tiff"),
    (b"II+\x00", "tiff"),  # BigTIFF
    (b"MM\x00+", "tiff"),
    (b"\x89PNG\r\n\x1a\n", "png"),
    (b"v/1\x01", "exr"),
    (b"\xff\xd8\xff", "jpeg"),
)


def image_format(path: Path) -> str:
    """``tiff``, ``png``, ``exr``, ``jpeg``, ``raw`` (by suffix: RAW files are TIFF-like)
    or ``other``, from the file's first bytes."""
    if path.suffix.lower() in RAW_SUFFIXES:
        return "raw"
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise ImageError(f"{path}: cannot read image: {exc.strerror or exc}") from None
    for magic, kind in _MAGIC:
        if head.startswith(magic):
            return kind
    return "other"


def bit_depth(img: Image) -> str:
    """The file's own full scale: ``uint16`` (0..65535), ``uint16/4095`` (12 bits in 16),
    ``uint8``, ``float32`` (no full scale), as read (before any rig saturation override)."""
    if "depth" in img.meta:
        return str(img.meta["depth"])
    dtype = img.data.dtype
    integer = np.issubdtype(dtype, np.integer)
    if integer and img.saturation is not None and img.saturation != np.iinfo(dtype).max:
        return f"{dtype}/{img.saturation:g}"
    return str(dtype)


def check_alike(first: Image, other: Image, what: str, whose: str) -> None:
    """Refuse ``other`` (named ``what``: "image", "dark frame", ...) when its size or its
    :func:`bit_depth` is not ``first``'s: Eq. 7 and the bracket merge combine their counts
    pixel by pixel, so a mix is a broadcast error or off by 257x. ``whose``: which images must
    agree, for the message ("photograph of a capture")."""
    if other.shape != first.shape:
        raise ImageError(
            f"{other.path}: {what} is {other.shape[1]}x{other.shape[0]} pixels but "
            f"{first.path} is {first.shape[1]}x{first.shape[0]}"
        )
    if bit_depth(other) != bit_depth(first):
        raise ImageError(
            f"{other.path}: {what} depth {bit_depth(other)} differs from {first.path} "
            f"({bit_depth(first)}); give every {whose} at the same bit depth"
        )


def _as_rgb(data: np.ndarray, path: Path) -> np.ndarray:
    if data.ndim == 2:
        return np.repeat(data[:, :, None], 3, axis=2)
    if data.ndim == 3 and data.shape[2] in (3, 4):
        return np.ascontiguousarray(data[:, :, :3])
    if data.ndim == 3 and data.shape[2] == 1:
        return np.repeat(data, 3, axis=2)
    raise ImageError(f"{path}: image of shape {data.shape} is not grey or RGB")


def _int_saturation(data: np.ndarray) -> float | None:
    if np.issubdtype(data.dtype, np.integer):
        return float(np.iinfo(data.dtype).max)
    return None


def _read_tiff(path: Path) -> Image:
    import tifffile

    with tifffile.TiffFile(path) as tf:
        page = tf.pages[0]
        data = page.asarray()
        tags = {t.name: t.value for t in page.tags.values()}
        if page.axes.startswith("S") and data.ndim == 3:  # planar (PlanarConfiguration 2)
            data = np.moveaxis(data, 0, -1)
        _warn_if_stack(path, tf.pages, page.shape)
    data = _oriented(data, tags.get("Orientation"))
    bits = tags.get("BitsPerSample")
    sat = _int_saturation(data)
    if isinstance(bits, tuple):
        bits = bits[0]
    if (
        isinstance(bits, int)
        and np.issubdtype(data.dtype, np.integer)
        and bits < 8 * data.dtype.itemsize
    ):
        sat = float(2**bits - 1)
    meta = {"format": "tiff", "tone_curve": declared_gamma(path, "tiff", tags)}
    return Image(path, data, sat, exposure=_exposure_from_tags(tags), meta=meta)


def _warn_if_stack(path: Path, pages: Any, shape: tuple[int, ...]) -> None:
    """Warn when a TIFF holds more photographs of its first page's size (a bracket or a
    series saved as one file): only the first is read (a smaller page, a preview, is not
    counted; at most the first 16 pages are looked at)."""
    same = sum(1 for k in range(1, min(len(pages), 16)) if pages[k].shape == shape)
    if same:
        _log.warning(
            "%s: holds %d more image(s) of the first one's size; only the first is read (save "
            "each photograph as its own file; a bracket's frames go in sample_frames / "
            "white_frames)",
            path,
            same,
        )


def _oriented(data: np.ndarray, orientation: Any) -> np.ndarray:
    """The stored pixels turned as the TIFF/EXIF ``Orientation`` tag says they are viewed
    (a camera mounted upside down writes 3: rows bottom to top, columns right to left), so
    that row 0 is the top of the scene, as the rig's geometry assumes."""
    try:
        o = int(orientation) if orientation is not None else 1
    except (TypeError, ValueError):
        return data
    turns = {
        2: lambda a: a[:, ::-1],
        3: lambda a: a[::-1, ::-1],
        4: lambda a: a[::-1],
        5: lambda a: a.swapaxes(0, 1),
        6: lambda a: np.rot90(a, -1),
        7: lambda a: a.swapaxes(0, 1)[::-1, ::-1],
        8: lambda a: np.rot90(a, 1),
    }
    return np.ascontiguousarray(turns[o](data)) if o in turns else data


def _exposure_from_tags(tags: dict[str, Any]) -> float | None:
    """Relative exposure ``t * ISO / N^2`` from EXIF (IFD0 or the Exif sub-IFD)."""
    exif = dict(tags)
    sub = tags.get("ExifTag")
    if isinstance(sub, dict):
        exif.update(sub)

    def num(v: Any) -> float | None:
        if isinstance(v, tuple) and len(v) == 2 and v[1]:
            return float(v[0]) / float(v[1])
        if isinstance(v, tuple) and v:
            return num(v[0])
        if isinstance(v, int | float):
            return float(v)
        return None

    t = num(exif.get("ExposureTime"))
    if t is None or t <= 0:
        return None
    n = num(exif.get("FNumber")) or 1.0
    iso = num(exif.get("ISOSpeedRatings") or exif.get("PhotographicSensitivity")) or 100.0
    return t * iso / 100.0 / (n * n)


def exif_exposure(img: Image, needed_by: str = 'exposure_ratio = "exif"') -> float:
    """The EXIF exposure of an image or an :class:`ImageError` naming the file and what
    asked for it (``needed_by``)."""
    if img.exposure is None or not math.isfinite(img.exposure):
        raise ImageError(f"{img.path}: {needed_by} but the file has no EXIF ExposureTime")
    return img.exposure


def _read_png(path: Path) -> Image:
    import imagecodecs

    data = imagecodecs.png_decode(path.read_bytes())
    meta = {"format": "png", "tone_curve": declared_gamma(path, "png")}
    return Image(path, data, _int_saturation(data), meta=meta)


def _read_raw(path: Path) -> Image:
    import rawpy

    try:
        with rawpy.imread(str(path)) as raw:
            black = [float(b) for b in raw.black_level_per_channel]
            white = float(raw.white_level)
            data = raw.postprocess(**raw_options())
    except (rawpy.LibRawError, OSError) as exc:
        raise ImageError(f"{path}: not a camera RAW file rawpy can read ({exc})") from None
    # LibRaw subtracts the file's black level and scales its white level to 65535
    meta = {"format": "raw", "options": "linear", "black_level": black, "white_level": white}
    return Image(path, data, 65535.0, exposure=_raw_exposure(path), meta=meta)


def _raw_exposure(path: Path) -> float | None:
    """EXIF exposure of a TIFF-based RAW file (DNG, NEF, CR2, ARW, ...), read with tifffile;
    None for the others (CR3, RAF) or when the tags are absent."""
    import tifffile

    try:
        with tifffile.TiffFile(path) as tf:
            return _exposure_from_tags({t.name: t.value for t in tf.pages[0].tags.values()})
    except Exception:  # not a TIFF container: no EXIF exposure from here
        return None


def _read_exr(path: Path) -> Image:
    import OpenEXR

    channels = OpenEXR.File(str(path)).channels()
    if "RGB" in channels:
        data = np.asarray(channels["RGB"].pixels)
    elif all(c in channels for c in "RGB"):
        data = np.stack([np.asarray(channels[c].pixels) for c in "RGB"], axis=-1)
    elif "Y" in channels:
        data = np.asarray(channels["Y"].pixels)
    elif "RGBA" in channels:
        data = np.asarray(channels["RGBA"].pixels)[..., :3]
    else:
        raise ImageError(f"{path}: EXR has no R, G, B (or Y) channels: {sorted(channels)}")
    return Image(path, data.astype(np.float32, copy=False), None, meta={"format": "exr"})


def _read_other(path: Path) -> Image:
    import imageio.v3 as iio

    data = np.asarray(iio.imread(path))
    return Image(path, data, _int_saturation(data), meta={"format": path.suffix.lower()})


def clipped_mask(img: Image, margin: float) -> np.ndarray:
    """``(H, W)`` True where any channel is at or within ``margin`` (fraction) of saturation."""
    if img.saturation is None:
        return np.zeros(img.shape, dtype=bool)
    level = img.saturation * (1.0 - margin)
    return (img.data >= level).any(axis=2)


_READERS = {"tiff": _read_tiff, "png": _read_png, "raw": _read_raw, "exr": _read_exr}


# ---------------------------------------------------------------------- writing (simulate)
def write_tiff16(path: Path, data: np.ndarray, exposure_time: float | None = None) -> None:
    """Write a 16-bit RGB TIFF (optionally with an EXIF ExposureTime tag in IFD0)."""
    import tifffile

    from ..atomic import atomic_write

    extratags = []
    if exposure_time is not None:
        num, den = _rational(exposure_time)
        extratags.append((33434, "2I", 1, (num, den), True))  # ExposureTime
    buf = io.BytesIO()
    tifffile.imwrite(buf, np.asarray(data, dtype=np.uint16), photometric="rgb", extratags=extratags)
    with atomic_write(path, "wb") as fh:
        fh.write(buf.getvalue())


def write_dng16(
    path: Path,
    data: np.ndarray,
    black_level: float = 0.0,
    white_level: float = 65535.0,
    exposure_time: float | None = None,
    orientation: int = 1,
) -> None:
    """Write counts ``data`` (H, W, 3) as a minimal RGGB Bayer DNG 1.4 that LibRaw reads:
    each pixel keeps the channel of its filter; ``BlackLevel`` and ``WhiteLevel`` tags as
    given (``data`` already holds the black level), identity ``ColorMatrix1``; ``orientation``
    the EXIF Orientation tag of the stored pixels (1: as they are)."""
    import tifffile

    from ..atomic import atomic_write

    d = np.asarray(data)
    cfa = np.empty(d.shape[:2], dtype=np.uint16)
    cfa[0::2, 0::2] = d[0::2, 0::2, 0]
    cfa[0::2, 1::2] = d[0::2, 1::2, 1]
    cfa[1::2, 0::2] = d[1::2, 0::2, 1]
    cfa[1::2, 1::2] = d[1::2, 1::2, 2]
    ident = (1, 1, 0, 1, 0, 1, 0, 1, 1, 1, 0, 1, 0, 1, 0, 1, 1, 1)
    tags = [
        (33421, "H", 2, (2, 2), True),  # CFARepeatPatternDim
        (33422, "B", 4, (0, 1, 1, 2), True),  # CFAPattern RGGB
        (50706, "B", 4, (1, 4, 0, 0), True),  # DNGVersion
        (50708, "s", 0, "gonio simulate", True),  # UniqueCameraModel
        (50714, "I", 1, (round(black_level),), True),  # BlackLevel
        (50717, "I", 1, (round(white_level),), True),  # WhiteLevel
        (50721, "2i", 9, ident, True),  # ColorMatrix1
        (50728, "2I", 3, (1, 1, 1, 1, 1, 1), True),  # AsShotNeutral
        (50778, "H", 1, (21,), True),  # CalibrationIlluminant1 = D65
    ]
    if exposure_time is not None:
        tags.append((33434, "2I", 1, _rational(exposure_time), True))
    if orientation != 1:
        tags.append((274, "H", 1, (orientation,), True))  # as stored: the viewer turns it
    buf = io.BytesIO()
    tifffile.imwrite(buf, cfa, photometric=32803, extratags=tags, subfiletype=0)
    with atomic_write(path, "wb") as fh:
        fh.write(buf.getvalue())


def _rational(x: float) -> tuple[int, int]:
    from fractions import Fraction

    f = Fraction(x).limit_denominator(1_000_000)
    return max(1, f.numerator), f.denominator


def write_png16(path: Path, data: np.ndarray) -> None:
    """Write a 16-bit RGB PNG."""
    import imagecodecs

    from ..atomic import atomic_write

    with atomic_write(path, "wb") as fh:
        fh.write(imagecodecs.png_encode(np.asarray(data, dtype=np.uint16)))
