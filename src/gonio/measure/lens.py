"""The real camera: roll, Brown–Conrady lens distortion, vignetting; rectification to the pinhole.

The rig's ideal camera (:class:`gonio.measure.rig.Camera`) is a level pinhole: the ray of pixel
``(k, j)`` is ``(a_j, b_k, -1)``. A real camera differs from it by

* **roll** ``rho`` (``[camera] roll_deg``): the camera is turned by ``rho`` counter-clockwise
  about its optical axis, seen from behind it; the image's x axis is the world direction
  ``(cos rho, sin rho, 0)`` and its up axis ``(-sin rho, cos rho, 0)``;
* **distortion** ``k1, k2, p1, p2`` (``[camera] distortion``) in OpenCV's convention: on the
  normalised image coordinates ``x = (u - cx) / f``, ``y = (v - cy) / f`` (``v`` down),
  ``r^2 = x^2 + y^2``::

      x_d = x (1 + k1 r^2 + k2 r^4) + 2 p1 x y + p2 (r^2 + 2 x^2)
      y_d = y (1 + k1 r^2 + k2 r^4) + p1 (r^2 + 2 y^2) + 2 p2 x y

  (``cv2.calibrateCamera`` returns exactly these; at the paper's 8.5 deg field the corner has
  ``r = 0.09``, so ``k1`` must be large for a visible effect);
* **vignetting** (``[camera] vignetting = [v1, v2, ...]``): the recorded value is the radiance
  times ``V = 1 + v1 q^2 + v2 q^4 + ...``, ``q`` = distance to the principal point divided by the
  half-diagonal of the image; or a flat-field frame (``[camera] flat_field``), normalised to 1
  at its centre.

:func:`rectify` resamples a photograph into the ideal camera's pixel grid (bilinear, vignetting
divided out), so that everything downstream keeps the column-separable geometry of
:mod:`gonio.measure.cylinder`. Pixels whose source lies outside the strip or the frame, or
touches a clipped (NaN) pixel, become NaN (= not used).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError
from .rig_types import Camera

__all__ = ["CheckerboardError", "Lens", "calibrate_checkerboard", "rectify"]


class CheckerboardError(GonioError):
    """Checkerboard photographs that OpenCV cannot use (names the file)."""


@dataclass(frozen=True)
class Lens:
    """Roll (deg), distortion ``(k1, k2, p1, p2)`` and vignetting coefficients of a camera."""

    distortion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    roll_deg: float = 0.0
    vignetting: tuple[float, ...] = ()

    @property
    def is_ideal(self) -> bool:
        return not any(self.distortion) and self.roll_deg == 0.0 and not self.vignetting

    # ------------------------------------------------------------------ distortion
    def distort(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted -> distorted normalised coordinates (the formula in the module doc)."""
        k1, k2, p1, p2 = self.distortion
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2 * r2
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return xd, yd

    def undistort(self, xd: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`distort` by Newton iteration (to 1e-12 in normalised units)."""
        if not any(self.distortion):
            return xd, yd
        x, y = xd.copy(), yd.copy()
        for _ in range(30):
            fx, fy = self.distort(x, y)
            ex, ey = fx - xd, fy - yd
            if float(np.max(np.abs(ex) + np.abs(ey), initial=0.0)) < 1e-13:
                break
            j = self._jacobian(x, y)
            det = j[0] * j[3] - j[1] * j[2]
            x = x - (j[3] * ex - j[1] * ey) / det
            y = y - (-j[2] * ex + j[0] * ey) / det
        return x, y

    def _jacobian(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        k1, k2, p1, p2 = self.distortion
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2 * r2
        dr = k1 + 2.0 * k2 * r2  # d radial / d r2
        dxx = radial + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x
        dxy = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y
        dyx = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y
        dyy = radial + 2 * y * y * dr + 6 * p1 * y + 2 * p2 * x
        return dxx, dxy, dyx, dyy

    # ------------------------------------------------------------------ rays
    def pixel_rays(self, cam: Camera, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """World ray slopes ``(a, b)`` (ray ``(a, b, -1)``) of continuous pixel positions
        ``(u, v)`` (``u = j + 0.5`` is the centre of column ``j``)."""
        x, y = self.undistort((u - cam.cx) / cam.f_px, (v - cam.cy) / cam.f_px)
        c, s = math.cos(math.radians(self.roll_deg)), math.sin(math.radians(self.roll_deg))
        return x * c + y * s, x * s - y * c

    def project(self, cam: Camera, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Continuous pixel position ``(u, v)`` of the world ray ``(a, b, -1)``."""
        c, s = math.cos(math.radians(self.roll_deg)), math.sin(math.radians(self.roll_deg))
        x, y = a * c + b * s, a * s - b * c  # the roll matrix is its own inverse
        xd, yd = self.distort(x, y)
        return cam.cx + cam.f_px * xd, cam.cy + cam.f_px * yd

    def vignetting_map(self, cam: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``V`` at pixel positions ``(u, v)`` (1 without vignetting coefficients)."""
        if not self.vignetting:
            return np.ones(np.broadcast(u, v).shape)
        half_diag = 0.5 * math.hypot(cam.width, cam.height)
        q2 = ((u - cam.cx) ** 2 + (v - cam.cy) ** 2) / half_diag**2
        out = np.ones_like(q2)
        for i, c in enumerate(self.vignetting):
            out = out + c * q2 ** (i + 1)
        return out


# ---------------------------------------------------------------------- rectification
def rectify(
    data: np.ndarray,
    cam: Camera,
    lens: Lens,
    rows: tuple[int, int],
    flat: np.ndarray | None = None,
) -> tuple[np.ndarray, tuple[int, int]]:
    """Resample the strip ``rows`` of a photograph ``data`` (H, W, C) into the ideal camera.

    Returns a float32 image of the same size (NaN outside what the strip covers) and the
    ideal-camera rows ``[first, end)`` that hold the strip. ``flat`` is a flat-field frame
    ``(H, W)`` (1 at the centre) used instead of the vignetting polynomial.
    """
    h, w = data.shape[:2]
    a, b = cam.ray_slopes()
    r0, r1 = rows
    # ideal rows that can reach the strip: bound the row displacement over the frame
    corners_u = np.array([0.0, w, 0.0, w, w / 2, w / 2])
    corners_v = np.array([r0, r0, r1, r1, r0, r1], dtype=float)
    _, cb = lens.pixel_rays(cam, corners_u, corners_v)
    k_lo = int(max(0, math.floor(cam.cy - float(np.max(cb)) * cam.f_px - 0.5) - 2))
    k_hi = int(min(h, math.ceil(cam.cy - float(np.min(cb)) * cam.f_px - 0.5) + 3))
    kk = np.arange(k_lo, k_hi)
    aa, bb = np.meshgrid(a, b[kk])
    u, v = lens.project(cam, aa, bb)
    x, y = u - 0.5, v - 0.5  # index coordinates of pixel centres
    inside = (x >= 0) & (x <= w - 1) & (y >= r0) & (y <= r1 - 1)
    x0 = np.clip(np.floor(x).astype(np.int64), 0, w - 2)
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 2)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    img = data.astype(np.float32, copy=False)
    out = (
        img[y0, x0] * (1 - fx) * (1 - fy)
        + img[y0, x0 + 1] * fx * (1 - fy)
        + img[y0 + 1, x0] * (1 - fx) * fy
        + img[y0 + 1, x0 + 1] * fx * fy
    )
    if flat is not None:
        ff = flat.astype(np.float64)
        vig = (
            ff[y0, x0] * (1 - fx[..., 0]) * (1 - fy[..., 0])
            + ff[y0, x0 + 1] * fx[..., 0] * (1 - fy[..., 0])
            + ff[y0 + 1, x0] * (1 - fx[..., 0]) * fy[..., 0]
            + ff[y0 + 1, x0 + 1] * fx[..., 0] * fy[..., 0]
        )
    else:
        vig = lens.vignetting_map(cam, u, v)
    out = out / vig[..., None]
    out[~inside] = np.nan
    full = np.full((h, w, data.shape[2]), np.nan, dtype=np.float32)
    full[kk] = out
    used = np.nonzero(inside.any(axis=1))[0]
    if used.size < 2:
        raise GonioError(f"rows [{r0}, {r1}) cover no full row of the rectified image")
    return full, (int(kk[used[0]]), int(kk[used[-1]]) + 1)


def normalise_flat(flat: np.ndarray, cam: Camera) -> np.ndarray:
    """A flat-field frame ``(H, W[, C])`` as ``(H, W)`` relative to its value at the centre."""
    f = flat.astype(np.float64)
    if f.ndim == 3:
        f = f.mean(axis=2)
    k, j = int(cam.cy), int(cam.cx)
    centre = float(np.mean(f[max(k - 2, 0) : k + 3, max(j - 2, 0) : j + 3]))
    if not centre > 0:
        raise GonioError("the flat-field frame is black at the principal point")
    return f / centre


# ---------------------------------------------------------------------- checkerboards
def calibrate_checkerboard(
    paths: Sequence[str | Path], pattern: tuple[int, int], square_mm: float = 1.0
) -> dict[str, object]:
    """Lens distortion from checkerboard photographs with OpenCV's ``calibrateCamera``.

    ``pattern`` is the number of inner corners ``(columns, rows)``. Returns ``distortion``
    ``(k1, k2, p1, p2)``, ``f_px``, ``principal_point_px``, the rms reprojection error (px),
    the number of images used and their ``image_size`` ``[w, h]``. The coefficients are in
    the fit's own normalised coordinates: :func:`distortion_for_camera` converts them. Every
    photograph must show the whole board.
    """
    import cv2

    from .images import read_image

    if len(paths) < 1:
        raise CheckerboardError("no checkerboard photographs given")
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square_mm
    obj_pts, img_pts, size = [], [], None
    for p in paths:
        img = read_image(p, linear=False)  # a board needs no linear values
        g = img.data.astype(np.float64).mean(axis=2)
        top = float(np.percentile(g, 99.5)) or 1.0
        g8 = np.clip(g / top * 255.0, 0, 255).astype(np.uint8)
        if size is not None and g8.shape[::-1] != size:
            raise CheckerboardError(f"{p}: size {g8.shape[::-1]} differs from the first {size}")
        size = g8.shape[::-1]
        found, corners = cv2.findChessboardCorners(g8, pattern)
        if not found:
            raise CheckerboardError(
                f"{p}: checkerboard of {pattern[0]}x{pattern[1]} inner corners not found"
            )
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
        corners = cv2.cornerSubPix(g8, corners, (5, 5), (-1, -1), crit)
        obj_pts.append(obj)
        img_pts.append(corners)
    # the ray model has k1, k2, p1, p2 (no k3): fit exactly those
    flags = cv2.CALIB_FIX_K3
    rms, k, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None, flags=flags)
    d = np.ravel(dist)
    return {
        "distortion": (float(d[0]), float(d[1]), float(d[2]), float(d[3])),
        "k3": float(d[4]) if d.size > 4 else 0.0,
        "f_px": float(0.5 * (k[0, 0] + k[1, 1])),
        # OpenCV's pixel centres are at integers: gonio's principal point is 0.5 px further
        "principal_point_px": (float(k[0, 2]) + 0.5, float(k[1, 2]) + 0.5),
        "rms_px": float(rms),
        "images": len(obj_pts),
        "image_size": [int(size[0]), int(size[1])],
    }


def distortion_for_camera(
    board: dict[str, Any], f_px: float, width: int
) -> tuple[tuple[float, float, float, float], float]:
    """The board's ``(k1, k2, p1, p2)`` for a camera of focal length ``f_px`` at image width
    ``width``, and the scale ``s`` = ``f_px`` over the board's focal length at that width.

    OpenCV's coefficients act on coordinates normalised by the board fit's own focal length;
    the rig normalises by its own (``fov_deg`` or ``focal_length_mm``), at its photographs'
    size. The same displacement in pixels needs ``k1 s^2``, ``k2 s^4``, ``p1 s``, ``p2 s``
    (``x_board = s x_rig``; Brown-Conrady, OpenCV's convention)."""
    k1, k2, p1, p2 = board["distortion"]
    s = f_px / (float(board["f_px"]) * width / float(board["image_size"][0]))
    return (k1 * s**2, k2 * s**4, p1 * s, p2 * s), s
