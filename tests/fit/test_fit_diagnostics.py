"""Fit warnings (gonio.fit.diagnostics): each one triggered by a constructed case, none on a
well-posed fit."""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import known_table, published

from gonio.fit import FitProblem, fit
from gonio.fit.diagnostics import fit_warnings, independent_geometries
from gonio.fit.uncertainty import parameter_covariance
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry

WARD = {"rho_d": [0.3, 0.2, 0.1], "rho_s": [0.12, 0.08, 0.05], "alpha": 0.2}


def noisy_table(model: str, params, points: int = 40, seed: int = 1, wi=None, wo=None):
    """The model on the capture geometry with 1 % + 0.2 %-of-peak noise and its se columns."""
    if wi is None:
        wi, wo, tl = capture_geometry(points=points)
    else:
        tl = None
    fr = get_model(model).evaluate(wi, wo, params)
    se = 0.01 * fr + 0.002 * fr.max(axis=0)
    y = np.maximum(fr + se * np.random.default_rng(seed).standard_normal(fr.shape), 0.0)
    extra = {f"se_{c}": se[:, k] for k, c in enumerate("RGB")}
    return SampleTable.from_vectors(wi, wo, y, theta_l=tl, extra=extra)


def warnings_of(table, model, bounds=None):
    res = fit(table, model, "m2", optimizer="hybrid", bounds=bounds, engine="numpy")
    return res.material.provenance["warnings"]


class TestWellPosed:
    def test_ward_has_no_warnings(self) -> None:
        assert warnings_of(noisy_table("ward", WARD), "ward") == []

    def test_abc_dielectric_with_eta_known_has_no_warnings(self) -> None:
        p = published("abc", "red-plastic")
        table = noisy_table("abc", p)
        assert warnings_of(table, "abc", bounds={"eta": (p["eta"], p["eta"])}) == []


class TestTriggered:
    def test_parameter_at_a_bound(self) -> None:
        w = warnings_of(noisy_table("ward", WARD), "ward", bounds={"alpha": (0.005, 0.1)})
        assert any(s.startswith("alpha = 0.1 ends at its upper bound") for s in w), w

    def test_fewer_geometries_than_parameters(self) -> None:
        wi, wo, _ = capture_geometry(points=40)
        pick = np.repeat(np.arange(0, 160, 32), 8)  # 5 geometries, each 8 times
        table = noisy_table("ward", WARD, wi=wi[pick], wo=wo[pick])
        assert independent_geometries(table.wi, table.wo) == 5
        w = warnings_of(table, "ward")
        assert any("only 5 independent geometries for 7 free parameters" in s for s in w), w

    def test_specular_scale_fits_to_zero(self) -> None:
        params = {**WARD, "rho_s": [0.12, 0.08, 0.0]}
        w = warnings_of(noisy_table("ward", params), "ward")
        assert any(s.startswith("channel B: specular scale rho_s_b fits to zero") for s in w), w
        assert not any(s.startswith("channel R") or s.startswith("channel G") for s in w)

    def test_lafortune_scale_ridge_is_named(self) -> None:
        p = {"rho_d": [0.3, 0.1, 0.05], "rho_s": [0.3, 0.3, 0.2], "C_xy": -0.8, "C_z": 0.7}
        p["alpha"] = 20.0
        table = noisy_table("lafortune", p)
        problem = FitProblem(table, "lafortune", "m2", engine="numpy")
        x = get_model("lafortune").pack(p)
        unc = parameter_covariance(problem, x)
        w = fit_warnings(problem, x, unc)
        ridge = [s for s in w if "not identifiable" in s]
        assert len(ridge) == 1 and "C_xy" in ridge[0] and "C_z" in ridge[0], w
        assert "alpha" not in ridge[0] and "rho_s" not in ridge[0]
        assert not unc.identified[[6, 7]].any() and unc.identified[:6].all()
        lo, hi = unc.intervals()
        assert (lo[6], hi[6]) == (-1.0, 1.0)  # not identified: the whole range

    def test_abc_metal_a_against_eta(self) -> None:
        p = published("abc", "gold-metallic-paint")
        table = noisy_table("abc", p)
        problem = FitProblem(table, "abc", "m2", engine="numpy")
        x = get_model("abc").pack(p)
        w = fit_warnings(problem, x, parameter_covariance(problem, x))
        ridge = [s for s in w if "identif" in s]
        assert len(ridge) == 1, w
        for name in ("A_r", "A_g", "A_b", "eta"):
            assert name in ridge[0]
        assert "kd_" not in ridge[0]


@pytest.mark.parametrize("points", [10, 40])
def test_geometry_count_is_the_number_of_distinct_pairs(points: int) -> None:
    wi, wo, _ = capture_geometry(points=points)
    doubled_wi, doubled_wo = np.vstack([wi, wi]), np.vstack([wo, wo])
    assert independent_geometries(doubled_wi, doubled_wo) == independent_geometries(wi, wo)
    assert independent_geometries(wi, wo) == len(known_table("ward", WARD, points=points))


GGX = {"kd": [0.2, 0.3, 0.4], "ks": [1.0, 1.0, 1.0], "alpha": 0.2, "eta": 1.5}


class TestStructuredResiduals:
    """Without stated errors the noise comes from the residuals, which a model that misses the
    data systematically makes smooth along the captures: `residual_structure` is ~0 for noise
    and near 1 for such a misfit, and only the latter warns."""

    @staticmethod
    def _fitted(truth_model: str, params, model: str, noise: float):
        from gonio.material import Material, sample_material

        truth = Material(get_model(truth_model), params)
        table = sample_material(truth, noise=noise, seed=1)
        return table, fit(table, model, "m2", "hybrid", seed=1, engine="numpy")

    def test_noise_is_unstructured_and_a_misfit_is_not(self) -> None:
        from gonio.fit.diagnostics import STRUCTURE_WARN, residual_structure

        own_table, own = self._fitted("ward", WARD, "ward", 0.02)
        off_table, off = self._fitted("ggx", GGX, "ward", 0.005)
        rho = {}
        for key, table, res in (("own", own_table, own), ("off", off_table, off)):
            problem = FitProblem(table, res.model, "m2", engine="numpy")
            r = problem.residuals_precise(res.x[None])[0]
            rho[key] = residual_structure(problem, r)
            recorded = res.material.provenance["uncertainty"]["residual_autocorrelation"]
            assert recorded == pytest.approx(rho[key], abs=1e-9)
        assert abs(rho["own"]) < 0.15 and rho["off"] > 0.8 > STRUCTURE_WARN
        warned = [w for w in off.material.provenance["warnings"] if "follow the angles" in w]
        assert len(warned) == 1 and f"{rho['off']:.2f}" in warned[0]
        assert not any("follow the angles" in w for w in own.material.provenance["warnings"])

    def test_stated_errors_judge_the_misfit_by_chi2_instead(self) -> None:
        """The same misfit with se columns: chi2_red speaks, not the autocorrelation."""
        table = noisy_table("ggx", GGX)
        res = fit(table, "ward", "m2", "hybrid", seed=1, engine="numpy")
        assert res.material.provenance["uncertainty"]["noise"].startswith("stated")
        assert not any("follow the angles" in w for w in res.material.provenance["warnings"])
