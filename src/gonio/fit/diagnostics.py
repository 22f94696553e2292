"""Fit diagnostics: one-line warnings about what a fit's data do not determine.

:func:`fit_warnings` returns (in this order)

* **at a bound**: a parameter within ``1e-7`` (unit cube) of its lower or upper bound; its
  interval is one-sided, the optimum may lie outside the box;
* **too few geometries**: fewer distinct ``(wi, wo)`` pairs (rounded to ``1e-3``) among the
  fitted samples than free parameters;
* **specular scale zero**: a channel whose specular scale (``Model.linear[1]``: ABC ``A``,
  Lafortune/Ward ``rho_s``, Cook-Torrance/GGX ``ks``) fits to zero or to its lower bound,
  below ``1e-6`` of the largest channel's, or (lower bound 0) within 1.96 standard errors of
  zero: the lobe's shape is then set by the other channels;
* **ridges**: directions of the covariance along which parameters are not separately
  identified, named with their parameters: exact ones (no curvature at all, e.g. Lafortune's
  ``(C_xy, C_z) -> k (C_xy, C_z)``) and wide ones: an eigen-direction of the covariance in
  the unit cube of the search space whose standard error exceeds ``RIDGE_SPAN`` (5 %) of the
  range (ABC's ``A`` against ``eta``: the Fresnel term is nearly flat, so the three ``A`` and
  ``eta`` move together). The parameters correlated with it beyond 0.7 (it carries half their
  variance) are named;
* **misfit**: a fit to stated standard errors whose ``chi2_red`` exceeds
  :data:`~gonio.fit.uncertainty.CHI2_RED_MAX` (the model misses the data by more than ~3x their
  noise): its intervals are scaled by ``chi2_red`` and describe the misfit, and it gets no ΔE00
  radii (:func:`uncertainty_record`);
* **structured residuals**: without stated standard errors, residuals whose autocorrelation
  along the captures exceeds ``STRUCTURE_WARN``: the model misses the data systematically,
  and the intervals (from the residuals' spread) leave that bias out.

The colour-table fits (Eq. CT.5) get the same rules (:func:`table_warnings`): their shape
parameters at a bound, a count of their table colours at a bound, misfit and structure.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from ..models import Model
from .bootstrap import capture_groups
from .bounds import Bounds
from .problem import FitProblem
from .uncertainty import (
    AT_BOUND,
    CHI2_RED_MAX,
    ParameterUncertainty,
    parameter_covariance,
    profile_points,
)

__all__ = [
    "RIDGE_SPAN",
    "STRUCTURE_WARN",
    "attach_uncertainty",
    "bootstrap_fit",
    "data_coverage",
    "fit_warnings",
    "independent_geometries",
    "misfit_note",
    "ridge_warnings",
    "table_warnings",
    "uncertainty_record",
]

CELL_DATA_WEIGHT = 1e-3  #: summed basis weight from which a table cell has data
RIDGE_SPAN = 0.05  # standard error along a direction, as a fraction of the search range
NULL_MEMBER = 0.25  # component (of the largest) of an exact ridge above which a name is given
MEMBER = 0.7  # correlation of a parameter with a wide direction above which it is named
#: residual autocorrelation along the captures above which a fit warns (noise ~0, misfit ~1)
STRUCTURE_WARN = 0.5


def independent_geometries(wi: NDArray[np.float64], wo: NDArray[np.float64]) -> int:
    """Distinct direction pairs, each component rounded to ``1e-3``."""
    keys = np.round(np.hstack([wi, wo]) * 1000.0).astype(np.int64)
    return int(np.unique(keys, axis=0).shape[0])


def bound_warnings(problem: FitProblem, x: NDArray[np.float64]) -> list[str]:
    return _at_bound_lines(problem.bounds, x, range(problem.bounds.n))


def _at_bound_lines(b: Bounds, x: NDArray[np.float64], entries: Iterable[int]) -> list[str]:
    """One warning per entry of ``x`` (model units) within :data:`AT_BOUND` of a bound."""
    u = b.to_unit(b.clip(x))
    out = []
    for k in entries:
        name = b.names[k]
        if b.upper[k] <= b.lower[k]:
            continue
        side = "lower" if u[k] <= AT_BOUND else "upper" if u[k] >= 1 - AT_BOUND else None
        if side:
            value = b.lower[k] if side == "lower" else b.upper[k]
            out.append(
                f"{name} = {x[k]:.6g} ends at its {side} bound {value:.6g}: its interval is "
                "one-sided and the best fit may lie outside the bounds"
            )
    return out


def geometry_warnings(problem: FitProblem, x: NDArray[np.float64]) -> list[str]:
    b = problem.bounds
    u = b.to_unit(b.clip(x))
    free = int(((b.upper > b.lower) & (u > AT_BOUND) & (u < 1 - AT_BOUND)).sum())
    n_geo = independent_geometries(problem.wi, problem.wo)
    if n_geo >= free:
        return []
    return [
        f"only {n_geo} independent geometries for {free} free parameters of "
        f"{problem.model.name}: the fit is underdetermined; add captures or fix parameters"
    ]


def specular_warnings(
    model: Model,
    problem: FitProblem,
    x: NDArray[np.float64],
    unc: ParameterUncertainty | None = None,
) -> list[str]:
    """Channels whose specular scale is zero, at its lower bound, below 1e-6 of the largest
    channel's, or (with ``unc``) within 1.96 standard errors of zero."""
    if model.linear is None:
        return []
    b = problem.bounds
    sname = model.linear[1]
    idx = [b.names.index(f"{sname}_{c}") for c in "rgb"]
    s = b.clip(x)[idx]
    lo = b.lower[idx]
    se = unc.se[idx] if unc is not None else np.zeros(3)
    biggest = float(np.max(s))
    shape = [p.name for p in model.parameters if not p.per_channel]
    out = []
    for k, c in enumerate("RGB"):
        if b.upper[idx[k]] <= b.lower[idx[k]]:
            continue
        if s[k] <= 0 or s[k] <= lo[k] * (1 + 1e-9) or s[k] <= 1e-6 * biggest:
            why = f"{s[k]:.3g}, lower bound {lo[k]:.3g}"
        elif np.isfinite(se[k]) and s[k] - max(lo[k], 0.0) < 1.96 * se[k] and lo[k] <= 0:
            why = f"{s[k]:.3g} +- {se[k]:.2g}, not distinguishable from 0"
        else:
            continue
        out.append(
            f"channel {c}: specular scale {b.names[idx[k]]} fits to zero ({why}): the lobe's "
            f"{', '.join(shape)} are set by the other channels"
        )
    return out


