"""OpenPBR Surface 1.1 (the subset gonio exports) as a gonio model, ``openpbr_surface``.

The subset: ``base_weight = 1``, ``base_color``, ``base_metalness``, ``base_diffuse_roughness =
0`` (Lambert), ``specular_weight``, ``specular_color``, ``specular_roughness``, ``specular_ior``;
no coat, fuzz, transmission or subsurface (a thin film: :mod:`gonio.export.openpbr_film`).
The structure is the specification's (``mix(dielectric-base, metal, base_metalness)``,
``dielectric-base = layer(diffuse, gloss)``),
with the closed forms of MaterialX's ``open_pbr_surface`` node graph (its reference
implementation, checked against MaterialX's generated shader in
``tests/export/test_openpbr_materialx.py``). With ``a = specular_roughness^2``, ``mu_o = n.v``,
``S = D G2 / (4 (n.l)(n.v))`` (GGX D, height-correlated Smith G2):

* **IOR modulated by specular_weight** ``w``: ``F0 = ((ior - 1)/(ior + 1))^2``,
  ``e = sign(ior - 1) sqrt(min(w F0, 0.99999))``, ``eta = (1 + e)/(1 - e)`` (so the
  Fresnel at normal incidence is ``w F0``).
* **Energy compensation** of each GGX lobe (Turquin 2019, Eq. 14/16):
  ``comp(F) = 1 + F (1 - E(mu_o)) / E(mu_o)``, ``E = A + B`` the single-scattering albedo.
* **Dielectric base**: ``F_d = Fresnel(v.h; eta)`` (exact, Eq. 6),
  ``gloss = specular_color F_d S comp(F_d)``; albedo scaling of the diffuse slab:
  ``diel = gloss + (1 - (w F0 A(mu_o) + B(mu_o)) comp(F_d)) base_color / pi``.
* **Metal** (F82-tint, Hoffman 2019): with ``x = v.h``, ``mb = 1/7``,
  ``F_m = F0 + (1 - F0)(1 - x)^5 - a x (1 - x)^6``, ``F0 = base_color``,
  ``a = (F0 + (1 - F0)(1 - mb)^5)(1 - specular_color) / (mb (1 - mb)^6)``;
  ``metal = w F_m S comp(F_m)``.
* ``fr = (1 - base_metalness) diel + base_metalness metal``.

``A(mu, a)``, ``B(mu, a)`` are the split-sum (Schlick) albedos of the GGX lobe,
``E_F = F0 A + F90 B``: computed here by quadrature (:func:`ggx_albedo_quadrature`) on a
grid in ``(sqrt(mu), sqrt(a))`` and interpolated bilinearly with hat functions (written against
``ops``, so the Dr.Jit fitter runs it too). MaterialX uses its own rational fit of the same
integrals; the two differ by up to ~0.01 in ``A`` toward grazing views.

The albedo scaling is the specification's ``(1 - E(omega_o))`` form, so this BRDF is not
reciprocal (the diffuse part depends on ``mu_o`` only): ``tests/export/test_openpbr_brdf.py``
bounds the asymmetry and checks the white furnace (directional albedo <= 1).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import Ops
from ..models.base import Geometry, Model, Parameter
from ..models.terms import fresnel_dielectric, ggx_distribution, smith_ggx_g2_over_cosines

__all__ = [
    "OpenPBRSurface",
    "albedo_ab",
    "albedo_tables",
    "fresnel_f82",
    "ggx_albedo_quadrature",
    "modulated_ior",
]

GRID = 17  # albedo table nodes per axis, uniform in sqrt(mu) and sqrt(alpha)
_MU_BAR = 1.0 / 7.0  # F82's angle: cos(theta) = 1/7 (about 82 degrees)
_F0_MAX = 0.99999
_TINY = 1e-12


def ggx_albedo_quadrature(
    mu: NDArray[np.float64] | float, alpha: NDArray[np.float64] | float, n: int = 96
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)``: ``int S (n.l) (1 - (1 - v.h)^5) dl`` and ``int S (n.l) (1 - v.h)^5 dl``.

    Gauss-Legendre over the GGX half-vector distribution (``u`` uniform in the CDF of
    ``D cos(theta_h)``, ``tan^2 theta_h = a^2 u / (1 - u)``) and over ``phi`` in ``[0, pi]``
    (the integrand is even in ``phi``); ``dl = 4 (v.h) dh`` turns the integrand into
    ``G2 (v.h) / ((n.v) cos(theta_h))``. Shapes of ``mu`` and ``alpha`` broadcast.
    """
    mu_a = np.asarray(mu, dtype=np.float64)[..., None, None]
    a = np.maximum(np.asarray(alpha, dtype=np.float64), 1e-6)[..., None, None]
    x, w = np.polynomial.legendre.leggauss(n)
    u = 0.5 * (x + 1.0)[:, None]
    phi = (0.5 * np.pi * (x + 1.0))[None, :]
    weight = 0.25 * w[:, None] * w[None, :]  # (du / 2)(pi dphi / 2) / pi: phi over [0, pi]
    t2 = a * a * u / (1.0 - u)
    ch = 1.0 / np.sqrt(1.0 + t2)
    sh = np.sqrt(np.maximum(1.0 - ch * ch, 0.0))
    sv = np.sqrt(np.maximum(1.0 - mu_a * mu_a, 0.0))
    vh = sv * sh * np.cos(phi) + mu_a * ch
    mu_l = 2.0 * vh * ch - mu_a
    ok = (vh > 0.0) & (mu_l > 0.0)

    def lam(c: NDArray[np.float64]) -> NDArray[np.float64]:
        c2 = np.maximum(c * c, 1e-300)
        return 0.5 * (np.sqrt(1.0 + a * a * np.maximum(1.0 - c2, 0.0) / c2) - 1.0)

    g2 = 1.0 / (1.0 + lam(np.maximum(mu_l, 1e-300)) + lam(mu_a))
    e = np.where(ok, g2 * np.maximum(vh, 0.0) / (mu_a * ch), 0.0)
    s5 = (1.0 - np.clip(vh, 0.0, 1.0)) ** 5
    return (weight * e * (1.0 - s5)).sum((-1, -2)), (weight * e * s5).sum((-1, -2))


