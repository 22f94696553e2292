"""A colour table's smoothness chosen from its own data (Eq. CT.7, leave-one-capture-out).

Eq. CT.2's ``lambda`` sets how the table's colours are carried beyond the data: its second
differences extrapolate the colour along ``theta_d`` and ``theta_h`` into the cells no sample
reaches (45as-15 from the paper's sweeps is such a cell). No one value suits every paint: on
the benchmark's pearl paint 1e-5 and on its iridescent flake paint 1e-8 are right, 1e-8 and
1e-5 there are wrong by ΔE00 3-6 (``benchmarks/bench_goniochromatic.py --smoothness``). So
``lambda`` is chosen as Eq. SEL.1 chooses a model::

    lambda* = argmin over lambda in GRID of ( max_c E_c(lambda), mean_c E_c(lambda) )       (CT.7)

``E_c(lambda)``: the table fitted at ``lambda`` without capture ``c`` (a sweep, or a lamp
angle), its prediction of ``c`` against ``c``'s data, ΔE00 of 4° ``theta_r``-bin means (held-out
M2 for camera RGB without a characterisation; :func:`gonio.fit.selection.held_out_score`).
Holding out the 40° sweep asks the 30° and lower ones to extrapolate 10° of ``theta_d``: the
same question the extrapolated geometries ask. Ties keep :data:`SMOOTHNESS_GRID`'s order.

The base model's fit, the shape search's start, does not depend on ``lambda``: each fold fits
it once and projects at every grid value (``len(GRID)`` projections, one GA, per fold).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import GonioError
from ..samples import SampleTable
from .selection import RULE, RULE_M2, ModelScore, capture_folds, held_out_score, rank

__all__ = [
    "AUTO",
    "SMOOTHNESS_GRID",
    "SmoothnessChoice",
    "choose_smoothness",
    "default_smoothness",
    "parse_smoothness",
    "resolve_smoothness",
    "smoothness_scores",
]

AUTO = "auto"  #: the ``smoothness`` value that asks for Eq. CT.7
#: the lambdas Eq. CT.7 compares: the decades around the tables' defaults (1e-7 fine, 1e-6
#: coarse), fixed before the benchmark that measures the choice
SMOOTHNESS_GRID = (1e-8, 1e-7, 1e-6, 1e-5)


@dataclass(frozen=True)
class SmoothnessChoice:
    """Eq. CT.7's outcome: the chosen ``lambda`` and every grid value's held-out scores."""

    smoothness: float
    scores: tuple[ModelScore, ...]
    rule: str
    time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the provenance's ``table_fit.smoothness_choice``)."""
        return {
            "smoothness": self.smoothness,
            "rule": self.rule,
            "judged_by": "dE00" if self.rule == RULE else "M2",
            "grid": [s.smoothness for s in self.scores],
            "scores": [s.to_dict() for s in self.scores],
            "time_s": self.time_s,
        }


def parse_smoothness(text: str | float | None) -> float | str | None:
    """``None``/``"default"`` (the model's own), ``"auto"`` (Eq. CT.7) or a positive
    ``lambda``; anything else is a :class:`GonioError` naming the value."""
    if text is None or (isinstance(text, str) and text.strip().lower() in ("", "default")):
        return None
    if isinstance(text, str) and text.strip().lower() == AUTO:
        return AUTO
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value <= 0.0:
        raise GonioError(
            f"smoothness {text!r}: give 'auto' (chosen by held-out capture, Eq. CT.7), "
            "'default' (the model's) or a positive number (lambda of Eq. CT.2, e.g. 1e-7)"
        )
    return value


