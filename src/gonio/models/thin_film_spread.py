"""Thin-film interference with a uniform spread of film thickness (Eqs. TS.1-TS.4).

Effect pigments (coated mica or alumina flakes) and printed varnishes do not hold one film
thickness: within a pixel the thickness varies, which washes the interference colours out.
Model ``thin_film_spread`` is :mod:`.thin_film`'s model with the film thickness uniformly
distributed on ``[d (1 - w), d (1 + w)]`` (``w``: the relative half-width, ``spread``)::

    fr_c = kd_c / pi + ks_c D G2 max(<F_c>(v.h), 0) / (4 (n.l)(n.v)),
    <F_c> = 1 / (2 w d) int_(d(1-w))^(d(1+w)) F_c(d') dd'                           (TS.1)

The average is exact and costs two table reads per order. The thickness enters Eq. TF.4 only
through ``H_c(m OPD)``, and ``OPD = 2 eta_film d cos t2`` is linear in ``d``, so order ``m``
averages ``H_c`` over ``[L - a, L + a]`` (``L = m OPD``, ``a = w L``)::

    <H_c>(L, a) = (J_c(L + a) - J_c(L - a)) / (2 a),
    J_c(x) = int S_c(lambda) lambda / (2 pi i) e^(2 pi i x / lambda) dlambda   (J_c' = H_c)  (TS.2)

``J_c`` is demodulated like TF.5, ``J_c(x) = e^(2 pi i k0 x) K_c(x)``, and so::

    <H_c> = e^(2 pi i k0 L) (e^(i theta) K_c(L + a) - e^(-i theta) K_c(L - a)) / (2 a),
    theta = 2 pi k0 a                                                               (TS.3)

The carrier ``e^(2 pi i k0 L)`` joins the Fresnel phase as in TF.5, so the series loop of
:func:`gonio.models.thin_film.airy_series` is reused with this term in place of ``G_c(m OPD)``.
``K_c`` and ``K_c' = int S_c (1 - k0 lambda) e^(2 pi i x (1/lambda - k0)) dlambda`` are
tabulated every ``h`` = 4 nm and read by cubic Hermite interpolation::

    |K_c - hermite| <= h^4 / 384 (2 pi Delta)^4 max_c int |S_c| lambda / (2 pi)     (TS.4)

(:func:`hermite_bound`, 3e-8). **Truncation**: every later order's ``|<H_c>|`` is at most
``sup_(x >= L - a) |G_c(x)|`` (an average of ``|G_c|``) and at most
``sup_(x >= L - a) |K_c(x)| / a`` (TS.2), so TF.7 holds with the smaller of the two, which
stops wide spreads after few orders. **Small spreads**: ``a`` is held at least
:data:`MIN_HALF_PATH_NM` = 1 nm (below it the difference TS.2 loses precision in float32);
that averages over +-1 nm of path where ``w L`` is less (thin films at grazing angles), off by
at most ``a^2 / 6 max |H_c''| <= 7e-5``. ``spread`` is bounded below by :data:`MIN_SPREAD`
(0.5 %), where the model is :mod:`.thin_film`'s within 1e-3 (a test; for a smaller spread use
``thin_film``). Checked against a thickness
average of the transfer-matrix package ``tmm`` in ``tests/models/test_thin_film_spread.py``.

glTF's ``KHR_materials_iridescence`` can hold the spread as ``iridescenceThicknessMinimum`` /
``Maximum`` = ``d (1 -+ w)`` with a thickness texture of uniformly distributed values; OpenPBR
has one ``thin_film_thickness``. :func:`spread_mapping` gives both; gonio's exporters write the
film at its mean thickness ``d`` and score what the target draws.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import Ops
from .base import Parameter
from .thin_film import (
    _D_MAX,
    _ETA_FILM_MAX,
    CARRIER_PER_NM,
    ORDERS,
    TABLE_STEP_NM,
    WAVELENGTHS_NM,
    ThinFilmGGX,
    _transform,
    airy_series,
    channel_sensitivities,
    interpolation_bound,
    series_rgb,
    thin_film_mapping,
)

__all__ = [
    "MIN_HALF_PATH_NM",
    "MIN_SPREAD",
    "ThinFilmSpreadGGX",
    "film_orders_spread",
    "film_reflectance_spread",
    "hermite_bound",
    "spread_mapping",
    "spread_table",
]

MIN_SPREAD = 0.005  #: smallest relative half-width (below: thin_film within 1e-4)
MAX_SPREAD = 0.5  #: largest relative half-width (thickness from d/2 to 3d/2)
MIN_HALF_PATH_NM = 1.0  #: least half-width ``a`` of the path average TS.2 (nm)
_OFFSET_NM = 2.0 * TABLE_STEP_NM  # the table starts at -offset: L - a >= -MIN_HALF_PATH_NM
_X_MAX = ORDERS * 2.0 * _ETA_FILM_MAX * _D_MAX * (1.0 + MAX_SPREAD) + MIN_HALF_PATH_NM


def _k_transforms(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """``K_c(x)``, ``K_c'(x)`` of Eq. TS.3 and ``G_c(x)`` of TF.5, each ``(x.size, 6)`` (Re
    r, g, b, Im r, g, b). With ``g_lam = int S_c lambda / (2 pi) e^(...)``, ``K = -i g_lam``
    and ``K' = int S_c (1 - k0 lambda) e^(...) = G - 2 pi k0 g_lam`` (the same quadrature)."""
    g_lam = _transform(x, lambda lam: lam / (2.0 * np.pi))
    g = _transform(x)
    k = np.concatenate([g_lam[:, 3:], -g_lam[:, :3]], axis=1)  # times -i
    return k, g - (2.0 * np.pi * CARRIER_PER_NM) * g_lam, g


