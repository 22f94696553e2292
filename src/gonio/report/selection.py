"""The report's model-selection block: what ``gonio select`` recorded in a material's
provenance (``selection``, :mod:`gonio.fit.selection`), as a table of held-out captures."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..fit.selection import SPREAD_FLAG, beyond_reach
from .page import esc as _e

__all__ = ["selection_html"]


def _cell(v: float | None, colour: bool) -> str:
    if v is None:
        return "<td>\u2013</td>"
    return f'<td class="n">{v:.2f}</td>' if colour else f'<td class="n">{v:.3g}</td>'


def selection_html(provenance: Mapping[str, Any]) -> str:
    """The ranked held-out figures per model and capture (empty without a selection)."""
    sel = provenance.get("selection") or {}
    scores = sel.get("scores") or []
    if not scores:
        return ""
    colour = sel.get("judged_by") == "dE00"
    keys = next(([c["theta_l"] for c in s["captures"]] for s in scores if s.get("captures")), [])
    head = "".join(f"<th>without {k:g}°</th>" for k in keys)
    rows = []
    for s in scores:
        by_key = {c["theta_l"]: c for c in s.get("captures", [])}
        cells = "".join(
            _cell((by_key.get(k) or {}).get("dE00_mean" if colour else "m2"), colour) for k in keys
        )
        tail = (
            f"<td colspan=2>{_e(s['error'])}</td>"
            if s.get("error")
            else _cell(s.get("worst"), colour) + _cell(s.get("mean"), colour)
        )
        mark = " (chosen)" if s["model"] == sel.get("best") else ""
        rows.append(f"<tr><th>{_e(s['model'])}{mark}</th>{cells}{tail}</tr>")
    what = "mean ΔE00 of 4° bins" if colour else "M2"
    notes = "".join(f"<p class=note>{_e(n)}</p>" for n in sel.get("notes") or [])
    spread = sel.get("spread") or {}
    if spread.get("dE00"):
        cells = ", ".join(
            f"{_e(g)} {v:.2f}" for g, v in zip(spread["geometries"], spread["dE00"], strict=True)
        )
        notes += (
            f"<p class=note>ΔE00 between the predictions of {_e(', '.join(spread['models']))} "
            f"(Eq. SEL.2; above {SPREAD_FLAG:g} the data do not decide the colour): {cells}</p>"
        )
        beyond = beyond_reach(spread)
        if beyond:
            notes += (
                f"<p class=note>Beyond the data's reach: {_e(', '.join(beyond))}; there every "
                "model's colour is its own extrapolation, however closely the models agree.</p>"
            )
    return (
        f'<table class="params"><caption>Model selection: each model fitted without one '
        f"capture, {what} on it (Eq. SEL.1; rule: {_e(sel.get('rule', ''))})</caption>"
        f"<thead><tr><th>model</th>{head}<th>worst</th><th>mean</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>{notes}"
    )
