"""Directions: unit vectors <-> in-plane angles, half and difference vectors.

Conventions (used by every part of gonio)
-----------------------------------------
* Local frame of a surface point: ``z`` is the surface normal ``n``; ``x`` and ``y`` tangent.
  On the cylinder rig ``x`` is the circumferential tangent (horizontal) and ``y`` the cylinder
  axis, so in-plane geometry has ``y = 0``.
* ``wi`` is the unit vector from the surface point **toward the light** (the paper's ``l``),
  ``wo`` the unit vector **toward the viewer** (the paper's ``v``).
* In-plane angles, in degrees: ``theta_i >= 0`` is the angle of ``wi`` from the normal.
  ``theta_r`` is signed: positive on the far side of the normal from the light. With the light
  on the ``+x`` side, ``wi = (sin ti, 0, cos ti)`` and ``wo = (-sin tr, 0, cos tr)``. The mirror
  direction is therefore ``theta_r = theta_i`` and retro-reflection is ``theta_r = -theta_i``.
  This is the frame of the paper's Eq. 10: ``Cx lx vx = -Cxy sin(ti) sin(tr)``.
* Plots of a capture sign ``theta_r`` once for the whole capture (:func:`capture_theta_r`),
  against the lamp's side averaged over the capture, not row by row: on the cylinder the
  row's own plane of incidence flips where the normal passes the lamp, and the per-row angle
  folds back on itself. Where the lamp is on its usual side the two agree; for a goniometer
  sweep (fixed light) they are equal everywhere.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import GonioError

Array = NDArray[np.float64]

#: how far from 1 a direction's length may be (float32 vectors pass; unnormalised ones do not)
UNIT_TOLERANCE = 1e-3

#: axis label of :func:`capture_theta_r` in every plot (``gonio plot``, ``measure --plot``)
CAPTURE_THETA_R_LABEL = "\u03b8r (deg)\n+ away from the lamp"

__all__ = [
    "CAPTURE_THETA_R_LABEL",
    "UNIT_TOLERANCE",
    "capture_theta_r",
    "half_diff_from_vectors",
    "in_plane_angles",
    "in_plane_vectors",
    "normalize",
    "out_of_plane_deg",
    "spherical_to_vector",
    "unit_directions",
    "vectors_from_half_diff",
]


def unit_directions(wi: ArrayLike, wo: ArrayLike) -> tuple[Array, Array]:
    """``wi``, ``wo`` as float64 arrays of unit vectors (shapes ``(..., 3)`` that broadcast),
    or :class:`GonioError` naming the first bad one: wrong shape, NaN/inf, length not 1."""
    wi, wo = _unit_vectors("wi", wi), _unit_vectors("wo", wo)
    try:
        np.broadcast_shapes(wi.shape, wo.shape)
    except ValueError:
        raise GonioError(
            f"wi and wo have shapes {wi.shape} and {wo.shape}: one direction pair per row "
            "(equal shapes, or one of them (1, 3))"
        ) from None
    return wi, wo


def _unit_vectors(name: str, w: ArrayLike) -> Array:
    try:
        a = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GonioError(f"{name}: not an array of directions ({exc})") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise GonioError(f"{name} has shape {a.shape}: expected (N, 3) unit vectors")
    flat = a.reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=1)
    length = np.linalg.norm(np.where(finite[:, None], flat, 1.0), axis=1)
    bad = ~finite | (np.abs(length - 1.0) > UNIT_TOLERANCE)
    if bad.any():
        i = int(np.argmax(bad))
        what = "is NaN/inf" if not finite[i] else f"has length {length[i]:.6g}, not 1"
        raise GonioError(
            f"{name}, direction {i + 1} of {flat.shape[0]}: {flat[i].tolist()} {what} "
            "(directions are unit vectors; gonio.directions.normalize)"
        )
    return a


def normalize(v: ArrayLike) -> Array:
    """Normalise vectors along the last axis (shape ``(..., 3)``)."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def spherical_to_vector(theta_deg: ArrayLike, phi_deg: ArrayLike) -> Array:
    """Unit vector from polar angle ``theta`` and azimuth ``phi`` (degrees), shape ``(..., 3)``."""
    t = np.radians(np.asarray(theta_deg, dtype=np.float64))
    p = np.radians(np.asarray(phi_deg, dtype=np.float64))
    t, p = np.broadcast_arrays(t, p)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def in_plane_vectors(theta_i_deg: ArrayLike, theta_r_deg: ArrayLike) -> tuple[Array, Array]:
    """In-plane angles (degrees) -> ``(wi, wo)`` unit vectors, each shape ``(..., 3)``.

    ``wi = (sin ti, 0, cos ti)``, ``wo = (-sin tr, 0, cos tr)`` (see the module conventions).
    """
    ti = np.radians(np.asarray(theta_i_deg, dtype=np.float64))
    tr = np.radians(np.asarray(theta_r_deg, dtype=np.float64))
    ti, tr = np.broadcast_arrays(ti, tr)
    zero = np.zeros_like(ti)
    wi = np.stack([np.sin(ti), zero, np.cos(ti)], axis=-1)
    wo = np.stack([-np.sin(tr), zero, np.cos(tr)], axis=-1)
    return wi, wo


