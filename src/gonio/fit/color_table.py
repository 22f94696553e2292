"""Fitting the colour-table models (Eq. CT.1) by variable projection over the lobe shape.

For a fixed shape ``theta`` every table colour ``d_ck``, ``s_ck`` enters Eq. CT.1 linearly, so
per channel ``c`` the best colours solve a bounded linear least-squares problem (``2 K``
unknowns): rows are the samples, weighted by the M2 metric linearised at the data
(``ln(1 + fm cos) - ln(1 + fe cos) ~ cos (fm - fe) / (1 + fm cos)``), plus ``2 (K - 2)``
penalty rows ``sqrt(lambda N) D2 x / scale`` (second differences across the knots, relative to
the base fit's colour, so the penalty is unit free)::

    min_x || W (M(theta) x - y) ||^2 + lambda N || D2 x / scale ||^2,   lo <= x <= hi     (CT.2)

The outer search is over ``theta`` only (3 numbers for ABC): it starts from the engine's fit of
the base model (:func:`gonio.fit.fit`, M2, hybrid) and is polished by ``scipy`` trust-region
least squares on the projected residual (Golub & Pereyra's variable projection), whose
Jacobian is the projection's own (Eq. CT.4, :meth:`TableProjection.jacobian`: the colours'
derivative through the normal equations at the solved active set, one Cholesky factor per
channel), the lobe's derivative by central differences; forward differences of ``n`` more
projections took 3/4 of the fine tables' fit time.

Each projection solves the normal equations of CT.2 (Eq. CT.3, :mod:`gonio.fit.table_projection`:
only the cell pairs that share a sample are summed; the unconstrained solution is kept when it
is inside the bounds, an exact active-set solve otherwise) instead of BVLS on the stacked
``(N + penalty) x 2K`` system: the same colours (``tests/fit/test_table_projection.py``) in
~1/30 to 1/400 of the time (``benchmarks/bench_table_fit.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..errors import GonioError
from ..material import Material
from ..metrics import score
from ..models import Geometry, get_model
from ..samples import SampleTable
from .result import FitResult
from .table_projection import TableProjection

__all__ = [
    "ColorTableFit",
    "fit_color_table",
    "is_color_table",
    "knot_coverage",
    "table_fit_result",
]

SMOOTHNESS = 1e-6  #: lambda of Eq. CT.2
#: the shape polish stops once a step lowers the projected cost by less than this fraction of
#: it (scipy's ``ftol``): on the fine tables of ``benchmarks/bench_goniochromatic.py --truth
#: reciprocal --noise-seed 0-4`` the E2194 ΔE00 then differ from those of 40 evaluations by at
#: most 0.04 (max) and 0.01 (mean); a cap of 10 evaluations moved them by up to 0.9
POLISH_FTOL = 1e-4
POLISH_MAX_NFEV = 20  #: at most this many projections in the tensor tables' shape polish


@dataclass
class ColorTableFit:
    """Result of :func:`fit_color_table`: the material, its M2, the base fit, data coverage."""

    material: Material
    m2: float
    base: Any
    coverage: dict[str, Any]
    time_s: float
    extra: dict[str, Any] = field(default_factory=dict)


def knot_coverage(
    table: SampleTable, model: Any = "abc_table", basis: NDArray[np.float64] | None = None
) -> dict[str, Any]:
    """The table's ``theta_d`` / ``theta_h`` range (deg) and, per ``theta_d`` knot of the
    colour-table ``model``, the rows under its hat functions' support and whether it has data:
    a knot whose summed basis weight is below :data:`~gonio.fit.diagnostics.CELL_DATA_WEIGHT`
    is extrapolated (its colours are the smoothness penalty's alone), the rule of
    :func:`~gonio.fit.diagnostics.data_coverage` for the cells. ``basis``: the model's
    ``table_basis`` at the valid rows, when the caller has it."""
    from .diagnostics import CELL_DATA_WEIGHT

    m = get_model(model) if isinstance(model, str) else model
    t = table.valid_only()
    g = Geometry.from_vectors(t.wi, t.wo)
    if basis is None:
        basis = m.table_basis(g)
    per_knot = np.asarray(basis).reshape(len(t), *m.table_dims).sum(axis=2)  # (N, theta_d knots)
    theta_d = np.degrees(np.arccos(np.clip(g.cos_d, -1.0, 1.0)))
    theta_h = np.degrees(np.arccos(np.clip(g.cos_h, -1.0, 1.0)))
    knots = [f"{k:g}" for k in m.d_knots]
    return {
        "theta_d_range_deg": [float(theta_d.min()), float(theta_d.max())],
        "theta_h_range_deg": [float(theta_h.min()), float(theta_h.max())],
        "rows_per_knot": dict(zip(knots, map(int, (per_knot > 0).sum(axis=0)), strict=True)),
        "extrapolated_knots_deg": [
            float(k) for k, w in zip(m.d_knots, per_knot.sum(axis=0), strict=True)
            if w < CELL_DATA_WEIGHT
        ],
    }  # fmt: skip


def fit_color_table(
    table: SampleTable,
    model: str = "abc_table",
    *,
    seed: int | None = 1,
    smoothness: float | str | None = None,
    uncertainty: bool = True,
    base_options: dict[str, Any] | None = None,
    progress: Any = None,
) -> ColorTableFit:
    """Fit Eq. CT.1 to ``table``: base-model fit, then variable projection (Eq. CT.2).

    ``smoothness`` (``lambda``) defaults to the model's ``default_smoothness``
    (:data:`SMOOTHNESS` for the coarse tables, 1e-7 for the fine ``*_table2f``); ``"auto"``
    chooses it from the table by leave-one-capture-out (Eq. CT.7,
    :func:`gonio.fit.table_smoothness.choose_smoothness`; its scores go to the provenance's
    ``table_fit.smoothness_choice``).
    ``uncertainty``: put the intervals and ΔE00 radii of Eq. CT.5
    (:mod:`gonio.fit.table_uncertainty`) in the material's provenance. ``base_options``
    (keyword arguments of :func:`gonio.fit.fit`: GA size and stopping, engine, restarts) and
    ``progress`` go to the base model's fit (and the folds' base fits with ``"auto"``)."""
    from . import _one_blas_thread
    from .table_smoothness import resolve_smoothness

    m = table_model(model)
    options = dict(base_options or {})
    t0 = time.perf_counter()
    with _one_blas_thread():
        lam, choice = resolve_smoothness(table, m, smoothness, seed, options, progress)
        res = project_table(table, m, table_base_fit(table, m, seed, options, progress), lam,
                            uncertainty)  # fmt: skip
    if choice is not None:
        res.material.provenance["table_fit"]["smoothness_choice"] = choice.to_dict()
    res.time_s = time.perf_counter() - t0  # the base fit's, and the choice's with "auto"
    return res


def table_model(model: Any) -> Any:
    """The colour-table model named ``model`` (or ``model`` itself); a clear error otherwise."""
    m = get_model(model) if isinstance(model, str) else model
    if not hasattr(m, "table_names"):
        raise GonioError(f"model {m.name!r} is not a colour-table model (abc_table, ggx_table)")
    return m


def table_base_fit(
    table: SampleTable, m: Any, seed: int | None, base_options: dict[str, Any], progress: Any
) -> Any:
    """The base model's hybrid M2 fit that Eq. CT.2's shape search starts from (it does not
    depend on the smoothness: Eq. CT.7 shares one per fold across its grid)."""
    from . import fit

    return fit(
        table,
        m.base_model.name,
        "m2",
        "hybrid",
        seed=seed,
        uncertainty=False,
        progress=progress,
        **base_options,
    )


def table_uncertainty_record(
    proj: TableProjection, shape: dict[str, float], coef: Any, names: list[str], mat: Material
) -> tuple[dict[str, Any], list[str]]:
    """Intervals (Eq. CT.5) and the ΔE00 radius per ASTM E2194 geometry, for the provenance
    (``parameters`` holds the shape, ``cells_se`` the table colours' standard errors), and the
    fit's warnings. The other models' rules hold: above ``CHI2_RED_MAX`` against stated
    errors the colour record is a note, not radii (:func:`~gonio.fit.diagnostics.misfit_note`),
    and the residuals' autocorrelation along the captures is recorded."""
    from .diagnostics import capture_autocorrelation, color_record, misfit_note, table_warnings
    from .table_uncertainty import color_cells, table_covariance

    try:
        unc = table_covariance(proj, shape, coef, names)
    except (GonioError, np.linalg.LinAlgError) as exc:
        return {"method": None, "note": f"no covariance (Eq. CT.5): {exc}"}, []
    assert unc.residuals is not None
    rows = np.arange(len(proj.table))
    unc.info["residual_autocorrelation"] = capture_autocorrelation(proj.table, rows, unc.residuals)
    cells = {f"{n}{lab}" for n in mat.model.table_names for lab in mat.model.table_labels}
    in_table = np.array([p.name in cells for p in mat.model.flat_parameters()])
    # intervals for the shape; the cells' standard errors only (no (6 K + shape)^2 covariance)
    record = unc.as_dict(covariance=False, only=np.flatnonzero(~in_table))
    se = unc.se
    record["cells_se"] = {
        unc.names[k]: (float(se[k]) if np.isfinite(se[k]) else None)
        for k in np.flatnonzero(in_table)
    }
    if unc.misfit is not None:
        record["color"] = {"method": None, "note": misfit_note(unc)}
    else:
        record["color"] = color_record(mat, unc, columns=color_cells(mat.model, "astm-e2194"))
    return record, table_warnings(unc, mat.model)


def project_table(
    table: SampleTable, m: Any, base: Any, smoothness: float, uncertainty: bool = True
) -> ColorTableFit:
    """Eq. CT.2 at ``smoothness`` from the base fit ``base`` (:func:`table_base_fit`): the
    shape polish, the material with its provenance, and (``uncertainty``) Eq. CT.5's record."""
    t0 = time.perf_counter()
    model = m.name
    lin = m.table_names
    scale = np.array([np.maximum(np.asarray(base.params[n], float), 1e-3) for n in lin])
    proj = TableProjection(table, m, scale, smoothness)
    shape_names, params, coef, nfev = polish_table(proj, base.params)
    shape = {n: params[n] for n in shape_names}
    mat = Material(m, params, name=f"{model}-fit", channels=table.channels)
    mat.provenance.update(table.color_meta())  # camera RGB -> XYZ: gonio color, export
    # the estimator's settings, for a bootstrap that refits the same way (refit_table)
    mat.provenance["table_fit"] = {"smoothness": smoothness, "scale": scale.tolist()}
    t_record = time.perf_counter()
    if uncertainty:
        from .diagnostics import data_coverage

        mat.provenance["uncertainty"], mat.provenance["warnings"] = table_uncertainty_record(
            proj, shape, coef, shape_names, mat
        )
        mat.provenance["coverage"] = data_coverage(table, m, basis=proj.basis)
    t_record = time.perf_counter() - t_record
    m2 = float(score(mat, table)["M2"])
    # where its data is and what it holds, as every fit records it (the base fit ran on the
    # same table): gonio export fits the targets to that data, intervals find it
    same = ("data", "data_digest", "seed", "subset_theta_l", "n_samples")
    mat.provenance.update({k: base.material.provenance[k] for k in same})
    mat.provenance.update({"metric": "m2", "optimizer": "varpro", "cost": m2})
    return ColorTableFit(
        mat,
        m2,
        base,
        knot_coverage(table, m, proj.basis),
        time.perf_counter() - t0,
        {
            "nfev": nfev,
            "smoothness": smoothness,
            "active_set": proj.n_active_set,
            "uncertainty_s": t_record,
        },
    )


def polish_table(
    proj: TableProjection, start: dict[str, Any], max_nfev: int | None = None
) -> tuple[list[str], dict[str, Any], NDArray[np.float64], int]:
    """The shape polish of Eq. CT.2 from the shape of ``start`` (a parameter set holding the
    shape): ``(shape names, the table model's parameters, the colours (3, 2K), projections
    evaluated)``."""
    m = proj.model
    cells = {f"{n}{lab}" for n in m.table_names for lab in m.table_labels}
    shape_p = [p for p in m.parameters if p.name not in cells]

    def to_shape(z: NDArray[np.float64]) -> dict[str, float]:
        return {
            p.name: float(10.0**v if p.log_scale else v) for p, v in zip(shape_p, z, strict=True)
        }

    def search(p: Any, v: float) -> float:
        return float(np.log10(v) if p.log_scale else v)

    z0 = np.array([search(p, float(start[p.name])) for p in shape_p])
    lo = np.array([search(p, p.lower) for p in shape_p])
    hi = np.array([search(p, p.upper) for p in shape_p])
    if max_nfev is None:
        max_nfev = 200 if m.table_dims[1] == 1 else POLISH_MAX_NFEV
    sol = _projected_least_squares(proj, to_shape, np.clip(z0, lo, hi), lo, hi, max_nfev)
    shape = to_shape(sol.x)
    coef = proj.solve([shape])[1][0]
    params: dict[str, Any] = dict(shape)
    for j, n in enumerate(m.table_names):
        for k, lab in enumerate(m.table_labels):
            params[f"{n}{lab}"] = [float(coef[c, j * proj.k + k]) for c in range(3)]
    return [p.name for p in shape_p], params, coef, int(sol.nfev)


def refit_table(
    table: SampleTable, model: str, x: NDArray[np.float64], settings: dict[str, Any]
) -> NDArray[np.float64]:
    """A bootstrap replicate of a table fit: Eq. CT.2 with the fit's own smoothness and scale
    (``settings``, the material's ``provenance["table_fit"]``) on ``table`` (reweighted),
    polished from the fit's shape ``x`` (flat, model units) -> the refitted flat vector."""
    m = get_model(model)
    proj = TableProjection(table, m, np.asarray(settings["scale"]), float(settings["smoothness"]))
    _, params, _, _ = polish_table(proj, m.unpack(np.asarray(x, dtype=np.float64)))
    return np.asarray(m.pack(params), dtype=np.float64)


def _projected_least_squares(
    proj: TableProjection,
    to_shape: Any,
    z0: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    max_nfev: int,
) -> Any:
    """scipy's trust-region least squares on the projected residual over the shape ``z``;
    its Jacobian is the projection's own (:meth:`TableProjection.jacobian`, the colours held
    to their optimum) with the lobe's derivative by central differences in ``z`` (one-sided at
    a bound), in place of forward differences of ``n`` more projections (3/4 of the time)."""
    cache: dict[bytes, NDArray[np.float64]] = {}

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        key = z.tobytes()
        if key not in cache:  # the projection's state is then the one at z (for jac)
            cache.clear()
            cache[key] = proj.solve([to_shape(z)])[0][0]
        return cache[key]

    def jac(z: NDArray[np.float64]) -> NDArray[np.float64]:
        fun(z)
        return proj.jacobian(proj.lobe_derivatives(to_shape, z, lo, hi))

    return least_squares(
        fun, z0, jac=jac, bounds=(lo, hi), x_scale="jac", ftol=POLISH_FTOL, max_nfev=max_nfev
    )


def is_color_table(model: Any) -> bool:
    """Whether ``model`` (a name or a model) is a colour-table model (Eq. CT.1)."""
    m = get_model(model) if isinstance(model, str) else model
    return hasattr(m, "table_names")


def table_fit_result(
    table: SampleTable,
    model: Any,
    metric: str,
    seed: int | None,
    uncertainty: bool = True,
    base_options: dict[str, Any] | None = None,
    progress: Any = None,
    smoothness: float | str | None = None,
) -> FitResult:
    """:func:`fit_color_table` as the :class:`~gonio.fit.result.FitResult` of :func:`gonio.fit.fit`.

    Only the M2 metric (the one CT.2 linearises) is supported. ``base_options`` (GA size and
    stopping, engine, restarts) and ``progress`` go to the base model's fit; ``smoothness``
    as in :func:`fit_color_table`.
    """
    name = model if isinstance(model, str) else model.name
    if str(metric).lower() != "m2":
        raise GonioError(
            f"colour-table model {name}: only the m2 metric is supported, not {metric}"
        )
    res = fit_color_table(
        table,
        name,
        seed=seed,
        uncertainty=uncertainty,
        base_options=base_options,
        progress=progress,
        smoothness=smoothness,
    )
    m = res.material.model
    return FitResult(
        x=m.pack(res.material.params),
        params=res.material.params,
        material=res.material,
        fun=res.m2,
        nfev=int(res.base.nfev) + res.extra["nfev"],
        nit=int(res.base.nit),
        history={},
        time_s=res.time_s,
        success=True,
        message="base-model fit, then variable projection over the shape (Eq. CT.2)"
        + (
            f", smoothness {res.extra['smoothness']:g} chosen by held-out capture (Eq. CT.7)"
            if "smoothness_choice" in res.material.provenance["table_fit"]
            else ""
        ),
        seed=seed,
        optimizer="varpro",
        metric="m2",
        model=name,
        engine=res.base.engine,
        n_samples=int(res.base.n_samples),
        extra={"coverage": res.coverage, "base_model": res.base.model},
    )
