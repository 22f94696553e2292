"""``gonio export``: a material to another renderer, fitted to the target's own BRDF."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from ..errors import GonioError
from .color import CHAR_HELP, characterisation_option
from .common import console, err_console, guarded, print_json

_LEGACY = {".xml": "mitsuba", ".py": "mitsuba", ".brdf": "brdf"}


def _target_of(output: Path, to: str | None) -> str:
    if to:
        return to
    if output.suffix.lower() in _LEGACY:
        return _LEGACY[output.suffix.lower()]
    raise GonioError(
        f"{output}: say --to gltf|openpbr|usd|mitsuba-native|mitsuba|brdf, "
        "or use .xml, .py or .brdf"
    )


def _print_result(r: Any) -> None:
    row = r.row()
    console.print(
        f"[bold]{r.target.name}[/] -> {r.path}\n"
        f"  M1 {row['M1']:.4g}  M2 {row['M2']:.4g}  Err {row['Err']:.4g}   "
        f"(source model {r.source_scores['M1']:.4g} / {r.source_scores['M2']:.4g} / "
        f"{r.source_scores['Err']:.4g})\n"
        f"  ΔE00 at ASTM E2194 (vs the source material): mean {row['dE00_mean']:.2f}, "
        f"max {row['dE00_max']:.2f} ({row['dE00_worst_geometry']})\n"
        f"  ΔE00 per geometry: {_per_geometry(r.de00)}\n"
        f"  {r.limitation()}\n",
        highlight=False,
        soft_wrap=True,
    )


def _per_geometry(de00: dict[str, float]) -> str:
    return "  ".join(f"{g} {v:.2f}" for g, v in de00.items())


def _table(results: list[Any]) -> None:
    """Two tables: the scores against the data, and ΔE00 per ASTM E2194 geometry."""
    from rich.table import Table

    t = Table(title="export fidelity (read-back file vs the data)")
    for c in ("target", "M1", "M2", "Err", "source M1", "source M2", "source Err"):
        t.add_column(c)
    keys = ("M1", "M2", "Err", "source_M1", "source_M2", "source_Err")
    for r in results:
        row = r.row()
        t.add_row(r.target.name, *(f"{row[k]:.4g}" for k in keys))
    console.print(t)
    geometries = list(results[0].de00) if results else []
    c = Table(title="ΔE00 vs the source material at the ASTM E2194 geometries")
    for col in ("target", *geometries, "max"):
        c.add_column(col)
    for r in results:
        row = r.row()
        c.add_row(
            r.target.name, *(f"{r.de00[g]:.2f}" for g in geometries), f"{row['dE00_max']:.2f}"
        )
    console.print(c)


@guarded
def export_command(
    material: str = typer.Argument(..., help="Material JSON file or nbrdf:NAME spec."),
    output: Path = typer.Option(
        ..., "-o", "--output", help="File to write (with --all: an existing folder)."
    ),
    to: str | None = typer.Option(
        None,
        "--to",
        help="gltf, openpbr, usd, mitsuba-native, mitsuba (gonio plugin scene) or brdf "
        "(not with --all).",
    ),
    all_targets: bool = typer.Option(
        False,
        "--all",
        help="Every target, export-summary.json and an index.html report (not with --to).",
    ),
    scene: str | None = typer.Option(
        None, "--scene", help="Scene of the Mitsuba exports (mitsuba, mitsuba-native; sphere)."
    ),
    spp: int = typer.Option(64, "--spp", help="Samples per pixel written into the scene."),
    size: int = typer.Option(512, "--size", help="Image size written into the scene."),
    seed: int = typer.Option(1, "--seed", help="Seed of the target fits."),
    json_out: bool = typer.Option(False, "--json", help="Print the fidelity rows as JSON."),
    film: str = typer.Option(
        "one-to-one",
        "--film",
        help="A thin film in glTF / OpenPBR: one-to-one (gonio's thickness and index) or "
        "fitted (searched near them; the closer in ΔE00 is written, the note says which).",
    ),
    characterisation: str | None = typer.Option(
        None,
        "--characterisation",
        help=f"{CHAR_HELP} For camera_rgb materials: the files hold linear sRGB (Eq. EX.1).",
    ),
) -> None:
    """Export a material, fitted to the target's own BRDF, and report what the file holds."""
    from ..atomic import check_outputs, removing_new_files
    from ..export import export_to
    from ..export.channels import with_characterisation
    from ..material import load_material

    if all_targets and to is not None:
        raise GonioError(f"--to {to} and --all conflict: --all writes every target; give one")
    if all_targets and output.exists() and not output.is_dir():
        raise GonioError(f"{output}: not a folder (--all writes every target into a folder)")
    if all_targets and not output.parent.is_dir():
        raise GonioError(f"{output}: folder {output.parent} does not exist")
    planned = [output / "export-summary.json", output / "index.html"] if all_targets else [output]
    check_outputs([material], planned if output.is_dir() or not all_targets else [output])
    mat = load_material(material)
    if (char := characterisation_option(characterisation)) is not None:
        mat = with_characterisation(mat, char)
    if all_targets:
        made = not output.exists()
        output.mkdir(exist_ok=True)  # a new folder, as -o of one file would be a new file
        try:
            with removing_new_files(output):  # the exports are in place already (read back)
                options = {"scene": scene or "sphere", "spp": spp, "size": size}
                _export_all(mat, output, seed, options, json_out, film)
        except BaseException:
            if made and not any(output.iterdir()):
                output.rmdir()  # no half-made folder either
            raise
        return
    target = _target_of(output, to)
    options = {"scene": scene or "sphere", "spp": spp, "size": size}
    if scene is not None and target not in ("mitsuba", "mitsuba-native"):
        raise GonioError(f"--scene applies to the Mitsuba exports, not --to {target}")
    if target == "brdf":
        options = {}
    before = _stamps(output.parent)
    result = export_to(mat, target, output, seed=seed, scene=options, film=film)
    assets = _written(output.parent, before, {result.path.name})
    if json_out:
        print_json(result.row())
    else:
        _print_result(result)
    beside = f" and beside it its scene assets {', '.join(assets)}" if assets else ""
    err_console.print(f"wrote {result.path}{beside}", highlight=False)


