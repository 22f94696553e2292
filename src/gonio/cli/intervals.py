"""Printing a material's confidence intervals and fit warnings (``gonio fit``, ``gonio eval``).

A helper of the command modules, not a command group itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rich.console import Console
from rich.table import Table

from .common import console, err_console

__all__ = ["print_coverage", "print_intervals", "print_warnings", "uncertainty_summary"]


def uncertainty_summary(provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The intervals, ΔE00 radii and warnings of a provenance, for ``--json`` (no covariance)."""
    out: dict[str, Any] = {}
    for key in ("uncertainty", "bootstrap"):
        rec = provenance.get(key)
        if isinstance(rec, Mapping):
            out[key] = {k: v for k, v in rec.items() if k != "cov_search"}
    out["warnings"] = list(provenance.get("warnings", []))
    return out


def print_intervals(provenance: Mapping[str, Any], out: Console = console) -> None:
    """One row per flat parameter: value, the delta-method and the bootstrap interval.

    ``out`` is stderr when the material JSON itself goes to stdout (``gonio fit`` without -o).
    """
    delta = provenance.get("uncertainty") or {}
    boot = provenance.get("bootstrap") or {}
    dp, bp = delta.get("parameters") or {}, boot.get("parameters") or {}
    if not dp and not bp:
        return
    level = delta.get("level") or boot.get("level") or 0.95
    table = Table(title=f"{level:.0%} confidence intervals", title_justify="left")
    table.add_column("parameter")
    table.add_column("value", justify="right")
    if dp:
        noise = str(delta.get("noise", "")).split(" (")[0]
        table.add_column(f"delta ({noise} noise, x{delta.get('scale', 1):.3g})")
    if bp:
        table.add_column(f"bootstrap ({boot.get('draws')} draws)")
    for name in dp or bp:
        row = [name, f"{(dp.get(name) or bp.get(name))['value']:.6g}"]
        for rec in (dp, bp):
            if rec:
                row.append(_interval_text(rec.get(name, {})))
        table.add_row(*row)
    out.print(table)
    for label, rec in (("delta", delta), ("bootstrap", boot)):
        color = rec.get("color") or {}
        if color.get("geometries"):
            radii = ", ".join(f"{g['name']} {g['dE00']:.3g}" for g in color["geometries"])
            out.print(f"  ΔE00 at {level:.0%} ({label}): {radii}", highlight=False)
        elif color.get("note"):
            out.print(f"  {color['note']}", highlight=False)


def print_coverage(provenance: Mapping[str, Any], out: Console = console) -> None:
    """Which E2194 (and E2539 15°) geometries lie beyond or between the fitted data, what to
    measure, and a table's cells without data (:func:`gonio.color.tables.coverage_lines`)."""
    from ..color.tables import coverage_lines

    for line in coverage_lines(provenance.get("coverage") or {}):
        out.print(f"  {line}", highlight=False)


def _interval_text(p: Mapping[str, Any]) -> str:
    if not p:
        return "\u2013"
    if not p.get("identified", True):
        return "not identified"
    text = f"[{p['lower']:.4g}, {p['upper']:.4g}]"
    return text + (" at bound" if p.get("at_bound") else "")


def print_warnings(provenance: Mapping[str, Any], table: Any = None) -> None:
    """Each warning of the fit on one line on stderr. With ``table`` (``gonio eval``): the
    warnings were made on the fit's own data, so they say so, and say when ``table`` holds
    other numbers (its digest differs from the fit's ``data_digest``)."""
    where = ""
    if table is not None:
        from ..samples import table_digest

        digest = provenance.get("data_digest")
        same = digest is not None and table_digest(table) == digest
        where = "(the fit's, on its own data" + ("" if same else ", not this table") + ") "
    for w in provenance.get("warnings", []):
        text = f"gonio: warning: {where}{w}"
        err_console.print(text, highlight=False, soft_wrap=True, markup=False)
