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


def test_sigterm_inside_a_finaliser_still_ends_the_run_with_143() -> None:
    """A SIGTERM whose exception lands in a ``__del__`` is only printed by Python ("Exception
    ignored"); the guarded block still ends with SystemExit(143), never a normal exit."""
    import gc
    import signal

    from gonio.atomic import sigterm_raises

    class Finalised:
        def __del__(self) -> None:
            signal.raise_signal(signal.SIGTERM)  # the handler runs, and raises, in here

    ran_on = []
    with pytest.raises(SystemExit) as exc, sigterm_raises():
        x = Finalised()
        del x
        gc.collect()
        ran_on.append(True)  # the block went on: the exception was swallowed
    assert ran_on == [True] and exc.value.code == 143
    with sigterm_raises():  # a fresh block: nothing left over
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
