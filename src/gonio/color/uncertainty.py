"""How sure a fitted material's multi-angle colour is: CIELAB covariance and a ΔE00 radius.

Two propagations of a parameter uncertainty (:mod:`gonio.fit.uncertainty`) to the colour at
each geometry of :func:`gonio.color.material_colors`:

* :func:`color_uncertainty` (delta method): ``Cov(Lab_g) = J_g Cov(z) J_g^T`` with ``J_g`` the
  central-difference Jacobian of ``L*a*b*`` against the search coordinates ``z`` (``log10``
  where ``log_mask``). The ΔE00 radius at ``level`` is the ``level`` quantile of
  ``ΔE00(Lab_g, Lab_g + d)`` with ``d ~ N(0, Cov(Lab_g))`` (seeded Monte Carlo, CIEDE2000 is
  not a quadratic form away from neutral), so "the fitted colour is within ``radius`` ΔE00 of
  the truth with probability ``level``".
* :func:`color_spread` (from draws, e.g. the bootstrap's refitted vectors): the ``level``
  quantile of ``ΔE00(Lab_fit, Lab_draw)`` per geometry and the draws' Lab covariance.

Floor 3: this module takes arrays and a material; it knows nothing of fitting.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GonioError
from .colorimetry import delta_e00
from .geometry import AngleGeometry, geometry_vectors
from .multiangle import MultiAngleColors, material_colors

__all__ = ["ColorUncertainty", "color_spread", "color_uncertainty", "search_jacobian"]

Array = NDArray[np.float64]
MC_DRAWS = 4000


@dataclass(frozen=True)
class ColorUncertainty:
    """Per geometry: the fitted ``lab`` ``(G, 3)``, its covariance ``(G, 3, 3)`` and the
    ΔE00 radius ``de00`` ``(G,)`` at ``level``."""

    colors: MultiAngleColors
    lab_cov: Array
    de00: Array
    level: float
    method: str
    ridge_de00: Array | None = None  # largest ΔE00 of the accepted profile points (ridge=...)

    @property
    def lab(self) -> Array:
        return self.colors.lab

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for k, g in enumerate(self.colors.geometries):
            sd = np.sqrt(np.maximum(np.diag(self.lab_cov[k]), 0.0))
            out.append(
                {
                    "name": g.name,
                    "L": float(self.lab[k, 0]),
                    "a": float(self.lab[k, 1]),
                    "b": float(self.lab[k, 2]),
                    "se_L": float(sd[0]),
                    "se_a": float(sd[1]),
                    "se_b": float(sd[2]),
                    "dE00": float(self.de00[k]),
                }
            )
            if self.ridge_de00 is not None:
                out[-1]["dE00_ridge"] = float(self.ridge_de00[k])
        return out

    def as_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "level": self.level,
            "space": self.colors.space.channels,
            "geometries": self.rows(),
        }


def _with_vector(material: Any, x: Array) -> Any:
    from dataclasses import replace

    return replace(material, params=material.model.unpack(x), provenance={})


def _labs_at(material: Any, xs: Array, colors: MultiAngleColors) -> Array:
    """CIELAB ``(K, G, 3)`` of the material with each flat vector of ``xs`` ``(K, n)`` at the
    geometries of ``colors`` (as :func:`material_colors`; one colour conversion for all)."""
    from ..models.base import Model

    wi, wo = geometry_vectors(colors.geometries)
    model, xs = material.model, np.atleast_2d(np.asarray(xs, dtype=np.float64))
    if type(model).evaluate is not Model.evaluate:  # its own evaluation (a neural BRDF)
        beta = np.array([np.pi * _with_vector(material, x).evaluate(wi, wo) for x in xs])
    else:  # every entry checked as Material.evaluate does (the checks are per-entry ranges
        for x in (xs.min(axis=0), xs.max(axis=0)):  # and finiteness: the extremes hold them),
            model.validate(model.unpack(x))  # all vectors evaluated in one call
        beta = np.pi * model.evaluate_population(xs, wi, wo)
    if not np.all(np.isfinite(beta)):
        raise GonioError(f"material {material.name}: non-finite fr at a multi-angle geometry")
    return colors.space.to_lab(beta)


def _lowest(material: Any, log_mask: Array) -> Array:
    """The lowest physical value of each flat entry in search coordinates (``-inf`` if none):
    a central difference must not step below it (an albedo fitted at 1e-7)."""
    try:
        lo = np.array([p.physical_limits()[0] for p in material.model.flat_parameters()])
    except AttributeError:  # not an analytic model
        return np.full(log_mask.shape, -np.inf)
    with np.errstate(divide="ignore"):
        return np.where(log_mask, np.log10(np.maximum(lo, 0.0)), lo)


def search_jacobian(
    material: Any,
    log_mask: ArrayLike,
    free: ArrayLike,
    evaluate: Callable[[Array], Array],
    h: float = 1e-6,
) -> Array:
    """Central differences ``(k, ...)`` of ``evaluate`` (flat vectors ``(K, n)`` in model units
    -> ``(K, ...)``) against the search coordinates ``z`` of the entries ``free`` of
    ``material``'s vector (``log10`` where ``log_mask``): steps ``h max(1, |z|)``, one-sided
    where a step down would cross the entry's physical limit; ``10**z`` only where ``z`` is
    ``log10`` (a film thickness in nm would overflow the unused branch)."""
    log_mask = np.asarray(log_mask, dtype=bool)
    free = np.asarray(free, dtype=np.intp)
    x = np.asarray(material.vector, dtype=np.float64)
    z = np.where(log_mask, np.log10(np.maximum(x, 1e-300)), x)
    if not free.size:
        return np.zeros((0, *np.shape(evaluate(x[None]))[1:]))
    steps = h * np.maximum(1.0, np.abs(z[free]))
    down = np.where(z[free] - steps >= _lowest(material, log_mask)[free], steps, 0.0)
    Z = np.repeat(z[None], 2 * free.size, axis=0)
    Z[np.arange(free.size), free] += steps
    Z[free.size + np.arange(free.size), free] -= down  # one-sided at a physical limit
    X = Z.copy()
    X[:, log_mask] = 10.0 ** Z[:, log_mask]
    values = evaluate(X)
    span = (steps + down).reshape(-1, *([1] * (values.ndim - 1)))
    return (values[: free.size] - values[free.size :]) / span


def de00_radius(lab: Array, lab_cov: Array, level: float, seed: int = 0) -> Array:
    """``level`` quantile of ``ΔE00(lab, lab + d)``, ``d ~ N(0, lab_cov)``, per row ``(G,)``."""
    rng = np.random.default_rng(seed)
    e = rng.standard_normal((MC_DRAWS, 3))
    w, V = np.linalg.eigh(0.5 * (lab_cov + np.swapaxes(lab_cov, 1, 2)))  # (G, 3), (G, 3, 3)
    d = np.einsum("mj,gj,gij->gmi", e, np.sqrt(np.maximum(w, 0.0)), V)  # (G, M, 3)
    ref = np.broadcast_to(lab[:, None, :], d.shape)
    return np.quantile(delta_e00(ref, ref + d), level, axis=1)


def color_uncertainty(
    material: Any,
    cov_z: ArrayLike,
    log_mask: ArrayLike,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    level: float = 0.95,
    h: float = 1e-6,
    space: Any | None = None,
    seed: int = 0,
    ridge: ArrayLike | None = None,
    columns: ArrayLike | None = None,
) -> ColorUncertainty:
    """Delta-method CIELAB covariance and ΔE00 radius of ``material`` (see the module doc).

    ``columns``: the entries of the vector that can move these colours (default: every entry
    with variance); a colour table's other cells have a zero derivative and are skipped.

    ``cov_z``: covariance of the flat parameter vector in search coordinates ``(n, n)``;
    ``log_mask``: which entries are ``log10`` there. ``ridge``: parameter vectors (model units)
    the data accept along the fit's weak directions (:func:`gonio.fit.uncertainty.
    profile_points`: an exact ridge such as ABC's A-eta for a metal, a curving valley, a
    parameter at its bound); the radius is then at least the largest ΔE00 between the fitted
    colour and theirs, since the data cannot tell them apart.
    """
    cov_z = np.asarray(cov_z, dtype=np.float64)
    log_mask = np.asarray(log_mask, dtype=bool)
    x = np.asarray(material.vector, dtype=np.float64)
    n = x.size
    if cov_z.shape != (n, n) or log_mask.shape != (n,):
        raise GonioError(
            f"material {material.name}: parameter covariance has shape {cov_z.shape}, "
            f"expected ({n}, {n})"
        )
    if not np.all(np.isfinite(cov_z)):
        raise GonioError(f"material {material.name}: the parameter covariance is not finite")
    colors = material_colors(material, geometries, space=space)
    free = np.flatnonzero(np.diag(cov_z) > 0)
    if columns is not None:
        free = np.intersect1d(free, np.asarray(columns, dtype=np.intp))
    diff = search_jacobian(material, log_mask, free, lambda X: _labs_at(material, X, colors), h)
    Jf = np.moveaxis(diff, 0, -1)  # (G, 3, free); the other columns are zero
    lab_cov = np.einsum("gik,kl,gjl->gij", Jf, cov_z[np.ix_(free, free)], Jf, optimize=True)
    radius = de00_radius(colors.lab, lab_cov, level, seed)
    ridge_de = None
    if ridge is not None and np.asarray(ridge).size:
        labs = _labs_at(material, np.atleast_2d(np.asarray(ridge, dtype=np.float64)), colors)
        ridge_de = delta_e00(np.broadcast_to(colors.lab, labs.shape), labs).max(axis=0)
        radius = np.maximum(radius, ridge_de)
    method = "delta" if ridge_de is None else "delta+ridge"
    return ColorUncertainty(colors, lab_cov, radius, level, method, ridge_de)


def color_spread(
    material: Any,
    draws: ArrayLike,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    level: float = 0.95,
    space: Any | None = None,
) -> ColorUncertainty:
    """ΔE00 spread of parameter ``draws`` ``(B, n)`` (model units) about ``material``."""
    draws = np.atleast_2d(np.asarray(draws, dtype=np.float64))
    colors = material_colors(material, geometries, space=space)
    labs = _labs_at(material, draws, colors)  # (B, G, 3)
    de = delta_e00(np.broadcast_to(colors.lab, labs.shape), labs)  # (B, G)
    cov = np.array([np.cov(labs[:, k, :], rowvar=False) for k in range(labs.shape[1])])
    return ColorUncertainty(colors, cov, np.quantile(de, level, axis=0), level, "draws")
