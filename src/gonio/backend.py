"""The array backend: every BRDF formula is written once against an ``Ops`` namespace.

Two engines run the same formula:

* :data:`NUMPY` -- numpy float64, the reference path and the fallback. Arrays broadcast, so a
  population ``(P, 1)`` of parameters against samples ``(1, N)`` gives ``(P, N)``.
* :func:`drjit_ops` -- Dr.Jit (LLVM, float32), the fast path. Arrays are flat; a population is
  laid out as ``P * N`` lanes by gathering. The same ops also serve the Mitsuba 3 plugins, whose
  arrays are Dr.Jit arrays too.

Dr.Jit's LLVM backend needs ``libLLVM`` (Debian ``libllvm19``). Without it, :func:`has_llvm`
is ``False`` and gonio uses numpy (and Mitsuba's ``scalar_rgb``), saying so once.
"""

from __future__ import annotations

import functools
import glob
import logging
import math
import os
import sys
from typing import Any

import numpy as np

from . import fastmath

__all__ = [
    "NUMPY",
    "DrJitCells",
    "DrJitOps",
    "NumpyCells",
    "NumpyOps",
    "Ops",
    "aligned_buffer",
    "drjit_ops",
    "has_llvm",
    "interval_bins",
    "warn_once",
]

log = logging.getLogger("gonio")
_LN_2 = math.log(2.0)
_WARNED: set[str] = set()


def warn_once(key: str, message: str) -> None:
    """Log a warning the first time ``key`` is seen in this process."""
    if key not in _WARNED:
        _WARNED.add(key)
        log.warning(message)


class Ops:
    """Element-wise maths used by the model formulas (numpy-like names)."""

    name = "abstract"
    pi = float(np.pi)

    def sqrt(self, x: Any) -> Any:
        raise NotImplementedError

    def exp(self, x: Any) -> Any:
        raise NotImplementedError

    def log(self, x: Any) -> Any:
        raise NotImplementedError

    def power(self, x: Any, y: Any) -> Any:
        raise NotImplementedError

    def log_one_plus(self, u: Any) -> Any:
        """``ln(1 + u)`` for finite ``u >= 0``, computed as ``log(1 + u)`` (not ``log1p``)."""
        return self.log(1.0 + u)

    def power_one_plus(self, u: Any, y: Any) -> Any:
        """``(1 + u)^y`` for finite ``u >= 0``."""
        return self.power(1.0 + u, y)

    def maximum(self, x: Any, y: Any) -> Any:
        raise NotImplementedError

    def minimum(self, x: Any, y: Any) -> Any:
        raise NotImplementedError

    def abs(self, x: Any) -> Any:
        raise NotImplementedError

    def where(self, cond: Any, x: Any, y: Any) -> Any:
        raise NotImplementedError

    def rsqrt(self, x: Any) -> Any:
        return 1.0 / self.sqrt(x)

    def clip(self, x: Any, lo: float, hi: float) -> Any:
        return self.minimum(self.maximum(x, lo), hi)

    def safe_sqrt(self, x: Any) -> Any:
        return self.sqrt(self.maximum(x, 0.0))

    def dense(self, inputs: list[Any], weight: np.ndarray, bias: np.ndarray) -> list[Any]:
        """One fully connected layer ``x @ W + b`` on a list of input arrays."""
        raise NotImplementedError

    def lookup(self, table: np.ndarray, step: float, x: Any) -> list[Any]:
        """Linear interpolation of the columns of ``table`` ``(n, k)``, sampled at ``0, step,
        2 step, ...``, at ``x >= 0`` (clamped to the last row) -> ``k`` arrays."""
        raise NotImplementedError

    def sincos(self, x: Any) -> tuple[Any, Any]:
        """``(sin x, cos x)`` (radians)."""
        raise NotImplementedError

    def atan2(self, y: Any, x: Any) -> Any:
        """The angle of ``(x, y)`` in ``(-pi, pi]`` (radians)."""
        raise NotImplementedError

    def while_loop(
        self, state: tuple[Any, ...], cond: Any, body: Any, keep: tuple[int, ...] | None = None
    ) -> tuple[Any, ...]:
        """Per lane: ``while cond(*state): state = body(*state)`` (``drjit.while_loop``);
        ``cond`` and ``body`` read per-lane values from ``state`` only. Only the entries
        ``keep`` (default all) of the returned state are meaningful."""
        raise NotImplementedError

    def lookup_rows(
        self, table: np.ndarray, step: float, x: Any, columns: int | None = None
    ) -> tuple[Any, list[Any]]:
        """``(f, row)``: the first ``columns`` (default all) entries of row
        ``i = floor(x / step)`` of ``table`` ``(n, k)`` (``i`` clamped to ``0 .. n - 2``; ``k`` a
        power of two) as arrays, and ``f = x / step - i`` (clamped to ``[0, 1]`` at the ends).
        One gather of a whole row: tables that store a value and its increment per row
        interpolate as ``value + f * increment``."""
        raise NotImplementedError

    def interval(self, knots: tuple[float, ...], x: Any) -> tuple[Any, Any]:
        """``(i, f)`` per lane: the knot interval ``knots[i] <= x < knots[i + 1]`` (an integer,
        clamped to ``0 .. n - 2``) and ``f = (x - knots[i]) / (knots[i + 1] - knots[i])``
        clipped to ``[0, 1]``: the two non-zero hat functions of a piecewise-linear
        interpolant on increasing ``knots`` are ``1 - f`` at ``i`` and ``f`` at ``i + 1``."""
        raise NotImplementedError

    def index(self, x: Any) -> Any:
        """An integer per lane from integers or integral floats (a precomputed index)."""
        raise NotImplementedError

    def cells(self, values: np.ndarray, lanes: Any = None, Float: Any = None) -> Any:
        """Per-lane access to a table of cells: ``values`` ``(K, W)`` (one table) or
        ``(P, K, W)`` (one per individual; ``lanes``: the individual of each Dr.Jit lane, numpy
        broadcasts ``P`` on the leading axis). ``cells(...).rows(k)`` gives the ``W`` entries of
        cell ``k`` (an integer per lane) as arrays. ``Float``: the Dr.Jit array type."""
        raise NotImplementedError


