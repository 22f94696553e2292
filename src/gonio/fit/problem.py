"""A fitting problem: sample table + model + metric + bounds -> one vectorised cost.

:class:`FitProblem` validates the input (empty table, all samples masked, NaN, a subset that
selects nothing, unknown model/metric, inverted bounds: :class:`~gonio.errors.GonioError`),
keeps only the fitted rows, and exposes

* :meth:`FitProblem.cost` -- ``(P, n)`` model-unit vectors -> ``(P,)`` on the chosen engine
  (fast Dr.Jit float32 or numpy float64), counting evaluations;
* :meth:`FitProblem.cost_unit` -- the same on unit-cube vectors of the search space (what the
  GA and the peers optimise: ``log10`` for parameters that span decades);
* :meth:`FitProblem.cost64` -- the float64 numpy reference cost of one vector (final reports).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GonioError
from ..metrics import Metric, Target, get_metric
from ..models import Geometry, Model, get_model
from ..samples import SampleTable
from .bounds import Bounds, make_bounds
from .engine import DrJitCost, NumpyCost, make_cost

__all__ = ["FitProblem", "theta_l_subset"]

log = logging.getLogger("gonio")

Array = NDArray[np.float64]


def theta_l_subset(
    table: SampleTable, theta_l: Iterable[float] | None
) -> tuple[SampleTable, list[float] | None]:
    """``(the rows of these capture directions, the subset as floats)``; ``theta_l=None``: the
    whole table. An empty subset, or a value the table does not have, is an error."""
    if theta_l is None:
        return table, None
    subset = [float(t) for t in theta_l]
    if not subset:
        raise GonioError("the theta_l subset is empty")
    return table.subset_theta_l(subset), subset


class FitProblem:
    """Everything an optimiser needs: bounds, a vectorised cost and an evaluation counter."""

    def __init__(
        self,
        table: SampleTable,
        model: str | Model = "abc",
        metric: str | Metric = "m2",
        bounds: Mapping[str, Any] | str | Path | Bounds | None = None,
        theta_l: Iterable[float] | None = None,
        engine: str = "auto",
    ) -> None:
        self.model = get_model(model) if isinstance(model, str) else model
        if not getattr(self.model, "fittable", True):
            raise GonioError(f"model {self.model.name!r} has no free parameters to fit")
        self.metric = get_metric(metric)
        self.bounds = make_bounds(self.model, bounds)
        if len(table) == 0:
            raise GonioError("the sample table is empty")
        table, self.subset = theta_l_subset(table, theta_l)
        self.table = table
        if not table.mask.any():
            raise GonioError(f"all {len(table)} samples of the table are masked (valid=0/weight=0)")
        self.target = Target.build(
            self.metric, table.rgb, table.cos_i, weight=table.weight, mask=table.mask
        )
        rows = self.target.rows
        _check_degenerate(table.rgb[rows], table.wi[rows], table.wo[rows], self.bounds.n)
        self.wi, self.wo = table.wi[rows], table.wo[rows]
        self.engine_name = engine
        self._fast = make_cost(self.model, self.target, self.wi, self.wo, engine=engine)
        self._ref = NumpyCost(self.model, self.target, self.wi, self.wo)
        self._f64: DrJitCost | NumpyCost | None = None
        self._omega: Array | None = None
        self._projected: tuple[Array, Array, Array | None] | None = None
        #: score projected populations by the metric linearised at the data (hybrid GA phase)
        self.linearised = False
        self.nfev = 0

    # ------------------------------------------------------------------ sizes and names
    @property
    def n(self) -> int:
        return self.bounds.n

    @property
    def n_samples(self) -> int:
        return len(self.target)

    @property
    def engine(self) -> str:
        return self._fast.engine

    # ------------------------------------------------------------------ costs
    def cost(self, X: ArrayLike) -> Array:
        """Costs of model-unit vectors ``(P, n)`` (clipped into the bounds) on the fast engine."""
        X = self.bounds.clip(np.atleast_2d(X))
        self.nfev += X.shape[0]
        return self._fast(X)

    def cost_unit(self, U: ArrayLike) -> Array:
        """Costs of unit-cube search vectors ``(P, n)``."""
        last = self._projected
        if last is not None and last[0] is U:  # the population just projected: its exact X
            if last[2] is None:
                return self.cost(last[1])
            self.nfev += last[1].shape[0]
            return last[2]
        return self.cost(self.bounds.from_unit(np.atleast_2d(U)))

    def _precise(self) -> DrJitCost | NumpyCost:
        if self._f64 is None:
            if isinstance(self._fast, DrJitCost):
                self._f64 = DrJitCost(self.model, self.target, self.wi, self.wo, "float64")
            else:
                self._f64 = self._ref
        return self._f64

    def cost_precise(self, X: ArrayLike) -> Array:
        """Costs in float64 (Dr.Jit LLVM float64 when available, else numpy): for polishing."""
        X = self.bounds.clip(np.atleast_2d(X))
        self.nfev += X.shape[0]
        return self._precise()(X)

    def sums_precise(self, X: ArrayLike) -> Array:
        """float64 weighted residual means ``(P, 3)`` (see :meth:`Target.sums`)."""
        X = self.bounds.clip(np.atleast_2d(X))
        self.nfev += X.shape[0]
        return self._precise().sums(X)

    def residuals_precise(self, X: ArrayLike) -> Array:
        """float64 weighted differences ``sqrt(w_n) (t(fe) - t(fm))``, ``(P, N, 3)``."""
        X = self.bounds.clip(np.atleast_2d(X))
        self.nfev += X.shape[0]
        return self._precise().residuals(X)

    def cost64(self, x: ArrayLike) -> float:
        """float64 numpy reference cost of one model-unit vector (not counted)."""
        return float(self._ref(self.bounds.clip(np.atleast_2d(x)))[0])

    def per_channel64(self, x: ArrayLike) -> list[float]:
        return [float(v) for v in self._ref.per_channel(self.bounds.clip(x))]

    @property
    def separable(self) -> bool:
        """True when the model's per-channel scales can be solved (``Model.linear``)."""
        return self.model.linear is not None

    def project_unit(self, U: ArrayLike) -> Array:
        """Unit-cube vectors with each channel's linear scales replaced by their optimum.

        See :mod:`gonio.fit.separable`; the nonlinear coordinates are left as they are. For the
        metrics where the projection is exact (M1, RMSE) the projected population's costs come
        from the same sums and :meth:`cost_unit` returns them without another kernel; with
        :attr:`linearised` set, so do the costs of the other RMS metrics, linearised at the data
        (``sum_n w_n t'(fm_n)^2 (fe_n - fm_n)^2`` in place of ``sum_n w_n (t(fe_n) - t(fm_n))^2``).
        """
        from .separable import INV_PI, is_exact, quadratic_form, solve_box_2x2

        if self._omega is None:
            self._prepare_projection()
        X = self.bounds.from_unit(np.atleast_2d(U))
        sums = self._fast.lobe_sums(X, self._omega)  # (P, 3, 3)
        lo, hi = self.bounds.lower, self.bounds.upper
        d_idx, s_idx = self._linear_columns
        coefficients = (self._s00[None], sums[..., 0] * INV_PI, sums[..., 1])
        coefficients += (self._r0[None], sums[..., 2])
        d, s = solve_box_2x2(
            *coefficients, lo[d_idx][None], hi[d_idx][None], lo[s_idx][None], hi[s_idx][None]
        )
        X = X.copy()
        X[:, d_idx], X[:, s_idx] = d, s
        U_projected = self.bounds.to_unit(X)
        costs = None
        if is_exact(self.metric) or (self.linearised and self.metric.power == 2):
            channel = np.maximum(quadratic_form(d, s, *coefficients) + self._fm_sq[None], 0.0)
            with np.errstate(invalid="ignore"):
                costs = self.metric.total(self.metric.finish(channel, self.target.scale))
            if getattr(self.model, "per_channel_shape", None) and len(X) > 1:
                U_projected, costs = self._channel_composite(X, U_projected, channel, costs)
        self._projected = (U_projected, X, costs)
        return U_projected

    def _channel_composite(
        self, X: Array, U: Array, channel: Array, costs: Array
    ) -> tuple[Array, Array]:
        """Per-channel-lobe models: the worst individual becomes the composite of each
        channel's best (their costs are separable by channel, so it is at least as good)."""
        names = self.bounds.names
        worst = int(np.argmax(costs))
        best = np.argmin(channel, axis=0)  # (3,) best individual per channel
        row = X[int(np.argmin(costs))].copy()
        for c, ch in enumerate("rgb"):
            cols = [k for k, name in enumerate(names) if name.endswith(f"_{ch}")]
            row[cols] = X[best[c], cols]
        X[worst] = row
        U = U.copy()
        U[worst] = self.bounds.to_unit(row)
        composite = channel[best, np.arange(3)]
        with np.errstate(invalid="ignore"):
            costs = costs.copy()
            costs[worst] = self.metric.total(self.metric.finish(composite, self.target.scale))
        return U, costs

    def _prepare_projection(self) -> None:
        """The sample-only sums of the projection (diffuse terms over the upper samples)."""
        from .separable import INV_PI, linearisation_weights

        self._omega = linearisation_weights(self.target)
        fm = self.target.measured
        upper = Geometry.from_vectors(self.wi, self.wo).upper[:, None]  # where fr is not forced 0
        self._s00 = (self._omega * upper).sum(axis=0) * INV_PI**2
        self._r0 = (self._omega * upper * fm).sum(axis=0) * INV_PI
        self._fm_sq = (self._omega * fm * fm).sum(axis=0)

    def searched_mask(self, projected: bool = True) -> NDArray[np.bool_]:
        """Parameters a search moves: not fixed by equal bounds and, with the variable
        projection (``projected`` and a separable model), not a linear scale it solves."""
        b = self.bounds
        mask = b.upper > b.lower
        if projected and self.separable:
            d_idx, s_idx = self._linear_columns
            mask[d_idx + s_idx] = False
        return mask

    @property
    def _linear_columns(self) -> tuple[list[int], list[int]]:
        names = self.bounds.names
        dname, sname = self.model.linear  # type: ignore[misc]
        return (
            [names.index(f"{dname}_{c}") for c in "rgb"],
            [names.index(f"{sname}_{c}") for c in "rgb"],
        )

    def describe_data(self) -> str:
        """The table's file, absolute (a material finds its data from any folder), or, for a
        table made in memory, its source."""
        meta = self.table.meta
        path = meta.get("path")
        if path and Path(path).is_file():
            return str(Path(path).resolve())
        return str(path or meta.get("source") or "table")


def _check_degenerate(rgb: Array, wi: Array, wo: Array, n_params: int) -> None:
    """Refuse a channel that is zero everywhere (as ``gonio eval`` does); warn when there are
    fewer distinct geometries than free parameters (the fit is then not determined)."""
    peak = rgb.max(axis=0)
    if (peak <= 0).any():
        c = "RGB"[int(np.argmax(peak <= 0))]
        raise GonioError(f"channel {c} of every fitted sample is 0: there is nothing to fit")
    distinct = np.unique(np.round(np.hstack([wi, wo]), 9), axis=0).shape[0]
    if distinct < n_params:
        log.warning(
            "the fit is under-determined: %d distinct geometr%s for %d free parameters; "
            "the result is one of many equally good fits",
            distinct,
            "y" if distinct == 1 else "ies",
            n_params,
        )
