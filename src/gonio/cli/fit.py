"""``gonio fit TABLE --model abc --metric m2 --optimizer ga --seed 1 -o MATERIAL.json``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ..errors import GonioError
from .common import (
    check_counts,
    console,
    err_console,
    float_list,
    guarded,
    print_json,
    progress_bar,
)
from .intervals import print_coverage, print_intervals, print_warnings, uncertainty_summary


@guarded
def fit_command(
    table: Path = typer.Argument(
        ..., help="Sample table (.csv, .parquet, .npz) or instrument CSV/CxF3 (file.csv#SAMPLE)."
    ),
    output: Path | None = typer.Option(
        None,
        "-o",
        "--output",
        help="Material JSON to write. Without it the material JSON is printed on stdout "
        "(with --json: in the summary's 'material'), so a fit is never lost.",
    ),
    model: str = typer.Option(
        "abc",
        "--model",
        "-m",
        help="Model name (see `gonio models`; `gonio select` chooses one from the data).",
    ),
    metric: str = typer.Option("m2", "--metric", help="Cost metric: m1, m2, err, rmse, cbrt."),
    optimizer: str = typer.Option(
        "ga",
        "--optimizer",
        help="ga, hybrid (GA + float64 Levenberg-Marquardt polish), hybrid-nm, nelder-mead.",
    ),
    seed: int = typer.Option(1, "--seed", help="Random seed (same seed, same result)."),
    bounds: str | None = typer.Option(
        None,
        "--bounds",
        help='Default: physical bounds (ABC kd up to 1). "merl": the paper\'s, the ranges of '
        "the published MERL fits (abc, lafortune). Or a file (JSON/TOML) or inline "
        '"B=10:1e6,C=0.1:2", optionally after "merl,"; each parameter once.',
    ),
    population: int = typer.Option(100, "--population", help="GA population size."),
    max_generations: int | None = typer.Option(
        None, "--max-generations", help="GA generation cap (default: ga 400, hybrid 150)."
    ),
    stall_generations: int | None = typer.Option(
        None,
        "--stall-generations",
        help="Stop after this many generations without progress (default: ga 50, hybrid 25).",
    ),
    tol: float | None = typer.Option(
        None, "--tol", help="Relative function tolerance of a stall (ga 1e-6, hybrid 1e-5)."
    ),
    theta_l: str | None = typer.Option(
        None,
        "--theta-l",
        help="Fit only these captures (degrees): the lamp angle on rig tables (0,-40), "
        "the incidence of each sweep on MERL and GCMS tables (0,40).",
    ),
    starts: int = typer.Option(1, "--starts", help="Nelder-Mead: number of starts."),
    restarts: int | None = typer.Option(
        None,
        "--restarts",
        help="GA/hybrid: independent runs, the best is kept (default 1; 2 for per-channel "
        "lobes, abc_rgb / ggx_rgb).",
    ),
    separable: bool = typer.Option(
        True,
        "--separable/--paper-ga",
        help="Solve the per-channel scales by variable projection (default), or search every "
        "parameter as the paper's GA does.",
    ),
    footprint: bool | None = typer.Option(
        None,
        "--footprint/--no-footprint",
        help="Correct gonio measure's samples for the pixels' footprint (Eq. FP.1; default: "
        "on for the hybrid optimisers when the table has footprint_i/footprint_o).",
    ),
    retry_at_bound: int = typer.Option(
        1,
        "--retry-at-bound",
        help="GA/hybrid: more runs when the optimum lies on a bound of a searched parameter.",
    ),
    engine: str = typer.Option("auto", "--engine", help="auto, drjit (LLVM float32), numpy."),
    smoothness: str | None = typer.Option(
        None,
        "--smoothness",
        help="Colour tables only: lambda of Eq. CT.2 (a number, e.g. 1e-7), 'default' (the "
        "model's) or 'auto' (chosen by leave-one-capture-out, Eq. CT.7: one fit per capture "
        "more, each at four lambdas).",
    ),
    bootstrap: int = typer.Option(
        0,
        "--bootstrap",
        help="Also bootstrap N refits over blocks of pixel columns within each capture "
        "(intervals and ΔE00 spread under provenance 'bootstrap'; see docs/uncertainty.md).",
    ),
    block: int | None = typer.Option(
        None, "--block", help="Bootstrap block length in columns (default: n^(1/3) per capture)."
    ),
    bootstrap_captures: bool = typer.Option(
        False, "--bootstrap-captures", help="Bootstrap: also resample the captures themselves."
    ),
    bootstrap_seed: int | None = typer.Option(
        None, "--bootstrap-seed", help="Seed of the bootstrap draws (default: --seed)."
    ),
    workers: int = typer.Option(1, "--workers", help="Bootstrap worker processes (same result)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    json_out: bool = typer.Option(False, "--json", help="Print the result summary as JSON."),
) -> None:
    """Fit a model to a sample table and write the material JSON.

    The material's provenance carries 95 % intervals for every parameter (delta method from
    the Levenberg-Marquardt Jacobian, per-sample se_R/se_G/se_B), ΔE00 per ASTM E2194
    geometry and the fit's warnings; --bootstrap N adds a block bootstrap.
    """
    from ..atomic import check_outputs, table_files
    from ..color.instrument import fit_table
    from ..fit import fit
    from ..samples import read_table

    if output is not None and output.suffix.lower() != ".json":
        raise GonioError(
            f"{output}: a material is written as .json, not {output.suffix or '(none)'!r}"
        )
    check_outputs(table_files(table), [output])
    check_counts(
        seed=seed,
        population=population,
        starts=starts,
        restarts=restarts,
        retry_at_bound=retry_at_bound,
    )
    if bootstrap:
        from ..fit.bootstrap import check_bootstrap_args

        check_bootstrap_args(bootstrap, block, workers, bootstrap_seed)
    found = fit_table(table, model)  # a multi-angle instrument export (file.csv#SAMPLE)
    if found is not None:
        data, notes = found
        for n in notes:
            err_console.print(f"gonio: warning: {n}", highlight=False, soft_wrap=True)
    else:
        data = read_table(table)
    data.meta.setdefault("path", str(table))
    subset = float_list(theta_l, "--theta-l")
    lam = _smoothness_option(smoothness, model, data)
    from ..fit import GA_DEFAULTS, HYBRID_GENERATIONS
    from ..fit.color_table import is_color_table

    table_model = is_color_table(model)  # its base model's hybrid fit, then Eq. CT.2
    kind = "hybrid" if table_model or optimizer.lower().startswith("hybrid") else "ga"
    gens = max_generations or (
        HYBRID_GENERATIONS.get(model, GA_DEFAULTS[kind][0])
        if kind == "hybrid"
        else GA_DEFAULTS[kind][0]
    )
    total = None if optimizer.lower().startswith("nelder") else gens * max(1, restarts or 1)
    if lam == "auto" and total is not None:  # one base fit per held-out capture, then the fit
        from ..fit.selection import held_out_captures

        total *= 1 + len(held_out_captures(data))
    label = f"fit {model}/{metric}/{'varpro' if table_model else optimizer}"
    with progress_bar(label, total, quiet or json_out) as bar:

        def progress(info: dict[str, Any]) -> None:
            bar.update(  # a generation of the GA, exact or linearised (the hybrids' M2 phase)
                advance=1 if str(info["phase"]).startswith("ga") else 0,
                status=f"{info['phase']} best {info['best']:.6g} stall {info['stall']}",
            )

        result = fit(
            data,
            model=model,
            metric=metric,
            optimizer=optimizer,
            seed=seed,
            bounds=bounds,
            population=population,
            max_generations=max_generations,
            stall_generations=stall_generations,
            tol=tol,
            theta_l=subset,
            progress=progress,
            engine=engine,
            starts=starts,
            restarts=restarts,
            separable=separable,
            footprint=footprint,
            retry_at_bound=retry_at_bound,
            smoothness=lam,
        )
        if total is not None:  # the GA stops at its stall limit, before its generation cap
            bar.update(completed=total, status=f"done, cost {result.fun:.6g}")
    if bootstrap:
        from ..fit.diagnostics import bootstrap_fit

        with progress_bar(f"bootstrap {bootstrap} draws", bootstrap, quiet or json_out) as bar:
            bootstrap_fit(
                result,
                data,
                bootstrap,
                seed=seed if bootstrap_seed is None else bootstrap_seed,
                block=block,
                captures=bootstrap_captures,
                workers=workers,
                progress=lambda k: bar.update(advance=1, status=f"{k} refitted"),
            )
    if output is not None:
        result.material.save(output)
    if json_out:
        summary = result.summary()
        summary["output"] = None if output is None else str(output)
        if output is None:
            summary["material"] = result.material.to_dict()
        summary.update(uncertainty_summary(result.material.provenance))
        table_fit = result.material.provenance.get("table_fit") or {}
        if "smoothness_choice" in table_fit:
            summary["smoothness_choice"] = table_fit["smoothness_choice"]
        if "coverage" in result.material.provenance:
            summary["coverage"] = result.material.provenance["coverage"]
        print_json(summary)
        return
    if output is None:  # the fit is the output: the material JSON on stdout, notes on stderr
        print_json(result.material.to_dict())
    if not quiet:
        say = console if output is not None else err_console
        say.print(
            f"{result.model} {result.metric} {result.optimizer}: cost {result.fun:.6g} "
            f"({result.nit} it, {result.nfev} evaluations, {result.time_s:.2f} s, "
            f"{result.engine}) -> {output if output is not None else 'stdout (no -o given)'}",
            highlight=False,
        )
        say.print(f"  {result.message}", highlight=False)
        fp = result.material.provenance.get("footprint")
        if fp:
            say.print(
                f"  pixel footprint (Eq. FP.1): samples corrected by {fp['median_rel_bias']:.2%} "
                f"(median), {fp['max_rel_bias']:.2%} (max, under the highlight)",
                highlight=False,
            )
        print_smoothness(result.material.provenance, say)
        print_intervals(result.material.provenance, say)
        print_coverage(result.material.provenance, say)
    print_warnings(result.material.provenance)


def _smoothness_option(text: str | None, model: str, data: Any) -> float | str | None:
    """``--smoothness`` read and checked before any fit: a colour table's lambda or 'auto'
    (which needs three captures with valid samples)."""
    from ..fit.color_table import is_color_table
    from ..fit.table_smoothness import AUTO, parse_smoothness

    value = parse_smoothness(text)
    if value is None:
        return None
    if not is_color_table(model):
        raise GonioError(
            f"--smoothness applies to the colour-table models (abc_table*, ggx_table*), not {model}"
        )
    if value == AUTO:
        from ..fit.selection import held_out_captures

        held_out_captures(data)
    return value


def print_smoothness(provenance: dict[str, Any], say: Any) -> None:
    """A colour table's lambda: Eq. CT.7's figures per lambda, the chosen one marked, or
    where the model's default came from (nothing for other models)."""
    record = provenance.get("table_fit") or {}
    choice = record.get("smoothness_choice")
    if not choice:
        if "smoothness" in record:
            say.print(
                f"  smoothness {record['smoothness']:g} (Eq. CT.2; --smoothness auto chooses it "
                "by the captures each fit did not see, Eq. CT.7)",
                highlight=False,
            )
        return
    what = "ΔE00" if choice["judged_by"] == "dE00" else "M2"
    cells = ", ".join(
        f"{'*' if s['smoothness'] == choice['smoothness'] else ''}{s['smoothness']:g}: "
        + ("failed" if s["error"] else f"{s['worst']:.3g} / {s['mean']:.3g}")
        for s in choice["scores"]
    )
    say.print(
        f"  smoothness {choice['smoothness']:g} chosen by held-out capture (Eq. CT.7; worst / "
        f"mean {what}): {cells}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("fit")(fit_command)
