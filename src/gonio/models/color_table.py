"""Angle-dependent colour table on an analytic lobe (in the spirit of AxF CarPaint2).

A separable base model (``fr_c = d_c / pi + s_c L(g; theta)``, e.g. ABC) gets diffuse and
specular colours that vary smoothly with the difference angle ``theta_d`` (``cos theta_d =
v.h``)::

    fr_c = sum_k B_k(cos theta_d) (d_ck / pi + s_ck L(g; theta))                    (CT.1)

``B_k`` are the piecewise-linear "hat" functions on the knots :data:`KNOTS_DEG` (``theta_d``
= 0, 10, ..., 70 deg; linear interpolation between knots, constant beyond
the last one; in ``s = sin^2 theta_d = |v x h|^2``, which float32 resolves near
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
No glTF / OpenPBR target holds a colour table against angle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from .abc_microfacet import ABCMicrofacet
from .base import Geometry, Model, Parameter, channel_lobes
from .ggx import GGX

__all__ = [
    "H_FINE_KNOTS_DEG",
    "H_KNOTS_DEG",
    "KNOTS_DEG",
    "ABCColorTable",
    "ABCColorTable2D",
    "ABCColorTable2DFine",
    "GGXColorTable",
    "GGXColorTable2D",
    "GGXColorTable2DFine",
    "color_table_model",
    "hat_basis",
    "sin2_d",
]

KNOTS_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0)
_KNOTS_S = tuple(math.sin(math.radians(t)) ** 2 for t in KNOTS_DEG)  # increasing


def sin2_d(ops: Ops, g: Geometry) -> Any:
    """``sin^2 theta_d = |v x h|^2``: no cancellation near ``theta_d = 0`` (float32 safe)."""
    (ox, oy, oz), (hx, hy, hz) = g.wo, g.h
    cx, cy, cz = oy * hz - oz * hy, oz * hx - ox * hz, ox * hy - oy * hx
    return ops.minimum(cx * cx + cy * cy + cz * cz, 1.0)


def hat_basis(ops: Ops, s: Any, knots: tuple[float, ...] = _KNOTS_S) -> list[Any]:
    """``B_k(s)`` of Eq. CT.1 on increasing ``knots`` of ``s`` (default: ``sin^2`` of
    :data:`KNOTS_DEG`, ``s = sin^2 theta_d``); one array per knot, they sum to 1."""
    c, n = knots, len(knots)
    out = []
    for k in range(n):
        up = 1.0 if k == 0 else (s - c[k - 1]) * (1.0 / (c[k] - c[k - 1]))
        down = 1.0 if k == n - 1 else (c[k + 1] - s) * (1.0 / (c[k + 1] - c[k]))
        if k == 0:
            out.append(ops.clip(down, 0.0, 1.0))
        elif k == n - 1:
            out.append(ops.clip(up, 0.0, 1.0))
        else:
            out.append(ops.clip(ops.minimum(up, down), 0.0, 1.0))
    return out


def color_table_model(
    base: type[Model],
    name: str,
    h_knots_deg: tuple[float, ...] | None = None,
    d_knots_deg: tuple[float, ...] = KNOTS_DEG,
    smoothness: float = 1e-6,
) -> type[Model]:
    """Eq. CT.1 over the separable ``base``: its two linear scales become tables over knots.

    With ``h_knots_deg`` the table is the tensor product over ``theta_d`` x ``theta_h``
    (Eq. CT.1 with ``B_k(theta_d) B_j(theta_h)``; hats in ``sin^2 theta_h``), cells named
    ``k_j``; without, over ``theta_d`` only, cells named ``k``. ``d_knots_deg``: the
    ``theta_d`` knots (increasing, deg; default :data:`KNOTS_DEG`). ``smoothness``: the
    recommended ``lambda`` of Eq. CT.2 for this layout (:attr:`default_smoothness`).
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

        @staticmethod
        def table_basis(ops: Ops, g: Geometry) -> list[Any]:
            """The cells' basis functions, in :attr:`table_labels` order."""
            bd = hat_basis(ops, sin2_d(ops, g), d_s)
            if not h_deg:
                return bd
            bh = hat_basis(ops, g.sin2_h, h_s)
            return [bd[k] * bh[j] for k, j in cells]

        def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
            """Eq. CT.1."""
            lobes = channel_lobes(base.lobe(self, ops, g, q))
            basis = self.table_basis(ops, g)
            out = []
            for c in range(3):
                acc: Any = 0.0
                for label, b in zip(labels, basis, strict=True):
                    d, s = q[f"{lin[0]}{label}"][c], q[f"{lin[1]}{label}"][c]
                    acc = acc + b * (d / ops.pi + s * lobes[c])
                out.append(acc)
            return out[0], out[1], out[2]

        @classmethod
        def from_base(cls, params: Mapping[str, Any]) -> dict[str, Any]:
            """The table parameters equal to a base-model parameter set in every cell."""
            out = {f"{n_}{lab}": list(map(float, params[n_])) for n_ in lin for lab in labels}
            out.update({p.name: params[p.name] for p in shape})
            return out

    axes = "theta_d x theta_h" if h_deg else "theta_d"
    ColorTable.name = name
    ColorTable.title = f"{base.title}, colour table over {axes}"
    ColorTable.equation = f"Eq. CT.1 over {base.name}: {base.equation}"
    ColorTable.convention = (
        f"{base.convention}; {lin[0]}, {lin[1]} tabulated at theta_d = "
        f"{', '.join(f'{t:g}' for t in d_deg)} deg"
        + (f" x theta_h = {', '.join(f'{t:g}' for t in h_deg)} deg" if h_deg else "")
        + " (hat functions in sin^2)"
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


def knot_support_deg(k: int) -> tuple[float, float]:
    """The ``theta_d`` interval (deg) where ``B_k > 0``."""
    lo = KNOTS_DEG[k - 1] if k > 0 else 0.0
    hi = KNOTS_DEG[k + 1] if k + 1 < len(KNOTS_DEG) else 90.0
    return lo, hi
