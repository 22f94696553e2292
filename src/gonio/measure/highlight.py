"""The lamp direction from the specular highlight of a glossy sample strip.

A glossy (small-roughness) sample on the cylinder shows a narrow highlight where the
half-vector of the directions to the lamp and to the camera equals the surface normal. Seen
from one pixel row, the normal turns with the image column, so the highlight's column fixes
the lamp's azimuth ``theta_l`` given the camera geometry (calibrated from the white first).

1. **Peak column** (:func:`peak_column`), per sampled row of the sample strip: the sample's
   values are divided by the Lambertian shading ``cos(theta_i) / |L - P|^2`` (which would
   drag the peak toward the lamp), then a parabola is fitted to the log of the values
   above ``PEAK_LEVEL`` of the peak (weights = the values: the log's noise is ``sigma /
   value``). A clipped top (NaN, as :func:`gonio.measure.extract.linear_photo` marks it) is
   bridged by the same fit through both unclipped flanks; a Gaussian lobe is exactly a
   parabola in log, a GGX lobe nearly so near its top.
2. **Mirror condition** (:func:`mirror_theta_l`), near field: the camera ray of the peak
   pixel meets the cylinder at ``P`` with normal ``n`` and tangent ``t = (n_z, 0, -n_x)``;
   ``theta_l`` solves ``t . (L(theta_l) - P) / |L - P| + t . (C - P) / |C - P| = 0``, i.e. the
   half-vector has no tangential part (its vertical part, from the lamp's elevation and the
   row, is out of the cylinder's plane of curvature and does not move the peak column). In
   the far field this is ``theta_l = 2 alpha_n - beta_c`` (``alpha_n``: the normal's azimuth,
   ``beta_c``: the camera's), the closed form the tests compare with.
3. **Uncertainty**: the spread of the per-row estimates over ``sqrt(rows)`` (statistical),
   and a type-B floor on the peak column (``PEAK_FLOOR_PX``, or ``PEAK_FLOOR_WIDTH`` times
   the lobe's width or the clipped run's length if larger: lobe asymmetry, pixel footprint,
   BRDF factors besides the lobe) propagated through ``d theta_l / d column``; U95
   is twice their quadrature sum. The camera geometry's own uncertainty is not propagated
   (after the white's calibration it is below 0.01 deg in ``theta_l``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import GonioError
from .rig_types import Capture, Rig

__all__ = ["HighlightEstimate", "highlight_theta_l", "mirror_theta_l", "peak_column"]

PEAK_LEVEL = 0.3  # fit the log-parabola to the values above this fraction of the peak
PEAK_HALF_WINDOW = 6  # columns either side of the peak (or of a clipped run)
# Type-B standard uncertainty of the peak column: the larger of PEAK_FLOOR_PX pixels and
# PEAK_FLOOR_WIDTH times the lobe's width (or the clipped run's length, if longer). The lobe
# is not quite symmetric about the mirror column (the BRDF's other factors and the near
# field); on renders of the paper's rig with alpha 0.02 to 0.15 the peak column's bias was
# at most about 0.01 lobe widths, and with the top clipped (x3 to x30) 0.006 to 0.009
# clipped-run lengths, since the fit then rests on the less symmetric tails (docs/rig.md).
PEAK_FLOOR_PX = 0.05
PEAK_FLOOR_WIDTH = 0.02
MIN_CONTRAST = 4.0  # peak / median of the lit sample profile: below, no highlight
ROWS = 24  # sampled rows of the sample strip per capture


@dataclass
class HighlightEstimate:
    """``theta_l`` of one capture from its sample strip's highlight."""

    capture: int  # index
    theta_l_deg: float
    sigma: float  # standard uncertainty (statistical and floor in quadrature), deg
    sigma_stat: float
    peak_column: float  # mean peak column (continuous pixel coordinate)
    dtheta_dcolumn: float  # deg per pixel
    lobe_px: float  # the lobe's width (Gaussian sd, or the clipped run if longer), pixels
    rows: int  # rows with a peak


