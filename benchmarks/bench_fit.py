"""Benchmark: gonio's fitters against standard optimisers on the same cost (issue 3).

Problems (model x metric x data):

* ``paper``: a paper-sized table, the far-field capture geometry of the four theta_L
  (``capture_geometry(points=2000)``, ~7,900 samples x 3 channels) sampled from the published
  ABC fit of gold-metallic-paint with 2 % multiplicative noise;
* ``nbrdf``: the in-plane goniometer slice (``in_plane_sweeps``, ~1,600 samples) of the built-in
  measured material ``nbrdf:blue-metallic-paint`` (falls back to its published ABC fit when the
  neural BRDF is missing);

for ABC and Lafortune under M1 and M2, the paper's bounds (``--bounds merl``, the default here:
the tables are on MERL's scale; ``--bounds default`` for gonio's physical ones). Optimisers:

* gonio ``ga`` (paper's GA, population 100, variable projection), gonio ``hybrid`` (GA +
  float64 Levenberg-Marquardt polish; under M2 its GA ranks by M2 linearised at the data, and
  only the polished M2 enters its trace), gonio ``nelder-mead`` (from the centre of the box;
  deterministic, run once);
* peers on the **same** vectorised float32 cost over the same unit cube of the search space,
  all 9 parameters searched: scipy ``differential_evolution`` (``vectorized=True``,
  ``polish=False``), pymoo ``GA`` (population 100, whole population per call), ``cma`` (CMA-ES,
  ``ask``/``tell``, population scored in one call);
* the same peers on the **projected** problem gonio's GA solves (``scipy-de-proj``,
  ``cma-proj``): they search only the 3 nonlinear parameters, each point's six linear scales
  solved exactly by the same variable projection (``FitProblem.project_unit``), its cost the
  same float32 kernel's;
* the ablation: ``paper-ga`` (gonio's GA without the projection: what the projection
  contributes), ``ga-numpy`` (gonio's GA on the float64 numpy engine instead of the Dr.Jit
  kernel, seed 1 only: what the kernel contributes); ``hybrid`` against ``ga`` is what the
  LM polish contributes.

Per run: final cost (float64, recomputed at the returned point), wall time (including building
the problem), evaluations, and the time at which the best-so-far cost, **recomputed in float64**
at the best point of each improvement (for gonio's GA phases and for the peers alike; the LM and
Nelder-Mead phases are float64 already; not timed), first reached the target = the best median
final cost among the peers (full and projected) within 1e-5 relative (the cost ridge: seeds end
that far apart at the same optimum). ``inf`` if never. Medians over the seeds.
Targets: gonio GA fit of ABC < 1 s median; >= 5x faster than the fastest peer to the target.

Usage: ``python benchmarks/bench_fit.py [--seeds 5] [--quick] [--bounds merl|default]
[--only paper|nbrdf] [--models abc,lafortune] [--metrics m1,m2]`` (``--quick``: 3 seeds, only the
paper-sized table, ABC, M2).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from gonio.data import published_fit
from gonio.fit import FitProblem, fit
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry, in_plane_sweeps

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

GOLD_ABC = published_fit("abc", "gold-metallic-paint")
BMP_ABC = published_fit("abc", "blue-metallic-paint")


# ---------------------------------------------------------------------- data
def paper_table() -> SampleTable:
    wi, wo, tl = capture_geometry(points=2000)
    rgb = get_model("abc").evaluate(wi, wo, GOLD_ABC)
    rgb *= 1 + 0.02 * np.random.default_rng(2026).standard_normal(rgb.shape)
    return SampleTable.from_vectors(
        wi,
        wo,
        np.maximum(rgb, 0),
        theta_l=tl,
        meta={"source": "ABC gold-metallic-paint + 2% noise"},
    )


def nbrdf_table() -> tuple[SampleTable, str]:
    wi, wo, tl, _ = in_plane_sweeps()
    try:
        from gonio.material import load_material

        mat = load_material("nbrdf:blue-metallic-paint")
        rgb, src = mat.evaluate(wi, wo), "nbrdf:blue-metallic-paint"
    except Exception as exc:  # the neural BRDF is another engineer's module
        rgb, src = get_model("abc").evaluate(wi, wo, BMP_ABC), f"abc published fit ({exc})"
    return SampleTable.from_vectors(wi, wo, rgb, theta_l=tl, meta={"source": src}), src


# ---------------------------------------------------------------------- recording
TOLERANCE = 1e-5  # relative: no tighter than the cost ridge


class Recorder:
    """Wraps a population cost: counts evaluations, keeps (time, best, best point) triples.

    ``point(U, i)`` maps row ``i`` of a scored population to the model-unit vector whose cost
    it is (for the projected peers: the projected vector), so the trace can be recomputed in
    float64 afterwards.
    """

    def __init__(
        self,
        cost: Callable[[np.ndarray], np.ndarray],
        point: Callable[[np.ndarray, int], np.ndarray],
        t0: float,
    ) -> None:
        self.cost, self.point, self.t0 = cost, point, t0
        self.best, self.nfev = float("inf"), 0
        self.trace: list[tuple[float, float, np.ndarray | None]] = []

    def __call__(self, U: np.ndarray) -> np.ndarray:
        U = np.atleast_2d(U)
        f = self.cost(U)
        self.nfev += U.shape[0]
        i = int(np.argmin(f))
        if f[i] < self.best:
            self.best = float(f[i])
            self.trace.append((time.perf_counter() - self.t0, self.best, self.point(U, i)))
        return f


def float64_trace(problem: FitProblem, trace: list) -> list[tuple[float, float]]:
    """``(time, float64 cost)``: the cost recomputed at each recorded point (not timed)."""
    return [(t, f if x is None else problem.cost64(x)) for t, f, x in trace]


class Projected:
    """The problem gonio's GA solves: unit-cube coordinates of the nonlinear parameters only;
    the linear scales of each point are solved by ``FitProblem.project_unit``."""

    def __init__(self, problem: FitProblem) -> None:
        linear = {f"{n}_{c}" for n in (problem.model.linear or ()) for c in "rgb"}
        self.problem = problem
        self.free = [i for i, name in enumerate(problem.bounds.names) if name not in linear]
        self.X: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.free)

    def full(self, V: np.ndarray) -> np.ndarray:
        U = np.full((V.shape[0], self.problem.n), 0.5)
        U[:, self.free] = V
        return U

    def __call__(self, V: np.ndarray) -> np.ndarray:
        Up = self.problem.project_unit(self.full(np.atleast_2d(V)))
        self.X = self.problem.bounds.from_unit(Up)
        return self.problem.cost_unit(Up)

    def point(self, V: np.ndarray, i: int) -> np.ndarray:
        assert self.X is not None
        return self.X[i].copy()


def _run_peer(name: str, table: SampleTable, model: str, metric: str, seed: int) -> dict:
    t0 = time.perf_counter()
    problem = FitProblem(table, model, metric, bounds=BOUNDS)
    projected = Projected(problem) if name.endswith("-proj") else None
    if projected is None:
        rec = Recorder(problem.cost_unit, lambda U, i: problem.bounds.from_unit(U[i]), t0)
        n = problem.n
    else:
        rec = Recorder(projected, projected.point, t0)
        n = projected.n
    name = name.removesuffix("-proj")
    if name == "scipy-de":
        from scipy.optimize import differential_evolution

        res = differential_evolution(
            lambda U: rec(U.T),
            [(0.0, 1.0)] * n,
            vectorized=True,
            polish=False,
            seed=seed,
            maxiter=400,
            updating="deferred",
        )
        u = res.x
    elif name == "pymoo-ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA
        from pymoo.core.problem import Problem
        from pymoo.optimize import minimize
        from pymoo.termination.default import DefaultSingleObjectiveTermination

        class P(Problem):
            def __init__(self) -> None:
                super().__init__(n_var=n, n_obj=1, xl=0.0, xu=1.0)

            def _evaluate(self, X: np.ndarray, out: dict, *a: Any, **k: Any) -> None:
                out["F"] = rec(X)[:, None]

        term = DefaultSingleObjectiveTermination(n_max_gen=400, period=50, ftol=1e-6)
        res = minimize(P(), GA(pop_size=100), term, seed=seed, verbose=False)
        u = np.atleast_1d(res.X)
    elif name == "cma":
        import cma

        es = cma.CMAEvolutionStrategy(
            np.full(n, 0.5),
            0.3,
            {"bounds": [0.0, 1.0], "seed": seed + 1, "verbose": -9, "maxfevals": 40_000},
        )
        while not es.stop():
            X = np.asarray(es.ask())
            es.tell(list(X), list(rec(X)))
        u = np.clip(es.result.xbest, 0, 1)
    else:
        raise ValueError(name)
    elapsed = time.perf_counter() - t0
    if projected is not None:
        projected(u[None])
        x = projected.X[0]  # type: ignore[index]
    else:
        x = problem.bounds.from_unit(u)
    return {
        "fun": problem.cost64(x),
        "time_s": elapsed,
        "nfev": rec.nfev,
        "trace": float64_trace(problem, rec.trace),
    }


def _run_gonio(name: str, table: SampleTable, model: str, metric: str, seed: int) -> dict:
    t0 = time.perf_counter()
    trace: list[tuple[float, float, np.ndarray | None]] = []

    def progress(info: dict) -> None:
        if info["phase"] == "ga-linearised":  # not the metric itself: not a cost to compare
            return
        if not trace or info["best"] < trace[-1][1]:
            x = info.get("x")  # GA phases: float32 best, recomputed in float64 below
            trace.append((time.perf_counter() - t0, float(info["best"]), x))

    # the search alone, as for the peers: no post-fit intervals (docs/uncertainty.md)
    kw: dict[str, Any] = {
        "seed": seed,
        "progress": progress,
        "bounds": BOUNDS,
        "uncertainty": False,
    }
    if name == "paper-ga":  # the paper's GA: every parameter searched, no projection
        res = fit(table, model, metric, "ga", separable=False, **kw)
    elif name == "ga-numpy":  # the same GA on the numpy float64 engine
        res = fit(table, model, metric, "ga", engine="numpy", **kw)
    else:
        res = fit(table, model, metric, name, **kw)
    elapsed = time.perf_counter() - t0
    trace.append((elapsed, res.fun, None))
    problem = FitProblem(table, model, metric, bounds=BOUNDS)
    return {
        "fun": res.fun,
        "time_s": elapsed,
        "nfev": res.nfev,
        "trace": float64_trace(problem, trace),
    }


def _time_to(trace: list[tuple[float, float]], target: float) -> float:
    for t, f in trace:
        if f <= target * (1 + TOLERANCE):
            return t
    return float("inf")


PEERS = ("scipy-de", "pymoo-ga", "cma")
PROJECTED_PEERS = ("scipy-de-proj", "cma-proj")
GONIO = ("ga", "hybrid", "nelder-mead", "paper-ga", "ga-numpy")
ONE_SEED = ("nelder-mead", "ga-numpy")  # NM from the centre: no randomness; numpy: slow
BOUNDS = "merl"


def bench_problem(table: SampleTable, data: str, model: str, metric: str, seeds: int) -> list:
    runs: dict[str, list[dict]] = {}
    peers = PEERS + (PROJECTED_PEERS if get_model(model).linear else ())
    for opt in (*GONIO, *peers):
        n_seeds = 1 if opt in ONE_SEED else seeds
        runner = _run_gonio if opt in GONIO else _run_peer
        runs[opt] = [runner(opt, table, model, metric, s) for s in range(1, n_seeds + 1)]
    target = min(statistics.median(r["fun"] for r in runs[p]) for p in peers)
    rows = []
    for opt, rs in runs.items():
        ttt = [_time_to(r["trace"], target) for r in rs]
        rows.append(
            {
                "data": data,
                "model": model,
                "metric": metric,
                "optimizer": opt,
                "seeds": len(rs),
                "median_fun": statistics.median(r["fun"] for r in rs),
                "best_fun": min(r["fun"] for r in rs),
                "median_time_s": statistics.median(r["time_s"] for r in rs),
                "median_time_to_target_s": statistics.median(ttt),
                "seed1_time_s": rs[0]["time_s"],
                "reached_target": sum(np.isfinite(ttt)),
                "median_nfev": statistics.median(r["nfev"] for r in rs),
                "target": target,
            }
        )
    fastest_peer = min(r["median_time_to_target_s"] for r in rows if r["optimizer"] in peers)
    for r in rows:
        r["speedup_to_target_vs_fastest_peer"] = (
            fastest_peer / r["median_time_to_target_s"] if np.isfinite(fastest_peer) else None
        )
    return rows


def ablation(rows: list[dict]) -> dict[str, Any]:
    """What each part contributes on one problem, as ratios of median times to the target
    (``None`` where the slower variant never reached it: then the reach counts tell)."""
    by = {r["optimizer"]: r for r in rows}

    def ratio(slow: str, fast: str, key: str = "median_time_to_target_s") -> float | None:
        if slow not in by or fast not in by:
            return None
        a, b = by[slow][key], by[fast][key]
        return a / b if np.isfinite(a) and np.isfinite(b) and b > 0 else None

    def reach(opt: str) -> str:
        return f"{by[opt]['reached_target']}/{by[opt]['seeds']}" if opt in by else "-"

    return {
        "projection_gonio_ga": ratio("paper-ga", "ga"),
        "projection_reached": f"{reach('paper-ga')} -> {reach('ga')}",
        "projection_cma": ratio("cma", "cma-proj"),
        "projection_cma_reached": f"{reach('cma')} -> {reach('cma-proj')}",
        "projection_de": ratio("scipy-de", "scipy-de-proj"),
        "projection_de_reached": f"{reach('scipy-de')} -> {reach('scipy-de-proj')}",
        "kernel_ga_time_seed1": ratio("ga-numpy", "ga", "seed1_time_s"),
        "lm_polish": ratio("ga", "hybrid"),
        "lm_polish_reached": f"{reach('ga')} -> {reach('hybrid')}",
        "ga_vs_projected_cma": ratio("cma-proj", "ga"),
        "ga_vs_projected_de": ratio("scipy-de-proj", "ga"),
    }


def main() -> None:
    global BOUNDS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="3 seeds, paper table, ABC, M2 only")
    ap.add_argument("--bounds", default="merl", help="merl (the paper's, default) or default")
    ap.add_argument("--only", choices=("paper", "nbrdf"), help="one data set")
    ap.add_argument("--models", default="abc,lafortune")
    ap.add_argument("--metrics", default="m1,m2")
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    BOUNDS = None if args.bounds == "default" else args.bounds
    seeds = 3 if args.quick else args.seeds
    tables = []
    if args.only in (None, "paper"):
        tables.append(("paper", paper_table()))
    if args.only in (None, "nbrdf") and not args.quick:
        nb, src = nbrdf_table()
        tables.append((f"nbrdf ({src})", nb))
    models = ("abc",) if args.quick else tuple(args.models.split(","))
    metrics = ("m2",) if args.quick else tuple(args.metrics.split(","))
    rows: list[dict] = []
    ablations: list[dict] = []
    t_all = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        for data, table in tables:
            for model in models:
                for metric in metrics:
                    new = bench_problem(table, data, model, metric, seeds)
                    rows += new
                    ablations.append(
                        {"data": data, "model": model, "metric": metric, **ablation(new)}
                    )
                    _print(new)
                    _print_ablation(ablations[-1])
    total = time.perf_counter() - t_all
    ga_abc = [r["median_time_s"] for r in rows if r["optimizer"] == "ga" and r["model"] == "abc"]
    print(
        f"total {total:.0f} s; gonio GA ABC median time per problem: "
        + ", ".join(f"{t:.2f} s" for t in ga_abc)
        + " (target < 1 s)"
    )
    doc = {
        "machine": platform.platform(),
        "seeds": seeds,
        "bounds": args.bounds,
        "tolerance": TOLERANCE,
        "total_s": total,
        "results": rows,
        "ablation": ablations,
    }
    write_result("bench_fit", doc, default=float)


def _print(rows: list[dict]) -> None:
    r0 = rows[0]
    print(
        f"\n{r0['data']} | {r0['model']} | {r0['metric']} | target (best peer median) "
        f"{r0['target']:.6g}"
    )
    print(
        f"  {'optimizer':14s} {'median cost':>12s} {'time s':>8s} {'to target s':>12s} "
        f"{'reached':>8s} {'evals':>8s} {'x fastest peer':>15s}"
    )
    for r in rows:
        sp = r["speedup_to_target_vs_fastest_peer"]
        print(
            f"  {r['optimizer']:14s} {r['median_fun']:12.6g} {r['median_time_s']:8.2f} "
            f"{r['median_time_to_target_s']:12.2f} {r['reached_target']:>4d}/{r['seeds']:<3d} "
            f"{r['median_nfev']:8.0f} {'' if sp is None else f'{sp:15.2f}'}"
        )


def _print_ablation(a: dict) -> None:
    def x(v: float | None) -> str:
        return "never reached" if v is None else f"{v:.2f}x"

    print(
        "  contributions (ratio of median times to target): "
        f"projection {x(a['projection_gonio_ga'])} for gonio's GA ({a['projection_reached']}), "
        f"{x(a['projection_cma'])} for CMA-ES ({a['projection_cma_reached']}), "
        f"{x(a['projection_de'])} for DE ({a['projection_de_reached']}); "
        f"kernel {x(a['kernel_ga_time_seed1'])} (GA time, seed 1, numpy float64 / Dr.Jit); "
        f"LM polish {x(a['lm_polish'])} ({a['lm_polish_reached']}); "
        f"gonio GA vs projected peers: CMA-ES {x(a['ga_vs_projected_cma'])}, "
        f"DE {x(a['ga_vs_projected_de'])}"
    )


if __name__ == "__main__":
    main()