def ridge_warnings(unc: ParameterUncertainty) -> list[str]:
    """Exact ridges (no curvature) and wide directions of the covariance (see the module doc)."""
    names = unc.names
    out = []

    def members(v: NDArray[np.float64]) -> str:
        v = v / np.max(np.abs(v))
        picked = [k for k in np.argsort(-np.abs(v)) if abs(v[k]) > NULL_MEMBER]
        return ", ".join(f"{names[k]} ({v[k]:+.2f})" for k in picked)

    for v in unc.null_directions:
        out.append(
            f"parameters {members(v)} are not identifiable: moving along this direction does "
            "not change the fit (an exact ridge); only combinations across it are determined"
        )
    width = unc.bounds.search_upper - unc.bounds.search_lower
    ok = np.flatnonzero((width > 0) & unc.identified & (np.diag(unc.cov_z) > 0))
    if ok.size == 0:
        return out
    cov_u = unc.cov_z[np.ix_(ok, ok)] / np.outer(width[ok], width[ok])
    lam, V = np.linalg.eigh(cov_u)
    wide = np.sqrt(np.maximum(lam, 0.0)) > RIDGE_SPAN
    if not wide.any():
        return out
    # a parameter is on a wide direction when that direction carries most of its variance
    share = np.abs(V[:, wide]) * np.sqrt(lam[wide])[None] / np.sqrt(np.diag(cov_u))[:, None]
    linked = share > MEMBER
    on = [int(k) for k in np.flatnonzero(linked.any(axis=1))]
    R = unc.correlation()[np.ix_(ok, ok)]
    for group in _linked(on, (linked.astype(int) @ linked.T.astype(int)) > 0):
        listed = ", ".join(names[ok[k]] for k in group)
        span = float(np.sqrt(lam[wide].max()))
        if len(group) == 1:
            out.append(
                f"parameter {listed} is poorly identified: its standard error is "
                f"{span:.0%} of its search range"
            )
            continue
        block = R[np.ix_(group, group)]
        worst = float(np.abs(block - np.eye(len(group))).max())
        out.append(
            f"parameters {listed} are not separately identified: the covariance has a ridge "
            f"along them (standard error {span:.0%} of the search range along it, largest "
            f"|correlation| {worst:.4f}); only a combination of them is determined"
        )
    return out


