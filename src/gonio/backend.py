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
import os
import sys
from typing import Any

import numpy as np

__all__ = [
    "NUMPY",
    "DrJitOps",
    "NumpyOps",
    "Ops",
    "aligned_buffer",
    "drjit_ops",
    "has_llvm",
    "warn_once",
]

log = logging.getLogger("gonio")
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

    def maximum(self, x: Any, y: Any) -> Any:
        return self.dr.maximum(x, y)

    def minimum(self, x: Any, y: Any) -> Any:
        return self.dr.minimum(x, y)

    def abs(self, x: Any) -> Any:
        return self.dr.abs(x)

    def where(self, cond: Any, x: Any, y: Any) -> Any:
        return self.dr.select(cond, x, y)

    def lookup(self, table: np.ndarray, step: float, x: Any) -> list[Any]:
        dr = self.dr
        if not dr.is_array_v(x):  # a Python scalar (scalar Mitsuba variants)
            return NUMPY.lookup(table, step, x)
        Float = dr.leaf_t(x) if hasattr(dr, "leaf_t") else type(x)
        UInt = dr.uint32_array_t(Float)
        columns = self._columns(table, Float)
        t = dr.clip(x * (1.0 / step), 0.0, table.shape[0] - 1.0)
        i = dr.minimum(UInt(dr.floor(t)), table.shape[0] - 2)
        f = t - Float(i)
        return [dr.lerp(dr.gather(Float, c, i), dr.gather(Float, c, i + 1), f) for c in columns]

    def sincos(self, x: Any) -> tuple[Any, Any]:
        return self.dr.sincos(x)

    def while_loop(
        self, state: tuple[Any, ...], cond: Any, body: Any, keep: tuple[int, ...] | None = None
    ) -> tuple[Any, ...]:
        if not any(self.dr.is_array_v(v) for v in state):  # scalar Mitsuba variants
            return NUMPY.while_loop(state, cond, body, keep)
        return tuple(self.dr.while_loop(state, cond, body))

    def lookup_rows(
        self, table: np.ndarray, step: float, x: Any, columns: int | None = None
    ) -> tuple[Any, list[Any]]:
        dr = self.dr
        if not dr.is_array_v(x):  # a Python scalar (scalar Mitsuba variants)
            return NUMPY.lookup_rows(table, step, x, columns)
        Float = dr.leaf_t(x) if hasattr(dr, "leaf_t") else type(x)
        UInt = dr.uint32_array_t(Float)
        key = (id(table), Float, "rows")
        if key not in self._tables:  # the table in aligned memory, kept alive with it
            self._tables[key] = (table, [self.row_table(table, Float)])
        rows = self._tables[key][1][0]
        t = dr.clip(x * (1.0 / step), 0.0, table.shape[0] - 1.0)
        i = dr.minimum(UInt(dr.floor(t)), table.shape[0] - 2)
        return t - Float(i), self.gather_rows(rows, i, columns or table.shape[1])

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
