"""The paper's figures as matplotlib figures (Agg, PNG and SVG), in colour-science's style.

Every ``plot_*`` function returns ``(figure, axes)`` and draws nothing on screen: figures are
``matplotlib.figure.Figure`` objects rendered by Agg, never ``pyplot`` state, so they are safe in
worker processes. :func:`save_figure` writes them atomically.

* :func:`plot_slices` -- measured against fitted in-plane curves, one panel per capture
  (the paper's Figs. 6, 8, 10).
* :func:`plot_relative_errors` -- the relative error Err of Eq. 12 across fits (Fig. 12).
* :func:`plot_convergence` -- best and mean cost per GA generation.
* :func:`plot_parameters` -- a material's parameters as a table figure.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from matplotlib import rc_context
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from numpy.typing import NDArray

from ..atomic import atomic_write
from ..directions import CAPTURE_THETA_R_LABEL, out_of_plane_deg
from ..errors import GonioError
from .bands import plotted_band
from .capture_groups import Capture, captures, deg_label, theta_l_name

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..material import Material
    from ..samples import SampleTable

__all__ = [
    "Capture",
    "captures",
    "deg_label",
    "history_of",
    "plot_convergence",
    "plot_parameters",
    "plot_relative_errors",
    "plot_slices",
    "save_figure",
    "theta_l_name",
]

Quantity = Literal["fr", "fr_cos"]
CHANNEL_NAMES = ("R", "G", "B")
CHANNEL_COLOURS = {"R": "#c0392b", "G": "#1e8449", "B": "#2e5fa8"}
METRIC_COLOURS = {"M1": "#2e5fa8", "M2": "#e08a1e"}
LINESTYLES = ("-", "--", "-.", ":")
FIT_COLOURS = ("#c0392b", "#2e5fa8", "#e08a1e", "#7d3c98", "#16a085", "#7f8c8d")
PANEL_SIZE = (3.4, 2.7)  # inches per panel
THETA_I_AXIS = "\u03b8i (deg)"
DENSE_POINTS = 361  # angles of a sweep's model curve
SPARSE_POINTS = 40  # captures with at most this many rows draw larger markers
IN_PLANE_DEG = 0.5  # deg: rows this close to the plane of incidence count as in-plane
LOG_SPAN = 10.0  # Err bars spanning more than this ratio are drawn on a log axis


def _channels(channels: str | Sequence[str]) -> list[int]:
    names = list(CHANNEL_NAMES) if channels == "all" else list(channels)
    out = []
    for c in names:
        if c.upper() not in CHANNEL_NAMES:
            raise GonioError(f"unknown channel {c!r}: use R, G, B or 'all'")
        out.append(CHANNEL_NAMES.index(c.upper()))
    if not out:
        raise GonioError("no channel to plot")
    return out


def _grid(n: int, ncols: int | None) -> tuple[Figure, list[Axes]]:
    ncols = max(1, min(n, ncols or (2 if n == 4 else min(n, 3))))
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(PANEL_SIZE[0] * ncols, PANEL_SIZE[1] * nrows + 0.6), layout="constrained")
    grid = fig.subplots(nrows, ncols, squeeze=False)
    axes = list(grid.ravel())
    for ax in axes[n:]:
        fig.delaxes(ax)
    return fig, axes[:n]


def _as_materials(materials: Material | Sequence[Material] | None) -> list[Material]:
    if materials is None:
        return []
    if isinstance(materials, Sequence):
        return list(materials)
    return [materials]


def plot_slices(
    table: SampleTable,
    materials: Material | Sequence[Material] | None = None,
    *,
    channels: str | Sequence[str] = "G",
    quantity: Quantity = "fr",
    yscale: Literal["linear", "log"] = "linear",
    max_panels: int = 8,
    max_points: int = 2000,
    ncols: int | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
    bands: bool = True,
) -> tuple[Figure, list[Axes]]:
    """Measured (points) against fitted (lines) in-plane curves, one panel per capture.

    The paper's Figs. 6, 8 and 10. On a cylinder capture each material is evaluated at the
    table's own directions (``material.evaluate(table.wi, table.wo)``), so the fitted line is
    exactly what the cost functions of Eqs. 8, 9 compare with the measurement. On an in-plane
    sweep (fixed light, or the exact retro slice) the model is drawn on a dense grid of
    :data:`DENSE_POINTS` angles over the sweep's range (:func:`_dense_sweep`), so a 6-angle
    instrument file shows the model's curve rather than a polyline through six points; the
    line passes through the model's value at each measured angle. ``quantity`` is ``"fr"``
    (1/sr) or ``"fr_cos"`` (fr cos theta_i, the quantity inside Eqs. 8 and 9); ``channels`` is
    any of ``"R"``, ``"G"``, ``"B"`` (default G, as in the paper) or ``"all"``.

    ``bands``: around the line of each material whose provenance holds the fit's
    delta-method covariance, its confidence band at the record's level
    (:func:`gonio.report.bands.fr_band`; none on scattered rows drawn as markers).

    At most ``max_points`` measured points are drawn per panel (an even stride through the
    capture). The legend sits below the panels, off the data. Returns the figure and one
    Axes per panel (in :func:`captures` order).
    """
    if quantity not in ("fr", "fr_cos"):
        raise GonioError(f"unknown quantity {quantity!r}: use 'fr' or 'fr_cos'")
    if yscale not in ("linear", "log"):
        raise GonioError(f"unknown y scale {yscale!r}: use 'linear' or 'log'")
    chans = _channels(channels)
    mats = _as_materials(materials)
    names = list(labels) if labels is not None else [m.name for m in mats]
    if len(names) != len(mats):
        raise GonioError(f"{len(names)} labels for {len(mats)} materials")
    caps = captures(table, max_panels=max_panels)
    weight = table.cos_i if quantity == "fr_cos" else np.ones(len(table))
    measured = table.rgb * weight[:, None]
    fitted = [m.evaluate(table.wi, table.wo) * weight[:, None] for m in mats]
    fig, axes = _grid(len(caps), ncols)
    one_channel = len(chans) == 1
    for ax, cap in zip(axes, caps, strict=True):
        x = cap.values
        shown = slice(None, None, max(1, math.ceil(x.size / max_points)))  # thin dense scatter
        curves = _fitted_curves(table, cap, mats, quantity, fitted, bands)
        for c in chans:
            name = CHANNEL_NAMES[c]
            colour = "0.15" if one_channel else CHANNEL_COLOURS[name]
            ax.scatter(
                x[shown],
                measured[cap.rows, c][shown],
                s=7 if x.size > SPARSE_POINTS else 22,  # a few instrument angles: larger dots
                color=colour,
                alpha=0.55,
                linewidths=0,
                label=f"measured {name}",
                zorder=2,
            )
            for k, ((cx, fit, band), label) in enumerate(zip(curves, names, strict=True)):
                fcol = FIT_COLOURS[k % len(FIT_COLOURS)] if one_channel else colour
                style = "-" if one_channel else LINESTYLES[k % len(LINESTYLES)]
                kw: dict[str, Any] = {"color": fcol, "label": f"{label} {name}", "zorder": 3}
                if not cap.curve:
                    ax.scatter(cx, fit[:, c], marker="x", s=10, linewidths=0.8, **kw)
                    continue
                ax.plot(cx, fit[:, c], linestyle=style, linewidth=1.6, **kw)
                if isinstance(band, str):  # a band that would describe the misfit
                    ax.plot([], [], linestyle="none", label=f"{label} {name}: {band}")
                elif band is not None:  # the axes keep fitting the points and lines: a wide
                    limits = ax.dataLim.frozen()  # band (a poorly pinned fit) would hide them
                    ax.fill_between(
                        cx, band[0][:, c], band[1][:, c], color=fcol, alpha=0.2, linewidth=0,
                        zorder=2.5, label=f"{label} {name} {band[2]:.0%} band",
                    )  # fmt: skip
                    ax.dataLim.set(limits)
        _style_panel(ax, cap, quantity, yscale)
    if axes:
        handles, texts = axes[0].get_legend_handles_labels()  # below: clear of every label
        ncols = min(3, len(texts)) or 1
        fig.legend(handles, texts, loc="outside lower center", ncols=ncols, fontsize=8,
                   frameon=False)  # fmt: skip
    space = str(table.meta.get("channels", "model_rgb"))
    what = ", ".join(CHANNEL_NAMES[c] for c in chans)
    fig.suptitle(
        title or f"{' / '.join(names) or 'measurement'} \u2014 {what} ({space})", fontsize=10
    )
    return fig, axes


def _fitted_curves(
    table: SampleTable,
    cap: Capture,
    mats: Sequence[Material],
    quantity: Quantity,
    at_rows: Sequence[NDArray[np.float64]],
    bands: bool = False,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64], Any]]:
    """``(x, values (n, 3), band)`` of each material's line in one panel: on the dense grid of
    a sweep, at the capture's rows otherwise (``at_rows``: every material at every row).
    ``band``: ``(lower, upper, level)`` of :func:`~gonio.report.bands.fr_band` in the same
    quantity, a note when the band would describe the misfit (``FrBand.describes_fit``), or
    ``None`` (no ``bands``, no covariance, or rows drawn as markers)."""
    dense = _dense_sweep(table, cap) if cap.curve else None
    if dense is None:
        x, wi, wo = cap.values, table.wi[cap.rows], table.wo[cap.rows]
    else:
        x, wi, wo = dense
    weight = wi[:, 2:3] if quantity == "fr_cos" else 1.0
    values = (
        [fit[cap.rows] for fit in at_rows]  # already in the quantity
        if dense is None
        else [m.evaluate(wi, wo) * weight for m in mats]
    )
    return [
        (x, v, plotted_band(m, wi, wo, weight) if bands and cap.curve else None)
        for m, v in zip(mats, values, strict=True)
    ]


def _dense_sweep(
    table: SampleTable, cap: Capture
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """A dense in-plane grid ``(x, wi, wo)`` over a sweep's x range, or None.

    Two kinds qualify: a theta_r sweep whose rows share one light ``wi`` and lie in its plane
    of incidence (within :data:`IN_PLANE_DEG`), and an exact retro slice (``wo = wi``) in one
    azimuth. The x values are :func:`capture_theta_r` / theta_i, as the data's.
    """
    wi, wo = table.wi[cap.rows], table.wo[cap.rows]
    if cap.values.size < 2 or np.ptp(cap.values) <= 0:
        return None
    grid = np.radians(np.linspace(cap.values[0], cap.values[-1], DENSE_POINTS))
    tangent = wi[:, :2]  # toward the light's side of the plane of incidence
    lit = np.linalg.norm(tangent, axis=1) > 1e-9
    phi = float(np.arctan2(*tangent[lit][0, ::-1])) if lit.any() else 0.0
    side = np.array([np.cos(phi), np.sin(phi)])
    if cap.x == "theta_r":
        fixed = np.max(np.abs(wi - wi[0])) < 1e-6
        if not fixed or np.max(np.abs(out_of_plane_deg(wi, wo))) > IN_PLANE_DEG:
            return None
        out = np.stack([-np.sin(grid) * side[0], -np.sin(grid) * side[1], np.cos(grid)], -1)
        return np.degrees(grid), np.broadcast_to(wi[0], out.shape).copy(), out
    same_azimuth = np.all(np.abs(tangent[lit] @ np.array([-side[1], side[0]])) < 1e-6)
    if np.max(np.abs(wi - wo)) > 1e-6 or not same_azimuth:
        return None
    out = np.stack([np.sin(grid) * side[0], np.sin(grid) * side[1], np.cos(grid)], -1)
    return np.degrees(grid), out, out.copy()


def _style_panel(ax: Axes, cap: Capture, quantity: str, yscale: str) -> None:
    ax.set_title(cap.label, fontsize=10)
    ax.set_xlabel(THETA_I_AXIS if cap.x == "theta_i" else CAPTURE_THETA_R_LABEL, fontsize=9)
    ax.set_ylabel("fr cos \u03b8i (1/sr)" if quantity == "fr_cos" else "fr (1/sr)", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="0.88", linewidth=0.6)
    ax.set_axisbelow(True)
    if yscale == "log":
        ax.set_yscale("log", nonpositive="mask")


def _err_rows(rows: Iterable[Mapping[str, Any]], value: str, hue: str) -> list[dict[str, Any]]:
    out = []
    for k, r in enumerate(rows):
        try:
            v = float(r[value])
        except (KeyError, TypeError, ValueError):
            raise GonioError(f"relative-error row {k}: no numeric {value!r}") from None
        out.append(
            {
                "sample": str(r.get("sample", "") or ""),
                "subset": str(r.get("subset", "") or "all"),
                "hue": str(r.get(hue, "") or "fit"),
                "value": v,
            }
        )
    if not out:
        raise GonioError("no fits to plot")
    return out


def plot_relative_errors(
    rows: Iterable[Mapping[str, Any]],
    *,
    value: str = "Err",
    hue: str = "metric",
    ylabel: str = "Err (Eq. 12)",
    title: str | None = None,
    yscale: Literal["auto", "linear", "log"] = "auto",
) -> tuple[Figure, list[Axes]]:
    """Bars of the relative error (Eq. 12) across fits, as in the paper's Fig. 12.

    ``rows`` are mappings with ``sample`` (one panel each), ``subset`` (one group of bars on
    the x axis, e.g. ``"GCMS"``, ``"θL = all"``), ``hue`` (default ``metric``: one colour per
    fitting metric M1, M2) and ``value`` (default ``Err``). Two rows with the same sample,
    subset and hue raise :class:`GonioError` (give them distinct hues, e.g. model + metric).
    ``yscale="auto"`` is logarithmic when the positive values span more than
    :data:`LOG_SPAN` (8.7e-5 next to 0.1 stays visible), linear otherwise. The legend sits
    right of the panels, one entry per line, so a long hue never runs off the figure.
    """
    if yscale not in ("auto", "linear", "log"):
        raise GonioError(f"unknown y scale {yscale!r}: use 'auto', 'linear' or 'log'")
    data = _err_rows(rows, value, hue)
    log_axis = yscale == "log" or (yscale == "auto" and _wide_span([r["value"] for r in data]))
    samples = list(dict.fromkeys(r["sample"] for r in data))
    hues = list(dict.fromkeys(r["hue"] for r in data))
    seen: set[tuple[str, str, str]] = set()
    for r in data:
        key = (r["sample"], r["subset"], r["hue"])
        if key in seen:
            raise GonioError(f"two fits with sample/subset/{hue} = {key}: give them distinct hues")
        seen.add(key)
    colours = {
        h: METRIC_COLOURS.get(h, FIT_COLOURS[k % len(FIT_COLOURS)]) for k, h in enumerate(hues)
    }
    groups = max(len({r["subset"] for r in data if r["sample"] == s}) for s in samples)
    ncols = min(len(samples), 2)
    panel_w = max(PANEL_SIZE[0], 1.2 + 0.3 * groups * len(hues))
    nrows = math.ceil(len(samples) / ncols)
    fig = Figure(figsize=(panel_w * ncols, PANEL_SIZE[1] * nrows + 0.9), layout="constrained")
    axes = list(fig.subplots(nrows, ncols, squeeze=False).ravel())
    for ax in axes[len(samples) :]:
        fig.delaxes(ax)
    axes = axes[: len(samples)]
    for ax, sample in zip(axes, samples, strict=True):
        _error_panel(ax, [r for r in data if r["sample"] == sample], hues, colours, log_axis)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_title(sample or "fits", fontsize=9)
    handles = [Patch(color=colours[h], label=h) for h in hues]
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False)
    fig.suptitle(title or "Relative error of the fits (Eq. 12)", fontsize=10)
    return fig, axes


def _wide_span(values: Sequence[float]) -> bool:
    """True when the positive finite ``values`` span more than :data:`LOG_SPAN`."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v) & (v > 0)]
    return v.size > 1 and float(v.max()) > LOG_SPAN * float(v.min())


