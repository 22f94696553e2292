"""Cost engines: a whole population scored in one call, ``(P, n)`` model vectors -> ``(P,)``.

* :class:`NumpyCost` -- the float64 reference: ``Model.population_at`` (its geometry made once) then
  :meth:`gonio.metrics.Target.cost` (chunked over the population to bound memory).
* :class:`DrJitCost` -- the fast path, Dr.Jit LLVM (float32 by default, ``float64`` for
  polishing), every formula run through :func:`gonio.backend.drjit_ops`:

  - **costs and sums** (:meth:`DrJitCost.sums`, :meth:`DrJitCost.lobe_sums`): one kernel whose
    lanes are (individual, chunk of samples); each lane loads its individual's parameters once
    and loops over its samples, evaluating ``Model.fr`` **fused** with the metric's transform
    and weight and accumulating in float64. Only ``P x 3`` sums come back to numpy;
  - **per-sample values** (:meth:`DrJitCost.population_fr`, :meth:`DrJitCost.residuals`):
    ``P x N`` lanes, lane ``i`` is individual ``p = i // N`` at sample ``s = i % N``.

Geometry once per sample: the :class:`~gonio.models.Geometry` of the table (half vectors, cosines,
the V-groove attenuation) depends on the directions only, so it is computed once on the ``N``
samples and gathered into the lanes; the lanes compute only the parameter-dependent terms, as
the numpy path does by broadcasting ``(1, N)`` geometry against ``(P, 1)`` parameters. An
individual's parameters and a sample's scalar geometry are each one row of an aligned table,
read by one packet gather per lane (:meth:`gonio.backend.DrJitOps.gather_rows`). A model's own
parameter-free per-sample terms (:meth:`gonio.models.base.Model.sample_terms`, e.g. a colour
table's knot intervals) are computed once per sample the same way (``Geometry.model_terms``).
The sample's row holds only the scalar fields the model reads (:func:`fields_read`, probed
from its formula) and, when they fit in one vector of 8, its sample terms: a lane's gathers
cost about in proportion to the entries they read, and the colour tables read 5 of the 8
fields (``benchmarks/bench_models.py`` times the row of all 8 too, the two in turns).

Lane packing: a SIMD packet runs a loop as long as its slowest lane, so a model whose work
per lane varies (``thin_film``'s Airy series) gives a sort key per sample
(:meth:`~gonio.models.base.Model.sample_order_key`: the engine holds its samples in
:func:`block_order`, and scatters per-sample results back to the caller's order) and per
individual (:meth:`~gonio.models.base.Model.population_order_key`: the fused sums sort each
population, on tables of at least ``_RANK_MIN_SAMPLES`` samples). No value changes; the fused
sums of such a model are accumulated in the engine's sample order.

Packets: the engine's kernels are compiled for :func:`gonio.packets.engine_packet_width` lanes
(16 where Dr.Jit picks 8, i.e. AVX2: two vectors per instruction, 1.03-1.8x faster here but
for thin_film, ``benchmarks/bench_models.py``); the width is set around each evaluation
(:func:`gonio.packets.engine_packets`) and restored, so Mitsuba renders keep Dr.Jit's own.

Kernel reuse: a kernel depends only on the model, the metric, ``N`` and ``P`` (literals);
parameter values and samples are memory arrays, so one compiled kernel serves every generation
(tests check that no kernel is recompiled). Each lane sums its samples in a fixed order and the
chunks are added in a fixed order (no atomics): costs are deterministic, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backend import NUMPY, drjit_ops, has_llvm, warn_once
from ..directions import unit_directions
from ..errors import GonioError
from ..metrics import Target
from ..models import Geometry, Model
from ..models.base import channel_lobes
from ..packets import engine_packets

__all__ = ["DrJitCost", "NumpyCost", "block_order", "fields_read", "make_cost"]

Array = NDArray[np.float64]
_CHUNK_LANES = 4_000_000  # numpy path: population rows x samples per chunk
_LOOP_LANES = 2048  # Dr.Jit sums: lanes (individual x sample chunk) per kernel, at least
_MIN_CHUNK = 32  # ... and samples per chunk, at least
_VECTORS = ("wi", "wo", "h")
#: the scalar fields of a Geometry: gathered into the lanes as one row of 8 (``upper`` is
#: ``cos_i > 0 and cos_o > 0``, as in ``Geometry.from_components``)
_SCALARS = tuple(
    f.name for f in fields(Geometry) if f.name not in (*_VECTORS, "upper", "model_terms")
)
#: most entries of one lane row (the scalar fields a model reads and its sample terms): one
#: packet gather of 8 float32 (one AVX2 vector); a row of 16 costs more than two of 8 and 4
_LANE_ROW = 8
SampleTerms = Callable[[Geometry, dict[str, Any], Any], list[Any]]
_ORDER_BLOCK = 1024  #: samples are sorted by the model's key within blocks of this many
_REFERENCE_SAMPLES = 8  #: samples on which an individual's key is computed
#: fewest samples for which sorting a population pays for its key (numpy, ~3 ms for P = 100:
#: break-even near 8,000 thin_film samples, 10 % faster at 20,000; scratch timings, 2026-12-23)
_RANK_MIN_SAMPLES = 10_000


def block_order(key: ArrayLike, block: int = _ORDER_BLOCK) -> NDArray[np.intp]:
    """A permutation of the samples: each consecutive block of ``block`` sorted by ``key``
    (stable). Lanes of similar key share a SIMD packet; a block's results stay within a
    few kilobytes, so putting them back in the caller's order stays in cache."""
    key = np.asarray(key, dtype=np.float64).reshape(-1)
    return np.concatenate(
        [k + np.argsort(key[k : k + block], kind="stable") for k in range(0, key.size, block)]
    )


