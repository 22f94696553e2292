"""Angle-dependent colour table on an analytic lobe (in the spirit of AxF CarPaint2).

A separable base model (``fr_c = d_c / pi + s_c L(g; theta)``, e.g. ABC) gets diffuse and
specular colours that vary smoothly with the difference angle ``theta_d`` (``cos theta_d =
v.h``)::

    fr_c = sum_k B_k(cos theta_d) (d_ck / pi + s_ck L(g; theta))                    (CT.1)

``B_k`` are the piecewise-linear "hat" functions on the knots :data:`KNOTS_DEG` (``theta_d``
= 0, 10, ..., 70 deg; linear interpolation between knots, constant beyond the last one; in
``s = sin^2 theta_d = |v x h|^2`` (``Geometry.sin2_d``), which float32 resolves near
``theta_d = 0``): ``sum_k B_k = 1``, so equal colours at every knot give the base model exactly
(``tests/models/test_color_table.py``). ``L`` is the base's lobe (not restated). Every
``d_ck``, ``s_ck`` enters linearly; for a given shape ``theta`` they are solved by bounded
linear least squares with a second-difference smoothness penalty
(:func:`gonio.fit.color_table.fit_color_table`), so the nonlinear search stays over ``theta``.

Why ``theta_d`` only: each in-plane sweep (and each cylinder capture) sweeps ``theta_h`` at an
almost fixed ``theta_d``, so the data identify colour against ``theta_d``; the ``theta_h``
dependence is the lobe's. :func:`gonio.fit.color_table.knot_coverage` reports, from a table,
which knots have no data under their support (those colours are extrapolated by the penalty).

Parameters (model ``abc_table``): ``kd0 .. kd7`` and ``A0 .. A7`` (per channel; colour at knot
``k``), then ``B``, ``C``, ``eta`` as in ``abc``. ``ggx_table``: ``kd0..kd7``, ``ks0..ks7``,
``alpha``, ``eta``. ``abc_table2`` / ``ggx_table2``: the tensor table over ``theta_d`` x ``theta_h``
(:data:`H_KNOTS_DEG`), cells ``kd{k}_{j}``, ``A{k}_{j}`` (``ks{k}_{j}``): knot ``k`` of
``theta_d``, ``j`` of ``theta_h``. In-plane data lie on the lines ``theta_h + theta_d =
theta_i`` and ``|theta_d - theta_h| = theta_i``, so many cells are reached only through the
smoothness penalty: :func:`gonio.fit.diagnostics.data_coverage` lists them, per fit, in the
material's ``provenance["coverage"]`` (``gonio fit`` prints how many).
``abc_table2f`` / ``ggx_table2f``: the same tensor tables on the finer ``theta_h`` knots
:data:`H_FINE_KNOTS_DEG` (1 deg apart up to 10 deg): near the peak the colour of the measured
paints changes within 2-3 deg of ``theta_h`` (``benchmarks/bench_goniochromatic.py``), which
the 6 knots of :data:`H_KNOTS_DEG` cannot follow; their recommended CT.2 smoothness is
:attr:`default_smoothness` (``lambda``; the coarse tables use 1e-6).
``abc_table2c`` / ``ggx_table2c``: the fine tables indexed by the angles refracted into a clear
coat of index :data:`COAT_INDEX` (Eq. CT.6, :func:`coat_angles`; knots: Snell's images of the
fine tables' knots, rounded to 0.01 deg), as AxF CarPaint2 indexes its colour table: the
pigment's colour follows the angle inside the coat, and refraction shortens the extrapolation
beyond the sweeps (45as-15 is 2.46 deg of ``theta_d'`` past the 40 deg sweep's sample at its
aspecular angle, 5 deg in air). The lobe ``L`` stays in air.
No glTF / OpenPBR target holds a colour table against angle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..backend import NUMPY, Ops
from .abc_microfacet import ABCMicrofacet
from .base import Geometry, Model, Parameter, channel_lobes
from .ggx import GGX

__all__ = [
    "CELLS",
    "COAT_INDEX",
    "H_FINE_KNOTS_DEG",
    "H_KNOTS_DEG",
    "KNOTS_DEG",
    "ABCColorTable",
    "ABCColorTable2D",
    "ABCColorTable2DCoat",
    "ABCColorTable2DFine",
    "GGXColorTable",
    "GGXColorTable2D",
    "GGXColorTable2DCoat",
    "GGXColorTable2DFine",
    "coat_angles",
    "color_table_model",
]

#: key of a parameter set's cells table (:meth:`gonio.backend.Ops.cells`) in table models
CELLS = "cells"
KNOTS_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0)


def color_table_model(
    base: type[Model],
    name: str,
    h_knots_deg: tuple[float, ...] | None = None,
    d_knots_deg: tuple[float, ...] = KNOTS_DEG,
    smoothness: float = 1e-6,
    coat_index: float | None = None,
) -> type[Model]:
    """Eq. CT.1 over the separable ``base``: its two linear scales become tables over knots.

    With ``h_knots_deg`` the table is the tensor product over ``theta_d`` x ``theta_h``
    (Eq. CT.1 with ``B_k(theta_d) B_j(theta_h)``; hats in ``sin^2 theta_h``), cells named
    ``k_j``; without, over ``theta_d`` only, cells named ``k``. ``d_knots_deg``: the
    ``theta_d`` knots (increasing, deg; default :data:`KNOTS_DEG`). ``smoothness``: the
    recommended ``lambda`` of Eq. CT.2 for this layout (:attr:`default_smoothness`).
    ``coat_index``: the table's angles are those refracted into a clear coat of this index
    (Eq. CT.6, :func:`coat_angles`; knots in refracted degrees); ``None``: the angles in air.
    """
    assert base.linear is not None
    lin = base.linear
    d_deg = tuple(d_knots_deg)
    d_s = tuple(math.sin(math.radians(t)) ** 2 for t in d_deg)
    h_deg = tuple(h_knots_deg) if h_knots_deg else ()
    h_s = tuple(math.sin(math.radians(t)) ** 2 for t in h_deg)
    cells = [(k, j) for k in range(len(d_deg)) for j in range(max(len(h_deg), 1))]
    labels = [f"{k}_{j}" if h_deg else f"{k}" for k, j in cells]

    def at_cell(p: Parameter, i: int) -> Parameter:
        k, j = cells[i]
        where = f"theta_d = {d_deg[k]:g} deg" + (f", theta_h = {h_deg[j]:g} deg" if h_deg else "")
        return dataclasses.replace(
            p, name=f"{p.name}{labels[i]}", description=f"{p.description} at {where}"
        )

    table = tuple(at_cell(base.parameter(n_), i) for n_ in lin for i in range(len(cells)))
    shape = tuple(p for p in base.parameters if p.name not in lin)

    class ColorTable(base):  # type: ignore[valid-type, misc]
        parameters = table + shape
        linear = None
        base_model = base
        table_names = lin
        table_labels = tuple(labels)
        table_dims = (len(d_deg), max(len(h_deg), 1))
        h_knots = h_deg
        d_knots = d_deg
        default_smoothness = smoothness
        table_coat_index = coat_index

        def sample_terms(self, ops: Ops, g: Geometry) -> tuple[Any, ...]:
            """``(k, f[, e])``: the first cell ``k`` of the lane and the fractions ``f`` along
            ``theta_d`` (and ``e`` along ``theta_h``) within its knot intervals."""
            if coat_index is None:
                sin2_d, sin2_h = g.sin2_d, g.sin2_h
            else:
                sin2_d, sin2_h = coat_angles(ops, g.wi, g.wo, coat_index)
            i, f = ops.interval(d_s, sin2_d)
            if not h_deg:
                return i, f
            j, e = ops.interval(h_s, sin2_h)
            return i * len(h_deg) + j, f, e

        def table_cells(self, ops: Ops, g: Geometry) -> list[tuple[Any, Any]]:
            """``(k, B_k)`` per lane for the cells whose basis function is non-zero (2 on
            ``theta_d``, 4 on the tensor table; Eq. CT.1's hats): the only ones evaluated."""
            terms = g.model_terms if g.model_terms is not None else self.sample_terms(ops, g)
            k, f = ops.index(terms[0]), terms[1]
            if not h_deg:
                return [(k, 1.0 - f), (k + 1, f)]
            e, n = terms[2], len(h_deg)
            return [(k, (1.0 - f) * (1.0 - e)), (k + 1, (1.0 - f) * e), (k + n, f * (1.0 - e)),
                    (k + n + 1, f * e)]  # fmt: skip

        def table_basis(self, g: Geometry) -> np.ndarray:
            """All cells' ``B_k`` (numpy) as ``(..., K)``, in :attr:`table_labels` order: the
            non-zero ones of :meth:`table_cells`, scattered (the fit's design matrix)."""
            pairs = [(np.asarray(k), np.asarray(w)) for k, w in self.table_cells(NUMPY, g)]
            shape = np.broadcast_shapes(*[a.shape for pair in pairs for a in pair])
            out = np.zeros((math.prod(shape), len(cells)))
            rows = np.arange(out.shape[0])
            for k, w in pairs:
                out[rows, np.broadcast_to(k, shape).ravel()] += np.broadcast_to(w, shape).ravel()
            return out.reshape(*shape, len(cells))

        def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
            """Eq. CT.1, summed over the non-zero cells only (:meth:`table_cells`)."""
            lobes = channel_lobes(base.lobe(self, ops, g, q))
            pairs = self.table_cells(ops, g)
            if CELLS in q:
                table = q[CELLS]
            else:  # named cells (one parameter set): a table of the lanes' own array type
                table = ops.cells(self.cell_values(q), Float=type(pairs[0][1]))
            mix: list[Any] = [0.0] * 6  # d_rgb, s_rgb interpolated at this lane's angles
            for k, w in pairs:
                mix = [m + w * v for m, v in zip(mix, table.rows(k), strict=True)]
            return tuple(mix[c] / ops.pi + mix[3 + c] * lobes[c] for c in range(3))  # type: ignore[return-value]

        @classmethod
        def cell_values(cls, params: Mapping[str, Any]) -> np.ndarray:
            """The cells of a parameter set as ``(K, 6)``: ``d_rgb, s_rgb`` per cell (a set of
            ``(P, 1)`` population columns gives ``(P, K, 6)``)."""
            rows = [[*params[f"{lin[0]}{lab}"], *params[f"{lin[1]}{lab}"]] for lab in labels]
            out = np.asarray(rows)
            return out if out.ndim == 2 else np.moveaxis(out.reshape(*out.shape[:2], -1), -1, 0)

        @classmethod
        def population_cells(cls, X: np.ndarray) -> np.ndarray:
            """The cells of a population ``(P, n)`` as ``(P, K, 6)`` (flat layout: ``lin[0]``'s
            cells r, g, b, then ``lin[1]``'s, then the shape)."""
            K = len(cells)
            d, s = X[:, : 3 * K], X[:, 3 * K : 6 * K]
            return np.concatenate([d.reshape(-1, K, 3), s.reshape(-1, K, 3)], axis=-1)

        @classmethod
        def population_params(cls, X: Any, ops: Ops = NUMPY) -> dict[str, Any]:
            X = np.atleast_2d(np.asarray(X, dtype=np.float64))
            q = cls._group([X[:, k : k + 1] for k in range(6 * len(cells), X.shape[1])], shape)
            q[CELLS] = NUMPY.cells(cls.population_cells(X))
            return q

        @classmethod
        def lane_params(cls, ops: Ops, X: np.ndarray, lanes: Any, Float: Any) -> dict[str, Any]:
            """The shape by one packet gather per lane, the cells as a table (:meth:`rgb`
            gathers the 2 or 4 it needs)."""
            rest = np.ascontiguousarray(X[:, 6 * len(cells) :])
            cols = ops.gather_rows(ops.row_table(rest, Float), lanes, rest.shape[1])
            q = cls._group(cols, shape)
            q[CELLS] = ops.cells(cls.population_cells(X), lanes, Float)
            return q

        @classmethod
        def split_cells(cls, params: Mapping[str, Any]) -> tuple[dict[str, Any], Any]:
            return {p.name: params[p.name] for p in shape}, cls.cell_values(params)

        @classmethod
        def from_base(cls, params: Mapping[str, Any]) -> dict[str, Any]:
            """The table parameters equal to a base-model parameter set in every cell."""
            out = {f"{n_}{lab}": list(map(float, params[n_])) for n_ in lin for lab in labels}
            out.update({p.name: params[p.name] for p in shape})
            return out

    axes = "theta_d x theta_h" if h_deg else "theta_d"
    if coat_index is not None:
        axes += f" refracted into a clear coat (n = {coat_index:g})"
    ColorTable.name = name
    ColorTable.title = f"{base.title}, colour table over {axes}"
    ColorTable.equation = f"Eq. CT.1 over {base.name}: {base.equation}"
    ColorTable.convention = (
        f"{base.convention}; {lin[0]}, {lin[1]} tabulated at theta_d = "
        f"{', '.join(f'{t:g}' for t in d_deg)} deg"
        + (f" x theta_h = {', '.join(f'{t:g}' for t in h_deg)} deg" if h_deg else "")
        + " (hat functions in sin^2"
        + (f"; angles refracted into a coat of index {coat_index:g})" if coat_index else ")")
    )
    suffix = "ColorTable2D" if h_deg else "ColorTable"
    ColorTable.__name__ = ColorTable.__qualname__ = f"{base.__name__}{suffix}"
    return ColorTable


#: theta_h knots of the tensor tables (deg): dense near the peak, where lobes change fastest
H_KNOTS_DEG = (0.0, 5.0, 12.0, 25.0, 45.0, 90.0)

ABCColorTable = color_table_model(ABCMicrofacet, "abc_table")
GGXColorTable = color_table_model(GGX, "ggx_table")
ABCColorTable2D = color_table_model(ABCMicrofacet, "abc_table2", H_KNOTS_DEG)
GGXColorTable2D = color_table_model(GGX, "ggx_table2", H_KNOTS_DEG)

#: theta_h knots of the fine tensor tables (deg): 1 deg apart to 10 deg, then widening
H_FINE_KNOTS_DEG = (
    0.0,
    1.0,
    2.0,
    3.0,
    4.0,
    5.0,
    6.0,
    7.0,
    8.0,
    9.0,
    10.0,
    12.0,
    14.0,
    16.0,
    18.0,
    20.0,
    25.0,
    30.0,
    35.0,
    40.0,
    50.0,
    60.0,
    75.0,
    90.0,
)
FINE_SMOOTHNESS = 1e-7
ABCColorTable2DFine = color_table_model(
    ABCMicrofacet, "abc_table2f", H_FINE_KNOTS_DEG, smoothness=FINE_SMOOTHNESS
)
GGXColorTable2DFine = color_table_model(
    GGX, "ggx_table2f", H_FINE_KNOTS_DEG, smoothness=FINE_SMOOTHNESS
)


def coat_angles(ops: Ops, wi: Any, wo: Any, n: float) -> tuple[Any, Any]:
    """Eq. CT.6: ``(sin^2 theta_d', sin^2 theta_h')`` of ``wi``, ``wo`` refracted into a coat
    of index ``n`` (local frame, z = normal).

    Snell's law divides the tangential part by ``n``: ``w' = (wx / n, wy / n, sqrt(1 -
    (wx^2 + wy^2) / n^2))``, a unit vector. With ``s = l' + v'``: ``sin^2 theta_h' = (sx^2 +
    sy^2) / |s|^2`` and ``sin^2 theta_d' = |l' x v'|^2 / |s|^2`` (``|l' x v'| = sin 2 theta_d'``,
    ``|s| = 2 cos theta_d'``), free of the cancellation of ``1 - cos^2`` near the peak and the
    retro-reflection. Symmetric in ``wi``, ``wo`` (reciprocal); ``n = 1`` gives the air angles.
    """

    def refract(w: Any) -> tuple[Any, Any, Any]:
        x, y = w[0] * (1.0 / n), w[1] * (1.0 / n)
        return x, y, ops.safe_sqrt(1.0 - x * x - y * y)

    (lx, ly, lz), (vx, vy, vz) = refract(wi), refract(wo)
    sx, sy, sz = lx + vx, ly + vy, lz + vz
    inv = 1.0 / ops.maximum(sx * sx + sy * sy + sz * sz, 1e-30)
    cx, cy, cz = ly * vz - lz * vy, lz * vx - lx * vz, lx * vy - ly * vx
    sin2_d = ops.minimum((cx * cx + cy * cy + cz * cz) * inv, 1.0)
    return sin2_d, ops.minimum((sx * sx + sy * sy) * inv, 1.0)


COAT_INDEX = (
    1.5  #: clear-coat index of the coat tables (Eq. CT.6): a typical automotive / print varnish
)


def _refracted_deg(knots_deg: tuple[float, ...], n: float = COAT_INDEX) -> tuple[float, ...]:
    """Snell's images ``asin(sin t / n)`` of air angles (deg, rounded to 0.01)."""
    return tuple(
        round(math.degrees(math.asin(math.sin(math.radians(t)) / n)), 2) for t in knots_deg
    )


#: knots of the coat tables (refracted deg): the images of the fine tables' air knots
COAT_D_KNOTS_DEG = _refracted_deg(KNOTS_DEG)
COAT_H_KNOTS_DEG = _refracted_deg(H_FINE_KNOTS_DEG)
ABCColorTable2DCoat = color_table_model(
    ABCMicrofacet, "abc_table2c", COAT_H_KNOTS_DEG, COAT_D_KNOTS_DEG, FINE_SMOOTHNESS, COAT_INDEX
)
GGXColorTable2DCoat = color_table_model(
    GGX, "ggx_table2c", COAT_H_KNOTS_DEG, COAT_D_KNOTS_DEG, FINE_SMOOTHNESS, COAT_INDEX
)
