"""Checks of a capture's photographs before and after Eq. 7 (used by :mod:`.extract`).

* The photographs of a capture (and their dark frames) must have one size and one bit depth.
* A sample or white photograph must be colour (the rig's channels are R, G, B: gonio has no
  monochrome mode) and finite in the strips it is measured on: a NaN or infinite pixel there
  is a broken file, not a clipped one.
* A clipped white is an error when it is more than :data:`WHITE_CLIP_LIMIT` of the white
  strip on the cylinder (Eq. 7 divides every column by it), and named by the "cylinder not
  found" error when there is any. Fewer clipped white pixels, and every clipped sample pixel
  (a clipped specular peak), are dropped with a warning on the ``gonio`` logger.
* A 16-bit photograph whose strips top out at ``2^k - 1`` (a 12-bit camera in a 16-bit file)
  in :data:`PLATEAU_PIXELS` or more pixels, with no ``[camera] saturation``, is refused: its
  clipped pixels would be taken as measurements (clipping is judged at 65535).
* A dark frame must not be brighter than the photograph it is subtracted from: more than
  :data:`DARK_ABOVE_LIMIT` of the strips' pixels more than :data:`DARK_SIGMAS` times the dark
  frame's own noise below it means a dark frame of another exposure, ISO or scene (a dark 8x
  too bright biased fr by up to 25 % in the dim columns, with no warning).
* A sample strip whose median ``beta = pi fr`` is below :data:`BLACK_BETA` in every channel
  (darker than any print) warns: its rows are on the background, not on the sample.
* Across captures (a warning): at the same half-angle theta_h, neighbouring captures (in
  theta_l) must agree on fr_G within a factor :data:`AGREE_FACTOR` (median over 2-degree
  theta_h bins), and no more than :data:`AGREE_OFF_BINS` of the bins may be off by more,
  which leaves room for their few degrees of theta_d; a photograph flipped upside down
  (sample and white strips swapped) or a wrong ``exposure_ratio`` moves the median, a sample
  photograph swapped with a neighbouring capture's the bins near the terminator.
"""

from __future__ import annotations

import itertools
import logging
from pathlib import Path
from typing import Any

import numpy as np

from .images import Image, ImageError, bit_depth, check_alike
from .rig_types import Capture, Rig

__all__ = [
    "AGREE_FACTOR",
    "AGREE_OFF_BINS",
    "BLACK_BETA",
    "DARK_ABOVE_LIMIT",
    "DARK_SIGMAS",
    "WHITE_CLIP_LIMIT",
    "check_dark",
    "check_photo",
    "clip_level",
    "same_depth",
    "same_size",
    "warn_black_samples",
    "warn_clipped",
    "warn_disagreeing_captures",
    "white_clip_text",
]

log = logging.getLogger("gonio")
WHITE_CLIP_LIMIT = 0.01  # fraction of the white strip's pixels on the cylinder
AGREE_FACTOR = 2.0  # neighbouring captures' fr_G at the same theta_h (median ratio) ...
AGREE_OFF_BINS = 0.1  # ... or the fraction of theta_h bins off by more than that
PLATEAU_PIXELS = 10  # pixels at 2^k - 1 that make a hidden clip level
DARK_SIGMAS = 5.0  # a pixel this many dark-frame noise sigmas below its dark frame ...
DARK_ABOVE_LIMIT = 0.05  # ... in more than this fraction of the strips' pixels: refused
BLACK_BETA = 0.002  # a sample strip's median radiance factor below this: not on the sample


def check_photo(
    img: Image, rig: Rig, capture: Capture, strips: list[tuple[str, tuple[int, int]]]
) -> None:
    """Refuse a 1-channel photograph and NaN/inf pixels in the ``strips`` ``(name, rows)``
    it is measured on; non-finite pixels elsewhere are only a warning (they are not used)."""
    if img.meta.get("file_channels") == 1:
        raise ImageError(
            f"{img.path}: a 1-channel (monochrome) photograph, but the "
            f"rig's channels ({rig.channels}) are R, G, B and gonio has no monochrome mode; "
            "give the camera's colour (RGB or RAW) photograph"
        )
    if np.issubdtype(img.data.dtype, np.integer):
        _check_bit_plateau(img, rig, strips)
        return
    bad = ~np.isfinite(img.data).all(axis=2)
    if not bad.any():
        return
    inside = [(name, rows, int(bad[rows[0] : rows[1]].sum())) for name, rows in strips]
    inside = [s for s in inside if s[2]]
    if inside:
        where = ", ".join(
            f"{n} in the {name} strip (rows {r[0]}..{r[1] - 1})" for name, r, n in inside
        )
        raise ImageError(
            f"{img.path}: {sum(s[2] for s in inside)} NaN/inf pixel(s), "
            f"{where}; a photograph's values must be finite"
        )
    log.warning(
        "%s: %s: %d NaN/inf pixel(s) outside the sample and white strips (not used)",
        capture.label(),
        img.path,
        int(bad.sum()),
    )


