"""Neural BRDFs: loading, the Rusinkiewicz inputs, an independent forward pass, engines agree,
published cross-checks, reciprocity, RGL scale, and the ABC fit of the same material."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.backend import has_llvm
from gonio.data import fits_path, nbrdf_path, shipped_nbrdf_names
from gonio.directions import half_diff_from_vectors, in_plane_vectors, normalize
from gonio.errors import GonioError, ModelError
from gonio.material import Material, load_material
from gonio.models import Geometry, get_model
from gonio.models.neural import NeuralBRDF, load_neural_brdf, rusinkiewicz_vectors

SHIPPED = {
    "blue-metallic-paint",
    "gold-metallic-paint",
    "pearl-paint",
    "cc-ibiza-sunset",
    "irid-flake-paint1",
    "paper-white",
    "spectralon",
}
MERL_NETS = ("blue-metallic-paint", "gold-metallic-paint", "pearl-paint")


def hemisphere(rng: np.random.Generator, n: int, min_cos: float = 0.0) -> np.ndarray:
    v = normalize(rng.normal(size=(4 * n, 3)))
    v[:, 2] = np.abs(v[:, 2])
    return v[v[:, 2] > min_cos][:n]


def reference_forward(path, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """Second implementation: angles from gonio.directions, then the MLP in plain numpy."""
    with np.load(path) as z:
        w = {k: z[k].astype(np.float64) for k in z.files}
    th, _, td, pd = half_diff_from_vectors(wi, wo)
    x = np.stack(
        [
            np.sin(th),
            0 * th,
            np.cos(th),
            np.sin(td) * np.cos(pd),
            np.sin(td) * np.sin(pd),
            np.cos(td),
        ],
        axis=-1,
    )
    a = np.maximum(x @ w["W1"] + w["b1"], 0.0)
    a = np.maximum(a @ w["W2"] + w["b2"], 0.0)
    return np.maximum(np.exp(a @ w["W3"] + w["b3"]) - 1.0, 0.0)


# ------------------------------------------------------------------ loading
def test_shipped_names_and_lookups():
    assert set(shipped_nbrdf_names()) == SHIPPED
    assert nbrdf_path("cc_ibiza_sunset_rgb") == nbrdf_path("cc-ibiza-sunset")
    m = load_neural_brdf("irid_flake_paint1_rgb")
    assert m.name == "nbrdf:irid-flake-paint1"
    assert fits_path("merl_abc").name == "merl_abc_lowetal2012.csv"


def test_data_lookups():
    from gonio.data import DATA_DIR, camera_path

    assert camera_path("nikon-d200").name == "nikon_d200_380_780_5.json"
    assert fits_path("merl_lafortune_ngan2005.csv").parent == DATA_DIR / "fits"
    with pytest.raises(GonioError, match="merl_abc_lowetal2012"):
        fits_path("merl")  # ambiguous prefix: lists what is shipped
    with pytest.raises(GonioError, match="nikon_d200"):
        camera_path("canon")
    assert (DATA_DIR / "nbrdf" / "PROVENANCE.md").is_file()


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(GonioError, match="blue-metallic-paint") as exc:
        load_material("nbrdf:no-such-paint")
    assert "no-such-paint" in str(exc.value)


def test_load_by_path_and_bad_files(tmp_path):
    m = load_neural_brdf(nbrdf_path("pearl-paint"))
    assert isinstance(m, NeuralBRDF) and m.name == "nbrdf:pearl-paint"
    with np.load(nbrdf_path("pearl-paint")) as z:
        w = {k: z[k] for k in z.files}
    w["W2"] = w["W2"][:, :20]
    bad = tmp_path / "bad.npz"
    np.savez(bad, **w)
    with pytest.raises(ModelError, match=r"bad\.npz.*W2.*\(21, 20\)"):
        load_neural_brdf(bad)
    with pytest.raises(ModelError, match="no such"):
        load_neural_brdf(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ModelError, match="junk"):
        load_neural_brdf(junk)


def test_material_interface_and_json_round_trip(tmp_path):
    mat = load_material("nbrdf:blue-metallic-paint")
    assert mat.model.parameters == () and mat.model.fittable is False
    assert mat.model.name == "nbrdf:blue-metallic-paint" and mat.params == {}
    path = mat.save(tmp_path / "m.json")
    again = load_material(path)
    assert isinstance(again.model, NeuralBRDF) and again.source == "blue-metallic-paint"
    wi, wo = in_plane_vectors([10.0, 30.0, 60.0], [-5.0, 30.0, 80.0])
    np.testing.assert_array_equal(again.evaluate(wi, wo), mat.evaluate(wi, wo))
    # below the horizon: 0; elsewhere non-negative
    assert np.all(mat.evaluate([[0.0, 0.0, 1.0]], [[0.995037, 0.0, -0.0995037]]) == 0.0)


# ------------------------------------------------------------------ inputs and forward pass
def test_rusinkiewicz_vectors_match_directions(rng):
    from gonio.backend import NUMPY

    wi, wo = hemisphere(rng, 2000), hemisphere(rng, 2000)
    wi[0], wo[0] = [0.6, 0.0, 0.8], [-0.6, 0.0, 0.8]  # h = n exactly
    g = Geometry.from_vectors(wi, wo)
    (hx, hy, hz), (dx, dy, dz) = rusinkiewicz_vectors(NUMPY, g.wi, g.h)
    th, _, td, pd = half_diff_from_vectors(wi, wo)
    np.testing.assert_allclose(hx, np.sin(th), atol=1e-12)
    np.testing.assert_allclose(hy, 0.0, atol=0)
    np.testing.assert_allclose(hz, np.cos(th), atol=1e-12)
    np.testing.assert_allclose(dx, np.sin(td) * np.cos(pd), atol=1e-9)
    np.testing.assert_allclose(dy, np.sin(td) * np.sin(pd), atol=1e-9)
    np.testing.assert_allclose(dz, np.cos(td), atol=1e-9)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_forward_pass_matches_independent_implementation(name, rng):
    wi, wo = hemisphere(rng, 500, 0.01), hemisphere(rng, 500, 0.01)
    got = load_material(f"nbrdf:{name}").evaluate(wi, wo)
    np.testing.assert_allclose(
        got, reference_forward(nbrdf_path(name), wi, wo), rtol=1e-9, atol=1e-12
    )
    assert np.all(got >= 0)


@pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend not available")
@pytest.mark.parametrize("name", ["blue-metallic-paint", "cc-ibiza-sunset", "spectralon"])
def test_drjit_matches_numpy(name, rng):
    from drjit.llvm import Float

    from gonio.backend import drjit_ops

    model = load_neural_brdf(name)
    wi, wo = hemisphere(rng, 3000), hemisphere(rng, 3000)
    ref = model.evaluate(wi, wo)
    ops = drjit_ops()
    g = Geometry.from_components(
        ops, [Float(wi[:, k]) for k in range(3)], [Float(wo[:, k]) for k in range(3)]
    )
    out = np.stack([np.array(c, dtype=np.float64) for c in model.fr(ops, g, {})], axis=-1)
    rel = np.abs(out - ref) / np.maximum(ref, 1e-30)
    big = ref > 1e-2  # float32: relative 1e-5 typical, a few 1e-5 at worst
    assert np.median(rel[big]) < 2e-5 and rel[big].max() < 1e-4
    assert np.abs(out - ref)[~big].max() < 1e-5


# ------------------------------------------------------------------ published values
def test_manifest_cross_check_blue_metallic_paint():
    """MANIFEST: at theta_i = theta_r = 45 deg in-plane, fr ~ (0.188, 0.189, 0.462).

    At the mirror direction h = n and phi_d has no meaning; the network varies by ~1.5 % with
    phi_d there (the MANIFEST value is phi_d = 90 deg, i.e. the plane of incidence along y).
    """
    mat = load_material("nbrdf:blue-metallic-paint")
    wi, wo = in_plane_vectors([45.0], [45.0])
    np.testing.assert_allclose(mat.evaluate(wi, wo)[0], [0.188, 0.189, 0.462], rtol=0.03)
    s = np.sin(np.pi / 4)
    yz = mat.evaluate([[0.0, s, s]], [[0.0, -s, s]])[0]
    np.testing.assert_allclose(yz, [0.188, 0.189, 0.462], rtol=3e-3)


def _abc(name: str) -> dict:
    import csv

    with open(fits_path("merl_abc_lowetal2012")) as fh:
        row = next(r for r in csv.DictReader(fh) if r["material"] == name)
    f = {k: float(v) for k, v in row.items() if k != "material"}
    return {
        "kd": [f["kd_r"], f["kd_g"], f["kd_b"]],
        "A": [f["A_r"], f["A_g"], f["A_b"]],
        "B": f["B"],
        "C": f["C"],
        "eta": f["ior"],
    }


def _log_ratio_vs_abc(net: str, fit: str) -> np.ndarray:
    ti, tr = np.meshgrid([0, 10, 20, 30, 40, 50, 60], np.arange(-80, 80.1, 2.0))
    wi, wo = in_plane_vectors(ti.ravel(), tr.ravel())
    nn = load_material(f"nbrdf:{net}").evaluate(wi, wo)
    abc = Material(get_model("abc"), _abc(fit)).evaluate(wi, wo)
    return np.abs(np.log(nn / abc))


def test_abc_fit_agrees_with_network_to_a_fit_error():
    p = _abc("blue-metallic-paint")  # the MANIFEST's published values
    np.testing.assert_allclose(p["A"], [0.495104, 0.469843, 1.097868])
    lr = _log_ratio_vs_abc("blue-metallic-paint", "blue-metallic-paint")
    assert np.all(np.median(lr, axis=0) < np.log(1.45))  # measured 0.16, 0.17, 0.30
    assert lr.max() < np.log(3.0)  # measured 0.78 (off-peak, small values)
    wi, wo = in_plane_vectors([45.0], [45.0])
    abc = Material(get_model("abc"), p).evaluate(wi, wo)[0]
    np.testing.assert_allclose(abc, [0.200, 0.189, 0.444], rtol=5e-3)  # MANIFEST


def test_abc_comparison_can_fail():
    """Control: the same comparison against another material's fit is off by a factor."""
    lr = _log_ratio_vs_abc("blue-metallic-paint", "gold-metallic-paint")
    assert np.median(lr) > np.log(2.0)