def _linked(members: list[int], adjacent: NDArray[np.bool_]) -> list[list[int]]:
    """Connected groups of ``members`` under ``adjacent``."""
    groups: list[list[int]] = []
    left = list(members)
    while left:
        group, todo = [], [left.pop(0)]
        while todo:
            k = todo.pop()
            group.append(k)
            for j in [j for j in left if adjacent[k, j]]:
                left.remove(j)
                todo.append(j)
        groups.append(sorted(group))
    return groups


def fit_warnings(
    problem: FitProblem, x: NDArray[np.float64], unc: ParameterUncertainty | None = None
) -> list[str]:
    """All the warnings for the fit at ``x`` (model units), one line each; see the module doc."""
    x = np.asarray(x, dtype=np.float64)
    out = bound_warnings(problem, x)
    out += geometry_warnings(problem, x)
    out += specular_warnings(problem.model, problem, x, unc)
    if unc is not None:
        out += ridge_warnings(unc) + misfit_warnings(unc) + structure_warnings(unc)
    return out


def residual_structure(problem: FitProblem, r: NDArray[np.float64]) -> float | None:
    """Mean lag-``L`` autocorrelation of the residuals ``r`` ``(N, 3)`` along each capture
    (rows by pixel column, else ``theta_r``; ``L = round(n^(1/3))``, the bootstrap's block, past
    the optics' few-pixel correlation), over captures and channels: ~0 for noise, towards 1
    for a smooth misfit (the model misses the data systematically). ``None``: too few rows."""
    return capture_autocorrelation(problem.table, problem.target.rows, r)


def capture_autocorrelation(
    table: Any, rows: NDArray[np.intp], r: NDArray[np.float64]
) -> float | None:
    """:func:`residual_structure` of residuals ``r`` of the rows ``rows`` of ``table``."""
    where = np.full(len(table), -1)
    where[rows] = np.arange(rows.size)
    values = []
    for group in capture_groups(table):
        at = where[group]
        at = at[at >= 0]
        lag = max(2, round(at.size ** (1.0 / 3.0)))
        if at.size <= 2 * lag:
            continue
        for c in range(r.shape[1]):
            d = r[at, c] - r[at, c].mean()
            power = float(d @ d)
            if power > 0:
                values.append(float(d[:-lag] @ d[lag:]) / power)
    return float(np.mean(values)) if values else None


def structure_warnings(unc: ParameterUncertainty) -> list[str]:
    """Residuals that follow the angles (:func:`residual_structure`
    above :data:`STRUCTURE_WARN`) when the noise was estimated from them: the model misses the
    data systematically, which the intervals and radii (from the residuals' spread) leave out."""
    rho = unc.info.get("residual_autocorrelation")
    if rho is None or rho <= STRUCTURE_WARN or unc.stated_noise:
        return []
    return [
        f"the residuals follow the angles (autocorrelation {rho:.2f} along the captures, "
        f"above {STRUCTURE_WARN:g}): the model misses the data systematically. The noise was "
        "estimated from these residuals, so the intervals and ΔE00 radii describe the fit's "
        "repeatability, not this bias; the fit's ΔE00 against the data (gonio eval) shows it"
    ]


def misfit_warnings(unc: ParameterUncertainty) -> list[str]:
    """The model misses the data by more than their stated noise (:attr:`~ParameterUncertainty.
    misfit`): what that does to the intervals and the colour radii."""
    if unc.misfit is None:
        return []
    rms = float(np.sqrt(unc.misfit))
    return [
        f"the model misses the data by chi2_red = {unc.misfit:.3g} against their stated "
        f"standard errors (residuals ~{rms:.3g}x the noise, above {CHI2_RED_MAX:g}): the "
        f"intervals {_widened(unc)} describe the misfit, and no ΔE00 radii are given. "
        "The fit's ΔE00 against the data (gonio eval) is its colour error; if the stated "
        "errors are too small instead, --bootstrap N gives radii from the data's spread"
    ]


