"""Rendering a real camera: lens distortion and vignetting on top of Mitsuba's pinhole.

Mitsuba renders the rolled pinhole camera itself (:func:`gonio.measure.simulate.render_bands`)
on a film ``oversample`` times finer and wide enough for the distortion. Each real pixel is
then the mean of ``oversample x oversample`` points spread over its area, each point
undistorted (:meth:`gonio.measure.lens.Lens.undistort`) onto that film and read bilinearly,
and finally multiplied by the vignetting ``V``. This inverts the measurement's direction
(distorted pixel -> ideal ray), and the roll comes from Mitsuba's own camera, so a sign error
in :mod:`gonio.measure.lens` does not cancel between simulate and measure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .lens import Lens
from .rig_types import Capture, Rig

if TYPE_CHECKING:
    from .simulate import Band, SimulateOptions

__all__ = ["real_point_y", "render_photo"]


def real_point_y(rig: Rig, w: int, h: int) -> np.ndarray:
    """Height ``P_y`` (mm) where each pixel's ray meets the cylinder (NaN off it), ``(h, w)``,
    for the rig's real camera (roll, distortion, principal point, offset)."""
    cam = rig.camera(w, h)
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    a, b = rig.lens().pixel_rays(cam, u, v)
    cx, cy, cz = cam.position
    if rig.semi_axes_mm is not None:
        from .cylinder import front_hit

        hit, s = front_hit(a, cx, cz, rig.radius_mm, rig.semi_axes_mm)
        return np.where(hit, cy + s * b, np.nan)
    uu = a * a + 1.0
    s0 = -(cx * a - cz) / uu
    q = (cx + s0 * a) ** 2 + (cz - s0) ** 2
    hit = q < rig.radius_mm**2
    s = s0 - np.sqrt(np.maximum(rig.radius_mm**2 - q, 0.0) / uu)
    return np.where(hit, cy + s * b, np.nan)


def render_photo(
    rig: Rig, capture: Capture, bands: Sequence[Band], opts: SimulateOptions
) -> np.ndarray:
    """Radiance ``(H, W, 3)`` recorded by the rig's real camera (see the module doc)."""
    from .simulate import render_bands

    if not any(rig.distortion) and not rig.vignetting:
        return render_bands(rig, capture, bands, opts)
    w, h, s = opts.width, opts.height, max(1, int(opts.oversample))
    cam = rig.camera(w, h)
    lens = Lens(rig.distortion, 0.0, rig.vignetting)  # the roll is Mitsuba's
    sub = (np.arange(s) + 0.5) / s
    uu = (np.arange(w)[:, None] + sub[None, :]).ravel()  # (w s) sub-positions
    vv = (np.arange(h)[:, None] + sub[None, :]).ravel()
    U, V = np.meshgrid(uu, vv)
    x, y = lens.undistort((U - cam.cx) / cam.f_px, (V - cam.cy) / cam.f_px)
    iu, iv = cam.cx + cam.f_px * x, cam.cy + cam.f_px * y
    m = math.ceil(max(float(np.max(np.abs(iu - U))), float(np.max(np.abs(iv - V))), 0.0)) + 2
    film = (s * (w + 2 * m), s * (h + 2 * m), s * (cam.cx + m), s * (cam.cy + m), s * cam.f_px)
    big = render_bands(rig, capture, bands, opts, film=film, spp=max(1, opts.spp // (s * s)))
    fx, fy = s * (iu + m) - 0.5, s * (iv + m) - 0.5  # index coordinates on the big film
    x0 = np.clip(np.floor(fx).astype(np.int64), 0, big.shape[1] - 2)
    y0 = np.clip(np.floor(fy).astype(np.int64), 0, big.shape[0] - 2)
    tx, ty = (fx - x0)[..., None], (fy - y0)[..., None]
    val = (
        big[y0, x0] * (1 - tx) * (1 - ty)
        + big[y0, x0 + 1] * tx * (1 - ty)
        + big[y0 + 1, x0] * (1 - tx) * ty
        + big[y0 + 1, x0 + 1] * tx * ty
    )
    photo = val.reshape(h, s, w, s, 3).mean(axis=(1, 3))
    uc, vc = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return photo * lens.vignetting_map(cam, uc, vc)[..., None]


def flat_field_frame(rig: Rig, w: int, h: int) -> np.ndarray:
    """The radiance a uniform diffuser would record: the vignetting map ``(H, W, 3)``."""
    cam = rig.camera(w, h)
    uc, vc = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return np.repeat(rig.lens().vignetting_map(cam, uc, vc)[..., None], 3, axis=2)
