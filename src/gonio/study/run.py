"""Running a study: one job per combination, the Err tables and ``study.json``.

:func:`run_study` prepares each sample's data (:mod:`gonio.study.data`), runs one independent
:func:`fit_job` per combination with :func:`gonio.study.batch.run_batch` (local process pool or
Dask; results in ``DIR/jobs/``, resumable), then writes each fitted material
(``DIR/materials/``), the Err table (Eq. 12, ``DIR/err_table.csv``), the subset table and, via
:mod:`gonio.study.figures`, the figures, renders and ``DIR/index.html``. Outputs whose content
would not change are not rewritten (a rerun leaves mtimes alone).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import NewPaths, json_default
from ..build import build_digest
from .batch import BatchReport, Job, run_batch
from .colors import ANGLE_COLUMNS, add_angle_scores
from .data import json_digest, sample_table, subset_table, table_digest, write_if_changed
from .figures import fitted_materials, write_outputs
from .lock import study_lock
from .schema import Study

log = logging.getLogger("gonio")

__all__ = [
    "ERR_COLUMNS",
    "StudyResult",
    "build_jobs",
    "err_rows",
    "fit_job",
    "prepare_jobs",
    "run_study",
    "subset_table_csv",
    "write_if_changed",
]


@dataclass
class StudyResult:
    """What :func:`run_study` produced."""

    out_dir: Path
    rows: list[dict[str, Any]]
    batch: BatchReport
    report: Path | None
    outputs: list[Path]
    failed: dict[str, str]


# =============================================================================== the job
def fit_job(
    *,
    name: str,
    table: Any,
    evaluation: Any,
    model: str,
    metric: str,
    optimizer: str,
    seed: int,
    options: Mapping[str, Any],
    labels: Mapping[str, Any],
) -> dict[str, Any]:
    """Fit one combination and score it on the sample's evaluation data (a worker's job).

    Returns the material (JSON dict), the final cost, the fit's bookkeeping and the scores
    (M1, M2, Err of Eq. 12, per channel) of the fitted material on ``evaluation``, and its
    per-sample ΔE00 there (:func:`gonio.color.evaluation.color_summary`).
    """
    from ..color.evaluation import color_summary
    from ..fit import fit
    from ..metrics import score

    res = fit(table, model=model, metric=metric, optimizer=optimizer, seed=seed, **dict(options))
    mat = res.material
    mat.name = name
    mat.provenance = {**mat.provenance, **dict(labels)}
    history = getattr(res, "history", None) or {}
    return {
        **dict(labels),
        "job": name,
        "material": mat.to_dict(),
        "cost": float(res.fun),
        "nfev": int(getattr(res, "nfev", 0) or 0),
        "nit": int(getattr(res, "nit", 0) or 0),
        "time_s": float(getattr(res, "time_s", 0.0) or 0.0),
        "history": {
            k: list(map(float, v))
            for k, v in history.items()
            if isinstance(v, (list, tuple, np.ndarray))
        },
        "n_fit": int(table.mask.sum()),
        "score": score(mat, evaluation),
        # per-sample ΔE00 mean/max on the evaluation data (None: the channels have no colour)
        "color": color_summary(mat, evaluation),
    }


def build_jobs(
    study: Study, work: Path, progress: Callable[[str], None] | None = None
) -> list[Job]:
    """Prepare the sample data and make one :class:`Job` per combination; a fit over the
    memory budget is refused here, before any job runs (:func:`gonio.fit.check_fit_memory`)."""
    from ..fit import DEFAULT_POPULATION, check_fit_memory

    say = progress or (lambda _msg: None)
    tables: dict[tuple[str, str], Any] = {}

    def get(sample: str, kind: str) -> Any:
        if (sample, kind) not in tables:
            tables[(sample, kind)] = sample_table(study.samples[sample], kind, work, say)
        return tables[(sample, kind)]

    jobs = []
    origin = str(study.path or study.name)
    for spec in study.fits:
        sub = study.subsets[spec.subset]
        sample = study.samples[spec.sample]
        ev = study.subsets[sample.evaluate]
        labels = {
            "study": study.name,
            "sample": spec.sample,
            "model": spec.model,
            "metric": spec.metric,
            "subset": spec.subset,
            "subset_title": sub.title,
            "optimizer": spec.optimizer,
            "seed": spec.seed,
            "evaluated_on": sample.evaluate,
        }
        table = subset_table(get(spec.sample, sub.data), sub, f"{origin}: sample {spec.sample!r}")
        evaluation = subset_table(get(spec.sample, ev.data), ev, origin)
        population = spec.options.get("population", DEFAULT_POPULATION)
        where = f"{origin}: fit {spec.name!r}"
        check_fit_memory(population, int(table.mask.sum()), spec.optimizer, where)
        jobs.append(
            Job(
                spec.name,
                "gonio.study.run:fit_job",
                {
                    "name": spec.name,
                    "table": table,
                    "evaluation": evaluation,
                    "model": spec.model,
                    "metric": spec.metric,
                    "optimizer": spec.optimizer,
                    "seed": spec.seed,
                    "options": dict(spec.options),
                    "labels": labels,
                },
                fingerprint=json_digest(
                    {
                        "func": "fit_job",
                        "spec": spec.__dict__,
                        "subset": sub.__dict__,
                        "evaluate": ev.__dict__,
                        "table": table_digest(table),
                        "evaluation": table_digest(evaluation),
                    }
                ),
            )
        )
    return jobs


# =============================================================================== outputs
ERR_COLUMNS = [
    "sample", "model", "metric", "subset", "optimizer", "seed",
    "M1", "M2", "Err",
    "M1_R", "M1_G", "M1_B", "M2_R", "M2_G", "M2_B", "Err_R", "Err_G", "Err_B",
    "dE00_mean", "dE00_max", *ANGLE_COLUMNS,
    "cost", "time_s", "nfev", "n_fit", "evaluated_on", "job",
]  # fmt: skip


def err_rows(study: Study, results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per finished combination, in study order (Eq. 12 Err, M1, M2 on the
    evaluation data; ``cost`` = the final cost on the fitted subset)."""
    rows = []
    for spec in study.fits:
        r = results.get(spec.name)
        if r is None:
            continue
        sc = r["score"]
        row: dict[str, Any] = {
            "sample": spec.sample, "model": spec.model, "metric": spec.metric,
            "subset": spec.subset, "optimizer": spec.optimizer, "seed": spec.seed,
            "M1": sc["M1"], "M2": sc["M2"], "Err": sc["Err"],
            "cost": r["cost"], "time_s": r["time_s"], "nfev": r["nfev"], "n_fit": r["n_fit"],
            "evaluated_on": r.get("evaluated_on", ""), "job": spec.name,
        }  # fmt: skip
        for key in ("M1", "M2", "Err"):
            for c, v in zip("RGB", sc["per_channel"][key], strict=True):
                row[f"{key}_{c}"] = v
        color = r.get("color") or {}
        row["dE00_mean"], row["dE00_max"] = color.get("dE00_mean"), color.get("dE00_max")
        rows.append(row)
    return rows


