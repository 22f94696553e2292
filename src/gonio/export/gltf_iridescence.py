"""glTF 2.0 with ``KHR_materials_iridescence``: the BRDF a glTF viewer draws for a thin film.

The extension replaces the Fresnel factor of glTF's specular lobe by a thin film's
(Belcour & Barla 2017, approximated as the extension specifies; its "Implementation Notes").
With ``c1 = |v.h|``, the film's index ``n2`` (``iridescenceIor``) in air (``n1 = 1``), its
thickness ``d`` (nm) and the base's ``f0`` (dielectric: ``min(((ior-1)/(ior+1))^2
specular_color, 1) specular``; metal: ``base_color``)::

    c2   = sqrt(1 - (n1/n2)^2 (1 - c1^2))                  Snell (F = 1 on total reflection)
    R12  = Schlick(((n2-n1)/(n2+n1))^2, c1),  T = 1 - R12   air-film interface
    n3   = (1 + sqrt f0) / (1 - sqrt f0)                    the base index of its f0, per channel
    R23  = Schlick(((n3-n2)/(n3+n2))^2, c2)                 film-base interface
    phi  = (pi - phi12) + phi23,  phi12 = pi [n2 < n1],  phi23 = pi [n3 < n2]
    R    = clip(R12 R23, 1e-5, 0.9999),  Rs = T^2 R23 / (1 - R)
    F    = max(R12 + Rs + sum_(m=1,2) (Rs - T) R^(m/2) 2 S(m OPD, m phi), 0),  OPD = 2 n2 d c2

``S`` is the extension's fit of the CIE XYZ sensitivities by Gaussians, turned to linear sRGB
(its ``evalSensitivity``: the phase ``2 pi OPD 1e-9`` and the constants are the extension's).
Only two orders and Schlick's Fresnel: gonio's own ``thin_film`` model (Eq. TF.4) sums the
exact Airy series with exact Fresnel, so the two differ, most near grazing and on metals (the
extension infers a metal's index from its colour, with no extinction).

The lobe (glTF appendix B, :class:`~gonio.export.brdfs.GltfPBR`, ``S_l = D G1 G1 / (4 n.l
n.v)``) with the film at full strength (``iridescenceFactor`` 1)::

    dielectric = (1 - max_c F_c) base_color / pi + F S_l        (rgb_mix of the extension)
    metal      = F S_l                                          (F with f0 = base_color)
    fr         = (1 - metallic) dielectric + metallic metal

With Schlick's ``F`` in place of the film's this is :class:`GltfPBR` (which shares its
``f0``). Checked (``tests/export/test_gltf_iridescence.py``): ``S`` against the cosine transform
of colour-science's CIE 1931 observer; ``F`` against the same series evaluated per wavelength
and integrated against that observer; at normal incidence, where Schlick is exact, ``F``
within 0.015 of gonio's exact Airy film (Eq. TF.4) on glass; the Dr.Jit path against numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from ..models.base import Geometry, Parameter
from .brdfs import GltfPBR, _max3, microfacet_separable, schlick_weight

__all__ = ["GltfIridescence", "iridescent_fresnel", "sensitivity_xyz"]

#: the extension's Gaussian fit of the CIE XYZ sensitivities: (val, pos, var) per component,
#: plus a second lobe on X; and its XYZ -> linear Rec.709 matrix (rows: R, G, B)
_VAL = (5.4856e-13, 4.4201e-13, 5.2481e-13)
_POS = (1.6810e06, 1.7953e06, 2.2084e06)
_VAR = (4.3278e09, 9.3046e09, 6.6121e09)
_X2 = (9.7470e-14, 2.2399e06, 4.5282e09)
_NORM = 1.0685e-7
_XYZ_TO_RGB = (
    (3.2404542, -1.5371385, -0.4985314),
    (-0.9692660, 1.8760108, 0.0415560),
    (0.0556434, -0.2040259, 1.0572252),
)


def _schlick(ops: Ops, f0: Any, c: Any) -> Any:
    return f0 + (1.0 - f0) * schlick_weight(ops, c)


def sensitivity_xyz(ops: Ops, opd: Any, shift: list[Any]) -> list[Any]:
    """The extension's ``evalSensitivity`` before its matrix (MaterialX's
    ``mx_eval_sensitivity``): CIE XYZ of the film's m-th Fourier term at path ``opd`` (nm),
    component ``k`` shifted by ``shift[k]``, normalised so that a flat spectrum gives 1."""
    phase = (2.0 * math.pi * 1e-9) * opd
    p2 = phase * phase
    xyz = []
    for k in range(3):
        amp = _VAL[k] * math.sqrt(2.0 * math.pi * _VAR[k])
        xyz.append(amp * ops.sincos(_POS[k] * phase + shift[k])[1] * ops.exp(-_VAR[k] * p2))
    amp2 = _X2[0] * math.sqrt(2.0 * math.pi * _X2[2])
    xyz[0] = xyz[0] + amp2 * ops.sincos(_X2[1] * phase + shift[0])[1] * ops.exp(-_X2[2] * p2)
    return [v / _NORM for v in xyz]


def _sensitivity(ops: Ops, opd: Any, shift: list[Any]) -> list[Any]:
    """The extension's ``evalSensitivity``: :func:`sensitivity_xyz` in linear sRGB."""
    xyz = sensitivity_xyz(ops, opd, shift)
    return [sum(row[k] * xyz[k] for k in range(3)) for row in _XYZ_TO_RGB]


