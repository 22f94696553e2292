"""Terms shared by the micro-facet models, each written once against :class:`~gonio.backend.Ops`.

Derivations (checked numerically in ``tests/models/test_terms.py``):

* **Fresnel, Eq. 6** (unpolarised dielectric, Cook & Torrance 1982). With ``c = v.h`` and
  ``g = sqrt(eta^2 + c^2 - 1)`` (the seed's PDF text drops the square root: ``g^2`` is what
  Snell's law gives, ``g = eta cos(theta_t)``)::

      F = (g - c)^2 / (2 (g + c)^2) * (1 + (c (g + c) - 1)^2 / (c (g - c) + 1)^2)

  Limits: ``F(c = 1) = ((eta - 1) / (eta + 1))^2``, ``F(c -> 0) = 1``; it equals the mean of
  the s- and p-polarised Fresnel reflectances (second implementation in the tests).
* **Geometric attenuation, Eq. 5** (V-groove, Torrance-Sparrow / Cook-Torrance)::

      G = min(1, 2 (n.h)(n.v) / (v.h), 2 (n.h)(n.l) / (v.h))

  symmetric in l and v (reciprocity), ``G = 1`` at normal incidence and viewing.
* **ABC distribution, Eq. 4** (Löw et al. 2012) evaluated at ``f^2 = 1 - n.h`` as in Eq. 11::

      S = A / (1 + B (1 - n.h))^C

  not normalised: ``A`` is a free scale, ``B`` sets the width, ``C`` the wide-angle fall-off.
* **Beckmann** ``D = exp(-tan^2 th / m^2) / (pi m^2 cos^4 th)`` and **GGX**
  ``D = a^2 / (pi (cos^2 th (a^2 - 1) + 1)^2)``: both satisfy ``int D cos th dw = 1``.
* **Smith G for GGX** (height-correlated, Heitz 2014):
  ``G2 = 1 / (1 + L(l) + L(v))``, ``L(w) = (sqrt(1 + a^2 tan^2 th_w) - 1) / 2``.
"""

from __future__ import annotations

from typing import Any

from ..backend import Ops

__all__ = [
    "abc_distribution",
    "attenuation_over_cosines",
    "beckmann_distribution",
    "fresnel_dielectric",
    "geometric_attenuation",
    "ggx_distribution",
    "smith_ggx_g2",
    "smith_ggx_g2_over_cosines",
]

_TINY = 1e-12


def fresnel_dielectric(ops: Ops, c: Any, eta: Any) -> Any:
    """Eq. 6: unpolarised Fresnel reflectance at ``c = v.h`` for relative index ``eta``."""
    g = ops.safe_sqrt(eta * eta + c * c - 1.0)
    gpc = g + c
    gmc = g - c
    num = c * gpc - 1.0
    den = c * gmc + 1.0
    # (g-c)^2 / (2 (g+c)^2) * (1 + num^2 / den^2), with a single division
    return (gmc * gmc) * (den * den + num * num) / ops.maximum(2.0 * gpc * gpc * den * den, _TINY)


def _v_groove_numerator(ops: Ops, cos_h: Any, cos_o: Any, cos_i: Any, cos_d: Any) -> Any:
    """``(v.h) G`` of Eq. 5: ``min(v.h, 2 (n.h) min(n.v, n.l))``."""
    return ops.minimum(cos_d, 2.0 * cos_h * ops.minimum(cos_o, cos_i))


def geometric_attenuation(ops: Ops, cos_h: Any, cos_o: Any, cos_i: Any, cos_d: Any) -> Any:
    """Eq. 5: ``min(1, 2 (n.h)(n.v)/(v.h), 2 (n.h)(n.l)/(v.h))``."""
    return _v_groove_numerator(ops, cos_h, cos_o, cos_i, cos_d) / ops.maximum(cos_d, _TINY)


def attenuation_over_cosines(ops: Ops, cos_h: Any, cos_o: Any, cos_i: Any, cos_d: Any) -> Any:
    """``G / ((n.l)(n.v))`` of Eq. 5, with a single division (the micro-facet denominator)."""
    num = _v_groove_numerator(ops, cos_h, cos_o, cos_i, cos_d)
    return num / ops.maximum(cos_d * cos_i * cos_o, _TINY)


def abc_distribution(ops: Ops, one_minus_cos_h: Any, A: Any, B: Any, C: Any) -> Any:
    """Eq. 4 at ``f^2 = 1 - n.h``: ``A / (1 + B (1 - n.h))^C`` (not normalised; float32 lanes
    compute the power by Eqs. FM.1-FM.2)."""
    return A * ops.power_one_plus(B * ops.maximum(one_minus_cos_h, 0.0), -C)


def beckmann_distribution(ops: Ops, cos_h: Any, sin2_h: Any, m: Any) -> Any:
    """Normalised Beckmann distribution of micro-facet normals (1/sr), rms slope ``m``."""
    c2 = ops.maximum(cos_h * cos_h, _TINY)
    tan2 = sin2_h / c2
    m2 = m * m
    return ops.exp(-tan2 / m2) / (ops.pi * m2 * c2 * c2)


def ggx_distribution(ops: Ops, cos_h: Any, sin2_h: Any, alpha: Any) -> Any:
    """Normalised GGX / Trowbridge-Reitz distribution (1/sr), roughness ``alpha``."""
    a2 = alpha * alpha
    t = cos_h * cos_h * a2 + sin2_h  # = cos^2 (a^2 - 1) + 1, without cancellation
    return a2 / (ops.pi * ops.maximum(t * t, _TINY))


def _smith_ggx_denominator(ops: Ops, cos_i: Any, cos_o: Any, alpha: Any) -> Any:
    """``(n.v) S_l + (n.l) S_v`` with ``S_w = sqrt((n.w)^2 + a^2 (1 - (n.w)^2))``.

    GGX's Smith ``Lambda(w) = (sqrt(1 + a^2 tan^2) - 1) / 2`` has ``sqrt(1 + a^2 tan^2) =
    S_w / (n.w)``, so ``1 + Lambda(l) + Lambda(v) = ((n.v) S_l + (n.l) S_v) / (2 (n.l)(n.v))``
    (the height-correlated G2 of Heitz 2014, rearranged as in Lagarde & de Rousiers 2014): no
    tangent, one division left for the whole masking term."""
    a2 = alpha * alpha
    ci2, co2 = cos_i * cos_i, cos_o * cos_o
    s_i = ops.sqrt(ops.maximum(ci2 + a2 * (1.0 - ci2), 0.0))
    s_o = ops.sqrt(ops.maximum(co2 + a2 * (1.0 - co2), 0.0))
    return ops.maximum(cos_o * s_i + cos_i * s_o, _TINY)


def smith_ggx_g2(ops: Ops, cos_i: Any, cos_o: Any, alpha: Any) -> Any:
    """Height-correlated Smith masking-shadowing for GGX, ``1 / (1 + Lambda(l) + Lambda(v))``."""
    return 2.0 * cos_i * cos_o / _smith_ggx_denominator(ops, cos_i, cos_o, alpha)


def smith_ggx_g2_over_cosines(ops: Ops, cos_i: Any, cos_o: Any, alpha: Any) -> Any:
    """``G2 / (4 (n.l)(n.v))`` of the micro-facet BRDF with GGX's height-correlated Smith term,
    with one division (Eq. GX.1): ``1 / (2 ((n.v) S_l + (n.l) S_v))``."""
    return 0.5 / _smith_ggx_denominator(ops, cos_i, cos_o, alpha)
