"""Photographs -> BRDF samples (paper Sec. 3.2, Eq. 7).

For each capture and each image column ``j`` on the cylinder:

1. Dark-subtract the sample and the white (``dark`` / ``white_dark`` frames), mask clipped
   pixels (any channel within ``clip_margin`` of saturation, judged on the raw values).
2. Divide every pixel by the irradiance a unit point lamp gives it, ``g = cos(theta_i) / r^2``
   (``r`` = distance to the lamp), computed at that pixel's own surface point. The cosine's
   numerator ``n . (L - P)`` is the same for the whole column and cancels, so in practice each
   pixel is multiplied by ``r^3``.
3. Average the normalised values over the rows of the sample strip and over the rows of the
   white strip of the same column, with their standard errors.
4. Eq. 7: ``fr = rho_white * mean_sample / (pi * mean_white) / exposure_ratio`` per channel.

Steps 1-3, the per-column sums over a strip, are :mod:`gonio.measure.strips`.

Step 2 is what makes Eq. 7 exact when the sample and the white sit at different heights
(strips in one photograph): both see the same normal (same column) but slightly different
lamp distances and incidence angles, and for a Lambertian white the ratio of normalised
radiances is exactly ``pi fr / rho_white``. When they are separate photographs over the
same rows the correction is 1 and Eq. 7 is applied pixel-for-pixel, as in the paper.
Assumptions: the lamp is a point source of uniform intensity over the cylinder's small
angular extent (about 6 degrees at 1 m) and lens fall-off is the same for the sample and the
white of a column (true for separate photographs, nearly so for nearby strips).

The sample's geometry is the mean of its pixels' unit vectors (clip-masked) renormalised.
``weight`` is the number of pixels averaged in the column, so that the fit's weighted M1/M2
count every pixel once, as the paper's Eqs. 8 and 9 do. (Inverse-variance weights would let the
dark, low-noise wide-angle pixels outweigh the specular peak by many decades.) The standard
errors per channel are kept as ``se_R``, ``se_G``, ``se_B`` for users who want them, and the
out-of-plane angle as ``out_of_plane_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..directions import out_of_plane_deg
from ..errors import GonioError
from ..samples import SampleTable
from .cylinder import ColumnGeometry, CylinderFit, fit_cylinder
from .images import Image, ImageError, bit_depth, exif_exposure, read_image
from .photo_checks import (
    WHITE_CLIP_LIMIT,
    check_dark,
    check_photo,
    clip_level,
    same_depth,
    same_size,
    warn_black_samples,
    warn_clipped,
    warn_disagreeing_captures,
    white_clip_text,
)
from .rig_types import Capture, Rig
from .strips import _Acc, _accumulate

__all__ = [
    "CaptureResult",
    "MeasureResult",
    "measure_capture",
    "measure_images",
    "measure_rig",
    "plot_files",
    "write_plots",
]

WHITE_FLOOR = 0.01  # columns whose white is below 1 % of its peak are dropped
FIT_RMS_LIMIT = 0.25
EXIF_RATIO_TOLERANCE = 0.01  # unstated exposure_ratio: EXIF exposures this close count as equal


@dataclass
class CaptureResult:
    """The samples of one capture and what was found on the way."""

    capture: Capture
    table: SampleTable
    report: dict[str, Any]
    sample_rows: tuple[int, int]
    white_rows: tuple[int, int]
    sample_mask: np.ndarray  # (rows, W) pixels used in the sample strip
    white_mask: np.ndarray
    sample_clip: np.ndarray  # (rows, W) clipped pixels of the sample strip
    white_clip: np.ndarray


@dataclass
class MeasureResult:
    """All captures of a rig: the combined table and the per-capture results."""

    table: SampleTable
    captures: list[CaptureResult] = field(default_factory=list)


def measure_rig(rig: Rig, *, check: bool = True) -> MeasureResult:
    """Measure every capture of a rig; ``check`` fails when the cylinder is not where the
    rig says (see :func:`gonio.measure.cylinder.fit_cylinder`)."""
    results = [measure_capture(rig, cap, check=check) for cap in rig.captures]
    valid = [(r.capture, r.table.valid_only()) for r in results]
    warn_black_samples(valid)
    warn_disagreeing_captures(valid)
    table = SampleTable.concat([r.table for r in results])
    table.meta = _table_meta(rig, results)
    return MeasureResult(table=table, captures=results)


def measure_capture(rig: Rig, capture: Capture, *, check: bool = True) -> CaptureResult:
    """Read a capture's photographs and turn them into samples (see the module doc).

    Brackets are merged (:mod:`gonio.measure.hdr`); with a real lens (roll, distortion,
    vignetting or a flat field, :mod:`gonio.measure.lens`) each strip is rectified into the
    rig's ideal pinhole camera first. Both give dark-subtracted float images with NaN where
    clipped, so the rest is the same as for a single ideal photograph. Errors start with
    the capture's label (number and theta_l) and name the file.
    """
    with _labelled(capture):
        return _measure_capture(rig, capture, check)


@contextmanager
def _labelled(capture: Capture) -> Iterator[None]:
    """Errors about a capture's photographs start with its label (number and theta_l)."""
    try:
        yield
    except GonioError as exc:
        msg = str(exc)
        if capture.label() in msg or type(exc) not in (GonioError, ImageError):
            raise
        raise type(exc)(f"{capture.label()}: {msg}") from None