_FIELDS_READ: dict[type, tuple[str, ...]] = {}


def fields_read(model: Model) -> tuple[str, ...]:
    """The scalar :class:`Geometry` fields (of :data:`_SCALARS`) that ``model.fr`` reads when
    its sample terms are given (``Geometry.model_terms``), found from the formula itself: on
    64 random direction pairs at mid-bound parameters (numpy), a field is read when setting
    it to NaN, or to other finite values, changes any output. ``cos_i`` and ``cos_o`` are
    always kept (the horizon mask, the metric). The fast path gathers only these into the
    lanes and leaves the others ``None``, so a field read anyway fails loudly at trace time.
    Cached per model class."""
    key = type(model)
    if key not in _FIELDS_READ:
        _FIELDS_READ[key] = _probe_fields(model)
    return _FIELDS_READ[key]


def _probe_fields(model: Model) -> tuple[str, ...]:
    """:func:`fields_read`, uncached (every field when the probe's outputs are all NaN)."""
    from dataclasses import replace

    rng = np.random.default_rng(0)
    v = rng.normal(size=(2, 64, 3))
    v[..., 2] = np.abs(v[..., 2]) + 0.05
    g = Geometry.from_vectors(*(v / np.linalg.norm(v, axis=-1, keepdims=True)))
    g = replace(g, model_terms=model.sample_terms(NUMPY, g))
    q = model.population_params(model.pack(model.default_params())[None])
    with np.errstate(all="ignore"):
        base = np.stack(np.broadcast_arrays(*model.fr(NUMPY, g, q)))
        if not np.isfinite(base).any():
            return _SCALARS
        read = []
        for f in _SCALARS:
            x = np.asarray(getattr(g, f))
            probes = (np.full_like(x, np.nan), 0.5 * x + 0.25 * rng.random(x.shape))
            for value in probes:
                out = np.stack(np.broadcast_arrays(*model.fr(NUMPY, replace(g, **{f: value}), q)))
                if not np.array_equal(out, base, equal_nan=True):
                    read.append(f)
                    break
    return tuple(f for f in _SCALARS if f in read or f in ("cos_i", "cos_o"))


