"""``gonio select TABLE --models abc,ggx_table2c -o BEST.json``: the model the data choose."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ..errors import GonioError
from .common import check_counts, console, err_console, guarded, print_json, progress_bar
from .intervals import print_coverage, print_intervals, print_warnings


@guarded
def select_command(
    table: Path = typer.Argument(
        ..., help="Sample table (.csv, .parquet, .npz) or instrument CSV/CxF3 (file.csv#SAMPLE)."
    ),
    models: str | None = typer.Option(
        None,
        "--models",
        "-m",
        help="Comma-separated candidates (default: abc, ggx, abc_rgb, ggx_rgb, thin_film and "
        "the six *_table2* colour tables).",
    ),
    output: Path | None = typer.Option(
        None,
        "-o",
        "--output",
        help="Material JSON of the winner, fitted to the whole table. Without it the material "
        "JSON is printed on stdout (with --json: in the summary's 'material').",
    ),
    geometries: str = typer.Option(
        "astm-e2194",
        "--geometries",
        help="Where Eq. SEL.2 compares the best models' predictions: astm-e2194, astm-e2539, "
        "din6175-2 or 45as15,...",
    ),
    seed: int = typer.Option(
        1, "--seed", help="Random seed of every fit (same seed, same choice)."
    ),
    engine: str = typer.Option("auto", "--engine", help="auto, drjit (LLVM float32), numpy."),
    smoothness: str = typer.Option(
        "auto",
        "--smoothness",
        help="The colour tables' lambda (Eq. CT.2): 'auto' (each table's own, chosen on the "
        "same held-out captures, Eq. CT.7), 'default' (each model's) or a number.",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar, no table."),
    json_out: bool = typer.Option(False, "--json", help="Print the selection as JSON."),
) -> None:
    """Choose a model by leave-one-capture-out: fit each candidate without one capture, predict
    it, compare in ΔE00 (bins of 4° of theta_r), and keep the model whose worst held-out capture
    is least; the winner is then fitted to the whole table (hybrid GA + LM, M2)."""
    from ..atomic import check_outputs, table_files
    from ..color.instrument import fit_table
    from ..fit.selection import DEFAULT_CANDIDATES, held_out_captures, select_model
    from ..fit.table_smoothness import parse_smoothness
    from ..samples import read_table

    if output is not None and output.suffix.lower() != ".json":
        raise GonioError(
            f"{output}: a material is written as .json, not {output.suffix or '(none)'!r}"
        )
    check_outputs(table_files(table), [output])
    check_counts(seed=seed)
    lam = parse_smoothness(smoothness)
    names = DEFAULT_CANDIDATES if models is None else tuple(models.split(","))
    found = fit_table(table, "abc")  # a multi-angle instrument export (file.csv#SAMPLE)
    data = read_table(table) if found is None else found[0]
    data.meta.setdefault("path", str(table))
    total = len(names) * len(held_out_captures(data))
    with progress_bar("select: held-out captures", total, quiet or json_out) as bar:

        def progress(info: dict[str, Any]) -> None:
            bar.update(advance=1, status=f"{info['model']} without {info['theta_l']:g}°")

        sel = select_model(
            data,
            names,
            seed=seed,
            fit_options={"engine": engine},
            progress=progress,
            geometries=geometries,
            smoothness=lam,
        )
    result = sel.result
    assert result is not None
    if output is not None:
        result.material.save(output)
    if json_out:
        summary = {**sel.to_dict(), "fit": result.summary()}
        summary["output"] = None if output is None else str(output)
        if output is None:
            summary["material"] = result.material.to_dict()
        print_json(summary)
        return
    if output is None:
        print_json(result.material.to_dict())
    if not quiet:
        say = console if output is not None else err_console
        _print_scores(sel, say)
        say.print(
            f"{result.model}: fitted to all {result.n_samples} samples, M2 {result.fun:.6g} "
            f"({result.time_s:.2f} s) -> {output if output is not None else 'stdout'}",
            highlight=False,
        )
        print_intervals(result.material.provenance, say)
        print_coverage(result.material.provenance, say)
    print_warnings(result.material.provenance)


def _print_scores(sel: Any, say: Any) -> None:
    """The ranked held-out figures: one column per capture, then the rule's two keys."""
    from rich.table import Table

    from ..fit.selection import SPREAD_FLAG, beyond_reach, open_geometries

    colour = sel.in_colour
    what = "mean ΔE00" if colour else "M2"
    keys = [c.theta_l for c in next(s for s in sel.scores if s.captures).captures]
    tab = Table(title=f"held-out capture, {what} (rule: {sel.rule})", title_justify="left")
    tab.add_column("model")
    lams = any(s.smoothness is not None for s in sel.scores)
    if lams:
        tab.add_column("lambda", justify="right")
    for k in keys:
        tab.add_column(f"without {k:g}°", justify="right")
    tab.add_column("worst", justify="right")
    tab.add_column("mean", justify="right")
    fmt = "{:.2f}" if colour else "{:.3g}"
    for rank, s in enumerate(sel.scores):
        cells = [fmt.format(c.value) for c in s.captures]
        cells += ["-"] * (len(keys) - len(cells))
        tail = [s.error or "", ""] if s.error else [fmt.format(s.worst), fmt.format(s.mean)]
        lam = [f"{s.smoothness:g}" if s.smoothness is not None else ""] if lams else []
        tab.add_row(("* " if rank == 0 else "  ") + s.model, *lam, *cells, *tail)
    say.print(tab)
    for n in sel.notes:
        say.print(f"  note: {n}", highlight=False)
    if sel.spread:
        sp = sel.spread
        cells = ", ".join(f"{g} {v:.2f}" for g, v in zip(sp["geometries"], sp["dE00"], strict=True))
        say.print(
            f"ΔE00 between the predictions of {', '.join(sp['models'])} (Eq. SEL.2): {cells}",
            highlight=False,
        )
        open_ = open_geometries(sp)
        if open_:
            say.print(
                f"  the data do not decide {', '.join(open_)}: the best models differ there by "
                f"more than ΔE00 {SPREAD_FLAG:g}",
                highlight=False,
            )
        beyond = beyond_reach(sp)
        if beyond:
            say.print(
                f"  beyond the data's reach: {', '.join(beyond)}: there every model's colour "
                "is its own extrapolation, however closely the models agree",
                highlight=False,
            )


def register(app: typer.Typer) -> None:
    app.command("select")(select_command)
