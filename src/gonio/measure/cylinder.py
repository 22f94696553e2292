"""Cylinder geometry: camera rays, surface points, normals, local directions (near field).

The camera ray of pixel ``(k, j)`` (row, column) is ``D = (a_j, b_k, -1)`` from the pinhole
``C`` (:meth:`gonio.measure.rig.Camera.ray_slopes`). Its ``x-z`` projection depends on the
column only, so the surface point ``P = C + s_j D`` meets the cylinder ``x^2 + z^2 = R^2`` at a
parameter ``s_j`` shared by the whole column: the normal ``n = (P_x, 0, P_z) / R`` and the
tangent ``t = (n_z, 0, -n_x)`` are per column, only ``P_y = C_y + s_j b_k`` changes along it.

Elliptical profile (``semi_axes = (A, B)``, the paper's proposed fix for grazing angles): the
surface is ``x^2 / A^2 + z^2 / B^2 = 1`` (``A`` across the image along world ``x``, ``B``
along world ``z``, toward the camera). In the scaled coordinates ``(x / A, z / B)`` it is the
unit circle, so the column's line ``(C_x + s a, C_z - s)`` meets it at the closest approach
``s0`` of the scaled line minus its half chord (eq. E1, :func:`front_hit`); the outward normal
is the normalised gradient ``n ∝ (P_x / A^2, 0, P_z / B^2)`` (eq. E2). ``semi_axes=None`` is
the circle of ``radius`` through the original formulas (bit-identical to the circle code).

Local frame (docs/ARCHITECTURE.md): ``z = n``, ``x = t`` (circumferential, horizontal),
``y`` = the cylinder axis. ``wi`` points from ``P`` to the lamp, ``wo`` from ``P`` to the
pinhole, both computed at that very point (near field: they change across the cylinder and
along it; the vertical components are the out-of-plane part, reported, never dropped).

:class:`ColumnGeometry` is the fast separable form used on full photographs;
:func:`pixel_geometry` is a plain per-pixel 3-D implementation (the reference the tests
compare it with).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rig_types import Camera

__all__ = ["ColumnGeometry", "front_hit", "pixel_geometry", "silhouette_columns"]

SemiAxes = tuple[float, float] | None


@dataclass
class ColumnGeometry:
    """Per-column geometry of the cylinder of radius ``radius`` (or the elliptical cylinder of
    ``semi_axes``) seen by ``camera``, lit from ``light`` (world mm). Arrays have length
    ``W`` (image width)."""

    camera: Camera
    radius: float
    light: np.ndarray
    covered: np.ndarray  # the whole pixel footprint (both column edges) is on the cylinder
    a: np.ndarray  # ray x slope per column
    b: np.ndarray  # ray y slope per row
    hit: np.ndarray  # the column's rays meet the cylinder
    s: np.ndarray  # ray parameter of the (front) hit, NaN where no hit
    px: np.ndarray
    pz: np.ndarray
    nx: np.ndarray
    nz: np.ndarray
    semi_axes: SemiAxes = None

    @classmethod
    def build(
        cls, camera: Camera, radius: float, light: np.ndarray, semi_axes: SemiAxes = None
    ) -> ColumnGeometry:
        a, b = camera.ray_slopes()
        cx, _, cz = camera.position
        hit, s = front_hit(a, cx, cz, radius, semi_axes)
        edges = (np.arange(camera.width + 1) - camera.cx) / camera.f_px
        edge_hit, _ = front_hit(edges, cx, cz, radius, semi_axes)
        covered = edge_hit[:-1] & edge_hit[1:]
        px = cx + s * a
        pz = cz - s
        if semi_axes is None:
            nx, nz = px / radius, pz / radius
        else:
            nx, nz = _ellipse_normal(px, pz, semi_axes)
        return cls(
            camera=camera,
            radius=float(radius),
            light=np.asarray(light, float),
            covered=covered,
            a=a,
            b=b,
            hit=hit,
            s=s,
            px=px,
            pz=pz,
            nx=nx,
            nz=nz,
            semi_axes=None if semi_axes is None else (float(semi_axes[0]), float(semi_axes[1])),
        )

    # --------------------------------------------------------------- per column terms
    @property
    def tangent_light(self) -> np.ndarray:
        """``t . (L - P)`` per column (mm)."""
        lx, _, lz = self.light
        return self.nz * (lx - self.px) - self.nx * (lz - self.pz)

    @property
    def normal_light(self) -> np.ndarray:
        """``n . (L - P)`` per column (mm)."""
        lx, _, lz = self.light
        return self.nx * (lx - self.px) + self.nz * (lz - self.pz)

    @property
    def horizontal_light_sq(self) -> np.ndarray:
        """``|L - P|^2`` without the vertical part, per column (mm^2)."""
        lx, _, lz = self.light
        return (lx - self.px) ** 2 + (lz - self.pz) ** 2

    def point_y(self, rows: np.ndarray) -> np.ndarray:
        """``P_y`` (mm) of pixels ``(rows, all columns)``, shape ``(len(rows), W)``."""
        cy = self.camera.position[1]
        return cy + self.b[rows][:, None] * self.s[None, :]

    def light_distance(self, rows: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        """``|L - P|`` (mm) per pixel, shape ``(len(rows), W)``."""
        dy = (self.light[1] - self.point_y(rows)).astype(dtype)
        return np.sqrt(self.horizontal_light_sq.astype(dtype)[None, :] + dy * dy)

    def irradiance_factor(self, rows: np.ndarray) -> np.ndarray:
        """``cos(theta_i) / |L - P|^2`` (1/mm^2): irradiance of a unit-intensity point lamp."""
        r = self.light_distance(rows)
        return self.normal_light[None, :] / (r**3)

    def local_wi(self, rows: np.ndarray) -> np.ndarray:
        """Unit vectors to the lamp in the local frame, shape ``(len(rows), W, 3)``."""
        r = self.light_distance(rows)
        dy = self.light[1] - self.point_y(rows)
        e = np.broadcast_to(self.tangent_light[None, :], r.shape)
        c = np.broadcast_to(self.normal_light[None, :], r.shape)
        return np.stack([e / r, dy / r, c / r], axis=-1)

    def local_wo(self, rows: np.ndarray) -> np.ndarray:
        """Unit vectors to the camera in the local frame, shape ``(len(rows), W, 3)``."""
        a = self.a[None, :]
        b = self.b[rows][:, None]
        norm = np.sqrt(a * a + b * b + 1.0)
        tx = -(self.nz * self.a + self.nx)[None, :]  # t . (-D), D = (a, b, -1)
        nz = -(self.nx * self.a - self.nz)[None, :]  # n . (-D)
        shape = norm.shape
        return np.stack(
            [
                np.broadcast_to(tx, shape) / norm,
                -b / norm * np.ones(shape),
                np.broadcast_to(nz, shape) / norm,
            ],
            axis=-1,
        )

    def predicted_axis_and_radius(self) -> tuple[float, float]:
        """Image column of the cylinder axis and apparent radius (pixels) from the rig."""
        cam = self.camera
        cx, _, cz = cam.position
        if self.semi_axes is None:
            rho = np.hypot(cx, cz)
            centre = np.arctan2(-cx, cz)  # direction of the axis seen from the pinhole
            half = np.arcsin(self.radius / rho)
            left = cam.cx + cam.f_px * np.tan(centre - half)
            right = cam.cx + cam.f_px * np.tan(centre + half)
            return float(0.5 * (left + right)), float(0.5 * (right - left))
        # tangents to the unit circle from the scaled pinhole (x / A, z / B); a scaled
        # direction at angle g (slope tan g) is the slope (A / B) tan g in the world
        sa, sb = self.semi_axes
        rho = np.hypot(cx / sa, cz / sb)
        centre = np.arctan2(-cx / sa, cz / sb)
        half = np.arcsin(1.0 / rho)
        left = cam.cx + cam.f_px * (sa / sb) * np.tan(centre - half)
        right = cam.cx + cam.f_px * (sa / sb) * np.tan(centre + half)
        return float(0.5 * (left + right)), float(0.5 * (right - left))


def _ellipse_normal(
    px: np.ndarray, pz: np.ndarray, semi_axes: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normal ``(n_x, n_z)`` of ``x^2/A^2 + z^2/B^2 = 1`` at ``(px, pz)`` (eq. E2)."""
    gx, gz = px / semi_axes[0] ** 2, pz / semi_axes[1] ** 2
    norm = np.hypot(gx, gz)
    return gx / norm, gz / norm


