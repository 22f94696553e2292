"""ΔE00 of a study's fits at the ASTM E2194 geometries, against each sample's truth material.

One definition, the one of ``benchmarks/bench_goniochromatic.py``: the fitted material and the
truth (the material a simulated or neural sample was made from: ``reference``, else the
``simulate`` / ``nbrdf`` material) are both evaluated exactly at each geometry
(:func:`gonio.color.material_colors`: ``beta = pi fr`` to CIELAB in each one's channel space)
and compared by CIEDE2000 (:func:`gonio.color.compare_colors`). The fit never saw the truth at
these geometries: each cell is a prediction.

Coverage, from the data the fit saw (its fitted subset), in the isotropic half/difference
plane ``(theta_h, theta_d)`` (:mod:`gonio.color.tables`):

* ``extrapolated``: outside the convex hull of the samples' ``(theta_h, theta_d)``;
* ``measured``: inside, and a sample lies within ``tolerance_deg`` of the geometry
  (:func:`gonio.color.tables.table_colors` reaches it);
* ``interpolated``: inside, with no sample that near (between two captures).

The paper's captures (theta_L = 0, -20, -30, -40) have ``theta_d ~ |theta_L| / 2 <= 20`` deg
(21.2 deg at the rim of the measured -40 capture, the lamp and camera being 1 m away), so
45as-15, 45as15, 45as25 and 45as45 (theta_d 52.5, 37.5, 32.5, 22.5) are extrapolated, even
45as45, whose nearest sample is within the 2 deg of ``table_colors``; 45as75 (7.5) lies
between two captures; 45as110 (10) is on the theta_L = -20 capture.

Samples without a truth (measured tables, real rigs) get no per-angle columns.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..color.tables import DEFAULT_TOLERANCE_DEG
from ..color.tables import geometry_coverage as coverage
from ..errors import GonioError

__all__ = [
    "ANGLE_COLUMNS",
    "GEOMETRIES",
    "GEOMETRY_NAMES",
    "add_angle_scores",
    "angle_scores",
    "angle_table_html",
    "coverage",
    "truth_material",
]

GEOMETRIES = "astm-e2194"
TOLERANCE_DEG = DEFAULT_TOLERANCE_DEG


def _geometry_names() -> list[str]:
    from ..color.geometry import parse_geometries

    return [g.name for g in parse_geometries(GEOMETRIES)]


GEOMETRY_NAMES = _geometry_names()
#: err_table.csv columns: ΔE00 per geometry, their mean / max, the extrapolated geometries
ANGLE_COLUMNS = [
    *(f"dE00_{n}" for n in GEOMETRY_NAMES),
    "dE00_E2194_mean",
    "dE00_E2194_max",
    "extrapolated",
]


def truth_material(spec: Any) -> Any | None:
    """The material a study sample was made from (``None``: measured data, no truth)."""
    from ..material import load_material
    from .data import material_spec

    ref = spec.reference or material_spec(spec)
    return load_material(ref) if ref else None


def angle_scores(material: Any, truth: Any, table: Any) -> dict[str, Any] | None:
    """ΔE00 of ``material`` against ``truth`` at each E2194 geometry and each one's coverage
    by ``table`` (the fitted data); ``None`` when a side's channels have no colour."""
    from ..color import compare_colors, material_colors

    try:
        ref = material_colors(truth, GEOMETRIES)
        fit = material_colors(material, GEOMETRIES)
    except GonioError:
        return None
    de = compare_colors(ref, fit).de00
    return {
        "geometries": list(GEOMETRY_NAMES),
        "dE00": [float(v) for v in de],
        "coverage": coverage(table),
    }


def add_angle_scores(
    study: Any, out: Path, rows: Sequence[MutableMapping[str, Any]], materials: Mapping[str, Any]
) -> None:
    """Fill the :data:`ANGLE_COLUMNS` of each row whose sample has a truth (in place).

    ``materials``: job name -> fitted :class:`~gonio.material.Material`.
    """
    from .data import sample_table, subset_table

    truths: dict[str, Any] = {}
    tables: dict[tuple[str, str], Any] = {}
    for r in rows:
        spec = study.samples[r["sample"]]
        if r["sample"] not in truths:
            truths[r["sample"]] = truth_material(spec)
        truth = truths[r["sample"]]
        if truth is None:
            continue
        key = (r["sample"], r["subset"])
        if key not in tables:
            sub = study.subsets[r["subset"]]
            table = sample_table(spec, sub.data, out, lambda _m: None)
            tables[key] = subset_table(table, sub, r["sample"])
        s = angle_scores(materials[r["job"]], truth, tables[key])
        if s is None:
            continue
        de = np.asarray(s["dE00"])
        for name, v in zip(GEOMETRY_NAMES, de, strict=True):
            r[f"dE00_{name}"] = float(v)
        r["dE00_E2194_mean"], r["dE00_E2194_max"] = float(de.mean()), float(de.max())
        r["extrapolated"] = " ".join(
            n for n, c in zip(GEOMETRY_NAMES, s["coverage"], strict=True) if c == "extrapolated"
        )
        r["coverage"] = s["coverage"]  # not a CSV column: for the report and the terminal


def angle_table_html(rows: Sequence[Mapping[str, Any]]) -> str:
    """The report's section: ΔE00 per E2194 geometry beside M1/M2/Err, one row per fit;
    extrapolated cells marked (``""`` when no row has per-angle values)."""
    from ..report.page import esc, num

    shown = [r for r in rows if r.get("dE00_E2194_mean") is not None]
    if not shown:
        return ""
    head = "".join(
        f"<th>{esc(h)}</th>"
        for h in ("sample", "model", "metric", "subset", "optimizer", "M1", "M2", "Err",
                  "\u0394E00 per sample (mean)", *GEOMETRY_NAMES, "mean", "max")
    )  # fmt: skip
    body = []
    for r in shown:
        cells = [esc(r[k]) for k in ("sample", "model", "metric", "subset", "optimizer")]
        tds = [f"<td>{c}</td>" for c in cells]
        tds += [f'<td class="n">{num(r[k])}</td>' for k in ("M1", "M2", "Err")]
        tds.append(f'<td class="n">{num(r.get("dE00_mean"))}</td>')
        for name, cov in zip(GEOMETRY_NAMES, r["coverage"], strict=True):
            mark = {"extrapolated": "*", "interpolated": "+"}.get(cov, "")
            tds.append(f'<td class="n {esc(cov)}">{r[f"dE00_{name}"]:.2f}{mark}</td>')
        tds += [f'<td class="n">{r[k]:.2f}</td>' for k in ("dE00_E2194_mean", "dE00_E2194_max")]
        body.append("<tr>" + "".join(tds) + "</tr>")
    note = (
        "<p class=note>CIEDE2000 of each fitted material against the sample's truth material "
        "(the one its data were made from), both evaluated exactly at the ASTM E2194 "
        "geometries (45\u00b0 incidence, aspecular \u221215\u2026110\u00b0): predictions, no "
        "sample of the fit is there. * extrapolated: outside the fitted data's "
        "(\u03b8h, \u03b8d) coverage (the paper's captures reach \u03b8d \u2264 20\u00b0); "
        "+ interpolated between captures; unmarked: data within "
        f"{TOLERANCE_DEG:g}\u00b0. Column extrapolated of err_table.csv lists them.</p>"
    )
    return (
        '<section id="angles"><h2>\u0394E00 per ASTM E2194 geometry, against the truth</h2>'
        f'<div class="scroll"><table class="summary"><thead><tr>{head}</tr></thead><tbody>'
        f"{''.join(body)}</tbody></table></div>{note}</section>"
    )
