"""The ``gonio`` command: a thin typer app over the Python API.

Each command lives in a module of this package with a ``register(app)`` function; the list
below is the whole CLI. Commands parse, call one API function and print.
"""

from __future__ import annotations

import importlib
import logging

import typer

from .. import __version__
from .common import guard_stdout

COMMAND_MODULES = [
    "core",
    "fit",
    "select",
    "gcms",
    "merl",
    "report",
    "render",
    "export",
    "measure",
    "study",
    "color",
]

app = typer.Typer(
    name="gonio",
    help="Measure and model how print and packaging materials reflect light.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gonio {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Show the version and exit."
    ),
) -> None:
    """gonio: camera + lamp + cylinder -> BRDF samples -> fitted models -> renders, reports."""
    logging.basicConfig(level=logging.WARNING, format="gonio: note: %(message)s")
    guard_stdout()  # a closed pipe (| head) must not cost the command its files


for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)


if __name__ == "__main__":  # pragma: no cover
    app()