def _check_bit_plateau(img: Image, rig: Rig, strips: list[tuple[str, tuple[int, int]]]) -> None:
    """Refuse a 16-bit photograph whose strips top out at ``2^k - 1`` (k = 8, 10, 12, 14) in
    :data:`PLATEAU_PIXELS` or more pixels while clipping is judged at the file's full scale:
    a camera of k bits in a 16-bit file clips there, unseen."""
    if rig.saturation is not None or img.saturation != np.iinfo(img.data.dtype).max:
        return
    rows = np.concatenate([np.arange(*r) for _, r in strips])
    data = img.data[rows]
    top = int(data.max(initial=0))
    bits = next((k for k in (8, 10, 12, 14) if top == 2**k - 1 < img.saturation), None)
    n = int((data == top).any(axis=2).sum()) if bits else 0
    if n >= PLATEAU_PIXELS:
        raise ImageError(
            f"{img.path}: {n} pixels of the strips sit at {top} = 2^{bits} - 1, the "
            f"photograph's maximum, but clipping is judged at {img.saturation:g}: a "
            f"{bits}-bit camera in a {8 * img.data.dtype.itemsize}-bit file clips there; set "
            f"[camera] saturation = {top}"
        )


def check_dark(img: Image, dark: Image, strips: list[tuple[str, tuple[int, int]]]) -> None:
    """Refuse a dark frame brighter than the photograph ``img`` in the ``strips`` ``(name,
    rows)`` (see the module doc). The noise is the dark frame's G spread over those rows
    (1.4826 MAD, at least 1 count for integer frames), the frames' sizes already agree."""
    if img.shape != dark.shape or bit_depth(img) != bit_depth(dark):
        return  # the size and depth checks name both files
    rows = np.concatenate([np.arange(*r) for _, r in strips])
    d = dark.data[rows, :, 1].astype(np.float64)
    v = img.data[rows, :, 1].astype(np.float64)
    ok = np.isfinite(d) & np.isfinite(v)
    if not ok.any():
        return
    d, v = d[ok], v[ok]
    sigma = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    if np.issubdtype(dark.data.dtype, np.integer):
        sigma = max(sigma, 1.0)
    below = v < d - DARK_SIGMAS * sigma
    if sigma > 0 and below.mean() > DARK_ABOVE_LIMIT:
        raise ImageError(
            f"{dark.path}: dark frame is brighter than {img.path} in {below.mean():.0%} of "
            f"the strips' pixels (median {np.median(d[below] - v[below]):.3g} above it, noise "
            f"{sigma:.3g}): a dark frame of another exposure, ISO or scene?"
        )


def clip_level(img: Image, margin: float) -> str:
    """How an image's clipped pixels were judged, for messages."""
    sat = img.meta.get("saturation", img.saturation)
    if sat is None:
        if img.meta.get("format") == "hdr-merge" or "frames" in img.meta:
            return "clipped in every frame of the bracket"
        return "not finite"
    return f"at or above {sat * (1.0 - margin):g}: saturation {sat:g} less clip_margin {margin:g}"


def white_clip_text(img: Image, clipped: int, pixels: int, margin: float) -> str:
    """What is wrong with a clipped white strip (for an error that names ``img.path``)."""
    return (
        f"the white strip is clipped in {clipped} of its "
        f"{pixels} pixels on the cylinder ({clip_level(img, margin)}); lower the exposure "
        "of the white (or give it an HDR bracket)"
    )