@lru_cache(maxsize=1)
def albedo_tables() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``A``, ``B`` at the nodes ``mu = (i/(GRID-1))^2``, ``alpha = (j/(GRID-1))^2``."""
    s = np.linspace(0.0, 1.0, GRID)
    mu = np.maximum(s * s, 1e-4)  # mu = 0 itself: the limit, reached at 1e-4
    m, a = np.meshgrid(mu, s * s, indexing="ij")
    return ggx_albedo_quadrature(m, a)


def _hats(ops: Ops, t: Any) -> list[Any]:
    """Piecewise-linear hat functions of the uniform grid on ``[0, 1]`` at ``t``."""
    h = GRID - 1
    tc = ops.clip(t, 0.0, 1.0) * float(h)
    return [ops.maximum(1.0 - ops.abs(tc - float(i)), 0.0) for i in range(GRID)]


def albedo_ab(ops: Ops, mu: Any, alpha: Any) -> tuple[Any, Any]:
    """Bilinear interpolation of ``(A, B)`` in ``(sqrt(mu), sqrt(alpha))`` (see module doc)."""
    ta, tb = albedo_tables()
    hm = _hats(ops, ops.sqrt(ops.maximum(mu, 0.0)))
    ha = _hats(ops, ops.sqrt(ops.maximum(alpha, 0.0)))
    out = []
    for table in (ta, tb):
        total = 0.0
        for i in range(GRID):
            row = 0.0
            for j in range(GRID):
                row = row + float(table[i, j]) * ha[j]
            total = total + hm[i] * row
        out.append(total)
    return out[0], out[1]


def modulated_ior(ops: Ops, ior: Any, weight: Any) -> tuple[Any, Any]:
    """``(eta, F0_w)``: the index whose normal-incidence Fresnel is ``weight F0(ior)``."""
    r = (ior - 1.0) / (ior + 1.0)
    f0w = ops.clip(weight * r * r, 0.0, _F0_MAX)
    e = ops.where(ior >= 1.0, 1.0, -1.0) * ops.sqrt(f0w)
    return (1.0 + e) / (1.0 - e), f0w


def fresnel_f82(ops: Ops, x: Any, f0: Any, f82: Any) -> Any:
    """F82-tint Fresnel: Schlick toward 1 minus ``a x (1 - x)^6`` (see module doc)."""
    c = ops.clip(x, 0.0, 1.0)
    w1 = 1.0 - c
    w5 = w1 * w1 * w1 * w1 * w1
    one_minus_bar = 1.0 - _MU_BAR
    schlick_bar = f0 + (1.0 - f0) * one_minus_bar**5
    a = schlick_bar * (1.0 - f82) / (_MU_BAR * one_minus_bar**6)
    return f0 + (1.0 - f0) * w5 - a * c * w5 * w1


class OpenPBRSurface(Model):
    """OpenPBR Surface 1.1, opaque base + specular layer (module docstring for the formulas)."""

    name = "openpbr_surface"
    title = "OpenPBR Surface 1.1 (base + specular; MaterialX open_pbr_surface closed forms)"
    equation = "mix((1 - E_s(mu_o)) c/pi + F_d S comp, w F82(c, s) S comp, metalness)"
    convention = "OpenPBR 1.1; alpha = roughness^2; GGX + height-correlated G2; albedo scaling"
    parameters = (
        Parameter("base_color", "1", True, 0.0, 1.0, False, "base_color (linear RGB)"),
        Parameter("base_metalness", "1", False, 0.0, 1.0, False, "base_metalness"),
        Parameter("specular_weight", "1", False, 0.0, 1.0, False, "specular_weight"),
        Parameter("specular_color", "1", True, 0.0, 1.0, False, "specular_color (edge tint)"),
        Parameter("specular_roughness", "1", False, 0.03, 1.0, False, "alpha = r^2"),
        Parameter("specular_ior", "1", False, 1.0, 3.0, False, "specular_ior"),
    )

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        return self.layers(ops, g, q)

    def layers(
        self, ops: Ops, g: Geometry, q: Mapping[str, Any], film: Any = None
    ) -> tuple[Any, Any, Any]:
        """fr of the module docstring; ``film(eta, f0w) -> (F_d, F_m, weight)`` adds a thin
        film (:mod:`gonio.export.openpbr_film`): its Fresnels (per channel) in place of the
        exact dielectric and the F82 metal ones, mixed with the film-less layers by ``weight``
        as MaterialX mixes the two BSDFs (the lobe and albedo terms are shared). The diffuse
        slab's albedo scaling keeps the film-less ``f0w`` as MaterialX's does, its energy
        compensation the film's ``F``."""
        r = q["specular_roughness"]
        alpha = ops.clip(r * r, 1e-8, 1.0)
        mu_o = ops.maximum(g.cos_o, 1e-8)
        s = ggx_distribution(ops, g.cos_h, g.sin2_h, alpha) * smith_ggx_g2_over_cosines(
            ops, g.cos_i, mu_o, alpha
        )
        a_alb, b_alb = albedo_ab(ops, mu_o, alpha)
        loss = (1.0 - (a_alb + b_alb)) / ops.maximum(a_alb + b_alb, _TINY)  # (1 - E) / E
        w = q["specular_weight"]
        eta, f0w = modulated_ior(ops, q["specular_ior"], w)
        fd = fresnel_dielectric(ops, g.cos_d, eta)
        plain = (
            [fd, fd, fd],
            [fresnel_f82(ops, g.cos_d, q["base_color"][c], q["specular_color"][c])
             for c in range(3)],
        )  # fmt: skip
        mixture: list[tuple[tuple[list[Any], list[Any]], Any]] = [(plain, 1.0)]
        if film is not None:
            f_diel, f_metal, share = film(eta, f0w)
            mixture = [(plain, 1.0 - share), ((f_diel, f_metal), share)]
        m = q["base_metalness"]
        out: list[Any] = [0.0, 0.0, 0.0]
        for (f_diel, f_metal), share in mixture:
            for c in range(3):
                comp_d = 1.0 + f_diel[c] * loss
                through = 1.0 - (f0w * a_alb + b_alb) * comp_d
                tint = q["specular_color"][c]
                diel = tint * f_diel[c] * s * comp_d + through * q["base_color"][c] / ops.pi
                metal = w * f_metal[c] * s * (1.0 + f_metal[c] * loss)
                out[c] = out[c] + share * ((1.0 - m) * diel + m * metal)
        return tuple(out)  # type: ignore[return-value]

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return float(min(max(float(params["specular_roughness"]) ** 2, 0.01), 1.0))
