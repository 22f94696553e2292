"""Thin-film interference on a micro-facet BRDF (Belcour & Barla 2017), integrated to RGB.

A dielectric film (thickness ``d`` nm, index ``eta_film``) lies on a base of complex index
``eta + i kappa`` (``kappa = 0``: dielectric base; ``kappa > 0``: conductor), in air. The
micro-facet specular term uses the film's reflectance in place of Fresnel::

    fr_c = kd_c / pi + ks_c D_GGX(alpha) G2 max(F_c(v.h), 0) / (4 (n.l)(n.v))    (TF.1)

``F_c`` (Eq. TF.4) is the film's reflectance integrated to linear sRGB: a channel is negative
where the film's colour lies outside sRGB's gamut (e.g. red < -0.01 at normal incidence for
``d`` = 500 nm, ``eta_film`` = 1.8 on ``eta`` = 1.2, by tmm), and fr must not be; it is
clipped to 0, as the glTF reference renderer clips its iridescence Fresnel (``max(I, 0)``).

**Airy reflectance** (per polarisation s, p; Belcour & Barla Eq. 3). With ``r12`` (real) the
air-film amplitude reflection coefficient at ``cos t1 = v.h``, ``r23 = rho e^(i phi)`` the
film-base one at ``cos t2 = sqrt(1 - sin^2 t1 / eta_film^2)``, and the round-trip phase
``delta = 2 pi OPD / lambda``, ``OPD = 2 eta_film d cos t2``::

    R = |r12 + r23 e^(i delta)|^2 / |1 + r12 r23 e^(i delta)|^2                     (TF.2)
      = 1 - T / (1 - q^2) * (1 + 2 sum_(m>=1) (-q)^m cos(m (delta + phi)))           (TF.3)

with ``q = r12 rho`` and ``T = (1 - r12^2)(1 - rho^2)`` (the Poisson-kernel expansion of
``1 / |1 + q e^(ix)|^2``; exact for ``|q| < 1``). The Fresnel coefficients are taken as
wavelength independent (constant indices), so only ``cos(m delta)`` depends on the wavelength.

**Spectral integration** to the channel space (here linear sRGB, D65): the channel response
``S_c(lambda) = sum_X M_cX xbar_X(lambda) E_D65(lambda) / int E ybar`` (CIE 1931 2 deg, 1 nm,
380-780 nm; ``M`` = XYZ -> linear sRGB) integrates Eq. TF.3 term by term::

    F_c = N_c - T / (1 - q^2) (N_c + 2 sum_m (-q)^m Re(e^(i m phi) H_c(m OPD)))        (TF.4)
    H_c(L) = int S_c(lambda) e^(2 pi i L / lambda) d lambda,   N_c = H_c(0) (= 1 in sRGB)

Belcour & Barla's spectral pre-integration, with an exact tabulated transform in place of their
Gaussian fit. The transform is demodulated at the mid-band wavenumber ``k0`` (1/380 and 1/780
per nm averaged)::

    H_c(L) = e^(2 pi i k0 L) G_c(L),  G_c(L) = int S_c e^(2 pi i L (1/lambda - k0)) dlambda (TF.5)

so that ``G_c`` only holds wavenumbers ``|1/lambda - k0| <= Delta = (1/380 - 1/780) / 2`` and
varies slowly, and the carrier joins the Fresnel phase: with ``z = -r12 r23 e^(2 pi i k0 OPD)``
the m-th term is ``Re(z^m G_c(m OPD))`` (one sine and cosine per sample; s and p are summed as
``k_s z_s^m + k_p z_p^m`` against one ``G_c``). ``G_c`` is tabulated (1 nm trapezoid rule)
every ``h`` = :data:`TABLE_STEP_NM` = 4 nm and interpolated linearly, one row per order read
by one packet load (value and increment of the six real numbers)::

    |G_c - lerp| <= (2 pi Delta h)^2 / 8 int |S_c| = 7.1e-5                           (TF.6)

(``|G''| <= (2 pi Delta)^2 int |S_c|``; :func:`interpolation_bound`). **Truncation**: with
``B(L) = sup_(L' >= L) max_c |G_c(L')|`` (tabulated with the row, TF.6's bound added), the
orders after ``m`` of one polarisation add at most::

    T / (1 - q^2) sum_(m' > m) |q|^m' B(m' OPD) <= k |q|^(m+1) / (1 - |q|) B(m OPD)      (TF.7)

(``k = T / (1 - q^2) <= 1``). The series stops per lane once the sum of TF.7 over s and p is
below :data:`TAIL_TOL` = 1e-4, at most :data:`ORDERS` = 12 orders (reached when ``|q| -> 1``,
i.e. near grazing on a conductor). The thickness enters only through ``B(m OPD)``: thick films
stop after few orders because their transform has decayed. The average of s and p gives
unpolarised light. Checked against the transfer-matrix package ``tmm`` with colour-science's
spectral integration, and TF.6-TF.7 against the exact per-wavelength Airy formula TF.2, in
``tests/models/test_thin_film.py``.

Model name ``thin_film``; parameters (the names exporters read):

=========  =====  ===========  ==============  ===============================================
parameter  unit   per channel  default bounds  meaning / glTF, OpenPBR
=========  =====  ===========  ==============  ===============================================
kd         --     yes          0 .. 1          diffuse albedo (base colour of a dielectric)
ks         --     yes          0 .. 2          specular scale (1 = physical; glTF: 1)
alpha      --     no           0.005 .. 1 log  GGX roughness (glTF roughness = sqrt(alpha))
d          nm     no           10 .. 1000      film thickness: ``iridescenceThicknessMaximum``
                                               (nm), OpenPBR ``thin_film_thickness`` (um)
eta_film   --     no           1 .. 2.5        film index: ``iridescenceIor``, ``thin_film_ior``
eta        --     no           1 .. 4          base index (real part): ``KHR_materials_ior``
kappa      --     no           0 .. 8          base extinction; > 0: conductor (metallic)
=========  =====  ===========  ==============  ===============================================

The full mapping, with what glTF / OpenPBR cannot hold, is :func:`thin_film_mapping`.
Accuracy: within 1e-4 of the exact integral of TF.2 where ``|q| < 0.43`` (every normal
incidence the bounds allow), 2.5e-4 for ``|q| < 0.6``, up to 5e-3 where the 12 orders cap the
series (``|q| > 0.6``: near grazing).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import NUMPY, Ops
from .base import Geometry, Model, Parameter
from .terms import ggx_distribution, smith_ggx_g2_over_cosines

__all__ = [
    "ORDERS",
    "ThinFilmGGX",
    "film_orders",
    "film_reflectance",
    "film_table",
    "film_transform",
    "interpolation_bound",
    "thin_film_mapping",
]

ORDERS = 12  #: most terms of the series TF.3 (Eq. TF.7 stops it earlier)
TAIL_TOL = 1e-4  #: Eq. TF.7: the series stops once the bound on its rest is below this
TABLE_STEP_NM = 4.0  #: step of the table TF.6 (nm; :func:`interpolation_bound`: 7.1e-5)
CARRIER_PER_NM = 0.5 * (1.0 / 380.0 + 1.0 / 780.0)  #: k0 of Eq. TF.5, mid-band wavenumber
WAVELENGTHS_NM = (380.0, 780.0)
_D_MAX, _ETA_FILM_MAX = 1000.0, 2.5
_L_MAX = ORDERS * 2.0 * _ETA_FILM_MAX * _D_MAX  # largest m * OPD the bounds allow (nm)


def channel_sensitivities() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(lambda (nm), S (n, 3))``: linear-sRGB responses per nm, white-normalised (Y = 1)."""
    import colour

    shape = colour.SpectralShape(*WAVELENGTHS_NM, 1.0)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    lam = np.asarray(cmfs.wavelengths, dtype=np.float64)
    s_xyz = np.asarray(cmfs.values, dtype=np.float64) * np.asarray(d65.values)[:, None]
    s_xyz /= np.trapezoid(s_xyz[:, 1], lam)
    to_rgb = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    return lam, s_xyz @ to_rgb.T


