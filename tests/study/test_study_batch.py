"""Batch runner: local pool and a real Dask LocalCluster of processes; resumable, crash-safe."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from gonio.errors import GonioError
from gonio.study.batch import Job, done_result, result_path, run_batch
from study import batch_jobs

SEEDS = [1, 2, 3, 4, 5]


def plain_jobs() -> list[Job]:
    return [Job(f"job-{s}", "study.batch_jobs:seeded_sum", {"seed": s}) for s in SEEDS]


def deterministic(results: dict) -> dict:
    """Results without the worker pid (which differs between runs by design)."""
    return {k: {kk: vv for kk, vv in v.items() if kk != "pid"} for k, v in results.items()}


def expected() -> dict:
    return deterministic({f"job-{s}": batch_jobs.seeded_sum(s) for s in SEEDS})


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cl,
        distributed.Client(cl) as client,
    ):
        yield cl, client


def test_serial_matches_direct_calls(tmp_path: Path) -> None:
    report = run_batch(plain_jobs(), tmp_path, workers=0)
    assert report.complete and sorted(report.ran) == sorted(expected())
    assert deterministic(report.results) == expected()
    for s in SEEDS:  # on disk, in the documented format
        d = json.loads(result_path(tmp_path, f"job-{s}").read_text())
        assert d["job"] == f"job-{s}" and d["result"]["sum"] == expected()[f"job-{s}"]["sum"]


def test_pool_runs_in_other_processes_and_resumes(tmp_path: Path) -> None:
    import os

    report = run_batch(plain_jobs(), tmp_path, workers=2)
    assert report.complete and deterministic(report.results) == expected()
    assert all(r["pid"] != os.getpid() for r in report.results.values())
    mtimes = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = run_batch(plain_jobs(), tmp_path, workers=2)
    assert again.ran == [] and sorted(again.skipped) == sorted(expected())
    assert again.results == report.results
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == mtimes


def test_pool_worker_death_is_retried(tmp_path: Path) -> None:
    jobs = plain_jobs()
    jobs[2] = Job("job-3", "study.batch_jobs:die_once", {"seed": 3, "marker": str(tmp_path / "m")})
    report = run_batch(jobs, tmp_path / "out", workers=2)
    assert (tmp_path / "m").exists(), "the job did kill its worker"
    assert report.pool_restarts >= 1
    assert report.complete and deterministic(report.results) == expected()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        f"job-{s}.json" for s in SEEDS
    )


def test_pool_gives_up_on_a_job_that_always_kills_its_worker(tmp_path: Path) -> None:
    jobs = [*plain_jobs()[:2], Job("poison", "study.batch_jobs:always_die", {"seed": 0})]
    report = run_batch(jobs, tmp_path, workers=2, retries=1)
    assert list(report.failed) == ["poison"] and "died 2 times" in report.failed["poison"]
    assert deterministic(report.results) == {k: expected()[k] for k in ("job-1", "job-2")}
    assert done_result(tmp_path, "poison") is None


def test_failing_job_is_reported_and_rerun_later(tmp_path: Path) -> None:
    jobs = [*plain_jobs()[:1], Job("bad", "study.batch_jobs:raises", {"seed": 7})]
    report = run_batch(jobs, tmp_path, workers=0)
    assert "ValueError: bad seed 7" in report.failed["bad"]
    assert not result_path(tmp_path, "bad").exists()
    again = run_batch(
        [*plain_jobs()[:1], Job("bad", "study.batch_jobs:seeded_sum", {"seed": 7})],
        tmp_path,
        workers=0,
    )
    assert again.skipped == ["job-1"] and again.ran == ["bad"]


def test_damaged_result_file_is_rerun_not_trusted(tmp_path: Path) -> None:
    result_path(tmp_path, "job-1").write_text("{ half writ")
    report = run_batch(plain_jobs()[:1], tmp_path, workers=0)
    assert report.ran == ["job-1"]
    assert done_result(tmp_path, "job-1")["sum"] == expected()["job-1"]["sum"]


def test_bad_job_specs() -> None:
    with pytest.raises(GonioError, match="file name"):
        Job("a/b", "study.batch_jobs:seeded_sum")
    with pytest.raises(GonioError, match="duplicate job name 'x'"):
        run_batch([Job("x", "m:f"), Job("x", "m:f")], "unused-dir-never-created", workers=0)


def test_unreachable_scheduler_is_one_clear_error(tmp_path: Path) -> None:
    t0 = time.perf_counter()
    with pytest.raises(GonioError, match=r"tcp://127.0.0.1:9 did not answer within 1 s"):
        run_batch(plain_jobs(), tmp_path, scheduler="127.0.0.1:9", timeout=1.0)
    assert time.perf_counter() - t0 < 8
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_dask_cluster_matches_local_run(tmp_path: Path, cluster) -> None:
    cl, client = cluster
    local = run_batch(plain_jobs(), tmp_path / "local", workers=0)
    on_dask = run_batch(plain_jobs(), tmp_path / "dask", scheduler=client)
    assert on_dask.complete and on_dask.backend.startswith("dask")
    assert deterministic(on_dask.results) == deterministic(local.results)
    by_address = run_batch(plain_jobs(), tmp_path / "addr", scheduler=cl.scheduler_address)
    assert deterministic(by_address.results) == deterministic(local.results)


@pytest.mark.slow
def test_dask_worker_killed_mid_batch_loses_nothing(tmp_path: Path, cluster) -> None:
    _, client = cluster
    jobs = plain_jobs()
    jobs[1] = Job("job-2", "study.batch_jobs:die_once", {"seed": 2, "marker": str(tmp_path / "m")})
    report = run_batch(jobs, tmp_path / "out", scheduler=client)
    assert (tmp_path / "m").exists(), "the job did kill its worker"
    assert report.complete and deterministic(report.results) == expected()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        f"job-{s}.json" for s in SEEDS
    )
    client.wait_for_workers(2, timeout=30)  # the nanny restarted the dead worker


@pytest.mark.slow
def test_study_on_dask_matches_local_pool(tmp_path: Path, cluster) -> None:
    from gonio.study.study import load_study, run_study
    from study.study_helpers import study_text, write_inputs

    _, client = cluster
    write_inputs(tmp_path)
    (tmp_path / "study.toml").write_text(study_text())
    study = load_study(tmp_path / "study.toml")
    local = run_study(study, tmp_path / "local", workers=0, report=False)
    on_dask = run_study(study, tmp_path / "dask", scheduler=client, report=False)
    assert on_dask.batch.backend.startswith("dask") and not on_dask.failed
    strip = [{k: v for k, v in r.items() if k != "time_s"} for r in local.rows]
    assert [{k: v for k, v in r.items() if k != "time_s"} for r in on_dask.rows] == strip
    for r in local.rows:
        a = (tmp_path / "local" / "materials" / f"{r['job']}.json").read_text()
        b = (tmp_path / "dask" / "materials" / f"{r['job']}.json").read_text()
        assert json.loads(a)["parameters"] == json.loads(b)["parameters"]


@pytest.mark.slow
def test_cli_scheduler_address_runs_the_study_on_dask(tmp_path: Path, cluster) -> None:
    from typer.testing import CliRunner

    from gonio.cli.main import app
    from study.study_helpers import study_text, write_inputs

    cl, _ = cluster
    write_inputs(tmp_path)
    (tmp_path / "study.toml").write_text(study_text())
    args = ["study", str(tmp_path / "study.toml"), "-o", str(tmp_path / "out"), "--json"]
    res = CliRunner().invoke(app, [*args, "--scheduler", cl.scheduler_address, "--quiet"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert len(out["rows"]) == 4 and not out["failed"]
    state = json.loads((tmp_path / "out" / "study.json").read_text())
    assert state["finished"] == 4 and state["backend"].startswith("dask")


def test_script_without_main_guard_stops_naming_the_guard(tmp_path: Path) -> None:
    """Spawned workers run an unguarded script again: each refuses to start a batch itself,
    and the parent gives up after ``retries + 1`` pools in a row died before any job."""
    import os
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text(
        "import json\n"
        "from gonio.study.batch import Job, run_batch\n"
        f"report = run_batch([Job('job-1', 'study.batch_jobs:seeded_sum', {{'seed': 1}})], "
        f"{str(tmp_path / 'out')!r}, workers=2, retries=1)\n"
        "print(json.dumps(report.failed))\n"
    )
    tests = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": tests + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env,
        cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    failed = json.loads(done.stdout.strip().splitlines()[-1])
    assert list(failed) == ["job-1"]
    assert "died 2 times in a row before any job started" in failed["job-1"]
    assert 'if __name__ == "__main__":' in failed["job-1"]
    assert "put the call under" in done.stderr  # what each worker said before it died
    assert not (tmp_path / "out" / "job-1.json").exists()
