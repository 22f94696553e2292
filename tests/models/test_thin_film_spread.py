"""Thin film with a thickness spread (Eqs. TS.1-TS.4) against independent computations.

References: ``tmm`` (transfer matrices) averaged over thickness by Gauss-Legendre quadrature;
the unspread series TF.4 averaged the same way (a second implementation of the average, not
the J-table difference TS.2); the closed-form incoherent limit; the exact per-wavelength Airy
formula TF.2 for the in-plane tables of the recovery test.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from gonio.backend import NUMPY, has_llvm
from gonio.color.multiangle import compare_colors, material_colors
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.material import Material
from gonio.models import get_model
from gonio.models import thin_film as tf
from gonio.models.thin_film_spread import (
    MIN_SPREAD,
    film_reflectance_spread,
    hermite_bound,
    spread_mapping,
    spread_table,
)

from .test_thin_film import (
    FILM_TRUTH,
    check_fast_path,
    exact_airy_rgb,
    film_table_of,
    tmm_rgb,
)
from .test_thin_film import _random_films as unspread_films

tmm = pytest.importorskip("tmm")
colour = pytest.importorskip("colour")
pytestmark = pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")


def _thickness_average(func, d: float, spread: float, nodes: int) -> np.ndarray:
    """``1 / (2 w d) int func(d') dd'`` over ``d (1 -+ w)`` by Gauss-Legendre quadrature."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    return sum(
        0.5 * wk * np.asarray(func(d * (1.0 + spread * xk))) for xk, wk in zip(x, w, strict=True)
    )


# (theta deg, d nm, eta_film, eta, kappa, spread)
CASES = [
    (0.0, 300.0, 1.5, 1.2, 0.0, 0.1),
    (50.0, 450.0, 1.33, 0.2, 3.0, 0.3),  # silver-like base
    (30.0, 700.0, 1.8, 2.5, 1.0, 0.05),
]


@pytest.mark.parametrize("case", CASES, ids=[f"th{c[0]:g}-d{c[1]:g}-w{c[5]:g}" for c in CASES])
def test_spread_reflectance_equals_a_thickness_average_of_tmm(case: tuple[float, ...]) -> None:
    theta, d, eta_f, eta, kappa, spread = case
    ref = _thickness_average(
        lambda dd: tmm_rgb(theta, dd, eta_f, eta, kappa, step_nm=5.0), d, spread, 24
    )
    got = film_reflectance_spread(NUMPY, np.cos(np.radians(theta)), d, eta_f, eta, kappa, spread)
    np.testing.assert_allclose(np.array(got), ref, atol=1e-3)
    bare = np.array(tf.film_reflectance(NUMPY, np.cos(np.radians(theta)), d, eta_f, eta, kappa))
    assert np.abs(bare - ref).max() > 5e-3  # the check tells a spread film from an unspread one


def _random_films(n: int, seed: int) -> tuple[np.ndarray, ...]:
    """:mod:`test_thin_film`'s random films with a spread each."""
    spread = np.random.default_rng(seed + 1000).uniform(MIN_SPREAD, 0.5, n)
    return (*unspread_films(n, seed), spread)


def test_spread_equals_the_thickness_average_of_the_unspread_series() -> None:
    """Eqs. TS.2-TS.4 (differences of the Hermite-read J table) against Eq. TF.4 evaluated at
    200 thicknesses and averaged: within the two series' truncation (1e-4 each)."""
    *film, spread = _random_films(400, seed=5)
    cos1, d, rest = film[0], film[1], film[2:]
    x, w = np.polynomial.legendre.leggauss(200)
    ref = sum(
        0.5 * wk * np.stack(tf.film_reflectance(NUMPY, cos1, d * (1 + spread * xk), *rest), -1)
        for xk, wk in zip(x, w, strict=True)
    )
    got = np.stack(film_reflectance_spread(NUMPY, *film, spread), -1)
    np.testing.assert_allclose(got, ref, atol=2e-4)


def test_the_smallest_spread_is_the_unspread_film_and_a_wide_one_is_not() -> None:
    film = _random_films(400, seed=6)[:5]
    bare = np.stack(tf.film_reflectance(NUMPY, *film), -1)
    least = np.stack(film_reflectance_spread(NUMPY, *film, MIN_SPREAD), -1)
    wide = np.stack(film_reflectance_spread(NUMPY, *film, 0.2), -1)
    assert np.abs(least - bare).max() < 1e-3
    assert np.abs(wide - bare).max() > 0.05


def _incoherent(cos1, eta_f, eta, kappa) -> np.ndarray:
    """The intensity sum of the film's reflections (no interference), per polarisation
    ``R12 + (1 - R12)^2 R23 / (1 - R12 R23)``, averaged: the wide-spread limit."""
    _, *pols = tf._interfaces(NUMPY, cos1, eta_f, eta, kappa)
    r = 0.0
    for r12, (re23, im23) in pols:
        R12, R23 = r12**2, re23**2 + im23**2
        r = r + 0.5 * (R12 + (1 - R12) ** 2 * R23 / (1 - R12 * R23))
    return np.asarray(r)[..., None] * tf.film_table()[0, :3]


