"""Fitting analytic BRDF models to sample tables: GA (paper Sect. 3.3.4), Nelder-Mead, hybrid.

``fit(table, model="abc", metric="m2", optimizer="ga", seed=1) -> FitResult``.

Optimisers
----------
``ga``           the paper's genetic algorithm (:mod:`gonio.fit.ga`) on the float32 fast engine.
``hybrid``       GA (shorter: it only has to find the basin) then a float64 polish: bounded
                 Levenberg-Marquardt with geodesic acceleration on the metric's total, batched
                 finite-difference Jacobians (:mod:`gonio.fit.hybrid`); L-BFGS-B for Err.
                 Under M2 (and cbrt) the hybrid's GA ranks by the metric linearised at the
                 data, which the variable projection gives with no second kernel; the polish
                 then minimises the metric itself (provenance ``ga_metric`` says so).
``hybrid-nm``    GA then a Nelder-Mead polish in float64.
``nelder-mead``  scipy Nelder-Mead from ``x0`` (default: centre of the search box), with
                 ``starts`` random restarts (:mod:`gonio.fit.nelder_mead`).

``restarts=k`` runs the GA (and its polish) ``k`` times from the same random stream and keeps the
best: a single GA run can end in a deceptive corner basin (see below).

Search space
------------
Every optimiser searches the unit cube of the search space: ``log10`` for parameters that span
decades (``Model.log_mask()``: ABC ``A``, ``B``, ``eta``; Lafortune ``alpha``), linear for the
others. Vectors are clipped into the bounds in model units, so bounds are never violated. The
reported ``fun`` is always recomputed in float64 numpy at the returned ``x``.

What the tests and ``benchmarks/bench_fit.py`` found
----------------------------------------------------
* Noise-free tables sampled from published MERL fits on the paper's capture geometry are
  recovered to a relative cost ~1e-15 with all ABC parameters for dielectrics (red-plastic,
  green-plastic). For metals (eta ~ 9) the Fresnel term is nearly flat, so ``A`` and ``eta``
  trade off along a ridge of almost equal cost; ``kd``, ``B``, ``C`` are still recovered.
* Lafortune (Eq. 10): ``(C_xy, C_z) -> k (C_xy, C_z)`` leaves fr unchanged (normalisation by
  ``max(|C_xy|, |C_z|)^alpha``), an exact ridge; only the ratio is identifiable (it is
  recovered). The paper's literal swap ``C_xy <-> C_z`` is not a symmetry
  (``tests/fit/test_fit_lafortune.py``).
* Nelder-Mead from the centre sometimes converges (the simplex collapses) to a wrong minimum:
  on a noise-free green-plastic table with ``eta`` at its bound
  (``tests/fit/test_fit_nelder_mead.py``). It does not always stall, as the paper reports:
  ``benchmarks/bench_nm.py`` (36 noisy tables of ~3,900 samples) found it within 0.1 % of the
  hybrid's cost in 5 of 24 ABC jobs and 1.03-20x above it in the others; on Lafortune 2-8.5x
  above it in all 12.
* The GA alone is robust on Lafortune but on ABC it often stops in deceptive basins: ``kd = 0``
  with a wide lobe, a spike lobe that fits no sample, ``A`` at its lower bound with a large
  ``eta``. The polish escapes some of them; ``restarts`` handles the rest.
"""

from __future__ import annotations

import numbers
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import __version__
from ..errors import GonioError, check_integer
from ..limits import check_memory
from ..material import Material
from ..metrics import Metric
from ..models import Model, get_model
from ..samples import SampleTable, read_table, table_digest
from .bounds import Bounds, make_bounds, parse_bounds_spec
from .diagnostics import attach_uncertainty, data_coverage
from .footprint import footprint_step, footprint_wanted
from .ga import GAOptions
from .nested import from_nested
from .problem import FitProblem, theta_l_subset
from .result import FitResult
from .search import ga_search, nelder_mead_search

__all__ = [
    "DEFAULT_POPULATION",
    "GA_DEFAULTS",
    "HYBRID_GENERATIONS",
    "OPTIMIZERS",
    "Bounds",
    "FitProblem",
    "FitResult",
    "check_fit_memory",
    "fit",
    "make_bounds",
    "parse_bounds_spec",
]

