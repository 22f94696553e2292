"""Which rows of a sample table form one plotted curve: a table's captures, in display order.

The first step of every slice figure (:func:`gonio.report.plots.plot_slices`) and of the
report's capture labels (:mod:`.entries`): :func:`captures` groups a table's fittable rows into
one :class:`Capture` per lamp angle, the retro slice, or goniometer sweeps of fixed theta_i,
each sorted along the x axis it is drawn against; :func:`deg_label` and :func:`theta_l_name`
spell the labels. Pure numpy, no matplotlib (floor 4, report/).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from ..directions import capture_theta_r
from ..errors import GonioError

if TYPE_CHECKING:
    from ..samples import SampleTable

__all__ = ["Capture", "captures", "deg_label", "theta_l_name"]

THETA_L_TOLERANCE = 0.5  # deg: rows within this of a capture direction belong to it
SWEEP_ROUNDING = 0.1  # deg: theta_i values equal to this precision form one sweep


@dataclass(frozen=True)
class Capture:
    """One 1-D in-plane curve of a sample table: rows sorted along the plot's x axis.

    ``x`` is ``"theta_r"`` or ``"theta_i"`` (the retro capture varies theta_i) and ``values``
    the x coordinate of each row in degrees (theta_r signed in one frame per capture); ``curve``
    is False for scattered rows that do not trace a curve (fitted values drawn as markers).
    """

    label: str
    rows: NDArray[np.intp]
    x: Literal["theta_r", "theta_i"]
    values: NDArray[np.float64]  # x value (deg) of each row
    curve: bool = True


def deg_label(v: float) -> str:
    """``-40.0`` -> ``'−40°'`` (typographic minus)."""
    return f"{v:g}".replace("-", "\u2212") + "\u00b0"


def theta_l_name(table: SampleTable) -> str:
    """How to name a table's ``theta_l`` values: ``"θL"`` (the lamp angle of a rig capture)
    or ``"θi"`` (the incidence of a goniometer sweep: MERL, GCMS), by
    :meth:`~gonio.samples.SampleTable.theta_l_kind`."""
    return "\u03b8i" if table.theta_l_kind() == "sweep" else "\u03b8L"


def _retro_flags(table: SampleTable) -> NDArray[np.bool_]:
    raw = table.extra.get("retro")
    if raw is None:
        return np.zeros(len(table), dtype=bool)
    try:
        vals = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise GonioError("sample table: column 'retro' must hold 0/1 values") from None
    return np.nan_to_num(vals) != 0


def _sorted_capture(
    table: SampleTable, rows: NDArray[np.intp], label: str, *, retro: bool
) -> Capture:
    """Rows of one capture sorted along its x axis: theta_i for retro captures (and sweeps of
    fixed theta_r), signed theta_r otherwise."""
    theta_r = capture_theta_r(table.wi[rows], table.wo[rows])
    spread_i = float(np.ptp(table.theta_i[rows]))
    if retro or (spread_i > 1.0 and float(np.ptp(theta_r)) < 1e-6):
        x: Literal["theta_r", "theta_i"] = "theta_i"
        values = table.theta_i[rows]
    else:
        x, values = "theta_r", theta_r
    order = np.argsort(values, kind="stable")
    return Capture(label=label, rows=rows[order], x=x, values=values[order])


def captures(table: SampleTable, max_panels: int = 8) -> list[Capture]:
    """Split a table's fittable rows (``table.mask``) into its captures, in display order.

    * rows with a ``theta_l``: one capture per value, ordered by ``|theta_l|`` (0, -20, -30,
      -40 as in the paper) and labelled ``θL = …`` for a rig's lamp angle, ``θi = …`` for the
      incidence of a goniometer sweep (:func:`theta_l_name`); theta_L = 0 on the cylinder is
      the retro capture and is plotted against theta_i;
    * rows without one but flagged by a ``retro`` column: the retro slice (against theta_i);
    * remaining rows: goniometer sweeps of fixed theta_i (against theta_r); with more than
      ``max_panels`` sweeps, evenly spaced ones are kept. Scattered rows that form no sweep
      become one ``"all samples"`` capture.
    """
    if max_panels < 1:
        raise GonioError(f"max_panels must be >= 1, got {max_panels}")
    mask = table.mask
    if not mask.any():
        raise GonioError("sample table: no valid samples to plot")
    retro = _retro_flags(table)
    idx = np.arange(len(table))
    out: list[Capture] = []
    has_tl = np.isfinite(table.theta_l) & mask
    name = theta_l_name(table)
    for t in sorted(table.select(has_tl).theta_l_values(), key=lambda v: (abs(v), v)):
        rows = idx[has_tl & (np.abs(table.theta_l - t) <= THETA_L_TOLERANCE)]
        # theta_L = 0 on the cylinder: the lamp beside the camera, a retro capture
        retro_capture = abs(t) <= THETA_L_TOLERANCE and np.ptp(table.theta_i[rows]) > 1.0
        out.append(_sorted_capture(table, rows, f"{name} = {deg_label(t)}", retro=retro_capture))
    rest = mask & ~has_tl
    if (rest & retro).any():
        out.append(
            _sorted_capture(table, idx[rest & retro], "retro (\u03b8r = \u2212\u03b8i)", retro=True)
        )
    rest &= ~retro
    if rest.any():
        out.extend(_sweeps(table, idx[rest], max_panels - len(out)))
    return out[:max_panels] if len(out) > max_panels else out


def _sweeps(table: SampleTable, rows: NDArray[np.intp], room: int) -> list[Capture]:
    ti = np.round(table.theta_i[rows] / SWEEP_ROUNDING) * SWEEP_ROUNDING
    values, counts = np.unique(ti, return_counts=True)
    if counts.min() < 3:  # not sweeps: scattered samples
        order = np.argsort(table.theta_r[rows], kind="stable")
        values = table.theta_r[rows][order]
        return [Capture("all samples", rows[order], "theta_r", values, curve=False)]
    room = max(room, 1)
    if values.size > room:
        values = values[np.unique(np.round(np.linspace(0, values.size - 1, room)).astype(int))]
    return [
        _sorted_capture(table, rows[ti == v], f"\u03b8i = {deg_label(float(v))}", retro=False)
        for v in values
    ]
