"""Nelder-Mead stalls on ABC problems with a known answer (paper Sects. 3.3.3 and 4)."""

from __future__ import annotations

import numpy as np
from fitdata import known_table, published

from gonio.fit import FitProblem, fit
from gonio.fit.nelder_mead import run_nelder_mead
from gonio.fit.search import problem_cost_unit_precise


def test_nelder_mead_converges_to_a_wrong_minimum_where_the_hybrid_does_not() -> None:
    """green-plastic (B = 3.7e5, eta = 1.43): from the centre of the bounds the simplex
    *converges* (it collapses; scipy reports success) with eta stuck at its upper bound and A far
    off, at a cost ~1e-3 of the data's scale; the GA + polish reaches the true zero cost."""
    truth = published("abc", "green-plastic")
    table = known_table("abc", truth, points=25)
    problem = FitProblem(table, "abc", "m2")
    scale = float(problem.target.cost(np.zeros_like(problem.target.measured)))
    u0 = problem.bounds.to_unit(problem.bounds.centre())
    nm = run_nelder_mead(
        problem_cost_unit_precise(problem), u0, np.random.default_rng(1), maxfev=30000
    )
    assert nm["success"], nm["message"]  # converged, not out of budget
    assert nm["f"] > 1e-4 * scale
    hybrid = fit(table, "abc", "m2", "hybrid", seed=1, max_generations=150, restarts=3)
    assert hybrid.fun < 1e-6 * scale
    assert nm["f"] > 100 * max(hybrid.fun, 1e-12 * scale)


def test_nelder_mead_api_and_multistart() -> None:
    table = known_table("abc", published("abc", "red-plastic"), points=15)
    one = fit(table, "abc", "m2", "nelder-mead", seed=2)
    three = fit(table, "abc", "m2", "nm", seed=2, starts=3)
    assert three.fun <= one.fun
    assert three.optimizer == "nelder-mead" and three.nfev > one.nfev
    again = fit(table, "abc", "m2", "nelder-mead", seed=2, starts=3)
    assert np.array_equal(again.x, three.x)