def _transform(L: NDArray[np.float64], weight: Any = None) -> NDArray[np.float64]:
    """``G_c(L)`` of Eq. TF.5, ``(L.size, 6)``: Re r, g, b, Im r, g, b (1 nm trapezoid rule
    over 380-780 nm); ``weight(lambda)`` (optional) multiplies ``S_c`` first."""
    lam, s = channel_sensitivities()
    if weight is not None:
        s = s * np.asarray(weight(lam), dtype=np.float64)[:, None]
    w = np.full(lam.size, lam[1] - lam[0])  # trapezoid weights
    w[[0, -1]] *= 0.5
    nu = 2.0 * np.pi * (1.0 / lam - CARRIER_PER_NM)  # rad / nm of path, |nu| <= 2 pi Delta
    g = np.empty((L.size, 6))
    for k in range(0, L.size, 2048):
        phase = L[k : k + 2048, None] * nu[None, :]
        g[k : k + 2048, :3] = (np.cos(phase) * w[None, :]) @ s
        g[k : k + 2048, 3:] = (np.sin(phase) * w[None, :]) @ s
    return g


@functools.cache
def film_table() -> NDArray[np.float64]:
    """Eq. TF.6 rows on ``L_i = i h`` (``h`` = :data:`TABLE_STEP_NM`, ``i h <= L_max``):
    columns ``G_c(L_i)`` (Re r, g, b, Im r, g, b), then ``G_c(L_(i+1)) - G_c(L_i)`` (same
    order), then ``B(L_i)`` of Eq. TF.7, then 3 zeros (16 numbers: one packet load per row)."""
    g = _transform(np.arange(0.0, _L_MAX + 2 * TABLE_STEP_NM, TABLE_STEP_NM))
    out = np.zeros((g.shape[0] - 1, 16))
    out[:, :6], out[:, 6:12] = g[:-1], np.diff(g, axis=0)
    mag = np.sqrt(g[:, :3] ** 2 + g[:, 3:] ** 2).max(axis=1)
    out[:, 12] = np.maximum.accumulate(mag[::-1])[::-1][:-1] + interpolation_bound()  # TF.7
    out.setflags(write=False)
    return out


