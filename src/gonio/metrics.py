"""Cost metrics between measured and estimated BRDF samples (paper Eqs. 8, 9, 12).

Each metric is written **once**: a per-sample transform ``t(ops, fr, cos_i)`` against
:class:`~gonio.backend.Ops` plus a reduction. The numpy float64 path below and the fused Dr.Jit
path of :mod:`gonio.fit.engine` run the same :meth:`Metric.transform`.

With ``fm``/``fe`` the measured/estimated fr (1/sr), ``w_n`` the sample weights normalised to
``sum_n w_n = 1`` over the unmasked samples (``w_n = 1/P`` without weights), per channel ``c``::

    m1   (Eq. 8)   sqrt( sum_n w_n [fm cos(ti) - fe cos(ti)]^2 )                 total = sum_c
    m2   (Eq. 9)   sqrt( sum_n w_n [ln(1 + fm cos(ti)) - ln(1 + fe cos(ti))]^2 )  total = sum_c
    err  (Eq. 12)  sum_n w_n |fm - fe| / max_n(fm)                                total = mean_c
    rmse           sqrt( sum_n w_n (fm - fe)^2 )                  total = sqrt(mean_c rmse_c^2)
    cbrt           sqrt( sum_n w_n [cbrt(fm cos ti) - cbrt(fe cos ti)]^2 )  (Fores et al. 2012)
                                                                  total = sqrt(mean_c cbrt_c^2)

So M1 and M2 are the paper's sums over RGB of per-channel RMS differences, Err is the paper's
``1/3 sum_RGB (1/N) sum_P |fm - fe| / max(fm)``, and RMSE/cbrt are single RMS values over all
samples and channels. A weighted mean replaces ``1/P``; masked samples contribute nothing (NaN
there is ignored). Negative measurements (dark-subtracted noise) are used by M1, RMSE and Err;
the log and cube-root metrics (M2, cbrt: :data:`NONNEGATIVE_KINDS`) leave out the samples with a
negative channel. NaN/inf in an *unmasked measured* sample is an error; NaN/inf in a
*prediction* gives that individual the cost ``+inf`` (an optimiser then discards it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backend import NUMPY, Ops
from .errors import GonioError

if TYPE_CHECKING:
    from .material import Material
    from .samples import SampleTable

__all__ = [
    "METRICS",
    "Metric",
    "Target",
    "evaluate_metric",
    "get_metric",
    "score",
]

_CHANNELS = 3
#: transforms defined for fr >= 0 only: their targets leave out samples with a negative channel
NONNEGATIVE_KINDS = ("log_cos", "cbrt_cos")


@dataclass(frozen=True)
class Metric:
    """One cost metric: a per-sample transform and a reduction.

    ``power`` is 2 (root-mean-square of transformed differences) or 1 (mean absolute);
    ``scale_by_max`` divides each channel by the maximum measured fr (Eq. 12); ``combine`` is how
    the three channel values give the total: ``"sum"``, ``"mean"`` or ``"rms"``.
    """

    name: str
    title: str
    equation: str
    kind: str  # "cos", "log_cos", "identity", "cbrt_cos"
    power: int
    combine: str
    scale_by_max: bool = False

    def transform(self, ops: Ops, fr: Any, cos_i: Any) -> Any:
        """The per-sample transform ``t(fr, cos_i)`` whose differences the metric averages."""
        if self.kind == "cos":
            return fr * cos_i
        if self.kind == "log_cos":
            return ops.log_one_plus(fr * cos_i)  # float32 lanes: Eq. FM.1
        if self.kind == "identity":
            return fr
        if self.kind == "cbrt_cos":
            x = ops.maximum(fr * cos_i, 0.0)
            return ops.where(x > 0.0, ops.exp(ops.log(ops.maximum(x, 1e-30)) / 3.0), 0.0)
        raise GonioError(f"metric {self.name!r}: unknown transform kind {self.kind!r}")

    def residual(self, ops: Ops, diff: Any) -> Any:
        """``|diff|^power`` (``power`` 1 or 2)."""
        return diff * diff if self.power == 2 else ops.abs(diff)

    def finish(self, sums: NDArray[np.float64], scale: NDArray[np.float64]) -> NDArray[np.float64]:
        """Per-channel values from weighted residual means ``(..., 3)`` (numpy)."""
        vals = np.sqrt(sums) if self.power == 2 else np.asarray(sums, dtype=np.float64)
        return vals * scale

    def surrogate_weights(
        self, sums: NDArray[np.float64], scale: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """``a_c`` with ``sum_c a_c s_c`` a first-order model of the total in the residual means
        ``s_c`` at ``sums`` (``(3,)``); ``None`` for ``power`` 1 (Err). Minimising the smooth
        ``sum_c a_c s_c(x)`` and updating ``a`` (iteratively reweighted least squares) has the
        minimiser of the total as fixed point, without the kink of ``sqrt`` at a zero residual.
        """
        if self.power != 2:
            return None
        s = np.maximum(np.asarray(sums, dtype=np.float64), 1e-300)
        if self.combine == "sum":
            return scale / (2.0 * np.sqrt(s))
        if self.combine == "mean":
            return scale / (6.0 * np.sqrt(s))
        total = math.sqrt(float(np.mean(s * scale * scale)))
        return scale * scale / (6.0 * max(total, 1e-300))

    def total(self, per_channel: NDArray[np.float64]) -> NDArray[np.float64]:
        """Total cost from per-channel values ``(..., 3)`` -> ``(...)``; NaN -> inf."""
        if self.combine == "sum":
            out = per_channel.sum(axis=-1)
        elif self.combine == "mean":
            out = per_channel.mean(axis=-1)
        else:
            out = np.sqrt(np.mean(per_channel * per_channel, axis=-1))
        return np.where(np.isfinite(out), out, np.inf)


METRICS: dict[str, Metric] = {
    m.name: m
    for m in (
        Metric("m1", "M1: RMS of fr cos(theta_i), summed over RGB", "Eq. 8", "cos", 2, "sum"),
        Metric(
            "m2",
            "M2: RMS of ln(1 + fr cos(theta_i)), summed over RGB",
            "Eq. 9",
            "log_cos",
            2,
            "sum",
        ),
        Metric(
            "err",
            "Err: mean |fm - fe| / max(fm), mean over RGB",
            "Eq. 12",
            "identity",
            1,
            "mean",
            scale_by_max=True,
        ),
        Metric("rmse", "RMSE of fr over samples and channels", "-", "identity", 2, "rms"),
        Metric(
            "cbrt", "RMS of cbrt(fr cos(theta_i)) (Fores et al. 2012)", "-", "cbrt_cos", 2, "rms"
        ),
    )
}


def get_metric(name: str | Metric) -> Metric:
    """The metric called ``name`` (m1, m2, err, rmse, cbrt); :class:`GonioError` otherwise."""
    if isinstance(name, Metric):
        return name
    key = str(name).strip().lower()
    if key not in METRICS:
        raise GonioError(f"unknown metric {name!r}; known metrics: {', '.join(METRICS)}")
    return METRICS[key]


@dataclass(frozen=True)
class Target:
    """Measured samples prepared for one metric: only the unmasked rows, float64.

    ``measured_t`` is the metric transform of the measurements ``(N, 3)``, ``weight`` sums to 1,
    ``scale`` ``(3,)`` multiplies the per-channel values (``1/max(fm)`` for Err, else 1).
    """

    metric: Metric
    measured: NDArray[np.float64]
    measured_t: NDArray[np.float64]
    cos_i: NDArray[np.float64]
    weight: NDArray[np.float64]
    scale: NDArray[np.float64]
    rows: NDArray[np.intp]

    @classmethod
    def build(
        cls,
        metric: str | Metric,
        measured: ArrayLike,
        cos_i: ArrayLike,
        weight: ArrayLike | None = None,
        mask: ArrayLike | None = None,
    ) -> Target:
        """Validate and prepare ``measured`` ``(N, 3)`` fr with ``cos_i`` ``(N,)``."""
        metric = get_metric(metric)
        fm = np.asarray(measured, dtype=np.float64)
        if fm.ndim != 2 or fm.shape[1] != _CHANNELS:
            raise GonioError(f"measured fr must have shape (N, 3), got {fm.shape}")
        n = fm.shape[0]
        cos = np.broadcast_to(np.asarray(cos_i, dtype=np.float64), (n,))
        keep = np.ones(n, bool) if mask is None else np.asarray(mask, bool).reshape(n).copy()
        w = np.ones(n) if weight is None else np.asarray(weight, np.float64).reshape(n)
        if not np.isfinite(w).all() or (w < 0).any():
            i = int(np.argmax(~np.isfinite(w) | (w < 0)))
            raise GonioError(f"sample {i + 1}: weight {w[i]!r} must be finite and >= 0")
        keep &= w > 0
        if not keep.any():
            raise GonioError(f"no samples to score: all {n} samples are masked or have weight 0")
        rows = np.flatnonzero(keep)
        bad = ~np.isfinite(fm[rows]).all(axis=1) | ~np.isfinite(cos[rows])
        if bad.any():
            i = int(rows[np.argmax(bad)])
            raise GonioError(f"sample {i + 1}: measured fr or cos(theta_i) is NaN/inf")
        if metric.kind in NONNEGATIVE_KINDS:
            rows = rows[(fm[rows] >= 0).all(axis=1)]
            if rows.size == 0:
                raise GonioError(
                    f"metric {metric.name}: every sample has a negative channel (the metric "
                    "leaves them out); use m1 or rmse"
                )
        fm, cos, w = fm[rows], np.array(cos[rows]), w[rows]
        if metric.scale_by_max:
            peak = fm.max(axis=0)
            if (peak <= 0).any():
                c = "RGB"[int(np.argmax(peak <= 0))]
                raise GonioError(f"metric {metric.name}: max measured fr of channel {c} is 0")
            scale = 1.0 / peak
        else:
            scale = np.ones(_CHANNELS)
        mt = metric.transform(NUMPY, fm, cos[:, None])
        return cls(metric, fm, mt, cos, w / w.sum(), scale, rows)

    def __len__(self) -> int:
        return int(self.rows.size)

    def per_channel(self, predicted: ArrayLike) -> NDArray[np.float64]:
        """Per-channel values of ``predicted`` ``(N, 3)`` or ``(P, N, 3)`` (rows of the target).

        Returns ``(3,)`` or ``(P, 3)``.
        """
        return self.metric.finish(self.sums(predicted), self.scale)

    def sums(self, predicted: ArrayLike) -> NDArray[np.float64]:
        """Weighted means of the residuals ``|t(fe) - t(fm)|^power``: ``(3,)`` or ``(P, 3)``."""
        fe = np.asarray(predicted, dtype=np.float64)
        if fe.shape[-2:] != self.measured.shape:
            raise GonioError(f"predicted fr has shape {fe.shape}, expected (..., {len(self)}, 3)")
        diff = self.metric.transform(NUMPY, fe, self.cos_i[:, None]) - self.measured_t
        with np.errstate(invalid="ignore", over="ignore"):
            return np.einsum("...nc,n->...c", self.metric.residual(NUMPY, diff), self.weight)

    def cost(self, predicted: ArrayLike) -> NDArray[np.float64] | float:
        """Total cost of ``(N, 3)`` (a float) or of a population ``(P, N, 3)`` (``(P,)``)."""
        tot = self.metric.total(self.per_channel(predicted))
        return float(tot) if np.ndim(tot) == 0 else tot


def evaluate_metric(
    name: str | Metric,
    predicted: ArrayLike,
    measured: ArrayLike,
    cos_i: ArrayLike,
    *,
    weight: ArrayLike | None = None,
    mask: ArrayLike | None = None,
    per_channel: bool = False,
) -> Any:
    """Metric of ``predicted`` ``(N, 3)`` or ``(P, N, 3)`` against ``measured`` ``(N, 3)``.

    ``predicted`` covers all ``N`` rows (masked ones are dropped here). Returns the total
    (float or ``(P,)``), or the per-channel values ``(3,)``/``(P, 3)`` with ``per_channel``.
    """
    tgt = Target.build(name, measured, cos_i, weight=weight, mask=mask)
    fe = np.asarray(predicted, dtype=np.float64)[..., tgt.rows, :]
    return tgt.per_channel(fe) if per_channel else tgt.cost(fe)


def score(
    material: Material | Mapping[str, Any], table: SampleTable, model: str | None = None
) -> dict[str, Any]:
    """M1, M2, Err, RMSE and cbrt of a material against a sample table (for ``gonio eval``).

    ``material`` is a :class:`~gonio.material.Material` or a parameter set (then give
    ``model``). Uses the table's mask and weights. Returns plain floats::

        {"M1": .., "M2": .., "Err": .., "RMSE": .., "cbrt": ..,
         "per_channel": {"M1": [r, g, b], ...}, "n_samples": N}
    """
    if not (isinstance(material, Mapping) or hasattr(material, "evaluate")) or not hasattr(
        table, "wi"
    ):
        raise GonioError(
            f"score(material, table): got {type(material).__name__} and {type(table).__name__} "
            "(a Material or parameter set, then a SampleTable)"
        )
    if isinstance(material, Mapping):
        from .models import get_model

        if model is None:
            raise GonioError("score: a parameter set needs the model name")
        m = get_model(model)
        predicted = m.evaluate(table.wi, table.wo, material)
    else:
        predicted = material.evaluate(table.wi, table.wo)
    out: dict[str, Any] = {"per_channel": {}}
    for key, name in (
        ("M1", "m1"),
        ("M2", "m2"),
        ("Err", "err"),
        ("RMSE", "rmse"),
        ("cbrt", "cbrt"),
    ):
        tgt = Target.build(name, table.rgb, table.cos_i, weight=table.weight, mask=table.mask)
        pc = tgt.per_channel(predicted[tgt.rows])
        out[key] = float(tgt.metric.total(pc))
        out["per_channel"][key] = [float(v) if math.isfinite(v) else math.inf for v in pc]
        out.setdefault("n_samples", len(tgt))  # M1: every unmasked sample
    return out