def smoothness_scores(
    table: SampleTable,
    model: Any,
    grid: tuple[float, ...] = SMOOTHNESS_GRID,
    *,
    seed: int | None = 1,
    base_options: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    fold_progress: Callable[[dict[str, Any]], Any] | None = None,
) -> list[ModelScore]:
    """Per ``lambda`` of ``grid`` (in its order), the colour-table ``model``'s held-out
    captures (Eq. CT.7's ``E_c``), one base fit per fold. A fold whose fit fails makes every
    score an ``error`` naming the capture. ``progress`` goes to the base fits (GA
    generations); ``fold_progress`` is called after each fold with ``{"model", "theta_l",
    "done"}``."""
    from . import _one_blas_thread
    from .color_table import table_model

    m = table_model(model)
    lams = _check_grid(grid)
    with _one_blas_thread():  # the summation order of every fit, whoever calls (bit for bit)
        return _grid_scores(table, m, lams, seed, dict(base_options or {}), progress, fold_progress)


def _grid_scores(
    table: SampleTable,
    m: Any,
    lams: tuple[float, ...],
    seed: int | None,
    options: dict[str, Any],
    progress: Any,
    fold_progress: Any,
) -> list[ModelScore]:
    from .color_table import project_table, table_base_fit

    t0 = time.perf_counter()
    caps: list[list[Any]] = [[] for _ in lams]
    for done, (key, fold, target) in enumerate(capture_folds(table), start=1):
        try:
            base = table_base_fit(fold, m, seed, options, progress)
            for k, lam in enumerate(lams):
                mat = project_table(fold, m, base, lam, uncertainty=False).material
                caps[k].append(held_out_score(mat, target, key))
        except GonioError as exc:
            why = f"without theta_l {key:g}: {exc}"
            return [ModelScore(m.name, (), why, smoothness=lam) for lam in lams]
        if fold_progress is not None:
            fold_progress({"model": m.name, "theta_l": key, "done": done})
    seconds = time.perf_counter() - t0
    return [
        ModelScore(m.name, tuple(c), None, seconds, smoothness=lam)
        for lam, c in zip(lams, caps, strict=True)
    ]


def choose_smoothness(
    table: SampleTable,
    model: Any,
    grid: tuple[float, ...] = SMOOTHNESS_GRID,
    *,
    seed: int | None = 1,
    base_options: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
) -> SmoothnessChoice:
    """Eq. CT.7: the ``lambda`` of ``grid`` whose worst held-out capture is least (then the
    least mean). Raises :class:`GonioError` when no fold could be fitted, or with fewer than
    three captures that have valid samples."""
    t0 = time.perf_counter()
    scores = smoothness_scores(
        table, model, grid, seed=seed, base_options=base_options, progress=progress
    )
    best = rank(scores)[0]
    if best.error:
        raise GonioError(f"choosing the smoothness of {best.model} (Eq. CT.7): {best.error}")
    colour = any(c.dE00_mean is not None for c in best.captures)
    assert best.smoothness is not None
    return SmoothnessChoice(
        best.smoothness, tuple(scores), RULE if colour else RULE_M2, time.perf_counter() - t0
    )


def resolve_smoothness(
    table: SampleTable,
    model: Any,
    smoothness: float | str | None,
    seed: int | None,
    base_options: dict[str, Any],
    progress: Any = None,
) -> tuple[float, SmoothnessChoice | None]:
    """The ``lambda`` a fit uses: the model's default (``None``), the given one, or Eq.
    CT.7's choice (``"auto"``, returned with it)."""
    value = parse_smoothness(smoothness)
    if value is None:
        return default_smoothness(model), None
    if value == AUTO:
        choice = choose_smoothness(
            table, model, seed=seed, base_options=base_options, progress=progress
        )
        return choice.smoothness, choice
    return float(value), None


def default_smoothness(model: Any) -> float:
    """A colour-table model's own ``lambda`` (its ``default_smoothness``; name or model)."""
    from .color_table import SMOOTHNESS, table_model

    return float(getattr(table_model(model), "default_smoothness", SMOOTHNESS))


def _check_grid(grid: tuple[float, ...]) -> tuple[float, ...]:
    lams = tuple(float(v) for v in grid)
    if not lams or any(not math.isfinite(v) or v <= 0.0 for v in lams):
        raise GonioError(f"smoothness grid {list(grid)}: give one or more positive numbers")
    if len(set(lams)) != len(lams):
        raise GonioError(f"smoothness grid {list(grid)}: a value is given twice")
    return lams
