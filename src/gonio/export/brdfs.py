"""The target renderers' own BRDFs as gonio models: one definition each, against ``ops``.

The exporter fits these models to the data, so the fit, the reported error and the renderer
evaluate the same function. They are not in the model registry (``gonio fit -m`` does not list
them); :data:`TARGET_MODELS` names them (OpenPBR's in :mod:`gonio.export.openpbr_brdf`).

Terms (``wi`` = l toward the light, ``wo`` = v toward the viewer, h the half vector):

* **GGX D** ``a^2 / (pi ((n.h)^2 (a^2 - 1) + 1)^2)`` (:func:`gonio.models.terms.ggx_distribution`).
* **Separable Smith G** ``G1(l) G1(v)``, ``G1(w) = 2 (n.w) / ((n.w) + sqrt(a^2 + (1 - a^2)
  (n.w)^2))``: the glTF 2.0 specification, appendix B "Specular BRDF", and Mitsuba 3's
  ``MicrofacetDistribution::G`` (``2 / (1 + sqrt(1 + a^2 tan^2))``, the same function).
* **Schlick Fresnel** ``F = f0 + (f90 - f0) (1 - |v.h|)^5`` (glTF appendix B "Fresnel").
* **Conductor Fresnel** of a complex index ``eta + i k`` (unpolarised; the formula of
  Mitsuba 3's ``fresnel_conductor``); with ``k = 0`` it is the dielectric Fresnel Eq. 6.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from ..backend import Ops
from ..errors import GonioError
from ..material import Material
from ..models.base import Geometry, Model, Parameter
from ..models.terms import ggx_distribution
from .openpbr_brdf import OpenPBRSurface

__all__ = [
    "TARGET_MODELS",
    "GltfPBR",
    "MitsubaBlend",
    "UsdPreviewSpecular",
    "UsdPreviewSurface",
    "file_material",
    "fresnel_conductor",
    "schlick_weight",
    "smith_g1_separable",
]

_TINY = 1e-12


def smith_g1_separable(ops: Ops, cos_w: Any, alpha: Any) -> Any:
    """``G1(w) = 2 (n.w) / ((n.w) + sqrt(a^2 + (1 - a^2)(n.w)^2))`` (glTF appendix B)."""
    c = ops.maximum(cos_w, 0.0)
    a2 = alpha * alpha
    return 2.0 * c / ops.maximum(c + ops.sqrt(a2 + (1.0 - a2) * c * c), _TINY)


def microfacet_separable(ops: Ops, g: Geometry, alpha: Any) -> Any:
    """``D G1(l) G1(v) / (4 (n.l)(n.v))``: glTF's ``specular_brdf`` = Mitsuba's GGX lobe."""
    d = ggx_distribution(ops, g.cos_h, g.sin2_h, alpha)
    # chi+(h.l) chi+(h.v): h.l = h.v = cos_d >= 0 above the horizon; n.h > 0 there too
    gg = smith_g1_separable(ops, g.cos_i, alpha) * smith_g1_separable(ops, g.cos_o, alpha)
    return d * gg / (4.0 * ops.maximum(g.cos_i * g.cos_o, _TINY))


def schlick_weight(ops: Ops, cos_d: Any) -> Any:
    """``(1 - |v.h|)^5``."""
    w = 1.0 - ops.clip(cos_d, 0.0, 1.0)
    w2 = w * w
    return w2 * w2 * w


def fresnel_conductor(ops: Ops, c: Any, eta: Any, k: Any) -> Any:
    """Unpolarised Fresnel reflectance of a conductor ``eta + i k`` at ``c = cos(theta)``."""
    c2 = c * c
    s2 = ops.maximum(1.0 - c2, 0.0)
    s4 = s2 * s2
    t1 = eta * eta - k * k - s2
    a2pb2 = ops.safe_sqrt(t1 * t1 + 4.0 * k * k * eta * eta)
    a = ops.safe_sqrt(0.5 * (a2pb2 + t1))
    term1 = a2pb2 + c2
    term2 = 2.0 * c * a
    term3 = a2pb2 * c2 + s4
    term4 = term2 * s2
    r_s = (term1 - term2) / ops.maximum(term1 + term2, _TINY)
    r_p = r_s * (term3 - term4) / ops.maximum(term3 + term4, _TINY)
    return 0.5 * (r_s + r_p)


class MitsubaBlend(Model):
    """Mitsuba 3 built-ins: ``blendbsdf`` of ``diffuse`` and a GGX ``roughconductor``.

    ``fr = kd / pi + ks D G1 G1 F_cond(v.h; eta, k) / (4 (n.l)(n.v))``. Written as
    ``blendbsdf(weight w, diffuse(reflectance = kd / (1 - w)),
    roughconductor(alpha, eta, k, specular_reflectance = ks / w))`` it is what Mitsuba's
    ``eval`` returns (divided by ``n.l``); ``k = 0`` gives a dielectric-like Fresnel.
    """

    name = "mitsuba_blend"
    title = "Mitsuba 3 blendbsdf(diffuse, roughconductor GGX)"
    equation = "kd/pi + ks D G1 G1 F_cond(eta, k) / (4 (n.l)(n.v))"
    convention = "Mitsuba 3 built-in plugins, separable Smith G, GGX alpha"
    parameters = (
        Parameter("kd", "1", True, 0.0, 1.0, False, "diffuse reflectance (after the blend)"),
        Parameter("ks", "1", True, 0.0, 2.0, False, "specular reflectance (after the blend)"),
        Parameter("alpha", "1", False, 0.005, 1.0, True, "GGX roughness"),
        Parameter("eta", "1", False, 1.01, 20.0, True, "real part of the conductor's index"),
        Parameter("k", "1", False, 0.0, 10.0, False, "imaginary part of the index"),
    )
    linear = ("kd", "ks")

    def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
        f = fresnel_conductor(ops, g.cos_d, q["eta"], q["k"])
        return f * microfacet_separable(ops, g, q["alpha"])

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["alpha"]), 0.01), 1.0))


def _max3(ops: Ops, a: Any, b: Any, c: Any) -> Any:
    return ops.maximum(ops.maximum(a, b), c)


class GltfPBR(Model):
    """glTF 2.0 metallic-roughness (appendix B) with ``KHR_materials_ior`` and ``_specular``.

    With ``a = roughness^2``, ``S = D G1 G1 / (4 (n.l)(n.v))`` and ``w = (1 - |v.h|)^5``::

        f0_d  = min(((ior - 1)/(ior + 1))^2 specular_color, 1) specular     f90_d = specular
        F_d   = f0_d + (f90_d - f0_d) w                 (per channel, KHR_materials_specular)
        diel  = F_d S + (1 - max(F_d)) base_color / pi
        metal = (base_color + (1 - base_color) w) S      (conductor_fresnel)
        fr    = (1 - metallic) diel + metallic metal

    ``ior = 1.5, specular = 1, specular_color = 1`` is the glTF core (``f0 = 0.04``).
    """

    name = "gltf_pbr"
    title = "glTF 2.0 metallic-roughness + KHR_materials_ior + KHR_materials_specular"
    equation = "mix(F_d S + (1 - max F_d) c/pi, (c + (1 - c) w) S, metallic)"
    convention = "glTF 2.0 appendix B; alpha = roughness^2; Schlick Fresnel"
    parameters = (
        Parameter("base_color", "1", True, 0.0, 1.0, False, "baseColorFactor (linear RGB)"),
        Parameter("metallic", "1", False, 0.0, 1.0, False, "metallicFactor"),
        Parameter("roughness", "1", False, 0.03, 1.0, False, "roughnessFactor (alpha = r^2)"),
        Parameter("ior", "1", False, 1.0, 3.0, False, "KHR_materials_ior ior"),
        Parameter("specular", "1", False, 0.0, 1.0, False, "KHR_materials_specular factor"),
        Parameter("specular_color", "1", True, 0.0, 5.0, False, "specularColorFactor"),
    )
    CORE: ClassVar[dict[str, Any]] = {
        "ior": 1.5,
        "specular": 1.0,
        "specular_color": [1.0, 1.0, 1.0],
    }

    @staticmethod
    def dielectric_f0(ops: Ops, q: Mapping[str, Any]) -> list[Any]:
        """``f0_d`` per channel: ``min(((ior - 1)/(ior + 1))^2 specular_color, 1) specular``."""
        r0 = (q["ior"] - 1.0) / (q["ior"] + 1.0)
        return [
            ops.minimum(r0 * r0 * q["specular_color"][c], 1.0) * q["specular"] for c in range(3)
        ]

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        s = microfacet_separable(ops, g, q["roughness"] * q["roughness"])
        w = schlick_weight(ops, g.cos_d)
        fd = [f + (q["specular"] - f) * w for f in self.dielectric_f0(ops, q)]
        diffuse_weight = 1.0 - _max3(ops, *fd)
        m = q["metallic"]
        out = []
        for c in range(3):
            base = q["base_color"][c]
            diel = fd[c] * s + diffuse_weight * base / ops.pi
            metal = (base + (1.0 - base) * w) * s
            out.append((1.0 - m) * diel + m * metal)
        return tuple(out)  # type: ignore[return-value]

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["roughness"]) ** 2, 0.01), 1.0))


_USD_EPS = 0.001  # EPSILON of previewSurface.glslfx


def _usd_lobe(ops: Ops, g: Geometry, roughness: Any) -> Any:
    """``G D / (4 (n.l)(n.v) + eps)`` of UsdPreviewSurface's reference shader."""
    r = ops.maximum(roughness, 0.001)
    alpha = r * r
    a2 = alpha * alpha
    den = g.cos_h * g.cos_h * a2 + g.sin2_h  # (n.h)^2 (a^2 - 1) + 1
    d = (a2 + _USD_EPS) / (ops.pi * den * den)
    k = 0.5 * alpha
    gg = g.cos_o / (g.cos_o * (1.0 - k) + k) * (g.cos_i / (g.cos_i * (1.0 - k) + k))
    return gg * d / (4.0 * g.cos_i * g.cos_o + _USD_EPS)


