"""Benchmark: where Nelder-Mead from the centre of the box ends, against gonio's hybrid (issue 15).

The paper reports that Nelder-Mead stalls. This measures it on realistic tables, over several
seeds: the far-field capture geometry of the paper's four theta_L
(``capture_geometry(points=1000)``, ~3,900 samples x 3 channels) sampled from the published ABC
fits of gold-metallic-paint (a metal) and red-plastic (a dielectric) with 2 % multiplicative
noise, one table per noise seed. Jobs: ABC on both materials, Lafortune on the gold tables (data
of another model), under M1 and M2, with the default (physical) bounds and the paper's
(``merl``). Nelder-Mead starts from the centre of the search box (deterministic); the hybrid
(GA + LM polish) runs with ``seed`` = the noise seed.

Per job: both final costs (float64), their ratio ``NM / hybrid`` and both wall times. Summary per
model x bounds: median and range of the ratio, and how many jobs end within 1e-3 relative.

Usage: ``python benchmarks/bench_nm.py [--noise-seeds 3] [--points 1000] [--quick]``
(``--quick``: gold, one noise seed, ABC only).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from gonio.data import published_fit
from gonio.fit import fit
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

CLOSE = 1e-3  # "ends at the hybrid's cost": within this relative margin


def jobs(noise_seeds: int, quick: bool) -> list[tuple[str, int, str, str, str | None]]:
    """``(material, noise seed, model, metric, bounds)``."""
    seeds = range(1, (1 if quick else noise_seeds) + 1)
    mats = ("gold-metallic-paint",) if quick else ("gold-metallic-paint", "red-plastic")
    out = [
        (m, s, "abc", met, b)
        for m in mats
        for s in seeds
        for met in ("m1", "m2")
        for b in (None, "merl")
    ]
    if not quick:
        out += [
            ("gold-metallic-paint", s, "lafortune", met, b)
            for s in seeds
            for met in ("m1", "m2")
            for b in (None, "merl")
        ]
    return out


def table(material: str, noise_seed: int, points: int) -> SampleTable:
    wi, wo, tl = capture_geometry(points=points)
    clean = get_model("abc").evaluate(wi, wo, published_fit("abc", material))
    noise = 1 + 0.02 * np.random.default_rng(noise_seed).standard_normal(clean.shape)
    meta = {"source": f"ABC {material} + 2% noise (seed {noise_seed})"}
    return SampleTable.from_vectors(wi, wo, np.maximum(clean * noise, 0), theta_l=tl, meta=meta)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise-seeds", type=int, default=3)
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    rows = []
    t_all = time.perf_counter()
    print(
        f"  {'material':20s} {'seed':>4s} {'model':9s} {'metric':6s} {'bounds':7s} "
        f"{'NM cost':>10s} {'hybrid':>10s} {'NM/hybrid':>10s} {'NM s':>6s} {'hyb s':>6s}"
    )
    for mat, seed, model, metric, bounds in jobs(args.noise_seeds, args.quick):
        t = table(mat, seed, args.points)
        t0 = time.perf_counter()
        nm = fit(t, model, metric, "nelder-mead", bounds=bounds)
        t1 = time.perf_counter()
        hy = fit(t, model, metric, "hybrid", seed=seed, bounds=bounds)
        t2 = time.perf_counter()
        r = {
            "material": mat,
            "noise_seed": seed,
            "model": model,
            "metric": metric,
            "bounds": bounds or "default",
            "n_samples": len(t),
            "nm_cost": nm.fun,
            "hybrid_cost": hy.fun,
            "ratio": nm.fun / hy.fun,
            "nm_time_s": t1 - t0,
            "hybrid_time_s": t2 - t1,
            "nm_message": nm.message,
        }
        rows.append(r)
        print(
            f"  {mat:20s} {seed:4d} {model:9s} {metric:6s} {r['bounds']:7s} "
            f"{nm.fun:10.4g} {hy.fun:10.4g} {r['ratio']:10.4g} {t1 - t0:6.1f} {t2 - t1:6.1f}",
            flush=True,
        )
    summary = []
    for model in sorted({r["model"] for r in rows}):
        for bounds in ("default", "merl"):
            ratios = [r["ratio"] for r in rows if r["model"] == model and r["bounds"] == bounds]
            if not ratios:
                continue
            close = sum(q <= 1 + CLOSE for q in ratios)
            summary.append(
                {
                    "model": model,
                    "bounds": bounds,
                    "jobs": len(ratios),
                    "median_ratio": statistics.median(ratios),
                    "min_ratio": min(ratios),
                    "max_ratio": max(ratios),
                    "within_1e-3": close,
                }
            )
            print(
                f"{model} {bounds}: NM / hybrid median {statistics.median(ratios):.4g}, "
                f"range {min(ratios):.4g}-{max(ratios):.4g}; within {CLOSE:g} relative in "
                f"{close} of {len(ratios)}"
            )
    total = time.perf_counter() - t_all
    print(f"total {total:.0f} s")
    doc = {"machine": platform.platform(), "points": args.points, "total_s": total}
    write_result("bench_nm", {**doc, "results": rows, "summary": summary}, default=float)


if __name__ == "__main__":
    main()