def _measure_capture(rig: Rig, capture: Capture, check: bool) -> CaptureResult:
    dark = read_image(capture.dark) if capture.dark else None
    white_dark_path = capture.white_dark or capture.dark
    white_dark = read_image(white_dark_path) if white_dark_path else None
    sample = _read_frames(rig, capture, "sample", dark)
    white = sample if capture.same_photo else _read_frames(rig, capture, "white", white_dark)
    if sample.meta.get("format") == "hdr-merge":
        dark = None
    if white.meta.get("format") == "hdr-merge":
        white_dark = None
    same_size(sample, white, dark, white_dark)
    same_depth(sample, white, dark, white_dark)
    for frame in (dark, white_dark):
        if frame is not None and not np.isfinite(frame.data).all():
            bad = int((~np.isfinite(frame.data)).any(axis=2).sum())
            raise ImageError(f"{frame.path}: dark frame has {bad} NaN/inf pixel(s)")
    ratio = _exposure_ratio(capture, sample, white)
    lens = rig.lens()
    if lens.is_ideal and rig.flat_field is None:
        return measure_images(
            rig, capture, sample, white, dark, white_dark, float(ratio), check=check
        )
    from .lens import normalise_flat, rectify

    h, w = sample.shape
    cam = rig.camera(w, h)
    flat = None
    if rig.flat_field is not None:
        flat_img = read_image(rig.flat_field)
        same_size(sample, flat_img)
        flat = normalise_flat(flat_img.data, cam)
    srows = _rows(capture.sample_rows, h, capture, "sample_rows", sample.path)
    wrows = _rows(capture.white_rows, h, capture, "white_rows", white.path)
    s_lin = _linear(sample, dark, rig.clip_margin)
    w_lin = s_lin if capture.same_photo else _linear(white, white_dark, rig.clip_margin)
    srows0, wrows0 = srows, wrows
    s_data, srows = rectify(s_lin, cam, lens, srows, flat)
    w_data, wrows = rectify(w_lin, cam, lens, wrows, flat)
    rect = replace(capture, sample_rows=srows, white_rows=wrows)
    # the photographs' own clipping (the resampling's NaN border is not clipping)
    s_img = Image(
        sample.path, s_data, None, sample.exposure, _rectified_meta(sample, s_lin, srows0)
    )
    w_img = Image(white.path, w_data, None, white.exposure, _rectified_meta(white, w_lin, wrows0))
    res = measure_images(rig, rect, s_img, w_img, None, None, float(ratio), check=check)
    res.report["rectified"] = {"roll_deg": lens.roll_deg, "distortion": list(lens.distortion)}
    return res


def _exposure_ratio(capture: Capture, sample: Image, white: Image) -> float:
    """The capture's exposure ratio (sample / white): as stated, from EXIF for ``"exif"``, 1
    when not given, but an error when not given and the two photographs' EXIF exposures
    differ by more than :data:`EXIF_RATIO_TOLERANCE` (fr would be off by their ratio)."""
    stated = capture.exposure_ratio
    if stated == "exif":
        return exif_exposure(sample) / exif_exposure(white)
    if stated is None and not capture.same_photo and sample.exposure and white.exposure:
        exif = sample.exposure / white.exposure
        if abs(exif - 1.0) > EXIF_RATIO_TOLERANCE:
            raise ImageError(
                f"{white.path}: its EXIF exposure differs from {sample.path}'s (sample / white "
                f"= {exif:.4g}) but the rig gives no exposure_ratio, so 1 would be used; state "
                'exposure_ratio = "exif" or the ratio'
            )
    return 1.0 if stated is None else float(stated)


