"""The export report: fidelity of every target, multi-angle swatches and the WebGL viewer.

:func:`write_export_report` writes ``DIR/index.html`` after ``gonio export --all``: one
self-contained page (no network). The fidelity table gives, per target, M1, M2 and Err of the
material *read back from the written file* against the data (Eqs. 8, 9, 12), next to the
source model's own, and ΔE00 (CIEDE2000) against the source material at each ASTM E2194
geometry; a sentence per target says what it could not hold.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from .page import document, esc, num
from .viewer import VIEWER_CSS, swatch_strip, viewer_section

__all__ = ["fidelity_table", "write_export_report"]


def fidelity_table(results: Sequence[Any]) -> str:
    """The comparison table of :func:`gonio.export.export_all` results (``TargetResult``)."""
    if not results:
        raise GonioError("export report: no targets")
    geos = list(results[0].de00)
    head = ["target", "file", "model", "M1", "M2", "Err", "source M1", "source M2", "source Err"]
    cols = "".join(f"<th>{esc(h)}</th>" for h in head)
    cols += "".join(f"<th>ΔE00 {esc(g)}</th>" for g in geos)
    rows = []
    for r in results:
        row = r.row()
        cells = [r.target.name, Path(row["file"]).name, row["model"]]
        nums = [row[k] for k in ("M1", "M2", "Err", "source_M1", "source_M2", "source_Err")]
        body = "".join(f"<td>{esc(c)}</td>" for c in cells)
        body += "".join(f"<td>{num(v)}</td>" for v in nums)
        worst = row["dE00_worst_geometry"]
        body += "".join(
            f"<td>{'<b>' if g == worst else ''}{r.de00[g]:.2f}{'</b>' if g == worst else ''}</td>"
            for g in geos
        )
        rows.append(f"<tr>{body}</tr>")
    notes = "".join(f"<li>{esc(r.limitation())}</li>" for r in results)
    return (
        '<div class="scroll"><table class="fidelity"><thead><tr>'
        f"{cols}</tr></thead><tbody>{''.join(rows)}</tbody></table></div>\n"
        f"<p>What each target could not hold:</p><ul>{notes}</ul>"
    )


def write_export_report(
    source: Material,
    results: Sequence[Any],
    out_dir: str | os.PathLike[str],
    *,
    title: str | None = None,
    skipped: Mapping[str, str] | None = None,
) -> Path:
    """Write ``out_dir/index.html`` (``out_dir`` must exist) and return its path;
    ``skipped``: the targets that could not hold the material, with why
    (:func:`gonio.export.targets.unsupported_targets`)."""
    out = Path(out_dir)
    if not out.is_dir():
        raise GonioError(f"{out}: not a folder")
    title = title or f"gonio export of {source.name}"
    fitted = [(f"{r.target.name}: {r.material.model.name}", r.material) for r in results]
    shown = [(f"source: {source.name} ({source.model.name})", source)]
    seen: set[str] = set()
    for label, m in fitted:  # targets sharing one fit (glTF and OpenPBR) once
        if m.model.name != source.model.name and m.model.name not in seen:
            seen.add(m.model.name)
            shown.append((label, m))
    body = "\n".join(
        [
            VIEWER_CSS,
            f"<header><h1>{esc(title)}</h1></header>",
            "<section><h2>Fidelity of each target</h2>",
            "<p>M1, M2 and Err of the material read back from each written file against the "
            "data (the source's data table, or dense samples of the source material); ΔE00 "
            "against the source material at the ASTM E2194 geometries (bold: the worst).</p>",
            fidelity_table(results),
            _skipped_note(skipped or {}),
            "</section>",
            "<section><h2>Multi-angle colour (ASTM E2194)</h2>",
            "<p>Radiance factor β = π fr at each geometry as a colour patch (linear sRGB, "
            "clipped) and its L*, a*, b*.</p>",
            swatch_strip([(f"source: {source.name}", source), *fitted]),
            "</section>",
            viewer_section(shown, "Interactive viewer: source and fits side by side"),
        ]
    )
    target = out / "index.html"
    with atomic_write(target, "w", encoding="utf-8") as fh:
        fh.write(document(title, body))
    return target


def _skipped_note(skipped: Mapping[str, str]) -> str:
    """The targets not written, each with why."""
    if not skipped:
        return ""
    items = "".join(f"<li>{esc(name)}: {esc(why)}</li>" for name, why in skipped.items())
    return f"<p>Not exported (the target cannot hold this model):</p><ul>{items}</ul>"
