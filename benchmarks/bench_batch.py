"""Benchmark: batch fitting of the in-plane slices of the 100 MERL neural BRDFs (ABC, M2, GA).

Each material's in-plane sweeps (theta_i = 0, 20, 30, 40 and the retro slice, 1 deg steps,
:func:`gonio.samples.in_plane_sweeps`) are fitted by one independent job
(:func:`gonio.study.run.fit_job`) run through :func:`gonio.study.batch.run_batch` on a local
process pool of 1 and of 2 workers (the baseline is the 1-worker run, in the same process).
Each worker's Dr.Jit thread pool is limited to ``--threads`` threads (default 1) so that the
workers, not Dr.Jit's own threads, share the cores. Prints a table and writes
``benchmarks/results/bench_batch.json``. The fits of both runs must agree bit for bit (same
seeds) -- checked.

Reads the networks from ``../shared/data/nbrdf/merl`` (benchmarks may; tests may not).

Usage: ``python benchmarks/bench_batch.py [--limit 10] [--workers 1,2] [--population 100]``
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

HERE = Path(__file__).resolve().parent
DEFAULT_NBRDF = HERE.parent.parent / "shared" / "data" / "nbrdf" / "merl"
MODULE = __spec__.name if __spec__ is not None else "bench_batch"


def fit_slice(threads: int, **kwargs: Any) -> dict[str, Any]:
    """Worker: limit Dr.Jit's threads, then run the study's fit job."""
    if threads > 0:
        try:
            import drjit as dr

            dr.set_thread_count(threads)
        except ImportError:  # pragma: no cover - numpy engine
            pass
    from gonio.study.run import fit_job

    cpu0 = time.process_time()
    out = fit_job(**kwargs)
    out["cpu_s"] = time.process_time() - cpu0  # this worker's CPU time (all its threads)
    return out


def make_jobs(folder: Path, limit: int | None, fit_options: dict[str, Any], threads: int) -> list:
    from gonio.models.neural import load_neural_brdf
    from gonio.samples import SampleTable, in_plane_sweeps
    from gonio.study.batch import Job

    files = sorted(folder.glob("*.npz"))[: limit or None]
    if not files:
        raise SystemExit(f"no neural BRDFs (*.npz) in {folder}")
    wi, wo, tl, retro = in_plane_sweeps(step=1.0)
    jobs = []
    for f in files:
        model = load_neural_brdf(f)
        table = SampleTable.from_vectors(
            wi, wo, model.evaluate(wi, wo, {}), theta_l=tl, extra={"retro": retro},
            meta={"source": f"nbrdf {f.stem}, in-plane", "channels": "model_rgb"},
        )  # fmt: skip
        labels = {"sample": f.stem, "model": "abc", "metric": "m2", "subset": "in-plane"}
        jobs.append(
            Job(
                f.stem,
                f"{MODULE}:fit_slice",
                {
                    "threads": threads,
                    "name": f"{f.stem}-abc-m2-ga",
                    "table": table,
                    "evaluation": table,
                    "model": "abc",
                    "metric": "m2",
                    "optimizer": "ga",
                    "seed": 1,
                    "options": fit_options,
                    "labels": labels,
                },
            )
        )
    return jobs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nbrdf", type=Path, default=DEFAULT_NBRDF, help="folder of MERL *.npz")
    ap.add_argument("--limit", type=int, default=None, help="only the first N materials")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--threads", type=int, default=1, help="Dr.Jit threads per worker")
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--generations", type=int, default=400)
    ap.add_argument("--stall", type=int, default=50)
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not

    from gonio.study.batch import run_batch

    fit_options = {
        "population": args.population,
        "max_generations": args.generations,
        "stall_generations": args.stall,
    }
    counts = [int(w) for w in args.workers.split(",")]
    t0 = time.perf_counter()
    jobs = make_jobs(args.nbrdf, args.limit, fit_options, args.threads)
    prep_s = time.perf_counter() - t0
    runs: list[dict[str, Any]] = []
    results: dict[int, dict[str, Any]] = {}
    for n in counts:
        with tempfile.TemporaryDirectory(prefix="gonio-bench-batch-") as tmp:
            t0 = time.perf_counter()
            report = run_batch(jobs, tmp, workers=n)
            wall = time.perf_counter() - t0
        if report.failed:
            raise SystemExit(f"{len(report.failed)} fits failed: {report.failed}")
        fit_s = sum(r["time_s"] for r in report.results.values())
        cpu_s = sum(r["cpu_s"] for r in report.results.values())
        results[n] = report.results
        runs.append(
            {"workers": n, "wall_s": wall, "sum_fit_s": fit_s, "sum_cpu_s": cpu_s,
             "jobs": len(jobs), "load_avg_after": os.getloadavg()[0]}
        )  # fmt: skip
    base = runs[0]["wall_s"]
    for r in runs:
        r["speedup"] = base / r["wall_s"]
    same = all(
        {k: v["material"]["parameters"] for k, v in results[n].items()}
        == {k: v["material"]["parameters"] for k, v in results[counts[0]].items()}
        for n in counts
    )
    print(f"Batch fit: {len(jobs)} MERL neural BRDFs, in-plane slices "
          f"({len(jobs[0].kwargs['table'])} samples each), ABC, M2, GA "
          f"(population {args.population}, <= {args.generations} generations); "
          f"{args.threads} Dr.Jit thread(s) per worker; {os.cpu_count()} cores")  # fmt: skip
    print(f"{'workers':>8} {'wall [s]':>10} {'sum of fits [s]':>16} {'CPU of fits [s]':>16} "
          f"{'wall per fit [s]':>17} {'speed-up':>9} {'load avg':>9}")  # fmt: skip
    for r in runs:
        print(f"{r['workers']:>8} {r['wall_s']:>10.2f} {r['sum_fit_s']:>16.2f} "
              f"{r['sum_cpu_s']:>16.2f} {r['wall_s'] / r['jobs']:>17.3f} "
              f"{r['speedup']:>8.2f}x {r['load_avg_after']:>9.2f}")  # fmt: skip
    print("(sum of fits > CPU of fits: the workers waited for a core, e.g. other jobs' load)")
    print(f"identical fitted parameters across worker counts: {same}")
    out = {
        "benchmark": "bench_batch",
        "materials": len(jobs),
        "fit": {"model": "abc", "metric": "m2", "optimizer": "ga", **fit_options},
        "threads_per_worker": args.threads,
        "prepare_s": prep_s,
        "runs": runs,
        "baseline": "1st worker count in the same run",
        "identical_results": same,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
    }
    write_result("bench_batch", out)
    if not same:
        raise SystemExit("fits differ between worker counts: not reproducible")


if __name__ == "__main__":
    main()