def front_hit(
    a: np.ndarray, cx: float, cz: float, radius: float, semi_axes: SemiAxes = None
) -> tuple[np.ndarray, ...]:
    """Front intersection parameter ``s`` of the x-z lines ``(cx + s a, cz - s)`` with the
    circle of ``radius`` (or the ellipse of ``semi_axes``, eq. E1), from the closest approach
    ``s0`` (stable when the camera is far: no cancellation in ``b^2 - 4ac``). Returns
    ``(hit, s)``, ``s`` NaN where no hit."""
    if semi_axes is not None:
        sa, sb = semi_axes
        ux, uz, ox, oz = a / sa, -1.0 / sb, cx / sa, cz / sb  # the scaled line
        uu = ux * ux + uz * uz
        s0 = -(ox * ux + oz * uz) / uu
        q = (ox + s0 * ux) ** 2 + (oz + s0 * uz) ** 2
        hit = q < 1.0
        s = np.where(hit, s0 - np.sqrt(np.maximum(1.0 - q, 0.0) / uu), np.nan)
        return hit, s
    uu = a * a + 1.0
    s0 = -(cx * a - cz) / uu
    q = (cx + s0 * a) ** 2 + (cz - s0) ** 2  # squared distance of the line to the axis
    hit = q < radius * radius
    s = np.where(hit, s0 - np.sqrt(np.maximum(radius * radius - q, 0.0) / uu), np.nan)
    return hit, s