def peak_column(values: np.ndarray, level: float = PEAK_LEVEL) -> tuple[float, float, int]:
    """Sub-pixel column (pixel centres at ``j + 0.5``) of the peak of a row profile, the
    lobe's width and the clipped run's length: the vertex ``u`` of a parabola
    ``c2 x^2 + c1 x + c0`` fitted to ``log(values)`` around the maximum (a clipped top, NaN,
    bridged by both flanks), ``sqrt(-1 / (2 c2))`` (the standard deviation of a Gaussian
    lobe, pixels) and the number of clipped columns at the top (0: none). NaNs when there
    is no interior peak."""
    nan = (math.nan, math.nan, 0)
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v) & (v > 0)
    if finite.sum() < 3:
        return nan
    top = int(np.nanargmax(np.where(finite, v, -np.inf)))
    lo, hi = top, top
    while lo > 0 and not np.isfinite(v[lo - 1]):  # a clipped run next to the finite maximum
        lo -= 1
    while hi < v.size - 1 and not np.isfinite(v[hi + 1]):
        hi += 1
    a, b = max(lo - PEAK_HALF_WINDOW, 0), min(hi + PEAK_HALF_WINDOW + 1, v.size)
    idx = np.arange(a, b)
    seg = v[a:b]
    vmax = float(np.nanmax(seg))
    use = np.isfinite(seg) & (seg >= level * vmax)
    x = idx[use] + 0.5
    centre = 0.5 * (lo + hi) + 0.5
    if x.size < 3 or not (x.min() < centre < x.max()):
        return nan
    c2, c1, _ = np.polyfit(x - centre, np.log(seg[use]), 2, w=seg[use] / vmax)
    if not c2 < 0:
        return nan
    u = centre - c1 / (2.0 * c2)
    run = hi - lo  # the clipped columns next to the finite maximum
    return (float(u), math.sqrt(-0.5 / c2), run) if x.min() <= u <= x.max() else nan


