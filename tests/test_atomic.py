"""Atomic writes: all or nothing, with ordinary permissions."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from gonio.atomic import atomic_write
from gonio.errors import GonioError


def test_success_replaces_and_follows_umask(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    old = os.umask(0o022)
    try:
        with atomic_write(target, "w") as fh:
            fh.write("new")
    finally:
        os.umask(old)
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_failure_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_missing_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(GonioError, match="does not exist"), atomic_write(tmp_path / "a" / "b"):
        pass


def test_pending_outputs_names_what_the_transaction_will_write(tmp_path: Path) -> None:
    from gonio.atomic import pending_outputs, transaction

    assert pending_outputs() == {}
    with transaction():
        with atomic_write(tmp_path / "a.txt") as fh:
            fh.write("a")
        ((tmp, final),) = pending_outputs().items()
        assert final == tmp_path / "a.txt" and tmp.is_file() and not final.exists()
    assert pending_outputs() == {} and (tmp_path / "a.txt").read_text() == "a"