class UsdPreviewSurface(Model):
    """UsdPreviewSurface (metallic workflow) as Pixar's reference ``previewSurface.glslfx``.

    With ``w = (1 - v.h)^5``, ``R = (1 - ior)/(1 + ior)``, ``c = diffuseColor``, ``m = metallic``::

        spec = 1 - m + m c            F0 = (1 - m) R^2 spec + m spec        F90 = spec
        F    = F0 + (F90 - F0) w      kd = (1 - m) c
        fr   = kd (1 - F) / pi + F L(roughness) + cc (R^2 + (1 - R^2) w) L(cc_rough)
        L(r) = G D / (4 (n.l)(n.v) + 0.001),   a = r^2,   D = (a^2 + 0.001) / (pi ((n.h)^2
               (a^2 - 1) + 1)^2),   G = Schlick-GGX with k = a / 2 on each direction

    (``evaluateLight`` of the shader shipped in usd-core's ``usdShaders``; clearcoatColor 1.)
    :class:`UsdPreviewSpecular` is the specular workflow: only :meth:`fresnel_terms` differs.
    """

    name = "usd_preview"
    title = "UsdPreviewSurface (metallic workflow, Pixar reference shader)"
    equation = "(1-m)(1-F) c/pi + F L(r) + cc F_cc L(r_cc)"
    convention = "previewSurface.glslfx evaluateLight; roughness squared; Schlick-GGX G"
    parameters = (
        Parameter("diffuse_color", "1", True, 0.0, 1.0, False, "diffuseColor (linear RGB)"),
        Parameter("metallic", "1", False, 0.0, 1.0, False, "metallic"),
        Parameter("roughness", "1", False, 0.03, 1.0, False, "roughness (alpha = r^2)"),
        Parameter("ior", "1", False, 1.0, 3.0, False, "ior"),
        Parameter("clearcoat", "1", False, 0.0, 1.0, False, "clearcoat"),
        Parameter("clearcoat_roughness", "1", False, 0.03, 1.0, False, "clearcoatRoughness"),
    )
    use_specular_workflow: ClassVar[int] = 0  #: the shader's ``useSpecularWorkflow``

    def fresnel_terms(self, q: Mapping[str, Any], c: int, r2: Any) -> tuple[Any, Any, Any]:
        """``(F0, F90, kd)`` of channel ``c``: the metallic workflow's ``mix``es."""
        m = q["metallic"]
        base = q["diffuse_color"][c]
        spec = 1.0 - m + m * base
        return (1.0 - m) * r2 * spec + m * spec, spec, (1.0 - m) * base

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        w = schlick_weight(ops, g.cos_d)
        r = (1.0 - q["ior"]) / (1.0 + q["ior"])
        r2 = r * r
        lobe = _usd_lobe(ops, g, q["roughness"])
        coat = q["clearcoat"] * (r2 + (1.0 - r2) * w) * _usd_lobe(ops, g, q["clearcoat_roughness"])
        out = []
        for c in range(3):
            f0, f90, kd = self.fresnel_terms(q, c, r2)
            f = f0 + (f90 - f0) * w
            out.append(kd * (1.0 - f) / ops.pi + f * lobe + coat)
        return tuple(out)  # type: ignore[return-value]

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["roughness"]) ** 2, 0.01), 1.0))


