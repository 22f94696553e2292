"""The report's model-selection blocks: what ``gonio select`` recorded in a material's
provenance (``selection``, :mod:`gonio.fit.selection`) and what a ``--smoothness auto`` fit
recorded (``table_fit.smoothness_choice``, Eq. CT.7), as tables of held-out captures."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..fit.selection import SPREAD_FLAG, beyond_reach
from .page import esc as _e

__all__ = ["selection_html", "smoothness_html"]


def _cell(v: float | None, colour: bool) -> str:
    if v is None:
        return "<td>\u2013</td>"
    return f'<td class="n">{v:.2f}</td>' if colour else f'<td class="n">{v:.3g}</td>'


def _capture_keys(scores: list[Any]) -> list[float]:
    """The held-out captures' keys (deg), from the first recorded score that has them."""
    return next(([c["theta_l"] for c in s["captures"]] for s in scores if s.get("captures")), [])


def _score_cells(score: Mapping[str, Any], keys: list[float], colour: bool) -> str:
    """A recorded score's held-out captures (in ``keys`` order), then its worst and mean (or
    its error across both)."""
    by_key = {c["theta_l"]: c for c in score.get("captures", [])}
    field = "dE00_mean" if colour else "m2"
    cells = "".join(_cell((by_key.get(k) or {}).get(field), colour) for k in keys)
    if score.get("error"):
        return cells + f"<td colspan=2>{_e(score['error'])}</td>"
    return cells + _cell(score.get("worst"), colour) + _cell(score.get("mean"), colour)


def selection_html(provenance: Mapping[str, Any]) -> str:
    """The ranked held-out figures per model and capture (empty without a selection)."""
    sel = provenance.get("selection") or {}
    scores = sel.get("scores") or []
    if not scores:
        return ""
    colour = sel.get("judged_by") == "dE00"
    keys = _capture_keys(scores)
    head = "".join(f"<th>without {k:g}°</th>" for k in keys)
    lams = any(s.get("smoothness") is not None for s in scores)
    rows = []
    for s in scores:
        cells = _score_cells(s, keys, colour)
        mark = " (chosen)" if s["model"] == sel.get("best") else ""
        lam = _lambda_cell(s.get("smoothness")) if lams else ""
        rows.append(f"<tr><th>{_e(s['model'])}{mark}</th>{lam}{cells}</tr>")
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
        f"<thead><tr><th>model</th>{'<th>lambda</th>' if lams else ''}{head}<th>worst</th>"
        f"<th>mean</th></tr></thead><tbody>{''.join(rows)}</tbody></table>{notes}"
    )


def _lambda_cell(v: float | None) -> str:
    return "<td>\u2013</td>" if v is None else f'<td class="n">{v:g}</td>'


def smoothness_html(provenance: Mapping[str, Any]) -> str:
    """Eq. CT.7's held-out figures per lambda, the chosen one marked (empty without it)."""
    choice = (provenance.get("table_fit") or {}).get("smoothness_choice") or {}
    scores = choice.get("scores") or []
    if not scores:
        return ""
    colour = choice.get("judged_by") == "dE00"
    keys = _capture_keys(scores)
    rows = []
    for s in scores:
        cells = _score_cells(s, keys, colour)
        mark = " (chosen)" if s["smoothness"] == choice.get("smoothness") else ""
        rows.append(f"<tr><th>{s['smoothness']:g}{mark}</th>{cells}</tr>")
    what = "mean ΔE00 of 4° bins" if colour else "M2"
    head = "".join(f"<th>without {k:g}°</th>" for k in keys)
    return (
        f'<table class="params"><caption>Colour-table smoothness: the table fitted at each '
        f"lambda without one capture, {what} on it (Eq. CT.7; rule: "
        f"{_e(choice.get('rule', ''))})</caption><thead><tr><th>lambda</th>{head}<th>worst</th>"
        f"<th>mean</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )
