"""Parameter uncertainty of a fit: the delta method at the optimum and a block bootstrap.

Delta method (:func:`parameter_covariance`)
-------------------------------------------
The RMS metrics (M1, M2, RMSE, cbrt) minimise ``T(x) = combine_c(scale_c sqrt(s_c))`` with
``s_c = ||r_c||^2`` and ``r_nc = sqrt(w_n) (t(fe_nc) - t(fm_nc))`` (:mod:`gonio.fit.hybrid`).
At the optimum ``sum_c a_c J_c^T r_c = 0`` with ``a_c = dT/ds_c`` and ``J_c = dr_c/dz`` (the
Levenberg-Marquardt Jacobian, here by central differences in the search coordinates ``z``:
``log10`` for :meth:`Model.log_mask` entries, model units for the others). A perturbation
``d fm`` of the measurements moves ``r`` by ``-sqrt(w) t'(fm) d fm`` and, to first order, the
optimum by ``dz = -H^-1 sum_c a_c J_c^T dr_c`` with ``H = sum_c a_c J_c^T J_c``. With
independent samples of standard error ``se_nc`` (the table's ``se_R``, ``se_G``, ``se_B``)::

    Cov(z) = k H^-1 [ sum_c a_c^2 J_c^T diag(w_n t'(fm_nc)^2 se_nc^2) J_c ] H^-1     (sandwich)

which reduces to the textbook ``(J^T Sigma^-1 J)^-1`` when the fit weights are ``1/se^2``
(gonio's are pixel counts, see :mod:`gonio.measure.extract`, so the sandwich is needed).

Residual-variance scaling ``k``: ``chi2_red = sum_nc (r_nc / sigma_nc)^2 / (3 N - p)`` with
``sigma_nc = sqrt(w_n) t' se_nc`` compares the misfit with the stated noise. ``scale="auto"``
(default) uses ``k = max(1, chi2_red)``: a model that cannot fit the data, or standard errors
that are too small, widen the intervals, never narrow them. ``"stated"``: ``k = 1`` (scipy's
``absolute_sigma=True``); ``"residual"``: ``k = chi2_red``. Without standard errors in the table
the noise is estimated from the residuals (homoscedastic in ``t`` per channel, ``k = 1``).

Parameters held at a bound are left out of ``H``; their interval is their whole search range.
Directions with no curvature (exact ridges such as Lafortune's ``(C_xy, C_z) -> k (C_xy, C_z)``) are
removed with a pseudo-inverse; the parameters along them are reported as not identified and
their interval is their whole search range. Intervals are ``z +- q sigma_z`` mapped back to
model units, clipped to the bounds (asymmetric in model units for ``log10`` parameters).

The block bootstrap is :mod:`gonio.fit.bootstrap`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from ..samples import SampleTable
from .bounds import Bounds
from .problem import FitProblem

__all__ = [
    "CHI2_RED_MAX",
    "SCALINGS",
    "ParameterUncertainty",
    "normal_quantile",
    "parameter_covariance",
    "reduced_chi2",
    "stated_errors",
]

Array = NDArray[np.float64]
SCALINGS = ("auto", "stated", "residual")
SE_COLUMNS = ("se_R", "se_G", "se_B")
NULL_TOL = 1e-9  # eigenvalue of the unit-diagonal H below which a direction has no curvature
AT_BOUND = 1e-7  # unit-cube distance from a bound that counts as "at the bound"
#: the most ``chi2_red`` (against stated standard errors) at which the scaled covariance still
#: says how well the data pin the fit: beyond it the model misses the data by more than ~3x
#: their noise, and a band or ΔE00 radius from ``chi2_red x Cov`` describes the misfit
CHI2_RED_MAX = 10.0


def normal_quantile(level: float) -> float:
    """Two-sided standard normal quantile: 1.959964 for ``level`` 0.95."""
    from scipy.stats import norm

    if not 0.0 < level < 1.0:
        raise GonioError(f"confidence level must be in (0, 1), got {level}")
    return float(norm.ppf(0.5 + level / 2.0))


@dataclass
class ParameterUncertainty:
    """Covariance (search coordinates) and intervals of a fit's flat parameter vector.

    ``cov_z`` is the covariance of ``z`` (``log10`` on ``log_mask``), ``(n, n)``, zero on rows
    of parameters at a bound; ``identified[k]`` is False along exact ridges; ``draws`` holds
    the bootstrap's refitted vectors ``(B, n)`` (model units) when ``method="bootstrap"``.
    """

    names: tuple[str, ...]
    x: Array
    bounds: Bounds
    cov_z: Array
    method: str
    noise: str
    scale: float = 1.0
    chi2_red: float | None = None
    at_bound: NDArray[np.bool_] = field(default=None)  # type: ignore[assignment]
    identified: NDArray[np.bool_] = field(default=None)  # type: ignore[assignment]
    null_directions: list[Array] = field(default_factory=list)
    draws: Array | None = None
    info: dict[str, Any] = field(default_factory=dict)
    residuals: Array | None = None  # r at the optimum (N, 3), delta method (not in as_dict)
    stated_noise: bool = False  #: ``chi2_red`` is against the table's stated se_R/G/B

    def __post_init__(self) -> None:
        n = len(self.names)
        if self.at_bound is None:
            self.at_bound = np.zeros(n, dtype=bool)
        if self.identified is None:
            self.identified = np.ones(n, dtype=bool)

    @property
    def log_mask(self) -> NDArray[np.bool_]:
        return self.bounds.log_mask

    @property
    def misfit(self) -> float | None:
        """``chi2_red`` when it exceeds :data:`CHI2_RED_MAX` against the table's stated
        standard errors (the model misses the data by more than their noise), else ``None``."""
        big = self.chi2_red is not None and self.chi2_red > CHI2_RED_MAX
        return float(self.chi2_red) if self.stated_noise and big else None  # type: ignore[arg-type]

    @property
    def z(self) -> Array:
        return self.bounds.to_search(self.x)

    @property
    def se_z(self) -> Array:
        """Standard errors in search coordinates (``inf`` where not identified)."""
        se = np.sqrt(np.maximum(np.diag(self.cov_z), 0.0))
        return np.where(self.identified, se, np.inf)

    @property
    def se(self) -> Array:
        """Standard errors in model units (first order: ``ln(10) x se_z`` for log10 entries)."""
        return np.where(self.log_mask, math.log(10.0) * self.x * self.se_z, self.se_z)

    def correlation(self) -> Array:
        """Correlation matrix of the estimates (identified, free parameters; 0 elsewhere)."""
        d = np.sqrt(np.maximum(np.diag(self.cov_z), 0.0))
        ok = (d > 0) & self.identified
        out = np.zeros_like(self.cov_z)
        out[np.ix_(ok, ok)] = self.cov_z[np.ix_(ok, ok)] / np.outer(d[ok], d[ok])
        return out

    def intervals(self, level: float = 0.95) -> tuple[Array, Array]:
        """``(lower, upper)`` in model units at ``level``: percentile intervals of the draws
        for the bootstrap, ``z +- q se_z`` mapped back for the delta method; clipped to the
        bounds. Not identified, or at a bound (where the local analysis says nothing about the
        side beyond it): the whole search range."""
        lo_b, hi_b = self.bounds.lower, self.bounds.upper
        if self.draws is not None:
            alpha = (1.0 - level) / 2.0
            lo, hi = np.quantile(self.draws, [alpha, 1.0 - alpha], axis=0)
        else:
            q = normal_quantile(level)
            z, se = self.z, np.where(self.identified, self.se_z, 0.0)
            lo = self.bounds.from_search(z - q * se)
            hi = self.bounds.from_search(z + q * se)
        open_ = self.identified & ~self.at_bound
        lo = np.where(open_, np.clip(lo, lo_b, hi_b), lo_b)
        hi = np.where(open_, np.clip(hi, lo_b, hi_b), hi_b)
        return lo, hi

    def covers(self, truth: Array, level: float = 0.95) -> NDArray[np.bool_]:
        """Which entries of ``truth`` (model units, flat) lie inside the intervals."""
        lo, hi = self.intervals(level)
        return (truth >= lo) & (truth <= hi)

    def as_dict(
        self, level: float = 0.95, covariance: bool = True, only: Any = None
    ) -> dict[str, Any]:
        """JSON-ready record for the material's provenance (``covariance``: with
        ``cov_search``, the full matrix; ``only``: the entries of ``parameters`` and
        ``search``, default all)."""
        lo, hi = self.intervals(level)
        keep = range(len(self.names)) if only is None else [int(k) for k in only]
        params = {}
        for k in keep:
            name = self.names[k]
            se = float(self.se[k])
            params[name] = {
                "value": float(self.x[k]),
                "se": se if math.isfinite(se) else None,
                "lower": float(lo[k]),
                "upper": float(hi[k]),
                "at_bound": bool(self.at_bound[k]),
                "identified": bool(self.identified[k]),
            }
        out: dict[str, Any] = {
            "method": self.method,
            "level": level,
            "noise": self.noise,
            "scale": float(self.scale),
            "chi2_red": None if self.chi2_red is None else float(self.chi2_red),
            "search": ["log10" if self.log_mask[k] else "linear" for k in keep],
            "parameters": params,
            **self.info,
        }
        if covariance:
            out["cov_search"] = [[float(v) for v in row] for row in self.cov_z]
        return out


# ---------------------------------------------------------------------- delta method
def _jacobian(problem: FitProblem, x: Array, free: NDArray[np.bool_], h: float) -> Array:
    """``dr/dz`` at ``x`` for the free coordinates: ``(n_free, N, 3)``, central differences in
    the unit cube (one-sided near a bound), one float64 population call."""
    b = problem.bounds
    u = b.to_unit(x)
    idx = np.flatnonzero(free)
    up = np.where(u[idx] + h <= 1.0, h, 0.0)
    dn = np.where(u[idx] - h >= 0.0, h, 0.0)
    U = np.repeat(u[None], 2 * idx.size, axis=0)
    U[np.arange(idx.size), idx] += up
    U[idx.size + np.arange(idx.size), idx] -= dn
    R = problem.residuals_precise(b.from_unit(U))
    span_u = (up + dn)[:, None, None]
    width_z = (b.search_upper - b.search_lower)[idx][:, None, None]
    return (R[: idx.size] - R[idx.size :]) / (span_u * width_z)


def _noise(problem: FitProblem, r: Array, n_free: int) -> tuple[Array, str]:
    """Standard deviation of each residual ``sqrt(w) t' se`` ``(N, 3)`` and where it came from."""
    from .separable import linearisation_weights

    se = stated_errors(problem.table, problem.target.rows)
    if se is not None:  # w_n t'(fm)^2 se^2
        return np.sqrt(linearisation_weights(problem.target)) * se, "stated (se_R, se_G, se_B)"
    n = r.shape[0]
    dof = max(3 * n - n_free, 1)
    var_t = (r * r).sum(axis=0) * 3 * n / dof  # per channel, homoscedastic in t
    w = problem.target.weight[:, None]
    return np.sqrt(w * var_t[None]), "residuals (no se_R/se_G/se_B in the table)"