class NumpyCells:
    """:meth:`Ops.cells` on numpy: ``values`` ``(K, W)`` or ``(P, K, W)``."""

    def __init__(self, values: np.ndarray) -> None:
        self.values = np.asarray(values)

    def rows(self, k: Any) -> list[Any]:
        v, k = self.values, np.asarray(k)
        if v.ndim == 2:
            out = v[k]
        else:  # individual p on the leading axis, broadcast against the samples of k
            p = np.arange(v.shape[0]).reshape((-1,) + (1,) * max(k.ndim - 1, 0))
            out = v[p, k]
        return [out[..., j] for j in range(v.shape[-1])]


class DrJitCells:
    """:meth:`Ops.cells` on Dr.Jit: one packet gather of a cell's row per lane."""

    def __init__(self, ops: DrJitOps, table: tuple[Any, int], base: Any, width: int) -> None:
        self.ops, self.table, self.base, self.width = ops, table, base, width

    def rows(self, k: Any) -> list[Any]:
        index = k if self.base is None else self.base + k
        return self.ops.gather_rows(self.table, index, self.width)


_TRANSPOSED: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _transposed(table: np.ndarray) -> np.ndarray:
    """A cached column-major copy of a read-only table (fast ``take`` per column)."""
    hit = _TRANSPOSED.get(id(table))
    if hit is None or hit[0] is not table:
        hit = _TRANSPOSED[id(table)] = (table, np.ascontiguousarray(table.T))
    return hit[1]


