"""Recovery of known parameters (published MERL fits) on the paper's capture geometry.

Tables are sampled from ABC (Löw et al.) and Lafortune (Ngan et al.) fits on the far-field
geometry of the four theta_L captures (``capture_geometry``), ~200 samples. "Relative" costs are
relative to the cost of predicting zero (the data's own scale).

Single GA runs can end in deceptive corner basins (A at its lower bound with a large eta, kd = 0,
a spike lobe; Lafortune rho_s -> 0 with alpha at its bound): the noise-free recoveries use the
multi-start hybrid (``restarts=3``: three GA runs, each polished, best kept).
"""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import known_table, published

from gonio.fit import FitProblem, fit
from gonio.models import get_model


def _scale(problem: FitProblem) -> float:
    return float(problem.target.cost(np.zeros_like(problem.target.measured)))


@pytest.mark.parametrize(
    ("material", "identifiable"),
    [
        ("red-plastic", ["kd", "A", "B", "C", "eta"]),
        # a metal (eta = 9): F(v.h) is nearly flat, A and eta trade off along a ridge of
        # (almost) equal cost; kd, B and C are still pinned down
        ("gold-metallic-paint", ["kd", "B", "C"]),
    ],
)
def test_abc_noise_free_recovery(material: str, identifiable: list[str]) -> None:
    truth = published("abc", material)
    table = known_table("abc", truth)
    problem = FitProblem(table, "abc", "m2")
    f_true = problem.cost64(get_model("abc").pack(truth))
    res = fit(table, "abc", "m2", "hybrid", seed=3, restarts=3, max_generations=150)
    assert res.fun <= f_true + 1e-6 * _scale(problem)
    for name in identifiable:
        np.testing.assert_allclose(res.params[name], truth[name], rtol=1e-2, err_msg=name)


@pytest.mark.parametrize("material", ["red-plastic", "blue-metallic-paint"])
def test_abc_noisy_recovery(material: str) -> None:
    truth = published("abc", material)
    table = known_table("abc", truth, noise=0.02)
    problem = FitProblem(table, "abc", "m2")
    f_true = problem.cost64(get_model("abc").pack(truth))
    res = fit(table, "abc", "m2", "hybrid", seed=4)
    assert res.fun <= f_true
    assert res.material.provenance["cost"] == res.fun


@pytest.mark.parametrize("material", ["alum-bronze", "blue-metallic-paint"])
def test_lafortune_recovery(material: str) -> None:
    truth = published("lafortune", material)
    model = get_model("lafortune")
    table = known_table("lafortune", truth)
    problem = FitProblem(table, "lafortune", "m1")
    res = fit(table, "lafortune", "m1", "hybrid", seed=5, restarts=3, max_generations=150)
    assert res.fun <= problem.cost64(model.pack(truth)) + 1e-6 * _scale(problem)
    got, want = res.params, truth
    for name in ("rho_d", "rho_s"):
        np.testing.assert_allclose(got[name], want[name], rtol=1e-2)
    assert got["alpha"] == pytest.approx(want["alpha"], rel=1e-2)
    # identifiable: the ratio C_xy / C_z (the scale is not, see test_fit_lafortune.py)
    assert got["C_xy"] / got["C_z"] == pytest.approx(want["C_xy"] / want["C_z"], rel=1e-2)
    noisy = known_table("lafortune", truth, noise=0.02)
    p2 = FitProblem(noisy, "lafortune", "m2")
    assert fit(noisy, "lafortune", "m2", "hybrid", seed=5).fun <= p2.cost64(model.pack(truth))


def test_same_seed_same_bits_and_seeds_differ() -> None:
    table = known_table("abc", published("abc", "red-plastic"), points=30, noise=0.02)
    kw = {"max_generations": 40}
    a = fit(table, "abc", "m2", "ga", seed=11, **kw)
    b = fit(table, "abc", "m2", "ga", seed=11, **kw)
    c = fit(table, "abc", "m2", "ga", seed=12, **kw)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.history == b.history
    assert not np.array_equal(a.x, c.x)
    h1 = fit(table, "abc", "m2", "hybrid", seed=11, **kw)
    h2 = fit(table, "abc", "m2", "hybrid", seed=11, **kw)
    assert np.array_equal(h1.x, h2.x)


@pytest.mark.slow
@pytest.mark.parametrize("separable", [True, False], ids=["projected", "paper-ga"])
def test_twenty_seeds_reach_the_truth_cost(separable: bool) -> None:
    """With 2 % noise, the GA with its variable projection reaches the truth's cost in >= 19
    of 20 seeds; the paper's GA (every parameter searched) in at most 8 (measured: 20 and 7,
    default bounds; the README quotes this test)."""
    truth = published("abc", "red-plastic")
    table = known_table("abc", truth, noise=0.02)
    f_true = FitProblem(table, "abc", "m2").cost64(get_model("abc").pack(truth))
    fits = (fit(table, "abc", "m2", "ga", seed=s, separable=separable) for s in range(20))
    reached = sum(r.fun <= f_true for r in fits)
    label = "projected" if separable else "paper GA"
    print(f"\n{label}: {reached} of 20 seeds reach the truth's cost")
    if separable:
        assert reached >= 19
    else:
        assert reached <= 8
