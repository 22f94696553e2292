"""The model interface: named parameters with units and bounds, and one formula per model.

A model writes its BRDF **once**, as :meth:`Model.rgb` against an :class:`~gonio.backend.Ops`
namespace and a :class:`Geometry`. The fitter (numpy or Dr.Jit over population x samples), the
evaluator and the Mitsuba 3 plugins all call that same method; nothing else holds a formula.

Parameter layout
----------------
A model's free parameters form a flat vector ``x`` in the order of :attr:`Model.flat_names`:
a per-channel parameter ``kd`` contributes ``kd_r, kd_g, kd_b``; a shared one contributes its
own name. A parameter *set* is a mapping ``name -> float`` (shared) or ``name -> [r, g, b]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backend import NUMPY, Ops
from ..directions import unit_directions
from ..errors import ModelError
from .terms import attenuation_over_cosines

__all__ = ["CHANNELS", "Geometry", "Model", "Parameter", "channel_lobes"]

CHANNELS = ("r", "g", "b")
EPS = 1e-7
PHYSICAL_SPAN = 1e6  # physical upper limit = this x the largest magnitude of the search range


@dataclass(frozen=True)
class Parameter:
    """One named model parameter.

    ``lower``/``upper`` are the default search bounds; ``log_scale`` says the optimisers search
    ``log10`` of the value (parameters that span decades). :meth:`physical_limits` are the
    values a material may hold at all (checked by :meth:`Model.validate`).
    """

    name: str
    unit: str
    per_channel: bool
    lower: float
    upper: float
    log_scale: bool = False
    description: str = ""
    signed: bool = False  # may be negative whatever the search range (Lafortune's C)
    minimum: float | None = None  # physical lower limit, when it is not 0 (a film's index >= 1)
    maximum: float | None = None  # upper limit the formula holds (a thickness spread's table)

    def __post_init__(self) -> None:
        if not self.lower <= self.upper:
            raise ModelError(
                f"parameter {self.name}: lower bound {self.lower} > upper {self.upper}"
            )
        if self.log_scale and self.lower <= 0:
            raise ModelError(f"parameter {self.name}: log-scale bounds must be > 0")

    def physical_limits(self) -> tuple[float, float, bool]:
        """``(lo, hi, lo_open)``: the range of physically meaningful values.

        A parameter whose search range starts at >= 0 cannot be negative (albedos, scales)
        unless it is ``signed``; a log-scale one (widths, exponents, refractive indices) must
        be at least its search range's lower end / :data:`PHYSICAL_SPAN` (> 0: a roughness
        of 1e-300 squares to 0 and gives NaN). The upper limit, :data:`PHYSICAL_SPAN` times
        the search range's largest magnitude, only refuses absurd values such as
        ``A = 1e300`` that overflow the formula; ``maximum``, when stated, replaces it.
        ``minimum`` replaces the lower limit. ``lo_open``: ``lo`` itself is refused.
        """
        top = PHYSICAL_SPAN * max(abs(self.lower), abs(self.upper), 1.0)
        if self.maximum is not None:
            top = self.maximum
        if self.minimum is not None:  # a stated limit, also for a log-scale parameter
            return self.minimum, top, False
        if self.log_scale:
            return self.lower / PHYSICAL_SPAN, top, False
        lo = 0.0 if self.lower >= 0 and not self.signed else -top
        return lo, top, False

    def check_physical(self, values: Any, model: str) -> None:
        """Raise :class:`ModelError` when any of ``values`` is outside :meth:`physical_limits`."""
        lo, hi, lo_open = self.physical_limits()
        for v in np.atleast_1d(np.asarray(values, dtype=np.float64)):
            if v > hi or v < lo or (lo_open and v <= lo):
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
                raise ModelError(
                    f"model {model!r}: parameter {self.name!r} = {v:g} is outside its "
                    f"physical range {rng}"
                )


@dataclass(frozen=True)
class Geometry:
    """Direction terms of one or many (wi, wo) pairs, as arrays of any backend.

    ``1 - n.h`` is computed as ``(hx^2 + hy^2) / (1 + n.h)``: sharp lobes (ABC ``B`` up to 8e6)
    need it resolved near 1e-7, where float32 ``1 - hz`` has lost every digit.

    ``wi`` points to the light (the paper's l), ``wo`` to the viewer (v), local frame z = n.

    Every field depends on the directions only, never on model parameters, so the fast fitting
    path computes a table's geometry once per sample and gathers it into the population lanes
    (:class:`gonio.fit.engine.DrJitCost`). Parameter-free terms of the models (the V-groove
    attenuation) therefore live here.
    """

    wi: tuple[Any, Any, Any]
    wo: tuple[Any, Any, Any]
    cos_i: Any  # n.l
    cos_o: Any  # n.v
    h: tuple[Any, Any, Any]  # unit half vector
    cos_h: Any  # n.h
    sin2_h: Any  # 1 - (n.h)^2 = hx^2 + hy^2, without cancellation
    one_minus_cos_h: Any  # 1 - n.h = sin2_h / (1 + n.h), stable in float32 near the peak
    cos_d: Any  # v.h = l.h
    sin2_d: Any  # 1 - (v.h)^2 = |v x h|^2, without cancellation near theta_d = 0
    attenuation: Any  # G / ((n.l)(n.v)) of Eq. 5: parameter-free, shared by the micro-facet models
    upper: Any  # both directions above the horizon
    #: a model's own parameter-free per-sample terms (:meth:`Model.sample_terms`) when the
    #: fast path has precomputed them; ``None``: the model computes them from the fields
    model_terms: tuple[Any, ...] | None = None

    @classmethod
    def from_components(cls, ops: Ops, wi: Sequence[Any], wo: Sequence[Any]) -> Geometry:
        """Geometry from the x, y, z components of ``wi`` and ``wo``."""
        ix, iy, iz = wi
        ox, oy, oz = wo
        hx, hy, hz = ix + ox, iy + oy, iz + oz
        inv = ops.rsqrt(ops.maximum(hx * hx + hy * hy + hz * hz, 1e-30))
        hx, hy, hz = hx * inv, hy * inv, hz * inv
        sin2_h = ops.minimum(hx * hx + hy * hy, 1.0)
        cos_h = ops.clip(hz, 0.0, 1.0)
        cos_d = ops.clip(ox * hx + oy * hy + oz * hz, 0.0, 1.0)
        cx, cy, cz = oy * hz - oz * hy, oz * hx - ox * hz, ox * hy - oy * hx
        return cls(
            wi=(ix, iy, iz),
            wo=(ox, oy, oz),
            cos_i=iz,
            cos_o=oz,
            h=(hx, hy, hz),
            cos_h=cos_h,
            sin2_h=sin2_h,
            one_minus_cos_h=sin2_h / (1.0 + cos_h),
            cos_d=cos_d,
            sin2_d=ops.minimum(cx * cx + cy * cy + cz * cz, 1.0),
            attenuation=attenuation_over_cosines(ops, cos_h, oz, iz, cos_d),
            upper=(iz > 0.0) & (oz > 0.0),
        )

    @classmethod
    def from_vectors(cls, wi: ArrayLike, wo: ArrayLike) -> Geometry:
        """numpy geometry from ``(..., 3)`` arrays."""
        wi = np.asarray(wi, dtype=np.float64)
        wo = np.asarray(wo, dtype=np.float64)
        return cls.from_components(
            NUMPY, (wi[..., 0], wi[..., 1], wi[..., 2]), (wo[..., 0], wo[..., 1], wo[..., 2])
        )


def channel_lobes(lobe: Any) -> tuple[Any, Any, Any]:
    """A separable model's lobe as one array per channel (a shared lobe repeated)."""
    if isinstance(lobe, tuple):
        return lobe  # type: ignore[return-value]
    return (lobe, lobe, lobe)


class Model:
    """Base class of the analytic BRDF models (subclasses: one per file).

    Subclasses set :attr:`name`, :attr:`title`, :attr:`equation`, :attr:`parameters`,
    :attr:`convention` and implement :meth:`rgb`.
    """

    name: ClassVar[str] = "model"
    title: ClassVar[str] = ""
    equation: ClassVar[str] = ""
    convention: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    fittable: ClassVar[bool] = True
    #: Separable models: ``fr_c = q[diffuse][c] / pi + q[specular][c] * lobe(g, q)``, with the
    #: two per-channel scales entering linearly (the fitter can solve them exactly).
    linear: ClassVar[tuple[str, str] | None] = None
    #: GA runs a fit makes by default (the best is kept): 2 where one run measurably ends in
    #: another basin (per-channel lobes: a channel lost in a deceptive basin)
    search_restarts: ClassVar[int] = 1

    # -------------------------------------------------------------- the one formula
    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        """fr (1/sr) per channel for directions above the horizon.

        ``q[name]`` is a scalar/array for a shared parameter and a 3-sequence for a
        per-channel one. Values below the horizon are masked by :meth:`fr`. Separable models
        (:attr:`linear`) define :meth:`lobe` and inherit this method.
        """
        if self.linear is None:
            raise NotImplementedError
        return self.combine(ops, self.lobe(ops, g, q), q)

    def combine(self, ops: Ops, lobe: Any, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        """Separable models: ``fr_c = q[diffuse][c] / pi + q[specular][c] * lobe_c``.

        ``lobe`` is one array shared by the channels or a 3-tuple (per-channel lobes).
        """
        assert self.linear is not None
        d, s = q[self.linear[0]], q[self.linear[1]]
        lobes = channel_lobes(lobe)
        return tuple(d[c] / ops.pi + s[c] * lobes[c] for c in range(3))  # type: ignore[return-value]

    def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
        """The specular basis of a separable model (1/sr per unit of the specular scale).

        One array for the three channels, or a 3-tuple when each channel has its own lobe
        shape (:mod:`gonio.models.per_channel`); :func:`channel_lobes` gives the 3-tuple.
        """
        raise NotImplementedError

    def sample_terms(self, ops: Ops, g: Geometry) -> tuple[Any, ...] | None:
        """Parameter-free per-sample terms of :meth:`rgb` beyond the :class:`Geometry` fields
        (e.g. a colour table's knot intervals), or ``None``. The fast fitting path computes
        them once per sample, like the geometry, and hands them back as ``g.model_terms``."""
        return None

    def sample_order_key(self, g: Geometry) -> NDArray[np.float64] | None:
        """A sort key per sample (numpy geometry ``(N,)``) for models whose work per lane
        varies with the geometry (a loop of data-dependent length), or ``None``. The fast
        path then packs samples of similar key into the same SIMD packet; no value changes
        (:class:`gonio.fit.engine.DrJitCost`)."""
        return None

    def population_order_key(
        self, X: NDArray[np.float64], g: Geometry
    ) -> NDArray[np.float64] | None:
        """A sort key per individual of a population ``(P, n)`` (e.g. its work per lane on
        the few reference samples ``g``), or ``None``: the fused fitting kernel packs
        individuals of similar key into the same SIMD packet; no value changes."""
        return None

    def fr(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        """:meth:`rgb` with directions below (or on) the horizon set to 0."""
        r, gg, b = self.rgb(ops, g, q)
        return tuple(ops.where(g.upper, c, 0.0) for c in (r, gg, b))  # type: ignore[return-value]

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        """A GGX-equivalent roughness of the specular lobe, used only to importance-sample it."""
        return 0.3

    # -------------------------------------------------------------- parameter layout
    @classmethod
    def parameter(cls, name: str) -> Parameter:
        for p in cls.parameters:
            if p.name == name:
                return p
        raise ModelError(
            f"model {cls.name!r} has no parameter {name!r} "
            f"(parameters: {', '.join(p.name for p in cls.parameters)})"
        )

    @classmethod
    def flat_names(cls) -> list[str]:
        """Names of the entries of the flat parameter vector."""
        out: list[str] = []
        for p in cls.parameters:
            out.extend([f"{p.name}_{c}" for c in CHANNELS] if p.per_channel else [p.name])
        return out

    @classmethod
    def flat_parameters(cls) -> list[Parameter]:
        """The :class:`Parameter` of each flat entry."""
        out: list[Parameter] = []
        for p in cls.parameters:
            out.extend([p] * (3 if p.per_channel else 1))
        return out

    @classmethod
    def default_bounds(cls) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper default bounds of the flat vector."""
        flat = cls.flat_parameters()
        return np.array([p.lower for p in flat]), np.array([p.upper for p in flat])

    @classmethod
    def log_mask(cls) -> NDArray[np.bool_]:
        return np.array([p.log_scale for p in cls.flat_parameters()])

    @classmethod
    def default_params(cls) -> dict[str, Any]:
        """Mid-bound parameters (geometric mean on log-scale parameters)."""
        x = []
        for p in cls.flat_parameters():
            x.append(math.sqrt(p.lower * p.upper) if p.log_scale else 0.5 * (p.lower + p.upper))
        return cls.unpack(np.array(x))

    @classmethod
    def pack(cls, params: Mapping[str, Any]) -> NDArray[np.float64]:
        """Parameter set -> flat vector (validates names and shapes)."""
        params = cls.validate(params)
        x: list[float] = []
        for p in cls.parameters:
            v = params[p.name]
            x.extend([float(c) for c in v] if p.per_channel else [float(v)])
        return np.array(x)

    @classmethod
    def unpack(cls, x: ArrayLike) -> dict[str, Any]:
        """Flat vector ``(n,)`` -> parameter set of floats and ``[r, g, b]`` lists."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.size != len(cls.flat_names()):
            raise ModelError(
                f"model {cls.name!r} takes {len(cls.flat_names())} values, got {x.size}"
            )
        out: dict[str, Any] = {}
        k = 0
        for p in cls.parameters:
            if p.per_channel:
                out[p.name] = [float(v) for v in x[k : k + 3]]
                k += 3
            else:
                out[p.name] = float(x[k])
                k += 1
        return out

    @classmethod
    def population_params(cls, X: ArrayLike, ops: Ops = NUMPY) -> dict[str, Any]:
        """Population ``(P, n)`` -> parameter set of ``(P, 1)`` arrays (numpy broadcasting)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        cols = [X[:, k : k + 1] for k in range(X.shape[1])]
        return cls._group(cols)

    @classmethod
    def lane_params(
        cls, ops: Ops, X: NDArray[np.float64], lanes: Any, Float: Any
    ) -> dict[str, Any]:
        """Population ``(P, n)`` -> parameter set on Dr.Jit lanes (``Float`` arrays): lane ``l``
        reads individual ``lanes[l]`` (one packet gather of its row)."""
        return cls.group_flat(ops.gather_rows(ops.row_table(X, Float), lanes, X.shape[1]))

    @classmethod
    def split_cells(cls, params: Mapping[str, Any]) -> tuple[dict[str, Any], Any]:
        """``(scalars, cells)``: a table model's cells ``(K, W)`` apart from its other
        parameters (for :meth:`Ops.cells`); ``cells`` is ``None`` for the other models."""
        return dict(params), None

    @classmethod
    def _group(
        cls, cols: Sequence[Any], parameters: Sequence[Parameter] | None = None
    ) -> dict[str, Any]:
        out: dict[str, Any] = {}
        k = 0
        for p in cls.parameters if parameters is None else parameters:
            if p.per_channel:
                out[p.name] = tuple(cols[k : k + 3])
                k += 3
            else:
                out[p.name] = cols[k]
                k += 1
        return out

    @classmethod
    def group_flat(cls, cols: Sequence[Any]) -> dict[str, Any]:
        """Flat sequence of arrays (one per :meth:`flat_names` entry) -> grouped set."""
        if len(cols) != len(cls.flat_names()):
            raise ModelError(f"model {cls.name!r}: expected {len(cls.flat_names())} columns")
        return cls._group(cols)

    @classmethod
    def validate(cls, params: Mapping[str, Any]) -> dict[str, Any]:
        """Check names, shapes, finiteness and physical limits; return a clean parameter set."""
        if not isinstance(params, Mapping):
            raise ModelError(
                f"model {cls.name!r}: parameters must be a mapping name -> value, "
                f"not {type(params).__name__}"
            )
        known = {p.name for p in cls.parameters}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ModelError(
                f"model {cls.name!r} has no parameter(s) {', '.join(unknown)} "
                f"(parameters: {', '.join(sorted(known))})"
            )
        out: dict[str, Any] = {}
        for p in cls.parameters:
            if p.name not in params:
                raise ModelError(f"model {cls.name!r}: parameter {p.name!r} is missing")
            raw = params[p.name]
            try:
                v = np.asarray(raw, dtype=np.float64)
            except (TypeError, ValueError):
                raise ModelError(
                    f"model {cls.name!r}: parameter {p.name!r} = {_short(raw)} is not a number "
                    "or [r, g, b]"
                ) from None
            if p.per_channel:
                if v.ndim == 0:
                    v = np.full(3, float(v))
                if v.shape != (3,):
                    raise ModelError(
                        f"model {cls.name!r}: parameter {p.name!r} is per channel and needs "
                        f"3 values [r, g, b], got shape {v.shape}"
                    )
                out[p.name] = [float(c) for c in v]
            else:
                if v.ndim != 0:
                    raise ModelError(
                        f"model {cls.name!r}: parameter {p.name!r} is shared (one value), "
                        f"got shape {v.shape}"
                    )
                out[p.name] = float(v)
            if not np.isfinite(v).all():
                raise ModelError(f"model {cls.name!r}: parameter {p.name!r} is not finite")
            p.check_physical(v, cls.name)
        return out

    # -------------------------------------------------------------- numpy evaluation
    def evaluate(
        self, wi: ArrayLike, wo: ArrayLike, params: Mapping[str, Any]
    ) -> NDArray[np.float64]:
        """fr (1/sr) of one parameter set at ``(N, 3)`` directions -> ``(N, 3)`` (numpy f64)."""
        q = self.validate(params)
        g = Geometry.from_vectors(*unit_directions(wi, wo))
        return np.stack(np.broadcast_arrays(*self.fr(NUMPY, g, q)), axis=-1)

    def evaluate_population(
        self, X: ArrayLike, wi: ArrayLike, wo: ArrayLike
    ) -> NDArray[np.float64]:
        """fr of a population ``(P, n)`` at ``(N, 3)`` directions -> ``(P, N, 3)`` (numpy f64)."""
        wi, wo = (w[None] for w in unit_directions(wi, wo))
        return self.population_at(X, Geometry.from_vectors(wi, wo))

    def population_at(self, X: ArrayLike, g: Geometry) -> NDArray[np.float64]:
        """:meth:`evaluate_population` on a geometry already made from ``(1, N, 3)`` checked
        directions (the numpy cost makes it once, not per evaluation)."""
        q = self.population_params(X)
        P, N = np.atleast_2d(np.asarray(X)).shape[0], np.shape(g.cos_i)[-1]
        chans = [np.broadcast_to(c, (P, N)) for c in self.fr(NUMPY, g, q)]
        return np.stack(chans, axis=-1)

    @classmethod
    def describe(cls) -> dict[str, Any]:
        """Machine-readable description (for ``gonio models --json`` and docs)."""
        return {
            "name": cls.name,
            "title": cls.title,
            "equation": cls.equation,
            "convention": cls.convention,
            "parameters": [
                {
                    "name": p.name,
                    "unit": p.unit,
                    "per_channel": p.per_channel,
                    "lower": p.lower,
                    "upper": p.upper,
                    "log_scale": p.log_scale,
                    "description": p.description,
                }
                for p in cls.parameters
            ],
        }


def _short(v: Any, n: int = 60) -> str:
    text = repr(v)
    return text if len(text) <= n else text[: n - 3] + "..."