class NumpyCost:
    """float64 numpy cost of a population (the reference and the fallback)."""

    engine = "numpy"

    def __init__(self, model: Model, target: Target, wi: ArrayLike, wo: ArrayLike) -> None:
        self.model = model
        self.target = target
        self.wi, self.wo = unit_directions(wi, wo)
        self._g = Geometry.from_vectors(self.wi[None], self.wo[None])  # once, not per call

    def _fr(self, X: Array) -> Array:
        return self.model.population_at(X, self._g)

    def __call__(self, X: ArrayLike) -> Array:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        step = max(1, _CHUNK_LANES // max(1, self.wi.shape[0]))
        out = [
            np.atleast_1d(self.target.cost(self._fr(X[k : k + step])))
            for k in range(0, X.shape[0], step)
        ]
        return np.concatenate(out)

    def sums(self, X: ArrayLike) -> Array:
        """Weighted residual means per individual and channel, ``(P, 3)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        return np.atleast_2d(self.target.sums(self._fr(X)))

    def residuals(self, X: ArrayLike) -> Array:
        """Weighted transformed differences ``sqrt(w_n) (t(fe) - t(fm))``, ``(P, N, 3)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        fe = self._fr(X)
        metric = self.target.metric
        diff = metric.transform(NUMPY, fe, self.target.cos_i[:, None]) - self.target.measured_t
        return diff * np.sqrt(self.target.weight)[:, None]

    def lobe_sums(self, X: ArrayLike, omega: Array) -> Array:
        """Per individual and channel ``(sum w L, sum w L^2, sum w L fm)``: ``(P, 3, 3)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        q = self.model.population_params(X)
        g = self._g
        lobes = channel_lobes(self.model.lobe(NUMPY, g, q))
        fm = self.target.measured
        out = np.empty((X.shape[0], 3, 3))
        for c in range(3):  # each channel's linear problem uses its own lobe
            lobe = np.broadcast_to(np.where(g.upper, lobes[c], 0.0), (X.shape[0], len(fm)))
            w = omega[:, c]
            out[:, c] = np.stack([lobe @ w, (lobe * lobe) @ w, lobe @ (w * fm[:, c])], axis=-1)
        return out  # (P, 3 channels, 3 sums)

    def per_channel(self, x: ArrayLike) -> Array:
        return self.target.per_channel(self._fr(np.atleast_2d(np.asarray(x, dtype=np.float64)))[0])


class DrJitCost:
    """Fused Dr.Jit LLVM cost: model + metric + per-individual reduction in one kernel."""

    def __init__(
        self,
        model: Model,
        target: Target,
        wi: ArrayLike,
        wo: ArrayLike,
        dtype: str = "float32",
        order_lanes: bool = True,
        all_fields: bool = False,
    ) -> None:
        if not has_llvm():
            raise GonioError("the Dr.Jit LLVM backend is not available on this machine")
        import drjit as dr
        import drjit.llvm as llvm

        self.dr = dr
        self.ops = drjit_ops()
        self.Float = llvm.Float if dtype == "float32" else llvm.Float64
        self.Float64 = llvm.Float64
        self.UInt = llvm.UInt32
        self.engine = f"drjit-{dtype}"
        self.model = model
        self.target = target
        self.n = len(target)
        wi = np.asarray(wi, dtype=np.float64)
        wo = np.asarray(wo, dtype=np.float64)
        self._order = self._population_ref = None
        if order_lanes:
            self._order_lanes(wi, wo)
        wi, wo = self._engine_order(wi), self._engine_order(wo)
        F = self.Float
        wi_d = [F(np.ascontiguousarray(wi[:, k])) for k in range(3)]
        wo_d = [F(np.ascontiguousarray(wo[:, k])) for k in range(3)]
        mt, w = self._engine_order(target.measured_t), self._engine_order(target.weight)
        self._mt = [F(np.ascontiguousarray(mt[:, c])) for c in range(3)]
        self._w = F(np.ascontiguousarray(w))
        self._root_w = F(np.ascontiguousarray(np.sqrt(w)))
        self._samples = Geometry.from_components(self.ops, wi_d, wo_d)
        dr.eval(*self._mt, self._w, self._root_w, *_leaves(self._samples))
        self._lane_tables(model, all_fields)
        self._index: dict[int, tuple[Any, Any, Any]] = {}

    def _lane_tables(self, model: Model, all_fields: bool) -> None:
        """The per-sample rows the lanes gather: the scalar fields ``model`` reads
        (:func:`fields_read`) and its own sample terms (computed once here), in one row of at
        most :data:`_LANE_ROW` entries, else in two. ``all_fields``: every scalar field in
        one row and the terms in another (the layout before, for the benchmark)."""
        g, F = self._samples, self.Float
        self._fields = _SCALARS if all_fields else fields_read(model)
        cols = [getattr(g, f).numpy() for f in self._fields]
        terms = model.sample_terms(self.ops, g)  # the model's own per-sample terms, once
        tcols = [np.broadcast_to(np.asarray(t.numpy()), (self.n,)) for t in terms or ()]
        self._n_terms = None if terms is None else len(tcols)
        self._terms = None
        if len(cols) + len(tcols) <= _LANE_ROW and not all_fields:
            cols += tcols
        elif tcols:
            self._terms = self.ops.row_table(np.stack(tcols, axis=1).astype(np.float64), F)
        self._lane_row = self.ops.row_table(np.stack(cols, axis=1).astype(np.float64), F)
        self._row_len = len(cols)

    def _order_lanes(self, wi: Array, wo: Array) -> None:
        """The model's packing of lanes (:meth:`Model.sample_order_key`,
        :meth:`Model.population_order_key`): the engine holds its samples in
        :func:`block_order` of the sample key and sorts each population by the individuals'
        key on :data:`_REFERENCE_SAMPLES` samples spread over the sample key's range."""
        if type(self.model).sample_order_key is Model.sample_order_key:
            return  # no key: no numpy geometry of the table to build
        key = self.model.sample_order_key(Geometry.from_vectors(wi, wo))
        if key is None:
            return
        self._order = block_order(key)
        ranked = np.argsort(key, kind="stable")
        pick = ranked[np.linspace(0, key.size - 1, min(_REFERENCE_SAMPLES, key.size)).astype(int)]
        self._population_ref = Geometry.from_vectors(wi[pick], wo[pick])

    def _engine_order(self, a: NDArray[Any]) -> NDArray[Any]:
        """Per-sample rows of the caller's order in the engine's order."""
        return a if self._order is None else a[self._order]

    def _lanes(self, P: int) -> tuple[Any, Any, Any]:
        """Individual and (engine) sample index of every lane, and the lane's place in the
        caller's ``P x N`` order (``None`` when the orders agree); cached per ``P``."""
        if P not in self._index:
            dr = self.dr
            i = dr.arange(self.UInt, P * self.n)
            p = i // self.n
            s = i - p * self.n
            dst = None
            if self._order is not None:
                dst = p * self.n + dr.gather(self.UInt, self.UInt(self._order), s)
            dr.eval(p, s, *([] if dst is None else [dst]))
            self._index[P] = (p, s, dst)
        return self._index[P]

    def _caller_order(self, values: Sequence[Any], dst: Any) -> list[Any]:
        """Per-lane values scattered to the caller's ``P x N`` order (fused into the kernel)."""
        if dst is None:
            return list(values)
        out = [self.dr.empty(self.Float, self.dr.width(dst)) for _ in values]
        for o, v in zip(out, values, strict=True):
            self.dr.scatter(o, v, dst)
        return out

    def _geometry(self, s: Any) -> Geometry:
        """The samples' geometry gathered into the lanes: the scalar fields the model reads
        (the others ``None``) and its sample terms by one packet gather of a row
        (:meth:`_lane_tables`), ``upper`` from them, the vectors by one gather each (unused
        ones cost nothing)."""
        dr, g = self.dr, self._samples
        row = self.ops.gather_rows(self._lane_row, s, self._row_len)
        scalars: dict[str, Any] = dict.fromkeys(_SCALARS)
        scalars.update(zip(self._fields, row, strict=False))
        vectors = {f: tuple(dr.gather(type(c), c, s) for c in getattr(g, f)) for f in _VECTORS}
        upper = (scalars["cos_i"] > 0.0) & (scalars["cos_o"] > 0.0)
        terms = None
        if self._n_terms is not None:
            terms = tuple(
                row[len(self._fields) :]
                if self._terms is None
                else self.ops.gather_rows(self._terms, s, self._n_terms)
            )
        return Geometry(**vectors, **scalars, upper=upper, model_terms=terms)

    def _columns(self, X: Array, p: Any) -> dict[str, Any]:
        """The population's parameters gathered into the lanes, grouped by name."""
        return self.model.lane_params(self.ops, X, p, self.Float)

    def population_fr(self, X: ArrayLike) -> tuple[Any, Any, Any]:
        """fr of a population on ``P x N`` lanes, per channel (evaluated Dr.Jit arrays)."""
        X = self._check(X)
        p, s, dst = self._lanes(X.shape[0])
        fr = self.model.fr(self.ops, self._geometry(s), self._columns(X, p))
        fr = self._caller_order(fr, dst)
        with engine_packets():
            self.dr.eval(*fr)
        return tuple(fr)

    def _check(self, X: ArrayLike) -> Array:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[0] * self.n >= 2**32:
            raise GonioError(f"population x samples = {X.shape[0] * self.n} lanes is too large")
        return X

    def residuals(self, X: ArrayLike) -> Array:
        """Weighted transformed differences ``sqrt(w_n) (t(fe) - t(fm))``, ``(P, N, 3)``."""
        dr, F = self.dr, self.Float
        X = self._check(X)
        P = X.shape[0]
        p, s, dst = self._lanes(P)
        g = self._geometry(s)
        fr = self.model.fr(self.ops, g, self._columns(X, p))
        root_w = dr.gather(F, self._root_w, s)
        diffs = self._caller_order([d * root_w for d in self._differences(fr, g.cos_i, s)], dst)
        with engine_packets():
            dr.eval(*diffs)
        out = np.empty((P, self.n, 3))
        for c, d in enumerate(diffs):
            out[:, :, c] = d.numpy().reshape(P, self.n)
        return out

    def _differences(self, fr: Sequence[Any], cos_i: Any, s: Any) -> list[Any]:
        """``t(fe) - t(fm)`` per channel at sample index ``s``."""
        dr, F = self.dr, self.Float
        metric = self.target.metric
        return [
            metric.transform(self.ops, fr[c], cos_i) - dr.gather(F, self._mt[c], s)
            for c in range(3)
        ]

    def _sample_sums(self, X: Array, n_terms: int, terms: SampleTerms) -> Array:
        """``sum_n terms(g_n, q, n)`` per individual, ``(P, n_terms)`` float64, in one kernel.

        Lane ``(k, p)`` (``p`` fastest) holds individual ``p``'s parameters and loops over the
        ``k``-th chunk of the samples in order, accumulating in float64; the chunks' partial sums
        are then added in numpy in order. No per-sample arrays are written and no atomics are
        used, so the sums are deterministic.
        """
        dr = self.dr
        P = X.shape[0]
        rank = self._population_rank(X)
        X = X if rank is None else X[rank]
        K = min(max(1, -(-_LOOP_LANES // P)), max(1, self.n // _MIN_CHUNK))
        C = -(-self.n // K)
        lane = dr.arange(self.UInt, P * K)
        k = lane // P
        q = self._columns(X, lane - k * P)
        first = k * C
        end = dr.minimum(first + C, self.n)

        def body(j: Any, *acc: Any) -> tuple[Any, ...]:
            values = terms(self._geometry(j), q, j)
            return (j + 1, *[a + self.Float64(v) for a, v in zip(acc, values, strict=True)])

        zero = [dr.zeros(self.Float64, P * K) for _ in range(n_terms)]
        with engine_packets():  # the loop is traced and compiled here
            out = dr.while_loop((first, *zero), lambda j, *acc: j < end, body)[1:]
            dr.eval(*out)
        parts = np.stack([np.asarray(o.numpy(), dtype=np.float64) for o in out], axis=-1)
        sums = parts.reshape(K, P, n_terms).sum(axis=0)
        if rank is not None:
            sums[rank] = sums.copy()  # back to the caller's order of the individuals
        return sums

    def _population_rank(self, X: Array) -> NDArray[np.intp] | None:
        """The individuals sorted by the model's key (:meth:`Model.population_order_key`): a
        lane's sums do not depend on where its individual sits, so the sums are unchanged."""
        if self._population_ref is None or X.shape[0] < 2 or self.n < _RANK_MIN_SAMPLES:
            return None
        key = self.model.population_order_key(X, self._population_ref)
        return None if key is None else np.argsort(key, kind="stable")

    def sums(self, X: ArrayLike) -> Array:
        """Weighted residual means per individual and channel, ``(P, 3)``."""
        dr, F, ops = self.dr, self.Float, self.ops
        metric = self.target.metric

        def terms(g: Geometry, q: dict[str, Any], j: Any) -> list[Any]:
            w = dr.gather(F, self._w, j)
            diffs = self._differences(self.model.fr(ops, g, q), g.cos_i, j)
            return [metric.residual(ops, d) * w for d in diffs]

        return self._sample_sums(self._check(X), 3, terms)

    def __call__(self, X: ArrayLike) -> Array:
        metric = self.target.metric
        with np.errstate(invalid="ignore"):
            return metric.total(metric.finish(self.sums(X), self.target.scale))

    def lobe_sums(self, X: ArrayLike, omega: Array) -> Array:
        """Per individual and channel ``(sum w L, sum w L^2, sum w L fm)``: ``(P, 3, 3)``.

        One kernel (:meth:`_sample_sums`); the weights and the products are float64.
        """
        dr, ops, F64 = self.dr, self.ops, self.Float64
        if getattr(self, "_omega_key", None) is not omega:
            fm = self.target.measured
            om, fm = self._engine_order(omega), self._engine_order(fm)
            self._omega = [F64(np.ascontiguousarray(om[:, c])) for c in range(3)]
            self._omega_fm = [F64(np.ascontiguousarray(om[:, c] * fm[:, c])) for c in range(3)]
            dr.eval(*self._omega, *self._omega_fm)
            self._omega_key = omega

        def terms(g: Geometry, q: dict[str, Any], j: Any) -> list[Any]:
            lobes = channel_lobes(self.model.lobe(ops, g, q))
            masked: dict[int, Any] = {}  # a lobe shared by the channels is converted once
            for lb in lobes:
                masked.setdefault(id(lb), F64(ops.where(g.upper, lb, 0.0)))
            out = []
            for c in range(3):
                lobe = masked[id(lobes[c])]
                w_lobe = dr.gather(F64, self._omega[c], j) * lobe
                out += [w_lobe, w_lobe * lobe, dr.gather(F64, self._omega_fm[c], j) * lobe]
            return out

        X = self._check(X)
        return self._sample_sums(X, 9, terms).reshape(X.shape[0], 3, 3)


def _leaves(g: Geometry) -> list[Any]:
    """Every array of a geometry (tuples flattened)."""
    out: list[Any] = []
    for f in fields(g):
        v = getattr(g, f.name)
        out.extend(v if isinstance(v, tuple) else [] if v is None else [v])
    return out


def make_cost(
    model: Model,
    target: Target,
    wi: ArrayLike,
    wo: ArrayLike,
    engine: str = "auto",
    dtype: str = "float32",
) -> NumpyCost | DrJitCost:
    """The cost engine: ``auto`` (Dr.Jit when LLVM works, else numpy), ``drjit`` or ``numpy``."""
    engine = engine.lower()
    if engine not in ("auto", "numpy", "drjit"):
        raise GonioError(f"unknown engine {engine!r}; choose auto, numpy or drjit")
    if engine == "numpy":
        return NumpyCost(model, target, wi, wo)
    if not has_llvm():
        if engine == "drjit":
            raise GonioError("engine 'drjit' requested but the Dr.Jit LLVM backend is unavailable")
        warn_once("fit-numpy", "fitting on the numpy float64 path (no Dr.Jit LLVM backend)")
        return NumpyCost(model, target, wi, wo)
    return DrJitCost(model, target, wi, wo, dtype=dtype)