def interpolation_bound() -> float:
    """Eq. TF.6's bound on ``|G_c - lerp|``: ``(2 pi Delta h)^2 / 8 max_c int |S_c| dlambda``.

    ``G_c`` is the Fourier transform of a response confined to ``|nu| <= 2 pi Delta``
    (``Delta = (1/380 - 1/780) / 2`` per nm), so ``|G_c''| <= (2 pi Delta)^2 int |S_c|``."""
    lam, s = channel_sensitivities()
    delta = 0.5 * (1.0 / WAVELENGTHS_NM[0] - 1.0 / WAVELENGTHS_NM[1])
    l1 = float(np.abs(s).sum(axis=0).max() * (lam[1] - lam[0]))
    return (2.0 * np.pi * delta * TABLE_STEP_NM) ** 2 / 8.0 * l1


def film_transform(ops: Ops, L: Any) -> list[Any]:
    """``G_c(L)`` (Eq. TF.6, linear in :func:`film_table`): Re r, g, b, Im r, g, b."""
    f, row = ops.lookup_rows(film_table(), TABLE_STEP_NM, L, 12)
    return [row[k] + f * row[k + 6] for k in range(6)]


def _cmul(a: tuple[Any, Any], b: tuple[Any, Any]) -> tuple[Any, Any]:
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def _cdiv(ops: Ops, a: tuple[Any, Any], b: tuple[Any, Any]) -> tuple[Any, Any]:
    inv = 1.0 / ops.maximum(b[0] * b[0] + b[1] * b[1], 1e-30)
    return (a[0] * b[0] + a[1] * b[1]) * inv, (a[1] * b[0] - a[0] * b[1]) * inv


def _csqrt(ops: Ops, re: Any, im: Any) -> tuple[Any, Any]:
    """Principal square root for ``im >= 0`` (first quadrant result)."""
    r = ops.sqrt(re * re + im * im)
    return ops.safe_sqrt(0.5 * (r + re)), ops.safe_sqrt(0.5 * (r - re))


