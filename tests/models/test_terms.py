"""Shared micro-facet terms against independent derivations (Eqs. 4-6)."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.backend import NUMPY
from gonio.models.terms import (
    abc_distribution,
    beckmann_distribution,
    fresnel_dielectric,
    geometric_attenuation,
    ggx_distribution,
    smith_ggx_g2,
)


def fresnel_from_snell(cos_i: np.ndarray, eta: float) -> np.ndarray:
    """Second implementation: mean of s- and p-polarised reflectance via Snell's law."""
    sin_t = np.sqrt(1 - cos_i**2) / eta
    cos_t = np.sqrt(1 - sin_t**2)
    rs = ((cos_i - eta * cos_t) / (cos_i + eta * cos_t)) ** 2
    rp = ((eta * cos_i - cos_t) / (eta * cos_i + cos_t)) ** 2
    return 0.5 * (rs + rp)


class TestFresnel:
    @pytest.mark.parametrize("eta", [1.04, 1.5, 2.4, 9.02, 99.9])
    def test_equals_polarised_mean(self, eta: float) -> None:
        c = np.linspace(0.01, 1.0, 500)
        np.testing.assert_allclose(
            fresnel_dielectric(NUMPY, c, eta), fresnel_from_snell(c, eta), rtol=1e-10
        )

    def test_limits(self) -> None:
        eta = 1.5
        assert fresnel_dielectric(NUMPY, 1.0, eta) == pytest.approx(((eta - 1) / (eta + 1)) ** 2)
        assert fresnel_dielectric(NUMPY, 1e-9, eta) == pytest.approx(1.0, abs=1e-6)

    def test_bounded(self) -> None:
        c = np.linspace(0, 1, 101)[:, None]
        eta = np.geomspace(1.01, 100, 50)[None]
        f = fresnel_dielectric(NUMPY, c, eta)
        assert np.all((f >= 0) & (f <= 1 + 1e-12))


class TestGeometricAttenuation:
    def test_symmetric_and_unit_at_normal(self, rng: np.random.Generator) -> None:
        nh, nv, nl, vh = rng.uniform(0.01, 1, (4, 1000))
        np.testing.assert_array_equal(
            geometric_attenuation(NUMPY, nh, nv, nl, vh),
            geometric_attenuation(NUMPY, nh, nl, nv, vh),
        )
        assert geometric_attenuation(NUMPY, 1.0, 1.0, 1.0, 1.0) == 1.0

    def test_v_groove_value(self) -> None:
        # n.h = cos 10, n.v = cos 85, v.h = cos 70: 2 (n.h)(n.v)/(v.h) = 0.50 is the masking term
        nh, nv, nl, vh = np.cos(np.radians([10, 85, 60, 70]))
        expected = 2 * nh * nv / vh
        assert expected < 1
        assert geometric_attenuation(NUMPY, nh, nv, nl, vh) == pytest.approx(expected)


def hemisphere_integral_of_d(d_of_cos: callable, n: int = 400_000) -> float:
    """int D(cos th) cos th dw over the hemisphere, midpoint rule in u = cos th."""
    u = (np.arange(n) + 0.5) / n
    return float(2 * np.pi * np.sum(d_of_cos(u) * u) / n)


class TestDistributions:
    @pytest.mark.parametrize("m", [0.05, 0.2, 0.6])
    def test_beckmann_normalised(self, m: float) -> None:
        val = hemisphere_integral_of_d(lambda c: beckmann_distribution(NUMPY, c, 1 - c * c, m))
        assert val == pytest.approx(1.0, rel=1e-3)

    @pytest.mark.parametrize("a", [0.05, 0.2, 0.6])
    def test_ggx_normalised(self, a: float) -> None:
        val = hemisphere_integral_of_d(lambda c: ggx_distribution(NUMPY, c, 1 - c * c, a))
        assert val == pytest.approx(1.0, rel=1e-3)

    def test_abc_closed_form(self) -> None:
        c = np.cos(np.radians(np.linspace(0, 30, 31)))
        s = abc_distribution(NUMPY, 1 - c, 2.0, 100.0, 1.5)
        np.testing.assert_allclose(s, 2.0 / (1 + 100.0 * (1 - c)) ** 1.5, rtol=1e-12)
        assert abc_distribution(NUMPY, 0.0, 3.0, 1e6, 2.0) == 3.0

    def test_smith_g2_limits(self) -> None:
        assert smith_ggx_g2(NUMPY, 1.0, 1.0, 0.5) == pytest.approx(1.0)
        g = smith_ggx_g2(NUMPY, np.cos(np.radians(85)), 1.0, 0.5)
        assert 0 < g < 1


def test_attenuation_over_cosines_is_g_divided_by_the_cosines(rng: np.random.Generator) -> None:
    from gonio.models.terms import attenuation_over_cosines

    nh, nv, nl, vh = rng.uniform(0.01, 1, (4, 1000))
    np.testing.assert_allclose(
        attenuation_over_cosines(NUMPY, nh, nv, nl, vh),
        geometric_attenuation(NUMPY, nh, nv, nl, vh) / (nl * nv),
        rtol=1e-12,
    )


def test_smith_ggx_without_tangents_equals_the_lambda_form() -> None:
    """``G2 = 2 (n.l)(n.v) / ((n.v) S_l + (n.l) S_v)`` (one division) equals
    ``1 / (1 + Lambda(l) + Lambda(v))`` with ``Lambda = (sqrt(1 + a^2 tan^2) - 1) / 2`` written
    out here, and ``G2 / (4 (n.l)(n.v))`` is that over the cosines, from grazing to normal."""
    from gonio.models.terms import smith_ggx_g2_over_cosines

    rng = np.random.default_rng(7)
    ci, co = rng.uniform(1e-4, 1.0, (2, 100_000))
    a = 10 ** rng.uniform(-3, 0, 100_000)

    def lam(c: np.ndarray) -> np.ndarray:
        return 0.5 * (np.sqrt(1.0 + a * a * (1.0 - c * c) / (c * c)) - 1.0)

    ref = 1.0 / (1.0 + lam(ci) + lam(co))
    np.testing.assert_allclose(smith_ggx_g2(NUMPY, ci, co, a), ref, rtol=1e-12)
    np.testing.assert_allclose(
        smith_ggx_g2_over_cosines(NUMPY, ci, co, a), ref / (4.0 * ci * co), rtol=1e-12
    )
    # grazing: G2 -> 0 as n.l -> 0, while G2 / (4 (n.l)(n.v)) tends to 1 / (2 a n.v)
    assert smith_ggx_g2(NUMPY, 0.0, 0.7, 0.3) == 0.0
    assert smith_ggx_g2_over_cosines(NUMPY, 0.0, 0.7, 0.3) == pytest.approx(1 / (2 * 0.3 * 0.7))