def stated_errors(table: SampleTable, rows: Any = None) -> Array | None:
    """The table's stated standard errors ``(se_R, se_G, se_B)`` of ``rows`` (default all),
    ``(N, 3)``; ``None`` when it states none (or not finite, negative, or all zero)."""
    if not all(c in table.extra for c in SE_COLUMNS):
        return None
    se = np.stack([np.asarray(table.extra[c], dtype=np.float64) for c in SE_COLUMNS], 1)
    se = se if rows is None else se[rows]
    ok = np.all(np.isfinite(se)) and np.all(se >= 0) and np.any(se > 0)
    return se if ok else None


def reduced_chi2(r: Array, sigma: Array, n_free: int) -> float:
    """``sum (r / sigma)^2 / (r.size - n_free)``; entries with ``sigma = 0`` add nothing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sigma > 0, r / sigma, 0.0)
    return float((ratio * ratio).sum() / max(r.size - n_free, 1))


def parameter_covariance(
    problem: FitProblem, x: Array, *, scale: str = "auto", h: float = 1e-6
) -> ParameterUncertainty:
    """Delta-method covariance of the fit's optimum ``x`` (model units); see the module doc.

    Raises :class:`GonioError` for metrics that are not sums of squares (Err): use
    :func:`gonio.fit.bootstrap.bootstrap` there.
    """
    if scale not in SCALINGS:
        raise GonioError(f"unknown covariance scaling {scale!r}; choose {', '.join(SCALINGS)}")
    metric = problem.metric
    if metric.power != 2:
        raise GonioError(
            f"metric {metric.name}: the delta-method covariance needs a sum-of-squares metric "
            "(m1, m2, rmse, cbrt); use the bootstrap"
        )
    b = problem.bounds
    x = b.clip(np.asarray(x, dtype=np.float64))
    n = b.n
    u = b.to_unit(x)
    fixed = b.upper <= b.lower
    at_bound = ~fixed & ((u <= AT_BOUND) | (u >= 1.0 - AT_BOUND))
    free = ~fixed & ~at_bound
    r = problem.residuals_precise(x[None])[0]  # (N, 3)
    s = np.einsum("nc,nc->c", r, r)
    a = metric.surrogate_weights(s, problem.target.scale)
    sigma, noise = _noise(problem, r, int(free.sum()))
    cov = np.zeros((n, n))
    identified = np.ones(n, dtype=bool)
    nulls: list[Array] = []
    chi2_red = None
    if free.any():
        J = _jacobian(problem, x, free, h)  # (k, N, 3)
        Ja = J * np.sqrt(a)[None, None, :]
        H = np.einsum("inc,jnc->ij", Ja, Ja)
        M = np.einsum("inc,nc,jnc->ij", Ja, a[None, :] * sigma**2, Ja)
        Hinv, null_free = _pseudo_inverse(H)
        cov_free = Hinv @ M @ Hinv
        idx = np.flatnonzero(free)
        for v in null_free:
            full = np.zeros(n)
            full[idx] = v
            nulls.append(full)
            identified[idx[np.abs(v) > 0.05]] = False
        stated = noise.startswith("stated")
        chi2_red = reduced_chi2(r, sigma, int(free.sum())) if stated else 1.0
        k = {"auto": max(1.0, chi2_red), "stated": 1.0, "residual": chi2_red}[scale]
        cov[np.ix_(idx, idx)] = k * cov_free
        # Rotnitzky & Jewell (1990): a working objective's rise 2 dT ~ sum lam_i chi2_1 with
        # lam_i the eigenvalues of H^-1 M; their mean calibrates the profile (profile_points)
        lam = np.linalg.eigvals(Hinv @ M).real
        profile_scale = k * float(np.mean(lam[lam > 0])) if np.any(lam > 0) else 0.0
    else:
        k, profile_scale = 1.0, 0.0
    return ParameterUncertainty(
        names=tuple(b.names),
        x=x,
        bounds=b,
        cov_z=cov,
        method="delta",
        noise=noise,
        scale=k,
        chi2_red=chi2_red,
        at_bound=at_bound,
        identified=identified,
        null_directions=nulls,
        info={"scaling": scale, "profile_scale": profile_scale},
        residuals=r,
        stated_noise=noise.startswith("stated"),
    )


def _pseudo_inverse(H: Array) -> tuple[Array, list[Array]]:
    """``H^+`` without its no-curvature directions (in the unit-diagonal scaling) and those
    directions (unit vectors in the original coordinates)."""
    d = np.sqrt(np.maximum(np.diag(H), 0.0))
    dead = d <= 1e-300
    d_safe = np.where(dead, 1.0, d)
    Hn = H / np.outer(d_safe, d_safe)
    Hn[dead, :] = 0.0
    Hn[:, dead] = 0.0
    lam, V = np.linalg.eigh(Hn)
    keep = lam > NULL_TOL * max(float(lam.max()), 1e-300)
    inv = (V[:, keep] / lam[keep]) @ V[:, keep].T
    nulls = []
    for j in np.flatnonzero(~keep):
        v = V[:, j] / d_safe
        nulls.append(v / np.linalg.norm(v))
    return inv / np.outer(d_safe, d_safe), nulls


def _scan_directions(problem: FitProblem, unc: ParameterUncertainty) -> list[tuple[Array, float]]:
    """Unit directions in ``z`` worth scanning, each with its standard deviation (0 where the
    covariance has none): the principal axes of the searched (nonlinear) block of ``cov_z``,
    the no-curvature directions and the searched parameters held at a bound. With the variable
    projection the linear scales are re-solved, so they are left out of the directions."""
    b = problem.bounds
    searched = problem.searched_mask()
    idx = np.flatnonzero(searched)
    dirs: list[tuple[Array, float]] = []
    block = unc.cov_z[np.ix_(idx, idx)]
    if idx.size and np.any(np.diag(block) > 0):
        lam, vecs = np.linalg.eigh(block)
        for var, vec in zip(lam, vecs.T, strict=True):
            v = np.zeros(b.n)
            v[idx] = vec
            dirs.append((v, float(np.sqrt(max(var, 0.0)))))
    for v in unc.null_directions:
        w = np.where(searched, v, 0.0)
        if np.linalg.norm(w) > 1e-6:
            dirs.append((w / np.linalg.norm(w), 0.0))
    for k in np.flatnonzero(searched & unc.at_bound):
        dirs.append((np.eye(b.n)[k], 0.0))
    return dirs


def profile_points(
    problem: FitProblem, unc: ParameterUncertainty, level: float = 0.95, steps: int = 16
) -> Array:
    """Parameter vectors (model units, ``(K, n)``) the data still accept along the weak
    directions of the fit (:func:`_scan_directions`): ``z + t v`` on a geometric grid from
    ``|t| = sigma_v / 20`` (or 1e-4 of the range) out to the search bounds, each side's edge
    then refined by bisection, the linear scales re-solved at every point (the variable
    projection); kept where the metric's total rises by at most ``lam chi2_1(level)`` above
    its lowest value (``lam``: the mean eigenvalue of the sandwich's ``k H^-1 M``, Rotnitzky &
    Jewell 1990's calibration of a working objective; with ``1/se^2`` weights this is the
    likelihood-ratio region). One-dimensional scans bound the profile region from below; they
    see what the local covariance cannot: an exact ridge (ABC's A-eta for a metal), a valley
    that curves or flattens away from the optimum, a parameter at its bound."""
    from scipy.stats import chi2

    b = problem.bounds
    dirs = _scan_directions(problem, unc)
    scale = float(unc.info.get("profile_scale", 0.0))
    if not dirs or not scale > 0:
        return np.zeros((0, b.n))
    z0 = b.to_search(unc.x)

    def evaluate(z: Array) -> tuple[Array, Array]:
        X = b.from_search(z)
        if problem.separable:
            X = b.from_unit(problem.project_unit(b.to_unit(X)))
        return X, problem.cost_precise(X)

    rays = []  # (v, grid of t on one side)
    for v, sd in dirs:
        on = np.abs(v) > 1e-12
        ends = np.sort(np.stack([(b.search_lower - z0)[on], (b.search_upper - z0)[on]]) / v[on], 0)
        for end in (min(float(ends[0].max()), 0.0), max(float(ends[1].min()), 0.0)):
            if end != 0.0:
                first = min(sd / 20.0, abs(end)) if sd > 0 else 1e-4 * abs(end)
                rays.append((v, np.sign(end) * np.geomspace(first, abs(end), steps)))
    if not rays:
        return np.zeros((0, b.n))
    X, cost = evaluate(np.vstack([z0[None] + t[:, None] * v[None] for v, t in rays]))
    at_fit = float(problem.cost_precise(unc.x[None])[0])
    best = min(at_fit, float(np.nanmin(cost, initial=np.inf)))
    limit = best + scale * float(chi2.ppf(level, 1))
    ok = np.isfinite(cost) & (cost <= limit)
    edges = []  # (v, accepted t, rejected t) at the first rejection of each ray
    for k, (v, t) in enumerate(rays):
        good = ok[k * steps : (k + 1) * steps]
        stop = int(np.argmin(good)) if not good.all() else steps
        edges.append((v, t[stop - 1] if stop else 0.0, t[stop] if stop < steps else None))
    edges = [(v, a, r) for v, a, r in edges if r is not None]
    kept = [X[ok]]
    for _ in range(6):  # bisection of the acceptance edges, all rays at once
        if not edges:
            break
        mid = np.array([0.5 * (a + r) for _, a, r in edges])
        Xm, cm = evaluate(np.vstack([z0 + m * v for (v, _, _), m in zip(edges, mid, strict=True)]))
        good = np.isfinite(cm) & (cm <= limit)
        kept.append(Xm[good])
        edges = [
            (v, m, r) if g else (v, a, m) for (v, a, r), m, g in zip(edges, mid, good, strict=True)
        ]
    return np.vstack(kept)


def summary_rows(unc: ParameterUncertainty, level: float = 0.95) -> list[Mapping[str, Any]]:
    """One row per flat parameter: name, value, se, lower, upper, flags (for CLIs)."""
    return [{"name": k, **v} for k, v in unc.as_dict(level)["parameters"].items()]
