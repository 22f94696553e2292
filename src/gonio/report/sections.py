"""The report's sections about the fits: header, summary table, Err chart (Fig. 12), one
section per fit (facts, parameters, scores, slices, convergence, render) and the definitions.

Each function returns an HTML fragment; :func:`gonio.report.html.write_report` joins them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from .. import __version__
from ..material import Material
from ..samples import SampleTable
from . import plots
from .color_plots import color_figure_html, color_scores_html
from .entries import FitEntry
from .page import DASH, Page, esc, figure_png, num
from .selection import selection_html, smoothness_html
from .uncertainty import uncertainty_html

__all__ = [
    "definitions_section",
    "err_chart_section",
    "err_rows",
    "fit_section",
    "header_section",
    "summary_section",
]

SLICE_COLUMNS = 4  # report pages are wide: the paper's four captures in one row


def _params_text(material: Material) -> str:
    parts = []
    for p in material.model.parameters:
        v = material.params.get(p.name)
        if v is None:
            continue
        value = "(" + ", ".join(num(c) for c in v) + ")" if p.per_channel else num(v)
        parts.append(f"{esc(p.name)}&nbsp;=&nbsp;{value}")
    return "; ".join(parts) or "\u2013"


def _model_title(material: Material) -> str:
    m = material.model
    title = getattr(m, "title", "") or m.name
    eq = getattr(m, "equation", "")
    return f"{title} \u2014 {eq}" if eq else title


def _metric_name(value: Any) -> str:
    text = str(value or "")
    return text.upper() if text.lower() in ("m1", "m2", "err", "rmse") else text or "\u2013"


# ---------------------------------------------------------------------- sections
def header_section(title: str, entries: Sequence[FitEntry], generated: datetime | None) -> str:
    when = (generated or datetime.now(UTC)).strftime("%Y-%m-%d %H:%M UTC")
    samples = sorted({e.sample for e in entries if e.sample})
    what = f"{len(entries)} fit{'s' if len(entries) != 1 else ''}"
    if samples:
        what += f" of {len(samples)} sample{'s' if len(samples) != 1 else ''}"
    return (
        f'<header><h1>{esc(title)}</h1><p class="sub">{esc(what)} \u00b7 generated {when} '
        f"by gonio {esc(__version__)}</p></header>"
    )


SUMMARY_COLUMNS = (
    ("#", ""),
    ("Fit", ""),
    ("Sample", ""),
    ("Model", ""),
    ("Fitted on metric", ""),
    ("Optimiser", ""),
    ("Data subset", ""),
    ("Samples N", ""),
    ("M1", "Eq. 8, 1/sr"),
    ("M2", "Eq. 9"),
    ("Err", "Eq. 12"),
    ("\u0394E00 mean / max", "CIEDE2000"),
    ("Parameters", ""),
)


def _de00_cell(s: Mapping[str, Any]) -> str:
    """Mean / max per-sample ΔE00 (:func:`gonio.color.evaluation.color_summary`), or a dash
    when the channels do not allow colour."""
    if s.get("dE00_mean") is None:
        return f'<td class="n" title="no \u0394E00: the channels have no colour space">{DASH}</td>'
    return f'<td class="n">{num(s["dE00_mean"], 3)} / {num(s["dE00_max"], 3)}</td>'


def summary_section(entries: Sequence[FitEntry], scores: Sequence[Mapping[str, Any]]) -> str:
    best: dict[str, float] = {}
    for e, s in zip(entries, scores, strict=True):
        best[e.sample] = min(best.get(e.sample, math.inf), float(s["Err"]))
    head = "".join(
        f"<th>{esc(n)}{f'<br><span class=unit>{esc(u)}</span>' if u else ''}</th>"
        for n, u in SUMMARY_COLUMNS
    )
    rows = []
    for i, (e, s) in enumerate(zip(entries, scores, strict=True), start=1):
        lowest = len(entries) > 1 and float(s["Err"]) == best[e.sample]
        err_class = "n best" if lowest else "n"
        cells = [
            f'<td><a href="#fit-{i}">{i}</a></td>',
            f"<td>{esc(e.label)}</td>",
            f"<td>{esc(e.sample or DASH)}</td>",
            f"<td>{esc(e.material.model.name)}</td>",
            f"<td>{esc(_metric_name(e.info.get('metric')))}</td>",
            f"<td>{esc(e.info.get('optimizer') or DASH)}</td>",
            f"<td>{esc(e.subset)}</td>",
            f'<td class="n">{int(s.get("n_samples", len(e.table)))}</td>',
            f'<td class="n">{num(s["M1"])}</td>',
            f'<td class="n">{num(s["M2"])}</td>',
            f'<td class="{err_class}">{num(s["Err"])}</td>',
            _de00_cell(s),
            f'<td class="params">{_params_text(e.material)}</td>',
        ]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    note = (
        "<p class=note>Scores are recomputed against each fit's own sample table (valid, "
        "weighted rows). Lowest Err per sample in bold. \u0394E00: per-sample CIEDE2000 of "
        "the fit against the data, both in CIELAB of their channel spaces.</p>"
        if len(entries) > 1
        else "<p class=note>Scores are recomputed against the sample table (valid, weighted "
        "rows). \u0394E00: per-sample CIEDE2000 of the fit against the data.</p>"
    )
    return (
        '<section id="summary"><h2>Summary of fits</h2><div class="scroll"><table '
        f'class="summary"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody>'
        f"</table></div>{note}</section>"
    )


HUE_WORDS = {
    (1,): "the fitting metric",
    (0, 1): "model and fitting metric",
    (0, 1, 2): "model, fitting metric and optimiser",
    (0, 1, 2, 3): "model, fitting metric, optimiser and seed",
}


def err_rows(
    entries: Sequence[FitEntry], scores: Sequence[Mapping[str, Any]]
) -> tuple[list[dict[str, Any]], str]:
    """Bars of the Err chart -- sample (panel), subset (group), hue (colour) -- and what the
    colours stand for (words for the caption).

    The hue is the fitting metric; it grows (model, then optimiser, then seed) until no two
    fits of one sample and subset share it; failing that, each fit gets its own group.
    """
    parts = [
        (
            e.material.model.name,
            _metric_name(e.info.get("metric")) if e.info.get("metric") else "",
            str(e.info.get("optimizer") or ""),
            f"seed {e.info['seed']}" if e.info.get("seed") is not None else "",
        )
        for e in entries
    ]
    picks: tuple[tuple[int, ...], ...] = ((1,), (0, 1), (0, 1, 2), (0, 1, 2, 3))
    if len({p[0] for p in parts}) > 1:  # several models: always name the model
        picks = picks[1:]
    for pick in picks:
        hues = [" ".join(p[k] for k in pick if p[k]) or p[0] for p in parts]
        keys = [(e.sample, e.subset, h) for e, h in zip(entries, hues, strict=True)]
        if len(set(keys)) == len(keys):
            break
    words = HUE_WORDS[pick]
    rows = [
        {"sample": e.sample, "subset": e.subset, "metric": h, "Err": s["Err"]}
        for e, h, s in zip(entries, hues, scores, strict=True)
    ]
    if len(set(keys)) != len(keys):
        for i, (r, e) in enumerate(zip(rows, entries, strict=True), start=1):
            r["subset"] = f"#{i} {e.label[:24]}"
        words += "; one group per fit (#number and name), as some fits share all of these"
    return rows, words


def err_chart_section(
    entries: Sequence[FitEntry], scores: Sequence[Mapping[str, Any]], page: Page
) -> str:
    """The Err chart (Fig. 12) of two or more fits; empty for one fit. The caption names
    what the colours stand for and says when the axis is logarithmic."""
    if len(entries) < 2:
        return ""
    rows, coloured_by = err_rows(entries, scores)
    fig, axes = plots.plot_relative_errors(rows)
    img = page.img(figure_png(fig), "Relative error Err (Eq. 12) of every fit", "err-chart")
    log_axis = any(ax.get_yscale() == "log" for ax in axes)
    return (
        '<section id="errors"><h2>Relative error across fits</h2>'
        f"<figure>{img}<figcaption>Err (Eq. 12) = 1/3 \u03a3<sub>RGB</sub> "
        "(1/N) \u03a3<sub>P</sub> |f<sub>r,m</sub> \u2212 f<sub>r,e</sub>| / "
        "max(f<sub>r,m</sub>) per fit, grouped by data subset and coloured by "
        f"{esc(coloured_by)}, as in the paper's Fig. 12"
        f"{' (logarithmic axis: the errors span more than a decade)' if log_axis else ''}."
        "</figcaption></figure></section>"
    )


def fit_section(
    i: int,
    e: FitEntry,
    s: Mapping[str, Any],
    render: Any,
    page: Page,
    channels: str | Sequence[str],
    quantity: plots.Quantity,
) -> str:
    parts = [
        f'<section class="fit" id="fit-{i}"><h2>Fit {i}: {esc(e.label)}</h2>',
        f"<p class=sub>{esc(_model_title(e.material))}</p>",
        '<div class="cols">',
        _facts(e, s),
        _param_table(e.material),
        _channel_scores(s),
        color_scores_html(e.material, e.table),
        "</div>",
        uncertainty_html(e.material.provenance),
        selection_html(e.material.provenance),
        smoothness_html(e.material.provenance),
    ]
    fig, _ = plots.plot_slices(
        e.table,
        e.material,
        channels=channels,
        quantity=quantity,
        ncols=SLICE_COLUMNS,
        labels=["fit"],  # the title names it
        title=f"{e.label} \u2014 measured against fitted ({e.table.channels})",
    )
    parts.append(
        f'<figure class="wide">{page.img(figure_png(fig), f"slices of {e.label}", e.label)}'
        "<figcaption>Measured (points) against fitted (lines) in-plane f<sub>r</sub> "
        f"(Eq. 7, 1/sr), channel {esc(_channel_text(channels))}, one panel per capture "
        "(paper Figs. 6, 8, 10).</figcaption></figure>"
    )
    parts.append(color_figure_html(e.material, e.table, e.label, page))
    parts.append(_extra_figures(e, render, page))
    parts.append("</section>")
    return "\n".join(parts)


def _channel_text(channels: str | Sequence[str]) -> str:
    return "R, G, B" if channels == "all" else ", ".join(channels)


def _facts(e: FitEntry, s: Mapping[str, Any]) -> str:
    info = e.info
    rows = [
        ("Sample", e.sample or "\u2013"),
        ("Data subset", e.subset),
        ("Fitted on metric", _metric_name(info.get("metric"))),
        ("Optimiser", info.get("optimizer") or "\u2013"),
        ("Seed", info.get("seed", "\u2013")),
        ("Final cost", num(info.get("cost"))),
        ("Generations / iterations", info.get("nit", "\u2013")),
        ("Cost evaluations", info.get("nfev", "\u2013")),
        ("Fit time", f"{num(info['time_s'], 3)} s" if "time_s" in info else "\u2013"),
        ("Channels", _channels_text(e)),
        ("Samples scored", s.get("n_samples", len(e.table))),
        ("Sample weights", _weights_text(e.table)),
    ]
    body = "".join(f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in rows)
    return f'<table class="facts"><caption>How it was fitted</caption>{body}</table>'


def _channels_text(e: FitEntry) -> str:
    """What R, G, B mean: the material's channel space, and the table's when it differs."""
    mat, tab = e.material.channels, e.table.channels
    if mat == tab:
        return mat
    return f"material {mat}, sample table {tab} (scored against each other as they are)"


def _weights_text(table: SampleTable) -> str:
    """How the scores weight the samples: equally, or by the table's weight column."""
    if table.weight is None:
        return "equal (paper Eqs. 8, 9, 12)"
    w = table.weight[table.mask]
    w = w[w > 0]
    if w.size == 0 or np.ptp(w) == 0:
        return "equal (paper Eqs. 8, 9, 12)"
    decades = math.log10(float(w.max()) / float(w.min()))
    return f"weighted: {w.min():.3g} to {w.max():.3g} ({decades:.1f} decades)"