def _error_panel(
    ax: Axes,
    rows: list[dict[str, Any]],
    hues: list[str],
    colours: Mapping[str, str],
    log_axis: bool = False,
) -> None:
    """One sample's bars: groups of subsets along x, one bar per hue."""
    subsets = list(dict.fromkeys(r["subset"] for r in rows))
    width = 0.8 / len(hues)
    for h, hue_value in enumerate(hues):
        xs, ys = [], []
        for s, subset in enumerate(subsets):
            for r in rows:
                if r["subset"] == subset and r["hue"] == hue_value:
                    xs.append(s - 0.4 + width * (h + 0.5))
                    ys.append(r["value"])
        if xs:
            bars = ax.bar(xs, ys, width=width * 0.92, color=colours[hue_value], zorder=2)
            ax.bar_label(
                bars, fmt="%.3g", fontsize=6, padding=1, rotation=90 if len(hues) > 2 else 0
            )
    ax.set_xticks(range(len(subsets)), subsets, fontsize=7, rotation=20, ha="right")
    ax.set_xlim(-0.6, len(subsets) - 0.4)
    ax.tick_params(axis="y", labelsize=7)
    ax.grid(True, axis="y", color="0.88", linewidth=0.6)
    ax.set_axisbelow(True)
    values = [r["value"] for r in rows if np.isfinite(r["value"])]
    top = max(values, default=0.0)
    if log_axis:
        ax.set_yscale("log", nonpositive="clip")
        low = min((v for v in values if v > 0), default=1.0)
        if top > 0:  # a decade below the lowest bar, room above the highest for its label
            ax.set_ylim(low / 10.0, top * (10.0 if len(hues) > 2 else 3.0))
    elif top > 0:
        ax.set_ylim(0.0, top * (1.35 if len(hues) > 2 else 1.15))  # room for the bar labels