def _surface(rig: Rig, w: int, h: int, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """World point ``P`` (3, N) and unit normal ``n`` (3, N) where the rays of pixels
    ``(u, v)`` (continuous coordinates) meet the cylinder, through the rig's lens; NaN off it."""
    from .white_model import ray_slopes

    cam = rig.camera(w, h)
    a, b = ray_slopes(rig, cam, np.atleast_1d(u), np.atleast_1d(v))
    cx, cy, cz = cam.position
    r = rig.radius_mm
    uu = a * a + 1.0
    s0 = -(cx * a - cz) / uu
    q2 = (cx + s0 * a) ** 2 + (cz - s0) ** 2
    s = np.where(q2 < r * r, s0 - np.sqrt(np.maximum(r * r - q2, 0.0) / uu), np.nan)
    p = np.stack([cx + s * a, cy + s * b, cz - s])
    n = np.stack([p[0] / r, np.zeros_like(s), p[2] / r])
    return p, n


def _tangent_sum(cap: Capture, theta: float, p: np.ndarray, t: np.ndarray, c: np.ndarray) -> float:
    """``t . l + t . v`` (unit vectors to lamp and camera) at ``P``: zero at the mirror."""
    lamp = replace(cap, theta_l_deg=theta).light_position() - p
    view = c - p
    return float(t @ lamp / np.linalg.norm(lamp) + t @ view / np.linalg.norm(view))


def mirror_theta_l(rig: Rig, capture: Capture, w: int, h: int, u: float, v: float) -> float:
    """``theta_l`` (deg) whose lamp (at the capture's distance and elevation) mirrors into
    the camera at pixel ``(u, v)`` (module doc, step 2). NaN off the cylinder or when no
    lamp azimuth in (-89, 89) deg does."""
    from scipy.optimize import brentq

    p, n = _surface(rig, w, h, np.array([u]), np.array([v]))
    if not np.isfinite(p).all():
        return math.nan
    p, n = p[:, 0], n[:, 0]
    t = np.array([n[2], 0.0, -n[0]])
    c = np.asarray(rig.camera(w, h).position, dtype=np.float64)
    # far-field start: the normal bisects the directions to lamp and camera
    guess = math.degrees(2 * math.atan2(n[0], n[2]) - math.atan2(c[0] - p[0], c[2] - p[2]))
    f = lambda th: _tangent_sum(capture, th, p, t, c)  # noqa: E731
    grid = np.clip(guess + np.array([-30.0, -10.0, -3.0, 0.0, 3.0, 10.0, 30.0]), -89.0, 89.0)
    vals = [f(g) for g in grid]
    for (g0, f0), (g1, f1) in zip(
        zip(grid, vals, strict=True), zip(grid[1:], vals[1:], strict=True), strict=False
    ):
        if f0 == 0.0:
            return float(g0)
        if f0 * f1 < 0:
            return float(brentq(f, g0, g1, xtol=1e-10))
    return math.nan


def _shading(rig: Rig, cap: Capture, w: int, h: int, u: np.ndarray, v: np.ndarray) -> Any:
    """``cos(theta_i) / |L - P|^2`` at pixels ``(u, v)`` (NaN off the lit cylinder)."""
    p, n = _surface(rig, w, h, u, v)
    d = cap.light_position()[:, None] - p
    r = np.linalg.norm(d, axis=0)
    cos = np.sum(n * d, axis=0) / r
    return np.where(cos > 0, cos / (r * r), np.nan)


def _sample_rows(cap: Capture, h: int, path: str) -> np.ndarray:
    rows = cap.sample_rows or (h // 4, h - h // 4)
    if rows[1] > h:
        raise GonioError(f"{cap.label()}: sample_rows {list(rows)} outside {path}")
    step = max(1, (rows[1] - rows[0]) // ROWS)
    return np.arange(rows[0] + step // 2, rows[1], step)


def _row_estimates(
    rig: Rig, cap: Capture, g: np.ndarray, kk: np.ndarray, w: int, h: int
) -> tuple[list[float], list[float], list[float]]:
    """Per sampled row ``kk`` of the sample's values ``g`` (rows, W) with a clear peak:
    ``theta_l`` (deg), the peak column and the lobe width, the shading divided out at the
    lamp ``cap``."""
    uu, vv = np.meshgrid(np.arange(w) + 0.5, kk + 0.5)
    sh = _shading(rig, cap, w, h, uu.ravel(), vv.ravel()).reshape(g.shape)
    ratio = np.where(np.isfinite(sh), g / np.where(np.isfinite(sh), sh, 1.0), 0.0)
    thetas, cols, widths = [], [], []
    for k in range(kk.size):
        row = ratio[k]  # NaN: clipped; 0: off the lit cylinder
        j, width, run = peak_column(row)
        lit = row[np.isfinite(row) & (row > 0)]
        if not np.isfinite(j) or lit.size < 8:
            continue
        if np.nanmax(lit) < MIN_CONTRAST * float(np.median(lit)):
            continue
        th = mirror_theta_l(rig, cap, w, h, j, float(vv[k, 0]))
        if np.isfinite(th):
            thetas.append(th)
            cols.append(j)
            widths.append(max(width, float(run)))
    return thetas, cols, widths


def highlight_theta_l(rig: Rig, capture: Capture) -> HighlightEstimate:
    """``theta_l`` of ``capture`` from the highlight of its sample strip (module doc), with
    the rig's camera geometry and lamp distance and elevation. Raises :class:`GonioError`
    naming the file when the strip shows no highlight (a matte sample)."""
    from .extract import linear_photo

    data, img = linear_photo(rig, capture, "sample")
    h, w = img.shape
    kk = _sample_rows(capture, h, str(img.path))
    g = data[kk].astype(np.float64).sum(axis=2)  # NaN where any channel clipped
    cap = capture
    for _ in range(2):  # the shading divisor at the lamp found so far
        thetas, cols, widths = _row_estimates(rig, cap, g, kk, w, h)
        if len(thetas) < max(3, kk.size // 2):
            raise GonioError(
                f"{img.path}: no specular highlight on the sample strip of {capture.label()} "
                f"(found in {len(thetas)} of {kk.size} rows); the highlight fit needs a glossy "
                "sample or a mirror-like strip"
            )
        cap = replace(capture, theta_l_deg=float(np.mean(thetas)))
    arr = np.array(thetas)
    u0, v0 = float(np.mean(cols)), float(np.mean(kk)) + 0.5
    slope = (
        mirror_theta_l(rig, cap, w, h, u0 + 0.05, v0)
        - mirror_theta_l(rig, cap, w, h, u0 - 0.05, v0)
    ) / 0.1
    stat = float(np.std(arr, ddof=1) / math.sqrt(arr.size))
    lobe = float(np.median(widths))
    floor_px = max(PEAK_FLOOR_PX, PEAK_FLOOR_WIDTH * lobe)
    sigma = math.hypot(stat, abs(slope) * floor_px)
    return HighlightEstimate(
        capture.index, float(arr.mean()), sigma, stat, u0, float(slope), lobe, int(arr.size)
    )


def _combined(k: int, before: float, shading: Any, hl: Any) -> Any:
    """Inverse-variance mean of the shading and highlight estimates of capture ``k``."""
    from .calibrate import Estimate

    w_s, w_h = 1.0 / shading.sigma**2, 1.0 / hl.sigma**2
    value = (w_s * shading.after + w_h * hl.theta_l_deg) / (w_s + w_h)
    stat = math.hypot(w_s * shading.sigma_stat, w_h * hl.sigma_stat) / (w_s + w_h)
    return Estimate(f"theta_l_combined_deg[{k}]", "deg", before, value, (w_s + w_h) ** -0.5, stat)


def add_highlight(cal: Any, stated: Rig, shading_theta: bool) -> Any:
    """``cal`` (a :class:`gonio.measure.calibrate.CalibrationResult`) with one estimate
    ``theta_l_highlight_deg[k]`` per capture, measured with the calibrated geometry. Without
    a shading estimate of ``theta_l`` (``shading_theta`` false) the highlight's value goes
    into the calibrated rig. With one, the report compares the two (``report["highlight"]``);
    where they agree within the U95 of their difference the rig gets their inverse-variance
    mean ``theta_l_combined_deg[k]`` (independent photographs: the white's shading, the
    sample's highlight), else it keeps the shading value and warns. The lamp distance fitted
    with the shading value is kept (its correlation with theta_l is left out)."""
    from .calibrate import COVERAGE_K, Estimate

    caps, rows = [], []
    for cap, before in zip(cal.rig.captures, stated.captures, strict=True):
        hl = highlight_theta_l(cal.rig, cap)
        k = cap.index + 1
        cal.estimates.append(
            Estimate(
                f"theta_l_highlight_deg[{k}]",
                "deg",
                before.theta_l_deg,
                hl.theta_l_deg,
                hl.sigma,
                hl.sigma_stat,
            )
        )
        row: dict[str, Any] = {
            "capture": k,
            "theta_l_highlight_deg": hl.theta_l_deg,
            "U95": COVERAGE_K * hl.sigma,
            "peak_column": hl.peak_column,
            "deg_per_column": hl.dtheta_dcolumn,
            "lobe_px": hl.lobe_px,
            "rows": hl.rows,
        }
        if shading_theta:
            sh = cal.estimate(f"theta_l_deg[{k}]")
            diff = hl.theta_l_deg - sh.after
            u = COVERAGE_K * math.hypot(hl.sigma, sh.sigma)
            row.update(theta_l_shading_deg=sh.after, difference=diff, U95_difference=u)
            row["consistent"] = bool(abs(diff) <= u)
            if row["consistent"]:
                comb = _combined(k, before.theta_l_deg, sh, hl)
                cal.estimates.append(comb)
                row.update(theta_l_combined_deg=comb.after, U95_combined=comb.expanded)
                cap = replace(cap, theta_l_deg=comb.after)
            else:
                cal.report["warnings"].append(
                    f"{cap.label()}: theta_l from the highlight ({hl.theta_l_deg:.3f} deg) and "
                    f"from the white's shading ({sh.after:.3f} deg) differ by {diff:+.3f} deg, "
                    f"more than the U95 {u:.2g} deg of their difference"
                )
            caps.append(cap)
        else:
            caps.append(replace(cap, theta_l_deg=hl.theta_l_deg))
        rows.append(row)
    cal.rig = cal.rig.with_changes(captures=tuple(caps))
    cal.report["highlight"] = rows
    cal.report["fit"] = [*cal.report["fit"], "highlight"]
    return cal
