"""Plot and report commands: ``gonio plot``, ``gonio report``."""

from __future__ import annotations

from pathlib import Path

import typer

from ..atomic import check_outputs, table_files
from ..errors import GonioError
from .common import TABLE_SUFFIXES, console, guarded, print_json

QUANTITIES = ("fr", "fr_cos")


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise GonioError(f"{out}: exists and is not a folder")
    if not out.parent.is_dir():
        raise GonioError(f"{out}: parent folder {out.parent} does not exist")


def _check_table_path(path: str) -> None:
    if Path(path).suffix.lower() not in TABLE_SUFFIXES:
        raise GonioError(
            f"{path}: the last argument must be the sample table "
            f"({', '.join(TABLE_SUFFIXES)}), not {Path(path).suffix or 'a file without suffix'}"
        )


def _channels(text: str) -> str | list[str]:
    t = text.strip()
    if t.lower() == "all":
        return "all"
    return [c for c in t.upper().replace(",", "") if c != " "]


def _quantity(text: str) -> str:
    if text not in QUANTITIES:
        raise GonioError(f"--quantity {text!r}: use one of {', '.join(QUANTITIES)}")
    return text


def _formats(text: str) -> list[str]:
    out = [f.strip().lower().lstrip(".") for f in text.split(",") if f.strip()]
    bad = [f for f in out if f not in ("png", "svg", "pdf")]
    if bad or not out:
        raise GonioError(f"--format {text!r}: use a comma-separated list of png, svg, pdf")
    return out


@guarded
def plot_command(
    material: str = typer.Argument(..., help="Material JSON (or nbrdf:NAME)."),
    table: str = typer.Argument(..., help="Sample table (.csv, .parquet, .npz)."),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder (created if needed)."),
    channels: str = typer.Option("G", "--channels", help="R, G, B, e.g. 'G' or 'RGB', or 'all'."),
    quantity: str = typer.Option("fr", "--quantity", help="fr (1/sr) or fr_cos (fr cos θi)."),
    log_y: bool = typer.Option(False, "--log", help="Logarithmic fr axis."),
    formats: str = typer.Option("png,svg", "--format", help="Figure formats: png,svg,pdf."),
    bands: bool = typer.Option(
        True,
        "--bands/--no-bands",
        help="Shade the fit's confidence band (delta method; 95 % by default).",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the written files as JSON."),
) -> None:
    """Measured against fitted in-plane curves (paper Figs. 6, 8, 10), with the fit's
    confidence band where its provenance holds one, GA convergence and the parameter table,
    as PNG and SVG in OUT."""
    from ..material import load_material
    from ..report.plots import (
        history_of,
        plot_convergence,
        plot_parameters,
        plot_slices,
        save_figure,
    )
    from ..samples import read_table

    _check_out_dir(out)
    _check_table_path(table)
    fmts, q, chans = _formats(formats), _quantity(quantity), _channels(channels)
    mat = load_material(material)
    stem = _stem(mat.name)
    planned = [
        out / f"{kind}-{stem}.{fmt}"
        for kind in ("slices", "convergence", "parameters")
        for fmt in fmts
    ]
    check_outputs([material, *table_files(table)], planned, creates_folders=True)
    tbl = read_table(table)
    from .color import warn_channels

    warn_channels([mat], tbl)
    fig, _ = plot_slices(
        tbl, mat, channels=chans, quantity=q, yscale="log" if log_y else "linear", bands=bands
    )
    figures = [(f"slices-{stem}", fig)]
    history = history_of(mat)
    if history is not None:
        figures.append((f"convergence-{stem}", plot_convergence(history, title=mat.name)[0]))
    if mat.params:  # analytic models (a neural BRDF has no parameters to tabulate)
        figures.append((f"parameters-{stem}", plot_parameters(mat)[0]))
    out.mkdir(exist_ok=True)
    written = [str(p) for name, f in figures for p in save_figure(f, out / name, fmts)]
    if json_out:
        print_json({"files": written, "history": history is not None})
        return
    for p in written:
        console.print(p, highlight=False)
    if history is None:
        console.print("note: the material has no optimisation history; no convergence plot")


def _stem(name: str) -> str:
    keep = "".join(c if c.isalnum() or c in "-_." else "-" for c in name)
    return keep.strip("-.") or "material"


@guarded
def report_command(
    paths: list[str] = typer.Argument(
        ..., help="MATERIAL.json [MATERIAL2.json ...] TABLE.csv (the table last)."
    ),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder; writes OUT/index.html."),
    title: str = typer.Option("gonio fit report", "--title", help="Report title."),
    sample: str = typer.Option("", "--sample", help="Sample name shown for every fit."),
    subset: str = typer.Option("", "--subset", help="Data subset label (default: from table)."),
    channels: str = typer.Option("G", "--channels", help="Channels of the slice plots."),
    quantity: str = typer.Option("fr", "--quantity", help="fr (1/sr) or fr_cos."),
    render: bool | None = typer.Option(
        None, "--render/--no-render", help="Render each material (default: when Mitsuba can)."
    ),
    scene: str = typer.Option("sphere", "--scene", help="Render scene."),
    size: int = typer.Option(256, "--size", help="Render size in pixels."),
    spp: int = typer.Option(32, "--spp", help="Render samples per pixel."),
    embed: bool = typer.Option(
        True, "--embed/--images-beside", help="Images inside index.html, or in index_files/."
    ),
    viewer: bool = typer.Option(
        False, "--viewer", help="Add multi-angle swatches and a WebGL2 viewer (inline script)."
    ),
) -> None:
    """An offline HTML report: summary of fits (M1, M2, Err), plots, renders, provenance."""
    from ..material import load_material
    from ..report.html import FitEntry, RenderOptions, write_report
    from ..samples import read_table

    if len(paths) < 2:
        raise GonioError("give at least one material and then the sample table")
    _check_out_dir(out)
    *material_paths, table_path = paths
    _check_table_path(table_path)
    q, chans = _quantity(quantity), _channels(channels)
    inputs = [*material_paths, *table_files(table_path)]
    check_outputs(inputs, [out / "index.html"], creates_folders=True)
    assets = (out / "index_files").resolve()
    for p in inputs:
        if not str(p).startswith("nbrdf:") and assets in Path(p).resolve().parents:
            raise GonioError(f"{p}: an input inside {out / 'index_files'} would be overwritten")
    materials = [load_material(p) for p in material_paths]
    tbl = read_table(table_path)
    from .color import warn_channels

    warn_channels(materials, tbl)
    entries = [
        FitEntry(m, tbl, sample=sample, subset=subset, material_path=p, table_path=table_path)
        for m, p in zip(materials, material_paths, strict=True)
    ]
    target = write_report(
        entries,
        out_dir=out,
        title=title,
        channels=chans,
        quantity=q,  # type: ignore[arg-type]
        render=render,
        render_options=RenderOptions(scene=scene, size=size, spp=spp),
        embed=embed,
        viewer=viewer,
    )
    console.print(str(target), highlight=False)


def register(app: typer.Typer) -> None:
    app.command("plot")(plot_command)
    app.command("report")(report_command)
