"""Block bootstrap of a fit: the data resampled, the fit redone, its spread the uncertainty.

Neighbouring pixel columns share optics (demosaicing, lens blur), so the columns are resampled
in circular blocks of ``block`` columns (Politis & Romano 1992: moving blocks that wrap
around, so every column is drawn equally often, unlike Kunsch's 1989 moving blocks, which
under-draw the ends of a capture), independently within each capture (the
captures are strata; ``captures=True`` also resamples the captures themselves). A draw is the
table with each row's weight times the number of times it was drawn, refitted by the
Levenberg-Marquardt polish from the fit's optimum (a local bootstrap: it does not redo the
global search; float64 numpy, which on a 120-row table takes 0.024 s a draw against 0.18 s
for Dr.Jit, which compiles a kernel for every new table). Draw ``i`` uses the ``i``-th child
of ``SeedSequence(seed)``, so the result is the same bit for bit whatever the number of worker
processes. A colour table is refitted by its own estimator (Eq. CT.2 with the fit's
smoothness and scale, :func:`gonio.fit.color_table.refit_table`), not by the LM polish of
every cell. The draws are returned as a :class:`~gonio.fit.uncertainty.ParameterUncertainty`
(``method="bootstrap"``), like the delta method's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError, check_integer
from ..samples import SampleTable
from .bounds import Bounds
from .problem import FitProblem
from .uncertainty import AT_BOUND, ParameterUncertainty

__all__ = ["block_counts", "bootstrap", "capture_groups", "check_bootstrap_args"]

Array = NDArray[np.float64]


def block_counts(
    table: SampleTable,
    rng: np.random.Generator,
    block: int | None = None,
    captures: bool = False,
) -> NDArray[np.int64]:
    """How often each row is drawn by one circular-block bootstrap replicate ``(N,)``.

    Rows are grouped by capture (``extra["capture"]``, else ``theta_l``) and ordered by pixel
    column (``extra["column"]``, else ``theta_r``); each group is rebuilt from randomly placed
    runs of ``block`` consecutive rows (default ``round(n^(1/3))``) to its own length.
    ``captures``: the groups themselves are drawn with replacement first.
    """
    groups = capture_groups(table)
    counts = np.zeros(len(table), dtype=np.int64)
    chosen = range(len(groups))
    if captures and len(groups) > 1:
        chosen = rng.integers(0, len(groups), size=len(groups))
    for g in chosen:
        rows = groups[int(g)]
        m = rows.size
        L = max(1, min(m, block if block else round(m ** (1.0 / 3.0))))
        starts = rng.integers(0, m, size=-(-m // L))
        picks = ((starts[:, None] + np.arange(L)[None]) % m).ravel()[:m]  # circular blocks
        np.add.at(counts, rows[picks], 1)
    return counts


def capture_groups(table: SampleTable) -> list[NDArray[np.intp]]:
    """Unmasked rows per capture (``extra["capture"]``, else ``theta_l``), by pixel column."""
    rows = np.flatnonzero(table.mask)
    key = table.extra.get("capture")
    key = np.asarray(key)[rows] if key is not None else np.round(table.theta_l[rows], 6)
    order_key = table.extra.get("column")
    order = np.asarray(order_key)[rows] if order_key is not None else table.theta_r[rows]
    out = []
    for value in np.unique(key):
        sel = rows[key == value] if np.isfinite(value) else rows[~np.isfinite(key)]
        out.append(sel[np.argsort(order[np.searchsorted(rows, sel)], kind="stable")])
    if not out:
        raise GonioError("bootstrap: the table has no unmasked rows")
    return out


@dataclass(frozen=True)
class _Job:
    table: SampleTable
    model: str
    metric: str
    bounds: Bounds
    x: Array
    block: int | None
    captures: bool
    engine: str
    table_fit: dict[str, Any] | None = None  # a colour table's estimator (refit_table)


def _one_draw(job: _Job, seed: np.random.SeedSequence) -> Array:
    """One bootstrap replicate refitted from ``job.x`` by the LM polish -> ``x`` (model units);
    a colour table by its own estimator (Eq. CT.2, :func:`~gonio.fit.color_table.refit_table`)."""
    from .hybrid import polish

    rng = np.random.default_rng(seed)
    counts = block_counts(job.table, rng, job.block, job.captures)
    base = job.table.weight if job.table.weight is not None else np.ones(len(job.table))
    table = SampleTable(**{**job.table.__dict__, "weight": base * counts})
    if job.table_fit is not None:
        from .color_table import refit_table

        return refit_table(table, job.model, job.x, job.table_fit)
    problem = FitProblem(table, job.model, job.metric, bounds=job.bounds, engine=job.engine)
    res = polish(problem, job.bounds.to_unit(job.x), "lm")
    return job.bounds.from_unit(res["u"])


def _draw_chunk(job: _Job, seeds: Sequence[np.random.SeedSequence]) -> Array:
    return np.array([_one_draw(job, s) for s in seeds])


#: most bootstrap draws (each a refit: 0.1-1 s; 200-2000 give stable 95 % intervals)
MAX_DRAWS = 100_000


def check_bootstrap_args(
    n: int, block: int | None = None, workers: int = 1, seed: int | None = None
) -> None:
    """Raise :class:`GonioError` for a bootstrap that cannot run (checked before any fit)."""
    if n < 2:
        raise GonioError(f"bootstrap needs at least 2 draws, got {n}")
    if n > MAX_DRAWS:
        raise GonioError(
            f"bootstrap: {n} draws are over the limit of {MAX_DRAWS:,} (each draw is a refit; "
            "200-2000 give stable 95 % intervals)"
        )
    if seed is not None:
        check_integer("bootstrap seed", seed)
    if block is not None and block < 1:
        raise GonioError(f"bootstrap block length must be >= 1 column, got {block}")
    if workers < 1:
        raise GonioError(f"workers must be >= 1, got {workers}")


def bootstrap(
    problem: FitProblem,
    x: Array,
    n: int,
    *,
    seed: int | None = 1,
    block: int | None = None,
    captures: bool = False,
    workers: int = 1,
    progress: Callable[[int], Any] | None = None,
    table_fit: dict[str, Any] | None = None,
) -> ParameterUncertainty:
    """Circular-block bootstrap of the fit at ``x`` over ``problem``'s table (see module doc).

    ``n`` draws; ``progress(k)`` is called after each finished draw (``k`` done so far).
    ``workers > 1`` runs the draws in that many processes (spawned; the same result).
    ``table_fit``: a colour table's smoothness and scale (``provenance["table_fit"]``), so that
    each draw refits by Eq. CT.2 like the fit, not by a plain LM polish of every cell.
    """
    check_bootstrap_args(n, block, workers)
    job = _Job(
        problem.table,
        problem.model.name,
        problem.metric.name,
        problem.bounds,
        np.asarray(x, dtype=np.float64),
        block,
        captures,
        "numpy",  # a new Dr.Jit kernel per draw costs more than numpy's whole polish
        table_fit,
    )
    seeds = np.random.SeedSequence(seed).spawn(n)
    draws = np.empty((n, problem.n))
    if workers == 1:
        for i, s in enumerate(seeds):
            draws[i] = _one_draw(job, s)
            if progress is not None:
                progress(i + 1)
    else:
        _parallel(job, seeds, draws, workers, progress)
    z = problem.bounds.to_search(draws)
    b = problem.bounds
    at_bound = np.isin(np.arange(b.n), np.flatnonzero(np.ptp(z, axis=0) == 0))
    return ParameterUncertainty(
        names=tuple(b.names),
        x=b.clip(np.asarray(x, dtype=np.float64)),
        bounds=b,
        cov_z=np.atleast_2d(np.cov(z, rowvar=False)),
        method="bootstrap",
        noise="resampled pixel columns",
        at_bound=at_bound & ((b.to_unit(x) <= AT_BOUND) | (b.to_unit(x) >= 1 - AT_BOUND)),
        draws=draws,
        info={
            "draws": n,
            "seed": seed,
            "block": block or "round(n^(1/3)) per capture",
            "resample_captures": captures,
        },
    )


def _parallel(
    job: _Job,
    seeds: Sequence[np.random.SeedSequence],
    draws: Array,
    workers: int,
    progress: Callable[[int], Any] | None,
) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    chunks = [list(range(i, len(seeds), workers * 4)) for i in range(min(len(seeds), workers * 4))]
    done = 0
    ctx = mp.get_context("spawn")  # Dr.Jit's thread pool does not survive fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(_draw_chunk, job, [seeds[i] for i in c]): c for c in chunks}
        for fut in as_completed(futures):
            idx = futures[fut]
            draws[idx] = fut.result()
            done += len(idx)
            if progress is not None:
                progress(done)