def in_plane_angles(wi: ArrayLike, wo: ArrayLike) -> tuple[Array, Array]:
    """``(wi, wo)`` -> ``(theta_i, theta_r)`` in degrees, inverse of :func:`in_plane_vectors`.

    ``theta_i = acos(wi_z)``. ``theta_r`` is the angle of ``wo`` projected onto the plane of
    incidence (spanned by ``n`` and ``wi``), signed positive when ``wo`` lies on the far side of
    the normal from the light. At normal incidence the plane of incidence is taken as ``x-z``
    with the light's side at ``+x``. Out-of-plane components (see :func:`out_of_plane_deg`)
    are not folded into these angles.
    """
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    theta_i = np.degrees(np.arccos(np.clip(wi[..., 2], -1.0, 1.0)))
    tangent = _incidence_tangent(wi)
    along = np.sum(wo[..., :2] * tangent, axis=-1)  # > 0 : same side as the light
    theta_r = np.degrees(np.arctan2(-along, wo[..., 2]))
    return theta_i, theta_r


def capture_theta_r(wi: ArrayLike, wo: ArrayLike) -> Array:
    """``theta_r`` (degrees) of one capture's rows, signed in one frame for all of them.

    Positive on the far side of the normal from the capture's lamp, whose side is the mean of
    the rows' ``wi`` tangent components (``+x`` when they cancel). Along a cylinder this runs
    monotonically with the surface normal; it equals :func:`in_plane_angles`' ``theta_r``
    wherever the row's light is on the capture's usual side (every row of a sweep).
    """
    wi = np.asarray(wi, dtype=np.float64).reshape(-1, 3)
    wo = np.asarray(wo, dtype=np.float64).reshape(-1, 3)
    side = wi[:, :2].mean(axis=0)
    norm = float(np.linalg.norm(side))
    side = side / norm if norm > 1e-9 else np.array([1.0, 0.0])
    along = wo[:, :2] @ side
    return np.degrees(np.arctan2(-along, wo[:, 2]))


def out_of_plane_deg(wi: ArrayLike, wo: ArrayLike) -> Array:
    """Angle (degrees) of ``wo`` out of the plane spanned by ``n`` and ``wi``.

    Zero for a perfectly in-plane pair; reported by the measurement code rather than ignored.
    """
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    tangent = _incidence_tangent(wi)
    # plane normal = z x tangent = (-t_y, t_x, 0)
    across = -wo[..., 0] * tangent[..., 1] + wo[..., 1] * tangent[..., 0]
    return np.degrees(np.arcsin(np.clip(across, -1.0, 1.0)))


def _incidence_tangent(wi: Array) -> Array:
    """Unit tangent ``(x, y)`` toward the light's side of the plane of incidence (``+x`` at normal
    incidence, where that plane is undefined)."""
    t = wi[..., :2]
    t_norm = np.linalg.norm(t, axis=-1, keepdims=True)
    default = np.zeros_like(t)
    default[..., 0] = 1.0
    return np.where(t_norm > 1e-12, t / np.where(t_norm > 0, t_norm, 1.0), default)


def _rotate_z(v: Array, angle: Array) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)


def _rotate_y(v: Array, angle: Array) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] + s * v[..., 2], v[..., 1], -s * v[..., 0] + c * v[..., 2]], -1)


def half_diff_from_vectors(wi: ArrayLike, wo: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """Rusinkiewicz (1998) half/difference angles of ``(wi, wo)``, in radians.

    Returns ``(theta_h, phi_h, theta_d, phi_d)``; the difference vector is ``wi`` expressed in
    the frame in which the half vector is the pole (rotate by ``-phi_h`` about ``n``, then by
    ``-theta_h`` about the binormal), as in the MERL reference reader.
    """
    wi = normalize(wi)
    wo = normalize(wo)
    h = normalize(wi + wo)
    theta_h = np.arccos(np.clip(h[..., 2], -1.0, 1.0))
    phi_h = np.arctan2(h[..., 1], h[..., 0])
    d = _rotate_y(_rotate_z(wi, -phi_h), -theta_h)
    theta_d = np.arccos(np.clip(d[..., 2], -1.0, 1.0))
    phi_d = np.arctan2(d[..., 1], d[..., 0])
    return theta_h, phi_h, theta_d, phi_d


def vectors_from_half_diff(
    theta_h: ArrayLike, phi_h: ArrayLike, theta_d: ArrayLike, phi_d: ArrayLike
) -> tuple[Array, Array]:
    """Inverse of :func:`half_diff_from_vectors` (angles in radians) -> ``(wi, wo)``."""
    theta_h, phi_h, theta_d, phi_d = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (theta_h, phi_h, theta_d, phi_d))
    )
    d = np.stack(
        [np.sin(theta_d) * np.cos(phi_d), np.sin(theta_d) * np.sin(phi_d), np.cos(theta_d)], -1
    )
    wi = _rotate_z(_rotate_y(d, theta_h), phi_h)
    h = np.stack(
        [np.sin(theta_h) * np.cos(phi_h), np.sin(theta_h) * np.sin(phi_h), np.cos(theta_h)], -1
    )
    wo = 2.0 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    return wi, wo
