"""A command's outputs appear together or not at all (issue 16): errors, full disks, SIGTERM."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.atomic import atomic_write, check_outputs, transaction
from gonio.cli.main import app
from gonio.data import published_fit
from gonio.errors import GonioError
from gonio.material import Material, sample_material
from gonio.models import get_model

runner = CliRunner()
MAT = Material(get_model("abc"), published_fit("abc", "blue-metallic-paint"), name="bmp")


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


def test_transaction_renames_together_or_not_at_all(tmp_path: Path) -> None:
    (tmp_path / "a.txt").write_text("old a")
    with transaction():
        with atomic_write(tmp_path / "a.txt") as fh:
            fh.write("new a")
        assert (tmp_path / "a.txt").read_text() == "old a"  # not before the end
        with atomic_write(tmp_path / "b.txt") as fh:
            fh.write("new b")
    assert _files(tmp_path) == {"a.txt": b"new a", "b.txt": b"new b"}
    with pytest.raises(RuntimeError), transaction():
        with atomic_write(tmp_path / "a.txt") as fh:
            fh.write("newer a")
        raise RuntimeError("the second output failed")
    assert _files(tmp_path) == {"a.txt": b"new a", "b.txt": b"new b"}  # no temp file either


def test_table_is_not_replaced_when_its_sidecar_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "t.csv"
    sample_material(MAT, step=10.0).write(path)
    before = _files(tmp_path)

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(json, "dump", full_disk)
    with pytest.raises(GonioError, match=r"t\.csv\.meta\.json: cannot write: No space left"):
        sample_material(MAT, step=5.0).write(path)
    assert _files(tmp_path) == before


def test_a_table_the_reader_refuses_is_never_written(tmp_path: Path) -> None:
    tbl = sample_material(MAT, step=10.0)
    rgb = tbl.rgb.copy()
    rgb[3, 1] = np.nan
    with pytest.raises(GonioError, match=r"G.*NaN"):
        tbl.with_rgb(rgb).write(tmp_path / "t.csv")
    tbl.meta["bad"] = float("nan")
    with pytest.raises(GonioError, match="metadata cannot be written as JSON"):
        tbl.write(tmp_path / "t.csv")
    assert list(tmp_path.iterdir()) == []


def test_failing_measure_plot_leaves_no_table(
    measure_workspace: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gonio.measure.measure_plots as measure_plots

    def broken_save(fig: object, path: Path, writer: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(measure_plots, "_save", broken_save)
    monkeypatch.chdir(measure_workspace)
    before = _files(measure_workspace)
    r = runner.invoke(app, ["measure", "rig.toml", "-o", "m.csv", "--plot", "plots"])
    assert r.exit_code == 2, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and "No space left" in r.stderr
    assert _files(measure_workspace) == before  # m.csv and its sidecar were never renamed


@pytest.fixture
def measure_workspace(tmp_path: Path) -> Path:
    from hostile_setups import measure_files

    measure_files(tmp_path)
    return tmp_path


def test_check_outputs_follows_symlinks_and_names_both_paths(tmp_path: Path) -> None:
    (tmp_path / "in.csv").write_text("x")
    os.symlink("in.csv", tmp_path / "out.csv")
    with pytest.raises(GonioError, match=r"out\.csv: output would overwrite the input .*in\.csv"):
        check_outputs([tmp_path / "in.csv"], [tmp_path / "out.csv"])
    with pytest.raises(GonioError, match="same file"):
        check_outputs([], [tmp_path / "a.csv", tmp_path / "." / "a.csv"])
    os.symlink("loop2", tmp_path / "loop1")
    os.symlink("loop1", tmp_path / "loop2")
    with pytest.raises(GonioError, match="loop1: cannot resolve"):
        check_outputs([], [tmp_path / "loop1"])


CHILD = """
import sys, time
import gonio.samples

def slow_write(fh, columns):  # the real CLI, with a writer that stalls half-way
    fh.write("wi_x,wi_y\\n0,0\\n")
    fh.flush()
    print("WRITING", flush=True)
    time.sleep(120)

gonio.samples.write_csv = slow_write
from gonio.cli.main import app
app(["sample", sys.argv[1], "-o", sys.argv[2]])
"""


def test_sigterm_during_a_write_leaves_nothing(tmp_path: Path) -> None:
    """A real process: SIGTERM while the table is half written removes the temporary file."""
    MAT.save(tmp_path / "m.json")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(CHILD), "m.json", "big.csv"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == b"WRITING", child.stderr.read()  # type: ignore[union-attr]
        temps = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        assert temps and temps[0].startswith(".big.csv."), temps
        child.send_signal(signal.SIGTERM)
        rc = child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert rc == 128 + signal.SIGTERM
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]
