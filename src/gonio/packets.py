"""The LLVM packet width of the fitting engine's Dr.Jit kernels.

Dr.Jit's LLVM backend compiles every kernel for packets of its CPU's vector width (8 float32
lanes with AVX2). The fitting engine's kernels run faster on packets of two vectors (16 lanes:
1.03-1.8x on every model but ``thin_film``, whose packed lanes gain nothing, in 83 of the 84
timings of six ``benchmarks/bench_models.py`` runs on 2026-12-23, which time both), while
Mitsuba's path tracing renders slower on them (``benchmarks/bench_render.py --packet-width 16``).
So the engine sets the width around its own evaluations (:func:`engine_packets`) and restores
it. drjit 1.5 sets the width only in its C++ library (``jit_llvm_set_target``), reached here by
``ctypes``; a build without the symbols keeps its own width and everything works as before.
The width is process-wide: a Mitsuba render in another thread during an engine evaluation is
compiled at the engine's width (the same image to float32 rounding, a little slower).
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Iterator
from typing import Any

from .backend import has_llvm, warn_once

__all__ = [
    "WIDE_PACKET",
    "engine_packet_width",
    "engine_packets",
    "llvm_packet_width",
    "llvm_packets",
    "set_engine_packet_width",
]

#: LLVM packet width of the fitting engine's kernels where Dr.Jit picks 8 lanes (AVX2): 16,
#: two vectors per instruction, measured 1.03-1.8x faster on the models here (thin_film:
#: 0.95-1.02x; ``benchmarks/bench_models.py``, which times both); Mitsuba renders keep
#: Dr.Jit's own width (16 lanes render ~1.3x slower, ``benchmarks/bench_render.py
#: --packet-width 16``)
WIDE_PACKET = 16


def _llvm_target_api(dr: Any) -> tuple[Any, Any, Any, Any] | None:
    """``(width, cpu, features, set_target)`` of drjit-core's C++ API via ctypes (drjit 1.5
    does not bind ``jit_llvm_set_target`` in Python); ``None`` in a build without them."""
    import ctypes

    try:
        lib = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
        api = (
            lib._Z21jit_llvm_vector_widthv,
            lib._Z19jit_llvm_target_cpuv,
            lib._Z24jit_llvm_target_featuresv,
            lib._Z19jit_llvm_set_targetPKcS0_j,
        )
    except (OSError, AttributeError):
        return None
    api[0].restype = ctypes.c_uint32
    api[1].restype = api[2].restype = ctypes.c_char_p
    api[3].argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
    return api


@functools.cache
def _api() -> tuple[tuple[Any, Any, Any, Any], int] | None:
    """The target API and Dr.Jit's own width (read once, before gonio changes it)."""
    if not has_llvm():
        return None
    import drjit as dr

    api = _llvm_target_api(dr)
    return None if api is None else (api, int(api[0]()))


_ENGINE_WIDTH: list[int] = []  # set_engine_packet_width's override, if any


def engine_packet_width() -> int | None:
    """The packet width of the fitting engine's kernels: ``GONIO_LLVM_WIDTH`` (a power of two;
    ``0``: Dr.Jit's own), else :data:`WIDE_PACKET` where Dr.Jit picks 8, else Dr.Jit's own
    (or :func:`set_engine_packet_width`'s). ``None`` without LLVM or the target API."""
    default = _default_engine_width()
    return _ENGINE_WIDTH[-1] if _ENGINE_WIDTH and default is not None else default


def set_engine_packet_width(width: int | None) -> None:
    """Override :func:`engine_packet_width` (``None``: back to the default); benchmarks time
    the engine at another width with it."""
    _ENGINE_WIDTH.clear()
    if width is not None:
        _ENGINE_WIDTH.append(int(width))


@functools.cache
def _default_engine_width() -> int | None:
    found = _api()
    if found is None:
        return None
    native = found[1]
    raw = os.environ.get("GONIO_LLVM_WIDTH") or None
    if raw is not None:
        if raw.strip().isdigit() and not int(raw) & (int(raw) - 1):
            return int(raw) or native
        warn_once("llvm-width", f"GONIO_LLVM_WIDTH={raw!r} is not 0 or a power of two: ignored")
    return WIDE_PACKET if native == 8 else native


def llvm_packet_width() -> int | None:
    """The LLVM packet width Dr.Jit compiles for now (``None`` without LLVM or the API)."""
    found = _api()
    return None if found is None else int(found[0][0]())


def _set_llvm_packet_width(width: int) -> None:
    """Compile later Dr.Jit LLVM kernels for ``width``-lane packets, keeping the target CPU
    and features Dr.Jit detected."""
    found = _api()
    if found is not None and found[0][0]() != width:
        found[0][3](found[0][1](), found[0][2](), width)


@contextlib.contextmanager
def llvm_packets(width: int | None) -> Iterator[None]:
    """Kernels evaluated inside are compiled for ``width``-lane packets (``None``: as they
    are), then Dr.Jit's width is restored; without LLVM or the target API, a no-op."""
    before = llvm_packet_width()
    if width is None or before is None or width == before:
        yield
        return
    _set_llvm_packet_width(width)
    try:
        yield
    finally:
        _set_llvm_packet_width(before)


def engine_packets() -> contextlib.AbstractContextManager[None]:
    """Kernels evaluated inside are compiled at :func:`engine_packet_width` (then restored)."""
    return llvm_packets(engine_packet_width())
