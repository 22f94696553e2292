"""Which model to trust on a table: chosen by the data alone, by leave-one-capture-out.

A model is judged by what it predicts where it was not fitted. For each capture (a lamp
angle on rig tables, a sweep's incidence on MERL and goniospectrophotometer tables) the model
is fitted to the other captures and predicts the held-out one; rows without a capture key
(the retro-reflective slice) stay in every training set. The held-out capture is compared in
CIELAB of the table's channel space (Eq. SEL.1): data and prediction, as ``beta = pi fr``, are
averaged over bins of :data:`BIN_DEG` of ``theta_r`` (the neighbourhood the multi-angle
colours average, :func:`gonio.color.tables.table_colors`) and the bins' ΔE00 summarised (mean,
max). Per sample, 2 % noise alone is ΔE00 ~2 on a good fit and hides the model's error; a
4° bin of a 0.5° sweep averages 8 samples. A table whose channels have no colour space is
compared by its held-out M2 (Eq. 9) instead, and the selection says so.

Rule (fixed before it was run on any benchmark): the model whose *worst* held-out capture has
the least mean ΔE00 wins; ties go to the lower mean over the captures. The worst capture is
usually an outer one (the last sweep predicted from the others), so the rule favours models
that extrapolate gently, which is where the paper's sweeps leave the multi-angle geometries
(45as-15 lies 5° past the 40° sweep; ``gonio.color.tables.geometry_coverage``). Holding out a
whole sweep extrapolates further (10° from the 30° sweep) than any E2194 geometry needs, so
the held-out figure is an upper bound of the model's colour error, not a prediction of it
(``benchmarks/bench_goniochromatic.py --select`` compares the chosen model with the best one).

A colour table's smoothness (Eq. CT.2's ``lambda``) is by default chosen on the same folds
(Eq. CT.7, :mod:`gonio.fit.table_smoothness`): its score is the best of four ``lambda``, an
optimistic figure beside the other models' single one (the folds are not nested).

Eq. SEL.2 (:func:`prediction_spread`): the winner and the next best models (three in all,
:data:`SPREAD_MODELS`), each fitted to the whole table, predict the multi-angle colours; the
largest ΔE00 between two of them, per geometry, says where the data do not decide the colour.

Every fit is the hybrid GA + Levenberg-Marquardt fit of :func:`gonio.fit.fit` under M2 with
one ``seed``, so a seed gives the same selection, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..errors import GonioError
from ..samples import SampleTable
from .result import FitResult

__all__ = [
    "DEFAULT_CANDIDATES",
    "CaptureScore",
    "ModelScore",
    "Selection",
    "beyond_reach",
    "capture_folds",
    "cross_validate",
    "held_out_captures",
    "held_out_score",
    "open_geometries",
    "prediction_spread",
    "rank",
    "select_model",
]

#: the models ``gonio select`` compares by default: the paper's, the per-channel lobes, the
#: thin film and the colour tables (``gonio models`` lists them); the spread film is left out
#: (it holds ``thin_film`` and takes 3-5x its time) and so are the coarse ``*_table``
DEFAULT_CANDIDATES = (
    "abc",
    "ggx",
    "abc_rgb",
    "ggx_rgb",
    "thin_film",
    "abc_table2",
    "ggx_table2",
    "abc_table2f",
    "ggx_table2f",
    "abc_table2c",
    "ggx_table2c",
)
MIN_CAPTURES = 3  #: a held-out capture leaves at least two to fit
#: deg of theta_r over which a held-out capture's data and prediction are averaged before
#: ΔE00 (Eq. SEL.1): the 2 deg radius of the multi-angle colours' neighbourhood
#: (:data:`gonio.color.tables.DEFAULT_TOLERANCE_DEG`) as a diameter
BIN_DEG = 4.0
SPREAD_MODELS = 3  #: how many of the ranked models' predictions Eq. SEL.2 compares
SPREAD_FLAG = 1.0  #: ΔE00 of Eq. SEL.2 above which the data do not decide a colour
RULE = "least worst held-out capture mean ΔE00, then least mean over the captures"
RULE_M2 = "least worst held-out capture M2, then least mean over the captures"


@dataclass(frozen=True)
class CaptureScore:
    """One held-out capture: its key (deg), samples, and the prediction's error there (no
    figure at all when a prediction has no colour, e.g. NaN: it then ranks last)."""

    theta_l: float
    n: int
    dE00_mean: float | None = None
    dE00_max: float | None = None
    m2: float | None = None

    @property
    def value(self) -> float:
        """The figure the rule compares: mean ΔE00, or M2 without colour."""
        v = self.dE00_mean if self.dE00_mean is not None else self.m2
        return float("inf") if v is None or not np.isfinite(v) else float(v)


@dataclass(frozen=True)
class ModelScore:
    """One model's held-out captures; ``error`` when a fold's fit failed (then it ranks last)."""

    model: str
    captures: tuple[CaptureScore, ...] = ()
    error: str | None = None
    time_s: float = 0.0
    #: a colour table's lambda (Eq. CT.2) these captures were fitted with; None: not a table
    smoothness: float | None = None

    @property
    def worst(self) -> float:
        """The rule's first key: the worst held-out capture's figure (inf on an error)."""
        if self.error:
            return float("inf")
        return max((c.value for c in self.captures), default=float("inf"))

    @property
    def mean(self) -> float:
        """The rule's second key: the mean of the captures' figures."""
        if self.error or not self.captures:
            return float("inf")
        return float(np.mean([c.value for c in self.captures]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the captures, both keys and the error (None when every fold fitted)."""
        worst, mean = self.worst, self.mean
        return {
            "model": self.model,
            "worst": worst if np.isfinite(worst) else None,
            "mean": mean if np.isfinite(mean) else None,
            "error": self.error,
            "time_s": self.time_s,
            "smoothness": self.smoothness,
            "captures": [asdict(c) for c in self.captures],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelScore:
        """The score :meth:`to_dict` wrote (a material's provenance, a benchmark's JSON)."""
        caps = tuple(CaptureScore(**c) for c in d.get("captures", ()))
        lam = d.get("smoothness")
        return cls(
            str(d["model"]),
            caps,
            d.get("error"),
            float(d.get("time_s", 0.0)),
            None if lam is None else float(lam),
        )


@dataclass
class Selection:
    """The ranked scores (best first), the rule, and the winner fitted to the whole table."""

    scores: list[ModelScore]
    rule: str
    result: FitResult | None = None
    notes: list[str] = field(default_factory=list)
    spread: dict[str, Any] | None = None

    @property
    def best(self) -> str:
        """The winning model's name."""
        return self.scores[0].model

    @property
    def in_colour(self) -> bool:
        """Whether the held-out captures were judged in ΔE00 (else by M2)."""
        return self.rule == RULE

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the material's provenance ``selection``, ``gonio select --json``)."""
        return {
            "best": self.best,
            "rule": self.rule,
            "judged_by": "dE00" if self.in_colour else "M2",
            "notes": list(self.notes),
            "scores": [s.to_dict() for s in self.scores],
            "spread": self.spread,
        }


def held_out_captures(table: SampleTable) -> list[float]:
    """The captures to hold out: those with valid rows (a capture masked whole, e.g. all
    clipped, has nothing to judge a prediction on)."""
    values = table.select(table.mask).theta_l_values()
    if len(values) < MIN_CAPTURES:
        have = ", ".join(f"{v:g}" for v in values) or "none"
        raise GonioError(
            f"model selection holds out one capture at a time and needs at least {MIN_CAPTURES}"
            f" captures (theta_l values) with valid samples; the table has {len(values)} ({have})"
        )
    return values


def capture_folds(table: SampleTable) -> Iterator[tuple[float, SampleTable, SampleTable]]:
    """Per capture to hold out (:func:`held_out_captures`, which raises before the first):
    ``(key, the table without it, its rows)``."""
    for key in held_out_captures(table):
        held = np.abs(table.theta_l - key) <= 0.5
        yield key, table.select(~held), table.select(held)


def _fold_fit(table: SampleTable, model: str, seed: int | None, options: dict[str, Any]) -> Any:
    from . import fit

    return fit(table, model, "m2", "hybrid", seed=seed, uncertainty=False, **options).material


def _table_smoothness(model: str, smoothness: float | str | None) -> float | str | None:
    """What a candidate is fitted with: a colour table's ``lambda`` (its default for None, or
    ``"auto"``), None for every other model (they have none)."""
    from .color_table import is_color_table
    from .table_smoothness import default_smoothness, parse_smoothness

    if not is_color_table(model):
        return None
    value = parse_smoothness(smoothness)
    return default_smoothness(model) if value is None else value


def _bin_means(table: SampleTable, values: np.ndarray) -> np.ndarray:
    """``values`` ``(N, 3)`` averaged over bins of :data:`BIN_DEG` of ``theta_r`` (valid rows)."""
    ok = np.asarray(table.mask, dtype=bool)
    key = np.floor(table.theta_r[ok] / BIN_DEG).astype(np.int64)
    _, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    sums = np.zeros((count.size, 3))
    np.add.at(sums, inverse, values[ok])
    return sums / count[:, None]


def held_out_score(material: Any, table: SampleTable, key: float) -> CaptureScore:
    """The prediction of one held-out capture against its data, averaged per bin (Eq. SEL.1)."""
    from ..color.colorimetry import color_space, delta_e00
    from ..metrics import score

    try:
        space = color_space(table.channels, table.meta)
    except GonioError:
        return CaptureScore(key, len(table), m2=float(score(material, table)["M2"]))
    data = _bin_means(table, np.pi * table.rgb)
    fit = _bin_means(table, np.pi * np.asarray(material.evaluate(table.wi, table.wo)))
    de = np.asarray(delta_e00(space.to_lab(data), space.to_lab(fit)), dtype=np.float64)
    if not np.all(np.isfinite(de)):  # a prediction without a colour: no figure, ranks last
        return CaptureScore(key, len(table))
    return CaptureScore(key, len(table), float(de.mean()), float(de.max()))


def cross_validate(
    table: SampleTable,
    model: str,
    *,
    seed: int | None = 1,
    fit_options: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    smoothness: float | str | None = None,
) -> ModelScore:
    """``model`` fitted without each capture in turn, judged on the capture it did not see.

    ``fit_options``: keyword arguments of :func:`gonio.fit.fit` (engine, population, ...).
    A fold whose fit raises :class:`GonioError` makes the whole score an ``error`` (it ranks
    last) rather than a partial one. ``progress`` is called after each fold with
    ``{"model", "theta_l", "done"}``. ``smoothness`` (colour tables only; others ignore it):
    the tables' ``lambda`` (None: each one's default), or ``"auto"``: the same folds score
    every ``lambda`` of :data:`~gonio.fit.table_smoothness.SMOOTHNESS_GRID` and the model's
    score is its best one's (Eq. CT.7; :attr:`ModelScore.smoothness` names it).
    """
    import time

    lam = _table_smoothness(model, smoothness)
    if lam == "auto":
        from .table_smoothness import smoothness_scores

        grid = smoothness_scores(
            table, model, seed=seed, base_options=fit_options, fold_progress=progress
        )
        return rank(grid)[0]
    options = dict(fit_options or {})
    lam_used = None if lam is None else float(lam)
    if lam_used is not None:
        options["smoothness"] = lam_used
    t0 = time.perf_counter()
    scores = []
    for key, fold, target in capture_folds(table):
        try:
            material = _fold_fit(fold, model, seed, options)
        except GonioError as exc:
            why = f"without theta_l {key:g}: {exc}"
            return ModelScore(model, tuple(scores), why, smoothness=lam_used)
        scores.append(held_out_score(material, target, key))
        if progress is not None:
            progress({"model": model, "theta_l": key, "done": len(scores)})
    return ModelScore(model, tuple(scores), None, time.perf_counter() - t0, smoothness=lam_used)


def _with_lambda(score: ModelScore, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` for the fit of ``score``'s model with the lambda it was scored at."""
    return options if score.smoothness is None else {**options, "smoothness": score.smoothness}


def prediction_spread(materials: Sequence[Any], geometries: Any = "astm-e2194") -> dict[str, Any]:
    """Eq. SEL.2: per multi-angle geometry, the largest ΔE00 between any two of ``materials``'
    predicted colours (each in its own channel space, :func:`gonio.color.material_colors`).

    Where the best-ranked models, each fitted to the same table, disagree, the table does not
    decide the colour: the spread flags it. It is no bound on the error (models can share a
    bias), and measured on the paints of ``bench_goniochromatic.py --select`` it is not one:
    README, "Chosen from the data".
    """
    from ..color import material_colors
    from ..color.colorimetry import delta_e00

    if len(materials) < 2:
        raise GonioError(f"a prediction spread needs two materials or more, got {len(materials)}")
    colors = [material_colors(m, geometries) for m in materials]
    labs = [c.lab for c in colors]
    pairs = [delta_e00(a, b) for i, a in enumerate(labs) for b in labs[i + 1 :]]
    spread = np.max(np.asarray(pairs, dtype=np.float64), axis=0)
    return {
        "geometries": [g.name for g in colors[0].geometries],
        "dE00": [float(v) for v in spread],
    }


def open_geometries(spread: dict[str, Any] | None) -> list[str]:
    """The geometries of a recorded spread where it exceeds :data:`SPREAD_FLAG`."""
    if not spread:
        return []
    return [g for g, v in zip(spread["geometries"], spread["dE00"], strict=True) if v > SPREAD_FLAG]


def beyond_reach(spread: dict[str, Any] | None) -> list[str]:
    """The geometries of a recorded spread that lie beyond the table's reach (extrapolated)."""
    if not spread:
        return []
    reach = spread.get("reach") or ()
    return [g for g, r in zip(spread["geometries"], reach, strict=False) if r == "extrapolated"]


def rank(scores: Iterable[ModelScore]) -> list[ModelScore]:
    """Best first by the module's rule (worst capture, then mean; ties keep the given order)."""
    return sorted(scores, key=lambda s: (s.worst, s.mean))


def select_model(
    table: SampleTable,
    models: Sequence[str] = DEFAULT_CANDIDATES,
    *,
    seed: int | None = 1,
    fit_options: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    geometries: Any = "astm-e2194",
    smoothness: float | str | None = "auto",
) -> Selection:
    """Cross-validate every model of ``models`` on ``table`` and fit the winner to all of it.

    The winner's material carries the selection in its provenance (``selection``: the rule
    and every model's held-out scores) and Eq. SEL.2's spread at ``geometries`` (a set name or
    a list, as :func:`gonio.color.geometry.parse_geometries` reads it). ``smoothness``: the
    colour tables' ``lambda`` (:func:`cross_validate`; ``"auto"``: each table's own by Eq.
    CT.7 on the same folds, and it is fitted with it). Unknown model names, duplicate ones,
    unknown geometries and a bad smoothness raise :class:`GonioError` before any fit; so does
    a table with fewer than three captures.
    """
    from ..color.geometry import parse_geometries
    from ..models import get_model
    from . import fit
    from .table_smoothness import parse_smoothness

    names = [str(m).strip() for m in models]
    if not names or any(not n for n in names):
        raise GonioError("model selection: give at least one model name (e.g. abc,ggx_table2c)")
    if len(set(names)) != len(names):
        raise GonioError(f"model selection: a model is named twice in {','.join(names)}")
    for n in names:
        get_model(n)  # an unknown name fails here, before minutes of fits
    geos = parse_geometries(geometries)
    parse_smoothness(smoothness)
    held_out_captures(table)
    scores = [
        cross_validate(
            table, n, seed=seed, fit_options=fit_options, progress=progress, smoothness=smoothness
        )
        for n in names
    ]
    ranked = rank(scores)
    if all(s.error for s in ranked):
        raise GonioError(
            "model selection: no model could be fitted without a capture: "
            + "; ".join(f"{s.model}: {s.error}" for s in ranked)
        )
    colour = any(c.dE00_mean is not None for s in ranked for c in s.captures)
    notes = (
        []
        if colour
        else [
            f"the table's channels ({table.channels}) have no colour space: models are compared "
            "by their held-out M2 (Eq. 9), not ΔE00"
        ]
    )
    sel = Selection(ranked, RULE if colour else RULE_M2, notes=notes)
    options = dict(fit_options or {})
    sel.result = fit(table, sel.best, "m2", "hybrid", seed=seed, **_with_lambda(ranked[0], options))
    if colour:
        sel.spread = _top_spread(table, sel, seed, options, geos)
    sel.result.material.provenance["selection"] = sel.to_dict()
    return sel


def _top_spread(
    table: SampleTable, sel: Selection, seed: int | None, options: dict[str, Any], geos: Any
) -> dict[str, Any] | None:
    """Eq. SEL.2 over the :data:`SPREAD_MODELS` best-ranked models fitted to the whole table
    (the winner's own fit, the others without intervals), with each geometry's reach in the
    table (:func:`gonio.color.tables.geometry_coverage`: where it is ``extrapolated`` the
    models can agree and all be wrong); None with fewer than two."""
    from . import fit

    top = [s for s in sel.scores if not s.error][:SPREAD_MODELS]
    if len(top) < 2:
        return None
    assert sel.result is not None
    mats = [sel.result.material] + [
        fit(table, s.model, "m2", "hybrid", seed=seed, uncertainty=False,
            **_with_lambda(s, options)).material
        for s in top[1:]
    ]  # fmt: skip
    from ..color.tables import geometry_coverage

    return {
        "models": [s.model for s in top],
        **prediction_spread(mats, geos),
        "reach": geometry_coverage(table, geos),
    }
