"""Thin-film model (Eqs. TF.1-TF.7) against an independent transfer-matrix computation.

The reference is the ``tmm`` package (Byrnes; coherent transfer matrices, a different
algorithm from the Airy series of the model) integrated to linear sRGB by colour-science's
``sd_to_XYZ`` (a different spectral integration from the model's tabulated transform).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from gonio.backend import NUMPY
from gonio.fit import fit
from gonio.material import Material, sample_material
from gonio.models import Geometry, get_model, thin_film
from gonio.models.terms import fresnel_dielectric, ggx_distribution, smith_ggx_g2
from gonio.models.thin_film import film_reflectance, film_table, thin_film_mapping

tmm = pytest.importorskip("tmm")
colour = pytest.importorskip("colour")
pytestmark = pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")


def tmm_rgb(
    theta_deg: float, d: float, eta_film: float, eta: float, kappa: float, step_nm: float = 1.0
) -> np.ndarray:
    """Unpolarised film reflectance by tmm, integrated to linear sRGB (D65) by colour."""
    lam = np.arange(380.0, 780.0 + step_nm / 2, step_nm)
    n = [1.0, eta_film, eta + 1j * kappa]
    th = np.radians(theta_deg)
    r = [0.5 * sum(tmm.coh_tmm(p, n, [np.inf, d, np.inf], th, lv)["R"] for p in "sp") for lv in lam]
    sd = colour.SpectralDistribution(dict(zip(lam, r, strict=True)))
    xyz = colour.sd_to_XYZ(
        sd, colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"], colour.SDS_ILLUMINANTS["D65"]
    )
    return np.asarray(colour.XYZ_to_RGB(xyz / 100.0, "sRGB", apply_cctf_encoding=False))


# (theta deg, d nm, eta_film, eta, kappa): dielectric and conductor bases, thin to thick films
CASES = [
    (0.0, 300.0, 1.5, 1.2, 0.0),
    (45.0, 300.0, 1.5, 1.2, 0.0),
    (30.0, 120.0, 2.2, 1.5, 0.0),  # film index above the base's
    (70.0, 500.0, 1.33, 0.2, 3.0),  # silver-like base
    (60.0, 800.0, 1.8, 2.5, 1.0),
    (80.0, 250.0, 1.45, 1.2, 3.0),
]


@pytest.mark.parametrize("case", CASES, ids=[f"th{c[0]:g}-d{c[1]:g}-k{c[4]:g}" for c in CASES])
def test_film_reflectance_equals_transfer_matrix(case: tuple[float, ...]) -> None:
    theta, *film = case
    got = np.array(film_reflectance(NUMPY, np.cos(np.radians(theta)), *film))
    np.testing.assert_allclose(got, tmm_rgb(theta, *film), atol=1e-3)


def test_reference_can_tell_a_wrong_thickness() -> None:
    """The tolerance above resolves a 5 nm change of thickness (the recovery target)."""
    a = np.array(film_reflectance(NUMPY, 1.0, 300.0, 1.5, 1.2, 0.0))
    b = np.array(film_reflectance(NUMPY, 1.0, 305.0, 1.5, 1.2, 0.0))
    assert np.abs(a - b).max() > 5e-3


@pytest.mark.parametrize("eta", [1.3, 1.8, 3.0])
def test_invisible_film_is_the_bare_fresnel(eta: float) -> None:
    """eta_film = 1: the film is air; F = Fresnel Eq. 6 of the base, the same in every channel."""
    cos = np.linspace(0.02, 1.0, 200)
    got = np.stack(film_reflectance(NUMPY, cos, 400.0, 1.0, eta, 0.0), -1)
    white = film_table()[0, :3]
    np.testing.assert_allclose(got, fresnel_dielectric(NUMPY, cos, eta)[:, None] * white, atol=1e-9)
    np.testing.assert_allclose(white, 1.0, atol=2e-3)  # D65 is white in linear sRGB


def test_hue_changes_with_angle() -> None:
    model = get_model("thin_film")
    q = {
        "kd": [0.0] * 3,
        "ks": [1.0] * 3,
        "alpha": 0.2,
        "d": 350.0,
        "eta_film": 1.45,
        "eta": 1.2,
        "kappa": 3.0,
    }
    th = np.radians(np.array([0.0, 40.0, 70.0]))
    v = np.stack([np.sin(th), 0 * th, np.cos(th)], -1)
    f = model.evaluate(v, v * [-1, -1, 1], q)  # mirror pairs: v.h = cos theta
    chroma = f / f.sum(axis=1, keepdims=True)
    assert np.ptp(chroma, axis=0).max() > 0.05


def test_mapping_is_one_to_one() -> None:
    p = {"d": 420.0, "eta_film": 1.33, "eta": 1.5, "kappa": 0.0}
    m = thin_film_mapping(p)
    ir = m["khr_materials_iridescence"]
    assert ir["iridescenceThicknessMaximum"] == ir["iridescenceThicknessMinimum"] == 420.0
    assert ir["iridescenceIor"] == 1.33 and m["openpbr"]["thin_film_thickness"] == 0.42
    assert m["base"]["metallic"] == 0.0 and m["base"]["ior"] == 1.5
    metal = thin_film_mapping(dict(p, eta=0.2, kappa=3.0))["base"]
    assert metal["metallic"] == 1.0
    assert metal["f0"] == pytest.approx(((0.2 - 1) ** 2 + 9) / ((1.2) ** 2 + 9))


#: the recovery tests' film: 320 nm of index 1.45 on a silver-like base, GGX alpha 0.15
FILM_TRUTH = {
    "kd": [0.02, 0.03, 0.05],
    "ks": [1.0] * 3,
    "alpha": 0.15,
    "d": 320.0,
    "eta_film": 1.45,
    "eta": 1.2,
    "kappa": 3.0,
}


def film_table_of(model: str, truth: dict, reflectance, noise: float, check: float | None = None):
    """In-plane table (2 deg steps) of ``kd / pi + GGX D G2 / (4 cos cos) * reflectance(theta_d
    in deg)`` (linear sRGB; the reference's film, not the model's series) with relative noise
    (seed 0), on ``model``'s sampled directions; ``check``: first assert that ``model`` at
    ``truth`` is this reference within ``check`` of its peak."""
    table = sample_material(Material(get_model(model), truth), step=2.0)
    g = Geometry.from_vectors(table.wi, table.wo)
    a = truth["alpha"]
    shape = (
        ggx_distribution(NUMPY, g.cos_h, g.sin2_h, a)
        * smith_ggx_g2(NUMPY, g.cos_i, g.cos_o, a)
        / (4.0 * np.maximum(g.cos_i * g.cos_o, 1e-12))
    )
    fr = np.asarray(truth["kd"]) / np.pi + shape[:, None] * reflectance(
        np.degrees(np.arccos(g.cos_d))
    )
    if check is not None:
        assert np.abs(fr - table.rgb).max() < check * fr.max()
    fr *= 1.0 + noise * np.random.default_rng(0).standard_normal(fr.shape)
    return table.with_rgb(fr)


def test_fit_recovers_a_transfer_matrix_film_from_its_in_plane_table() -> None:
    """Done-means: thickness within 5 nm and eta_film within 0.02, from 2 %-noise in-plane data.

    The table is GGX D G2 / (4 cos cos) times the tmm reflectance at v.h (tmm on a 3 deg grid
    of theta_d, cubic spline; 5 nm spectral step), not the model's own Airy series.
    """
    truth = FILM_TRUTH
    grid = np.arange(0.0, 91.0, 3.0)
    film = [truth[k] for k in ("d", "eta_film", "eta", "kappa")]
    spline = CubicSpline(grid, [tmm_rgb(t, *film, step_nm=5.0) for t in grid], axis=0)
    table = film_table_of("thin_film", truth, spline, 0.02)
    got = fit(table, "thin_film", "m2", "hybrid", seed=1).material.params
    print(f"\nd {truth['d']} -> {got['d']:.1f} nm, eta_film {truth['eta_film']} -> ", end="")
    print(f"{got['eta_film']:.3f}")
    assert abs(got["d"] - truth["d"]) < 5.0, got
    assert abs(got["eta_film"] - truth["eta_film"]) < 0.02, got


def exact_airy_rgb(cos1, d, eta_film, eta, kappa) -> np.ndarray:
    """Eq. TF.2 per wavelength (the closed form: the whole series), 1 nm trapezoid rule with the
    model's channel responses: what TF.4-TF.7 approximate, without table or truncation."""
    lam, s = thin_film.channel_sensitivities()
    w = np.ones(lam.size)
    w[[0, -1]] = 0.5
    col = [np.asarray(a, dtype=np.float64)[:, None] for a in (cos1, d, eta_film, eta, kappa)]
    cos2, *pols = thin_film._interfaces(NUMPY, col[0], col[2], col[3], col[4])
    e = np.exp(2j * np.pi * 2.0 * col[2] * col[1] * cos2 / lam[None, :])
    R = 0.0
    for r12, (re23, im23) in pols:
        r23 = re23 + 1j * im23
        R = R + 0.5 * np.abs(r12 + r23 * e) ** 2 / np.abs(1.0 + r12 * r23 * e) ** 2
    return (R * w) @ s