def _csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=ERR_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                    for k, v in r.items() if k in ERR_COLUMNS})  # fmt: skip
    return buf.getvalue()


# the subset table's cell values, in column order
SUBSET_VALUES = ("Err", "dE00_mean", "dE00_E2194_mean")


def subset_table_csv(
    study: Study, rows: Sequence[Mapping[str, Any]], values: Sequence[str] = SUBSET_VALUES
) -> str:
    """The paper's subset table: one row per sample x model x metric x optimiser x seed, one
    column per measurement set (subset title) and value: first ``Err SUBSET`` (Eq. 12) for
    every subset, then ``dE00_mean SUBSET`` (mean per-sample CIEDE2000 on the evaluation
    data), then ``dE00_E2194_mean SUBSET`` (mean ΔE00 against the truth at the ASTM E2194
    geometries, :mod:`gonio.study.colors`). A value no row has (``dE00_mean`` when the
    channels have no colour, ``dE00_E2194_mean`` without a truth material) gets no columns;
    a cell without a value is empty."""
    subsets = list(dict.fromkeys(r["subset"] for r in rows))
    shown = [v for v in values if any(r.get(v) is not None for r in rows)]
    cells: dict[tuple[Any, ...], dict[tuple[str, str], Any]] = {}
    for r in rows:
        key = (r["sample"], r["model"], r["metric"], r["optimizer"], r["seed"])
        for v in shown:
            cells.setdefault(key, {})[(v, r["subset"])] = r.get(v)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["sample", "model", "metric", "optimizer", "seed"]
               + [f"{v} {study.subsets[s].title}" for v in shown for s in subsets])  # fmt: skip
    for key, vals in cells.items():
        got = [vals.get((v, s)) for v in shown for s in subsets]
        w.writerow([*key, *("" if x is None else f"{x:.6g}" for x in got)])
    return buf.getvalue()


def _material_json(result: Mapping[str, Any]) -> str:
    return json.dumps(result["material"], indent=2, default=json_default) + "\n"


def prepare_jobs(
    study: Study, out_dir: str | os.PathLike[str], progress: Callable[[str], None] | None = None
) -> list[Job]:
    """Create ``out_dir``, prepare the sample data and the jobs, and check that no finished
    result in ``out_dir`` was made with other settings (:class:`GonioError` if one was).
    Finished results that another gonio build made are reused, and said so (one warning).
    When preparing fails, what it created in ``out_dir`` (the folder too) is removed again."""
    from .batch import done_payload

    out = Path(out_dir)
    new = NewPaths(out)
    with study_lock(out):
        try:
            jobs = build_jobs(study, out, progress)
            done = {j.name: done_payload(out / "jobs", j.name, j.fingerprint) for j in jobs}
        except BaseException:
            new.remove()
            raise
    here = build_digest()
    stale = [n for n, d in done.items() if d is not None and d.get("gonio_build") != here]
    if stale:
        log.warning(
            f"{out / 'jobs'}: {len(stale)} of the {len(jobs)} fits were made by another gonio "
            f"build (e.g. {stale[0]}) and are reused; a new output folder fits them again "
            "with this one"
        )
    return jobs