def _sup_after(mag: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sup_(j >= i) mag_j`` per row ``i``."""
    return np.maximum.accumulate(mag[::-1])[::-1]


@functools.cache
def spread_table() -> NDArray[np.float64]:
    """Rows on ``x_i = i h - offset``: ``K(x_i)``, ``K(x_(i+1)) - K(x_i)``, ``h K'(x_i)``,
    ``h K'(x_(i+1))`` (six numbers each, as :func:`_k_transforms`), then the bounds
    ``sup_(x >= x_i) |G_c(x)|`` and ``sup_(x >= x_i) |K_c(x)|`` of the truncation rule, then
    zeros (32 numbers: one packet load per row)."""
    h = TABLE_STEP_NM
    x = np.arange(-_OFFSET_NM, _X_MAX + 3 * h, h)
    k, dk, g = _k_transforms(x)
    lam, s = channel_sensitivities()
    dk_sup = float(np.abs(s).sum(axis=0).max() * np.abs(1.0 - CARRIER_PER_NM * lam).max())
    out = np.zeros((x.size - 1, 32))
    out[:, 0:6], out[:, 6:12] = k[:-1], np.diff(k, axis=0)
    out[:, 12:18], out[:, 18:24] = h * dk[:-1], h * dk[1:]
    g_mag = np.sqrt(g[:, :3] ** 2 + g[:, 3:] ** 2).max(axis=1)
    k_mag = np.sqrt(k[:, :3] ** 2 + k[:, 3:] ** 2).max(axis=1)
    out[:, 24] = _sup_after(g_mag)[:-1] + interpolation_bound() + hermite_bound()
    out[:, 25] = _sup_after(k_mag)[:-1] + h * dk_sup  # |K| between nodes: + h sup |K'|
    out.setflags(write=False)
    return out


def hermite_bound() -> float:
    """Eq. TS.4: ``h^4 / 384 (2 pi Delta)^4 max_c int |S_c| lambda / (2 pi) dlambda``, the
    Hermite interpolation error of ``K_c`` (whose spectrum lies in ``|nu| <= 2 pi Delta``)."""
    lam, s = channel_sensitivities()
    delta = 0.5 * (1.0 / WAVELENGTHS_NM[0] - 1.0 / WAVELENGTHS_NM[1])
    l1 = float((np.abs(s) * lam[:, None] / (2.0 * np.pi)).sum(axis=0).max() * (lam[1] - lam[0]))
    return TABLE_STEP_NM**4 / 384.0 * (2.0 * np.pi * delta) ** 4 * l1


def _k_at(ops: Ops, x: Any) -> tuple[list[Any], Any, Any]:
    """``K_c(x)`` by cubic Hermite interpolation of :func:`spread_table`, and its row's two
    bounds."""
    t, row = ops.lookup_rows(spread_table(), TABLE_STEP_NM, x + _OFFSET_NM, 26)
    t2 = t * t
    u, h10, h11 = t2 * (3.0 - 2.0 * t), t * (1.0 - t) * (1.0 - t), t2 * (t - 1.0)
    k = [row[j] + u * row[j + 6] + h10 * row[j + 12] + h11 * row[j + 18] for j in range(6)]
    return k, row[24], row[25]


def spread_term(ops: Ops, L: Any, extra: tuple[Any, ...]) -> tuple[list[Any], Any]:
    """Order ``m``'s averaged transform (Eq. TS.3 without its carrier) at ``L = m OPD`` with
    ``extra = (w,)``, and the bound on every later order's (module docstring)."""
    a = ops.maximum(L * extra[0], MIN_HALF_PATH_NM)
    hi, _, _ = _k_at(ops, L + a)
    lo, g_sup, k_sup = _k_at(ops, L - a)
    sin_t, cos_t = ops.sincos((2.0 * np.pi * CARRIER_PER_NM) * a)
    inv = 0.5 / a
    re = [(cos_t * (hi[c] - lo[c]) - sin_t * (hi[c + 3] + lo[c + 3])) * inv for c in range(3)]
    im = [(sin_t * (hi[c] + lo[c]) + cos_t * (hi[c + 3] - lo[c + 3])) * inv for c in range(3)]
    return [*re, *im], ops.minimum(g_sup, k_sup * (2.0 * inv))


def film_reflectance_spread(
    ops: Ops, cos1: Any, d: Any, eta_f: Any, eta: Any, kappa: Any, spread: Any
) -> tuple[Any, Any, Any]:
    """Eq. TS.1's ``<F_c>``: the film reflectance (linear sRGB) averaged over thicknesses
    uniform on ``[d (1 - spread), d (1 + spread)]``."""
    state, k = airy_series(ops, cos1, d, eta_f, eta, kappa, spread_term, (spread,))
    return series_rgb(state, k)


def film_orders_spread(
    ops: Ops, cos1: Any, d: Any, eta_f: Any, eta: Any, kappa: Any, spread: Any
) -> Any:
    """The number of orders :func:`film_reflectance_spread` sums per lane."""
    return airy_series(ops, cos1, d, eta_f, eta, kappa, spread_term, (spread,))[0][0] - 1.0


class ThinFilmSpreadGGX(ThinFilmGGX):
    """:class:`ThinFilmGGX` with a uniform spread of film thickness (Eq. TS.1)."""

    name = "thin_film_spread"
    title = "Thin-film interference on GGX, uniform thickness spread"
    equation = (
        "Eq. TS.1: kd/pi + ks D_GGX G2 max(<F_film>(v.h), 0) / (4 (n.l)(n.v)); "
        "<F_film> averaged over d (1 +- spread)"
    )
    parameters = (
        *(
            dataclasses.replace(p, description="mean film thickness") if p.name == "d" else p
            for p in ThinFilmGGX.parameters
        ),
        Parameter(
            "spread",
            "1",
            False,
            MIN_SPREAD,
            MAX_SPREAD,
            True,
            "relative half-width of the thickness spread (d from d(1-w) to d(1+w))",
            minimum=MIN_SPREAD,
            maximum=MAX_SPREAD,  # the J table's reach (and d (1 - w) > 0)
        ),
    )

    nested_start = ("thin_film", {"spread": MIN_SPREAD})  # gonio.fit.nested: never worse

    def airy(self, ops: Ops, cos_d: Any, q: Mapping[str, Any]) -> tuple[tuple[Any, ...], Any]:
        """The series with the spread's per-order term (Eq. TS.3, :func:`spread_term`): the
        lobe is ``D_GGX G2 <F_c> / (4 (n.l)(n.v))``."""
        film = (q["d"], q["eta_film"], q["eta"], q["kappa"])
        return airy_series(ops, cos_d, *film, spread_term, (q["spread"],))


def spread_mapping(params: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`~gonio.models.thin_film.thin_film_mapping` of the mean thickness, with the
    spread as glTF's thickness range (which needs a thickness texture of uniform values to
    draw it) and a note that OpenPBR holds one thickness."""
    out = thin_film_mapping(params)
    d, w = float(params["d"]), float(params["spread"])
    out["khr_materials_iridescence_spread"] = {
        "iridescenceThicknessMinimum": d * (1.0 - w),
        "iridescenceThicknessMaximum": d * (1.0 + w),
        "thickness_texture": "uniformly distributed values in [0, 1]",
    }
    out["notes"].append(
        f"thickness spread +-{100 * w:.3g} %: glTF holds it only with a thickness texture "
        "(not written); OpenPBR holds one thickness: both get the mean d"
    )
    return out
