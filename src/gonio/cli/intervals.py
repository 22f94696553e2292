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
    """Which E2194 (and E2539 15°) geometries lie beyond or between the fitted data, and a
    table's cells without data."""
    from ..color.tables import e2539_reach, measurement_advice

    cov = provenance.get("coverage") or {}
    if not cov:
        return
    beyond = cov.get("extrapolated_geometries") or []
    between = [n for n, c in (cov.get("astm-e2194") or {}).items() if c == "interpolated"]
    text = "  E2194 geometries beyond the fitted data's (θh, θd) reach (extrapolated): "
    text += ", ".join(beyond) if beyond else "none"
    if between:
        text += f"; between sweeps or captures: {', '.join(between)}"
    out.print(text, highlight=False)
    if beyond:
        out.print(f"  {measurement_advice(beyond)}", highlight=False)
    if e2539 := e2539_reach(cov):
        out.print(f"  {e2539}", highlight=False)
    if "table_cells" in cov:
        n, k = cov["table_cells"], cov["table_cells_with_data"]
        out.print(
            f"  colour table: {k} of {n} cells have data; the other {n - k} are set by the "
            "smoothness penalty alone (extrapolated; list in provenance.coverage)",
            highlight=False,
        )


def _interval_text(p: Mapping[str, Any]) -> str:
    if not p:
        return "\u2013"
    if not p.get("identified", True):
        return "not identified"
    text = f"[{p['lower']:.4g}, {p['upper']:.4g}]"
    return text + (" at bound" if p.get("at_bound") else "")


def print_warnings(provenance: Mapping[str, Any]) -> None:
    """Each warning of the fit on one line on stderr."""
    for w in provenance.get("warnings", []):
        err_console.print(f"gonio: warning: {w}", highlight=False, soft_wrap=True, markup=False)
