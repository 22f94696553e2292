"""Run independent jobs on a local process pool or a Dask cluster; resumable, crash-safe.

A :class:`Job` is a picklable spec: a unique ``name``, a function (``"package.module:function"``
or a module-level callable) and keyword arguments. The function returns a JSON-serialisable
dict. :func:`run_batch` writes each job's result to ``OUT/<name>.json`` atomically (temporary
file, then rename) *in the submitting process*, so workers need no shared file system.

* A result file that exists and parses marks a finished job: a rerun skips it and never
  rewrites it (resumable).
* Local process pool (default): a worker process that dies mid-job breaks the pool
  (``BrokenProcessPool``); the jobs that had not finished are resubmitted to a fresh pool,
  those that were running when it broke one at a time (so that a job that kills its worker is
  told apart from its neighbours); one that killed its worker ``retries + 1`` times is
  reported as failed.
* Dask (``scheduler="tcp://HOST:8786"`` or a ``distributed.Client``): the scheduler
  reschedules the tasks of a dead worker on another one; exceptions are retried ``retries``
  times. A scheduler address that does not answer within ``timeout`` seconds is a
  :class:`~gonio.errors.GonioError`.
"""

from __future__ import annotations

import importlib
import json
import logging
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from ..atomic import atomic_write, json_default
from ..backend import warn_once
from ..build import build_digest
from ..errors import GonioError

__all__ = [
    "BatchReport",
    "Job",
    "check_timeout",
    "connect",
    "die_with_parent",
    "done_payload",
    "done_result",
    "execute_job",
    "result_path",
    "run_batch",
    "scheduler_address",
]

RESULT_FORMAT = 1
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=+-]*$")
ProgressFn = Callable[[str, str, Mapping[str, Any] | None], None]


@dataclass(frozen=True)
class Job:
    """One independent unit of work.

    Parameters
    ----------
    name
        Unique, file-name safe (letters, digits, ``. _ = + -``); the result file is
        ``<name>.json``.
    func
        ``"package.module:function"`` (resolved in the worker) or a module-level callable.
    kwargs
        Keyword arguments (picklable); the function returns a JSON-serialisable dict.
    fingerprint
        What the result depends on (e.g. a hash of the settings and data). A stored result with
        a different fingerprint is not this job's: :func:`run_batch` refuses to reuse or
        overwrite it (:class:`GonioError`).
    """

    name: str
    func: str | Callable[..., Mapping[str, Any]]
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    fingerprint: str = ""

    def __post_init__(self) -> None:
        if not NAME_RE.match(self.name):
            raise GonioError(
                f"job name {self.name!r}: use letters, digits and . _ = + - only "
                "(it becomes a file name)"
            )


@dataclass
class BatchReport:
    """What :func:`run_batch` did: every finished result, and what ran, was skipped, failed."""

    results: dict[str, dict[str, Any]]
    ran: list[str]
    skipped: list[str]
    failed: dict[str, str]
    time_s: float
    backend: str
    pool_restarts: int = 0

    @property
    def complete(self) -> bool:
        return not self.failed


def result_path(out_dir: str | os.PathLike[str], name: str) -> Path:
    """Where the result of job ``name`` lives."""
    return Path(out_dir) / f"{name}.json"


def done_result(
    out_dir: str | os.PathLike[str], name: str, fingerprint: str | None = None
) -> dict[str, Any] | None:
    """The stored result of a finished job, or ``None`` if it has not finished.

    With ``fingerprint``, a result stored with another fingerprint raises :class:`GonioError`
    (it was made with other settings; it is never silently reused nor overwritten).
    """
    d = done_payload(out_dir, name, fingerprint)
    return None if d is None else dict(d["result"])


def done_payload(
    out_dir: str | os.PathLike[str], name: str, fingerprint: str | None = None
) -> dict[str, Any] | None:
    """:func:`done_result`'s whole record: the result with its ``fingerprint`` and the
    ``gonio_build`` that wrote it (:func:`gonio.build.build_digest`; absent in older ones)."""
    path = result_path(out_dir, name)
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None  # not ours / damaged by something else: run again, never trust it
    if not isinstance(d, dict) or d.get("gonio_batch") != RESULT_FORMAT or d.get("job") != name:
        return None
    if fingerprint is not None and d.get("fingerprint", "") != fingerprint:
        raise GonioError(
            f"{path}: this job was run with other settings or data; use a new output folder "
            "(finished results are never overwritten)"
        )
    return d


