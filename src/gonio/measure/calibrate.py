"""Self-calibration: the rig quantities the white's photographs determine, with uncertainties.

Every capture's white strip is fitted, pixel by pixel, with the image a Lambertian cylinder
would give through the rig's real camera (:class:`gonio.measure.lens.Lens`: roll, distortion,
vignetting) under a point lamp::

    m(u, v) = A_c V(u, v) c(u, v) max(n . (L - P), 0) / |L - P|^3

``P``, ``n``: where the pixel's ray meets the cylinder and the normal there; ``c``: the part of
the pixel on the cylinder, a linear ramp over one pixel across the silhouette (so that the
silhouette edges inform the fit and the model is smooth in the parameters); ``A_c``: the
capture's scale (exposure x lamp x white), solved in closed form (variable projection). The
parameters shared by all captures are the camera roll, the camera distance (from the apparent
radius; or the radius for a known distance) and the lateral camera offset (the cylinder axis's
image column; or the principal point, which one image cannot tell apart from it), optionally
the radial vignetting ``v1``; per capture the lamp's azimuth ``theta_l`` (the shading
profile) and distance (the fall-off and the lamp's parallax across the cylinder), optionally
its elevation ``phi_l`` (the vertical shading gradient, which a vignetting gradient mimics, so
it is off by default). Lens distortion and vignetting are taken from the rig file
(checkerboards: :func:`gonio.measure.lens.calibrate_checkerboard`; a flat-field frame).

scipy's ``least_squares`` (trust region) minimises the residuals relative to the white's peak,
then again with each pixel weighted by the inverse noise of its class (interior or silhouette
pixels of its capture), the silhouette's times ``EDGE_WEIGHT`` (its residual is mostly the edge
model's own error; docs/rig.md, "Done-means test"). The standard uncertainties come from the
Jacobian at the optimum with the cluster-robust sandwich ``(J'J)^-1 M (J'J)^-1`` (clusters of
``CLUSTER_COLUMNS`` neighbouring columns, whose misfits are correlated), plus a type-B floor
for the white model itself (``MODEL_FLOOR``) in quadrature; the report gives the expanded
uncertainty ``U = 2 sigma`` (about 95 %). The misfit of the lit pixels is compared with their
noise measured without any model (differences of neighbouring rows); above ``MISFIT_WARN``
times the noise the report warns. A relative rms misfit above ``max_rms`` is an error (the
white is not a Lambertian cylinder seen through this rig: wrong radius for the image, a
non-white reference, a lens model that is off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import GonioError
from .lens import Lens
from .rig_types import Capture, Rig
from .white_model import undistorted_pixels, white_model

__all__ = ["CalibrationError", "CalibrationResult", "Estimate", "calibrate_rig"]

DEFAULT_FIT = ("roll", "distance", "offset_x", "theta_l", "light_distance")
OPTIONAL_FIT = ("radius", "principal_point_x", "vignetting", "phi_l", "highlight")
MAX_RMS = 0.03
LIT = 0.2  # pixels above this fraction of the white's peak are "lit"
MISFIT_WARN = 1.1  # lit misfit / pixel noise above which calibration warns
MAX_NFEV = 20  # trust-region steps per pass (the paper's rig converges in < 10)
ROWS_PER_CAPTURE = 24
COVERAGE_K = 2.0  # expanded uncertainty factor
EDGE_WEIGHT = 0.1  # factor on the silhouette pixels' inverse-rms weight (module doc)
CLUSTER_COLUMNS = 8  # residuals of 8 neighbouring columns of a capture form one cluster
# Type-B standard uncertainty of the white model itself (sub-pixel silhouette, point-lamp
# shading, pixel footprint), added in quadrature to the statistical one; set from the clean
# render of the paper's rig (no noise, no lens), where the statistical part is ~0: relative
# to the value for distances, absolute otherwise.
MODEL_FLOOR = {
    "roll_deg": 0.005,
    "distance_mm": 5e-5,
    "radius_mm": 5e-5,
    "offset_x_mm": 0.003,
    "principal_point_x_px": 0.01,
    "vignetting_v1": 0.002,
    "theta_l_deg": 0.005,
    "phi_l_deg": 0.05,
    "light_distance_mm": 1.5e-3,
}


class CalibrationError(GonioError):
    """The photographs do not fit the rig even after calibration."""


@dataclass
class Estimate:
    """One calibrated quantity: the rig file's value, the fitted one and its uncertainty."""

    name: str
    unit: str
    before: float
    after: float
    sigma: float  # standard uncertainty (statistical and model floor in quadrature)
    sigma_stat: float = math.nan  # the statistical part alone

    @property
    def expanded(self) -> float:
        return COVERAGE_K * self.sigma

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "before": self.before,
            "after": self.after,
            "change": self.after - self.before,
            "sigma": self.sigma,
            "sigma_stat": self.sigma_stat,
            "U95": self.expanded,
        }


