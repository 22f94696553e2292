"""``gonio study`` (every combination of a study file) and ``gonio demo`` (the whole pipeline)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import typer

from .common import console, err_console, guarded_streaming, print_json, progress_bar


def _fit_label(r: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """A row's fit as both tables name it: model, metric, optimiser, and the seed when the
    study has several (rows of two seeds must not read the same)."""
    seed = f" s{r['seed']}" if len({x["seed"] for x in rows}) > 1 else ""
    return f"{r['model']} {r['metric'].upper()} {r['optimizer']}{seed}"


def _print_table(rows: list[dict[str, Any]]) -> None:
    """The Err table as aligned plain text (readable at any terminal width, and in logs)."""
    lines = [["sample", "fit", "subset", "M1", "M2", "Err", "ΔE00 mean/max", "time [s]"]]
    for r in rows:
        fit = _fit_label(r, rows)
        de = (f"{r['dE00_mean']:.2f}/{r['dE00_max']:.2f}"
              if isinstance(r.get("dE00_mean"), float) else "–")  # fmt: skip
        lines.append([r["sample"], fit, r["subset"], f"{r['M1']:.3g}", f"{r['M2']:.3g}",
                      f"{r['Err']:.3g}", de, f"{r['time_s']:.1f}"])  # fmt: skip
    console.print("Err table (Eq. 12; M1, M2, Err and CIEDE2000 ΔE00 on each sample's evaluation "
                  "data; ΔE00 only where the channels are a colour space):",
                  highlight=False, soft_wrap=True)  # fmt: skip
    _print_lines(lines, 3)
    _print_angles(rows)


def _print_lines(lines: list[list[str]], left: int) -> None:
    """Aligned columns: the first ``left`` left-aligned, the others right-aligned."""
    widths = [max(len(line[k]) for line in lines) for k in range(len(lines[0]))]
    for i, line in enumerate(lines):
        pairs = enumerate(zip(line, widths, strict=True))
        cells = [c.ljust(w) if k < left else c.rjust(w) for k, (c, w) in pairs]
        console.print("  " + "  ".join(cells), highlight=False, soft_wrap=True, markup=False,
                      style="bold" if i == 0 else None)  # fmt: skip


def _print_angles(rows: list[dict[str, Any]]) -> None:
    """ΔE00 per ASTM E2194 geometry against each sample's truth (gonio.study.colors), with
    the extrapolated geometries marked ``*`` and those between captures ``+``."""
    from ..study.colors import GEOMETRY_NAMES

    shown = [r for r in rows if isinstance(r.get("dE00_E2194_mean"), float)]
    if not shown:
        return
    lines = [["sample", "fit", "subset", *GEOMETRY_NAMES, "mean", "max"]]
    for r in shown:
        marks = {"extrapolated": "*", "interpolated": "+"}
        cells = [f"{r[f'dE00_{n}']:.2f}{marks.get(c, ' ')}"
                 for n, c in zip(GEOMETRY_NAMES, r["coverage"], strict=True)]  # fmt: skip
        lines.append([r["sample"], _fit_label(r, rows),
                      r["subset"], *cells, f"{r['dE00_E2194_mean']:.2f}",
                      f"{r['dE00_E2194_max']:.2f}"])  # fmt: skip
    console.print("ΔE00 at the ASTM E2194 geometries, fitted material against the truth "
                  "material (predictions; * extrapolated beyond the fitted data's (θh, θd) "
                  "coverage, + between captures):", highlight=False, soft_wrap=True)  # fmt: skip
    _print_lines(lines, 3)


def run_with_progress(
    study: Any,
    output: Path,
    *,
    scheduler: str | None,
    workers: int | None,
    timeout: float,
    render: bool | None,
    quiet: bool,
) -> Any:
    """Run a study with a rich progress bar over its jobs; messages on stderr."""
    from ..atomic import NewPaths
    from ..study.batch import check_timeout, connect, scheduler_address
    from ..study.lock import study_lock

    check_timeout(timeout)  # bad settings: one line, before the folder is touched
    client = None
    if scheduler is not None:  # a bad or dead address is one error line, before any output
        client, _ = connect(scheduler_address(scheduler), timeout)
    try:
        new = NewPaths(output)
        with study_lock(output):  # a second run into this folder: one line naming this one
            return _run_locked(study, output, client, workers, timeout, render, quiet, new)
    finally:
        if client is not None:
            client.close()


def _run_locked(
    study: Any,
    output: Path,
    client: Any,
    workers: int | None,
    timeout: float,
    render: bool | None,
    quiet: bool,
    new: Any,
) -> Any:
    from ..study.run import prepare_jobs, run_study

    t0 = time.perf_counter()

    def say(msg: str) -> None:
        if not quiet:
            err_console.print(
                f"[dim]gonio {time.perf_counter() - t0:5.1f} s:[/] {msg}", highlight=False
            )

    try:
        jobs = prepare_jobs(study, output, say)  # bad data / settings: one line, no bar yet
    except BaseException:
        new.remove()  # the folder and lock file this run made too: nothing left behind
        raise
    with progress_bar(f"study {study.name}", len(study.fits), quiet) as bar:

        def on_job(name: str, status: str, _result: Any) -> None:
            bar.update(advance=1, status=f"{status}: {name}")

        return run_study(
            study,
            output,
            scheduler=client,
            workers=workers,
            timeout=timeout,
            render=render,
            progress=say,
            on_job=on_job,
            jobs=jobs,
        )


@guarded_streaming
def study_command(
    study_file: str = typer.Argument(
        ...,
        help="Study file (TOML, see docs/study.md), or 'builtin' for the built-in study "
        "(a file named builtin: ./builtin).",
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder (created)."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address (tcp://HOST:8786); default: local pool."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=0, help="Local worker processes (0: run in this process)."
    ),
    timeout: float = typer.Option(10.0, "--timeout", help="Seconds to wait for a scheduler."),
    no_render: bool = typer.Option(False, "--no-render", help="Skip the Mitsuba renders."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress output."),
    json_out: bool = typer.Option(False, "--json", help="Print the Err table as JSON."),
) -> None:
    """Run every combination of a study (resumable: finished fits are skipped), write the
    materials, err_table.csv, figures, renders and index.html."""
    from ..errors import GonioError
    from ..study.schema import load_study

    if study_file == "builtin":
        from ..study.demo import builtin_study

        study = builtin_study(output)
    else:
        study = load_study(study_file)
    t0 = time.perf_counter()
    result = run_with_progress(
        study,
        output,
        scheduler=scheduler,
        workers=workers,
        timeout=timeout,
        render=False if no_render else None,
        quiet=quiet,
    )
    elapsed = time.perf_counter() - t0
    if json_out:
        print_json(
            {
                "rows": result.rows,
                "failed": result.failed,
                "report": result.report,
                "time_s": elapsed,
            }
        )
    elif not quiet:
        _print_table(result.rows)
    b = result.batch
    if not quiet:
        err_console.print(
            f"{len(b.ran)} fitted, {len(b.skipped)} already done, {len(b.failed)} failed "
            f"({b.backend}) in {elapsed:.1f} s; report: {result.report}",
            highlight=False,
        )
    if result.failed:
        first = next(iter(result.failed.items()))
        raise GonioError(f"{len(result.failed)} job(s) failed; first: {first[0]}: {first[1]}")


@guarded_streaming
def demo_command(
    output: Path = typer.Option(Path("out/demo"), "-o", "--output", help="Output folder."),
    quick: bool = typer.Option(False, "--quick", help="A smaller, faster run (tests, CI)."),
    workers: int | None = typer.Option(None, "--workers", min=0, help="Worker processes."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress output."),
) -> None:
    """Capture (simulated) -> measure -> fit ABC and Lafortune with M1 and M2, and the
    goniochromatic abc_rgb, thin_film, ggx_table2 and ggx_table2f with M2 -> render -> report,
    on built-in data; no rig, no download."""
    from ..study.demo import demo_study

    t0 = time.perf_counter()
    study = demo_study(output, quick=quick)
    result = run_with_progress(
        study, output, scheduler=None, workers=workers, timeout=10.0, render=None, quiet=quiet
    )
    elapsed = time.perf_counter() - t0
    if not quiet:
        _print_table(result.rows)
    if result.failed:
        from ..errors import GonioError

        first = next(iter(result.failed.items()))
        raise GonioError(f"{len(result.failed)} demo fit(s) failed; first: {first[0]}: {first[1]}")
    console.print(
        f"demo finished in {elapsed:.0f} s: {len(result.rows)} fits; "
        f"report: {result.report.resolve() if result.report else output}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("study")(study_command)
    app.command("demo")(demo_command)