# ------------------------------------------------------------------ reciprocity and scale
@pytest.mark.parametrize(
    "name,median_bound",
    [
        ("blue-metallic-paint", 0.06),
        ("gold-metallic-paint", 0.09),
        ("pearl-paint", 0.02),
        ("paper-white", 0.03),
        ("spectralon", 0.035),
        ("cc-ibiza-sunset", 0.2),
        ("irid-flake-paint1", 0.25),
    ],
)
def test_reciprocity_measured(name, median_bound):
    """|f(wi,wo) - f(wo,wi)| / mean; measured medians in data/nbrdf/PROVENANCE.md."""
    rng = np.random.default_rng(1)
    wi, wo = hemisphere(rng, 5000, 0.1), hemisphere(rng, 5000, 0.1)
    mat = load_material(f"nbrdf:{name}")
    f1, f2 = mat.evaluate(wi, wo), mat.evaluate(wo, wi)
    rel = np.abs(f1 - f2) / (0.5 * (f1 + f2) + 1e-6)
    assert np.median(rel) < median_bound
    if name in MERL_NETS:  # MERL data are reciprocal by construction: the nets nearly so
        assert np.median(rel) < 0.07


def _albedo(name: str, theta_i: float, n: int = 100_000) -> np.ndarray:
    """Directional albedo by cosine-weighted Monte Carlo: pi * mean(fr)."""
    rng = np.random.default_rng(7)
    u1, u2 = rng.random(n), rng.random(n)
    r = np.sqrt(u1)
    wo = np.stack([r * np.cos(2 * np.pi * u2), r * np.sin(2 * np.pi * u2), np.sqrt(1 - u1)], -1)
    t = np.radians(theta_i)
    wi = np.broadcast_to([np.sin(t), 0.0, np.cos(t)], wo.shape)
    return np.pi * load_material(f"nbrdf:{name}").evaluate(wi, wo).mean(axis=0)


def test_rgl_scale_is_absolute():
    """Spectralon (a ~99 % Lambertian reflector) must give albedo ~0.96-0.99, fr ~ rho/pi."""
    alb = _albedo("spectralon", 10.0)
    assert np.all((alb > 0.92) & (alb < 1.01))
    wi, wo = in_plane_vectors([10.0], [-20.0])
    fr = load_material("nbrdf:spectralon").evaluate(wi, wo)[0]
    np.testing.assert_allclose(fr, alb / np.pi, rtol=0.05)
    paper = load_material("nbrdf:paper-white").evaluate(wi, wo)[0]
    assert np.all((paper > 0.24) & (paper < 0.34))
    # MERL networks keep MERL's own (lower) scale: a metallic paint is far from a white
    assert np.all(_albedo("blue-metallic-paint", 10.0) < 0.2)
