"""The search phase of a fit: Nelder-Mead's starts, or the GA runs (each polished for the
hybrids), their restarts, one more run when the optimum lies on a bound, and the per-channel
composite of the runs.

:func:`gonio.fit.fit` validates the options and builds the :class:`~gonio.fit.problem.FitProblem`;
this module finds the point (unit coordinates of the search space); the fitter then completes
it (nested start, footprint step) and writes the result. Floor 3 (fit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .ga import GAOptions, GAState, run_ga
from .hybrid import polish
from .nelder_mead import run_nelder_mead
from .problem import FitProblem
from .separable import is_exact

__all__ = [
    "Search",
    "channel_composite",
    "ga_search",
    "nelder_mead_search",
    "on_nonlinear_bound",
    "problem_cost_unit_precise",
]

Progress = Callable[[dict[str, Any]], Any] | None


@dataclass
class Search:
    """A search's outcome: the point ``u`` (unit cube), the generations / evaluations ``nit``,
    the best run's ``history``, its ``message`` and ``success``, and the records (``extra``)."""

    u: np.ndarray
    nit: int
    history: dict[str, Any]
    message: str
    success: bool
    extra: dict[str, Any] = field(default_factory=dict)


def problem_cost_unit_precise(problem: FitProblem) -> Callable[[np.ndarray], np.ndarray]:
    """float64 unit-cube cost of ``problem`` (for Nelder-Mead and polishing)."""
    return lambda U: problem.cost_precise(problem.bounds.from_unit(U))


def nelder_mead_search(
    problem: FitProblem,
    u0: np.ndarray | None,
    rng: np.random.Generator,
    starts: int,
    progress: Progress,
) -> Search:
    """scipy Nelder-Mead in float64 from ``u0`` (default: the centre of the search box) with
    ``starts`` random restarts (:mod:`gonio.fit.nelder_mead`)."""

    def nm_progress(nfev: int, best: float) -> None:
        if progress is not None:
            progress(
                {"phase": "nelder-mead", "iteration": nfev, "best": best, "stall": 0, "nfev": nfev}
            )

    start = problem.bounds.to_unit(problem.bounds.centre()) if u0 is None else u0
    out = run_nelder_mead(
        problem_cost_unit_precise(problem), start, rng, starts=starts, progress=nm_progress
    )
    return Search(out["u"], out["nit"], out["history"], out["message"], out["success"])


def ga_search(
    problem: FitProblem,
    opt: str,
    rng: np.random.Generator,
    options: GAOptions,
    u0: np.ndarray | None,
    progress: Progress,
    restarts: int,
    separable: bool,
    retry_at_bound: int,
) -> Search:
    """``restarts`` GA runs from one random stream (each polished for the hybrids), one more
    (up to ``retry_at_bound``) when the best lies on a searched parameter's bound; the best run,
    or the per-channel composite of the runs (:func:`channel_composite`) when it is lower."""
    # The hybrids' GA only has to find the basin: for the RMS metrics whose projection is
    # not exact (M2, cbrt) it ranks by the metric linearised at the data, which the
    # projection's sums give for free; the polish then minimises the metric itself.
    projected = bool(separable and problem.separable)
    linearised = opt.startswith("hybrid") and projected and problem.metric.power == 2
    phase = "ga-linearised" if linearised and not is_exact(problem.metric) else "ga"
    best: tuple[float, np.ndarray, dict[str, Any]] | None = None
    runs: list[dict[str, Any]] = []
    finals: list[np.ndarray] = []
    nit_total, wanted, retried = 0, max(1, restarts), 0
    while len(runs) < wanted:
        problem.linearised = linearised
        out = run_ga(
            problem.cost_unit,
            problem.n,
            rng,
            options,
            u0=u0,
            progress=_ga_progress(progress, phase, problem, options.max_generations),
            project=problem.project_unit if projected else None,
        )
        problem.linearised = False
        u_run, info = _finish_run(problem, opt, out, phase, progress)
        runs.append(info)
        nit_total += out["nit"]
        finals.append(u_run)
        if best is None or info["cost"] < best[0]:
            best = (info["cost"], u_run, out)
        last = len(runs) == wanted and retried < retry_at_bound
        if last and on_nonlinear_bound(problem, best[1], separable):
            wanted, retried = wanted + 1, retried + 1
    assert best is not None
    return _best_of_runs(problem, opt, phase, best, runs, finals, nit_total, retried)


def _ga_progress(
    progress: Progress, phase: str, problem: FitProblem, max_generations: int
) -> Callable[[GAState], None]:
    def report(state: GAState) -> None:
        if progress is not None:
            progress(
                {
                    "phase": phase,
                    "iteration": state.generation,
                    "best": state.best,
                    "stall": state.stall,
                    "nfev": state.nfev,
                    "max": max_generations,
                    "x": problem.bounds.from_unit(state.u),
                }
            )

    return report


