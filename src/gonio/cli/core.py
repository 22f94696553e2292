"""Core commands: ``gonio models``, ``gonio eval``, ``gonio sample``."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from .common import check_counts, check_table_suffix, console, float_list, guarded, print_json


@guarded
def models_command(
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """List the models (parameters, units, default bounds) and the shipped neural materials
    (nbrdf:NAME, usable wherever a material file is)."""
    from ..data import shipped_nbrdf
    from ..models import MODELS

    descriptions = [{**m.describe(), "kind": "analytic"} for m in MODELS.values()]
    neural = [{**n, "kind": "neural", "material": n["kind"]} for n in shipped_nbrdf()]
    if json_out:
        print_json(descriptions + neural)
        return
    for d in descriptions:
        table = Table(title=f"{d['name']}: {d['title']}  [{d['equation']}]", title_justify="left")
        for col in ("parameter", "unit", "per channel", "lower", "upper", "search", "meaning"):
            table.add_column(col)
        for p in d["parameters"]:
            table.add_row(
                p["name"],
                p["unit"],
                "yes" if p["per_channel"] else "no",
                f"{p['lower']:.6g}",
                f"{p['upper']:.6g}",
                "log10" if p["log_scale"] else "linear",
                p["description"],
            )
        console.print(table)
        if d["convention"]:
            console.print(f"  convention: {d['convention']}\n", highlight=False)
    table = Table(
        title="Neural materials (measured BRDFs as networks; use the name as a material, "
        "e.g. gonio render nbrdf:pearl-paint)",
        title_justify="left",
    )
    for col in ("name", "measured material", "database", "original file"):
        table.add_column(col)
    for n in neural:
        table.add_row(n["name"], n["material"], n["database"], n["original"])
    console.print(table)


@guarded
def eval_command(
    material: str = typer.Argument(..., help="Material JSON or nbrdf:NAME."),
    table: Path = typer.Argument(..., help="Sample table (.csv, .parquet, .npz)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
    predict: Path | None = typer.Option(
        None, "--predict", help="Write the table back with the material's fr in R, G, B."
    ),
) -> None:
    """M1 (Eq. 8), M2 (Eq. 9), Err (Eq. 12), RMSE, cube-root error; ΔE00 where colour is known.

    Also prints the material's parameter intervals and fit warnings from its provenance
    (gonio fit records them; see docs/uncertainty.md).
    """
    from ..atomic import check_outputs, table_files
    from ..material import load_material
    from ..metrics import score
    from ..samples import read_table
    from .intervals import print_coverage, print_intervals, print_warnings, uncertainty_summary

    check_table_suffix(predict)
    check_outputs([material, *table_files(table)], table_files(predict))
    mat = load_material(material)
    tbl = read_table(table)
    result = score(mat, tbl)
    if predict is not None:
        tbl.with_rgb(mat.evaluate(tbl.wi, tbl.wo), source=f"prediction:{mat.name}").write(predict)
    from .color import eval_color_report, print_eval_colors, warn_channels

    said = warn_channels([mat], tbl)
    colors = eval_color_report(mat, tbl)
    if json_out:
        extra = uncertainty_summary(mat.provenance)
        print_json({"material": mat.name, "table": str(table), **result, "color": colors, **extra})
        return
    out = Table(title=f"{mat.name} against {table} ({result['n_samples']} samples)")
    for col in ("metric", "total", "R", "G", "B"):
        out.add_column(col, justify="right")
    for key, label in (
        ("M1", "M1 (Eq. 8)"),
        ("M2", "M2 (Eq. 9)"),
        ("Err", "Err (Eq. 12)"),
        ("RMSE", "RMSE [1/sr]"),
        ("cbrt", "cube root"),
    ):
        pc = result["per_channel"][key]
        out.add_row(label, f"{result[key]:.6g}", *(f"{v:.6g}" for v in pc))
    console.print(out)
    print_eval_colors(colors, said)
    print_intervals(mat.provenance)
    print_coverage(mat.provenance)
    print_warnings(mat.provenance, tbl)


@guarded
def sample_command(
    material: str = typer.Argument(..., help="Material JSON or nbrdf:NAME."),
    output: Path = typer.Option(..., "-o", "--output", help="Table to write (.csv/.parquet/.npz)."),
    in_plane: bool = typer.Option(
        True,
        "--in-plane/--capture",
        help="Goniometer sweeps (default) or the far-field geometry of the rig's captures.",
    ),
    theta_i: str | None = typer.Option(
        None, help="Incidence angles of the sweeps (deg; default 0,20,30,40; not with --capture)."
    ),
    retro: bool | None = typer.Option(
        None,
        "--retro/--no-retro",
        help="Add the retro-reflective slice (default: yes; not with --capture).",
        show_default=False,
    ),
    step: float | None = typer.Option(
        None, help="Angular step of the sweeps (deg; default 0.5; not with --capture)."
    ),
    theta_l: str | None = typer.Option(
        None, help="Capture directions (deg; default 0,-20,-30,-40; --capture only)."
    ),
    points: int | None = typer.Option(
        None, help="Samples per capture (default 2000; --capture only)."
    ),
    noise: float = typer.Option(0.0, help="Relative Gaussian noise (e.g. 0.02)."),
    seed: int | None = typer.Option(None, help="Seed of the noise."),
) -> None:
    """Sample a material (model or neural BRDF) on the paper's in-plane geometry."""
    from ..atomic import check_outputs, table_files
    from ..errors import GonioError
    from ..material import load_material, sample_material

    sweeps = {"--theta-i": theta_i, "--retro/--no-retro": retro, "--step": step}
    capture = {"--theta-l": theta_l, "--points": points}
    given = [k for k, v in (capture if in_plane else sweeps).items() if v is not None]
    if given:
        where = (
            "only to --capture, not to the in-plane sweeps"
            if in_plane
            else "only to the in-plane sweeps, not to --capture"
        )
        raise GonioError(f"{', '.join(given)}: {'apply' if len(given) > 1 else 'applies'} {where}")
    if seed is not None and not noise:
        raise GonioError("--seed is the seed of the noise: it needs --noise (e.g. 0.02)")
    check_table_suffix(output)
    check_outputs([material], table_files(output))
    check_counts(seed=seed, points=points)
    mat = load_material(material)
    tbl = sample_material(
        mat,
        geometry="in-plane" if in_plane else "capture",
        theta_i=tuple(float_list("0,20,30,40" if theta_i is None else theta_i, "--theta-i") or ()),
        retro=True if retro is None else retro,
        step=0.5 if step is None else step,
        theta_l=tuple(
            float_list("0,-20,-30,-40" if theta_l is None else theta_l, "--theta-l") or ()
        ),
        points=2000 if points is None else points,
        noise=noise,
        seed=seed,
    )
    tbl.write(output)
    console.print(f"wrote {len(tbl)} samples of {mat.name} to {output}", highlight=False)


@guarded
def info_command(
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Versions and engines: is the fast Dr.Jit LLVM path available on this machine?"""
    import platform

    import numpy

    from .. import __version__
    from ..backend import has_llvm

    info: dict[str, object] = {
        "gonio": __version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "llvm_fast_path": has_llvm(),
    }
    for mod in ("scipy", "drjit", "mitsuba", "colour"):
        try:
            info[mod] = __import__(mod).__version__
        except Exception as exc:  # optional engines: report, never fail
            info[mod] = f"unavailable ({exc.__class__.__name__})"
    if json_out:
        print_json(info)
        return
    for key, value in info.items():
        console.print(f"{key:>16}: {value}", highlight=False)
    if not info["llvm_fast_path"]:
        console.print(
            "  fast path off: fits use numpy float64 and renders Mitsuba's scalar_rgb; "
            "install Debian's libllvm19 to enable Dr.Jit LLVM",
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    app.command("info")(info_command)
    app.command("models")(models_command)
    app.command("eval")(eval_command)
    app.command("sample")(sample_command)
