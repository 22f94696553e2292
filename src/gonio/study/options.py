"""The study file's option tables, checked while parsing: sample options, fit options, [report].

:mod:`.schema` parses a study's structure (subsets, samples, fit groups) and hands each option
table here: ``[sample] options`` (BRDF sampling numbers within docs/limits.md's work-size limits,
``simulate`` / ``measure`` / ``gcms`` settings named as their functions' keywords), ``fit``
options (keywords of :func:`gonio.fit.fit`, each value's type and range by ``_FIT_VALUES``,
``bounds`` / ``x0`` against every model) and ``[report]`` settings. Every error is one
:class:`~gonio.errors.GonioError` naming the file and the key (:func:`_err`), before anything
runs. Floor 5 (study/), the first step of a study: schema -> data -> run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import GonioError

if TYPE_CHECKING:
    from .schema import Subset


SAMPLE_OPTIONS = {
    "capture_points": "number",  # BRDF sources: points per capture direction
    "in_plane_step": "number",  # BRDF sources: degrees between in-plane samples
    "full_points": "number",  # BRDF sources: direction pairs of the full BRDF
    "simulate": "table",  # gonio.measure.simulate.SimulateOptions fields
    "measure": "table",  # gonio.measure.extract.measure_rig keywords
    "gcms": "table",  # SpectralSampleTable.to_rgb keywords (camera, illuminant, space)
}


_REPORT_KEYS = {
    "title",
    "renders",
    "render_subsets",
    "render_width",
    "render_spp",
    "slices_channels",
}


def _err(origin: str, where: str, msg: str) -> GonioError:
    return GonioError(f"{origin}: {where}: {msg}" if where else f"{origin}: {msg}")


def _check_keys(d: Mapping[str, Any], allowed: set[str], origin: str, where: str) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise _err(
            origin, where, f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})"
        )


def _option_names(what: str) -> set[str]:
    import dataclasses
    import inspect

    if what == "simulate":
        from ..measure.simulate import SimulateOptions

        return {f.name for f in dataclasses.fields(SimulateOptions)}
    if what == "measure":
        from ..measure.extract import measure_rig

        return set(inspect.signature(measure_rig).parameters) - {"rig"}
    from ..sources.spectral import SpectralSampleTable

    return set(inspect.signature(SpectralSampleTable.to_rgb).parameters) - {"self"}


def _check_sample_options(options: Mapping[str, Any], origin: str, where: str) -> None:
    """Sample options: the numbers of BRDF sampling, and simulate / measure / gcms settings."""
    _check_keys(options, set(SAMPLE_OPTIONS), origin, where)
    for key, kind in SAMPLE_OPTIONS.items():
        if key not in options:
            continue
        value = options[key]
        if kind == "table":
            if not isinstance(value, Mapping):
                raise _err(origin, f"{where}.{key}", "must be a table")
            _check_keys(value, _option_names(key), origin, f"{where}.{key}")
        elif not isinstance(value, (int, float)) or isinstance(value, bool) or value <= 0:
            raise _err(origin, f"{where}.{key}", f"must be a positive number, got {value!r}")
        elif key.endswith("_points"):
            _check_points(value, origin, f"{where}.{key}")


def _check_points(value: float, origin: str, where: str) -> None:
    """A number of sampled directions: whole, and within the work-size limits (docs/limits.md)
    before any array is made (``full_points = 1e12`` asked numpy for 7 TiB)."""
    from ..limits import TABLE_BYTES_PER_ROW, check_memory, check_samples

    if value != int(value):
        raise _err(origin, where, f"must be a whole number of directions, got {value!r}")
    try:
        check_samples(where, value)
        check_memory(where, value * TABLE_BYTES_PER_ROW)
    except GonioError as exc:
        raise _err(origin, where, str(exc).removeprefix(f"{where}: ")) from None


def _check_fit_options(options: Mapping[str, Any], origin: str, where: str) -> None:
    """Fit options must be keyword arguments of :func:`gonio.fit.fit`."""
    import inspect

    from ..fit import fit

    allowed = set(inspect.signature(fit).parameters) - {
        "table",
        "model",
        "metric",
        "optimizer",
        "seed",
        "progress",
        "theta_l",
    }
    for key in options:
        if key not in allowed:
            raise _err(
                origin, where, f"unknown fit option {key!r} (allowed: {', '.join(sorted(allowed))})"
            )


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(v)


#: Fit option -> (check, what it must be): values are checked while parsing, not in the jobs.
_FIT_VALUES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "population": (lambda v: _is_int(v) and v >= 4, "an integer >= 4"),
    "max_generations": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "stall_generations": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "starts": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "restarts": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "tol": (lambda v: _is_number(v) and v >= 0, "a finite number >= 0"),
    "engine": (lambda v: v in ("auto", "drjit", "numpy"), "one of auto, drjit, numpy"),
    "separable": (lambda v: isinstance(v, bool), "true or false"),
    "bounds": (lambda v: isinstance(v, (str, Mapping)), "'NAME=LO:HI,...', a file or a table"),
    "x0": (lambda v: isinstance(v, (list, Mapping)), "a list of numbers or a parameter table"),
}


def _check_fit_values(
    options: Mapping[str, Any], models: Sequence[str], origin: str, where: str
) -> None:
    """Each fit option's type and range, and ``bounds`` / ``x0`` against every model."""
    from ..fit import make_bounds
    from ..models import get_model

    for key, value in options.items():
        check, what = _FIT_VALUES.get(key, (lambda _v: True, ""))
        if not check(value):
            raise _err(origin, f"{where}: fit.{key}", f"must be {what}, got {value!r}")
    for name in models:
        model = get_model(name)
        try:
            bounds = make_bounds(model, options.get("bounds"))
            x0 = options.get("x0")
            if x0 is not None:
                x = model.pack(x0) if isinstance(x0, Mapping) else np.asarray(x0, dtype=float)
                if x.shape != (bounds.n,) or not np.isfinite(x).all():
                    raise GonioError(
                        f"x0 must be {bounds.n} finite numbers ({', '.join(bounds.names)}), "
                        f"got {x0!r}"
                    )
        except (GonioError, TypeError, ValueError) as exc:
            raise _err(origin, f"{where}: model {name!r}", str(exc)) from None


def _check_report(report: Mapping[str, Any], subsets: Mapping[str, Subset], origin: str) -> None:
    """The ``[report]`` settings, checked while parsing (before any fit runs)."""
    _check_keys(report, _REPORT_KEYS, origin, "[report]")
    checks: dict[str, tuple[Callable[[Any], bool], str]] = {
        "title": (lambda v: isinstance(v, str), "a string"),
        "renders": (lambda v: isinstance(v, bool), "true or false (not a string)"),
        "render_width": (lambda v: _is_int(v) and 8 <= v <= 4096, "an integer in 8..4096"),
        "render_spp": (lambda v: _is_int(v) and 1 <= v <= 4096, "an integer in 1..4096"),
        "slices_channels": (
            lambda v: v == "all" or (isinstance(v, str) and v and set(v) <= set("RGB")),
            "R, G, B (or several, e.g. 'RG') or 'all'",
        ),
        "render_subsets": (
            lambda v: isinstance(v, list) and all(isinstance(s, str) and s in subsets for s in v),
            f"a list of subset names ({', '.join(subsets)})",
        ),
    }
    for key, value in report.items():
        check, what = checks[key]
        if not check(value):
            raise _err(origin, f"[report] {key}", f"must be {what}, got {value!r}")
