"""Benchmark: model evaluation throughput, channel-evaluations per second (issue 2, section 6).

For every fittable model, one population of ``P = 100`` parameter sets (uniform in the search
space of the default bounds) at ``N = 50,000`` random direction pairs, 3 channels:

* ``drjit``: ``DrJitCost.population_fr``, i.e. ``Model.fr`` with ``gonio.backend.drjit_ops()``
  on Dr.Jit LLVM float32: the table's geometry is computed once per sample, the ``P x N`` lanes
  gather parameters by ``i // N`` and geometry by ``i % N``, and the three channels are
  written to memory (``dr.eval``);
* ``fused``: the fitting kernel (``gonio.fit.engine.DrJitCost``): the same plus the M2 transform
  and a per-individual block sum, so only ``P x 3`` numbers come back;
* ``numpy``: ``Model.evaluate_population`` in float64 (chunks of 10 individuals, so the
  geometry is recomputed per chunk), the reference path, measured in the same run.

The headline "x numpy" compares unlike things: Dr.Jit float32 on every core (2 threads here)
with numpy float64 on one, which recomputes the geometry per chunk. So the like-with-like pair
is measured too: ``numpy32`` (``Model.fr`` with numpy in float32 on the geometry computed
once, chunks of 10 individuals, one thread) against ``drjit1`` (the ``drjit`` path with
``dr.set_thread_count(1)``): ``x numpy32`` is the speed-up of the kernel itself.

Models whose work per lane varies (``thin_film``: its Airy loop) pack lanes of similar work
into the same SIMD packet (``DrJitCost``: samples by ``Model.sample_order_key`` within blocks,
individuals by ``Model.population_order_key`` on tables of 10,000 samples or more); they are
also timed unpacked (``order_lanes=False``), in the same run. Each sample's row holds only
the geometry fields the model reads (``gonio.fit.engine.fields_read``) and its sample terms;
the row of all 8 fields (``all_fields=True``) is timed too, the two in turns. The float32
``log`` / ``power`` of Eqs. FM.1-FM.2 (:mod:`gonio.fastmath`) are timed against Dr.Jit's own
(``fastmath.disabled()``), fr and fused, in turns.

Each is run once to warm up (tracing, compilation or kernel-cache hit), then ``--repeat`` times;
the best time is reported (the machine is shared). Targets: ABC >= 1e9 ch-eval/s on the fast
path and >= 30x numpy.

The Dr.Jit path runs at the engine's LLVM packet width (:data:`gonio.packets.WIDE_PACKET` = 16
lanes on AVX2, two 8-float vectors per instruction); ``--packet-width 8`` (the default) also
times it at Dr.Jit's own AVX2 width, in the same run, and prints the ratio.

Usage: ``python benchmarks/bench_models.py [--population 100] [--samples 50000] [--repeat 5]
[--packet-width 8]``
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gonio import fastmath
from gonio.backend import NUMPY, has_llvm
from gonio.fit.bounds import make_bounds
from gonio.fit.engine import DrJitCost
from gonio.metrics import Target
from gonio.models import MODELS, Geometry
from gonio.packets import engine_packet_width, set_engine_packet_width

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result


def _directions(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    v = rng.normal(size=(n, 6))
    wi = v[:, :3] / np.linalg.norm(v[:, :3], axis=1, keepdims=True)
    wo = v[:, 3:] / np.linalg.norm(v[:, 3:], axis=1, keepdims=True)
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    return wi, wo


def _best(fn, repeat: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    fn()
    cold = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return cold, best


def _alternating_best(fns: list, repeat: int) -> list[float]:
    """Best time of each of ``fns``, run in turns ``repeat`` times after one warm-up each: a
    busy spell of the shared machine then slows all of them, not one (for ratios of ~10 %)."""
    for fn in fns:
        fn()
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def bench_model(
    name: str, P: int, N: int, repeat: int, rng: np.random.Generator, other_width: int = 0
) -> dict:
    model = MODELS[name]
    b = make_bounds(model)
    X = b.from_unit(rng.random((P, b.n)))
    wi, wo = _directions(N, rng)
    ch = P * N * 3
    out: dict = {"model": name, "P": P, "N": N, "channel_evals": ch}

    def run_numpy() -> None:
        for k in range(0, P, 10):
            model.evaluate_population(X[k : k + 10], wi, wo)

    cold, best = _best(run_numpy, repeat)
    out["numpy_s"] = best
    out["numpy_rate"] = ch / best
    g32 = Geometry.from_vectors(wi.astype(np.float32)[None], wo.astype(np.float32)[None])
    X32 = X.astype(np.float32)

    def run_numpy32() -> None:  # like with like: float32, geometry once, one thread
        for k in range(0, P, 10):
            cols = [X32[k : k + 10, j : j + 1] for j in range(X32.shape[1])]
            np.stack(np.broadcast_arrays(*model.fr(NUMPY, g32, model._group(cols))), axis=-1)

    cold, best = _best(run_numpy32, repeat)
    out["numpy32_s"] = best
    out["numpy32_rate"] = ch / best
    if not has_llvm():
        out["drjit_rate"] = None
        return out
    import drjit as dr

    fm = model.evaluate(wi, wo, model.unpack(X[0]))
    cost = DrJitCost(model, Target.build("m2", fm, wi[:, 2]), wi, wo)

    def run_drjit() -> None:
        dr.eval(*cost.population_fr(X))
        dr.sync_thread()  # LLVM kernels run asynchronously: wait for the result

    cold, best = _best(run_drjit, repeat)
    out.update(drjit_cold_s=cold, drjit_s=best, drjit_rate=ch / best)
    width = engine_packet_width()
    out["packet_width"] = width
    if other_width and width and other_width != width:
        set_engine_packet_width(other_width)
        try:  # the same kernel compiled for other_width-lane packets, in the same run
            cold, best = _best(run_drjit, repeat)
        finally:
            set_engine_packet_width(None)
        out.update(other_width=other_width, other_width_rate=ch / best)
    threads = dr.thread_count()
    dr.set_thread_count(1)
    try:
        cold, best = _best(run_drjit, repeat)
    finally:
        dr.set_thread_count(threads)
    out.update(drjit_threads=threads, drjit1_s=best, drjit1_rate=ch / best)
    out["drjit1_speedup_vs_numpy32"] = out["drjit1_rate"] / out["numpy32_rate"]
    cold, best = _best(lambda: cost(X), repeat)
    out.update(fused_cold_s=cold, fused_s=best, fused_rate=ch / best)
    if cost._order is not None:  # the model packs its lanes: time it without, same run
        plain = DrJitCost(model, cost.target, wi, wo, order_lanes=False)
        _, best = _best(lambda: (dr.eval(*plain.population_fr(X)), dr.sync_thread()), repeat)
        out["unordered_rate"] = ch / best
        _, best = _best(lambda: plain(X), repeat)
        out["unordered_fused_rate"] = ch / best
    full = DrJitCost(model, cost.target, wi, wo, all_fields=True)  # every field gathered
    row_s, full_s = _alternating_best(
        [lambda c=c: (dr.eval(*c.population_fr(X)), dr.sync_thread()) for c in (cost, full)],
        2 * repeat,
    )
    out.update(row_rate=ch / row_s, all_fields_rate=ch / full_s)
    out.update(_special_cases(cost, X, ch, repeat))
    out["fields_read"] = len(cost._fields)
    out["speedup_vs_numpy"] = out["drjit_rate"] / out["numpy_rate"]
    out["fused_speedup_vs_numpy"] = out["fused_rate"] / out["numpy_rate"]
    return out


def _special_cases(cost: DrJitCost, X: np.ndarray, ch: int, repeat: int) -> dict:
    """Eqs. FM.1-FM.2 (gonio.fastmath) against Dr.Jit's own ``power`` / ``log`` (traced inside
    ``fastmath.disabled()``), fr and fused, timed in turns: what the saved selects buy."""
    import drjit as dr

    def fr() -> None:
        dr.eval(*cost.population_fr(X))
        dr.sync_thread()

    def baseline(fn: Callable) -> Callable:
        def run() -> None:
            with fastmath.disabled():
                fn()

        return run

    fused = lambda: cost(X)  # noqa: E731
    fr_s, fr0_s, fused_s, fused0_s = _alternating_best(
        [fr, baseline(fr), fused, baseline(fused)], 2 * repeat
    )
    return {"fastmath_fr_gain": fr0_s / fr_s, "fastmath_fused_gain": fused0_s / fused_s,
            "drjit_math_rate": ch / fr0_s}  # fmt: skip


def _section(rows: list[dict], key: str, title: Callable, line: Callable) -> None:
    """One same-run comparison: a title (from its first row) and a line per row with ``key``."""
    chosen = [r for r in rows if r.get(key)]
    if chosen:
        print("\n" + title(chosen[0]))
        for r in chosen:
            print(line(r))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--samples", type=int, default=50_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--models", default=",".join(m for m in MODELS if MODELS[m].fittable))
    ap.add_argument(
        "--packet-width",
        type=int,
        default=8,
        help="also time the Dr.Jit path at this LLVM packet width (0: no)",
    )
    args = ap.parse_args()
    allocator = steady_allocator()  # no baseline pays page faults the others do not
    print(f"allocator: {allocator}")
    rows = [  # every model on the same directions, from the same seed: its figures do not
        # depend on which models ran before it
        bench_model(
            name, args.population, args.samples, args.repeat, np.random.default_rng(1),
            args.packet_width,
        )
        for name in args.models.split(",")
    ]  # fmt: skip
    print(
        f"{'model':18s} {'numpy ch/s':>12s} {'drjit ch/s':>12s} {'x numpy':>8s} "
        f"{'fused ch/s':>12s} {'x numpy':>8s} {'numpy32 1t':>12s} {'drjit 1t':>12s} "
        f"{'x numpy32':>9s}"
    )
    for r in rows:
        if r.get("drjit_rate") is None:
            print(f"{r['model']:18s} {r['numpy_rate']:12.3e} {'(no LLVM)':>12s}")
            continue
        print(
            f"{r['model']:18s} {r['numpy_rate']:12.3e} {r['drjit_rate']:12.3e} "
            f"{r['speedup_vs_numpy']:8.1f} {r['fused_rate']:12.3e} "
            f"{r['fused_speedup_vs_numpy']:8.1f} {r['numpy32_rate']:12.3e} "
            f"{r['drjit1_rate']:12.3e} {r['drjit1_speedup_vs_numpy32']:9.1f}"
        )
    _section(
        rows,
        "other_width_rate",
        lambda r: (
            f"Dr.Jit ch/s by LLVM packet width (gonio's {r['packet_width']} against "
            f"{r['other_width']}, same run):"
        ),
        lambda r: (
            f"{r['model']:18s} {r['packet_width']:>3d}: {r['drjit_rate']:10.3e}  "
            f"{r['other_width']:>3d}: {r['other_width_rate']:10.3e}  {r['packet_width']}/"
            f"{r['other_width']} = {r['drjit_rate'] / r['other_width_rate']:.2f}"
        ),
    )
    _section(
        rows,
        "unordered_rate",
        lambda r: "Lane packing (Model.sample_order_key / population_order_key), same run:",
        lambda r: (
            f"{r['model']:18s} drjit {r['drjit_rate']:10.3e} / unpacked "
            f"{r['unordered_rate']:10.3e} = {r['drjit_rate'] / r['unordered_rate']:.2f}   "
            f"fused {r['fused_rate']:10.3e} / unpacked {r['unordered_fused_rate']:10.3e} = "
            f"{r['fused_rate'] / r['unordered_fused_rate']:.2f}"
        ),
    )
    _section(
        rows,
        "fastmath_fr_gain",
        lambda r: "Eqs. FM.1-FM.2 (gonio.fastmath) / Dr.Jit's power and log, in turns:",
        lambda r: (
            f"{r['model']:18s} fr {r['fastmath_fr_gain']:5.2f}x   fused "
            f"{r['fastmath_fused_gain']:5.2f}x   (fr with Dr.Jit's: {r['drjit_math_rate']:10.3e})"
        ),
    )
    _section(
        rows,
        "all_fields_rate",
        lambda r: "Lane row (fields the model reads + its sample terms / all 8 fields), in turns:",
        lambda r: (
            f"{r['model']:18s} {r['fields_read']} fields {r['row_rate']:10.3e} / all "
            f"{r['all_fields_rate']:10.3e} = {r['row_rate'] / r['all_fields_rate']:.2f}"
        ),
    )
    print(
        "x numpy: Dr.Jit f32 on all threads vs numpy f64, 1 thread, geometry per chunk; "
        "x numpy32: both 1 thread, float32, geometry once (like with like)"
    )
    abc = next((r for r in rows if r["model"] == "abc"), None)
    if abc and abc.get("drjit_rate"):
        print(
            f"ABC targets: fast path {abc['drjit_rate']:.3g} ch-eval/s (target 1e9: "
            f"{'met' if abc['drjit_rate'] >= 1e9 else 'NOT met'}), "
            f"{abc['speedup_vs_numpy']:.1f}x numpy (target 30x: "
            f"{'met' if abc['speedup_vs_numpy'] >= 30 else 'NOT met'})"
        )
    goniochromatic_targets(rows, abc)
    machine = {"machine": platform.platform(), "processor": platform.processor()}
    write_result("bench_models", {**machine, "allocator": allocator, "results": rows})


#: issue 12's fast-path targets (ch-eval/s on 2 cores): thin_film 2e8, the other new models 5e8;
#: None: the issue sets none (the optional thickness spread, reported against thin_film)
GONIO_TARGETS: dict[str, float | None] = {"thin_film": 2e8, "thin_film_spread": None}
GONIO_MODELS = ("abc_rgb", "ggx_rgb", "thin_film", "thin_film_spread", "abc_table",
                "ggx_table", "abc_table2", "ggx_table2", "abc_table2f", "ggx_table2f",
                "abc_table2c", "ggx_table2c")  # fmt: skip


def goniochromatic_targets(rows: list[dict], abc: dict | None) -> None:
    """Issue 12's targets per new model, and its rate as a fraction of ABC's in the same run
    (the machine-independent figure: the targets are 0.5 and 0.2 of ABC's own 1e9)."""
    chosen = [r for r in rows if r["model"] in GONIO_MODELS and r.get("drjit_rate")]
    if not chosen:
        return
    print("\nGoniochromatic models (issue 12), fast path:")
    film = next((r["drjit_rate"] for r in chosen if r["model"] == "thin_film"), None)
    for r in chosen:
        target = GONIO_TARGETS.get(r["model"], 5e8)
        share = f"  {r['drjit_rate'] / abc['drjit_rate']:.2f} x ABC" if abc else ""
        if target is None:
            verdict = "no target" + (f", {r['drjit_rate'] / film:.2f} x thin_film" if film else "")
        else:
            verdict = (
                "target " + f"{target:.0e}: " + ("met" if r["drjit_rate"] >= target else "NOT met")
            )
        print(f"{r['model']:18s} {r['drjit_rate']:10.3e} ({verdict}){share}")
        if abc:
            r["fraction_of_abc"] = r["drjit_rate"] / abc["drjit_rate"]


if __name__ == "__main__":
    main()
