"""The corpus of hostile and careless inputs (issue 16), run as real CLI invocations.

Every case runs ``gonio ...`` in-process (typer's CliRunner) in a fresh copy of a small
workspace of good inputs, after its ``setup`` has planted the bad input, and asserts:

* exit code 2 and exactly one line on stderr, containing every ``needle`` (the file and the
  field, row or value);
* nothing written: the workspace holds exactly the same files, byte for byte, afterwards
  (so no input changed, no output appeared and no temporary file survived).

To cover a new command, add ``Case(...)`` rows to ``hostile_cases.CASES`` or
``hostile_cases_merged.MERGED_CASES`` (``args`` are relative to the
workspace, see :func:`workspace` for the files it holds; ``setup`` may write more).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import stat
import tempfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.data import published_fit
from gonio.material import Material, sample_material
from gonio.models import get_model
from hostile_cases import CASES as BASE_CASES
from hostile_cases_merged import MERGED_CASES
from hostile_setups import Case, measure_files

runner = CliRunner()
BMP = published_fit("abc", "blue-metallic-paint")
# commands that only print (nothing to overwrite, no output folder)
READ_ONLY_COMMANDS = {"info", "models"}
CASES = [*BASE_CASES, *MERGED_CASES]


# ---------------------------------------------------------------------- the workspace
@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Good inputs: ``mat.json`` (ABC), ``t.csv`` (+ sidecar), ``rig.toml`` with the Lambertian
    photographs ``s.tiff``/``w.tiff`` (16 bit) that ``gonio measure`` accepts."""
    d = tmp_path_factory.mktemp("corpus")
    mat = Material(get_model("abc"), BMP, name="bmp")
    mat.save(d / "mat.json")
    sample_material(mat, step=5.0).write(d / "t.csv")
    measure_files(d)
    return d


def snapshot(d: Path) -> dict[str, str]:
    """Every file under ``d`` (hidden ones too, symlinks by target) -> content hash."""
    out = {}
    for p in sorted(d.rglob("*")):
        rel = str(p.relative_to(d))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "dir"
    return out


def _under(path: object, folder: Path) -> bool:
    try:
        p = Path(os.fsdecode(path)).absolute()  # type: ignore[arg-type]
    except TypeError:
        return False
    return p == folder or folder in p.parents


def make_unwritable(ro: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``chmod 555`` the folder ``ro``; as root (who may write anyway) the three calls by which
    gonio learns it may not write there (``os.access``, ``tempfile.mkstemp``, ``os.mkdir``)
    answer as they would for another user."""
    ro.mkdir(exist_ok=True)
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    if os.geteuid() != 0:
        return
    real_access, real_mkstemp, real_mkdir = os.access, tempfile.mkstemp, os.mkdir

    def access(path, mode, *args, **kwargs):  # type: ignore[no-untyped-def]
        if mode & os.W_OK and _under(path, ro):
            return False
        return real_access(path, mode, *args, **kwargs)

    def mkstemp(*args, dir=None, **kwargs):  # type: ignore[no-untyped-def]
        if dir is not None and _under(dir, ro):
            raise PermissionError(13, "Permission denied", str(dir))
        return real_mkstemp(*args, dir=dir, **kwargs)

    def mkdir(path, *args, **kwargs):  # type: ignore[no-untyped-def]
        if _under(Path(os.fsdecode(path)).absolute().parent, ro):
            raise PermissionError(13, "Permission denied", os.fsdecode(path))
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)
    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(os, "mkdir", mkdir)


def run_case(case: Case, workspace: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    d = tmp_path / "ws"
    shutil.copytree(workspace, d, symlinks=True)
    if case.setup is not None:
        case.setup(d)
    before = snapshot(d)
    monkeypatch.chdir(d)
    with monkeypatch.context() as mp:
        if case.readonly:
            make_unwritable(d / "ro", mp)
            before = snapshot(d)
        try:
            result = runner.invoke(app, list(case.args))
        finally:
            if case.readonly:
                (d / "ro").chmod(0o755)
    return result, before, snapshot(d)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_input(case: Case, workspace: Path, tmp_path: Path, monkeypatch) -> None:
    result, before, after = run_case(case, workspace, tmp_path, monkeypatch)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    for needle in case.needles:
        assert needle in lines[0], (needle, lines[0])
    assert after == before, "the command changed the workspace (wrote, replaced or left a file)"


def test_case_ids_are_unique() -> None:
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))


def test_every_command_is_in_the_corpus() -> None:
    """A new command gets the same treatment: each one has a bad-input case, and each one
    that writes has an unwritable-folder case."""
    import typer.main

    commands = set(typer.main.get_command(app).commands)  # type: ignore[attr-defined]
    tried = {c.args[0] for c in CASES}
    assert commands - READ_ONLY_COMMANDS <= tried, commands - READ_ONLY_COMMANDS - tried
    unwritable = {c.args[0] for c in CASES if c.readonly}
    assert commands - READ_ONLY_COMMANDS <= unwritable, commands - READ_ONLY_COMMANDS - unwritable


def test_workspace_is_good(workspace: Path, tmp_path: Path, monkeypatch) -> None:
    """The corpus' control: the untouched workspace passes, so each case fails for its own
    planted fault only."""
    d = tmp_path / "ws"
    shutil.copytree(workspace, d, symlinks=True)
    monkeypatch.chdir(d)
    for args in (
        ["eval", "mat.json", "t.csv"],
        ["measure", "rig.toml", "-o", "m.csv"],
        [
            "sample",
            "mat.json",
            "-o",
            "o.csv",
            "--capture",
            "--points",
            "50",
            "--noise",
            "0.01",
            "--seed",
            "0",
        ],
    ):
        r = runner.invoke(app, args)
        assert r.exit_code == 0, (args, r.output)
    assert math.isfinite(
        float(json.loads(runner.invoke(app, ["eval", "mat.json", "t.csv", "--json"]).stdout)["M2"])
    )