def _interfaces(ops: Ops, cos1: Any, eta_f: Any, eta: Any, kappa: Any) -> tuple[Any, ...]:
    """``cos t2`` and the s, p coefficients: ``r12`` (real), ``r23`` (complex)."""
    sin2 = ops.maximum(1.0 - cos1 * cos1, 0.0)
    cos2 = ops.safe_sqrt(1.0 - sin2 / (eta_f * eta_f))
    r12_s = (cos1 - eta_f * cos2) / (cos1 + eta_f * cos2)
    r12_p = (eta_f * cos1 - cos2) / (eta_f * cos1 + cos2)
    n2 = (eta * eta - kappa * kappa, 2.0 * eta * kappa)  # (eta + i kappa)^2
    w = _csqrt(ops, n2[0] - sin2, n2[1])  # n3 cos t3
    a = eta_f * cos2
    r23_s = _cdiv(ops, (a - w[0], -w[1]), (a + w[0], w[1]))
    u = (n2[0] * cos2, n2[1] * cos2)  # n3^2 cos t2
    v = (eta_f * w[0], eta_f * w[1])  # eta_film n3 cos t3
    r23_p = _cdiv(ops, (u[0] - v[0], u[1] - v[1]), (u[0] + v[0], u[1] + v[1]))
    return cos2, (r12_s, r23_s), (r12_p, r23_p)


def film_reflectance(
    ops: Ops, cos1: Any, d: Any, eta_f: Any, eta: Any, kappa: Any
) -> tuple[Any, Any, Any]:
    """Eqs. TF.4-TF.7: unpolarised film reflectance in linear sRGB at ``cos t1 = v.h``.

    The orders ``m = 1, 2, ...`` of the series are summed per lane until the bound TF.7 on
    the rest is below :data:`TAIL_TOL`, at most :data:`ORDERS` of them."""
    state, k = airy_series(ops, cos1, d, eta_f, eta, kappa, film_term)
    return series_rgb(state, k)


def film_orders(ops: Ops, cos1: Any, d: Any, eta_f: Any, eta: Any, kappa: Any) -> Any:
    """The number of orders of Eq. TF.3 that :func:`film_reflectance` sums per lane (1 to
    :data:`ORDERS`): its work per lane, which :meth:`ThinFilmGGX.population_order_key` uses."""
    return airy_series(ops, cos1, d, eta_f, eta, kappa, film_term)[0][0] - 1.0


def film_term(ops: Ops, L: Any, extra: tuple[Any, ...]) -> tuple[list[Any], Any]:
    """Order ``m``'s demodulated transform at ``L = m OPD`` (Eq. TF.6: Re r, g, b, Im r, g, b)
    and ``B(L)`` of Eq. TF.7, the bound on every later order's."""
    f, row = ops.lookup_rows(film_table(), TABLE_STEP_NM, L, 13)
    return [row[k] + f * row[k + 6] for k in range(6)], row[12]


def series_rgb(state: tuple[Any, ...], k: Any) -> tuple[Any, Any, Any]:
    """Eq. TF.4 from :func:`airy_series`'s final state: ``N_c (1 - k) - sum_m ...``."""
    white = [float(v) for v in film_table()[0, :3]]  # N_c; Python floats: any array type
    return tuple(white[c] * (1.0 - k) - state[8 + c] for c in range(3))  # type: ignore[return-value]