def silhouette_columns(geom: ColumnGeometry) -> tuple[float, float]:
    """First and last image columns (continuous) whose centre rays meet the cylinder."""
    idx = np.nonzero(geom.hit)[0]
    if idx.size == 0:
        return float("nan"), float("nan")
    return float(idx[0]), float(idx[-1])


def pixel_geometry(
    camera: Camera,
    radius: float,
    light: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    semi_axes: SemiAxes = None,
) -> dict[str, np.ndarray]:
    """Reference per-pixel geometry with plain 3-D vectors (float64), for given pixel lists.

    Returns ``hit``, ``point`` (N, 3) world mm, ``normal`` (N, 3), ``wi``/``wo`` (N, 3) in
    the local frame, ``r_light`` (mm) and ``cos_i``. Independent of :class:`ColumnGeometry`:
    normalised ray directions, the generic ray-cylinder quadratic, explicit frames. With
    ``semi_axes`` the surface is the quadric ``p^T M p = 1``, ``M = diag(1/A^2, 0, 1/B^2)``,
    solved with the textbook root ``(-b - sqrt(b^2 - 4ac)) / 2a`` and ``n ∝ M p``.
    """
    rows = np.asarray(rows)
    cols = np.asarray(cols)
    u = (cols + 0.5 - camera.cx) / camera.f_px
    v = -(rows + 0.5 - camera.cy) / camera.f_px
    d = np.stack([u, v, -np.ones_like(u)], axis=-1).astype(np.float64)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.asarray(camera.position, dtype=np.float64)
    if semi_axes is None:
        hit, p, n = _circle_hits(o, d, radius)
    else:
        hit, p, n = _quadric_hits(o, d, semi_axes)
    y_axis = np.array([0.0, 1.0, 0.0])
    x_axis = np.cross(y_axis, n)
    to_light = np.asarray(light, dtype=np.float64) - p
    r_light = np.linalg.norm(to_light, axis=1)
    l_world = to_light / r_light[:, None]
    v_world = -d
    frame = np.stack([x_axis, np.broadcast_to(y_axis, n.shape), n], axis=1)  # (N, 3, 3)
    wi = np.einsum("nij,nj->ni", frame, l_world)
    wo = np.einsum("nij,nj->ni", frame, v_world)
    return {
        "hit": hit,
        "point": p,
        "normal": n,
        "wi": wi,
        "wo": wo,
        "r_light": r_light,
        "cos_i": wi[:, 2],
    }


def _circle_hits(o: np.ndarray, d: np.ndarray, radius: float) -> tuple[np.ndarray, ...]:
    """``(hit, point, normal)`` of unit rays ``o + t d`` on the circular cylinder."""
    # |(o + t d) projected on x-z|^2 = R^2: closest approach t0, then the half chord
    dxz = d[:, [0, 2]]
    oxz = o[[0, 2]]
    qa = np.sum(dxz * dxz, axis=1)
    t0 = -(dxz @ oxz) / qa
    closest = oxz[None, :] + t0[:, None] * dxz
    q = np.sum(closest * closest, axis=1)
    hit = q < radius**2
    t = t0 - np.sqrt(np.maximum(radius**2 - q, 0.0) / qa)
    p = o + t[:, None] * d
    n = np.stack([p[:, 0], np.zeros_like(t), p[:, 2]], -1) / radius
    return hit, p, n