def warn_clipped(
    path: Path,
    capture: Capture,
    which: str,
    clip: np.ndarray,
    usable: np.ndarray,
    kept: np.ndarray,
    level: str,
) -> None:
    """Warn that clipped pixels of a strip were dropped: ``clip`` (rows, W) the strip's clipped
    pixels, ``usable`` (W,) the columns that could be measured, ``kept`` the table's columns."""
    cols = clip.any(axis=0) & usable
    n = int(clip[:, cols].sum())
    if not n:
        return
    lost = int(np.count_nonzero(cols & ~np.isin(np.arange(cols.size), kept)))
    if which == "sample":
        effect = (
            "the fit will miss the specular peak there; lower the exposure or photograph the "
            "sample as an HDR bracket (sample = [...] with sample_exposures, docs/rig.md)"
        )
    else:
        effect = "Eq. 7 is biased in the columns kept; lower the exposure of the white"
    partly = int(cols.sum()) - lost
    log.warning(
        "%s: %s: %d clipped %s pixel(s) (%s) dropped: %d column(s) lost from the table, %d "
        "averaged over their unclipped rows only; %s",
        capture.label(),
        path,
        n,
        which,
        level,
        lost,
        partly,
        effect,
    )


def same_size(*imgs: Image | None) -> None:
    """Refuse images of another size than the first (naming both)."""
    first = imgs[0]
    assert first is not None
    for im in imgs[1:]:
        if im is not None and im.shape != first.shape:
            check_alike(first, im, "image", _CAPTURE)


def same_depth(sample: Image, white: Image, dark: Image | None, white_dark: Image | None) -> None:
    """Refuse images of one capture with different full scales (8 vs 16 bit, int vs float):
    Eq. 7 divides their counts, so a mix would be off by 257x or 65535x."""
    for a, b in [(sample, white), (sample, dark), (white, white_dark)]:
        if b is not None and bit_depth(a) != bit_depth(b):
            check_alike(a, b, "image", _CAPTURE)


_CAPTURE = "photograph of a capture"  # which images must agree (check_alike's messages)


def warn_black_samples(tables: list[tuple[Capture, Any]]) -> None:
    """Warn for each capture (``(capture, SampleTable)``) whose sample strip measures a median
    radiance factor ``beta = pi fr`` below :data:`BLACK_BETA` in every channel: darker than
    any print (a black ink reflects about 1 %), i.e. the strip's rows on the background or
    the gap between the bands rather than on the sample."""
    for cap, t in tables:
        if len(t) == 0:
            continue
        beta = np.pi * np.median(t.rgb, axis=0)
        if float(np.max(beta)) < BLACK_BETA:
            log.warning(
                "%s: the sample strip measures beta %.2g %% (median, largest channel), darker "
                "than any print: are sample_rows on the sample, not on the background or the "
                "gap between the bands?",
                cap.label(),
                100 * float(np.max(beta)),
            )


def warn_disagreeing_captures(tables: list[tuple[Capture, Any]]) -> None:
    """Warn where neighbouring captures (``(capture, SampleTable)``, sorted by theta_l)
    disagree at the same half-angle (see the module doc); bins whose median fr_G is below 1 %
    of the largest are left out (noise), and pairs sharing fewer than 3 bins are not compared."""
    rows = []
    for cap, t in sorted(tables, key=lambda ct: ct[0].theta_l_deg):
        h = t.wi + t.wo
        th = np.degrees(np.arccos(np.clip(h[:, 2] / np.linalg.norm(h, axis=1), -1.0, 1.0)))
        rows.append((cap, np.floor(th / 2.0), t.rgb[:, 1]))
    top = max((float(np.max(g, initial=0.0)) for _, _, g in rows), default=0.0)
    for (ca, ba, ga), (cb, bb, gb) in itertools.pairwise(rows):
        ratios = []
        for b in np.intersect1d(ba, bb):
            ma, mb = float(np.median(ga[ba == b])), float(np.median(gb[bb == b]))
            if min(ma, mb) > 0.01 * top:
                ratios.append(mb / ma)
        if len(ratios) < 3:
            continue
        q = np.asarray(ratios)
        r = float(np.median(q))
        off = float(np.mean((q > AGREE_FACTOR) | (q < 1.0 / AGREE_FACTOR)))
        if not 1.0 / AGREE_FACTOR < r < AGREE_FACTOR or off > AGREE_OFF_BINS:
            log.warning(
                "%s and %s disagree: at the same half-angle theta_h, fr_G of the second is "
                "%.3gx the first's (median over %d bins of 2 deg; %.0f%% of the bins off by "
                "more than %gx); a photograph flipped, swapped with another capture's, or a "
                "wrong exposure_ratio?",
                ca.label(),
                cb.label(),
                r,
                len(ratios),
                100 * off,
                AGREE_FACTOR,
            )