def airy_series(
    ops: Ops,
    cos1: Any,
    d: Any,
    eta_f: Any,
    eta: Any,
    kappa: Any,
    term: Any,
    extra: tuple[Any, ...] = (),
) -> tuple[tuple[Any, ...], Any]:
    """The loop of Eq. TF.4 and TF.7: its final state (entry 0: the next order ``m``; 8-10:
    the three channel sums) and the unpolarised ``k = T / (1 - q^2)``.

    ``term(ops, m OPD, extra)`` gives order ``m``'s transform (six numbers, see
    :func:`film_term`) and the bound on every later order's; ``extra``: per-lane constants it
    reads (carried in the loop state)."""
    cos2, *pols = _interfaces(ops, cos1, eta_f, eta, kappa)
    opd = 2.0 * eta_f * d * cos2
    sin_c, cos_c = ops.sincos((2.0 * np.pi * CARRIER_PER_NM) * opd)  # carrier e^(2 pi i k0 OPD)
    (ks, zs, cs), (kp, zp, cp) = (_series_ratio(ops, p, cos_c, sin_c) for p in pols)
    zero = opd * 0.0
    n_extra = len(extra)

    def more(m: Any, *state: Any) -> Any:
        return (m <= float(ORDERS)) & (state[6] > TAIL_TOL)

    def order(m: Any, *state: Any) -> tuple[Any, ...]:
        """Adds order ``m``. State: ``k z^m`` (s: re, im; p: re, im), ``k |q|^m`` (s, p), the
        bound TF.7 on the orders after the last one added, the three channel sums, then the
        per-lane constants ``OPD``, ``z_s``, ``z_p``, ``|q|/(1-|q|)``, ``|q|`` (s, p), and
        ``extra``."""
        ws, wi, vs, vi, a_s, a_p, _, s0, s1, s2, L, *c = state
        g, bound = term(ops, L * m, tuple(c[len(c) - n_extra :]))
        w = (ws + vs, wi + vi)  # k_s z_s^m + k_p z_p^m: s and p share G_c(m OPD)
        sums = [s + (w[0] * g[k] - w[1] * g[k + 3]) for k, s in enumerate((s0, s1, s2))]
        tail = bound * (a_s * c[4] + a_p * c[5])
        z = (*_cmul((ws, wi), (c[0], c[1])), *_cmul((vs, vi), (c[2], c[3])))
        return (m + 1.0, *z, a_s * c[6], a_p * c[7], tail, *sums, L, *c)

    start = (ks * zs[0], ks * zs[1], kp * zp[0], kp * zp[1], ks * cs[1], kp * cp[1])
    const = (opd, *zs, *zp, cs[0], cp[0], cs[1], cp[1], *(zero + e for e in extra))
    state = (zero + 1.0, *start, zero + 1e30, zero, zero, zero, *const)
    return ops.while_loop(state, more, order, keep=(0, 8, 9, 10)), 0.5 * (ks + kp)


def _series_ratio(
    ops: Ops, pol: tuple[Any, Any], cos_c: Any, sin_c: Any
) -> tuple[Any, tuple[Any, Any], tuple[Any, Any]]:
    """``(T / (1 - q^2), z, (|q| / (1 - |q|), |q|))`` of Eq. TF.4 for one polarisation, with
    ``z = -r12 r23 e^(2 pi i k0 OPD)``: ``(-q)^m e^(i m phi) e^(2 pi i k0 m OPD) = z^m``."""
    r12, (re23, im23) = pol
    rho2 = re23 * re23 + im23 * im23
    aq = ops.abs(r12) * ops.sqrt(rho2)
    d_k, d_ratio = 1.0 - r12 * r12 * rho2, ops.maximum(1.0 - aq, 1e-6)
    inv = 1.0 / (d_k * d_ratio)  # one division for both quotients
    k = (1.0 - r12 * r12) * (1.0 - rho2) * d_ratio * inv
    return k, _cmul((-r12 * re23, -r12 * im23), (cos_c, sin_c)), (aq * d_k * inv, aq)


