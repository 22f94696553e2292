"""``benchmarks/allocator.py``: every benchmark fixes glibc's thresholds before it times."""

from __future__ import annotations

import ast
import platform
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt only")
def test_steady_allocator_sets_glibcs_thresholds() -> None:
    code = f"import sys; sys.path.insert(0, {str(BENCH)!r}); import allocator; "
    code += "print(allocator.steady_allocator())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "glibc mmap/trim thresholds 1 GiB"


def test_every_timing_benchmark_fixes_the_allocator_in_its_main() -> None:
    for path in sorted(BENCH.glob("bench_*.py")):
        if path.name == "bench_openpbr_reference.py":  # times a JavaScript renderer only
            continue
        main = next(
            f for f in ast.parse(path.read_text()).body
            if isinstance(f, ast.FunctionDef) and f.name == "main"
        )  # fmt: skip
        calls = [n.func.id for n in ast.walk(main) if isinstance(n, ast.Call)
                 and isinstance(n.func, ast.Name)]  # fmt: skip
        assert "steady_allocator" in calls, path.name
