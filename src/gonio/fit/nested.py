"""A model that contains another starts a second search from the other's fit.

``thin_film_spread`` holds ``thin_film`` (its smallest spread is the unspread film within
1e-3), but its search can end in a basin worse than ``thin_film``'s own fit (measured on the
GCMS example: M2 6.275e-2 against 5.90e-2,
``tests/models/test_thin_film_spread.py::test_the_spread_film_never_fits_worse_than_the_film_it_holds``).
A model declares ``nested_start = (name, extra)``: the fitter then also fits ``name`` (same
metric, optimiser, seed, population, engine, capture subset, projection and footprint),
completes its parameters with ``extra``, polishes that point in the full model (the hybrids'
polish; the pure GA keeps the point as it is) and keeps it when its cost is lower. So the
larger model fits worse than the one it holds by no more than ``extra`` changes it (the
smallest spread: M2 up to 0.04 % above on ``benchmarks/bench_goniochromatic.py``'s tables).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .hybrid import polish
from .problem import FitProblem

__all__ = ["from_nested", "nested_start"]


def nested_start(
    problem: FitProblem,
    table: Any,
    opt: str,
    seed: int | None,
    options: dict[str, Any],
) -> tuple[np.ndarray, dict[str, Any]] | None:
    """``(u, record)``: the polished start from the nested model's fit (unit coordinates of
    ``problem``) and what to record; ``None`` when the model declares no nested model.
    ``options``: the outer fit's ``population``, ``engine``, ``theta_l``, ``separable`` and
    ``footprint``."""
    spec = getattr(problem.model, "nested_start", None)
    if spec is None:
        return None
    from . import fit

    name, extra = spec
    inner = fit(table, name, problem.metric, opt, seed, uncertainty=False, **options)
    x = problem.bounds.clip(problem.model.pack({**inner.params, **extra}))
    u = problem.bounds.to_unit(x)
    if opt in ("hybrid", "hybrid-nm"):
        u = polish(problem, u, "lm" if opt == "hybrid" else "nelder-mead")["u"]
    cost = problem.cost64(problem.bounds.from_unit(u))
    return u, {"model": name, "model_cost": float(inner.fun), "cost": float(cost)}


def from_nested(
    problem: FitProblem,
    table: Any,
    opt: str,
    seed: int | None,
    options: dict[str, Any],
    u: np.ndarray,
) -> tuple[np.ndarray, dict[str, Any] | None]:
    """``(point, record)``: the lower-cost of ``u`` (the search's) and the polished start from
    the nested model's fit (:func:`nested_start`; ``record["kept"]`` says which); ``(u, None)``
    when the model declares no nested model."""
    found = nested_start(problem, table, opt, seed, options)
    if found is None:
        return u, None
    start, record = found
    record["kept"] = bool(record["cost"] < problem.cost64(problem.bounds.from_unit(u)))
    return (start if record["kept"] else u), record