def _param_table(material: Material) -> str:
    rows = []
    for p in material.model.parameters:
        v = material.params.get(p.name)
        if v is None:
            continue
        vals = (
            "".join(f'<td class="n">{num(c, 5)}</td>' for c in v)
            if p.per_channel
            else f'<td class="n" colspan="3">{num(v, 5)}</td>'
        )
        rows.append(
            f'<tr><th title="{esc(p.description)}">{esc(p.name)}</th>{vals}'
            f"<td>{esc(p.unit or DASH)}</td></tr>"
        )
    if not rows:
        src = material.source or material.name
        return f'<p class="facts">Neural BRDF <b>{esc(src)}</b>: no analytic parameters.</p>'
    return (
        '<table class="params"><caption>Parameters</caption><thead><tr><th>name</th><th>R</th>'
        f"<th>G</th><th>B</th><th>unit</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _channel_scores(s: Mapping[str, Any]) -> str:
    per = s.get("per_channel", {})
    rows = []
    for key, eq in (("M1", "Eq. 8"), ("M2", "Eq. 9"), ("Err", "Eq. 12"), ("RMSE", "1/sr")):
        if key not in s:
            continue
        pc = per.get(key, [math.nan] * 3)
        cells = "".join(f'<td class="n">{num(v)}</td>' for v in pc)
        rows.append(
            f'<tr><th>{key} <span class="unit">{eq}</span></th>{cells}'
            f'<td class="n total">{num(s[key])}</td></tr>'
        )
    return (
        '<table class="scores"><caption>Goodness of fit</caption><thead><tr><th>metric</th>'
        "<th>R</th><th>G</th><th>B</th><th>total</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>"
    )


def _extra_figures(e: FitEntry, render: Any, page: Page) -> str:
    figs = []
    history = plots.history_of(e.history) if e.history is not None else None
    history = history or plots.history_of(e.material)
    if history:
        fig, _ = plots.plot_convergence(history, title=f"Convergence: {e.label}")
        figs.append(
            f"<figure>{page.img(figure_png(fig), f'convergence of {e.label}', 'conv')}"
            "<figcaption>Best and mean cost per generation.</figcaption></figure>"
        )
    if isinstance(render, tuple):
        png, caption = render
        figs.append(
            f"<figure>{page.img(png, f'render of {e.label}', 'render', 'render')}"
            f"<figcaption>{esc(caption)}</figcaption></figure>"
        )
    for im in e.images:
        figs.append(
            f"<figure>{page.img(im.data(), im.caption, im.caption)}"
            f"<figcaption>{esc(im.caption)}</figcaption></figure>"
        )
    notes = []
    if not history:
        notes.append("No optimisation history was recorded for this material.")
    if isinstance(render, str):
        notes.append(render[:1].upper() + render[1:] + ".")
    note = "".join(f"<p class=note>{esc(n)}</p>" for n in notes)
    return (f'<div class="figs">{"".join(figs)}</div>' if figs else "") + note


def definitions_section() -> str:
    return """<section id="definitions"><h2>Definitions</h2><dl>
<dt>f<sub>r</sub> (Eq. 7), 1/sr</dt><dd>BRDF from the sample and reference-white radiances:
f<sub>r</sub> = &rho;<sub>white</sub> L<sub>sample</sub> / (&pi; L<sub>white</sub>),
&rho;<sub>white</sub> = 0.7866 (Munsell N9).</dd>
<dt>M1 (Eq. 8), 1/sr</dt><dd>&Sigma;<sub>RGB</sub> &radic;( (1/P) &Sigma;<sub>P</sub>
[f<sub>r,m</sub> cos &theta;<sub>i</sub> &minus; f<sub>r,e</sub> cos &theta;<sub>i</sub>]&sup2; ):
RMS difference of cosine-weighted BRDF, summed over the three channels.</dd>
<dt>M2 (Eq. 9), dimensionless</dt><dd>&Sigma;<sub>RGB</sub> &radic;( (1/P) &Sigma;<sub>P</sub>
[ln(1 + f<sub>r,m</sub> cos &theta;<sub>i</sub>) &minus; ln(1 + f<sub>r,e</sub> cos
&theta;<sub>i</sub>)]&sup2; ), the log metric of L&ouml;w et al.</dd>
<dt>Err (Eq. 12), dimensionless</dt><dd>1/3 &Sigma;<sub>RGB</sub> (1/N) &Sigma;<sub>P</sub>
|f<sub>r,m</sub> &minus; f<sub>r,e</sub>| / max(f<sub>r,m</sub>): mean absolute error relative
to the channel's peak measured value (0.05 = 5 % of the peak).</dd>
<dt>Angles</dt><dd>&theta;<sub>i</sub>: light from the normal; &theta;<sub>r</sub>: viewer
from the normal, signed, positive on the far side from the light (mirror &theta;<sub>r</sub> =
&theta;<sub>i</sub>); in the slice plots the sign is taken once per capture, against the side
of its lamp, so a cylinder capture reads as one curve (the tables sign each row against its
own light; the two agree wherever the lamp is on its usual side). &theta;<sub>L</sub>: the
lamp's direction of a rig capture (0&deg; = lamp beside the camera, retro-reflection);
goniometer tables (MERL, GCMS) have sweeps instead, named by their fixed
&theta;<sub>i</sub>.</dd></dl>
<p class=note>With sample weights, the means (1/P) are weighted means; invalid rows are not
scored.</p></section>"""