def _rectified_meta(img: Image, lin: np.ndarray, rows: tuple[int, int]) -> dict[str, Any]:
    """Meta of a rectified strip: the clip mask of the photograph's own strip rows."""
    clip = np.isnan(lin[rows[0] : rows[1]]).any(axis=2)
    return {**img.meta, "format": "rectified", "clip": clip, "saturation": img.saturation}


def _read_frames(rig: Rig, capture: Capture, which: str, dark: Image | None) -> Image:
    """One photograph, or the HDR merge of a bracket (dark-subtracted, NaN where clipped);
    colour and finite in the strips measured on it (:func:`.photo_checks.check_photo`)."""
    imgs = [read_image(p, rig.saturation) for p in capture.frames(which)]
    for im in imgs:
        h = im.shape[0]
        names = ("sample", "white") if capture.same_photo else (which,)
        strips = [
            (n, _rows(getattr(capture, f"{n}_rows"), h, capture, f"{n}_rows", im.path))
            for n in names
        ]
        check_photo(im, rig, capture, strips)
        if dark is not None:
            check_dark(im, dark, strips)
    if len(imgs) == 1:
        return imgs[0]
    from .hdr import merge_bracket

    exposures = getattr(capture, f"{which}_exposures")
    if exposures is None:
        why = f"{which}_exposures is not given, so the bracket's exposures come from EXIF,"
        exposures = [exif_exposure(im, why) for im in imgs]
    return merge_bracket(
        imgs,
        exposures,
        dark,
        clip_margin=rig.clip_margin,
        read_noise=rig.read_noise,
        electrons_per_count=rig.electrons_per_count,
    )


def linear_photo(rig: Rig, capture: Capture, which: str) -> tuple[np.ndarray, Image]:
    """The ``"sample"`` or ``"white"`` photograph of a capture as dark-subtracted float32
    values, NaN where clipped (brackets merged), and the :class:`Image` it came from; checked
    as :func:`measure_capture` checks them, errors labelled with the capture."""
    with _labelled(capture):
        dark_path = capture.dark if which == "sample" else (capture.white_dark or capture.dark)
        dark = read_image(dark_path) if dark_path else None
        img = _read_frames(rig, capture, which, dark)
        if img.meta.get("format") == "hdr-merge":
            dark = None
        same_size(img, dark)
        same_depth(img, img, dark, None)
        return _linear(img, dark, rig.clip_margin), img


def _linear(img: Image, dark: Image | None, margin: float) -> np.ndarray:
    """Dark-subtracted float32 values with NaN on clipped pixels (any channel)."""
    x = img.data.astype(np.float32)
    if img.saturation is not None:
        clip = (img.data >= img.saturation * (1.0 - margin)).any(axis=2)
    else:
        clip = ~np.isfinite(x).all(axis=2)
    if dark is not None:
        x -= dark.data
    x[clip] = np.nan
    return x