class UsdPreviewSpecular(UsdPreviewSurface):
    """UsdPreviewSurface in the specular workflow (``useSpecularWorkflow = 1``), same shader::

        F0 = specularColor     F90 = 1     kd = c     (no metallic; ior only in the clear coat)

    and otherwise :class:`UsdPreviewSurface`'s ``fr``: a coloured specular over an undarkened
    diffuse, which the metallic workflow cannot hold.
    """

    name = "usd_preview_specular"
    title = "UsdPreviewSurface (specular workflow, Pixar reference shader)"
    equation = "(1-F) c/pi + F L(r) + cc F_cc L(r_cc), F = s + (1-s) w"
    parameters = (
        UsdPreviewSurface.parameters[0],
        Parameter("specular_color", "1", True, 0.0, 1.0, False, "specularColor (F0, linear RGB)"),
        *UsdPreviewSurface.parameters[2:],
    )
    use_specular_workflow = 1

    def fresnel_terms(self, q: Mapping[str, Any], c: int, r2: Any) -> tuple[Any, Any, Any]:
        """``(F0, F90, kd) = (specularColor, 1, diffuseColor)`` of channel ``c``."""
        return q["specular_color"][c], 1.0, q["diffuse_color"][c]


def file_material(path: str | Path, model: Model, params: Mapping[str, Any], name: str) -> Material:
    """The material a target's file holds; a value its model refuses (NaN, a negative colour)
    is one :class:`GonioError` that names the file (the readers of every target use this)."""
    try:
        return Material(model, dict(params), name=name)
    except GonioError as exc:
        raise GonioError(f"{path}: {exc}") from None


TARGET_MODELS: dict[str, Model] = {
    m.name: m
    for m in (
        MitsubaBlend(),
        GltfPBR(),
        UsdPreviewSurface(),
        UsdPreviewSpecular(),
        OpenPBRSurface(),
    )
}
