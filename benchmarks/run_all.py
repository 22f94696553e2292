"""Run every benchmark in turn (``make bench``); each prints its table and writes JSON.

Usage: ``python -m benchmarks.run_all [--quick]`` (``--quick`` passes ``--quick`` to the fit
and Nelder-Mead benchmarks and ``--limit 20`` to the batch one).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
BENCHMARKS = [
    "bench_models",
    "bench_fit",
    "bench_table_fit",
    "bench_nm",
    "bench_measure",
    "bench_render",
    "bench_batch",
    "bench_coverage",
    "bench_export",
    "bench_openpbr_reference",
]
QUICK_ARGS = {
    "bench_fit": ["--quick"],
    "bench_nm": ["--quick"],
    "bench_batch": ["--limit", "20"],
    "bench_coverage": ["--replicates", "5"],
    "bench_export": ["--quick"],
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    failed = []
    for name in BENCHMARKS:
        extra = QUICK_ARGS.get(name, []) if args.quick else []
        print(f"\n=== {name} {' '.join(extra)}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(HERE / f"{name}.py"), *extra])
        print(f"=== {name}: exit {rc}, {time.perf_counter() - t0:.0f} s", flush=True)
        if rc:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