class ThinFilmGGX(Model):
    """GGX micro-facet BRDF whose Fresnel is a thin film's Airy reflectance (Eq. TF.1)."""

    name = "thin_film"
    title = "Thin-film interference on GGX (Belcour & Barla 2017)"
    equation = "Eq. TF.1: kd/pi + ks D_GGX G2 max(F_film(v.h), 0) / (4 (n.l)(n.v)); F_film Eq. TF.4"
    convention = (
        "linear sRGB (D65) channels; film in air on a base eta + i kappa; "
        "unpolarised, exact Fresnel (no Schlick)"
    )
    parameters = (
        Parameter("kd", "1", True, 0.0, 1.0, False, "diffuse albedo"),
        Parameter("ks", "1", True, 0.0, 2.0, False, "specular scale (1 = physical)"),
        Parameter("alpha", "1", False, 0.005, 1.0, True, "GGX roughness"),
        Parameter("d", "nm", False, 10.0, _D_MAX, False, "film thickness"),
        Parameter(
            "eta_film",
            "1",
            False,
            1.0,
            _ETA_FILM_MAX,
            False,
            "film refractive index",
            minimum=1.0,  # a dielectric film: n >= 1 (n = 0 makes the Airy series NaN)
        ),
        Parameter("eta", "1", False, 1.0, 4.0, False, "base refractive index (real part)"),
        Parameter("kappa", "1", False, 0.0, 8.0, False, "base extinction (0: dielectric)"),
    )

    linear = ("kd", "ks")

    def airy(self, ops: Ops, cos_d: Any, q: Mapping[str, Any]) -> tuple[tuple[Any, ...], Any]:
        """:func:`airy_series` of the film ``q`` at ``cos t1 = cos_d`` (its per-order term:
        :func:`film_term`; a subclass with another film changes only this)."""
        return airy_series(ops, cos_d, q["d"], q["eta_film"], q["eta"], q["kappa"], film_term)

    def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
        """Per channel ``D_GGX G2 F_c / (4 (n.l)(n.v))``; fr = kd/pi + ks_c * lobe_c."""
        d = ggx_distribution(ops, g.cos_h, g.sin2_h, q["alpha"])
        shape = d * smith_ggx_g2_over_cosines(ops, g.cos_i, g.cos_o, q["alpha"])
        film = series_rgb(*self.airy(ops, g.cos_d, q))
        return tuple(shape * ops.maximum(f, 0.0) for f in film)  # Eq. TF.1: out of gamut -> 0

    def sample_order_key(self, g: Geometry) -> NDArray[np.float64]:
        """``cos theta_d``: with the parameters fixed, it sets ``q`` and the OPD, and so the
        number of orders the loop of Eq. TF.7 runs."""
        return np.asarray(g.cos_d, dtype=np.float64).reshape(-1)

    def population_order_key(self, X: NDArray[np.float64], g: Geometry) -> NDArray[np.float64]:
        """Each individual's mean number of orders (:func:`film_orders`) on the samples ``g``."""
        q = self.population_params(X)
        cos_d = np.asarray(g.cos_d, dtype=np.float64).reshape(1, -1)
        m = self.airy(NUMPY, cos_d, q)[0][0] - 1.0
        return np.asarray(m, dtype=np.float64).mean(axis=1)

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["alpha"]), 0.01), 1.0))


def thin_film_mapping(params: Mapping[str, Any]) -> dict[str, Any]:
    """The glTF ``KHR_materials_iridescence`` and OpenPBR ``thin_film_*`` values of a fit.

    One-to-one: ``d`` -> ``iridescenceThicknessMaximum`` (nm, with no thickness texture glTF
    uses the maximum) and ``thin_film_thickness`` (OpenPBR: micrometres, ``d / 1000``);
    ``eta_film`` -> ``iridescenceIor`` / ``thin_film_ior``; weight/factor 1. The base:
    dielectric (``kappa = 0``) -> ``KHR_materials_ior.ior`` / ``specular_ior``; conductor ->
    metallic with base colour ``F0 = ((eta-1)^2 + kappa^2) / ((eta+1)^2 + kappa^2)`` (glTF and
    OpenPBR hold no complex index). Differences (see ``docs/equations.md``): glTF's reference
    implementation evaluates the film with Schlick-approximated interface Fresnel and a
    Gaussian fit of the XYZ sensitivities; gonio uses exact Fresnel and the tabulated integral.
    """
    d, eta_f = float(params["d"]), float(params["eta_film"])
    eta, kappa = float(params["eta"]), float(params["kappa"])
    metal = kappa > 0.0
    f0 = ((eta - 1.0) ** 2 + kappa**2) / ((eta + 1.0) ** 2 + kappa**2)
    notes = ["exact Fresnel here; glTF/OpenPBR renderers may use Schlick at the interfaces"]
    if metal:
        notes.append("conductor base exported as metallic with base colour F0 (no complex IOR)")
    return {
        "khr_materials_iridescence": {
            "iridescenceFactor": 1.0,
            "iridescenceIor": eta_f,
            "iridescenceThicknessMinimum": d,
            "iridescenceThicknessMaximum": d,
        },
        "openpbr": {
            "thin_film_weight": 1.0,
            "thin_film_thickness": d / 1000.0,
            "thin_film_ior": eta_f,
        },
        "base": {"metallic": 1.0 if metal else 0.0, "ior": eta, "kappa": kappa, "f0": f0},
        "notes": notes,
    }