def results_digest(results: Mapping[str, Mapping[str, Any]]) -> str:
    """A digest of a set of job results (what the figures and report are made from)."""
    h = hashlib.sha256()
    for name in sorted(results):
        h.update(name.encode())
        h.update(json.dumps(results[name], sort_keys=True, default=json_default).encode())
    return h.hexdigest()


def run_study(
    study: Study,
    out_dir: str | os.PathLike[str],
    *,
    scheduler: Any = None,
    workers: int | None = None,
    timeout: float = 10.0,
    render: bool | None = None,
    report: bool = True,
    progress: Callable[[str], None] | None = None,
    on_job: Callable[[str, str, Mapping[str, Any] | None], None] | None = None,
    jobs: list[Job] | None = None,
) -> StudyResult:
    """Run every combination of ``study`` (skipping finished ones) and write all outputs.

    ``scheduler``: ``None`` (local process pool of ``workers``, default the study's), a Dask
    scheduler address or a ``distributed.Client``. ``render``: ``None`` renders when the
    study's ``[report] renders`` says so (default yes), ``False`` never. ``report=False``
    writes only the materials and the Err table (no figures, renders or HTML). ``jobs``: what
    :func:`prepare_jobs` returned (default: prepared here). The output folder is locked for
    the run (:func:`gonio.study.lock.study_lock`): a second run into it fails naming this one.
    A failure before the fits start (scheduler, sample data) removes what this run created.
    """
    from .batch import check_timeout, refuse_in_worker_start

    refuse_in_worker_start()
    check_timeout(timeout)
    out = Path(out_dir)
    say = progress or (lambda _msg: None)
    scheduler = scheduler if scheduler is not None else study.scheduler
    new = NewPaths(out)
    with study_lock(out):
        owned = None
        try:
            if isinstance(scheduler, str):  # fail fast on a dead address, before any work
                from .batch import connect

                scheduler, _ = connect(scheduler, timeout)
                owned = scheduler
            if jobs is None:
                jobs = prepare_jobs(study, out, say)
        except BaseException:
            if owned is not None:
                owned.close()
            new.remove()  # a failed preparation leaves nothing behind
            raise
        try:
            say(f"fitting {len(jobs)} combinations")
            batch = run_batch(
                jobs,
                out / "jobs",
                scheduler=scheduler,
                workers=study.workers if workers is None else workers,
                timeout=timeout,
                progress=on_job,
            )
        finally:
            if owned is not None:
                owned.close()
        return _write_results(study, out, batch, render, report, say)


def _write_results(
    study: Study,
    out: Path,
    batch: BatchReport,
    render: bool | None,
    report: bool,
    say: Callable[[str], None],
) -> StudyResult:
    """Materials, Err tables, figures and report of a batch, and ``study.json`` (always:
    it records the failures even when every job failed)."""
    written: list[Path] = []
    for name, r in batch.results.items():
        p = out / "materials" / f"{name}.json"
        if write_if_changed(p, _material_json(r)):
            written.append(p)
    rows = err_rows(study, batch.results)
    add_angle_scores(study, out, rows, fitted_materials(batch.results))
    index = out / "index.html" if (out / "index.html").is_file() else None
    digest = results_digest(batch.results)
    state_path = out / "study.json"
    try:
        state = json.loads(state_path.read_text()) if state_path.is_file() else {}
    except (OSError, json.JSONDecodeError):
        state = {}
    state = state if isinstance(state, dict) else {}
    if rows and write_if_changed(out / "err_table.csv", _csv_text(rows)):
        written.append(out / "err_table.csv")
    if rows and write_if_changed(out / "subset_table.csv", subset_table_csv(study, rows)):
        written.append(out / "subset_table.csv")
    renders = bool(study.report.get("renders", True)) if render is None else bool(render)
    settings = json_digest({"report": dict(study.report), "title": study.title})  # [report]
    stale = (
        state.get("digest") != digest
        or state.get("renders") != renders
        or state.get("report_settings") != settings
        or index is None
    )
    reported = bool(rows and report and stale)
    if reported:
        index, more = write_outputs(study, out, rows, batch.results, render=render, progress=say)
        written += more
    outputs = sorted(str(p.relative_to(out)) for p in written if p.is_relative_to(out))
    summary = {
        "gonio_study": 1,
        "study": study.name,
        "jobs": len(study.fits),
        "finished": len(batch.results),
        "failed": batch.failed,
        "backend": batch.backend if batch.ran or not state else state.get("backend"),
        # what the report was made from (kept from the last run that wrote it)
        "digest": digest if reported else state.get("digest"),
        "renders": renders if reported else state.get("renders"),
        "report_settings": settings if reported else state.get("report_settings"),
        "outputs": outputs if reported else state.get("outputs", outputs),
    }
    write_if_changed(state_path, json.dumps(summary, indent=2) + "\n")
    return StudyResult(out, rows, batch, index, written, dict(batch.failed))