def table_warnings(unc: ParameterUncertainty, model: Any) -> list[str]:
    """The warnings of a colour-table fit (``unc``: Eq. CT.5's covariance, its residuals'
    autocorrelation in ``info``): each shape parameter at a bound, one line for the table
    colours at a bound (Eq. CT.5 holds them fixed), misfit and structured residuals."""
    cells = {f"{n}{lab}": n for n in model.table_names for lab in model.table_labels}
    owner = [cells.get(p.name) for p in model.flat_parameters()]
    shape = [k for k, o in enumerate(owner) if o is None]
    out = _at_bound_lines(unc.bounds, unc.x, shape)
    low = unc.bounds.to_unit(unc.bounds.clip(unc.x)) <= 0.5
    counts = []
    for name in model.table_names:
        at = np.array([o == name for o in owner]) & unc.at_bound
        sides = [(int((at & low).sum()), "lower"), (int((at & ~low).sum()), "upper")]
        counts += [f"{name}: {n} at its {side} bound" for n, side in sides if n]
    if counts:
        in_table = np.array([o is not None for o in owner])
        out.append(
            f"{int((unc.at_bound & in_table).sum())} of {int(in_table.sum())} table colours end "
            f"at a bound ({', '.join(counts)}): their intervals are one-sided and Eq. CT.5 "
            "holds them fixed (at 0: a channel without that term at those angles)"
        )
    return out + misfit_warnings(unc) + structure_warnings(unc)


# ---------------------------------------------------------------------- provenance
def color_record(
    material: Any,
    unc: ParameterUncertainty,
    level: float = 0.95,
    ridge: Any = None,
    columns: Any = None,
) -> dict[str, Any]:
    """ΔE00 uncertainty per ASTM E2194 geometry (delta method, widened along an unidentified
    ridge by the colours of ``ridge``'s vectors, or the draws of a bootstrap);
    ``{"note": ...}`` when the channels cannot be turned into colour (camera RGB)."""
    from ..color.uncertainty import color_spread, color_uncertainty

    try:
        if unc.draws is not None:
            return color_spread(material, unc.draws, level=level).as_dict()
        cu = color_uncertainty(
            material, unc.cov_z, unc.log_mask, level=level, ridge=ridge, columns=columns
        )
        return cu.as_dict()
    except GonioError as exc:
        return {"note": f"no colour uncertainty: {exc}"}


def uncertainty_record(
    problem: FitProblem, x: NDArray[np.float64], material: Any, level: float = 0.95
) -> tuple[dict[str, Any], list[str]]:
    """The delta-method record for the provenance (with ΔE00 per geometry) and the warnings."""
    try:
        unc = parameter_covariance(problem, x)
    except GonioError as exc:  # Err: not a sum of squares
        return {"method": None, "note": str(exc)}, fit_warnings(problem, x)
    assert unc.residuals is not None  # the delta method's residuals at the optimum
    unc.info["residual_autocorrelation"] = residual_structure(problem, unc.residuals)
    record = unc.as_dict(level)
    colour = _has_colour(material)
    if colour and unc.misfit is not None:  # a radius from chi2_red x Cov describes the misfit
        record["color"] = {"method": None, "note": misfit_note(unc)}
    else:
        ridge = profile_points(problem, unc, level) if colour else None
        record["color"] = color_record(material, unc, level, ridge)
    return record, fit_warnings(problem, x, unc)


def _widened(unc: ParameterUncertainty) -> str:
    """How the misfit entered the covariance: the delta method scales it by ``chi2_red``,
    the sandwich of Eq. CT.5 takes the residuals themselves."""
    return "(scaled by it)" if unc.method == "delta" else "(from these residuals)"


def misfit_note(unc: ParameterUncertainty) -> str:
    """The colour record's note in place of radii when :attr:`~ParameterUncertainty.misfit`."""
    return (
        f"no ΔE00 radius: the model misses the data by chi2_red = {unc.misfit:.3g} "
        f"(> {CHI2_RED_MAX:g}) against their stated standard errors, so a radius from the "
        f"covariance {_widened(unc)} would describe the misfit, not how well the data pin the "
        "colour (the fit's ΔE00 against the data, gonio eval, is its colour error; "
        "--bootstrap N gives radii from the data's spread)"
    )


def _has_colour(material: Any) -> bool:
    """Whether the material's channels turn into colour (uncharacterised camera RGB does not:
    then the profile scans, which only widen ΔE00 radii, are not worth their time)."""
    from ..color.colorimetry import color_space

    try:
        color_space(material.channels, getattr(material, "provenance", None))
    except GonioError:
        return False
    return True