OPTIMIZERS = ("ga", "hybrid", "hybrid-nm", "nelder-mead")
GA_DEFAULTS = {"ga": (400, 50, 1e-6), "hybrid": (150, 10, 1e-4)}  # max, stall generations, tol
#: the hybrids' GA generations for models whose GA phase creeps (relative gains ~1e-4 per 10
#: generations) where the polish is faster: thin_film's GA ran 36-93 generations on five colour
#: benchmark tables (pearl-paint, cc-ibiza-sunset, satin-rosaline, irid-flake-paint1, gcms) and
#: 30 reached the same final cost (within 3e-7 relative) in 52-99 % of the time (measured
#: 2026-12-17 in one process; ``tests/models/test_thin_film.py`` still recovers d and eta_film);
#: thin_film_spread's too: with its start from thin_film's fit (gonio.fit.nested) one run of 30
#: reached the costs of two runs of 150 on those tables (within 0.04 %) in 0.4-0.6 of the time
#: (2026-12-24, bench_goniochromatic.py and bench_table_fit.py)
HYBRID_GENERATIONS = {"thin_film": 30, "thin_film_spread": 30}
_ALIASES = {
    "nm": "nelder-mead",
    "nelder_mead": "nelder-mead",
    "neldermead": "nelder-mead",
    "hybrid_nm": "hybrid-nm",
}
DEFAULT_POPULATION = 100  #: the GA's population (the paper's)
BYTES_PER_LANE = 100  #: estimated memory of one (individual, sample) lane of a GA generation


def check_fit_memory(
    population: int, n_samples: int, optimizer: str = "ga", where: str = ""
) -> None:
    """Refuse a GA fit whose ``population x n_samples`` lanes (:data:`BYTES_PER_LANE` each)
    exceed the memory budget (:func:`gonio.limits.check_memory`; Nelder-Mead has no
    population). ``where`` prefixes the message (e.g. a study's fit)."""
    if _optimizer_name(optimizer) == "nelder-mead":
        return
    what = f"population {population} x {n_samples} samples"
    check_memory(
        f"{where}: {what}" if where else what, float(population) * n_samples * BYTES_PER_LANE
    )


def _optimizer_name(name: str) -> str:
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    if key not in OPTIMIZERS:
        raise GonioError(f"unknown optimizer {name!r}; known optimizers: {', '.join(OPTIMIZERS)}")
    return key


def _x0_vector(problem: FitProblem, x0: Mapping[str, Any] | ArrayLike | None) -> np.ndarray | None:
    if x0 is None:
        return None
    x = problem.model.pack(x0) if isinstance(x0, Mapping) else np.asarray(x0, dtype=np.float64)
    if x.shape != (problem.n,):
        raise GonioError(f"x0 must have {problem.n} values ({', '.join(problem.bounds.names)})")
    return problem.bounds.clip(x)


