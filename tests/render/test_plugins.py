"""The Mitsuba plugins: eval equals gonio's numpy evaluation; sampling passes Mitsuba's chi^2."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.material import Material
from gonio.models import MODELS, Model, get_model
from gonio.render.plugins import ensure_plugins, mitsuba_bsdf_dict, plugin_name

from .conftest import PARAMS, material

mi = ensure_plugins()
import drjit as dr  # noqa: E402

# batched checks (thousands of directions per call) need a vectorised variant; without LLVM
# (scalar_rgb) the same plugin code is checked one direction at a time in test_variant.py
pytestmark = pytest.mark.skipif(
    mi.variant().startswith("scalar"), reason="batched plugin checks need Mitsuba's LLVM variant"
)


def _directions(rng: np.random.Generator, n: int, upper: bool = True) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    if upper:
        v[:, 2] = np.abs(v[:, 2])
    return v


def _si(camera: np.ndarray):
    si = dr.zeros(mi.SurfaceInteraction3f, camera.shape[0])
    si.wi = mi.Vector3f(camera.T.astype(np.float32))
    return si


def _vec(v: np.ndarray):
    return mi.Vector3f(v.T.astype(np.float32))


def _chi2_test(sample_func: Any, pdf_func: Any, **kwargs: Any) -> Any:
    """Mitsuba's chi^2 test of a BSDF's sampling against its pdf on the sphere."""
    from mitsuba.chi2 import ChiSquareTest, SphericalDomain

    return ChiSquareTest(
        domain=SphericalDomain(),
        sample_func=sample_func,
        pdf_func=pdf_func,
        sample_dim=3,
        sample_count=200_000,
        res=51,
        **kwargs,
    )


def test_every_registered_model_has_a_test_material() -> None:
    assert set(MODELS) <= set(PARAMS)


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_eval_equals_numpy_evaluation(name: str) -> None:
    mat = material(name)
    bsdf = mi.load_dict(mitsuba_bsdf_dict(mat))
    rng = np.random.default_rng(7)
    camera, light = _directions(rng, 4000), _directions(rng, 4000)
    # float32 directions are what Mitsuba sees: evaluate numpy on exactly those
    camera32, light32 = camera.astype(np.float32), light.astype(np.float32)
    got = np.array(bsdf.eval(mi.BSDFContext(), _si(camera), _vec(light))).T
    # gonio wi = toward the light = Mitsuba's eval argument; wo = camera = si.wi
    ref = mat.evaluate(light32.astype(np.float64), camera32.astype(np.float64))
    ref *= light32[:, 2:3]
    assert ref.max() > 0.1  # the lobe is actually probed
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-6 * ref.max())


@pytest.mark.parametrize("name", ["abc", "ggx"])
def test_eval_is_zero_below_the_horizon(name: str) -> None:
    bsdf = mi.load_dict(mitsuba_bsdf_dict(material(name)))
    rng = np.random.default_rng(3)
    camera, light = _directions(rng, 500), _directions(rng, 500)
    light[:, 2] *= -1
    got = np.array(bsdf.eval(mi.BSDFContext(), _si(camera), _vec(light)))
    assert np.all(got == 0)
    got = np.array(bsdf.eval(mi.BSDFContext(), _si(light), _vec(camera)))
    assert np.all(got == 0)
    assert np.all(np.array(bsdf.pdf(mi.BSDFContext(), _si(light), _vec(camera))) == 0)


@pytest.mark.parametrize("name", sorted(PARAMS))
@pytest.mark.parametrize("theta_deg", [0.0, 55.0])
def test_sampling_passes_chi2(
    name: str, theta_deg: float, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a failing chi^2 test dumps chi2_data.py into the cwd
    from mitsuba.chi2 import BSDFAdapter

    th = np.radians(theta_deg)
    wi = [float(np.sin(th)), 0.0, float(np.cos(th))]
    d = mitsuba_bsdf_dict(material(name))
    sample_func, pdf_func = BSDFAdapter(d["type"], d, wi=wi)
    chi2 = _chi2_test(sample_func, pdf_func, ires=4)
    assert chi2.run(), chi2.messages


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_sample_weight_is_eval_over_pdf(name: str) -> None:
    bsdf = mi.load_dict(mitsuba_bsdf_dict(material(name)))
    rng = np.random.default_rng(11)
    n = 5000
    camera = _directions(rng, n)
    si = _si(camera)
    ctx = mi.BSDFContext()
    u1 = mi.Float(rng.random(n).astype(np.float32))
    u2 = mi.Point2f(rng.random((2, n)).astype(np.float32))
    bs, weight = bsdf.sample(ctx, si, u1, u2)
    value, pdf = bsdf.eval_pdf(ctx, si, bs.wo)
    value, pdf, weight = np.array(value).T, np.array(pdf), np.array(weight).T
    np.testing.assert_allclose(np.array(bs.pdf), pdf, rtol=1e-5)
    ok = pdf > 0
    assert ok.mean() > 0.5
    np.testing.assert_allclose(weight[ok], value[ok] / pdf[ok, None], rtol=1e-4, atol=1e-6)
    assert np.all(weight[~ok] == 0)
    # both lobes were used
    types = np.array(bs.sampled_type)
    assert {int(mi.BSDFFlags.DiffuseReflection), int(mi.BSDFFlags.GlossyReflection)} <= set(
        types.tolist()
    )


def test_unknown_model_is_refused() -> None:
    class Mystery(Model):
        name = "mystery"

    mat = Material(get_model("abc"), PARAMS["abc"])
    mat.model = Mystery()
    with pytest.raises(GonioError, match="does not know model 'mystery'"):
        mitsuba_bsdf_dict(mat)


def test_plugin_names() -> None:
    assert plugin_name(get_model("abc")) == "gonio_abc"
    assert mitsuba_bsdf_dict(material("ward"))["type"] == "gonio_ward"
    with pytest.raises(GonioError, match="unknown option"):
        mitsuba_bsdf_dict(material("ward"), colour=1)


def test_chi2_detects_a_pdf_that_does_not_match_the_sampler() -> None:
    """The chi^2 harness can fail: sampler and pdf with different lobe weights."""
    from mitsuba.chi2 import BSDFAdapter

    d = mitsuba_bsdf_dict(material("ggx"))
    sample_func, _ = BSDFAdapter(d["type"], {**d, "specular_prob": 0.3})
    _, pdf_func = BSDFAdapter(d["type"], {**d, "specular_prob": 0.6})
    chi2 = _chi2_test(sample_func, pdf_func)
    assert not chi2.run(quiet=True)


def test_neural_brdf_plugin_evaluates_the_network() -> None:
    from gonio.material import load_material

    mat = load_material("nbrdf:pearl-paint")
    d = mitsuba_bsdf_dict(mat)
    assert d == {"type": "gonio_nbrdf", "source": "pearl-paint"}
    bsdf = mi.load_dict(d)
    rng = np.random.default_rng(5)
    camera = _directions(rng, 3000).astype(np.float32)
    light = _directions(rng, 3000).astype(np.float32)
    got = np.array(bsdf.eval(mi.BSDFContext(), _si(camera), _vec(light))).T
    ref = mat.evaluate(light.astype(np.float64), camera.astype(np.float64)) * light[:, 2:3]
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-5 * ref.max())


def test_neural_brdf_sampling_passes_chi2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    from mitsuba.chi2 import BSDFAdapter

    from gonio.material import load_material

    d = mitsuba_bsdf_dict(load_material("nbrdf:gold-metallic-paint"))
    sample_func, pdf_func = BSDFAdapter(d["type"], d, wi=[0.5, 0.0, float(np.sqrt(0.75))])
    chi2 = _chi2_test(sample_func, pdf_func)
    assert chi2.run(), chi2.messages


def test_a_camera_material_renders_as_its_linear_srgb_twin() -> None:
    """Eq. EX.1 in the plugin: a camera-RGB GGX material (with its characterisation) whose
    colours are the inverse image of a linear-sRGB GGX material evaluates to the sRGB one's
    values, so renders of measured materials are in the scene's linear sRGB."""
    from gonio.color.characterisation import Characterisation
    from gonio.color.colorimetry import color_space, srgb_matrix
    from gonio.render.plugins import SRGB_KEYS

    char = Characterisation(
        matrix=np.array([[0.52, 0.32, 0.14], [0.25, 0.68, 0.07], [0.02, 0.12, 0.21]]),
        white_xyz=np.array([0.98, 1.0, 0.35]),
    )
    srgb = {"kd": [0.15, 0.25, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.2, "eta": 1.5}
    c = srgb_matrix(color_space("camera_rgb", None, char))
    cam = dict(
        srgb, kd=list(np.linalg.solve(c, srgb["kd"])), ks=list(np.linalg.solve(c, srgb["ks"]))
    )
    assert min(cam["kd"] + cam["ks"]) > 0
    prov = {"characterisation": char.to_dict()}
    twin = Material(get_model("ggx"), cam, channels="camera_rgb", provenance=prov)
    d = mitsuba_bsdf_dict(twin)
    assert all(k in d for k in SRGB_KEYS)
    plain = Material(get_model("ggx"), srgb)
    assert not set(SRGB_KEYS) & set(mitsuba_bsdf_dict(plain))
    rng = np.random.default_rng(5)
    camera, light = _directions(rng, 2000), _directions(rng, 2000)
    got, want = (
        np.array(mi.load_dict(x).eval(mi.BSDFContext(), _si(camera), _vec(light)))
        for x in (d, mitsuba_bsdf_dict(plain))
    )
    assert want.max() > 0.1
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6 * want.max())
    raw = np.array(mi.load_dict({**d, **dict.fromkeys(SRGB_KEYS, 0.0)}).eval(
        mi.BSDFContext(), _si(camera), _vec(light)))  # fmt: skip
    assert np.all(raw == 0)  # the matrix is applied (a zero matrix gives zero)
