"""The image a Lambertian white cylinder gives through the rig's real camera (the model that
:mod:`gonio.measure.calibrate` fits to the white's photographs)::

    m(u, v) = V(u, v) c(u, v) max(n . (L - P), 0) / |L - P|^3

``P``, ``n``: where the pixel's ray (through the lens: distortion, roll) meets the cylinder and
the normal there; ``c``: the part of the pixel on the cylinder, a linear ramp over one pixel
across the silhouette (a box-filtered pixel; three sub-columns on the silhouette pixels);
``V``: the vignetting; ``L``: a point lamp. The capture's scale is left to the caller.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .lens import Lens
from .rig_types import Capture, Rig

__all__ = ["ray_slopes", "undistorted_pixels", "white_model"]


def undistorted_pixels(
    cam: Any, lens: Lens, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, ...]:
    """``(x, y, width)``: undistorted normalised coordinates of pixel centres ``(u, v)`` and
    the pixel's horizontal extent in ideal pixels (the distortion stretches footprints)."""
    x, y = lens.undistort((u - cam.cx) / cam.f_px, (v - cam.cy) / cam.f_px)
    xl, _ = lens.undistort((u - 0.5 - cam.cx) / cam.f_px, (v - cam.cy) / cam.f_px)
    xr, _ = lens.undistort((u + 0.5 - cam.cx) / cam.f_px, (v - cam.cy) / cam.f_px)
    return x, y, (xr - xl) * cam.f_px


def white_model(
    rig: Rig,
    capture: Capture,
    u: np.ndarray,
    v: np.ndarray,
    w: int,
    h: int,
    xy: tuple[np.ndarray, ...] | None = None,
    edge_flags: np.ndarray | None = None,
) -> Any:
    """Relative radiance of a Lambertian white cylinder at pixel centres ``(u, v)`` (module
    doc), without the scale ``A``; ``xy`` are the pixels' undistorted normalised coordinates
    when already known."""
    cam = rig.camera(w, h)
    lens: Lens = rig.lens()
    x, y, foot = xy if xy is not None else undistorted_pixels(cam, lens, u, v)
    c, sn = math.cos(math.radians(lens.roll_deg)), math.sin(math.radians(lens.roll_deg))
    a, b = _rolled(x, y, c, sn)
    light = capture.light_position()
    out, width = _lambert(cam, rig.radius_mm, light, a, b, foot)
    if edge_flags is not None:
        edge_flags[...] = width < 1.0
    edge = np.nonzero(width < 1.0)[0]  # pixels across the silhouette: 3 sub-columns
    if edge.size:
        sub = np.zeros(edge.size)
        fe = foot[edge]
        for d in (-1.0 / 3.0, 0.0, 1.0 / 3.0):
            da = d * fe / cam.f_px
            ae, be = a[edge] + da * c, b[edge] + da * sn
            sub += _lambert(cam, rig.radius_mm, light, ae, be, fe / 3.0)[0]
        out[edge] = sub / 3.0
    return out * lens.vignetting_map(cam, u, v)


def _rolled(x: np.ndarray, y: np.ndarray, c: float, sn: float) -> tuple[np.ndarray, ...]:
    """World ray slopes ``(a, b)`` (ray ``(a, b, -1)``) of undistorted normalised image
    coordinates ``(x, y)`` (y down) of a camera rolled by ``atan2(sn, c)``."""
    return x * c + y * sn, x * sn - y * c


def ray_slopes(rig: Rig, cam: Any, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """World ray slopes ``(a, b)`` of pixels ``(u, v)`` (continuous coordinates) through the
    rig's real lens (distortion and roll), as :func:`white_model` uses them."""
    lens: Lens = rig.lens()
    x, y, _ = undistorted_pixels(cam, lens, u, v)
    r = math.radians(lens.roll_deg)
    return _rolled(x, y, math.cos(r), math.sin(r))


def _lambert(
    cam: Any, radius: float, light: np.ndarray, a: np.ndarray, b: np.ndarray, width: Any
) -> tuple[np.ndarray, np.ndarray]:
    """``c max(n . (L - P), 0) / |L - P|^3`` of rays ``(a, b, -1)`` from the pinhole, ``c`` the
    covered part of a (sub-)pixel ``width`` px wide; also ``|R - q|`` in such widths (< 1:
    the footprint straddles the silhouette)."""
    cx, cy, cz = cam.position
    uu = a * a + 1.0
    s0 = -(cx * a - cz) / uu
    qx, qz = cx + s0 * a, cz - s0  # closest approach of the ray's x-z line to the axis
    q = np.sqrt(qx * qx + qz * qz)
    pix_mm = width * s0 * np.sqrt(uu) / cam.f_px  # the footprint across the ray at that depth
    cover = np.clip(0.5 + (radius - q) / pix_mm, 0.0, 1.0)
    inside = q < radius
    s = np.where(inside, s0 - np.sqrt(np.maximum(radius * radius - q * q, 0.0) / uu), s0)
    px = np.where(inside, cx + s * a, qx * radius / np.maximum(q, 1e-9))
    pz = np.where(inside, cz - s, qz * radius / np.maximum(q, 1e-9))
    py = cy + s * b
    nx, nz = px / radius, pz / radius
    dx, dy, dz = light[0] - px, light[1] - py, light[2] - pz
    r2 = dx * dx + dy * dy + dz * dz
    e = np.maximum(nx * dx + nz * dz, 0.0) / (r2 * np.sqrt(r2))
    return cover * e, np.abs(radius - q) / pix_mm
