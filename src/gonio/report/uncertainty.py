"""The report's uncertainty block: parameter intervals, ΔE00 per geometry and the warnings.

One function, :func:`uncertainty_html`, reads what ``gonio fit`` recorded in a material's
provenance (``uncertainty``, ``bootstrap``, ``warnings``; see :mod:`gonio.fit.uncertainty`)
and returns an HTML fragment (empty when there is nothing recorded).
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from typing import Any

__all__ = ["uncertainty_html"]


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _interval(p: Mapping[str, Any] | None) -> str:
    if not p:
        return "<td>\u2013</td>"
    if not p.get("identified", True):
        return "<td>not identified</td>"
    flag = " (at bound)" if p.get("at_bound") else ""
    return f'<td class="n">[{p["lower"]:.4g}, {p["upper"]:.4g}]{flag}</td>'


def _color_rows(rec: Mapping[str, Any], label: str) -> str:
    color = rec.get("color") or {}
    if not color.get("geometries"):
        return f"<p class=note>{_e(color['note'])}</p>" if color.get("note") else ""
    cells = "".join(
        f'<tr><th>{_e(g["name"])}</th><td class="n">{g["L"]:.2f}</td><td class="n">'
        f'{g["a"]:.2f}</td><td class="n">{g["b"]:.2f}</td><td class="n">{g["dE00"]:.3g}</td></tr>'
        for g in color["geometries"]
    )
    return (
        f'<table class="params"><caption>CIELAB and ΔE00 at {rec.get("level", 0.95):.0%} '
        f"({_e(label)}, {_e(color.get('space', ''))})</caption><thead><tr><th>geometry</th>"
        f"<th>L*</th><th>a*</th><th>b*</th><th>ΔE00</th></tr></thead><tbody>{cells}</tbody>"
        "</table>"
    )


def _coverage_note(cov: Mapping[str, Any]) -> str:
    """Where the fitted data reach (:func:`gonio.color.tables.coverage_lines`), as one note."""
    from ..color.tables import coverage_lines

    lines = coverage_lines(cov)
    if not lines:
        return ""
    return f"<p class=note>{_e('. '.join(t[0].upper() + t[1:] for t in lines))}.</p>"


def uncertainty_html(provenance: Mapping[str, Any]) -> str:
    """Intervals (delta method and bootstrap), ΔE00 radii, the data's reach and warnings as an
    HTML fragment."""
    delta = provenance.get("uncertainty") or {}
    boot = provenance.get("bootstrap") or {}
    dp, bp = delta.get("parameters") or {}, boot.get("parameters") or {}
    warnings = list(provenance.get("warnings") or [])
    if not (dp or bp or warnings):
        return ""
    parts = ['<div class="cols uncertainty">']
    if dp or bp:
        head = "<th>parameter</th><th>value</th>"
        head += "<th>delta method</th>" if dp else ""
        head += f"<th>bootstrap ({boot.get('draws')} draws)</th>" if bp else ""
        rows = []
        for name in dp or bp:
            value = (dp.get(name) or bp.get(name))["value"]
            cells = _interval(dp.get(name)) if dp else ""
            cells += _interval(bp.get(name)) if bp else ""
            rows.append(f'<tr><th>{_e(name)}</th><td class="n">{value:.5g}</td>{cells}</tr>')
        level = delta.get("level") or boot.get("level") or 0.95
        scale = f", residual-variance scale {delta['scale']:.3g}" if dp else ""
        parts.append(
            f'<table class="params"><caption>{level:.0%} confidence intervals '
            f"({_e(delta.get('noise', 'bootstrap'))}{scale})</caption><thead><tr>{head}</tr>"
            f"</thead><tbody>{''.join(rows)}</tbody></table>"
        )
    for rec, label in ((delta, "delta method"), (boot, "bootstrap")):
        if rec:
            parts.append(_color_rows(rec, label))
    parts.append("</div>")
    parts.append(_coverage_note(provenance.get("coverage") or {}))
    parts += [f"<p class=note>Warning: {_e(w)}</p>" for w in warnings]
    return "\n".join(parts)