def fit(
    table: SampleTable | str | os.PathLike[str],
    model: str | Model = "abc",
    metric: str | Metric = "m2",
    optimizer: str = "ga",
    seed: int | None = 1,
    bounds: Mapping[str, Any] | str | Path | Bounds | None = None,
    population: int = DEFAULT_POPULATION,
    max_generations: int | None = None,
    stall_generations: int | None = None,
    tol: float | None = None,
    theta_l: Iterable[float] | None = None,
    x0: Mapping[str, Any] | ArrayLike | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    engine: str = "auto",
    starts: int = 1,
    restarts: int | None = None,
    separable: bool | None = None,
    uncertainty: bool = True,
    footprint: bool | None = None,
    retry_at_bound: int = 1,
    smoothness: float | str | None = None,
) -> FitResult:
    """Fit ``model`` to ``table`` (a :class:`SampleTable` or the path of its file) by
    minimising ``metric``; see the module docstring.

    ``footprint``: correct the samples of ``gonio measure`` for the pixels' footprint (Eq.
    FP.1, :mod:`gonio.fit.footprint`): the fitted model's own average over each column's rows
    and pixel width replaces its point value, by one correction of the data and one more
    polish. Default (None): on for the hybrid optimisers when the table carries the footprint
    (``footprint_i``, ``footprint_o``); the paper's pure GA and Nelder-Mead stay as published.

    ``retry_at_bound``: when the best GA run ends with a searched (nonlinear) parameter on a
    bound, run up to this many more GA runs (the random stream continues) and keep the best.
    Measured: one of 40 rendered red-plastic capture sets ended at eta = 100 with a 18 % higher
    M2 than the truth's basin, which the next run finds (``benchmarks/bench_coverage.py``,
    ``tests/fit/test_footprint.py``). 0 turns it off.

    ``uncertainty``: record the delta-method covariance, 95 % intervals, ΔE00 per multi-angle
    geometry and the fit's warnings under the provenance's ``uncertainty`` and ``warnings``
    (:mod:`gonio.fit.uncertainty`, :mod:`gonio.fit.diagnostics`; one extra Jacobian).

    ``separable``: solve each channel's linear scales (kd and A for ABC, ...) by variable
    projection inside the GA instead of searching them (:mod:`gonio.fit.separable`). Default
    (None): on whenever the model is separable; ``False`` runs the paper's GA, which searches
    every parameter (measured: with 2 % noise on the paper's geometry it reaches the truth's
    cost in 3 of 20 seeds, against 20 of 20 with the projection, in about half the time;
    ``tests/fit/test_fit_recovery.py::test_twenty_seeds_reach_the_truth_cost``).

    ``bounds``: the model's physical defaults, or ``"merl"`` (the paper's: the ranges of the
    published MERL fits, abc and lafortune), overridden by a mapping ``name -> (lo, hi)``
    (``kd`` or ``kd_r``), an inline ``"B=10:1e6,C=0.1:2"`` (``"merl,C=0.1:2"``) or a JSON/TOML
    file. The provenance records the set (``bounds_set``) and the values (``bounds``).
    ``theta_l``: fit only the samples of these capture directions (degrees). ``progress`` is
    called after each generation (or every 50 Nelder-Mead evaluations) with ``{"phase",
    "iteration", "best", "stall", "nfev"}`` (the GA adds ``"x"``, its best vector in model
    units, so a caller can recompute ``best`` in float64). ``restarts``: independent GA runs
    (each polished for the hybrids; the random stream continues, so the result is still a
    function of ``seed``), the best is kept. Default 1, and 2 for the per-channel-lobe models
    (``abc_rgb``, ``ggx_rgb``), whose runs are also combined channel by channel
    (:func:`gonio.fit.search.channel_composite`): on a per-channel ABC truth one run put one
    channel's ``eta`` on its bound 100 in 4 of 5 seeds, two runs in 1 of 10 and three in 0 of 10
    (``tests/fit/test_fit_per_channel_restarts.py``, ``benchmarks/bench_table_fit.py``;
    ``Model.search_restarts``). A model holding another
    (``thin_film_spread``: ``thin_film``) also starts from the other's fit and keeps the lower
    cost (:mod:`gonio.fit.nested`; not with ``x0`` or ``bounds``).
    ``engine``: ``auto`` (Dr.Jit LLVM float32 when
    available), ``drjit`` or ``numpy``. GA stopping defaults (:data:`GA_DEFAULTS`): ``ga`` 400
    generations, stall 50, tol 1e-6 (the paper's GA alone); the hybrids stop their GA phase
    earlier (150, 10, 1e-4): it only has to find the basin, the float64 polish does the rest
    (measured on ``benchmarks/bench_fit.py``: stall 5-8 sometimes ends in another basin, 25
    only costs time); ``thin_film``'s at 30 generations (:data:`HYBRID_GENERATIONS`).

    Colour-table models (``abc_table*``, ``ggx_table*``; :mod:`gonio.fit.color_table`): a
    hybrid fit of the base model (with this call's GA options, engine, restarts and
    ``progress``) on the ``theta_l`` subset, then the projection of Eq. CT.2. ``bounds``,
    Nelder-Mead, ``x0``, the footprint correction and ``separable=False`` raise
    :class:`GonioError` (they would be ignored); the metric must be M2. ``smoothness``: Eq.
    CT.2's ``lambda`` (default: the model's), or ``"auto"`` to choose it by leave-one-capture-out
    (Eq. CT.7, :mod:`gonio.fit.table_smoothness`); other models raise on it.
    """
    from .color_table import is_color_table, table_fit_result

    table = _as_table(table)
    if is_color_table(model):  # Eq. CT.2: its own variable projection (gonio.fit.color_table)
        _check_table_options(model, optimizer, bounds, x0, footprint, starts, separable)
        base = {
            "population": population,
            "max_generations": max_generations,
            "stall_generations": stall_generations,
            "tol": tol,
            "engine": engine,
            "restarts": restarts,
            "retry_at_bound": retry_at_bound,
        }
        table, subset = theta_l_subset(table, theta_l)
        res = table_fit_result(table, model, metric, seed, uncertainty, base, progress, smoothness)
        res.material.provenance["subset_theta_l"] = subset
        return res
    if smoothness is not None:
        name = model if isinstance(model, str) else model.name
        raise GonioError(
            f"smoothness is the lambda of a colour table (Eq. CT.2); model {name!r} has none "
            "(the colour tables: gonio models, abc_table* and ggx_table*)"
        )
    if restarts is None:  # the model's own default (Model.search_restarts), else 1
        restarts = getattr(
            get_model(model) if isinstance(model, str) else model, "search_restarts", 1
        )
    opt = _optimizer_name(optimizer)
    d_max, d_stall, d_tol = GA_DEFAULTS["hybrid" if opt.startswith("hybrid") else "ga"]
    if opt.startswith("hybrid"):
        d_max = HYBRID_GENERATIONS.get(model if isinstance(model, str) else model.name, d_max)
    max_generations = d_max if max_generations is None else max_generations
    stall_generations = d_stall if stall_generations is None else stall_generations
    tol = d_tol if tol is None else tol
    with _one_blas_thread():
        return _fit(
            table,
            model,
            metric,
            optimizer,
            seed,
            bounds,
            population,
            max_generations,
            stall_generations,
            tol,
            theta_l,
            x0,
            progress,
            engine,
            starts,
            restarts,
            True if separable is None else bool(separable),
            uncertainty=uncertainty,
            footprint=footprint,
            retry_at_bound=retry_at_bound,
        )