def history_of(source: Any) -> dict[str, list[float]] | None:
    """The GA history ``{"best": [...], "mean": [...]}`` of a FitResult, Material or mapping.

    Looks at ``.history``, then a material's ``provenance["history"]``, then the mapping itself;
    returns ``None`` when there is no usable history (e.g. a hand-written material).
    """
    hist = getattr(source, "history", None)
    if hist is None:
        prov = getattr(source, "provenance", None)
        if isinstance(prov, Mapping):
            hist = prov.get("history")
        elif isinstance(source, Mapping):
            hist = source.get("history", source)
    if not isinstance(hist, Mapping) or "best" not in hist:
        return None
    out: dict[str, list[float]] = {}
    for key in ("best", "mean"):
        vals = hist.get(key)
        if vals is None:
            continue
        try:
            arr = np.asarray(vals, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            return None
        if arr.size:
            out[key] = [float(v) for v in arr]
    return out if "best" in out else None


def plot_convergence(
    history: Any, *, title: str | None = None, logy: bool = True
) -> tuple[Figure, Axes]:
    """Best and mean cost per generation of a GA run (or per iteration of a local search).

    ``history`` is a mapping ``{"best": [...], "mean": [...]}`` (``mean`` optional), a
    FitResult or a Material carrying it in ``provenance["history"]``.
    """
    hist = history_of(history)
    if hist is None:
        raise GonioError("no optimisation history (need a 'best' cost per generation)")
    fig = Figure(figsize=(5.2, 3.2), layout="constrained")
    ax = fig.add_subplot()
    best = np.asarray(hist["best"])
    gens = np.arange(best.size)
    ax.plot(gens, best, color="#2e5fa8", linewidth=1.6, label="best")
    if "mean" in hist:
        mean = np.asarray(hist["mean"])
        ax.plot(np.arange(mean.size), mean, color="#e08a1e", linewidth=1.2, label="mean")
    positive = np.concatenate([best, np.asarray(hist.get("mean", []))])
    if logy and np.all(positive[np.isfinite(positive)] > 0):
        ax.set_yscale("log")
    ax.set_xlabel("generation", fontsize=8)
    ax.set_ylabel("cost", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.88", linewidth=0.6)
    ax.legend(fontsize=7, frameon=False)
    ax.set_title(title or "Convergence", fontsize=9)
    return fig, ax


def plot_parameters(material: Material, *, title: str | None = None) -> tuple[Figure, Axes]:
    """A material's parameters (value per channel, unit, meaning) as a table figure."""
    rows = []
    for p in material.model.parameters:
        v = material.params[p.name]
        text = ", ".join(f"{c:.5g}" for c in v) if p.per_channel else f"{v:.5g}"
        rows.append([p.name, text, p.unit or "\u2013", p.description[:48]])
    fig = Figure(figsize=(5.6, 0.5 + 0.28 * (len(rows) + 1)), layout="constrained")
    ax = fig.add_subplot()
    ax.axis("off")
    tbl = ax.table(
        cellText=rows,
        colLabels=["parameter", "value (R, G, B)", "unit", "meaning"],
        loc="center",
        cellLoc="left",
        colLoc="left",
    )
    tbl.auto_set_font_size(False)
    tbl.set_fontsize(8)
    tbl.auto_set_column_width(range(4))
    ax.set_title(title or f"{material.name} ({material.model.name})", fontsize=9)
    return fig, ax


def save_figure(
    fig: Figure,
    path: str | os.PathLike[str],
    formats: Sequence[str] = ("png", "svg"),
    dpi: int = 150,
) -> list[Path]:
    """Write ``fig`` as ``path`` with each suffix in ``formats`` (atomic; deterministic files).

    ``path`` may carry a suffix; it is replaced. Returns the written paths.
    """
    base = Path(path)
    if base.suffix.lower() in (".png", ".svg", ".pdf"):
        base = base.with_suffix("")
    out = []
    for fmt in formats:
        fmt = fmt.lower().lstrip(".")
        if fmt not in ("png", "svg", "pdf"):
            raise GonioError(f"unknown figure format {fmt!r}: use png, svg or pdf")
        target = base.with_name(f"{base.name}.{fmt}")
        meta = {"Software": None} if fmt == "png" else {"Date": None}
        with rc_context({"svg.hashsalt": "gonio"}), atomic_write(target, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=dpi, metadata=meta)
        out.append(target)
    return out
