"""The hybrid's Levenberg-Marquardt polish: convergence, bounds, and the metric it minimises."""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import known_table, published

from gonio.fit import FitProblem
from gonio.fit.hybrid import _box_step, polish, polish_levenberg_marquardt
from gonio.models import get_model

RED = published("abc", "red-plastic")


@pytest.mark.parametrize("metric", ["m1", "m2", "rmse", "cbrt"])
def test_lm_recovers_the_truth_from_a_nearby_start(metric: str) -> None:
    """Noise-free data: from a start 2 % off in every unit coordinate the polish reaches the
    truth's cost (zero) to 1e-6 of the starting cost, in few iterations."""
    table = known_table("abc", RED, points=60)
    prob = FitProblem(table, "abc", metric)
    u_true = prob.bounds.to_unit(get_model("abc").pack(RED))
    u0 = np.clip(u_true + 0.02 * np.random.default_rng(1).choice([-1, 1], prob.n), 0, 1)
    f0 = prob.cost64(prob.bounds.from_unit(u0))
    res = polish_levenberg_marquardt(prob, u0)
    assert res["f"] < 1e-6 * f0
    assert res["nit"] <= 30
    assert res["f"] == pytest.approx(prob.cost64(prob.bounds.from_unit(res["u"])), rel=1e-9)


def test_lm_on_noisy_data_ends_at_a_stationary_point_below_the_truth() -> None:
    table = known_table("abc", RED, points=60, noise=0.02)
    prob = FitProblem(table, "abc", "m2")
    x_true = get_model("abc").pack(RED)
    res = polish(prob, prob.bounds.to_unit(x_true))
    assert res["f"] < prob.cost64(x_true)
    # no coordinate step lowers the cost by more than 1e-6 of it (ftol stops at 1e-8 a step)
    u = res["u"]
    for k in range(prob.n):
        for step in (1e-4, -1e-4):
            v = u.copy()
            v[k] = np.clip(v[k] + step, 0, 1)
            assert prob.cost64(prob.bounds.from_unit(v)) >= res["f"] * (1 - 1e-6)


def test_lm_keeps_to_the_bounds() -> None:
    """The truth's kd_b lies outside a tightened box: the polish stops on that bound."""
    table = known_table("abc", RED, points=40)
    kd = RED["kd"]
    prob = FitProblem(table, "abc", "m1", bounds={"kd_b": (0.0, 0.5 * kd[2])})
    res = polish(prob, np.full(prob.n, 0.5))
    assert np.all((res["u"] >= 0) & (res["u"] <= 1))
    x = prob.bounds.from_unit(res["u"])
    j = prob.bounds.names.index("kd_b")
    assert x[j] == pytest.approx(0.5 * kd[2], rel=1e-9)


def test_box_step_puts_a_leaving_coordinate_on_its_bound() -> None:
    M = np.array([[2.0, 0.5], [0.5, 1.0]])
    g = np.array([-10.0, 0.1])  # Newton step takes u[0] far beyond 1
    u = np.array([0.5, 0.5])
    new = _box_step(M, g, u, np.array([True, True]))
    assert new[0] == 1.0
    # the other coordinate is the constrained minimiser given u[0] = 1: M11 du1 = -g1 - M10 du0
    assert new[1] == pytest.approx(0.5 + (-0.1 - 0.5 * 0.5) / 1.0)