@dataclass
class CalibrationResult:
    """The calibrated rig, the estimates and the misfit per capture."""

    rig: Rig
    estimates: list[Estimate]
    rms: list[float]  # relative rms misfit per capture, before and after in report
    report: dict[str, Any] = field(default_factory=dict)

    def estimate(self, name: str) -> Estimate:
        return next(e for e in self.estimates if e.name == name)


# ---------------------------------------------------------------------- data
@dataclass
class _Strip:
    capture: Capture
    u: np.ndarray  # pixel centre x (continuous)
    v: np.ndarray
    value: np.ndarray  # G, relative to the strip's peak
    path: str
    weight: np.ndarray | None = None  # 1 / noise of each pixel (set after the first pass)
    noise: float = math.nan  # pixel noise on the lit part, from neighbouring rows (relative)
    _xy: dict[tuple[float, ...], tuple[np.ndarray, ...]] = field(default_factory=dict)

    def undistorted(self, cam: Any, lens: Lens) -> tuple[np.ndarray, ...]:
        """Undistorted normalised coordinates of the pixels and their width in ideal pixels
        (cached per intrinsics)."""
        key = (cam.cx, cam.cy, cam.f_px, *lens.distortion)
        if key not in self._xy:
            self._xy.clear()
            self._xy[key] = undistorted_pixels(cam, lens, self.u, self.v)
        return self._xy[key]


def _noise(g: np.ndarray) -> float:
    """Model-free pixel noise (relative to the peak) of the lit part of a strip ``(rows, W)``:
    ``rms(g[k+1] - g[k]) / sqrt(2)`` between sampled rows of one column, where both are
    above ``LIT`` (the white's vertical gradient over a few rows is far below the noise)."""
    d = g[1:] - g[:-1]
    lit = (g[1:] > LIT) & (g[:-1] > LIT) & np.isfinite(d)
    return float(np.sqrt(np.mean(d[lit] ** 2) / 2.0)) if lit.sum() > 50 else math.nan


def _misfit_warnings(strips: list[_Strip], r: np.ndarray) -> tuple[list[float], list[str]]:
    """Per capture the rms misfit of its lit pixels over the pixel noise, and a warning
    when it exceeds ``MISFIT_WARN``: structure the model lacks (e.g. unstated vignetting)."""
    ratios, warnings, i = [], [], 0
    for s in strips:
        seg = r[i : i + s.u.size]
        i += s.u.size
        lit = s.value > LIT
        ratio = float(np.sqrt(np.mean(seg[lit] ** 2)) / s.noise) if lit.any() else math.nan
        ratios.append(ratio)
        if ratio > MISFIT_WARN:
            warnings.append(
                f"{s.path}: the white of {s.capture.label()} misfits by {ratio:.2g} x its pixel "
                "noise after calibration: an effect the rig does not model (vignetting? lamp?)"
            )
    return ratios, warnings