def _quadric_hits(
    o: np.ndarray, d: np.ndarray, semi_axes: tuple[float, float]
) -> tuple[np.ndarray, ...]:
    """``(hit, point, normal)`` of unit rays ``o + t d`` on ``p^T M p = 1``."""
    m = np.array([1.0 / semi_axes[0] ** 2, 0.0, 1.0 / semi_axes[1] ** 2])
    qa = np.sum(d * d * m, axis=1)
    qb = 2.0 * np.sum(o * d * m, axis=1)
    qc = float(np.sum(o * o * m)) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    hit = disc > 0
    t = (-qb - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * qa)
    p = o + t[:, None] * d
    g = p * m
    n = g / np.linalg.norm(g, axis=1, keepdims=True)
    return hit, p, n


# ---------------------------------------------------------------------- finding the cylinder
@dataclass
class CylinderFit:
    """Where the cylinder is in a photograph, compared with where the rig says it is."""

    axis_column: float  # fitted silhouette centre (pixels)
    radius_px: float  # fitted apparent radius (pixels)
    rig_axis_column: float
    rig_radius_px: float
    rms: float  # residual of the normalised profile fit (0 = perfect)

    @property
    def axis_error_px(self) -> float:
        return self.axis_column - self.rig_axis_column

    @property
    def radius_error(self) -> float:
        """Relative error of the apparent radius."""
        return self.radius_px / self.rig_radius_px - 1.0

    def as_dict(self) -> dict[str, float]:
        return {
            "axis_column": self.axis_column,
            "radius_px": self.radius_px,
            "rig_axis_column": self.rig_axis_column,
            "rig_radius_px": self.rig_radius_px,
            "axis_error_px": self.axis_error_px,
            "radius_error": self.radius_error,
            "rms": self.rms,
        }


def predicted_white_profile(geom: ColumnGeometry, rows: np.ndarray) -> np.ndarray:
    """Relative radiance of a Lambertian white per column (mean over ``rows``, at most 9 of
    them evenly spread), 0 off the cylinder, in shadow or facing away from the camera."""
    rows = np.asarray(rows)
    if rows.size > 9:
        rows = rows[np.linspace(0, rows.size - 1, 9).round().astype(int)]
    g = np.where(geom.hit, geom.irradiance_factor(rows).mean(axis=0), 0.0)
    wo_z = geom.local_wo(rows)[..., 2].mean(axis=0)
    g = np.where(geom.hit & (wo_z > 0) & (g > 0), g, 0.0)
    return np.nan_to_num(g, nan=0.0)


def fit_cylinder(profile: np.ndarray, geom: ColumnGeometry, rows: np.ndarray) -> CylinderFit:
    """Fit the measured white column profile with the rig's predicted one.

    The prediction (Lambertian white, point lamp, the rig's geometry) is shifted by ``s``
    pixels and stretched by ``k`` about the rig's silhouette centre; ``(s, k)`` come from a
    coarse grid then a least-squares refinement, the amplitude in closed form. The fitted
    axis column is the rig's plus ``s``, the apparent radius the rig's times ``k``.
    """
    from scipy.optimize import least_squares

    pred = predicted_white_profile(geom, rows)
    c0, r0 = geom.predicted_axis_and_radius()
    m = np.nan_to_num(np.asarray(profile, dtype=np.float64), nan=0.0)
    peak = float(np.max(m)) if m.size else 0.0
    if peak <= 0 or float(np.max(pred)) <= 0:
        return CylinderFit(np.nan, np.nan, c0, r0, np.inf)
    m = m / peak
    pred = pred / float(np.max(pred))
    x = np.arange(m.size) + 0.5

    def model(s: float, k: float) -> np.ndarray:
        p = np.interp(c0 + (x - c0 - s) / k, x, pred, left=0.0, right=0.0)
        amp = float(p @ m) / max(float(p @ p), 1e-12)
        return amp * p

    best = (np.inf, 0.0, 1.0)
    for s in np.linspace(-0.5 * r0, 0.5 * r0, 41):
        for k in np.linspace(0.8, 1.25, 19):
            err = float(np.sum((model(s, k) - m) ** 2))
            if err < best[0]:
                best = (err, s, k)
    res = least_squares(
        lambda q: model(q[0], q[1]) - m,
        x0=[best[1], best[2]],
        x_scale=[max(r0 * 0.01, 1.0), 0.01],
        diff_step=[1e-3, 1e-4],
    )
    s, k = (float(v) for v in res.x)
    rms = float(np.sqrt(np.mean((model(s, k) - m) ** 2) / max(np.mean(m**2), 1e-12)))
    return CylinderFit(c0 + s, r0 * k, c0, r0, rms)
