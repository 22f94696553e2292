"""Profile scans of the fit's weak directions and the ΔE00 radius they widen
(:func:`gonio.fit.uncertainty.profile_points`, ``color_uncertainty(ridge=...)``).

Truths: published ABC fits of MERL red-plastic (a dielectric: every direction identified) and
gold-metallic-paint (eta ~ 9: A and eta trade along an exact ridge on the cylinder's low-theta_d
captures), sampled on the captures' far-field geometry with 0.3 % noise and stated se.
"""

from __future__ import annotations

import numpy as np
import pytest

from gonio.color import delta_e00, material_colors
from gonio.color.uncertainty import color_uncertainty
from gonio.data import published_fit
from gonio.fit import FitProblem, fit
from gonio.fit.uncertainty import _scan_directions, parameter_covariance, profile_points
from gonio.material import Material, sample_material
from gonio.models import get_model

NOISE = 0.003


def capture_table(name: str, seed: int):
    mat = Material(get_model("abc"), published_fit("abc", name), name=name)
    table = sample_material(mat, geometry="capture", points=400, noise=NOISE, seed=seed)
    for c, ch in enumerate("RGB"):
        table.extra[f"se_{ch}"] = NOISE * table.rgb[:, c]
    return mat, table


def rows_by_name(rec):
    return {g["name"]: g for g in rec["color"]["geometries"]}


def delta_only(res):
    rec = res.material.provenance["uncertainty"]
    log_mask = res.material.model.log_mask()
    return color_uncertainty(res.material, np.array(rec["cov_search"]), log_mask).de00


def test_profile_extent_matches_the_delta_method_where_it_holds() -> None:
    """Along each principal axis of a well-identified fit the accepted points reach about
    1.96 sigma of the sandwich covariance (the calibration could be off by 2x and fail)."""
    _, table = capture_table("red-plastic", 1)
    res = fit(table, "abc", "m2", "hybrid", seed=1, uncertainty=False)
    problem = FitProblem(table, "abc", "m2", engine="numpy")
    unc = parameter_covariance(problem, res.x)
    assert not unc.null_directions and unc.info["profile_scale"] > 0
    b = problem.bounds
    dz = b.to_search(profile_points(problem, unc)) - b.to_search(res.x)
    for v, _ in _scan_directions(problem, unc):
        on = np.abs(v) > 1e-12
        along = dz[:, on] @ v[on]
        parallel = np.linalg.norm(dz[:, on] - along[:, None] * v[on], axis=1) < 1e-9
        t = along[parallel & (np.abs(along) > 0)]
        reach = np.abs(t).max() / np.sqrt(v @ unc.cov_z @ v)
        assert 1.3 < reach < 3.0


@pytest.fixture(scope="module")
def gold_fits():
    out = {}
    for seed in (1, 5):
        mat, table = capture_table("gold-metallic-paint", seed)
        out[seed] = (mat, fit(table, "abc", "m2", "hybrid", seed=1))
    return out


def test_exact_ridge_widens_only_the_colours_it_moves(gold_fits) -> None:
    _, res = gold_fits[1]
    prov = res.material.provenance
    assert any("not identifiable" in w for w in prov["warnings"])
    rec = prov["uncertainty"]
    assert rec["color"]["method"] == "delta+ridge"
    rows, plain = rows_by_name(rec), delta_only(res)
    names = [g["name"] for g in rec["color"]["geometries"]]
    k_extra, k_in = names.index("45as-15"), names.index("45as110")
    assert rows["45as-15"]["dE00"] > 5 * plain[k_extra]  # theta_d 52.5 deg: beyond the data
    assert rows["45as110"]["dE00"] == pytest.approx(plain[k_in], rel=1e-9)  # inside the data


def test_widened_radius_holds_the_truth_the_local_one_misses(gold_fits) -> None:
    mat, res = gold_fits[5]
    rec = res.material.provenance["uncertainty"]
    names = [g["name"] for g in rec["color"]["geometries"]]
    k = names.index("45as-15")
    miss = delta_e00(material_colors(mat).lab, material_colors(res.material).lab)[k]
    assert delta_only(res)[k] < miss <= rows_by_name(rec)["45as-15"]["dE00"]