class NumpyOps(Ops):
    """numpy float64 (reference)."""

    name = "numpy"

    def sqrt(self, x: Any) -> Any:
        return np.sqrt(x)

    def exp(self, x: Any) -> Any:
        return np.exp(x)

    def log(self, x: Any) -> Any:
        return np.log(x)

    def power(self, x: Any, y: Any) -> Any:
        return np.power(x, y)

    def maximum(self, x: Any, y: Any) -> Any:
        return np.maximum(x, y)

    def minimum(self, x: Any, y: Any) -> Any:
        return np.minimum(x, y)

    def abs(self, x: Any) -> Any:
        return np.abs(x)

    def where(self, cond: Any, x: Any, y: Any) -> Any:
        return np.where(cond, x, y)

    def dense(self, inputs: list[Any], weight: np.ndarray, bias: np.ndarray) -> list[Any]:
        x = np.stack(np.broadcast_arrays(*inputs), axis=-1)
        y = x @ weight.astype(np.float64) + bias.astype(np.float64)
        return [y[..., k] for k in range(y.shape[-1])]

    def lookup(self, table: np.ndarray, step: float, x: Any) -> list[Any]:
        t = np.clip(np.asarray(x, dtype=np.float64) / step, 0.0, table.shape[0] - 1.0)
        i = np.minimum(np.floor(t).astype(np.int64), table.shape[0] - 2)
        f = t - i
        return [table[i, k] * (1.0 - f) + table[i + 1, k] * f for k in range(table.shape[1])]

    def sincos(self, x: Any) -> tuple[Any, Any]:
        return np.sin(x), np.cos(x)

    def atan2(self, y: Any, x: Any) -> Any:
        return np.arctan2(y, x)

    def while_loop(
        self, state: tuple[Any, ...], cond: Any, body: Any, keep: tuple[int, ...] | None = None
    ) -> tuple[Any, ...]:
        """Each pass runs ``body`` on the lanes still going only (``cond`` and ``body`` must
        read per-lane values from ``state``, not from arrays they close over)."""
        flat = [np.array(a, dtype=np.float64).ravel() for a in np.broadcast_arrays(*state)]
        shape = np.broadcast_shapes(*[np.shape(a) for a in state])
        idx, sub = np.arange(flat[0].size), tuple(flat)
        live = np.ones(idx.size, dtype=bool)
        out = range(len(flat)) if keep is None else keep
        while True:
            go = np.broadcast_to(np.asarray(cond(*sub), dtype=bool), idx.shape) & live
            done = np.flatnonzero(live & ~go)
            if done.size:  # a lane's final state is written once, when it stops
                for j in out:
                    flat[j][idx[done]] = sub[j][done]
                live = go
            if not live.any():
                break
            if 4 * np.count_nonzero(live) < 3 * live.size:  # drop the stopped lanes
                idx, sub, live = idx[live], tuple(v[live] for v in sub), live[live]
            sub = tuple(np.broadcast_to(v, idx.shape) for v in body(*sub))
        return tuple(f.reshape(shape) for f in flat)

    def lookup_rows(
        self, table: np.ndarray, step: float, x: Any, columns: int | None = None
    ) -> tuple[Any, list[Any]]:
        t = np.clip(np.asarray(x, dtype=np.float64) / step, 0.0, table.shape[0] - 1.0)
        i = np.minimum(np.floor(t).astype(np.int64), table.shape[0] - 2)
        cols = _transposed(table)
        return t - i, [cols[k].take(i) for k in range(columns or table.shape[1])]

    def interval(self, knots: tuple[float, ...], x: Any) -> tuple[Any, Any]:
        c = np.asarray(knots, dtype=np.float64)
        i = np.clip(np.searchsorted(c, x, side="right") - 1, 0, c.size - 2)
        return i, np.clip((x - c[i]) / (c[i + 1] - c[i]), 0.0, 1.0)

    def index(self, x: Any) -> Any:
        x = np.asarray(x)
        return x if np.issubdtype(x.dtype, np.integer) else x.astype(np.int64)

    def cells(self, values: np.ndarray, lanes: Any = None, Float: Any = None) -> NumpyCells:
        return NumpyCells(values)