def test_a_wide_spread_tends_to_the_incoherent_sum() -> None:
    """Averaging over many fringes cancels every interference order (TF.3 without its sum)."""
    cos1 = np.linspace(0.2, 1.0, 30)
    args = (800.0, 1.6, 1.5, 0.0)
    limit = _incoherent(cos1, *args[1:])
    narrow = np.stack(film_reflectance_spread(NUMPY, cos1, *args, 0.02), -1)
    wide = np.stack(film_reflectance_spread(NUMPY, cos1, *args, 0.5), -1)
    assert np.abs(wide - limit).max() < 2e-3
    assert np.abs(narrow - limit).max() > 10 * np.abs(wide - limit).max()


def test_hermite_bound_holds_and_is_not_vacuous() -> None:
    """Eq. TS.4: Hermite values between the table's rows against ``K_c`` integrated there;
    linear interpolation of the same rows misses by far more."""
    from gonio.models.thin_film_spread import _k_at, _k_transforms

    x = np.linspace(0.0, 20000.0, 997) + 1.3  # off the 4 nm rows
    got = np.stack(_k_at(NUMPY, x)[0], -1)
    ref = _k_transforms(x)[0]
    err = np.abs(got - ref).max()
    assert err <= hermite_bound() + 1e-10, err
    rows = spread_table()
    t = (x + 8.0) / 4.0
    i = np.floor(t).astype(int)
    lerp = rows[i, :6] + (t - i)[:, None] * rows[i, 6:12]
    assert np.abs(lerp - ref).max() > 100 * hermite_bound()


def test_fast_path_equals_the_numpy_reference() -> None:
    """Dr.Jit float32 within 2e-5 of numpy float64."""
    check_fast_path(film_reflectance_spread, _random_films(3000, seed=11), 2e-5)


TRUTH = {**FILM_TRUTH, "spread": 0.15}  # thin_film's recovery film, +-15 % thick


def _reference_table(truth: dict, noise: float):
    """In-plane table (2 deg steps) of GGX D G2 / (4 cos cos) times the exact Airy formula
    TF.2 averaged over 64 thicknesses (a spline over theta_d), with relative noise."""
    grid = np.arange(0.0, 90.5, 1.0)
    cos = np.cos(np.radians(grid))
    film = [np.full_like(cos, truth[k]) for k in ("eta_film", "eta", "kappa")]
    spread = _thickness_average(
        lambda dd: exact_airy_rgb(cos, np.full_like(cos, dd), *film),
        truth["d"],
        truth["spread"],
        64,
    )
    spline = CubicSpline(grid, spread, axis=0)
    return film_table_of("thin_film_spread", truth, spline, noise, check=1e-4)


def test_fit_recovers_a_spread_film_from_its_noise_free_in_plane_table() -> None:
    got = fit(_reference_table(TRUTH, 0.0), "thin_film_spread", "m2", "hybrid", seed=1)
    p = got.material.params
    assert abs(p["d"] - TRUTH["d"]) < 1.0 and abs(p["eta_film"] - TRUTH["eta_film"]) < 0.005, p
    assert abs(p["spread"] - TRUTH["spread"]) < 0.005, p


def test_with_noise_the_spread_model_fits_better_but_the_colours_are_the_datas_limit() -> None:
    """2 % noise, spread +-30 %. Every spread fit (seeds 1-3) costs less than the unspread
    model's best: the data tell a spread film from a single one. But the seeds end in minima
    within 1 % of each other's cost at thicknesses over 100 nm apart (d and eta_film trade
    along a ridge; noise-free they are recovered, above), whose worst E2194 ΔE00 differ by
    more than 1: the in-plane table at this noise pins the colours only that well. The
    lowest-cost fit holds them within ΔE00 mean 1, max 2.5 (the figures: ``pytest -s``)."""
    truth = dict(TRUTH, spread=0.3)
    table = _reference_table(truth, 0.02)
    colors = material_colors(Material(get_model("thin_film_spread"), truth))
    fits = {
        name: [fit(table, name, "m2", "hybrid", seed=s) for s in (1, 2, 3)]
        for name in ("thin_film_spread", "thin_film")
    }
    spread = fits["thin_film_spread"]
    assert max(r.fun for r in spread) < min(r.fun for r in fits["thin_film"])
    de = {
        name: [compare_colors(colors, material_colors(r.material)).summary() for r in rs]
        for name, rs in fits.items()
    }
    for name, rs in fits.items():
        k = int(np.argmin([r.fun for r in rs]))
        print(f"{name}: lowest-cost seed {k + 1}, E2194 ΔE00 mean / max "
              f"{de[name][k]['dE00_mean']:.2f} / {de[name][k]['dE00_max']:.2f}")  # fmt: skip
    costs, d = [r.fun for r in spread], [r.params["d"] for r in spread]
    # within 1 % on the Dr.Jit LLVM path, 1.1 % on numpy float64 (GONIO_NO_LLVM=1)
    assert max(costs) < 1.02 * min(costs) and max(d) - min(d) > 100.0, (costs, d)
    worst = [s["dE00_max"] for s in de["thin_film_spread"]]
    print(f"the seeds' worst ΔE00: {', '.join(f'{w:.2f}' for w in worst)}")
    assert max(worst) - min(worst) > 0.5, worst  # 1.51 on the LLVM path, 0.85 on numpy
    best = de["thin_film_spread"][int(np.argmin(costs))]
    assert best["dE00_mean"] < 1.0 and best["dE00_max"] < 2.5, best


