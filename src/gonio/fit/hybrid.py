"""Hybrid: the GA finds the basin, a float64 local method polishes the minimum.

The default polish (``lm``) is a bounded **Levenberg-Marquardt** on the metric's total for the
RMS metrics (M1, M2, RMSE, cbrt): a float64 call gives a trial point's residuals and, once it
is accepted, one more its forward-difference Jacobian (the ``n`` shifted vectors form a small
population), the
Gauss-Newton model weights each channel by ``dT/ds_c`` (so the ``sqrt`` of the RMS metrics and
its kink at a zero residual need no special care), and a few tens of milliseconds suffice on a
paper-sized table. Err, which is not a sum of squares, is polished with **L-BFGS-B** within the
bounds, the gradient by central differences in one vectorised call. Nelder-Mead is available
(``hybrid-nm``).

Measured (``benchmarks/bench_fit.py``): on the paper-sized ABC table the earlier default (scipy's
trust-region least squares, reweighted in rounds) took 0.4-0.6 s to polish; Levenberg-Marquardt
reaches the same or a lower cost in a small fraction of that. Nelder-Mead needs thousands of
sequential evaluations for 9-11 parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from .nelder_mead import polish_nelder_mead
from .problem import FitProblem
from .result import scipy_outcome

__all__ = ["POLISHERS", "polish", "polish_lbfgsb", "polish_levenberg_marquardt"]

Array = NDArray[np.float64]
POLISHERS = ("lm", "nelder-mead")


def polish_lbfgsb(
    cost: Callable[[Array], Array],
    u0: Array,
    h: float = 1e-7,
    maxiter: int = 200,
) -> dict[str, Any]:
    """L-BFGS-B in ``[0, 1]^n`` with batched central-difference gradients."""
    n = u0.size
    eye = np.eye(n)
    count = [0]

    def fun(u: Array) -> tuple[float, Array]:
        up = np.clip(u + h * eye, 0.0, 1.0)
        dn = np.clip(u - h * eye, 0.0, 1.0)
        f = cost(np.vstack([u[None, :], up, dn]))
        count[0] += 2 * n + 1
        span = np.diag(up - dn)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = np.where(span > 0, (f[1 : n + 1] - f[n + 1 :]) / span, 0.0)
        if not np.isfinite(f[0]):
            return float("inf"), np.zeros(n)
        return float(f[0]), np.nan_to_num(g, nan=0.0, posinf=0.0, neginf=0.0)

    res = minimize(
        fun,
        np.clip(u0, 0.0, 1.0),
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, 1.0)] * n,
        options={"maxiter": maxiter, "ftol": 1e-15, "gtol": 1e-12},
    )
    return scipy_outcome(res, res.x, count[0])


def polish_levenberg_marquardt(
    problem: FitProblem,
    u0: Array,
    h: float = 1e-7,
    max_iterations: int = 60,
    ftol: float = 1e-8,
    creep: tuple[int, float] = (10, 1e-5),
) -> dict[str, Any]:
    """Bounded Levenberg-Marquardt on the metric's total, for the RMS metrics.

    The total is ``T = combine_c(scale_c sqrt(s_c))`` with ``s_c = ||r_c||^2`` the channel's
    weighted residual mean (``r = sqrt(w_n) (t(fe) - t(fm))``). A trial step costs the
    residuals at the trial point (and one for the acceleration); only an accepted point gets
    its Jacobian, one float64 call at ``u + h e_k`` (forward differences, inward at an upper
    bound), a population of ``n`` (with the rejected trials' Jacobians, once computed with every
    trial, 40-60 % of the evaluations of the thin_film and per-channel polishes were wasted:
    the iterates are the same, bit for bit); the Gauss-Newton model of ``T`` is
    ``sum_c a_c ||r_c + J_c du||^2`` with ``a_c = dT/ds_c`` at ``u``
    (:meth:`~gonio.metrics.Metric.surrogate_weights`), whose stationary points are those of
    ``T``. The step solves ``(H + lam diag H) du = -g`` over the coordinates not held at a bound
    (:func:`_box_step`) and is kept only if ``T`` decreases; ``lam`` adapts. It stops when an
    iteration lowers ``T`` by less than ``ftol`` (relative): on the ABC fits what remains is a
    creep along the nearly degenerate ``A``-``eta`` valley worth ~1e-8 of the cost. It also
    stops when the last ``creep[0]`` iterations together lowered ``T`` by less than
    ``creep[1]`` (relative): thin_film's second restart on cc-ibiza-sunset
    (``benchmarks/bench_table_fit.py``) crept 2e-5 of its cost in iterations 10-60, half its
    fit time.
    """
    bounds, metric, scale = problem.bounds, problem.metric, problem.target.scale
    n = u0.size
    eye = np.eye(n)

    def residuals(u: Array) -> tuple[float, Array, Array]:
        r = problem.residuals_precise(bounds.from_unit(u[None, :]))[0]  # (N, 3)
        s = np.einsum("nc,nc->c", r, r)
        return _total(metric, s, scale), r, s

    def jacobian(u: Array, r: Array) -> Array:
        """Forward differences at ``u`` (``r``: the residuals there), one call of ``n`` rows:
        only at accepted points (a rejected trial needs its cost only)."""
        step = np.where(u + h <= 1.0, h, -h)
        R = problem.residuals_precise(bounds.from_unit(u[None, :] + step[:, None] * eye))
        return (R - r[None]) / step[:, None, None]  # (n, N, 3)

    def accelerate(
        u: Array, u_new: Array, r: Array, J: Array, a: Array, damped: Array, free: Any
    ) -> Array:
        """Geodesic acceleration (Transtrum & Sethna 2012): ``v + a / 2`` with ``J a = -r_vv``
        (the residuals' second derivative along the step ``v``, one extra evaluation); kept
        only while ``|a| <= 1.5 |v|``. It lets the steps follow curved valleys."""
        v = u_new - u
        t = 0.1
        r_t = problem.residuals_precise(bounds.from_unit((u + t * v)[None, :]))[0]
        r_vv = 2.0 / t * ((r_t - r) / t - np.einsum("k,knc->nc", v, J))
        g_vv = 2.0 * np.einsum("knc,nc,c->k", J, r_vv, a)
        acc = np.zeros(n)
        try:
            acc[free] = np.linalg.solve(damped[np.ix_(free, free)], -g_vv[free])
        except np.linalg.LinAlgError:
            return u_new
        if not np.linalg.norm(acc) <= 1.5 * np.linalg.norm(v):
            return u_new
        return np.clip(u_new + 0.5 * acc, 0.0, 1.0)

    u = np.clip(np.asarray(u0, dtype=np.float64), 0.0, 1.0)
    f, r, s = residuals(u)
    J = jacobian(u, r)
    f0 = f
    lam, nfev, nit, message = 1e-4, n + 1, 0, "reached max_iterations"
    accepted = [f]  # the cost after each iteration
    for nit in range(1, max_iterations + 1):  # noqa: B007 -- nit is reported
        a = metric.surrogate_weights(s, scale)  # dT/ds_c at u
        H, g = _newton_model(J, r, a)
        free = ~(((u <= 0.0) & (g > 0)) | ((u >= 1.0) & (g < 0)))  # held at a bound
        improved = False
        while lam < 1e12:
            damped = H + lam * np.diag(np.diag(H) + 1e-30)
            u_new = _box_step(damped, g, u, free)
            if np.max(np.abs(u_new - u)) < 1e-14:
                break
            u_new = accelerate(u, u_new, r, J, a, damped, free)
            f_new, r_new, s_new = residuals(u_new)
            nfev += 2
            if f_new < f:
                gain = (f - f_new) / max(f, 1e-300)
                u, f, r, s = u_new, f_new, r_new, s_new
                J = jacobian(u, r)
                nfev += n
                lam = max(lam / 10.0, 1e-12)
                improved = True
                break
            lam *= 4.0
        if not improved:
            message = "converged: no step lowers the cost"
            break
        if gain < ftol:
            message = f"converged: relative decrease < {ftol:g}"
            break
        accepted.append(f)
        window, tol = creep
        if len(accepted) > window and accepted[-1 - window] - f < tol * f:
            message = f"converged: {window} iterations lowered the cost by < {tol:g}"
            break
        if f <= 1e-12 * f0:  # noise-free data: the residuals are zero to float64 precision
            message = "converged: cost 1e-12 of the start"
            break
    return {"u": u, "f": f, "nfev": nfev, "nit": nit, "message": message}


def _box_step(M: Array, g: Array, u: Array, free: NDArray[np.bool_]) -> Array:
    """``u + du`` with ``M du = -g`` on the free coordinates, inside ``[0, 1]^n``.

    Of the coordinates the step would take out of the box, the one that leaves first along it
    is put on its bound and the others are solved again given it (at most ``n`` passes).
    """
    free = free.copy()
    du = np.zeros(u.size)
    for _ in range(u.size):
        fixed = ~free
        rhs = -g[free] - M[np.ix_(free, fixed)] @ du[fixed]
        try:
            du[free] = np.linalg.solve(M[np.ix_(free, free)], rhs)
        except np.linalg.LinAlgError:
            du[free] = 0.0
            break
        target = u + du
        out = free & ((target < 0.0) | (target > 1.0))
        if not out.any():
            break
        edge = np.clip(target, 0.0, 1.0) - u
        with np.errstate(divide="ignore", invalid="ignore"):
            fraction = np.where(out, edge / du, np.inf)
        k = int(np.argmin(fraction))
        du[k] = edge[k]
        free[k] = False
    return np.clip(u + du, 0.0, 1.0)


def _newton_model(J: Array, r: Array, a: Array) -> tuple[Array, Array]:
    """Gradient ``g = sum_c a_c 2 J_c^T r_c`` and Gauss-Newton Hessian ``H = sum_c a_c 2 J_c^T
    J_c`` of the total at ``u``, with ``a_c = dT/ds_c``.

    (Adding the curvature of ``sqrt``, ``T'' ds_c ds_c^T``, was measured: no fewer iterations on
    the noisy paper-sized fits, and it slows noise-free fits, where ``T`` is a cone at zero.)
    """
    n = J.shape[0]
    Js = (J * np.sqrt(a)).reshape(n, -1)
    H = 2.0 * (Js @ Js.T)
    ds = 2.0 * np.einsum("knc,nc->kc", J, r)  # (n, 3)
    g = ds @ a
    return H, g


def _total(metric: Any, sums: Array, scale: Array) -> float:
    with np.errstate(invalid="ignore"):
        return float(metric.total(metric.finish(sums[None], scale))[0])


def polish(problem: FitProblem, u0: Array, method: str = "lm") -> dict[str, Any]:
    """Polish ``u0`` with ``method`` (one of :data:`POLISHERS`); never returns a worse point.

    ``lm``: Levenberg-Marquardt (:func:`polish_levenberg_marquardt`) for the RMS metrics (M1,
    M2, RMSE, cbrt); L-BFGS-B on the metric itself for Err, which is not a sum of squares.
    """
    bounds = problem.bounds

    def cost(U: Array) -> Array:
        return problem.cost_precise(bounds.from_unit(U))

    u = np.clip(np.asarray(u0, dtype=np.float64), 0.0, 1.0)
    f = float(cost(u[None, :])[0])
    if method == "nelder-mead":
        res = polish_nelder_mead(cost, u)
    elif problem.metric.power == 2:
        res = polish_levenberg_marquardt(problem, u)
    else:
        res = polish_lbfgsb(cost, u)
    res = {**res, "nfev": res["nfev"] + 1}
    return res if res["f"] <= f else {**res, "u": u, "f": f}
