"""What every CLI command shares: error handling, consoles, progress bars, option parsing."""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from ..errors import GonioError

__all__ = [
    "check_counts",
    "check_number",
    "check_table_suffix",
    "console",
    "err_console",
    "fail",
    "float_list",
    "guarded",
    "guarded_streaming",
    "print_json",
    "progress_bar",
]

PIPE_WIDTH = 240  # columns of tables when output is piped (rich would squeeze them to 80)


def _console(stderr: bool = False) -> Console:
    """A console that never wraps text (paths stay whole, also when piped) and, when the
    output is not a terminal and ``COLUMNS`` is unset, lays tables out on 240 columns."""
    out = Console(stderr=stderr, soft_wrap=True)
    if not out.is_terminal and "COLUMNS" not in os.environ:
        out.width = PIPE_WIDTH
    return out


console = _console()
err_console = _console(stderr=True)
EXIT_BAD_INPUT = 2


class ClosedPipeSafe:
    """stdout that, once its reader has gone (``| head``, a pager quit early), drops what is
    still printed instead of raising ``BrokenPipeError``: the command goes on and writes its
    files (``gonio fit ... | head -1`` reported a material it then rolled back)."""

    def __init__(self, stream: Any) -> None:
        self._stream, self._closed = stream, False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._lost()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._lost()

    def _lost(self) -> None:
        self._closed = True
        with contextlib.suppress(OSError, ValueError):  # Python's exit flush must not fail
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def guard_stdout() -> None:
    """Install :class:`ClosedPipeSafe` on ``sys.stdout`` (once)."""
    if not isinstance(sys.stdout, ClosedPipeSafe):
        sys.stdout = ClosedPipeSafe(sys.stdout)  # type: ignore[assignment]


def _hide_flag_types() -> None:
    """typer's rich help shows ``<bool>`` beside every flag (``--json <bool>``), which reads
    as if the flag took a value: flags show no type."""
    try:
        from typer.core import TyperOption
    except ImportError:  # pragma: no cover - typer moved it
        return
    show = getattr(TyperOption, "display_type_rich", None)
    if show is None or getattr(show, "_gonio", False):  # pragma: no cover
        return

    def display_type_rich(self: Any, ctx: Any) -> str | None:
        return None if getattr(self, "is_flag", False) else show(self, ctx)

    display_type_rich._gonio = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_hide_flag_types()

F = TypeVar("F", bound=Callable[..., Any])


def guarded(fn: F) -> F:
    """Run a command as one write transaction; a :class:`GonioError` becomes one line on
    stderr and exit code 2.

    Every :func:`gonio.atomic.atomic_write` of the command is renamed into place only when the
    command succeeds; on an error or SIGTERM the temporary files are removed and no output
    changes (:func:`gonio.atomic.transaction`). File-system errors (``OSError``: permission
    denied, disk full, symlink loops) are reported the same way.
    """
    return _guard(fn, transactional=True)


def guarded_streaming(fn: F) -> F:
    """:func:`guarded` for commands whose outputs must appear as they are made (a study's
    per-job results, which it reads back): each file is still atomic, not the whole command."""
    return _guard(fn, transactional=False)


def _guard(fn: F, transactional: bool) -> F:
    from ..atomic import sigterm_raises, transaction

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with sigterm_raises(), transaction() if transactional else nullcontext():
                result = fn(*args, **kwargs)
        except GonioError as exc:
            fail(str(exc))
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}")
        if isinstance(result, ExitCode):  # a verdict, after the outputs are in place
            raise typer.Exit(int(result))
        return result

    return wrapper  # type: ignore[return-value]


class ExitCode(int):
    """Returned by a command: exit with this code once its outputs are written (``gonio
    color``'s 1 for a comparison that is not a PASS; errors exit 2 through :func:`fail`)."""


def fail(message: str) -> NoReturn:
    """Print one error line on stderr and exit with code 2."""
    msg = escape(message)  # messages name fields like "[camera] fov_deg": not markup
    err_console.print(f"[bold red]gonio: error:[/] {msg}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT) from None


def float_list(text: str | None, what: str = "value") -> list[float] | None:
    """Parse ``"0,-20,-30"`` into floats (``None`` stays ``None``)."""
    if text is None:
        return None
    try:
        return [float(t) for t in text.replace(" ", "").split(",") if t != ""]
    except ValueError:
        raise GonioError(f"{what}: {text!r} is not a comma-separated list of numbers") from None


def json_text(obj: Any) -> str:
    """``obj`` as strict JSON text (indented, NaN and infinities as ``null``)."""
    from ..atomic import json_default

    plain = json.loads(json.dumps(obj, default=json_default), parse_constant=lambda _: None)
    return json.dumps(plain, indent=2, allow_nan=False) + "\n"


def print_json(obj: Any) -> None:
    """Machine-readable output on stdout: :func:`json_text`."""
    sys.stdout.write(json_text(obj))


@contextmanager
def progress_bar(description: str, total: int | None, quiet: bool = False) -> Iterator[Any]:
    """A rich progress bar (``update(advance=1, **fields)``); silent when ``quiet``.

    The bar is drawn at its first update, not on entry: work that fails validation before
    its first step prints its one error line and no bar.
    """
    if quiet:

        class _Null:
            def update(self, *a: Any, **k: Any) -> None: ...

            def advance(self, *a: Any, **k: Any) -> None: ...

        yield _Null()
        return
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=False,
    )
    task = progress.add_task(description, total=total, status="")

    class _Bar:
        started = False

        def _start(self) -> None:
            if not self.started:
                self.started = True
                progress.start()

        def update(self, advance: float = 0, **fields: Any) -> None:
            self._start()
            status = fields.pop("status", None)
            kw: dict[str, Any] = dict(fields)
            if status is not None:
                kw["status"] = status
            progress.update(task, advance=advance, **kw)

        def advance(self, n: float = 1) -> None:
            self._start()
            progress.update(task, advance=n)

    bar = _Bar()
    try:
        yield bar
    except BaseException:
        progress.live.transient = True  # an error: erase the bar, leave one error line
        raise
    finally:
        if bar.started:
            progress.stop()


TABLE_SUFFIXES = (".csv", ".parquet", ".npz")
# the smallest value each integer option accepts (None: the option may be left out)
COUNT_MINIMA = {
    "seed": 0,
    "population": 2,
    "starts": 1,
    "restarts": 1,
    "retry_at_bound": 0,
    "points": 1,
    "spp": 1,
    "stride": 1,
    "width": 16,
    "height": 16,
    "size": 16,
}


def check_counts(**values: int | None) -> None:
    """Refuse integer options below their minimum (:data:`COUNT_MINIMA`), e.g. ``--seed -1``."""
    for name, value in values.items():
        lo = COUNT_MINIMA[name]
        if value is not None and value < lo:
            raise GonioError(f"--{name.replace('_', '-')} {value}: must be >= {lo}")


def check_number(option: str, value: float | None, lo: float | None = None) -> None:
    """Refuse a NaN/inf float option, or one below ``lo`` (e.g. ``--dark-offset nan``)."""
    if value is None:
        return
    if not math.isfinite(value) or (lo is not None and value < lo):
        bound = "" if lo is None else f" >= {lo:g}"
        raise GonioError(f"{option} {value}: must be a finite number{bound}")


def check_table_suffix(path: Path | None) -> None:
    """Refuse an output table whose suffix is not .csv, .parquet or .npz."""
    if path is not None and path.suffix.lower() not in TABLE_SUFFIXES:
        raise GonioError(
            f"{path}: unknown table format {path.suffix or '(none)'!r} (.csv .parquet .npz)"
        )
