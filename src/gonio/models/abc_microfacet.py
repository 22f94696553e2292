"""The ABC micro-facet model of Löw et al. (2012), the seed paper's Eq. 11 (with Eqs. 4-6).

==========  =====  ===========  ========================  =========================================
parameter   unit   per channel  default bounds            meaning
==========  =====  ===========  ========================  =========================================
kd          --     yes          0 .. 0.4109               diffuse albedo (fr_d = kd / pi)
A           --     yes          0.0781 .. 5709.6 (log)    specular scale of S (Eq. 4)
B           --     no           11.20 .. 8.093e6 (log)    width of the specular peak
C           --     no           0.02351 .. 2.668          wide-angle fall-off
eta         --     no           1.0394 .. 100 (log)       refractive index, Fresnel term (Eq. 6)
==========  =====  ===========  ========================  =========================================

Default bounds are the ranges of the published fits of the 100 MERL materials (Löw et al.
2012 supplemental, shipped as ``gonio/data/fits/merl_abc_lowetal2012.csv``), as the paper does.

Convention ("lowetal2012")::

    fr = kd / pi + A F(v.h, eta) G / (pi (1 + B (1 - n.h))^C (n.l)(n.v))

This is the convention of the published parameters: it has a ``1/pi`` that the seed's Eq. 3 and
Eq. 11 do not show. ``A`` is a free scale, so the two fit equally well; ``A_seed = A / pi``.
Bounds, cross-checks and exported parameters all use this convention. The model is not
normalised: its directional albedo can exceed 1 for large ``A``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from .base import Geometry, Model, Parameter
from .terms import abc_distribution, fresnel_dielectric


class ABCMicrofacet(Model):
    """Löw et al. ABC micro-facet BRDF (Eq. 11; S Eq. 4, G Eq. 5, F Eq. 6)."""

    name = "abc"
    title = "ABC micro-facet (Löw et al. 2012)"
    equation = "Eq. 11 with S (Eq. 4), G (Eq. 5), F (Eq. 6)"
    convention = "lowetal2012: fr = kd/pi + A F G / (pi (1 + B (1 - n.h))^C (n.l)(n.v))"
    parameters = (
        Parameter("kd", "1", True, 0.0, 0.410883, False, "diffuse albedo"),
        Parameter("A", "1", True, 0.078094, 5709.65, True, "specular scale of S"),
        Parameter("B", "1", False, 11.1966, 8.09258e6, True, "specular peak width"),
        Parameter("C", "1", False, 0.023514, 2.66809, False, "wide-angle fall-off"),
        Parameter("eta", "1", False, 1.03943, 99.9996, True, "refractive index (Fresnel)"),
    )

    linear = ("kd", "A")

    def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
        """``S(A=1) F G / (pi (n.l)(n.v))`` of Eq. 11; fr = kd/pi + A * lobe."""
        shape = abc_distribution(ops, g.one_minus_cos_h, 1.0, q["B"], q["C"])
        fresnel = fresnel_dielectric(ops, g.cos_d, q["eta"])
        return shape * fresnel * g.attenuation * (1.0 / ops.pi)

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        # S falls to half its peak where B (1 - cos th) = 2^(1/C) - 1; GGX's D halves at
        # tan^2 th = a^2 (sqrt 2 - 1).
        B, C = float(params["B"]), max(float(params["C"]), 1e-3)
        one_minus_cos = min((2.0 ** (1.0 / C) - 1.0) / B, 1.0)
        th = math.acos(1.0 - one_minus_cos)
        return float(min(max(math.tan(min(th, 1.4)) / math.sqrt(math.sqrt(2) - 1), 0.01), 1.0))
