"""A steady C allocator for the benchmarks, so that no engine pays page faults the others do not.

glibc serves large blocks (numpy's temporaries of several MB) by ``mmap`` and returns them to
the system on ``free`` until its dynamic threshold has adapted: a process's first numpy-heavy
benchmark then runs up to 3x slower than the same code later in the process (measured on
``bench_models.py``: the numpy ABC baseline at 2.6e7 ch-eval/s when run first, 7.6e7 with
the thresholds fixed). :func:`steady_allocator` fixes them (``mallopt``) before anything is
timed, so every baseline runs as it would in a warm, long-lived process.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_THRESHOLD = 1 << 30  # 1 GiB: blocks below it come from the heap and stay mapped


def steady_allocator() -> str:
    """Fix glibc's mmap and trim thresholds; returns what was done (for the JSON record)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return "default allocator (no glibc mallopt)"
    ok = mallopt(_M_MMAP_THRESHOLD, _THRESHOLD) == 1 and mallopt(_M_TRIM_THRESHOLD, _THRESHOLD) == 1
    return "glibc mmap/trim thresholds 1 GiB" if ok else "default allocator (mallopt refused)"
