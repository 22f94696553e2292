"""HDR brackets: a weighted linear merge of several exposures of the same scene.

Frame ``k`` has relative exposure ``t_k`` (EXIF ``ExposureTime x ISO / N^2`` or given in the
rig). After dark subtraction its counts ``v_k`` estimate ``x = v_k t_0 / t_k`` in the units of
the first frame. A frame is dropped where any channel is within ``clip_margin`` of its
saturation (per-frame clipping). The others are averaged with inverse-variance weights::

    var_k = (sigma_read^2 + t_k x_hat / (t_0 e)) (t_0 / t_k)^2        (read + shot noise)

``e`` = electrons per count, ``x_hat`` the value from the longest unclipped frame (using the
frame's own noisy counts in its weight would bias the merge). Pixels clipped in every frame
are NaN. The merged image is float32 in first-frame counts with no saturation level; its
``meta["depth"]`` is the frames' own (:func:`.images.bit_depth`), so a merged bracket pairs
with a single photograph (or a dark frame) of that depth.

Float frames (EXR) need the rig's ``[camera] saturation``: without a clip level a clipped
pixel would be merged as a measurement. The frames must agree with each other before they
are merged: same size and bit depth (the
dark frame too), and exposures that the pixels bear out. For each pair of frames adjacent in
exposure, the median ratio of their values over the pixels unclipped in both and above
:data:`BRIGHT` of the longer frame's full scale must be within a factor
:data:`EXPOSURE_TOLERANCE` of the stated ratio ``t_l / t_s``, and the shorter frame must not
be clipped where the longer one is not. A bracket listed in the wrong order, or with a frame
of another scene, fails that.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .images import Image, ImageError, bit_depth, check_alike

__all__ = ["EXPOSURE_TOLERANCE", "merge_bracket"]

EXPOSURE_TOLERANCE = 1.25  # measured / stated exposure ratio of two frames (nominal EXIF
# shutter speeds differ from the real ones by up to ~7 %, black levels bias dim pixels)
MIN_OVERLAP = 20  # pixels needed to check a pair of frames' exposure ratio
BRIGHT = 0.25  # the check uses pixels of the longer frame above this fraction of full scale


def merge_bracket(
    frames: Sequence[Image],
    exposures: Sequence[float],
    dark: Image | None = None,
    *,
    clip_margin: float = 0.02,
    read_noise: float = 3.0,
    electrons_per_count: float = 1.0,
) -> Image:
    """Merge ``frames`` (same size) taken at relative ``exposures`` (see the module doc)."""
    first = frames[0]
    for f in [*frames[1:], *([dark] if dark is not None else [])]:
        what = "dark frame" if f is dark else "bracket frame"
        check_alike(first, f, what, "frame of a bracket, and its dark frame,")
    if len(frames) > 1 and any(f.saturation is None for f in frames):
        f = next(f for f in frames if f.saturation is None)
        raise ImageError(
            f"{f.path}: a bracket frame with no clip level (float data): the merge could not "
            "drop its clipped pixels; give [camera] saturation, the value where the camera "
            "clipped"
        )
    t = np.asarray(exposures, dtype=np.float64)
    if t.size != len(frames) or not (np.isfinite(t).all() and (t > 0).all()):
        raise ImageError(f"{first.path}: bracket exposures {list(exposures)} must be > 0")
    order = np.argsort(-t)  # longest first
    raw = []
    ok = []
    for f in frames:
        v = f.data.astype(np.float64)
        clipped = (
            (v >= f.saturation * (1.0 - clip_margin)).any(axis=2)
            if f.saturation is not None
            else ~np.isfinite(v).all(axis=2)
        )
        if dark is not None:
            v = v - dark.data
        raw.append(v)
        ok.append(~clipped)
    for s, l in zip(order[::-1][:-1], order[::-1][1:], strict=True):
        _check_exposure_ratio(frames[s], frames[l], raw[s], raw[l], ok[s], ok[l], t[l] / t[s])
    est = [v * (t[0] / tk) for v, tk in zip(raw, t, strict=True)]
    x_hat = np.full(first.data.shape, np.nan)
    for k in order[::-1]:  # shortest first, so the longest unclipped frame wins
        x_hat = np.where(ok[k][..., None], est[k], x_hat)
    num = np.zeros(first.data.shape)
    den = np.zeros(first.data.shape)
    for k in range(len(frames)):
        r = t[k] / t[0]
        signal = np.maximum(np.nan_to_num(x_hat) * r, 0.0) / electrons_per_count
        w = np.where(ok[k][..., None], r * r / (read_noise**2 + signal), 0.0)
        num += w * np.where(ok[k][..., None], est[k], 0.0)
        den += w
    with np.errstate(invalid="ignore", divide="ignore"):
        merged = np.where(den > 0, num / den, np.nan).astype(np.float32)
    return Image(
        first.path,
        merged,
        None,
        exposure=first.exposure,
        meta={
            "format": "hdr-merge",
            "frames": [str(f.path) for f in frames],
            "exposures": t.tolist(),
            "clipped_in_all": int((~np.any(ok, axis=0)).sum()),
            "dark_subtracted": dark is not None,
            "depth": bit_depth(first),
        },
    )


def _check_exposure_ratio(
    short: Image,
    long: Image,
    vs: np.ndarray,
    vl: np.ndarray,
    short_ok: np.ndarray,
    long_ok: np.ndarray,
    stated: float,
) -> None:
    """Refuse two frames whose values disagree with their stated exposure ratio ``stated`` =
    ``t_long / t_short`` by more than :data:`EXPOSURE_TOLERANCE`, or clipped where they should
    not be (see the module doc); ``*_ok`` are the unclipped pixels (H, W). Pairs
    with fewer than :data:`MIN_OVERLAP` bright pixels unclipped in both are not checked."""
    if stated > 1.5 and np.count_nonzero(long_ok & ~short_ok) >= MIN_OVERLAP:
        raise ImageError(
            f"{short.path}: bracket frame is clipped in {np.count_nonzero(long_ok & ~short_ok)} "
            f"pixels where {long.path}, stated {stated:.3g}x longer, is not; check the order of "
            "the frames, their exposures (sample_exposures / white_exposures or EXIF) and the "
            "dark frame"
        )
    both = short_ok & long_ok
    a, b = vs[..., 1][both], vl[..., 1][both]  # G, dark-subtracted
    good = np.isfinite(a) & np.isfinite(b) & (a > 0)
    a, b = a[good], b[good]
    if a.size < MIN_OVERLAP:
        return
    full = long.saturation if long.saturation is not None else float(np.max(b))
    top = b >= BRIGHT * full  # chosen by the long frame, whose relative noise is smaller
    if np.count_nonzero(top) < MIN_OVERLAP:
        return
    measured = float(np.median(b[top] / a[top]))
    if not (1.0 / EXPOSURE_TOLERANCE < measured / stated < EXPOSURE_TOLERANCE):
        raise ImageError(
            f"{long.path}: bracket frame is {measured:.3g}x as bright as {short.path} where "
            f"neither is clipped, but their exposures say {stated:.3g}x; check the order of "
            "the frames, their exposures (sample_exposures / white_exposures or EXIF) and the "
            "dark frame"
        )
