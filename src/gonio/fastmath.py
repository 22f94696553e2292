"""float32 ``log2`` and ``exp2`` for Dr.Jit lanes whose arguments need no special cases.

Dr.Jit's ``log``, ``exp`` and ``power`` are Cephes approximations wrapped in the cases of a
general argument: zero, negative, infinite and NaN inputs, overflow and underflow, each a
compare and a select per lane. Two of gonio's hot expressions never meet those cases: ABC's
``(1 + B (1 - n.h))^-C`` (Eq. 4; ``B`` and ``1 - n.h`` are finite and non-negative) and M2's
``ln(1 + fr cos_i)`` (Eq. 9; ``fr >= 0``). Their argument is a finite float >= 1. For such an
argument these functions are approximations of the same accuracy without the cases:

* ``log2_positive`` (Eq. FM.1): ``x = m 2^e`` with ``m`` in ``[2/3, 4/3)`` by integer
  arithmetic on the bits (no compare, no select), then
  ``ln m = t - t^2/2 + t^3 P(t)``, ``t = m - 1``, ``P`` of degree 7.
* ``exp2_clamped`` (Eq. FM.2): ``2^w = 2^n 2^f``, ``n = round(w)``, ``f`` in ``[-1/2, 1/2]``,
  ``2^f`` a polynomial of degree 6, ``2^n`` written into the exponent bits. ``w`` is clamped to
  ``[-127, 127]`` first, so ``2^n`` is 0 below ``2^-126.5`` (underflow to zero, as Dr.Jit's).

The coefficients are least-squares Chebyshev fits (``tests/test_fastmath.py`` derives them
again with numpy and checks them). Their approximation errors, 1.5e-8 and 6.2e-9 relative, lie
below float32's half-ulp (6e-8), so the results are Dr.Jit's to float32 rounding
(``tests/test_fastmath.py``: the same error against float64 numpy as ``dr.power`` / ``dr.log``
at 3 million arguments). ``benchmarks/bench_models.py`` measures what the saved selects buy.

Only float32 JIT arrays take this path; any other type (Python floats of Mitsuba's
``scalar_rgb``, float64 arrays) goes to Dr.Jit's own functions (:class:`gonio.backend.DrJitOps`),
and so does everything traced inside :func:`disabled` (the benchmark's same-run baseline).
Bits are reinterpreted, so no derivative flows through these functions (gonio renders and fits
need none).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

#: P(t) of Eq. FM.1, lowest order first: ln(1 + t) = t - t^2/2 + t^3 P(t) on [-1/3, 1/3]
LOG_COEFFICIENTS = (
    0.3333331980575728,
    -0.24999943043586226,
    0.20003837888528558,
    -0.16673399506528802,
    0.14116924547229098,
    -0.1228721057382497,
    0.13434096557159778,
    -0.12430022049564443,
)
#: 2^f of Eq. FM.2 on [-1/2, 1/2], lowest order first
EXP2_COEFFICIENTS = (
    0.9999999999718316,
    0.6931472000679498,
    0.2402265110142287,
    0.05550340668098854,
    0.009618039929760099,
    0.0013395285364318171,
    0.00015465317883446905,
)
_LOG2_E = 1.4426950408889634
_TWO_THIRDS_BITS = 0x3F2AAAAB  # float32 bits of 2/3


_DISABLED = [0]


@contextlib.contextmanager
def disabled() -> Iterator[None]:
    """Trace with Dr.Jit's own ``log`` / ``power`` instead (kernels traced inside differ)."""
    _DISABLED[0] += 1
    try:
        yield
    finally:
        _DISABLED[0] -= 1


def applies(dr: Any, x: Any) -> bool:
    """Whether ``x`` takes these functions: a Dr.Jit JIT array of float32, outside
    :func:`disabled`."""
    return not _DISABLED[0] and bool(dr.is_jit_v(x)) and dr.type_v(x) == dr.VarType.Float32


def _horner(dr: Any, coefficients: tuple[float, ...], t: Any) -> Any:
    p = coefficients[-1]
    for c in coefficients[-2::-1]:
        p = dr.fma(p, t, c)
    return p


def log2_positive(dr: Any, x: Any) -> Any:
    """Eq. FM.1: ``log2 x`` for finite normal ``x > 0`` (float32 JIT array); other inputs give
    meaningless finite numbers, not NaN."""
    Int = dr.int32_array_t(type(x))
    bits = dr.reinterpret_array(Int, x)
    e = (bits - _TWO_THIRDS_BITS) >> 23  # exponent that puts the mantissa in [2/3, 4/3)
    t = dr.reinterpret_array(type(x), bits - (e << 23)) - 1.0
    ln_m = dr.fma(t * t, dr.fma(t, _horner(dr, LOG_COEFFICIENTS, t), -0.5), t)
    return dr.fma(ln_m, _LOG2_E, type(x)(e))


def exp2_clamped(dr: Any, w: Any) -> Any:
    """Eq. FM.2: ``2^w`` for ``w`` clamped to ``[-127, 127]`` (0 below ``2^-126.5``)."""
    w = dr.clip(w, -127.0, 127.0)
    n = dr.round(w)
    Int = dr.int32_array_t(type(w))
    scale = dr.reinterpret_array(type(w), (Int(n) + 127) << 23)
    return _horner(dr, EXP2_COEFFICIENTS, w - n) * scale