def attach_uncertainty(problem: FitProblem, x: NDArray[np.float64], material: Any) -> None:
    """Put ``uncertainty`` (intervals, covariance, ΔE00) and ``warnings`` in the provenance."""
    record, warnings = uncertainty_record(problem, x, material)
    material.provenance["uncertainty"] = record
    material.provenance["warnings"] = warnings


def bootstrap_fit(
    result: Any,
    table: Any,
    n: int,
    *,
    seed: int | None = 1,
    block: int | None = None,
    captures: bool = False,
    workers: int = 1,
    progress: Any = None,
    level: float = 0.95,
) -> ParameterUncertainty:
    """Bootstrap a :class:`~gonio.fit.FitResult` on the table it was fitted to and record it
    under ``provenance["bootstrap"]`` (intervals, ΔE00 spread per geometry)."""
    from .bootstrap import bootstrap
    from .color_table import is_color_table

    mat = result.material
    prov = mat.provenance
    if is_color_table(result.model) and "table_fit" not in prov:
        raise GonioError(
            f"{mat.name}: a colour-table fit without its estimator's settings "
            "(provenance.table_fit); refit it with this gonio to bootstrap it"
        )
    if prov.get("footprint", {}).get("corrected"):  # the data the fit saw (Eq. FP.1)
        from .footprint import correct_table, footprint_bias

        table = correct_table(table, footprint_bias(mat, table))
    problem = FitProblem(
        table,
        result.model,
        result.metric,
        bounds=prov.get("bounds"),
        theta_l=prov.get("subset_theta_l"),
        engine="numpy",
    )
    unc = bootstrap(
        problem,
        result.x,
        n,
        seed=seed,
        block=block,
        captures=captures,
        workers=workers,
        progress=progress,
        table_fit=prov.get("table_fit"),
    )
    record = unc.as_dict(level)
    record.pop("cov_search")
    record["color"] = color_record(mat, unc, level)
    prov["bootstrap"] = record
    return unc


def data_coverage(table: Any, model: Any = None, basis: Any = None) -> dict[str, Any]:
    """Where the fitted data reach, for the provenance: each ASTM E2194 geometry (and, under
    ``astm-e2539``, E2539's set: E2194's and the 15° illumination's) ``measured``,
    ``interpolated`` or ``extrapolated`` in ``(theta_h, theta_d)``
    (:func:`gonio.color.tables.geometry_coverage`), and for a colour-table model the cells
    with no sample under their basis function (their colours are set by the smoothness penalty
    of Eq. CT.2 alone: extrapolated), as ``[theta_d, theta_h]`` knots in degrees (a coat
    table's refracted angles, Eq. CT.6: then ``coat_index`` says so). A cell has
    data when its samples' basis weights add up to :data:`CELL_DATA_WEIGHT` (a sample on the
    edge of its support, weight ~1e-9 by rounding, does not count). ``basis``: the cells'
    basis at the valid samples, ``(N, K)``, when the caller has it (the table fit does)."""
    from ..color.geometry import parse_geometries
    from ..color.tables import geometry_coverage
    from ..models import Geometry

    names = [g.name for g in parse_geometries("astm-e2539")]  # E2194's six and the 15° set
    status = dict(zip(names, geometry_coverage(table, "astm-e2539"), strict=True))
    e2194 = [g.name for g in parse_geometries("astm-e2194")]
    out: dict[str, Any] = {
        "astm-e2194": {n: status[n] for n in e2194},
        "astm-e2539": status,
        "extrapolated_geometries": [n for n in e2194 if status[n] == "extrapolated"],
    }
    if model is not None and hasattr(model, "table_basis"):
        if basis is None:
            t = table.valid_only()
            basis = model.table_basis(Geometry.from_vectors(t.wi, t.wo))
        rows = np.asarray(basis).sum(axis=0) >= CELL_DATA_WEIGHT
        n_h = model.table_dims[1]
        knots = [
            [model.d_knots[i // n_h]] + ([model.h_knots[i % n_h]] if model.h_knots else [])
            for i in range(rows.size)
        ]
        out["table_cells"] = int(rows.size)
        out["table_cells_with_data"] = int(rows.sum())
        out["extrapolated_cells_deg"] = [knots[i] for i in np.flatnonzero(~rows)]
        if getattr(model, "table_coat_index", None) is not None:
            out["coat_index"] = float(model.table_coat_index)
    return out