def _stamps(folder: Path) -> dict[str, tuple[int, int]]:
    """Modification time and size of each file in ``folder``."""
    if not folder.is_dir():
        return {}
    return {
        p.name: (p.stat().st_mtime_ns, p.stat().st_size) for p in folder.iterdir() if p.is_file()
    }


def _written(folder: Path, before: dict[str, tuple[int, int]], exports: set[str]) -> list[str]:
    """Names of the files other than ``exports`` this command writes into ``folder`` (the
    scene assets, an environment map or meshes, copied beside a scene): those that appeared
    or changed since ``before`` and those waiting for the command's transaction to end."""
    from ..atomic import pending_outputs

    pending = pending_outputs()
    tmp = {p.name for p in pending if p.parent.resolve() == folder.resolve()}
    later = {f.name for f in pending.values() if f.parent.resolve() == folder.resolve()}
    changed = {n for n, st in _stamps(folder).items() if before.get(n) != st} - tmp
    return sorted((changed | later) - exports)


def _export_all(
    mat: Any, output: Path, seed: int, scene: dict[str, int], json_out: bool, film: str
) -> None:
    """``--all``: every target, export-summary.json and the index.html fidelity page."""
    from ..atomic import atomic_write, json_default
    from ..export import TARGETS, export_all, unsupported_targets
    from ..report.export_page import write_export_report

    skipped = unsupported_targets(mat)
    before = _stamps(output)
    results = export_all(mat, output, seed=seed, scene=scene, film=film)
    assets = _written(output, before, {r.path.name for r in results})
    rows = [r.row() for r in results]
    rows += [  # the targets that cannot hold the model: named, with why, not written
        {"target": name, "title": TARGETS[name].title, "file": None, "skipped": why}
        for name, why in skipped.items()
    ]
    summary = output / "export-summary.json"
    with atomic_write(summary, "w") as fh:
        json.dump(rows, fh, indent=2, default=json_default)
        fh.write("\n")
    if json_out:
        print_json(rows)
    else:
        _table(results)
        for r in results:
            console.print(r.limitation(), highlight=False, soft_wrap=True)
        for name, why in skipped.items():
            console.print(f"{TARGETS[name].title}: not exported: {why}", highlight=False)
    page = write_export_report(mat, results, output, skipped=skipped)
    detail = f" ({len(results)} exports and scene assets {', '.join(assets)})" if assets else ""
    err_console.print(
        f"wrote {len(results) + len(assets)} files{detail}, {summary} and {page}", highlight=False
    )


def register(app: typer.Typer) -> None:
    app.command("export")(export_command)
