"""An offline HTML report of one or many fits: summary table, plots, renders, provenance.

:func:`write_report` writes ``DIR/index.html``: one self-contained page (inline CSS, images as
``data:`` URIs by default, or PNG files in ``DIR/index_files/``), no script, no network. It
takes a list of *fit entries* -- each a material, the sample table it is judged against, a
label, the data subset and the sample it belongs to -- so one report can hold a whole study.
M1, M2 and Err come from :func:`gonio.metrics.score` (Eqs. 8, 9, 12); renders from
:mod:`gonio.render` when Mitsuba is there.

The page is built by :mod:`.entries` (what a fit entry is), :mod:`.sections` (the fits),
:mod:`.provenance` (files, metadata, versions) and :mod:`.page` (HTML shell, images).
"""

from __future__ import annotations

import io
import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from ..samples import SampleTable
from . import plots
from .entries import FitEntry, ReportImage, as_entries
from .page import Page, document, figure_png
from .provenance import provenance_section
from .sections import (
    definitions_section,
    err_chart_section,
    fit_section,
    header_section,
    summary_section,
)

__all__ = ["FitEntry", "RenderOptions", "ReportImage", "as_entries", "figure_png", "write_report"]

log = logging.getLogger("gonio")


def _render_png(material: Material, scene: str, size: int, spp: int) -> bytes:
    """A Mitsuba 3 render of ``material`` (gonio.render) as sRGB PNG bytes."""
    from PIL import Image

    from ..render.images import render_materials, to_srgb8

    result = render_materials([material], scene=scene, spp=spp, size=size)
    buf = io.BytesIO()
    Image.fromarray(to_srgb8(result.images[0])).save(buf, format="PNG")
    return buf.getvalue()


def _renders(entries: Sequence[FitEntry], render: bool | None, opts: RenderOptions) -> list[Any]:
    """One render ``(PNG bytes, caption)``, the reason there is none (a string), or None when
    no render was asked for (the page then says nothing: a study brings its own renders)."""
    if render is False:
        return [None] * len(entries)
    out: list[Any] = []
    for e in entries:
        try:
            png = _render_png(e.material, opts.scene, opts.size, opts.spp)
            out.append(
                (png, f"Mitsuba 3 render ({opts.scene} scene, {opts.size} px, {opts.spp} spp).")
            )
        except GonioError as exc:
            if render:
                raise GonioError(f"cannot render {e.label!r}: {exc}") from None
            out.append(f"no render: {exc}")
        except Exception as exc:  # Mitsuba/Dr.Jit missing or failing: the report goes on
            if render:
                raise GonioError(f"cannot render {e.label!r}: {exc}") from None
            log.warning("report: no render of %s (%s)", e.label, exc)
            out.append(f"no render ({type(exc).__name__}: {exc})")
    return out


@dataclass(frozen=True)
class RenderOptions:
    """Scene, image size (pixels) and samples per pixel of the report's renders."""

    scene: str = "sphere"
    size: int = 256
    spp: int = 32


# ---------------------------------------------------------------------- scores
def _scores(entry: FitEntry) -> dict[str, Any]:
    """M1/M2/Err (given or recomputed) and the per-sample ΔE00 mean/max (``None`` without
    colour) of one fit against its table; given ``dE00_mean`` (the study's) is kept."""
    from ..color.evaluation import color_summary
    from ..metrics import score

    s = dict(entry.scores) if entry.scores is not None else score(entry.material, entry.table)
    if "dE00_mean" not in s:
        s.update(color_summary(entry.material, entry.table) or {"dE00_mean": None})
    return s


# ---------------------------------------------------------------------- public API
def write_report(
    fits: Iterable[Any],
    table: SampleTable | None = None,
    out_dir: str | os.PathLike[str] = "report",
    *,
    title: str = "gonio fit report",
    channels: str | Sequence[str] = "G",
    quantity: plots.Quantity = "fr",
    render: bool | None = False,
    render_options: RenderOptions | None = None,
    embed: bool = True,
    table_path: str | None = None,
    inputs: Sequence[str | os.PathLike[str]] = (),
    notes: Sequence[str] = (),
    generated: datetime | None = None,
    viewer: bool = False,
    sections: Sequence[str] = (),
) -> Path:
    """Write ``out_dir/index.html`` for the given fits and return its path.

    ``fits``: see :func:`as_entries` (materials judged against ``table``, FitResults,
    ``(material, table)`` pairs, mappings or :class:`FitEntry` objects). ``render``: ``True``
    renders every material (error if it cannot), ``None`` renders when :mod:`gonio.render`
    can, ``False`` (default) skips renders; ``render_options`` sets the scene, size and spp.
    ``embed`` puts images in the page as ``data:``
    URIs; otherwise they are written to ``out_dir/index_files/``. ``inputs`` lists files to
    record (size, SHA-256) under provenance. ``viewer`` adds the multi-angle swatches and the
    WebGL2 viewer of :mod:`gonio.report.viewer` (an inline script; still no network).
    ``sections``: HTML fragments placed after the summary (e.g. the study's ΔE00 per angle).
    ``out_dir`` is created if its parent exists; ``index.html`` is written last and atomically.
    """
    out = _check_dir(Path(out_dir))
    entries = as_entries(fits, table, table_path)
    scores = [_scores(e) for e in entries]
    opts = render_options or RenderOptions()
    if render is not False:
        _check_render_options(opts)
    renders = _renders(entries, render, opts)
    page = Page(out, embed)
    body = [
        header_section(title, entries, generated),
        summary_section(entries, scores),
        *sections,
        err_chart_section(entries, scores, page),
    ]
    body += [
        fit_section(i, e, s, r, page, channels, quantity)
        for i, (e, s, r) in enumerate(zip(entries, scores, renders, strict=True), start=1)
    ]
    if viewer:
        from .viewer import viewer_block

        body.append(viewer_block([(e.label, e.material) for e in entries]))
    body += [definitions_section(), provenance_section(entries, inputs, notes)]
    text = document(title, "\n".join(b for b in body if b))
    out.mkdir(exist_ok=True)
    page.flush()
    target = out / "index.html"
    with atomic_write(target, "w", encoding="utf-8") as fh:
        fh.write(text)
    return target


def _check_render_options(opts: RenderOptions) -> None:
    try:
        from ..render.scenes import check_size_spp, get_scene
    except ImportError:  # no renderer: _renders says so per entry
        return
    get_scene(opts.scene)
    check_size_spp(opts.size, opts.spp)


def _check_dir(out: Path) -> Path:
    """The report folder: it may exist; if not, its parent must (created when writing)."""
    if out.exists() and not out.is_dir():
        raise GonioError(f"{out}: exists and is not a folder")
    if not out.parent.is_dir():
        raise GonioError(f"{out}: parent folder {out.parent} does not exist")
    return out
