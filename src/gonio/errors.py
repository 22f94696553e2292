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
    import math
    import numbers

    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        number = float(value)
        if math.isfinite(number) and number == int(number) >= minimum:
            return int(number)
    raise GonioError(f"{name} must be an integer >= {minimum}, got {value!r}")
