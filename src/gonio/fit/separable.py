"""Variable projection for separable models: the per-channel scales solved, not searched.

Every gonio model has the form ``fr_c = d_c / pi + s_c L(g; theta)`` (``Model.linear``:
``kd, A`` for ABC, ``rho_d, rho_s`` for Lafortune and Ward, ``kd, ks`` for Cook-Torrance and
GGX): six of ABC's nine parameters enter linearly. For a given nonlinear ``theta`` (ABC: B, C,
eta) the best scales of each channel minimise the metric linearised about the measurements,

    sum_n w_n t'(fm_n)^2 (d/pi + s L_n - fm_n)^2,    d in [d_lo, d_hi], s in [s_lo, s_hi],

where ``t`` is the metric's per-sample transform (``t' = cos(theta_i)`` for M1, so the
projection is exact for M1; ``cos / (1 + fm cos)`` for M2). That is a 2 x 2 bound-constrained
least-squares problem with a closed-form solution: the unconstrained minimiser if it is inside
the box, else the best of the four edges' clipped 1-D minimisers (the objective is convex).

The GA (:func:`gonio.fit.ga.run_ga` with ``project=``) then searches only ``theta``; each
individual's scales are overwritten with their solution before it is scored (Lamarckian), so
children inherit them. The cost each individual gets is still the exact metric.

When ``t`` is linear and the metric squares (M1, RMSE: :func:`is_exact`) the linearised
objective *is* the metric, so the projected individual's per-channel residual mean follows from
the same sums, ``q(d, s) + sum_n w_n t'^2 fm_n^2`` (:func:`quadratic_form`), with no second pass
over the samples. The sums are accumulated in float64, so the cancellation in the expansion
costs nothing measurable (tests compare it with the direct evaluation).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..backend import NUMPY
from ..metrics import Metric, Target

__all__ = ["is_exact", "linearisation_weights", "quadratic_form", "solve_box_2x2"]

Array = NDArray[np.float64]


_LINEAR_SLOPE = {"cos": lambda cos: cos, "identity": lambda cos: np.ones_like(cos)}


def is_exact(metric: Metric) -> bool:
    """True when the transform is linear and the metric squares: the projection is exact."""
    return metric.power == 2 and metric.kind in _LINEAR_SLOPE


def linearisation_weights(target: Target) -> Array:
    """``w_n t'(fm_n)^2`` per sample and channel ``(N, 3)``.

    Exact for the linear transforms; central differences of ``t`` otherwise.
    """
    fm = target.measured
    cos = target.cos_i[:, None]
    slope_of = _LINEAR_SLOPE.get(target.metric.kind)
    if slope_of is not None:
        return target.weight[:, None] * np.broadcast_to(slope_of(cos), fm.shape) ** 2
    h = 1e-6 * np.maximum(np.abs(fm), 1e-6)
    t = target.metric.transform
    slope = (t(NUMPY, fm + h, cos) - t(NUMPY, np.maximum(fm - h, 0.0), cos)) / (
        h + np.minimum(h, fm)
    )
    return target.weight[:, None] * np.nan_to_num(slope, nan=0.0, posinf=0.0) ** 2


def solve_box_2x2(
    s00: Array,
    s01: Array,
    s11: Array,
    r0: Array,
    r1: Array,
    d_lo: Array,
    d_hi: Array,
    s_lo: Array,
    s_hi: Array,
) -> tuple[Array, Array]:
    """Minimise ``q = s00 d^2 + 2 s01 d s + s11 s^2 - 2 r0 d - 2 r1 s`` over a box, elementwise.

    All arguments broadcast together; returns ``(d, s)``.
    """
    tiny = 1e-300

    def q(d: Array, s: Array) -> Array:
        return quadratic_form(d, s, s00, s01, s11, r0, r1)

    candidates: list[tuple[Array, Array]] = []
    for d_fix in (d_lo, d_hi):  # edges d = bound: best s
        s = np.clip((r1 - d_fix * s01) / np.maximum(s11, tiny), s_lo, s_hi)
        candidates.append((np.broadcast_to(d_fix, s.shape), s))
    for s_fix in (s_lo, s_hi):  # edges s = bound: best d
        d = np.clip((r0 - s_fix * s01) / np.maximum(s00, tiny), d_lo, d_hi)
        candidates.append((d, np.broadcast_to(s_fix, d.shape)))
    det = s00 * s11 - s01 * s01
    with np.errstate(divide="ignore", invalid="ignore"):
        d_in = (r0 * s11 - r1 * s01) / det
        s_in = (r1 * s00 - r0 * s01) / det
    inside = (det > tiny) & (d_in >= d_lo) & (d_in <= d_hi) & (s_in >= s_lo) & (s_in <= s_hi)
    d_best, s_best = candidates[0]
    q_best = q(d_best, s_best)
    for d, s in candidates[1:]:
        qc = q(d, s)
        better = qc < q_best
        d_best, s_best, q_best = (
            np.where(better, d, d_best),
            np.where(better, s, s_best),
            np.where(better, qc, q_best),
        )
    d_best = np.where(inside, d_in, d_best)
    s_best = np.where(inside, s_in, s_best)
    return np.asarray(d_best, dtype=np.float64), np.asarray(s_best, dtype=np.float64)


def quadratic_form(
    d: Array, s: Array, s00: Array, s01: Array, s11: Array, r0: Array, r1: Array
) -> Array:
    """``s00 d^2 + 2 s01 d s + s11 s^2 - 2 r0 d - 2 r1 s``, elementwise."""
    return s00 * d * d + 2 * s01 * d * s + s11 * s * s - 2 * r0 * d - 2 * r1 * s


INV_PI = 1.0 / math.pi