def _random_films(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    conductor = rng.random(n) < 0.5
    return (
        rng.uniform(np.cos(np.radians(89.0)), 1.0, n),
        rng.uniform(10.0, 1000.0, n),
        rng.uniform(1.0, 2.5, n),
        rng.uniform(1.0, 4.0, n),
        rng.uniform(0.0, 8.0, n) * conductor,
    )


def _abs_q(films: tuple[np.ndarray, ...]) -> np.ndarray:
    """max over s, p of |q| = |r12 r23|."""
    cos1, _, eta_f, eta, kappa = films
    _, *pols = thin_film._interfaces(NUMPY, cos1, eta_f, eta, kappa)
    return np.max([np.abs(r12) * np.hypot(*r23) for r12, r23 in pols], axis=0)


def test_interpolation_bound_holds_and_is_not_vacuous() -> None:
    """Eq. TF.6: the lerp of the table is within its bound of the directly integrated G_c."""
    L = np.random.default_rng(3).uniform(0.0, thin_film._L_MAX, 4000)
    err = np.abs(np.stack(thin_film.film_transform(NUMPY, L), -1) - thin_film._transform(L))
    bound = thin_film.interpolation_bound()
    assert err.max() <= bound and bound < 1e-4
    assert err.max() > bound / 20  # the bound is not loose by orders of magnitude


def test_truncation_bound_holds_against_the_full_series() -> None:
    """Eq. TF.7: wherever the series stops before its cap (|q| < 0.43: 12 orders always suffice
    there), model - exact <= TAIL_TOL + the table's error TF.6 summed over the orders used; and
    the test can fail: with the series cut at 2 orders the same lanes miss by far more."""
    films = _random_films(1500, seed=7)
    q = _abs_q(films)
    keep = q < 0.43
    films = tuple(a[keep] for a in films)
    exact = exact_airy_rgb(*films)
    got = np.stack(film_reflectance(NUMPY, *films), -1)
    table_err = thin_film.interpolation_bound() * 2.0 * q[keep] / (1.0 - q[keep])
    assert np.all(np.abs(got - exact).max(axis=1) <= thin_film.TAIL_TOL + table_err)
    assert np.abs(got - exact).max() > 1e-6  # a real comparison, not the same numbers
    orders = thin_film.ORDERS
    try:
        thin_film.ORDERS = 2
        cut = np.stack(film_reflectance(NUMPY, *films), -1)
    finally:
        thin_film.ORDERS = orders
    assert np.abs(cut - exact).max() > 10 * thin_film.TAIL_TOL


def check_fast_path(reflectance, films: tuple[np.ndarray, ...], atol: float) -> None:
    """``reflectance`` on Dr.Jit float32 (the fitter's and the plugin's path) against numpy
    float64, on the same films."""
    from gonio.backend import drjit_ops, has_llvm

    if not has_llvm():
        pytest.skip("no LLVM backend")
    from drjit.llvm.ad import Float

    ref = np.stack(reflectance(NUMPY, *films), -1)
    out = reflectance(drjit_ops(), *[Float(a) for a in films])
    np.testing.assert_allclose(np.stack([o.numpy() for o in out], -1), ref, atol=atol)


def test_fast_path_equals_the_numpy_reference() -> None:
    """Dr.Jit float32 within 2e-5 of numpy float64."""
    check_fast_path(film_reflectance, _random_films(3000, seed=11), 2e-5)


def test_film_orders_are_the_orders_the_loop_sums() -> None:
    """Lanes that stop after ``m`` orders give the same reflectance with the series capped at
    ``m`` orders and a different one capped at ``m - 1``; an invisible film needs 1 order."""
    films = _random_films(600, seed=5)
    m = np.asarray(thin_film.film_orders(NUMPY, *films))
    assert m.min() >= 1 and m.max() <= thin_film.ORDERS and np.ptp(m) >= 4
    full = np.stack(film_reflectance(NUMPY, *films), -1)
    orders = thin_film.ORDERS
    for k in (2, 3, 4):
        lanes = m == k
        assert lanes.sum() >= 10
        try:
            thin_film.ORDERS = k
            at_k = np.stack(film_reflectance(NUMPY, *films), -1)
            thin_film.ORDERS = k - 1
            below = np.stack(film_reflectance(NUMPY, *films), -1)
        finally:
            thin_film.ORDERS = orders
        assert np.array_equal(at_k[lanes], full[lanes])
        assert np.all(np.abs(below[lanes] - full[lanes]).max(axis=1) > 0)
    invisible = (films[0], films[1], np.ones_like(films[2]), films[3], films[4])
    assert np.all(np.asarray(thin_film.film_orders(NUMPY, *invisible)) == 1)


def test_population_key_is_the_mean_number_of_orders() -> None:
    """``ThinFilmGGX.population_order_key``: per individual, the mean of ``film_orders`` on
    the reference samples' ``cos theta_d``; thick films on a dielectric need fewer orders
    than thin films on a conductor."""
    model = get_model("thin_film")
    deg = np.radians([0.0, 30.0, 60.0, 80.0])
    wi = np.stack([np.sin(deg), 0 * deg, np.cos(deg)], -1)
    wo = wi * [-1.0, 1.0, 1.0]  # mirror directions: theta_d = theta
    g = Geometry.from_vectors(wi, wo)
    base = model.default_params()
    thick = model.pack({**base, "d": 900.0, "eta_film": 1.6, "eta": 1.5, "kappa": 0.0})
    thin = model.pack({**base, "d": 60.0, "eta_film": 2.2, "eta": 1.5, "kappa": 6.0})
    key = model.population_order_key(np.stack([thick, thin]), g)
    for x, k in zip((thick, thin), key, strict=True):
        q = model.unpack(x)
        m = thin_film.film_orders(NUMPY, np.cos(deg), q["d"], q["eta_film"], q["eta"], q["kappa"])
        assert k == pytest.approx(np.mean(m))
    assert key[0] < key[1]


def test_out_of_gamut_film_channels_are_clipped_to_zero() -> None:
    """Eq. TF.1 clips F_c at 0: the transfer-matrix reference (tmm, colour-science) puts this
    film's red outside linear sRGB's gamut, and fr stays >= 0 there and over random films."""
    film = (500.0, 1.8, 1.2, 0.0)
    ref = tmm_rgb(0.0, *film)
    assert ref[0] < -0.01 < 0.05 < min(ref[1], ref[2])  # red out of gamut, the others not
    model = get_model("thin_film")
    p = {"kd": [0.0] * 3, "ks": [1.0] * 3, "alpha": 0.2, "d": film[0], "eta_film": film[1],
         "eta": film[2], "kappa": film[3]}  # fmt: skip
    n = np.array([[0.0, 0.0, 1.0]])
    fr = model.evaluate(n, n, p)[0]
    alpha2 = 0.2**2
    shape = 1.0 / (np.pi * alpha2) / 4.0  # D(normal) G2 / (4 cos cos) at normal, G2 = 1
    assert fr[0] == 0.0
    np.testing.assert_allclose(fr[1:], shape * ref[1:], rtol=2e-3)
    rng = np.random.default_rng(5)
    X = rng.uniform(*np.array([(p_.lower, p_.upper) for p_ in model.parameters]).T, (300, 7))
    negative = 0
    for x in X:
        q = dict(model.unpack(np.r_[np.zeros(3), np.ones(3), x[2:]]))
        F = np.array(film_reflectance(NUMPY, 1.0, q["d"], q["eta_film"], q["eta"], q["kappa"]))
        negative += bool((F < 0).any())
        assert (model.evaluate(n, n, q) >= 0).all()
    assert negative >= 5  # the clip is exercised, not vacuous