def measure_images(
    rig: Rig,
    capture: Capture,
    sample: Image,
    white: Image,
    dark: Image | None = None,
    white_dark: Image | None = None,
    exposure_ratio: float = 1.0,
    *,
    check: bool = True,
) -> CaptureResult:
    """Samples from images already in memory (the API under :func:`measure_capture`)."""
    h, w = sample.shape
    cam = rig.camera(w, h)
    geom = ColumnGeometry.build(cam, rig.radius_mm, capture.light_position(), rig.semi_axes_mm)
    srows = _rows(capture.sample_rows, h, capture, "sample_rows", sample.path)
    wrows = _rows(capture.white_rows, h, capture, "white_rows", white.path)
    r_ref = capture.light_distance_mm
    s_acc = _accumulate(sample, dark, srows, geom, r_ref, rig.clip_margin)
    w_acc = _accumulate(white, white_dark, wrows, geom, r_ref, rig.clip_margin)
    s_clip = sample.meta.get("clip", s_acc.clip)  # the photographs' own clipped pixels
    w_clip = white.meta.get("clip", w_acc.clip)
    n_white = int(w_clip.shape[0] * np.count_nonzero(geom.hit))
    clip_text = None
    if w_clip.any():
        clip_text = white_clip_text(white, int(w_clip.sum()), n_white, rig.clip_margin)
        if w_clip.sum() > WHITE_CLIP_LIMIT * n_white:
            raise GonioError(f"{white.path}: {clip_text}")

    fit = fit_cylinder(w_acc.raw_mean_g, geom, np.arange(*wrows))
    _check_fit(fit, rig, white.path, check, clip_text)

    n_s, n_w = s_acc.count, w_acc.count
    mu_s, se_s = s_acc.mean_se()
    mu_w, se_w = w_acc.mean_se()
    lamp_report = None
    if capture.lamp_diameter_mm > 0:
        c_s, lamp_report = _lamp_correction(geom, capture, srows, rig.min_cos)
        c_w, _ = _lamp_correction(geom, capture, wrows, rig.min_cos)
        mu_s, se_s = mu_s / c_s[:, None], se_s / c_s[:, None]
        mu_w, se_w = mu_w / c_w[:, None], se_w / c_w[:, None]
    wi, wo = s_acc.mean_vectors(geom)
    fp_i, fp_o = s_acc.footprint()
    peak_w = float(np.nanmax(mu_w[:, 1])) if np.isfinite(mu_w[:, 1]).any() else 0.0
    with np.errstate(invalid="ignore"):
        keep = (
            geom.covered
            & (n_s >= 2)
            & (n_w >= 2)
            & (wi[:, 2] >= rig.min_cos)
            & (wo[:, 2] >= rig.min_cos)
            & (mu_w.min(axis=1) > WHITE_FLOOR * peak_w)
        )
    lit = geom.hit & (wi[:, 2] >= rig.min_cos) & (wo[:, 2] >= rig.min_cos)
    if not keep.any():
        _no_columns(s_acc, w_acc, lit, sample, white, capture)
    rho = np.asarray(rig.white_reflectance)
    cols = np.nonzero(keep)[0]
    fr = rho / math.pi * mu_s[cols] / mu_w[cols] / exposure_ratio
    rel = np.sqrt(
        (se_s[cols] / np.maximum(np.abs(mu_s[cols]), 1e-300)) ** 2 + (se_w[cols] / mu_w[cols]) ** 2
    )
    se = np.abs(fr) * rel
    valid = (fr >= 0).all(axis=1)
    fr = np.maximum(fr, 0.0)
    weight = n_s[cols].astype(np.float64)  # every pixel counts once (Eqs. 8, 9)
    wi_c, wo_c = wi[cols], wo[cols]
    table = SampleTable.from_vectors(
        wi_c,
        wo_c,
        fr,
        theta_l=capture.theta_l_deg,
        weight=weight,
        valid=valid,
        extra={
            "out_of_plane_deg": out_of_plane_deg(wi_c, wo_c),
            "footprint_i": fp_i[cols],
            "footprint_o": fp_o[cols],
            "se_R": se[:, 0],
            "se_G": se[:, 1],
            "se_B": se[:, 2],
            "column": cols.astype(np.int64),
            "n_pixels": n_s[cols].astype(np.int64),
            "capture": np.full(cols.size, capture.index, dtype=np.int64),
        },
        meta={"channels": rig.channels, "source": f"gonio measure {rig.origin()}"},
    )
    report = {
        "capture": capture.index,
        "theta_l_deg": capture.theta_l_deg,
        "phi_l_deg": capture.phi_l_deg,
        "sample": str(capture.sample),
        "white": str(capture.white),
        "bit_depth": {"sample": bit_depth(sample), "white": bit_depth(white)},
        "sample_rows": list(srows),
        "white_rows": list(wrows),
        "columns": int(cols.size),
        "valid": int(valid.sum()),
        "clipped_sample_pixels": int(s_clip.sum()),
        "clipped_white_pixels": int(w_clip.sum()),
        "exposure_ratio": exposure_ratio,
        "theta_i_max_deg": float(np.max(table.theta_i)),
        "theta_r_range_deg": [float(np.min(table.theta_r)), float(np.max(table.theta_r))],
        "out_of_plane_max_deg": float(np.max(np.abs(table.extra["out_of_plane_deg"]))),
        "elevation_max_deg": float(
            np.degrees(np.arcsin(np.max(np.abs(np.concatenate([wi_c[:, 1], wo_c[:, 1]])))))
        ),
        "cylinder": fit.as_dict(),
    }
    if lamp_report is not None:
        report["finite_lamp"] = lamp_report
    usable = geom.covered  # (not `lit`: a column with every pixel clipped has no wi)
    for which, img, clip in (("sample", sample, s_clip), ("white", white, w_clip)):
        level = clip_level(img, rig.clip_margin)
        warn_clipped(img.path, capture, which, clip, usable, cols, level)
    return CaptureResult(
        capture, table, report, srows, wrows, s_acc.mask, w_acc.mask, s_acc.clip, w_acc.clip
    )


