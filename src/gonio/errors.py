"""Errors that gonio reports to users as one clear line (the CLI exits with code 2)."""

from __future__ import annotations


class GonioError(Exception):
    """Base class: bad input or a request that cannot be met. The message says what and where."""


class SampleTableError(GonioError):
    """A sample table is malformed (names the file, row and column)."""


class MaterialError(GonioError):
    """A material file or parameter set is invalid."""


class ModelError(GonioError):
    """Unknown model, unknown parameter, wrong shapes or bounds."""


def check_integer(name: str, value: object, minimum: int = 0) -> int:
    """``value`` as an ``int`` when it is a whole number ``>= minimum`` (an int, a numpy
    integer or an integral float such as ``4.0``; not a bool or a string), else
    :class:`GonioError` saying so: ``population=10.5`` is refused, not truncated."""
    import numbers

    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok and float(value) == int(value) and int(value) >= minimum:  # type: ignore[call-overload]
        return int(value)  # type: ignore[call-overload]
    raise GonioError(f"{name} must be an integer >= {minimum}, got {value!r}")