def iridescent_fresnel(
    ops: Ops, cos1: Any, film_ior: Any, thickness_nm: Any, f0: list[Any]
) -> list[Any]:
    """The extension's film Fresnel ``F`` per channel (module docstring) at ``cos1 = |v.h|``
    over a base of normal-incidence reflectance ``f0`` (three channels)."""
    sin2 = (1.0 / (film_ior * film_ior)) * ops.maximum(1.0 - cos1 * cos1, 0.0)
    tir = sin2 > 1.0
    cos2 = ops.safe_sqrt(1.0 - sin2)
    r0 = (film_ior - 1.0) / (film_ior + 1.0)
    r12 = _schlick(ops, r0 * r0, cos1)
    t121 = 1.0 - r12
    phi21 = ops.where(film_ior < 1.0, 0.0, math.pi)  # pi - phi12
    opd = 2.0 * film_ior * thickness_nm * cos2
    r23, phi = [], []
    for c in range(3):
        s = ops.sqrt(ops.clip(f0[c] + 0.0001, 0.0, 0.9999))  # the extension's guard against 1
        n3 = (1.0 + s) / (1.0 - s)
        r1 = (n3 - film_ior) / (n3 + film_ior)
        r23.append(_schlick(ops, r1 * r1, cos2))
        phi.append(phi21 + ops.where(n3 < film_ior, math.pi, 0.0))
    out = []
    terms = {m: _sensitivity(ops, m * opd, [m * p for p in phi]) for m in (1, 2)}
    for c in range(3):
        r123 = ops.clip(r12 * r23[c], 1e-5, 0.9999)
        root = ops.sqrt(r123)
        rs = t121 * t121 * r23[c] / (1.0 - r123)
        cm, total = rs - t121, r12 + rs
        for m in (1, 2):
            cm = cm * root
            total = total + cm * 2.0 * terms[m][c]
        out.append(ops.where(tir, 1.0, ops.maximum(total, 0.0)))
    return out


class GltfIridescence(GltfPBR):
    """glTF metallic-roughness + ``KHR_materials_ior`` / ``_specular`` / ``_iridescence``."""

    name = "gltf_pbr_iridescence"
    title = "glTF 2.0 metallic-roughness + KHR_materials_iridescence"
    equation = "GltfPBR with its Fresnel replaced by the extension's thin-film F"
    convention = "KHR_materials_iridescence (factor 1, no textures); Schlick interfaces"
    parameters = (
        *GltfPBR.parameters,
        Parameter("iridescence_ior", "1", False, 1.0, 2.5, False, "iridescenceIor"),
        Parameter("iridescence_thickness", "nm", False, 10.0, 1000.0, False, "film thickness"),
    )

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        s = microfacet_separable(ops, g, q["roughness"] * q["roughness"])
        cos1 = ops.clip(g.cos_d, 0.0, 1.0)
        film, thick = q["iridescence_ior"], q["iridescence_thickness"]
        f_diel = iridescent_fresnel(ops, cos1, film, thick, self.dielectric_f0(ops, q))
        f_metal = iridescent_fresnel(ops, cos1, film, thick, list(q["base_color"]))
        diffuse_weight = 1.0 - _max3(ops, *f_diel)
        m = q["metallic"]
        out = []
        for c in range(3):
            diel = f_diel[c] * s + diffuse_weight * q["base_color"][c] / ops.pi
            out.append((1.0 - m) * diel + m * f_metal[c] * s)
        return tuple(out)  # type: ignore[return-value]
