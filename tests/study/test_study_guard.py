"""Studies against careless input and concurrent runs (issue 16, "Studies"): every setting is
validated while parsing, a failed run still records its failures, one run per output folder,
bad scheduler / timeout options are one line."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.study.lock import LOCK_NAME, StudyLocked, study_lock
from study.study_helpers import study_text, write_inputs

runner = CliRunner()
SRC = str(Path(__file__).parents[2] / "src")


def run(*args: object) -> object:
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture
def study(tmp_path: Path) -> Path:
    write_inputs(tmp_path)
    path = tmp_path / "study.toml"
    path.write_text(study_text())
    return path


def _fit(line: str) -> Callable[[str], str]:
    key = line.split("=")[0].strip()
    return lambda t: t.replace(f"{key} = 16\n", "").replace("[fit]", f"[fit]\n{line}")


def _report(line: str) -> Callable[[str], str]:
    return lambda t: t.replace("renders = false", line)


# case -> (change of the study text, what the one error line must name)
LATE = {
    "inverted bounds": (_fit('bounds = "B=1e6:10"'), "lower bound 1e+06 > upper bound 10"),
    "bad engine": (_fit('engine = "gpu"'), "fit.engine: must be one of auto, drjit, numpy"),
    "population 0": (_fit("population = 0"), "fit.population: must be an integer >= 4, got 0"),
    "population x": (_fit('population = "x"'), "fit.population: must be an integer >= 4"),
    "nan tol": (_fit("tol = nan"), "fit.tol: must be a finite number >= 0, got nan"),
    "short x0": (_fit("x0 = [1.0, 2.0]"), "x0 must be 9 finite numbers"),
    "x0 not numbers": (_fit('x0 = ["a"]'), "model 'abc'"),
    "restarts 0": (_fit("restarts = 0"), "fit.restarts: must be an integer >= 1"),
    "renders string": (_report('renders = "false"'), "[report] renders: must be true or false"),
    "render width": (_report("renders = false\nrender_width = -3"), "[report] render_width"),
    "render spp": (_report('renders = false\nrender_spp = "x"'), "[report] render_spp"),
    "channels": (_report('renders = false\nslices_channels = "Q"'), "[report] slices_channels"),
    "render subsets": (_report('renders = false\nrender_subsets = ["nope"]'), "render_subsets"),
}


@pytest.mark.parametrize("case", sorted(LATE))
def test_settings_are_validated_while_parsing(case: str, study: Path, tmp_path: Path) -> None:
    """Each of these used to pass parsing and fail in every job, or after all the fits
    (``[report]``), or (``renders = "false"``) render anyway."""
    change, message = LATE[case]
    study.write_text(change(study_text()))
    out = tmp_path / "out"
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert message in res.output, res.output
    assert str(study) in res.output  # names the file
    assert len(res.output.strip().splitlines()) == 1, res.output
    assert not out.exists(), "validation happens before anything is written"


def _always_fails(**_kw: object) -> dict:
    raise GonioError("this job always fails")


def test_study_json_records_failures_when_every_job_fails(
    study: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gonio.study.run as run_mod
    from gonio.study.schema import load_study

    monkeypatch.setattr(run_mod, "fit_job", _always_fails)  # workers = 0: resolved here
    out = tmp_path / "out"
    res = run_mod.run_study(load_study(study), out, workers=0)
    assert len(res.failed) == 4 and not res.rows
    state = json.loads((out / "study.json").read_text())
    assert state["finished"] == 0
    assert set(state["failed"]) == {f.name for f in load_study(study).fits}
    assert all("always fails" in m for m in state["failed"].values())


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--scheduler", "foo://bar"), "unknown scheme 'foo://'"),
        (("--scheduler", "tcp://"), "expected tcp://HOST:PORT"),
        (("--timeout", "nan"), "timeout must be a finite number of seconds > 0, got nan"),
        (("--timeout", "-1"), "timeout must be a finite number of seconds > 0, got -1"),
        (("--timeout", "0", "--scheduler", "tcp://127.0.0.1:9"), "timeout must be"),
    ],
)
def test_bad_scheduler_or_timeout_is_one_line_and_quick(
    args: tuple[str, ...], message: str, study: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    t0 = time.perf_counter()
    res = run("study", study, "-o", out, "--quiet", *args)
    assert time.perf_counter() - t0 < 3.0, "refused before any connection attempt"
    assert res.exit_code == 2, res.output
    assert message in res.output and len(res.output.strip().splitlines()) == 1, res.output
    assert not out.exists()


HOLD = """
import sys, time
from gonio.study.lock import study_lock
with study_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def _holder(out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
    return proc


def test_second_run_into_a_locked_folder_fails_naming_the_holder(
    study: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    holder = _holder(out)
    try:
        res = run("study", study, "-o", out, "--quiet")
        assert res.exit_code == 2, res.output
        assert len(res.output.strip().splitlines()) == 1, res.output
        assert f"pid {holder.pid}" in res.output and "another gonio study" in res.output
        assert not (out / "jobs").exists(), "the second run wrote nothing"
    finally:
        holder.send_signal(signal.SIGKILL)  # dies holding the lock: it is now stale
        holder.wait()
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 0, res.output
    assert (out / "err_table.csv").is_file()


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    tmp_path.joinpath(LOCK_NAME).write_text(
        json.dumps({"pid": dead.pid, "host": "h", "started": 0, "command": "gonio study"})
    )
    with study_lock(tmp_path) as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()
        with study_lock(tmp_path):  # re-entrant in one process
            pass
        assert json.loads(path.read_text())["pid"] == os.getpid()


def test_lock_refuses_a_live_holder(tmp_path: Path) -> None:
    holder = _holder(tmp_path)
    try:
        with pytest.raises(StudyLocked, match=f"pid {holder.pid}"), study_lock(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()


def _drop_rows(path: Path, keep: int) -> None:
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[: keep + 1]))


def test_an_edited_input_table_is_never_reused(study: Path, tmp_path: Path) -> None:
    """Removing rows from an input table used to reuse the cached data and the old results
    (the fingerprint covered paths and options, not content)."""
    out = tmp_path / "out"
    assert run("study", study, "-o", out, "--quiet").exit_code == 0
    table = tmp_path / "matte.csv"
    stamp = table.stat().st_mtime_ns
    os.utime(table, ns=(stamp + 10**9, stamp + 10**9))  # touched, same bytes: still reused
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 0, res.output
    _drop_rows(table, 200)
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert f"input file {table.resolve()} of sample 'matte' has changed" in res.output
    assert len(res.output.strip().splitlines()) == 1, res.output


def test_file_digest_hashes_bytes_with_a_size_and_mtime_shortcut(tmp_path: Path) -> None:
    import hashlib

    from gonio.study.data import file_digest

    f = tmp_path / "t.csv"
    f.write_bytes(b"abc")
    known: dict = {}
    assert file_digest(f, known) == hashlib.sha256(b"abc").hexdigest()
    known[str(f)]["sha256"] = "cached"  # same size and mtime: the shortcut answers
    assert file_digest(f, known) == "cached"
    f.write_bytes(b"abcd")  # new size: read again
    assert file_digest(f, known) == hashlib.sha256(b"abcd").hexdigest()


def test_a_rig_sample_depends_on_its_photographs() -> None:
    from gonio.measure.rig import load_rig
    from gonio.study.data import BUILTIN_RIG, input_files
    from gonio.study.schema import SampleSpec

    files = input_files(SampleSpec("s", "rig", str(BUILTIN_RIG)), "capture")
    rig = load_rig(BUILTIN_RIG, check_files=False)
    assert files[0] == BUILTIN_RIG.resolve()
    for cap in rig.captures:
        assert cap.sample.resolve() in files and cap.white.resolve() in files


SLOW_FIT = "population = 400\nmax_generations = 4000\nstall_generations = 4000\ntol = 0.0\n"


@pytest.mark.slow
def test_kill_9_of_a_study_leaves_no_worker_or_resource_tracker(tmp_path: Path) -> None:
    """``kill -9`` of ``gonio study`` used to leave its pool workers and the resource tracker
    running (> 36 s); they must die with their parent."""
    psutil = pytest.importorskip("psutil")
    write_inputs(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(study_text(fit=SLOW_FIT).replace("workers = 0", "workers = 2"))
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = "from gonio.cli.main import app; app()"
    proc = subprocess.Popen(
        [sys.executable, "-c", cmd, "study", str(study), "-o", str(tmp_path / "out"), "-q"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    kids: list = []
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        workers: list = []
        while time.monotonic() < deadline:
            kids = parent.children(recursive=True)
            workers = [k for k in kids if "pipe_handle" in " ".join(k.cmdline())]
            if len(workers) >= 2 and (tmp_path / "out" / "jobs").is_dir():
                break
            assert proc.poll() is None, "the study ended before its workers started"
            time.sleep(0.2)
        assert len(workers) >= 2, [k.cmdline() for k in parent.children(recursive=True)]
        kids = parent.children(recursive=True)  # workers and the resource tracker
        assert any("resource_tracker" in " ".join(k.cmdline()) for k in kids)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _, alive = psutil.wait_procs(kids, timeout=5)
        assert not alive, f"still running 5 s after kill -9: {[k.cmdline() for k in alive]}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for k in kids:  # never leave strays behind, even when the test fails
            with contextlib.suppress(psutil.Error):
                k.kill()


def _nan_row(table: Path) -> None:
    lines = table.read_text().splitlines()
    cells = lines[5].split(",")
    cells[lines[0].split(",").index("R")] = "nan"
    lines[5] = ",".join(cells)
    table.write_text("\n".join(lines) + "\n")


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_a_failed_preparation_leaves_nothing_behind(study: Path, tmp_path: Path) -> None:
    """A sample table with a NaN row failed (exit 2) but left DIR/data/input_digests.json
    and DIR/.gonio-study.lock behind; what was there before stays."""
    from gonio.study.run import prepare_jobs, run_study
    from gonio.study.schema import load_study

    _nan_row(tmp_path / "shiny.csv")
    out = tmp_path / "out"
    res = run("study", study, "-o", out / "deeper", "--quiet")
    assert res.exit_code == 2 and "row 5, column R is NaN" in res.output, res.output
    assert not out.exists()
    out.mkdir()
    (out / "data").mkdir()
    (out / "data" / "keep.txt").write_text("mine")
    (out / "notes.txt").write_text("mine")
    before = _tree(out)
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert _tree(out) == before
    for call in (prepare_jobs, lambda s, o: run_study(s, o, workers=0)):
        with pytest.raises(GonioError, match="NaN"):
            call(load_study(study), out)
        assert _tree(out) == before
        with pytest.raises(GonioError, match="NaN"):
            call(load_study(study), tmp_path / "new")
        assert not (tmp_path / "new").exists()
