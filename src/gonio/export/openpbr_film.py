"""OpenPBR's thin film (``thin_film_*``) as MaterialX's ``open_pbr_surface`` evaluates it.

OpenPBR 1.1 puts a dielectric film (thickness ``d``, index ``n2``) on the specular base and
leaves its reflectance to the renderer; MaterialX, OpenPBR's reference implementation, uses
Belcour & Barla's (2017) Airy series with both polarisations and two orders
(``mx_fresnel_airy``). Here it is again, written against ``ops`` so that the exporter can fit
and score a film under the base. With ``c1 = |v.h|``, ``n1 = 1``, ``c2 = cos`` in the film
(Snell), per polarisation ``p, s``::

    R12 = Fresnel(c1; n2),  T = 1 - R12           exact, the air-film interface
    R23 = Fresnel(c2; n3 / n2)                     dielectric base n3 (exact); metal: 0.5 F82(c2)
    phi = phi21 + phi23                            phase of the two reflections (Brewster-aware
                                                   for p; metal: pi where n3 < n2)
    F_pol = R12 + Rs + sum_(m=1,2) (Rs - T) (R12 R23)^(m/2) 2 S(m OPD, m phi),
            Rs = T^2 R23 / (1 - R12 R23),  OPD = 2 n2 d c2
    F = clip(M_E (F_p + F_s) / 2, 0, 1)

``S`` is the Gaussian fit of the CIE XYZ sensitivities (the same constants as
:mod:`gonio.export.gltf_iridescence`), ``M_E`` MaterialX's XYZ -> CIE RGB (illuminant E)
matrix applied to the whole sum, DC term included, as MaterialX does. A metal base (F82-tint
Schlick) takes ``n3`` from its ``f0`` (clipped to 0.01-0.99) and, as MaterialX does, half its
Schlick reflectance per polarisation. Checked against MaterialX's own generated shader in
headless Chromium (``tests/export/test_openpbr_materialx.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from ..models.base import Geometry, Parameter
from .gltf_iridescence import sensitivity_xyz
from .openpbr_brdf import OpenPBRSurface, fresnel_f82

__all__ = ["OpenPBRFilm", "airy_fresnel"]

#: MaterialX's XYZ -> CIE RGB (equal-energy white) matrix, rows R, G, B
_XYZ_TO_CIE_RGB = (
    (2.3706743, -0.9000405, -0.4706338),
    (-0.5138850, 1.4253036, 0.0885814),
    (0.0052982, -0.0146949, 1.0093968),
)


def _polarised_dielectric(ops: Ops, c: Any, eta: Any) -> tuple[Any, Any]:
    """``(R_p, R_s)`` of a dielectric interface of relative index ``eta`` at ``cos = c``."""
    c2 = ops.clip(c * c, 0.0, 1.0)
    s2 = 1.0 - c2
    t0 = ops.maximum(eta * eta - s2, 0.0)
    t1 = t0 + c2
    t2 = 2.0 * ops.sqrt(t0) * ops.clip(c, 0.0, 1.0)
    rs = (t1 - t2) / ops.maximum(t1 + t2, 1e-12)
    t3 = c2 * t0 + s2 * s2
    t4 = t2 * s2
    return rs * (t3 - t4) / ops.maximum(t3 + t4, 1e-12), rs


def _dielectric_phases(ops: Ops, c2: Any, n2: Any, n3: Any) -> tuple[Any, Any]:
    """The phase of reflection at the film-base interface, ``(phi_p, phi_s)``, for a
    dielectric base (no extinction) at ``c2`` inside the film: the phase formulas of
    MaterialX's ``mx_fresnel_conductor_phase_polarized`` with ``p`` taken ``pi`` further, the
    sign convention of ``r_p`` its shader's result follows: with it the dielectric films match
    that shader (``tests/export/test_openpbr_materialx.py``), with the formula's own ``phi_p``
    they do not. What in the shader makes the difference was not found; its metal films use
    no such phase and match either way."""
    s2 = 1.0 - c2 * c2
    a = n3 * n3 - n2 * n2 * s2
    b = ops.abs(a)
    u = ops.safe_sqrt((a + b) / 2.0)
    v = ops.safe_sqrt((b - a) / 2.0)
    phi_s = ops.atan2(2.0 * n2 * v * c2, u * u + v * v - (n2 * c2) * (n2 * c2))
    phi_p = ops.atan2(
        -2.0 * n2 * n3 * n3 * c2 * v, (n3 * n3 * c2) * (n3 * n3 * c2) - n2 * n2 * (u * u + v * v)
    )
    return phi_p + math.pi, phi_s


def airy_fresnel(
    ops: Ops, c1: Any, n2: Any, thickness_nm: Any, base: Mapping[str, Any]
) -> list[Any]:
    """The film's Fresnel per channel at ``c1 = |v.h|`` (module docstring). ``base``:
    ``{"ior": n3}`` (a dielectric) or ``{"f0": [3], "f82": [3]}`` (an F82-tint metal)."""
    n2 = ops.maximum(n2, 1.0)
    c2 = ops.safe_sqrt(1.0 - (1.0 - c1 * c1) / (n2 * n2))
    r12 = _polarised_dielectric(ops, c1, n2)
    cos_b = 1.0 / ops.sqrt(1.0 + n2 * n2)  # cos(atan(n2)), Brewster's angle
    phi21 = (ops.where(c1 < cos_b, 0.0, math.pi), math.pi)
    opd = 2.0 * n2 * c2 * thickness_nm  # nm
    if "ior" in base:
        n3 = base["ior"]
        r23p, r23s = _polarised_dielectric(ops, c2, n3 / n2)
        phases = _dielectric_phases(ops, c2, n2, n3)
        channels = [((r23p, r23s), phases)] * 3
    else:
        channels = []
        for f0, f82 in zip(base["f0"], base["f82"], strict=True):
            s0 = ops.sqrt(ops.clip(f0, 0.01, 0.99))
            n3 = (1.0 + s0) / (1.0 - s0)
            half = 0.5 * fresnel_f82(ops, c2, f0, f82)
            phi = ops.where(n3 < n2, math.pi, 0.0)
            channels.append(((half, half), (phi, phi)))
    total = [0.0, 0.0, 0.0]  # summed in MaterialX's XYZ-indexed channels, both polarisations
    for pol in range(2):
        r, t = r12[pol], 1.0 - r12[pol]
        shifts = [phi21[pol] + ch[1][pol] for ch in channels]
        rs = [t * t * ch[0][pol] / (1.0 - r * ch[0][pol]) for ch in channels]
        root = [ops.safe_sqrt(r * ch[0][pol]) for ch in channels]
        total = [v + r + rs[c] for c, v in enumerate(total)]  # the m = 0 (DC) term
        for m in (1, 2):
            sens = sensitivity_xyz(ops, m * opd, [m * p for p in shifts])
            total = [v + (rs[c] - t) * root[c] ** m * 2.0 * sens[c] for c, v in enumerate(total)]
    xyz = [0.5 * v for v in total]
    return [ops.clip(sum(row[k] * xyz[k] for k in range(3)), 0.0, 1.0) for row in _XYZ_TO_CIE_RGB]


class OpenPBRFilm(OpenPBRSurface):
    """OpenPBR Surface 1.1 with ``thin_film_*`` on its specular base (module docstring)."""

    name = "openpbr_surface_film"
    title = "OpenPBR Surface 1.1 with a thin film (MaterialX open_pbr_surface closed forms)"
    equation = "OpenPBRSurface with its dielectric and metal Fresnel mixed with the film's"
    convention = "OpenPBR 1.1 thin_film_* (thickness in micrometres); MaterialX's Airy series"
    parameters = (
        *OpenPBRSurface.parameters,
        Parameter("thin_film_weight", "1", False, 0.0, 1.0, False, "thin_film_weight"),
        Parameter("thin_film_thickness", "um", False, 0.01, 1.0, False, "thin_film_thickness"),
        Parameter("thin_film_ior", "1", False, 1.0, 2.5, False, "thin_film_ior"),
    )

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        c1 = ops.clip(g.cos_d, 0.0, 1.0)
        d_nm = q["thin_film_thickness"] * 1000.0

        def film(eta: Any, f0w: Any) -> tuple[list[Any], list[Any], Any]:
            f_diel = airy_fresnel(ops, c1, q["thin_film_ior"], d_nm, {"ior": eta})
            base = {"f0": list(q["base_color"]), "f82": list(q["specular_color"])}
            f_metal = airy_fresnel(ops, c1, q["thin_film_ior"], d_nm, base)
            return f_diel, f_metal, q["thin_film_weight"]

        return self.layers(ops, g, q, film)