def _finish_run(
    problem: FitProblem, opt: str, out: dict[str, Any], phase: str, progress: Progress
) -> tuple[np.ndarray, dict[str, Any]]:
    """One GA run's point, polished for the hybrids, and its record (GA cost in the metric
    itself, the polish, the final float64 cost)."""
    u_run = out["u"]
    f_run = float(out["f"])
    if phase == "ga-linearised":  # report the metric itself
        f_run = problem.cost64(problem.bounds.from_unit(u_run))
    info: dict[str, Any] = {"ga_cost": f_run, "nit": out["nit"]}
    if opt in ("hybrid", "hybrid-nm"):
        method = "lm" if opt == "hybrid" else "nelder-mead"
        pol = polish(problem, u_run, method)
        u_run = pol["u"]
        info["polish"] = {
            "method": method,
            "nfev": pol["nfev"],
            "nit": pol["nit"],
            "message": pol["message"],
        }
        if progress is not None:
            progress(
                {
                    "phase": method,
                    "iteration": out["nit"],
                    "best": pol["f"],
                    "stall": 0,
                    "nfev": problem.nfev,
                }
            )
    info["cost"] = problem.cost64(problem.bounds.from_unit(u_run))
    return u_run, info


def _best_of_runs(
    problem: FitProblem,
    opt: str,
    phase: str,
    best: tuple[float, np.ndarray, dict[str, Any]],
    runs: list[dict[str, Any]],
    finals: list[np.ndarray],
    nit_total: int,
    retried: int,
) -> Search:
    """The :class:`Search` of the best run (or the runs' channel composite), with the records
    and the message of every step taken."""
    f_best, u, out = best
    extra: dict[str, Any] = {}
    composite = channel_composite(problem, finals, opt, f_best)
    if composite is not None:
        u, extra["channel_composite"] = composite
    message = out["message"]
    if opt in ("hybrid", "hybrid-nm"):
        message += f"; polished with {'lm' if opt == 'hybrid' else 'nelder-mead'}"
        kept = runs[[r["cost"] for r in runs].index(f_best)]
        extra["polish"] = {**kept["polish"], "ga_cost": kept["ga_cost"]}
    if phase == "ga-linearised":
        extra["ga_metric"] = f"{problem.metric.name} linearised at the data (GA phase)"
    if retried:
        extra["retried_at_bound"] = retried
        message += f"; {retried} more GA run(s): the optimum lay on a bound"
    if len(runs) > 1:
        extra["restarts"] = runs
        message += f"; best of {len(runs)} GA runs"
    return Search(u, nit_total, out["history"], message, out["success"], extra)


def on_nonlinear_bound(problem: FitProblem, u: np.ndarray, separable: bool) -> bool:
    """Whether a searched parameter of unit vector ``u`` sits on its bound (the linear
    scales the projection solves may: kd = 0 for a metal is an answer, not a failure)."""
    free = problem.searched_mask(projected=separable)
    u = np.asarray(u, dtype=np.float64)
    return bool(np.any(free & ((u <= 1e-9) | (u >= 1.0 - 1e-9))))


def channel_composite(
    problem: FitProblem, finals: list[np.ndarray], opt: str, f_best: float
) -> tuple[np.ndarray, dict[str, Any]] | None:
    """Per-channel-lobe models (Eq. PC.1): each channel's residual depends only on that
    channel's parameters, so the runs' best channels combine into a point at least as good
    as every run (a channel lost in a deceptive basin in one run is taken from another);
    polished again for the hybrids. ``None`` unless it lowers the cost."""
    if len(finals) < 2 or not getattr(problem.model, "per_channel_shape", None):
        return None
    names = problem.bounds.names
    X = [problem.bounds.from_unit(u) for u in finals]
    per = np.array([problem.per_channel64(x) for x in X])  # (runs, 3)
    row = X[int(np.argmin([problem.cost64(x) for x in X]))].copy()
    for c, ch in enumerate("rgb"):
        cols = [k for k, name in enumerate(names) if name.endswith(f"_{ch}")]
        row[cols] = X[int(np.argmin(per[:, c]))][cols]
    u = problem.bounds.to_unit(row)
    if opt in ("hybrid", "hybrid-nm"):
        u = polish(problem, u, "lm" if opt == "hybrid" else "nelder-mead")["u"]
    f = problem.cost64(problem.bounds.from_unit(u))
    if not f < f_best:
        return None
    return u, {"cost": f, "channels_from_run": [int(v) for v in np.argmin(per, axis=0)]}