def _lamp_correction(
    geom: ColumnGeometry, capture: Capture, rows: tuple[int, int], min_cos: float
) -> tuple[np.ndarray, dict[str, Any]]:
    """Per column ``E_lamp / E_point`` at the strip's middle row (1 off the cylinder) and where
    the point-lamp formula errs by more than 1 % on the lit columns."""
    from .lamp import irradiance_ratio, point_lamp_error

    mid = np.array([(rows[0] + rows[1]) // 2])
    cols = np.nonzero(geom.hit)[0]
    py = geom.point_y(mid)[0, cols]
    pts = np.stack([geom.px[cols], py, geom.pz[cols]], axis=1)
    nrm = np.stack([geom.nx[cols], np.zeros(cols.size), geom.nz[cols]], axis=1)
    ratio = np.ones(geom.hit.size)
    shape, diam = capture.lamp_shape, capture.lamp_diameter_mm
    ratio[cols] = irradiance_ratio(shape, diam, geom.light, pts, nrm)
    cos_i = np.einsum("ij,ij->i", geom.light[None, :] - pts, nrm)
    cos_i /= np.linalg.norm(geom.light[None, :] - pts, axis=1)
    lit = cos_i > 0
    rep = point_lamp_error(shape, diam, geom.light, pts[lit], nrm[lit], cos_i[lit])
    used = cos_i >= min_cos
    rep["max_error_used_columns"] = float(np.max(np.abs(ratio[cols][used] - 1.0), initial=0.0))
    return np.where(ratio > 0, ratio, 1.0), rep


# ---------------------------------------------------------------------- checks
def _rows(
    rows: tuple[int, int] | None, h: int, capture: Capture, key: str, path: Path
) -> tuple[int, int]:
    if rows is None:
        return h // 4, h - h // 4
    if rows[1] > h:
        raise GonioError(
            f"{capture.label()}: {key} = [{rows[0]}, {rows[1]}] is outside the image "
            f"{path} ({h} rows)"
        )
    return rows


def _check_fit(
    fit: CylinderFit, rig: Rig, path: Path, check: bool, clip_text: str | None = None
) -> None:
    """Fail when the white's profile is not the cylinder's (adding ``clip_text``, what is
    clipped in the white, a possible cause) or not where the rig says."""
    if not check:
        return
    absurd = not (abs(fit.axis_error_px) < fit.rig_radius_px and 0.5 < fit.radius_error + 1 < 2)
    if not np.isfinite(fit.rms) or fit.rms > FIT_RMS_LIMIT or absurd:
        raise GonioError(
            f"{path}: cylinder not found: the white's column profile does not match the "
            f"rig's prediction (relative rms {fit.rms:.3g})"
            + (f"; also, {clip_text}" if clip_text else "")
        )
    if (
        abs(fit.axis_error_px) > rig.axis_tolerance * fit.rig_radius_px
        or abs(fit.radius_error) > rig.radius_tolerance
    ):
        raise GonioError(
            f"{path}: cylinder not where {rig.origin()} says: axis at column "
            f"{fit.axis_column:.1f} (rig {fit.rig_axis_column:.1f}), apparent radius "
            f"{fit.radius_px:.1f} px (rig {fit.rig_radius_px:.1f} px); check radius_mm, "
            "distance_mm, fov_deg, theta_l_deg"
        )


def _no_columns(
    s_acc: _Acc, w_acc: _Acc, lit: np.ndarray, sample: Image, white: Image, capture: Capture
) -> None:
    in_strip = s_acc.mask.shape[0] * int(lit.sum())
    if s_acc.clipped and s_acc.clipped >= 0.99 * in_strip:
        raise GonioError(
            f"{sample.path}: {capture.label()} is entirely clipped ({s_acc.clipped} of the "
            f"strip's {in_strip} pixels on the lit cylinder at saturation)"
        )
    if w_acc.clipped and w_acc.clipped >= 0.99 * w_acc.mask.shape[0] * int(lit.sum()):
        raise GonioError(f"{white.path}: {capture.label()}: the white is entirely clipped")
    raise GonioError(
        f"{sample.path}: {capture.label()}: no usable column (the cylinder is not lit and "
        "seen there, or the white is missing/black)"
    )


def _table_meta(rig: Rig, results: list[CaptureResult]) -> dict[str, Any]:
    from .chart import characterisation_meta

    return {
        **characterisation_meta(rig),
        "units": "1/sr",
        "channels": rig.channels,
        "source": f"gonio measure {rig.origin()}",
        "rig": rig.origin(),
        "white_reflectance": list(rig.white_reflectance),
        "equation": "Eq. 7: fr = rho_white L_sample / (pi L_white)",
        "weight": "pixels averaged per column (each pixel counts once in M1/M2)",
        "gonio_version": __version__,
        "captures": [r.report for r in results],
    }


from .measure_plots import plot_files, write_plots  # noqa: E402  (re-exported)
