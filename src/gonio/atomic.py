"""Safe output: atomic files, one transaction per command, outputs that never overwrite inputs.

* :class:`atomic_write` writes a file through a hidden temporary file beside it and renames
  it into place on success; on any error the temporary file is removed.
* :func:`transaction` groups the writes of a command: inside it every :class:`atomic_write`
  only *prepares* its temporary file; the renames happen together when the outermost
  transaction ends without error. On an error (or SIGTERM, see :func:`sigterm_raises`) every
  temporary file is removed and no output is touched. ``gonio.cli.common.guarded`` runs every
  command in one.
* :func:`check_outputs` refuses an output that resolves (symlinks followed) to an input or to
  another output of the same command, an output that is a folder, and a folder that is
  missing or not writable: one :class:`~gonio.errors.GonioError` naming both paths.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator
from contextvars import ContextVar
from pathlib import Path
from typing import Any

import numpy as np

from .errors import GonioError

__all__ = [
    "NewPaths",
    "atomic_write",
    "check_outputs",
    "json_default",
    "outside_transaction",
    "pending_outputs",
    "removing_new_files",
    "sigterm_raises",
    "table_files",
    "transaction",
]

PathLike = str | os.PathLike[str]


class _Transaction:
    """Temporary files waiting to be renamed onto their targets."""

    def __init__(self) -> None:
        self.pending: list[tuple[str, Path]] = []

    def commit(self) -> None:
        pending, self.pending = self.pending, []
        while pending:
            tmp, final = pending[0]
            try:
                os.replace(tmp, final)
            except OSError as exc:
                for left, _ in pending:
                    Path(left).unlink(missing_ok=True)
                raise GonioError(f"{final}: cannot write: {exc.strerror or exc}") from None
            pending.pop(0)

    def rollback(self) -> None:
        pending, self.pending = self.pending, []
        for tmp, _ in pending:
            Path(tmp).unlink(missing_ok=True)


_ACTIVE: ContextVar[_Transaction | None] = ContextVar("gonio_transaction", default=None)


@contextlib.contextmanager
def transaction() -> Iterator[None]:
    """All :class:`atomic_write` outputs inside become visible together, or not at all.

    Nested transactions join the outermost one. Code inside must not read back a file it
    wrote in the same transaction (it is not in place until the end).
    """
    if _ACTIVE.get() is not None:
        yield
        return
    tx = _Transaction()
    token = _ACTIVE.set(tx)
    try:
        yield
    except BaseException:
        tx.rollback()
        raise
    finally:
        _ACTIVE.reset(token)
    tx.commit()


def pending_outputs() -> dict[Path, Path]:
    """The current transaction's prepared writes: temporary file -> the output it becomes
    when the transaction commits (empty outside a transaction)."""
    tx = _ACTIVE.get()
    return {Path(tmp): final for tmp, final in tx.pending} if tx is not None else {}


@contextlib.contextmanager
def outside_transaction() -> Iterator[None]:
    """Inside, :class:`atomic_write` renames at once, so the code can read back what it wrote
    (``gonio export`` reads its file with the target's library). The caller removes those
    files itself when it fails afterwards."""
    token = _ACTIVE.set(None)
    try:
        yield
    finally:
        _ACTIVE.reset(token)


@contextlib.contextmanager
def removing_new_files(folder: PathLike) -> Iterator[None]:
    """On an exception inside, remove the files that appeared in ``folder`` meanwhile (the
    all-or-nothing of writes made :func:`outside_transaction`), then re-raise."""
    folder = Path(folder)
    before = set(folder.iterdir())
    try:
        yield
    except BaseException:
        for p in set(folder.iterdir()) - before:
            if p.is_file():
                p.unlink(missing_ok=True)
        raise


class NewPaths:
    """What is under ``root`` now, to remove later what appeared since (:meth:`remove`)."""

    def __init__(self, root: PathLike) -> None:
        self.root = Path(root)
        self.top = None  # the outermost missing folder of root's path
        for p in (self.root, *self.root.parents):
            if p.exists():
                break
            self.top = p
        exists = self.top is None and self.root.is_dir()
        self.before = set(self.root.rglob("*")) if exists else set()

    def remove(self) -> None:
        """Remove ``root`` and its parents if they were missing, else the files that are new
        under it and the new folders that are empty then; nothing that was there before."""
        if self.top is not None:
            shutil.rmtree(self.top, ignore_errors=True)
            return
        if not self.root.is_dir():
            return
        new = set(self.root.rglob("*")) - self.before
        for q in sorted(new, key=lambda q: len(q.parts), reverse=True):  # deepest first
            with contextlib.suppress(OSError):
                if q.is_dir() and not q.is_symlink():
                    q.rmdir()
                else:
                    q.unlink()


class _Terminated(SystemExit):
    """SIGTERM turned into an exception so that ``finally`` blocks clean up."""


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Inside, SIGTERM raises ``SystemExit(143)`` (main thread only), so temp files are removed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    received: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        received.append(128 + signum)
        raise _Terminated(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
        if received:  # raised where Python only prints "Exception ignored" (a finaliser)
            raise _Terminated(received[0])
    finally:
        signal.signal(signal.SIGTERM, old)


class atomic_write:
    """``with atomic_write(path, "w") as fh:`` writes to a temporary file, renamed on success.

    On an exception the temporary file is removed and ``path`` is left untouched. Inside a
    :func:`transaction` the rename waits for the end of the transaction. File-system errors
    (folder not writable, disk full, ``path`` is a folder) become a :class:`GonioError`.
    """

    def __init__(self, path: PathLike, mode: str = "w", **kwargs: Any) -> None:
        self.path = Path(path)
        self.mode = mode
        self.kwargs = kwargs

    def __enter__(self) -> Any:
        if not self.path.parent.is_dir():
            raise GonioError(f"{self.path}: folder {self.path.parent} does not exist")
        if self.path.is_dir():
            raise GonioError(f"{self.path}: is a folder, not a file to write")
        try:
            fd, self.tmp = tempfile.mkstemp(
                dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp"
            )
        except OSError as exc:
            raise GonioError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        os.chmod(self.tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs follow the umask
        self.fh = os.fdopen(fd, self.mode, **self.kwargs)
        return self.fh

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        try:
            self.fh.close()
        except OSError as err:  # e.g. disk full on the final flush
            exc_type, exc = type(err), err
        if exc_type is not None:
            Path(self.tmp).unlink(missing_ok=True)
            if isinstance(exc, OSError):
                raise GonioError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
            return
        tx = _ACTIVE.get()
        if tx is not None:
            tx.pending.append((self.tmp, self.path))
            return
        try:
            os.replace(self.tmp, self.path)
        except OSError as err:
            Path(self.tmp).unlink(missing_ok=True)
            raise GonioError(f"{self.path}: cannot write: {err.strerror or err}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ---------------------------------------------------------------------- inputs vs outputs
def table_files(path: PathLike | None) -> list[Path]:
    """The files a sample table occupies: ``T.csv`` also has ``T.csv.meta.json``."""
    if path is None:
        return []
    p = Path(path)
    return [p, p.with_name(p.name + ".meta.json")] if p.suffix.lower() == ".csv" else [p]


def _resolved(p: PathLike) -> Path:
    try:
        return Path(p).resolve()
    except (OSError, RuntimeError) as exc:  # symlink loop
        raise GonioError(f"{p}: cannot resolve the path ({exc})") from None


def check_outputs(
    inputs: Iterable[PathLike | None],
    outputs: Iterable[PathLike | None],
    *,
    creates_folders: bool = False,
) -> None:
    """Refuse outputs that would overwrite an input or each other, or cannot be written.

    Paths are compared after resolving symlinks and ``..``. ``None`` entries and material
    specs such as ``nbrdf:NAME`` are skipped. ``creates_folders``: the command makes missing
    output folders, so the nearest existing one must be writable. Raises one
    :class:`GonioError` naming both paths.
    """
    ins = [(p, _resolved(p)) for p in inputs if p is not None and not _is_spec(p)]
    seen: dict[Path, PathLike] = {}
    for out in outputs:
        if out is None:
            continue
        r = _resolved(out)
        for given, rin in ins:
            if r == rin:
                alias = [str(q) for q in (out, given) if Path(os.path.abspath(q)) != r]
                same = f" ({' and '.join(alias)} resolve to {r})" if alias else ""
                raise GonioError(f"{out}: output would overwrite the input {given}{same}")
        if r in seen:
            raise GonioError(f"{out}: two outputs of this command are the same file ({seen[r]})")
        seen[r] = out
        if r.is_dir():
            raise GonioError(f"{out}: is a folder, not a file to write")
        parent = r.parent
        while creates_folders and not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir():
            raise GonioError(f"{out}: folder {Path(out).parent} does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise GonioError(f"{out}: folder {Path(out).parent} is not writable")


def _is_spec(p: PathLike) -> bool:
    return isinstance(p, str) and (p.startswith("nbrdf:") or p.lstrip().startswith("{"))


def json_default(o: Any) -> Any:
    """``json.dump(default=...)`` for numpy scalars/arrays and paths."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
