"""The target BRDFs against independent implementations: glTF by hand, Mitsuba's own eval."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gonio.backend import NUMPY
from gonio.export.brdfs import TARGET_MODELS, fresnel_conductor
from gonio.export.mitsuba_native import native_bsdf
from gonio.material import Material
from gonio.models.terms import fresnel_dielectric
from gonio.render.variant import use_mitsuba

GLTF = TARGET_MODELS["gltf_pbr"]
BLEND = TARGET_MODELS["mitsuba_blend"]
CORE = {"ior": 1.5, "specular": 1.0, "specular_color": [1.0, 1.0, 1.0]}


def _unit(v: list[float]) -> np.ndarray:
    a = np.array(v, dtype=np.float64)
    return a / np.linalg.norm(a)


def _gltf_by_the_spec(l, v, base, metallic, roughness, ior=1.5, spec=1.0, spec_color=(1, 1, 1)):
    """glTF 2.0 appendix B + KHR_materials_specular, written out per direction pair."""
    n = np.array([0.0, 0.0, 1.0])
    h = (l + v) / np.linalg.norm(l + v)
    nl, nv, nh, vh = l @ n, v @ n, n @ h, abs(v @ h)
    a = roughness**2
    d = a * a * (nh > 0) / (math.pi * (nh * nh * (a * a - 1) + 1) ** 2)
    g = (2 * abs(nl) * ((h @ l) > 0) / (abs(nl) + math.sqrt(a * a + (1 - a * a) * nl * nl))) * (
        2 * abs(nv) * ((h @ v) > 0) / (abs(nv) + math.sqrt(a * a + (1 - a * a) * nv * nv))
    )
    specular_brdf = g * d / (4 * abs(nl) * abs(nv))
    fw = (1 - vh) ** 5
    f0 = np.minimum(((ior - 1) / (ior + 1)) ** 2 * np.asarray(spec_color), 1.0) * spec
    fd = f0 + (spec - f0) * fw
    base = np.asarray(base, dtype=np.float64)
    dielectric = fd * specular_brdf + (1 - fd.max()) * base / math.pi
    metal = (base + (1 - base) * fw) * specular_brdf
    return (1 - metallic) * dielectric + metallic * metal


def _gltf(l, v, **p) -> np.ndarray:
    return GLTF.evaluate(l[None], v[None], p)[0]


def test_gltf_core_at_normal_incidence_equals_the_hand_value() -> None:
    # n.l = n.v = n.h = v.h = 1: D = 1/(pi a^2), G = 1, so specular_brdf = 1/(4 pi a^2);
    # roughness 0.5 -> a = 0.25 -> 4/pi; fr = 0.04 * 4/pi + 0.96 * 0.5/pi = 0.20371832...
    z = np.array([0.0, 0.0, 1.0])
    got = _gltf(z, z, base_color=[0.5] * 3, metallic=0.0, roughness=0.5, **CORE)
    np.testing.assert_allclose(got, 0.2037183271576, rtol=1e-12)
    # metallic 1: F = base_color, fr = 0.5 * 4/pi = 0.63661977...
    got = _gltf(z, z, base_color=[0.5] * 3, metallic=1.0, roughness=0.5, **CORE)
    np.testing.assert_allclose(got, 0.6366197723676, rtol=1e-12)


def test_gltf_off_specular_equals_the_hand_value() -> None:
    # light at 60 deg, viewer at 0 deg in the plane: h at 30 deg, v.h = cos 30 deg
    l = np.array([math.sin(math.radians(60)), 0.0, 0.5])
    v = np.array([0.0, 0.0, 1.0])
    got = _gltf(l, v, base_color=[0.8, 0.2, 0.1], metallic=0.0, roughness=0.6, **CORE)
    # by hand: a = 0.36, a^2 = 0.1296, n.h^2 = 0.75 -> D = 0.1296/(pi (0.75*-0.8704+1)^2)
    #   = 0.1296 / (pi 0.3472^2) = 0.342212; G1(l) = 2 * 0.5 / (0.5 + sqrt(0.1296 + 0.8704/4))
    #   = 1 / (0.5 + 0.589237) = 0.918074; G1(v) = 1; spec = D G / (4 * 0.5 * 1)
    #   = 0.157088; w = (1 - 0.866025)^5 = 4.3078e-5; F = 0.04 + 0.96 w = 0.0400414
    d = 0.1296 / (math.pi * 0.3472**2)
    g1 = 1.0 / (0.5 + math.sqrt(0.1296 + 0.8704 * 0.25))
    spec = d * g1 / 2.0
    assert abs(d - 0.342212) < 1e-6 and abs(g1 - 0.918074) < 1e-6
    assert abs(spec - 0.157088) < 1e-6
    f = 0.04 + 0.96 * (1 - math.sqrt(3) / 2) ** 5
    want = f * spec + (1 - f) * np.array([0.8, 0.2, 0.1]) / math.pi
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_gltf_with_ior_and_specular_equals_the_spec_written_out(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = {
        "base_color": list(rng.uniform(0, 1, 3)),
        "metallic": float(rng.uniform()),
        "roughness": float(rng.uniform(0.1, 1)),
        "ior": float(rng.uniform(1.2, 2.5)),
        "specular": float(rng.uniform()),
        "specular_color": list(rng.uniform(0, 4, 3)),  # f0 clamps at 1 on some channels
    }
    for _ in range(50):
        l, v = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        l[2], v[2] = abs(l[2]), abs(v[2])
        want = _gltf_by_the_spec(
            l,
            v,
            p["base_color"],
            p["metallic"],
            p["roughness"],
            p["ior"],
            p["specular"],
            p["specular_color"],
        )
        np.testing.assert_allclose(_gltf(l, v, **p), want, rtol=1e-9, atol=1e-14)


def test_conductor_fresnel_against_complex_fresnel_equations() -> None:
    c = np.linspace(0.02, 1.0, 200)
    for eta, k in ((1.5, 0.0), (0.2, 3.0), (2.5, 1.2)):
        n = eta + 1j * k
        sin2 = 1 - c**2
        ct = np.sqrt(n**2 - sin2)  # n cos(theta_t)
        rs = np.abs((c - ct) / (c + ct)) ** 2
        rp = np.abs((n**2 * c - ct) / (n**2 * c + ct)) ** 2
        np.testing.assert_allclose(fresnel_conductor(NUMPY, c, eta, k), 0.5 * (rs + rp), rtol=1e-9)
    np.testing.assert_allclose(
        fresnel_conductor(NUMPY, c, 1.5, 0.0), fresnel_dielectric(NUMPY, c, 1.5), rtol=1e-12
    )


def _mi_eval(bsdf_dict: dict, camera: np.ndarray, light: np.ndarray) -> np.ndarray:
    mi = use_mitsuba()
    import drjit as dr

    bsdf = mi.load_dict(bsdf_dict)
    if mi.variant().startswith("scalar"):  # no LLVM (GONIO_NO_LLVM=1): one pair at a time
        out = []
        for c, w in zip(camera, light, strict=True):
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.wi = mi.Vector3f(*map(float, c))
            out.append(np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*map(float, w)))))
        return np.array(out)
    si = dr.zeros(mi.SurfaceInteraction3f, camera.shape[0])
    si.wi = mi.Vector3f(camera.T)
    return np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(light.T))).T


def _pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = np.abs(v[:, 2])
        out.append(v.astype(np.float32))
    return out[0], out[1]


@pytest.mark.parametrize(
    "params",
    [
        {"kd": [0.2, 0.3, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.25, "eta": 1.5, "k": 0.0},
        {"kd": [0.05, 0.1, 0.6], "ks": [1.8, 1.2, 0.3], "alpha": 0.08, "eta": 9.0, "k": 2.5},
        {"kd": [0.7, 0.7, 0.1], "ks": [0.2, 0.4, 0.1], "alpha": 0.9, "eta": 1.2, "k": 0.3},
    ],
)
def test_mitsuba_blend_equals_mitsubas_own_eval(params: dict) -> None:
    """The written blendbsdf(diffuse, roughconductor), evaluated by Mitsuba, is the model."""
    m = Material(BLEND, params)
    camera, light = _pairs(4000, 5)
    got = _mi_eval(native_bsdf(m), camera, light)
    # gonio wi = toward the light = Mitsuba's eval argument; eval returns fr cos(light)
    ref = m.evaluate(light.astype(np.float64), camera.astype(np.float64)) * light[:, 2:3]
    assert ref.max() > 0.2
    np.testing.assert_allclose(got, ref, rtol=2e-4, atol=2e-6 * ref.max())


def test_gltf_specular_lobe_equals_mitsubas_microfacet_distribution() -> None:
    """glTF's specular_brdf = Mitsuba's GGX D * G (separable Smith) / (4 cos cos)."""
    mi = use_mitsuba()
    if mi.variant().startswith("scalar"):
        pytest.skip("batched MicrofacetDistribution calls need Mitsuba's LLVM variant")
    roughness = 0.55
    a = roughness**2
    camera, light = _pairs(2000, 9)
    h = camera + light
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, a, False)
    m_h = mi.Vector3f(h.T)
    d = np.array(distr.eval(m_h))
    g = np.array(distr.G(mi.Vector3f(camera.T), mi.Vector3f(light.T), m_h))
    lobe_mi = d * g / (4 * camera[:, 2] * light[:, 2])
    # metal with base colour 1: F = 1, fr = specular_brdf
    p = {"base_color": [1.0] * 3, "metallic": 1.0, "roughness": roughness, **CORE}
    ours = GLTF.evaluate(light.astype(np.float64), camera.astype(np.float64), p)[:, 0]
    ok = (camera[:, 2] > 0.05) & (light[:, 2] > 0.05)
    np.testing.assert_allclose(ours[ok], lobe_mi[ok], rtol=5e-4, atol=1e-6)
