"""A modern baseline: GGX micro-facet model with height-correlated Smith shadowing.

=========  =====  ===========  ===================  =============================
parameter  unit   per channel  default bounds       meaning
=========  =====  ===========  ===================  =============================
kd         --     yes          0 .. 1               diffuse albedo
ks         --     yes          0 .. 2               specular scale
alpha      --     no           0.005 .. 1 (log)     GGX roughness
eta        --     no           1.01 .. 100 (log)    refractive index (Eq. 6)
=========  =====  ===========  ===================  =============================

``fr = kd / pi + ks D_GGX F(v.h; eta) G2 / (4 (n.l)(n.v))`` (Walter et al. 2007, Heitz 2014).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from .base import Geometry, Model, Parameter
from .terms import fresnel_dielectric, ggx_distribution, smith_ggx_g2_over_cosines


class GGX(Model):
    """GGX micro-facet BRDF with Fresnel Eq. 6."""

    name = "ggx"
    title = "GGX micro-facet (Walter et al. 2007)"
    equation = "kd/pi + ks D_GGX F G2 / (4 (n.l)(n.v)); F Eq. 6"
    convention = "normalised GGX D, height-correlated Smith G2"
    parameters = (
        Parameter("kd", "1", True, 0.0, 1.0, False, "diffuse albedo"),
        Parameter("ks", "1", True, 0.0, 2.0, False, "specular scale"),
        Parameter("alpha", "1", False, 0.005, 1.0, True, "GGX roughness"),
        Parameter("eta", "1", False, 1.01, 100.0, True, "refractive index (Fresnel)"),
    )

    linear = ("kd", "ks")

    def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
        """``D_GGX F G2 / (4 (n.l)(n.v))``; fr = kd/pi + ks * lobe."""
        d = ggx_distribution(ops, g.cos_h, g.sin2_h, q["alpha"])
        f = fresnel_dielectric(ops, g.cos_d, q["eta"])
        return d * f * smith_ggx_g2_over_cosines(ops, g.cos_i, g.cos_o, q["alpha"])

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["alpha"]), 0.01), 1.0))