def test_mapping_gives_the_mean_film_and_the_spread_as_glTF_range() -> None:
    m = spread_mapping(dict(TRUTH, d=400.0, spread=0.25))
    assert m["khr_materials_iridescence"]["iridescenceThicknessMaximum"] == 400.0
    assert m["openpbr"]["thin_film_thickness"] == 0.4
    rng = m["khr_materials_iridescence_spread"]
    assert (rng["iridescenceThicknessMinimum"], rng["iridescenceThicknessMaximum"]) == (
        300.0,
        500.0,
    )
    assert any("spread" in n for n in m["notes"])


@pytest.mark.parametrize("spread", [0.001, 0.6, 1.5])
def test_a_spread_outside_what_the_model_holds_is_refused(spread: float) -> None:
    """Below 0.5 % (thin_film's) and above 50 % (past the J table; at 100 % thicknesses turn
    negative): refused by name, in a material and in fit bounds."""
    with pytest.raises(GonioError, match="spread"):
        Material(get_model("thin_film_spread"), dict(TRUTH, spread=spread))
    lo, hi = sorted((spread, 0.1))
    with pytest.raises(GonioError, match="spread"):
        fit(_reference_table(TRUTH, 0.0), "thin_film_spread", bounds={"spread": (lo, hi)})


def test_the_spread_film_never_fits_worse_than_the_film_it_holds(monkeypatch) -> None:
    """``gonio.fit.nested``: on the GCMS example (a red -> green ink no thin film made) the
    spread model's own search ends in a worse basin than ``thin_film``'s (M2 6.275e-2 against
    5.90e-2, measured 2026-12-24); the second start from ``thin_film``'s fit is kept, and is
    below it (5.63e-2)."""
    from pathlib import Path

    from gonio.models.thin_film_spread import ThinFilmSpreadGGX
    from gonio.sources.spectral import read_gcms_csv

    gcms = Path(__file__).resolve().parents[2] / "examples" / "gcms_example.csv"
    table = read_gcms_csv(gcms).to_rgb(illuminant="D65", space="srgb")
    film = fit(table, "thin_film", "m2", "hybrid", seed=1, uncertainty=False)
    both = fit(table, "thin_film_spread", "m2", "hybrid", seed=1, uncertainty=False)
    record = both.material.provenance["nested_start"]
    assert record["model"] == "thin_film" and record["kept"], record
    assert both.fun <= film.fun * (1.0 + 1e-9) and record["model_cost"] == film.fun
    if not has_llvm():  # numpy float64's own search took another path: 5.63e-2 by itself
        pytest.skip("the own search's worse basin is the Dr.Jit LLVM path's (the default)")
    monkeypatch.setattr(ThinFilmSpreadGGX, "nested_start", None)
    alone = fit(table, "thin_film_spread", "m2", "hybrid", seed=1, uncertainty=False)
    print(f"GCMS M2: thin_film {film.fun:.4g}, spread alone {alone.fun:.4g}, with the start "
          f"{both.fun:.4g}")  # fmt: skip
    assert alone.fun > film.fun and "nested_start" not in alone.material.provenance


def test_the_nested_start_fits_the_same_captures() -> None:
    """With ``theta_l`` the film's fit behind the second start is on the same captures (its
    cost equals ``thin_film``'s own fit of that subset; it was fitted on every capture)."""
    table = _reference_table(dict(TRUTH, spread=0.3), 0.02)
    sub = [0.0, 20.0, 40.0]
    both = fit(table, "thin_film_spread", "m2", "hybrid", seed=1, theta_l=sub, uncertainty=False)
    film = fit(table, "thin_film", "m2", "hybrid", seed=1, theta_l=sub, uncertainty=False)
    assert both.material.provenance["nested_start"]["model_cost"] == film.fun
    assert (
        both.material.provenance["n_samples"] == film.material.provenance["n_samples"] < len(table)
    )