class DrJitOps(Ops):
    """Dr.Jit arrays of any backend (LLVM fitting arrays, Mitsuba variant arrays)."""

    name = "drjit"

    def __init__(self) -> None:
        import drjit as dr

        self.dr = dr
        self._tables: dict[tuple[int, Any], tuple[np.ndarray, list[Any]]] = {}

    def sqrt(self, x: Any) -> Any:
        return self.dr.sqrt(x)

    def exp(self, x: Any) -> Any:
        return self.dr.exp(x)

    def rsqrt(self, x: Any) -> Any:
        return self.dr.rsqrt(x)

    def log(self, x: Any) -> Any:
        return self.dr.log(x)

    def power(self, x: Any, y: Any) -> Any:
        return self.dr.power(x, y)

    def log_one_plus(self, u: Any) -> Any:
        """``ln(1 + u)``, ``u >= 0``: on float32 lanes Eq. FM.1 without Dr.Jit's special cases
        (:mod:`gonio.fastmath`); ``+inf`` and NaN pass through unchanged."""
        x = 1.0 + u
        if not fastmath.applies(self.dr, x):
            return self.dr.log(x)
        return self.dr.select(x < math.inf, fastmath.log2_positive(self.dr, x) * _LN_2, x)

    def power_one_plus(self, u: Any, y: Any) -> Any:
        """``(1 + u)^y``, ``u >= 0``: on float32 lanes ``2^(y log2(1 + u))`` by Eqs. FM.1-FM.2
        without Dr.Jit's special cases (:mod:`gonio.fastmath`)."""
        x = 1.0 + u
        if not fastmath.applies(self.dr, x):
            return self.dr.power(x, y)
        return fastmath.exp2_clamped(self.dr, fastmath.log2_positive(self.dr, x) * y)

    def maximum(self, x: Any, y: Any) -> Any:
        return self.dr.maximum(x, y)

    def minimum(self, x: Any, y: Any) -> Any:
        return self.dr.minimum(x, y)

    def abs(self, x: Any) -> Any:
        return self.dr.abs(x)

    def where(self, cond: Any, x: Any, y: Any) -> Any:
        return self.dr.select(cond, x, y)

    def _float_type(self, x: Any) -> Any:
        """The Dr.Jit float array type of the lanes of ``x``."""
        return self.dr.leaf_t(x) if hasattr(self.dr, "leaf_t") else type(x)

    def _cached_rows(self, key: Any, rows: np.ndarray, Float: Any) -> tuple[Any, int]:
        """:meth:`row_table` of ``rows``, made once per ``key`` (and kept alive with it)."""
        if key not in self._tables:
            self._tables[key] = (rows, [self.row_table(rows, Float)])
        return self._tables[key][1][0]

    def lookup(self, table: np.ndarray, step: float, x: Any) -> list[Any]:
        dr = self.dr
        if not dr.is_array_v(x):  # a Python scalar (scalar Mitsuba variants)
            return NUMPY.lookup(table, step, x)
        Float = self._float_type(x)
        UInt = dr.uint32_array_t(Float)
        columns = self._columns(table, Float)
        t = dr.clip(x * (1.0 / step), 0.0, table.shape[0] - 1.0)
        i = dr.minimum(UInt(dr.floor(t)), table.shape[0] - 2)
        f = t - Float(i)
        return [dr.lerp(dr.gather(Float, c, i), dr.gather(Float, c, i + 1), f) for c in columns]

    def sincos(self, x: Any) -> tuple[Any, Any]:
        return self.dr.sincos(x)

    def atan2(self, y: Any, x: Any) -> Any:
        return self.dr.atan2(y, x)

    def while_loop(
        self, state: tuple[Any, ...], cond: Any, body: Any, keep: tuple[int, ...] | None = None
    ) -> tuple[Any, ...]:
        if not any(self.dr.is_array_v(v) for v in state):  # scalar Mitsuba variants: one
            while bool(cond(*state)):  # lane of Python floats, which this class's calls in
                state = tuple(body(*state))  # ``body`` take (numpy lanes they do not)
            return tuple(state)
        return tuple(self.dr.while_loop(state, cond, body))

    def lookup_rows(
        self, table: np.ndarray, step: float, x: Any, columns: int | None = None
    ) -> tuple[Any, list[Any]]:
        dr = self.dr
        if not dr.is_array_v(x):  # a Python scalar (scalar Mitsuba variants)
            return NUMPY.lookup_rows(table, step, x, columns)
        Float = self._float_type(x)
        UInt = dr.uint32_array_t(Float)
        rows = self._cached_rows((id(table), Float, "rows"), table, Float)
        t = dr.clip(x * (1.0 / step), 0.0, table.shape[0] - 1.0)
        i = dr.minimum(UInt(dr.floor(t)), table.shape[0] - 2)
        return t - Float(i), self.gather_rows(rows, i, columns or table.shape[1])

    def interval(self, knots: tuple[float, ...], x: Any) -> tuple[Any, Any]:
        """One packet gather per lane from :func:`interval_bins` (the bin of ``sqrt x``) and
        one comparison with the bin's next knot; the knots must lie in ``[0, 1]``."""
        dr = self.dr
        if not dr.is_array_v(x):  # a Python scalar (scalar Mitsuba variants)
            return NUMPY.interval(knots, x)
        Float = self._float_type(x)
        UInt = dr.uint32_array_t(Float)
        key = (knots, Float, "interval")
        if key not in self._tables:
            self._cached_rows(key, interval_bins(knots), Float)
        rows, table = self._tables[key][0], self._tables[key][1][0]
        bins = rows.shape[0]
        t = dr.sqrt(dr.clip(x, 0.0, 1.0))
        r = dr.minimum(UInt(t * float(bins)), bins - 1)
        i0, nxt, lo0, inv0, lo1, inv1 = self.gather_rows(table, r, 6)
        up = x >= nxt
        i = UInt(i0) + dr.select(up, UInt(1), UInt(0))
        lo, inv = dr.select(up, lo1, lo0), dr.select(up, inv1, inv0)
        return i, dr.clip((x - lo) * inv, 0.0, 1.0)

    def index(self, x: Any) -> Any:
        dr = self.dr
        if not dr.is_array_v(x):
            return NUMPY.index(x)
        if dr.is_integral_v(x):
            return x
        return dr.uint32_array_t(self._float_type(x))(x)

    def cells(self, values: np.ndarray, lanes: Any = None, Float: Any = None) -> Any:
        """Rows of ``values`` in aligned Dr.Jit memory (``Float``; numpy when it is not a
        Dr.Jit array type, e.g. the Python ``float`` of a scalar Mitsuba variant); lane ``l``
        reads individual ``lanes[l]``'s cells."""
        if Float is None or not self.dr.is_array_v(Float):
            return NumpyCells(values)
        values = np.asarray(values, dtype=np.float64)
        K, W = values.shape[-2:]
        table = self.row_table(values.reshape(-1, W), Float)
        return DrJitCells(self, table, None if lanes is None else lanes * K, W)

    def row_table(self, rows: np.ndarray, Float: Any) -> tuple[Any, int]:
        """``(flat, width)``: a numpy table ``(n, k)`` for :meth:`gather_rows`, its rows padded
        to ``width`` (a power of two), row by row in 64-byte aligned Dr.Jit memory (opaque)."""
        n, k = rows.shape
        width = 1 << max(1, (k - 1).bit_length())
        padded = np.zeros((n, width))
        padded[:, :k] = rows
        dtype = np.float64 if self.dr.type_v(Float) == self.dr.VarType.Float64 else np.float32
        flat = Float(aligned_buffer(padded, dtype))  # maps it (it keeps its buffer alive)
        self.dr.make_opaque(flat)
        return flat, width

    def gather_rows(self, table: tuple[Any, int], index: Any, columns: int) -> list[Any]:
        """The first ``columns`` entries of row ``index`` of a :meth:`row_table`, as arrays:
        one packet gather per lane (a vector load and a transpose), where one gather per entry
        costs 2-3x more."""
        dr, (flat, width) = self.dr, table
        Float = type(flat)
        ArrayX = getattr(sys.modules[Float.__module__], "ArrayXf" + Float.__name__[5:])
        rows = dr.gather(ArrayX, flat, index, shape=(width, dr.width(index)))
        return [rows[k] for k in range(columns)]

    def _columns(self, table: np.ndarray, Float: Any) -> list[Any]:
        """The columns of a (cached, read-only) table as Dr.Jit arrays of type ``Float``."""
        key = (id(table), Float)
        if key not in self._tables:
            cols = [Float(np.ascontiguousarray(table[:, k])) for k in range(table.shape[1])]
            self.dr.make_opaque(*cols)
            self._tables[key] = (table, cols)  # keeps ``table`` alive: its id stays unique
        return self._tables[key][1]

    def dense(self, inputs: list[Any], weight: np.ndarray, bias: np.ndarray) -> list[Any]:
        w = np.asarray(weight, dtype=np.float64)
        out = []
        for j in range(w.shape[1]):
            acc: Any = float(bias[j])
            for k, x in enumerate(inputs):
                acc = self.dr.fma(x, float(w[k, j]), acc)
            out.append(acc)
        return out