def _strips(rig: Rig) -> tuple[list[_Strip], int, int]:
    from .extract import linear_photo
    from .lens import normalise_flat

    out = []
    shape = None
    for cap in rig.captures:
        data, img = linear_photo(rig, cap, "white")
        h, w = img.shape
        shape = shape or (w, h)
        rows = cap.white_rows or (h // 4, h - h // 4)
        if rows[1] > h:
            raise GonioError(f"{cap.label()}: white_rows {list(rows)} outside {img.path}")
        step = max(1, (rows[1] - rows[0]) // ROWS_PER_CAPTURE)
        kk = np.arange(rows[0] + step // 2, rows[1], step)
        g = data[kk, :, 1].astype(np.float64)
        if rig.flat_field is not None:
            from .images import read_image

            g = g / normalise_flat(read_image(rig.flat_field).data, rig.camera(w, h))[kk]
        u, v = np.meshgrid(np.arange(w) + 0.5, kk + 0.5)
        ok = np.isfinite(g)
        peak = float(np.nanpercentile(g, 99.5)) if ok.any() else 0.0
        if not peak > 0:
            raise CalibrationError(f"{img.path}: the white strip of {cap.label()} is black")
        out.append(_Strip(cap, u[ok], v[ok], g[ok] / peak, str(img.path), noise=_noise(g / peak)))
    assert shape is not None
    return out, shape[0], shape[1]


# ---------------------------------------------------------------------- model
@dataclass
class _Layout:
    """Which parameters are free and where they sit in the vector."""

    names: list[str]
    units: list[str]
    x0: np.ndarray
    scale: np.ndarray


def _layout(rig: Rig, fit: tuple[str, ...], w: int) -> _Layout:
    names, units, x0, scale = [], [], [], []

    def add(name: str, unit: str, value: float, sc: float) -> None:
        names.append(name)
        units.append(unit)
        x0.append(value)
        scale.append(sc)

    if "roll" in fit:
        add("roll_deg", "deg", rig.roll_deg, 0.1)
    if "distance" in fit:
        add("distance_mm", "mm", rig.distance_mm, 1.0)
    if "radius" in fit:
        add("radius_mm", "mm", rig.radius_mm, 0.1)
    if "offset_x" in fit:
        add("offset_x_mm", "mm", rig.camera_offset_mm[0], 0.1)
    if "principal_point_x" in fit:
        pp = rig.principal_point_px
        add("principal_point_x_px", "px", pp[0] if pp else w / 2.0, 0.5)
    if "vignetting" in fit:
        add("vignetting_v1", "", rig.vignetting[0] if rig.vignetting else 0.0, 0.01)
    for c in rig.captures:
        k = c.index + 1
        if "theta_l" in fit:
            add(f"theta_l_deg[{k}]", "deg", c.theta_l_deg, 0.1)
        if "phi_l" in fit:
            add(f"phi_l_deg[{k}]", "deg", c.phi_l_deg, 0.5)
        if "light_distance" in fit:
            add(f"light_distance_mm[{k}]", "mm", c.light_distance_mm, 10.0)
    return _Layout(names, units, np.array(x0, float), np.array(scale, float))


def _apply(rig: Rig, lay: _Layout, x: np.ndarray, w: int, h: int) -> Rig:
    """The rig with the parameter vector ``x`` put in."""
    v = dict(zip(lay.names, (float(t) for t in x), strict=True))
    changes: dict[str, Any] = {}
    if "roll_deg" in v:
        changes["roll_deg"] = v["roll_deg"]
    if "distance_mm" in v:
        changes["distance_mm"] = v["distance_mm"]
    if "radius_mm" in v:
        changes["radius_mm"] = v["radius_mm"]
    if "offset_x_mm" in v:
        changes["camera_offset_mm"] = (v["offset_x_mm"], rig.camera_offset_mm[1])
    if "principal_point_x_px" in v:
        cy = rig.principal_point_px[1] if rig.principal_point_px else h / 2.0
        changes["principal_point_px"] = (v["principal_point_x_px"], cy)
    if "vignetting_v1" in v:
        changes["vignetting"] = (v["vignetting_v1"], *rig.vignetting[1:])
    caps = []
    for c in rig.captures:
        k = c.index + 1
        caps.append(
            replace(
                c,
                theta_l_deg=v.get(f"theta_l_deg[{k}]", c.theta_l_deg),
                phi_l_deg=v.get(f"phi_l_deg[{k}]", c.phi_l_deg),
                light_distance_mm=v.get(f"light_distance_mm[{k}]", c.light_distance_mm),
            )
        )
    changes["captures"] = tuple(caps)
    return rig.with_changes(**changes)


def _residuals(
    rig: Rig,
    lay: _Layout,
    strips: list[_Strip],
    w: int,
    h: int,
    x: np.ndarray,
    only: int | None = None,
    weighted: bool = True,
    edges: list[np.ndarray] | None = None,
) -> Any:
    """Projected residuals (``A`` in closed form) of all strips, or of strip ``only``,
    times the pixels' weights (``weighted``); ``edges`` receives the silhouette flags."""
    r = _apply(rig, lay, x, w, h)
    cam, lens = r.camera(w, h), r.lens()
    out = []
    for i, (s, cap) in enumerate(zip(strips, r.captures, strict=True)):
        if only is not None and i != only:
            continue
        flags = np.zeros(s.u.size, bool) if edges is not None else None
        m = white_model(r, cap, s.u, s.v, w, h, s.undistorted(cam, lens), flags)
        if edges is not None:
            edges.append(flags)
        wt = s.weight if s.weight is not None else np.ones(s.u.size)
        mw, vw = m * wt, s.value * wt
        amp = float(mw @ vw) / max(float(mw @ mw), 1e-300)
        out.append((amp * m - s.value) * (wt if weighted else 1.0))
    return np.concatenate(out)


def _set_weights(
    strips: list[_Strip], r: np.ndarray, edges: list[np.ndarray], edge_weight: float
) -> None:
    """Inverse noise per pixel from the residual spread of its class (interior or
    silhouette pixels of its capture): rendered or real edges are far noisier. The
    silhouette's weight is then multiplied by ``edge_weight``."""
    i = 0
    for s, e in zip(strips, edges, strict=True):
        seg = r[i : i + s.u.size]
        i += s.u.size
        wt = np.ones(s.u.size)
        for cls, factor in ((e, edge_weight), (~e, 1.0)):
            if cls.sum() >= 8:
                sd = float(np.sqrt(np.mean(seg[cls] ** 2)))
                wt[cls] = factor / max(sd, 1e-6)
        s.weight = wt


def _jacobian(
    rig: Rig, lay: _Layout, strips: list[_Strip], w: int, h: int, x: np.ndarray
) -> np.ndarray:
    """Forward differences; a per-capture parameter only moves its own strip's residuals."""
    f0 = _residuals(rig, lay, strips, w, h, x)
    sizes = [s.u.size for s in strips]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    jac = np.zeros((f0.size, x.size))
    for k, name in enumerate(lay.names):
        step = 1e-4 * lay.scale[k]
        xk = x.copy()
        xk[k] += step
        if name.endswith("]"):
            i = int(name[name.index("[") + 1 : -1]) - 1
            seg = slice(starts[i], starts[i + 1])
            jac[seg, k] = (_residuals(rig, lay, strips, w, h, xk, only=i) - f0[seg]) / step
        else:
            jac[:, k] = (_residuals(rig, lay, strips, w, h, xk) - f0) / step
    return jac


# ---------------------------------------------------------------------- fit
def calibrate_rig(
    rig: Rig,
    fit: tuple[str, ...] = DEFAULT_FIT,
    *,
    max_rms: float = MAX_RMS,
    edge_weight: float = EDGE_WEIGHT,
) -> CalibrationResult:
    """Fit the quantities ``fit`` (names in ``DEFAULT_FIT`` and ``OPTIONAL_FIT``) to the white
    strips of all captures; returns the calibrated rig and every estimate with its
    uncertainty. Raises :class:`CalibrationError` when the misfit stays above ``max_rms``.
    ``"highlight"`` adds ``theta_l`` from each sample strip's specular highlight
    (:mod:`gonio.measure.highlight`), after the white's fit and with its geometry."""
    if rig.semi_axes_mm is not None:
        raise GonioError(
            f"{rig.origin()}: calibrate models a circular cylinder; an elliptical profile "
            "(semi_axes_mm) is not supported (measure it without --calibrate)"
        )
    if not 0.0 < edge_weight <= 1.0:  # also NaN
        raise GonioError(f"calibrate: edge_weight must lie in (0, 1], got {edge_weight}")
    bad = [f for f in fit if f not in DEFAULT_FIT + OPTIONAL_FIT]
    if bad:
        raise GonioError(
            f"cannot calibrate {', '.join(bad)}; "
            f"choose from {', '.join(DEFAULT_FIT + OPTIONAL_FIT)}"
        )
    if "radius" in fit and "distance" in fit:
        raise GonioError("calibrate radius or distance, not both (one image fixes their ratio)")
    if "principal_point_x" in fit and "offset_x" in fit:
        raise GonioError(
            "calibrate offset_x or principal_point_x, not both (the axis column "
            "fixes one combination)"
        )
    if "highlight" in fit and "light_distance" in fit and "theta_l" not in fit:
        raise GonioError("calibrate light_distance with theta_l when highlight is on")
    shading = tuple(f for f in fit if f != "highlight")
    cal = _fit_white(rig, shading, max_rms, edge_weight) if shading else _as_stated(rig)
    if "highlight" in fit:
        from .highlight import add_highlight

        cal = add_highlight(cal, rig, "theta_l" in fit)
    return cal


def _as_stated(rig: Rig) -> CalibrationResult:
    """No white fit: the rig as stated (``--fit highlight`` alone)."""
    keys = ("rms_before", "rms_after", "misfit_over_noise", "warnings", "pixels")
    report: dict[str, Any] = {k: [] for k in keys}
    report.update(nfev=0, fit=[], coverage_factor=COVERAGE_K)
    return CalibrationResult(rig, [], [], report)


def _fit_white(
    rig: Rig, fit: tuple[str, ...], max_rms: float, edge_weight: float
) -> CalibrationResult:
    """The white's fit of :func:`calibrate_rig` (module doc)."""
    from scipy.optimize import least_squares

    strips, w, h = _strips(rig)
    start = _initial(rig, strips, w, h, fit)
    lay = _layout(start, fit, w)
    before = _layout(rig, fit, w)
    fun = lambda x: _residuals(start, lay, strips, w, h, x)  # noqa: E731
    rms0 = _rms(strips, _residuals(rig, before, strips, w, h, before.x0))
    jac = lambda x: _jacobian(start, lay, strips, w, h, x)  # noqa: E731
    res = least_squares(fun, lay.x0, jac=jac, x_scale=lay.scale, method="trf", max_nfev=MAX_NFEV)
    _check_misfit(strips, _rms(strips, _residuals(start, lay, strips, w, h, res.x)), 3 * max_rms)
    edges: list[np.ndarray] = []
    _set_weights(
        strips, _residuals(start, lay, strips, w, h, res.x, edges=edges), edges, edge_weight
    )
    res = least_squares(fun, res.x, jac=jac, x_scale=lay.scale, method="trf", max_nfev=MAX_NFEV)
    r = res.fun
    rms = _rms(strips, _residuals(start, lay, strips, w, h, res.x, weighted=False))
    _check_misfit(strips, rms, max_rms)
    sigma = _sigma(res.jac, r, _clusters(strips))
    before_vals = dict(zip(before.names, before.x0, strict=True))
    estimates = [
        Estimate(n, u, float(before_vals.get(n, math.nan)), float(x), _total(n, x, sg), float(sg))
        for n, u, x, sg in zip(lay.names, lay.units, res.x, sigma, strict=True)
    ]
    new = _apply(start, lay, res.x, w, h)
    raw = _residuals(start, lay, strips, w, h, res.x, weighted=False)
    over_noise, warnings = _misfit_warnings(strips, raw)
    report = {
        "rms_before": rms0,
        "rms_after": rms,
        "misfit_over_noise": over_noise,
        "warnings": warnings,
        "pixels": [int(s.u.size) for s in strips],
        "nfev": int(res.nfev),
        "fit": list(fit),
        "coverage_factor": COVERAGE_K,
    }
    return CalibrationResult(new, estimates, rms, report)


def _check_misfit(strips: list[_Strip], rms: list[float], max_rms: float) -> None:
    worst = int(np.argmax(rms))
    if rms[worst] > max_rms:
        raise CalibrationError(
            f"{strips[worst].path}: the white of {strips[worst].capture.label()} does not fit a "
            f"Lambertian cylinder through this rig even after calibration (relative rms "
            f"{rms[worst]:.3g} > {max_rms:g}); check radius_mm, the lens and the white strip rows"
        )


def _total(name: str, value: float, stat: float) -> float:
    """The statistical uncertainty and the model floor (``MODEL_FLOOR``) in quadrature."""
    key = name.split("[")[0]
    floor = MODEL_FLOOR.get(key, 0.0)
    if key in ("distance_mm", "radius_mm", "light_distance_mm"):
        floor *= abs(value)
    return float(math.hypot(stat, floor))


def _rms(strips: list[_Strip], r: np.ndarray) -> list[float]:
    out, i = [], 0
    for s in strips:
        n = s.u.size
        seg = r[i : i + n]
        out.append(float(np.sqrt(np.mean(seg**2) / max(np.mean(s.value**2), 1e-300))))
        i += n
    return out


def _clusters(strips: list[_Strip]) -> np.ndarray:
    """Cluster label per residual: one image column of one capture (the misfit along a
    column, e.g. at the silhouette, is correlated)."""
    out = []
    for i, s in enumerate(strips):
        out.append(i * 1_000_000 + np.floor(s.u / CLUSTER_COLUMNS).astype(np.int64))
    return np.concatenate(out)


def _sigma(jac: np.ndarray, r: np.ndarray, clusters: np.ndarray) -> np.ndarray:
    """Standard uncertainties: the cluster-robust sandwich ``(J'J)^-1 M (J'J)^-1`` with
    ``M = sum_g (J_g' r_g)(J_g' r_g)'`` over the clusters ``g``."""
    j = np.asarray(jac, dtype=np.float64)
    jtj = j.T @ j
    try:
        inv = np.linalg.pinv(jtj, rcond=1e-12, hermitian=True)
    except np.linalg.LinAlgError:
        return np.full(j.shape[1], np.inf)
    _, g = np.unique(clusters, return_inverse=True)
    score = np.zeros((int(g.max()) + 1, j.shape[1]))
    np.add.at(score, g, j * r[:, None])
    meat = score.T @ score
    cov = inv @ meat @ inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def _initial(rig: Rig, strips: list[_Strip], w: int, h: int, fit: tuple[str, ...]) -> Rig:
    """Start values of the fitted quantities only: the axis column and apparent radius of
    each white's column profile (the rig's predicted profile shifted and stretched, as
    ``gonio measure`` checks it) give the distance (or the radius) and the offset (or the
    principal point's column)."""
    from .cylinder import ColumnGeometry, fit_cylinder

    cam = rig.camera(w, h)
    shifts, stretch = [], []
    for s in strips:
        cols = np.floor(s.u).astype(int)
        prof = np.bincount(cols, weights=s.value, minlength=w) / np.maximum(
            np.bincount(cols, minlength=w), 1
        )
        geom = ColumnGeometry.build(cam, rig.radius_mm, s.capture.light_position())
        rows = np.unique(np.floor(s.v).astype(int))
        f = fit_cylinder(prof, geom, rows)
        if np.isfinite(f.rms) and f.rms < 0.5:
            shifts.append(f.axis_error_px)
            stretch.append(f.radius_px / f.rig_radius_px)
    if not shifts:
        return rig
    k = float(np.median(stretch))
    shift = float(np.median(shifts))
    d, r = rig.distance_mm, rig.radius_mm
    # apparent half-angle asin(R / D): tan(asin(R' / D')) = k tan(asin(R / D))
    half = math.atan(k * math.tan(math.asin(r / d)))
    if "radius" in fit:
        r = d * math.sin(half)
    elif "distance" in fit:
        d = r / math.sin(half)
    changes: dict[str, Any] = {"distance_mm": d, "radius_mm": r}
    if "offset_x" in fit:
        ox = rig.camera_offset_mm[0] - shift * d / cam.f_px
        changes["camera_offset_mm"] = (ox, rig.camera_offset_mm[1])
    elif "principal_point_x" in fit:  # the axis's image moves with the principal point
        changes["principal_point_px"] = (cam.cx + shift, cam.cy)
    return rig.with_changes(**changes)
