"""gonio's OpenPBR Surface model: albedo table, white furnace, F82, IOR modulation, reciprocity.

Independent checks: the interpolated albedos against a finer quadrature; the directional albedo
of the whole BRDF integrated over the light directions (a second quadrature, in another
variable than the table's); closed-form limits of the Fresnel terms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gonio.backend import NUMPY, has_llvm
from gonio.export.brdfs import TARGET_MODELS
from gonio.export.openpbr import from_openpbr, read_inputs, read_openpbr, write_openpbr
from gonio.export.openpbr_brdf import (
    albedo_ab,
    fresnel_f82,
    ggx_albedo_quadrature,
    modulated_ior,
)
from gonio.material import Material
from gonio.models.terms import fresnel_dielectric
from gonio_testing import drjit_relative_errors

MODEL = TARGET_MODELS["openpbr_surface"]
WHITE = {
    "base_color": [1.0, 1.0, 1.0],
    "base_metalness": 0.0,
    "specular_weight": 1.0,
    "specular_color": [1.0, 1.0, 1.0],
    "specular_roughness": 0.5,
    "specular_ior": 1.5,
}


def _legendre(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return lo + (hi - lo) * 0.5 * (x + 1.0), (hi - lo) * 0.5 * w


def _view(theta_deg: float) -> np.ndarray:
    t = np.radians(theta_deg)
    return np.array([np.sin(t), 0.0, np.cos(t)])


def _specular_albedo(params: dict, theta_deg: float, n: int = 160) -> np.ndarray:
    """``int fr (n.l) dl`` over half vectors drawn by the GGX CDF (sharp lobes)."""
    a = params["specular_roughness"] ** 2
    u, wu = _legendre(n, 0.0, 1.0)
    phi, wp = _legendre(n, 0.0, 2.0 * np.pi)
    uu, pp = (g.ravel() for g in np.meshgrid(u, phi, indexing="ij"))
    w = np.outer(wu, wp).ravel() / (2.0 * np.pi)  # pdf D cos = du dphi / 2 pi
    ch = 1.0 / np.sqrt(1.0 + a * a * uu / (1.0 - uu))
    sh = np.sqrt(1.0 - ch * ch)
    h = np.stack([sh * np.cos(pp), sh * np.sin(pp), ch], -1)
    v = _view(theta_deg)
    vh = h @ v
    l = 2.0 * vh[:, None] * h - v
    ok = (vh > 0) & (l[:, 2] > 1e-9)
    d = a * a / (np.pi * (ch[ok] ** 2 * (a * a - 1.0) + 1.0) ** 2)
    f = MODEL.evaluate(l[ok], np.broadcast_to(v, l[ok].shape), params)
    jac = l[ok, 2] * 4.0 * vh[ok] / (d * ch[ok])
    return (f * (jac * w[ok])[:, None]).sum(0)


def _diffuse_albedo(params: dict, theta_deg: float, n: int = 120) -> np.ndarray:
    """``int (fr - fr(base_color = 0)) (n.l) dl`` on a cosine grid (the diffuse slab)."""
    mu, wm = _legendre(n, 0.0, 1.0)
    phi, wp = _legendre(n, 0.0, 2.0 * np.pi)
    mm, pp = (g.ravel() for g in np.meshgrid(mu, phi, indexing="ij"))
    s = np.sqrt(1.0 - mm * mm)
    wi = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    wo = np.broadcast_to(_view(theta_deg), wi.shape)
    black = {**params, "base_color": [0.0, 0.0, 0.0]}
    d = MODEL.evaluate(wi, wo, params) - MODEL.evaluate(wi, wo, black)
    return (d * (mm * np.outer(wm, wp).ravel())[:, None]).sum(0)


def test_albedo_table_matches_a_finer_quadrature() -> None:
    rng = np.random.default_rng(4)
    mu = rng.uniform(0.05, 1.0, 300)
    alpha = rng.uniform(0.03**2, 1.0, 300)
    a, b = albedo_ab(NUMPY, mu, alpha)
    a0, b0 = ggx_albedo_quadrature(mu, alpha, n=160)
    assert np.abs(a - a0).max() < 0.005  # measured 0.0046 (docs/export.md)
    assert np.abs(b - b0).max() < 0.005  # measured 0.0030
    # limits: a mirror reflects everything (A + B = 1, B = (1 - mu)^5)
    a1, b1 = ggx_albedo_quadrature(np.array([0.3, 0.8]), np.array([1e-6, 1e-6]))
    np.testing.assert_allclose(a1 + b1, 1.0, atol=1e-6)
    np.testing.assert_allclose(b1, (1.0 - np.array([0.3, 0.8])) ** 5, atol=1e-6)


@pytest.mark.parametrize("roughness", [0.2, 0.5, 0.9])
def test_white_metal_is_energy_preserving(roughness: float) -> None:
    # F0 = F82 tint = 1 gives F = 1: the compensated GGX lobe must reflect everything
    p = {**WHITE, "base_metalness": 1.0, "specular_roughness": roughness}
    for theta in (0.0, 30.0, 60.0, 75.0):
        e = _specular_albedo(p, theta)
        np.testing.assert_allclose(e, 1.0, atol=0.003)  # measured |E - 1| <= 0.0027


@pytest.mark.parametrize(("roughness", "ior"), [(0.2, 1.5), (0.5, 1.5), (0.9, 1.5), (0.5, 2.5)])
def test_white_furnace_of_the_dielectric_base(roughness: float, ior: float) -> None:
    p = {**WHITE, "specular_roughness": roughness, "specular_ior": ior}
    for theta in (0.0, 30.0, 60.0, 75.0):
        black = {**p, "base_color": [0.0, 0.0, 0.0]}
        e = _specular_albedo(black, theta) + _diffuse_albedo(p, theta)
        # albedo scaling with the split-sum (Schlick) albedo of an exact-Fresnel lobe: up to
        # 1.7 % over 1 near 60 degrees (measured 1.0169 at r 0.2), the MaterialX closed form
        print(f"\nroughness {roughness:g}, ior {ior:g}, {theta:g} deg: furnace {np.max(e):.4f}")
        assert np.all(e <= 1.02), (theta, e)
        assert np.all(e >= 0.96), (theta, e)
    e0 = _specular_albedo({**p, "base_color": [0.0] * 3}, 0.0) + _diffuse_albedo(p, 0.0)
    np.testing.assert_allclose(e0, 1.0, atol=0.002)  # normal view: no loss, no gain


def test_f82_fresnel_limits_and_tint() -> None:
    f0 = np.array([0.9, 0.6, 0.3])
    np.testing.assert_allclose(fresnel_f82(NUMPY, np.ones(3), f0, np.ones(3)), f0)
    np.testing.assert_allclose(fresnel_f82(NUMPY, np.zeros(3), f0, 0.5 * np.ones(3)), 1.0)
    # the tint scales the Schlick value at cos = 1/7 (the definition of F82)
    x = np.full(3, 1.0 / 7.0)
    schlick = f0 + (1.0 - f0) * (1.0 - x) ** 5
    tint = np.array([1.0, 0.7, 0.2])
    np.testing.assert_allclose(fresnel_f82(NUMPY, x, f0, tint), tint * schlick, rtol=1e-12)


def test_specular_weight_scales_the_normal_incidence_fresnel() -> None:
    for ior, w in ((1.5, 0.5), (1.7, 0.2), (2.5, 1.0), (1.33, 0.0)):
        eta, f0w = modulated_ior(NUMPY, np.float64(ior), np.float64(w))
        r = ((ior - 1.0) / (ior + 1.0)) ** 2
        assert f0w == pytest.approx(w * r, rel=1e-12, abs=1e-15)
        assert fresnel_dielectric(NUMPY, 1.0, eta) == pytest.approx(w * r, rel=1e-9, abs=1e-12)


def test_reciprocity_of_the_lobe_and_the_asymmetry_of_albedo_scaling() -> None:
    rng = np.random.default_rng(7)
    d = rng.normal(size=(2, 500, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.3
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    metal = {**WHITE, "base_color": [0.9, 0.6, 0.3], "base_metalness": 1.0}
    f, b = MODEL.evaluate(d[0], d[1], metal), MODEL.evaluate(d[1], d[0], metal)
    # a metal's only non-reciprocal factor is comp = 1 + F (1 - E(mu_o)) / E(mu_o)
    h = d[0] + d[1]
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    fm = fresnel_f82(NUMPY, (h * d[1]).sum(1)[:, None], np.array(metal["base_color"]), 1.0)

    def comp(mu: np.ndarray) -> np.ndarray:
        a, b_ = albedo_ab(NUMPY, mu, np.full_like(mu, 0.25))
        return 1.0 + fm * ((1.0 - a - b_) / (a + b_))[:, None]

    np.testing.assert_allclose(f / comp(d[1][:, 2]), b / comp(d[0][:, 2]), rtol=1e-10)
    assert 0.01 < np.abs(f / b - 1.0).max() < 0.12  # measured 0.081
    diel = {**WHITE, "base_color": [0.5, 0.2, 0.1], "specular_roughness": 0.3}
    f, b = MODEL.evaluate(d[0], d[1], diel), MODEL.evaluate(d[1], d[0], diel)
    ratio = np.abs(f / b - 1.0)
    # (1 - E(mu_o)) is the view's albedo only: measured max 0.35 here, and not zero
    assert 0.05 < ratio.max() < 0.5, ratio.max()


def test_openpbr_material_writes_and_reads_back_one_to_one(tmp_path: Path) -> None:
    params = {
        "base_color": [0.25, 0.5, 0.125],
        "base_metalness": 0.25,
        "specular_weight": 0.75,
        "specular_color": [1.0, 0.5, 0.75],
        "specular_roughness": 0.375,
        "specular_ior": 1.625,
    }  # float32-exact values
    a = write_openpbr(Material(MODEL, params, name="x"), tmp_path / "a.mtlx")
    back = read_openpbr(a)
    assert back.model.name == "openpbr_surface" and back.params == params
    inputs, _ = read_inputs(a)
    assert inputs == from_openpbr(params)
    b = write_openpbr(back, tmp_path / "b.mtlx")
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend unavailable")
def test_drjit_path_equals_the_numpy_reference() -> None:
    for p in (
        {**WHITE, "base_color": [0.5, 0.25, 0.125], "specular_roughness": 0.25},
        {**WHITE, "base_metalness": 0.75, "specular_color": [1.0, 0.5, 0.25]},
    ):
        rel = drjit_relative_errors(MODEL, p, seed=11)
        assert np.quantile(rel, 0.999) < 1e-4 and rel.max() < 1e-3, rel.max()


@pytest.mark.parametrize("metalness", [0.0, 0.5, 1.0])
def test_viewer_glsl_equals_the_numpy_model(metalness: float) -> None:
    from gonio.render.glsl import evaluate_glsl
    from gonio.report.viewer import viewer_glsl

    rng = np.random.default_rng(2)
    d = rng.normal(size=(2, 300, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.05
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    p = {
        "base_color": [0.7, 0.4, 0.2],
        "base_metalness": metalness,
        "specular_weight": 0.8,
        "specular_color": [1.0, 0.6, 0.3],
        "specular_roughness": 0.3,
        "specular_ior": 1.6,
    }
    uniforms = dict(zip(MODEL.flat_names(), MODEL.pack(p), strict=True))
    got = evaluate_glsl(viewer_glsl("openpbr_surface"), uniforms, d[0], d[1])
    ref = MODEL.evaluate(d[0], d[1], p)
    assert ref.max() > 1.0  # the specular peak is probed
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-14)
