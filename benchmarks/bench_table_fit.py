"""Benchmark: fit time of the goniochromatic models on paper-sized tables, beside ABC's (issue 12).

For each material the in-plane table of :mod:`bench_goniochromatic` (the paper's sweeps, 0.5 deg
steps, 2 % noise, seed 0: ~1,600 samples; the GCMS example's own sweeps) is fitted by ABC
(``gonio.fit.fit``, M2, hybrid, seed 1, its defaults) and by every new model with its defaults
(per-channel lobes: 2 restarts; colour tables: base fit + projection, Eq. CT.2 / CT.3). The
machine is shared and noisy, so each time is reported as a ratio to ABC's time **on the same
table in the same run** (``--repeat k``: the best of ``k`` runs of each). For the colour tables
one projection at the base fit's shape is also timed both ways: the normal equations of Eq. CT.3
(:class:`gonio.fit.table_projection.TableProjection`) and scipy's BVLS on the stacked system
(the implementation before it), with the relative difference of their costs.

Prints one table and writes ``benchmarks/results/bench_table_fit.json``.

Usage: ``python benchmarks/bench_table_fit.py [--materials a,b] [--models x,y] [--repeat k]
[--no-bvls] [--smoothness auto|default|L]`` (``auto``: the colour tables choose their lambda by
leave-one-capture-out, Eq. CT.7, whose fits the time includes)
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).parent))

from allocator import steady_allocator
from bench_goniochromatic import truth_of
from gonio.color import compare_colors, material_colors
from gonio.fit import fit
from gonio.fit.color_table import fit_color_table, is_color_table
from gonio.fit.table_projection import TableProjection, stacked_bvls
from gonio.fit.table_smoothness import parse_smoothness
from gonio.material import Material
from gonio.models import get_model
from record import write_result

MATERIALS = ("pearl-paint", "cc-ibiza-sunset", "satin-rosaline", "irid-flake-paint1", "gcms")
MODELS = (
    "abc_rgb",
    "ggx_rgb",
    "thin_film",
    "thin_film_spread",
    "abc_table",
    "ggx_table",
    "abc_table2",
    "ggx_table2",
    "abc_table2f",
    "ggx_table2f",
    "abc_table2c",
    "ggx_table2c",
)


def fit_once(
    table: Any, model: str, smoothness: float | str | None = None
) -> tuple[Material, float, float, dict[str, Any]]:
    """``(material, M2, seconds, extra)`` of one seeded fit with the model's defaults (colour
    tables at ``smoothness``: None their default, ``"auto"`` Eq. CT.7's choice)."""
    t0 = time.perf_counter()
    if is_color_table(model):
        res = fit_color_table(table, model, seed=1, smoothness=smoothness)
        return res.material, res.m2, time.perf_counter() - t0, res.extra
    out = fit(table, model, "m2", "hybrid", seed=1)
    return out.material, out.fun, time.perf_counter() - t0, {}


def projection_times(table: Any, model: str, base: Material) -> dict[str, float]:
    """One CT.2 projection at ``base``'s shape: normal equations vs stacked BVLS (both with one
    BLAS thread, as the fit runs: threads spinning on a busy 2-core machine cost 100x)."""
    m = get_model(model)
    scale = np.array([np.maximum(np.asarray(base.params[n], float), 1e-3) for n in m.table_names])
    proj = TableProjection(table, m, scale, 1e-6)
    shape = {p.name: float(base.params[p.name]) for p in m.parameters if not p.per_channel}
    with threadpool_limits(limits=1, user_api="blas"):
        t0 = time.perf_counter()
        r_fast = proj.solve([shape])[0][0]
        fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        r_ref = stacked_bvls(proj, shape)[0]
        ref = time.perf_counter() - t0
    c_fast, c_ref = float(r_fast @ r_fast), float(r_ref @ r_ref)
    return {"normal_eq_s": fast, "bvls_s": ref, "cost_rel_diff": (c_fast - c_ref) / c_ref}


def run(
    materials: list[str],
    models: list[str],
    repeat: int,
    bvls: bool = True,
    smoothness: float | str | None = None,
) -> list[dict[str, Any]]:
    rows = []
    for name in materials:
        table, truth, channels = truth_of(name)
        fit_once(table, "abc")  # warm-up: imports and compiled kernels are not fit time
        abc_s = min(fit_once(table, "abc")[2] for _ in range(repeat))
        print(f"{name}: {len(table)} samples, ABC {abc_s:.2f} s", flush=True)
        for model in models:
            runs = [fit_once(table, model, smoothness) for _ in range(repeat)]
            mat, m2, _, extra = runs[0]
            seconds = min(r[2] for r in runs)
            fitted = Material(mat.model, mat.params, channels=channels)
            cmp = compare_colors(truth, material_colors(fitted)).summary()
            row = {
                "material": name,
                "model": model,
                "n_samples": len(table),
                "fit_s": seconds,
                "abc_s": abc_s,
                "ratio": seconds / abc_s,
                "m2": float(m2),
                "dE00_mean": cmp["dE00_mean"],
                "dE00_max": cmp["dE00_max"],
                "reproducible": bool(all(r[1] == m2 for r in runs)),
                **{k: v for k, v in extra.items() if isinstance(v, int | float)},
            }
            if is_color_table(model) and bvls:
                base = fit(table, get_model(model).base_model.name, "m2", "hybrid", seed=1)
                row |= projection_times(table, model, base.material)
            rows.append(row)
            proj = (
                f"  projection {row['normal_eq_s'] * 1e3:6.1f} ms vs BVLS "
                f"{row['bvls_s'] * 1e3:7.1f} ms (cost {row['cost_rel_diff']:+.1e})"
                if "bvls_s" in row
                else ""
            )
            print(
                f"  {model:11s} {seconds:6.2f} s = {row['ratio']:5.2f} x ABC  M2 {m2:.4e}  "
                f"dE00 {row['dE00_mean']:5.2f}/{row['dE00_max']:5.2f}{proj}",
                flush=True,
            )
    return rows


def report(rows: list[dict[str, Any]]) -> None:
    """Fit time / ABC's fit time: materials down, models across."""
    materials = list(dict.fromkeys(r["material"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    print("\nfit time / ABC fit time (same table, same run); ABC seconds in brackets")
    print(f"{'material':24s}" + "".join(f"{m:>12s}" for m in models))
    for mat in materials:
        cells = {r["model"]: r for r in rows if r["material"] == mat}
        abc = next(iter(cells.values()))["abc_s"]
        print(f"{mat:16s} ({abc:4.2f}s)" + "".join(f"{cells[m]['ratio']:12.2f}" for m in models))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--materials", default=",".join(MATERIALS))
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument(
        "--no-bvls", action="store_true", help="skip the BVLS comparison (4-25 s a fine table)"
    )
    ap.add_argument(
        "--smoothness",
        default=None,
        help="the colour tables' lambda: default (each model's), auto (Eq. CT.7) or a number",
    )
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    models = args.models.split(",")
    lam = parse_smoothness(args.smoothness)
    rows = run(args.materials.split(","), models, max(1, args.repeat), not args.no_bvls, lam)
    report(rows)
    meta = {"numpy": np.__version__, "machine": platform.machine(), "python": sys.version}
    meta["smoothness"] = lam
    write_result("bench_table_fit", {"rows": rows, **meta})


if __name__ == "__main__":
    main()