def _as_table(table: Any) -> SampleTable:
    """A sample table, read from its file when given a path; anything else: GonioError."""
    if isinstance(table, str | os.PathLike):
        out = read_table(table)
        out.meta.setdefault("path", str(table))
        return out
    if not isinstance(table, SampleTable):
        raise GonioError(
            f"fit: table must be a SampleTable (gonio.samples.read_table) or the path of one, "
            f"got {type(table).__name__}"
        )
    return table


def _check_table_options(
    model: Any, optimizer: str, bounds: Any, x0: Any, footprint: Any, starts: int, separable: Any
) -> None:
    """A colour table's fit is the base model's hybrid fit, then the projection (Eq. CT.2):
    options that cannot apply are refused, not ignored."""
    name = model if isinstance(model, str) else model.name
    refused = []
    if _optimizer_name(optimizer) not in ("ga", "hybrid"):
        refused.append(f"optimizer {optimizer!r} (the base fit is the GA + LM hybrid)")
    if bounds is not None:
        refused.append("bounds (the cells keep the model's own bounds: `gonio models`)")
    if x0 is not None:
        refused.append("x0")
    if footprint:
        refused.append("the footprint correction")
    if starts != 1:
        refused.append("starts (Nelder-Mead only)")
    if separable is False:
        refused.append("the paper's GA without the projection (--paper-ga)")
    if refused:
        raise GonioError(f"colour-table model {name}: not supported: {'; '.join(refused)}")


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread while fitting: OpenBLAS threads spinning next to Dr.Jit's pool made
    scipy's L-BFGS-B ~10x slower on 2 cores (measured)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _fit(
    table: SampleTable,
    model: str | Model,
    metric: str | Metric,
    optimizer: str,
    seed: int | None,
    bounds: Mapping[str, Any] | str | Path | Bounds | None,
    population: int,
    max_generations: int,
    stall_generations: int,
    tol: float,
    theta_l: Iterable[float] | None,
    x0: Mapping[str, Any] | ArrayLike | None,
    progress: Callable[[dict[str, Any]], Any] | None,
    engine: str,
    starts: int,
    restarts: int,
    separable: bool,
    uncertainty: bool = True,
    footprint: bool | None = None,
    retry_at_bound: int = 1,
) -> FitResult:
    opt = _optimizer_name(optimizer)
    use_footprint = footprint_wanted(footprint, table, opt)
    population = check_integer("population", population, 4)
    max_generations = check_integer("max_generations", max_generations, 1)
    stall_generations = check_integer("stall_generations", stall_generations, 1)
    if not (isinstance(tol, numbers.Real) and tol >= 0 and np.isfinite(tol)):
        raise GonioError(f"tol must be a finite number >= 0, got {tol!r}")
    starts, restarts = check_integer("starts", starts, 1), check_integer("restarts", restarts, 1)
    retry_at_bound = check_integer("retry_at_bound", retry_at_bound)
    seed = None if seed is None else check_integer("seed", seed)
    t0 = time.perf_counter()
    problem = FitProblem(table, model, metric, bounds=bounds, theta_l=theta_l, engine=engine)
    check_fit_memory(population, problem.n_samples, opt)
    rng = np.random.default_rng(seed)
    x0v = _x0_vector(problem, x0)
    u0 = None if x0v is None else problem.bounds.to_unit(x0v)
    if opt == "nelder-mead":
        found = nelder_mead_search(problem, u0, rng, starts, progress)
    else:
        options = GAOptions(
            population=population,
            max_generations=max_generations,
            stall_generations=stall_generations,
            tol=tol,
        )
        found = ga_search(
            problem, opt, rng, options, u0, progress, restarts, separable, retry_at_bound
        )
    u, extra = found.u, found.extra
    if opt != "nelder-mead" and x0 is None and bounds is None:
        same = {"population": population, "engine": engine, "theta_l": theta_l,
                "separable": separable, "footprint": footprint}  # fmt: skip
        u, record = from_nested(problem, table, opt, seed, same, u)
        if record is not None:  # a model holding another: also from the other's fit
            extra["nested_start"] = record
    x = problem.bounds.from_unit(u)
    engine_used = problem.engine
    nfev = problem.nfev  # the search's; the footprint step's polish runs on a new problem
    if use_footprint:
        problem, x, extra["footprint"] = footprint_step(problem, table, x, opt)
        nfev += problem.nfev
    fun = problem.cost64(x)
    elapsed = time.perf_counter() - t0
    material = Material.from_vector(
        problem.model,
        x,
        name=str(table.meta.get("name") or f"{problem.model.name}-{problem.metric.name}-{opt}"),
        channels=table.channels,
        provenance={
            "data": problem.describe_data(),
            "data_digest": table_digest(table),
            "metric": problem.metric.name,
            "optimizer": opt,
            "cost": fun,
            "seed": seed,
            "subset_theta_l": problem.subset,
            "n_samples": problem.n_samples,
            "bounds_set": problem.bounds.name,
            "bounds": problem.bounds.as_dict(),
            "engine": engine_used,
            "separable": bool(separable and problem.separable),
            "nfev": nfev,  # the fit's cost evaluations (not the uncertainty's Jacobian)
            "nit": int(found.nit),
            "time_s": elapsed,
            "history": {k: [float(v) for v in found.history.get(k, [])] for k in ("best", "mean")},
            **({"ga_metric": extra["ga_metric"]} if "ga_metric" in extra else {}),
            **({"footprint": extra["footprint"]} if "footprint" in extra else {}),
            **({"nested_start": extra["nested_start"]} if "nested_start" in extra else {}),
            # what the channels mean in colour (camera RGB -> XYZ; the xyz white): gonio color
            **table.color_meta(),
            "gonio_version": __version__,
        },
    )
    if uncertainty:
        attach_uncertainty(problem, x, material)
        material.provenance["coverage"] = data_coverage(problem.table)
    return FitResult(
        x=x,
        params=material.params,
        material=material,
        fun=fun,
        nfev=nfev,
        nit=int(found.nit),
        history=found.history,
        time_s=elapsed,
        success=bool(found.success and np.isfinite(fun)),
        message=found.message,
        seed=seed,
        optimizer=opt,
        metric=problem.metric.name,
        model=problem.model.name,
        per_channel=problem.per_channel64(x),
        engine=engine_used,
        n_samples=problem.n_samples,
        extra=extra,
    )