NUMPY = NumpyOps()


def aligned_buffer(values: np.ndarray, dtype: Any) -> np.ndarray:
    """A flat copy of ``values`` (row by row) of type ``dtype`` whose data is 64-byte aligned.

    Dr.Jit maps a numpy buffer where it lies (``Float(ndarray)``); the LLVM backend marks one
    that is not vector-aligned and splits every packet gather from it into one gather per
    entry (2-3x slower; at random, as numpy's allocator places the buffer)."""
    dtype = np.dtype(dtype)
    buf = np.empty(values.size + 64 // dtype.itemsize, dtype=dtype)  # room to align
    start = (-buf.ctypes.data % 64) // dtype.itemsize
    out = buf[start : start + values.size]
    out[:] = np.ravel(values)
    return out


def interval_bins(knots: tuple[float, ...]) -> np.ndarray:
    """The lookup of :meth:`DrJitOps.interval` for increasing ``knots`` in ``[0, 1]``: bins of
    equal width in ``t = sqrt x``, so narrow that each holds at most one knot; row ``r``: the
    interval ``i`` of the bin's start, the next knot (``inf`` after the last interval) and
    ``(knots[i], 1 / width)`` of intervals ``i`` and ``i + 1``."""
    c = np.asarray(knots, dtype=np.float64)
    if c[0] < 0.0 or c[-1] > 1.0 or np.any(np.diff(c) <= 0.0):
        raise ValueError(f"interval knots must increase within [0, 1], got {knots}")
    bins = 1 << int(np.ceil(np.log2(1.01 / np.diff(np.sqrt(c)).min())))
    start = (np.arange(bins) / bins) ** 2
    i = np.clip(np.searchsorted(c, start, side="right") - 1, 0, c.size - 2)
    inv = np.r_[1.0 / np.diff(c), 0.0]
    nxt = np.where(i + 1 < c.size - 1, c[np.minimum(i + 1, c.size - 1)], np.inf)
    j = np.minimum(i + 1, c.size - 2)
    return np.stack([i, nxt, c[i], inv[i], c[j], inv[j]], axis=1)


def _point_drjit_at_llvm19() -> None:
    """Prefer LLVM 19 when several are installed (LLVM 15/16 crash with drjit 1.5.0)."""
    if "DRJIT_LIBLLVM_PATH" in os.environ:
        return
    for pattern in (
        "/usr/lib/x86_64-linux-gnu/libLLVM-19.so*",
        "/usr/lib/llvm-19/lib/libLLVM*.so*",
        "/usr/lib/aarch64-linux-gnu/libLLVM-19.so*",
    ):
        hits = sorted(glob.glob(pattern))
        if hits:
            os.environ["DRJIT_LIBLLVM_PATH"] = hits[0]
            return


@functools.cache
def has_llvm() -> bool:
    """True when Dr.Jit's LLVM backend works on this machine (checked once, cached)."""
    if os.environ.get("GONIO_NO_LLVM"):
        warn_once("no-llvm", "Dr.Jit LLVM backend disabled (GONIO_NO_LLVM); using numpy float64")
        return False
    _point_drjit_at_llvm19()
    try:
        import drjit as dr
        from drjit.llvm import Float

        if not dr.has_backend(dr.JitBackend.LLVM):
            raise RuntimeError("Dr.Jit has no LLVM backend")
        x = dr.arange(Float, 4)
        ok = float(dr.sum(x * x)[0] if hasattr(dr.sum(x * x), "__getitem__") else dr.sum(x * x))
        return abs(ok - 14.0) < 1e-6
    except Exception as exc:  # libLLVM missing or broken
        warn_once(
            "no-llvm",
            f"Dr.Jit LLVM backend unavailable ({exc}); using the numpy float64 path "
            "(install Debian's libllvm19 for the fast path)",
        )
        return False


@functools.cache
def drjit_ops() -> DrJitOps:
    """The Dr.Jit ops (import deferred so numpy-only use never loads Dr.Jit)."""
    _point_drjit_at_llvm19()
    return DrJitOps()