def _resolve(func: str | Callable[..., Mapping[str, Any]]) -> Callable[..., Mapping[str, Any]]:
    if callable(func):
        return func
    module, _, attr = func.partition(":")
    if not module or not attr:
        raise GonioError(f"job function {func!r}: expected 'package.module:function'")
    try:
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise GonioError(f"job function {func!r}: {exc}") from None
    return obj  # type: ignore[no-any-return]


def execute_job(job: Job) -> dict[str, Any]:
    """Run one job in the current process (what a worker does)."""
    out = _resolve(job.func)(**dict(job.kwargs))
    if not isinstance(out, Mapping):
        raise GonioError(f"job {job.name}: function returned {type(out).__name__}, not a dict")
    return dict(out)


def _execute_marked(job: Job, marker_dir: str) -> dict[str, Any]:
    """Pool worker: leave a marker while the job runs, to tell who was in a dead worker."""
    marker = Path(marker_dir) / f"{job.name}.running"
    marker.write_text(str(os.getpid()))
    try:
        return execute_job(job)
    finally:
        marker.unlink(missing_ok=True)


def die_with_parent(parent: int) -> None:
    """Make this process exit when process ``parent`` dies, however it dies (``kill -9``).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills us when the parent goes).
    Everywhere: a daemon thread that polls ``os.getppid()`` twice a second (we are re-parented
    when the parent dies), which also covers a parent that died before the ``prctl``.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no libc / prctl
            pass
    if os.getppid() != parent:  # already orphaned
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="gonio-parent-watch", daemon=True).start()


def _init_worker(threads: int, parent: int | None = None) -> None:
    """Pool worker start-up: die with the parent; share the cores between workers.

    Dr.Jit's LLVM thread pool defaults to one thread per core in *every* process; with several
    workers that oversubscribes the machine, so each worker gets ``threads`` of them.
    """
    if parent is not None:
        die_with_parent(parent)
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    # the parent has already said which engines this machine has (run_jobs): workers stay quiet
    logging.getLogger("gonio").setLevel(logging.ERROR)
    try:
        import drjit as dr

        dr.set_thread_count(threads)
    except (ImportError, AttributeError):  # pragma: no cover - numpy-only installs
        pass


def _write_result(out_dir: Path, job: Job, result: Mapping[str, Any]) -> None:
    payload = {
        "gonio_batch": RESULT_FORMAT,
        "job": job.name,
        "fingerprint": job.fingerprint,
        "gonio_build": build_digest(),
        "result": dict(result),
    }
    with atomic_write(result_path(out_dir, job.name), "w") as fh:
        json.dump(payload, fh, indent=2, default=json_default)
        fh.write("\n")


def _check_jobs(jobs: Iterable[Job]) -> list[Job]:
    jobs = list(jobs)
    seen: set[str] = set()
    for job in jobs:
        if not isinstance(job, Job):
            raise GonioError(f"not a Job: {job!r}")
        if job.name in seen:
            raise GonioError(f"duplicate job name {job.name!r}")
        seen.add(job.name)
    return jobs


def run_batch(
    jobs: Iterable[Job],
    out_dir: str | os.PathLike[str],
    *,
    scheduler: Any = None,
    workers: int = 2,
    retries: int = 3,
    timeout: float = 10.0,
    progress: ProgressFn | None = None,
) -> BatchReport:
    """Run every job that has no result yet; write each result atomically as it arrives.

    Parameters
    ----------
    jobs
        Jobs with unique names.
    out_dir
        Folder of result files (created if missing).
    scheduler
        ``None`` for a local process pool of ``workers`` processes (``workers=0``: run in this
        process), a Dask scheduler address (``"tcp://HOST:8786"``) or a ``distributed.Client``.
    retries
        How often a job is retried after its worker died (pool) or it raised (Dask).
    timeout
        Seconds to wait for a Dask scheduler to answer.
    progress
        ``progress(name, status, result)`` with status ``skipped``, ``done`` or ``failed``.
    """
    refuse_in_worker_start()
    t0 = time.perf_counter()
    jobs = _check_jobs(jobs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    skipped: list[str] = []
    todo: list[Job] = []
    for job in jobs:
        prior = done_result(out, job.name, job.fingerprint)
        if prior is None:
            todo.append(job)
        else:
            results[job.name] = prior
            skipped.append(job.name)
            if progress:
                progress(job.name, "skipped", prior)
    state = _RunState(out, results, progress)
    if not todo:
        backend = "none"
    elif scheduler is None and workers <= 0:
        backend = "serial"
        _run_serial(todo, state)
    elif scheduler is None:
        backend = f"process pool ({workers} workers)"
        _run_pool(todo, state, workers, retries)
    else:
        backend = _run_dask(todo, state, scheduler, retries, timeout)
    return BatchReport(
        results={j.name: results[j.name] for j in jobs if j.name in results},
        ran=state.ran,
        skipped=skipped,
        failed=state.failed,
        time_s=time.perf_counter() - t0,
        backend=backend,
        pool_restarts=state.restarts,
    )


@dataclass
class _RunState:
    out: Path
    results: dict[str, dict[str, Any]]
    progress: ProgressFn | None
    ran: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    restarts: int = 0

    def done(self, job: Job, result: Mapping[str, Any]) -> None:
        _write_result(self.out, job, result)
        self.results[job.name] = dict(result)
        self.ran.append(job.name)
        if self.progress:
            self.progress(job.name, "done", result)

    def fail(self, job: Job, message: str) -> None:
        self.failed[job.name] = message
        if self.progress:
            self.progress(job.name, "failed", None)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, GonioError):
        return str(exc)
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" ({tb[-1].filename}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}"


def _run_serial(todo: list[Job], state: _RunState) -> None:
    for job in todo:
        try:
            result = execute_job(job)
        except Exception as exc:  # a job's failure is reported, the batch goes on
            state.fail(job, _describe(exc))
        else:
            state.done(job, result)


STILLBORN = (
    "the worker processes died {n} times in a row before any job started; a script that calls "
    'run_study or run_batch must call it under `if __name__ == "__main__":` (the pool starts '
    "its workers with spawn, which runs the main module again), or use workers=0"
)


def refuse_in_worker_start() -> None:
    """:class:`GonioError` when called while a spawned worker imports the parent's main module
    (a script without the ``__main__`` guard would start a study in every worker)."""
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise GonioError(
            "gonio: a study or batch started while a worker process was starting; put the "
            'call under `if __name__ == "__main__":` in your script (or use workers=0)'
        )


def _run_pool(todo: list[Job], state: _RunState, workers: int, retries: int) -> None:
    """Rounds on fresh pools until every job finished or failed.

    A worker death breaks the whole pool, and every job running at that moment (each leaves a
    marker file while it runs) is a suspect. Suspects are then run one at a time on a pool of
    one worker, where a death has exactly one cause: that job's count of deaths goes up, and
    after ``retries + 1`` deaths it is reported as failed. Jobs that were only queued are simply
    resubmitted.
    """
    deaths: dict[str, int] = {}
    suspects: set[str] = set()
    pending = list(todo)
    stillborn = 0  # pools in a row that broke before any of their jobs started or finished
    marker_dir = tempfile.mkdtemp(prefix="gonio-batch-")
    try:
        while pending:
            normal = [j for j in pending if j.name not in suspects]
            batch, n = (normal, workers) if normal else (pending, 1)
            rest = [j for j in pending if j.name not in {b.name for b in batch}]
            before = len(state.ran) + len(state.failed)
            running, queued = _pool_round(batch, state, n, marker_dir)
            if running or queued:
                state.restarts += 1
            progressed = running or len(state.ran) + len(state.failed) > before
            stillborn = 0 if progressed or not queued else stillborn + 1
            if stillborn > retries:
                for job in rest + queued:
                    state.fail(job, STILLBORN.format(n=stillborn))
                return
            for job in running:
                if n == 1:  # the only job running: it killed its worker
                    deaths[job.name] = deaths.get(job.name, 0) + 1
                    if deaths[job.name] > retries:
                        state.fail(job, f"its worker process died {deaths[job.name]} times")
                        continue
                suspects.add(job.name)
                queued.append(job)
            pending = rest + queued
    finally:
        shutil.rmtree(marker_dir, ignore_errors=True)


def _pool_round(
    pending: list[Job], state: _RunState, workers: int, marker_dir: str
) -> tuple[list[Job], list[Job]]:
    """Run ``pending`` on a fresh pool. After a worker died: ``(running, queued)``, the
    unfinished jobs that were running in a worker at that moment and those only queued."""
    # spawn: workers start clean (no forked LLVM / Mitsuba thread state)
    threads = max(1, (os.cpu_count() or 1) // workers)
    from ..backend import has_llvm

    if not has_llvm():  # said once here; the workers are silent
        warn_once("fit-numpy", "fitting on the numpy float64 path (no Dr.Jit LLVM backend)")
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(threads, os.getpid()),
    )
    futures: dict[Future[dict[str, Any]], Job] = {
        pool.submit(_execute_marked, job, marker_dir): job for job in pending
    }
    broken: list[Job] = []
    try:
        remaining = set(futures)
        while remaining:
            finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
            for fut in finished:
                job = futures[fut]
                exc = fut.exception()
                if isinstance(exc, BrokenProcessPool):
                    broken.append(job)
                elif exc is not None:
                    state.fail(job, _describe(exc))
                else:
                    state.done(job, fut.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    running, queued = [], []
    for job in broken:
        marker = Path(marker_dir) / f"{job.name}.running"
        if marker.exists():
            marker.unlink(missing_ok=True)
            running.append(job)
        else:
            queued.append(job)
    return running, queued


SCHEMES = ("tcp", "tls", "inproc", "ws", "wss", "ucx")


def check_timeout(timeout: Any) -> float:
    """A scheduler timeout in seconds: a finite number > 0 (:class:`GonioError` otherwise)."""
    try:
        value = float(timeout)
    except (TypeError, ValueError):
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise GonioError(f"timeout must be a finite number of seconds > 0, got {timeout!r}")
    return value


def scheduler_address(scheduler: str) -> str:
    """``HOST:PORT`` or ``SCHEME://HOST:PORT`` -> a Dask address (``tcp://`` by default);
    an unknown scheme or an empty host is a :class:`GonioError`."""
    address = str(scheduler).strip()
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in SCHEMES:
        raise GonioError(
            f"scheduler {scheduler!r}: unknown scheme {scheme + '://'!r} "
            f"(use {', '.join(s + '://' for s in SCHEMES)}, e.g. tcp://HOST:8786)"
        )
    host = rest.rsplit(":", 1)[0] if scheme != "inproc" else rest
    if not host or "/" in rest.rstrip("/") or any(c.isspace() for c in rest):
        raise GonioError(f"scheduler {scheduler!r}: expected {scheme}://HOST:PORT")
    return f"{scheme}://{rest}"


def connect(scheduler: Any, timeout: float = 10.0) -> tuple[Any, bool]:
    """A ``distributed.Client`` and whether we own it (and must close it)."""
    timeout = check_timeout(timeout)
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a dependency
        raise GonioError("a Dask scheduler needs the 'distributed' package") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    address = scheduler_address(scheduler)
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise GonioError(
            f"Dask scheduler {address} did not answer within {timeout:g} s ({type(exc).__name__})"
        ) from None
    return client, True


def _run_dask(
    todo: list[Job], state: _RunState, scheduler: Any, retries: int, timeout: float
) -> str:
    from distributed import as_completed

    client, owned = connect(scheduler, timeout)
    token = uuid.uuid4().hex[:8]
    try:
        futures = {
            client.submit(
                execute_job, job, key=f"gonio-{job.name}-{token}", retries=retries, pure=False
            ): job
            for job in todo
        }
        for fut in as_completed(list(futures)):
            job = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # KilledWorker after too many deaths, or the job raised
                state.fail(job, _describe(exc))
            else:
                state.done(job, result)
            fut.release()
        return f"dask ({client.scheduler.address})"
    finally:
        if owned:
            client.close()
