"""Confidence bands of a fitted material's fr, from the fit's own delta-method covariance.

``gonio fit`` stores the covariance of the search coordinates ``z`` (``log10`` of the
log-scale parameters, :mod:`gonio.fit.uncertainty`) in ``provenance["uncertainty"]``
(``cov_search``). At directions ``(wi, wo)`` the first-order (delta method) variance of
``fr_c`` is ``J_c Cov(z) J_c^T``, with ``J_c`` the central-difference Jacobian of ``fr_c``
against ``z`` (:func:`gonio.color.uncertainty.search_jacobian`, as for the ΔE00 radii;
parameters at a bound have zero variance and no step), and the band at the record's ``level``
is ``fr +- q sd`` with ``q`` the normal quantile: the propagation of the ΔE00 radii, to fr
instead of CIELAB. ``tests/report/test_bands.py`` checks it against Monte Carlo draws.
Parameters the fit marks unidentified (an exact ridge, along which fr does not change to
first order) add nothing; the ΔE00 radii's widening along a ridge is not repeated here.
Materials without such a record (bootstrap fits, colour tables, published fits) have none;
a colour table's legend says why (its record keeps each cell's se, not their covariance).
A fit to stated standard errors that misses the data by far more than them (``chi2_red`` above
:data:`CHI2_RED_MAX`) has its covariance scaled by ``chi2_red``; its band then describes the
misfit, and the plots leave it out and say so (:attr:`FrBand.describes_fit`).
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..color.uncertainty import search_jacobian
from ..fit.uncertainty import CHI2_RED_MAX

__all__ = ["CHI2_RED_MAX", "FrBand", "fr_band", "plotted_band"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FrBand:
    """fr ``(N, 3)`` (1/sr), its standard deviation ``sd``, the band's ``level`` and the fit's
    reduced chi-square against the table's stated standard errors (``None`` without them)."""

    fr: Array
    sd: Array
    level: float
    chi2_red: float | None = None

    @property
    def describes_fit(self) -> bool:
        """Whether the model fits within ~3x the stated noise (:data:`CHI2_RED_MAX`)."""
        return self.chi2_red is None or self.chi2_red <= CHI2_RED_MAX

    @property
    def half_width(self) -> Array:
        return NormalDist().inv_cdf(0.5 + self.level / 2.0) * self.sd

    @property
    def lower(self) -> Array:
        return self.fr - self.half_width

    @property
    def upper(self) -> Array:
        return self.fr + self.half_width


def _search_record(material: Any) -> tuple[Array, NDArray[np.bool_], float, Any] | None:
    """``(Cov(z), log mask, level, chi2_red)`` of a material's delta-method record, or
    ``None``."""
    rec = (getattr(material, "provenance", None) or {}).get("uncertainty") or {}
    cov, search = rec.get("cov_search"), rec.get("search")
    model = getattr(material, "model", None)
    if rec.get("method") != "delta" or cov is None or search is None or model is None:
        return None
    cov = np.asarray(cov, dtype=np.float64)
    n = len(model.flat_names())
    if cov.shape != (n, n) or len(search) != n or not np.all(np.isfinite(cov)):
        return None
    params = rec.get("parameters") or {}
    ident = [bool((params.get(nm) or {}).get("identified", True)) for nm in model.flat_names()]
    cov = np.where(np.outer(ident, ident), cov, 0.0)  # an exact ridge leaves fr unchanged
    chi2 = rec.get("chi2_red") if str(rec.get("noise", "")).startswith("stated") else None
    return cov, np.array([s == "log10" for s in search]), float(rec.get("level", 0.95)), chi2


def fr_band(material: Any, wi: ArrayLike, wo: ArrayLike) -> FrBand | None:
    """The delta-method band of ``material``'s fr at ``(wi, wo)`` ``(N, 3)`` (module doc), or
    ``None`` when its provenance holds no delta-method covariance of its parameters."""
    found = _search_record(material)
    if found is None:
        return None
    cov, log_mask, level, chi2 = found
    model = material.model
    wi, wo = np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64)
    free = np.flatnonzero(np.diag(cov) > 0)

    def evaluate(X: Array) -> Array:
        return model.evaluate_population(X, wi, wo)  # (K, N, 3)

    jac = search_jacobian(material, log_mask, free, evaluate)
    var = np.einsum("knc,kl,lnc->nc", jac, cov[np.ix_(free, free)], jac)
    fr = evaluate(np.asarray(material.vector, dtype=np.float64)[None])[0]
    return FrBand(fr, np.sqrt(np.maximum(var, 0.0)), level, None if chi2 is None else float(chi2))


def plotted_band(material: Any, wi: ArrayLike, wo: ArrayLike, weight: Any = 1.0) -> Any:
    """What a plot draws: ``(lower, upper, level)`` of :func:`fr_band` times ``weight`` (e.g.
    ``cos theta_i``), a note when the band would describe the misfit
    (:attr:`FrBand.describes_fit`) or the record cannot give one (a colour table), or ``None``
    (no uncertainty record)."""
    band = fr_band(material, wi, wo)
    if band is None:
        return _why_no_band(material)
    if not band.describes_fit:
        return f"no band: \u03c7\u00b2red {band.chi2_red:.1g} > {CHI2_RED_MAX:g}"
    return band.lower * weight, band.upper * weight, band.level


def _why_no_band(material: Any) -> str | None:
    """The legend's note for a colour-table fit: its record (Eq. CT.5) keeps each cell's
    standard error, not the cells' covariance a band needs; its ΔE00 radii are in the record."""
    from ..fit.color_table import is_color_table

    rec = (getattr(material, "provenance", None) or {}).get("uncertainty")
    if rec and getattr(material, "model", None) is not None and is_color_table(material.model):
        return "no band: colour table (per-cell se only; ΔE00 radii in the record)"
    return None
