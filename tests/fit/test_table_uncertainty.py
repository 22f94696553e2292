"""The colour-table fits' covariance (Eq. CT.5, :mod:`gonio.fit.table_uncertainty`)."""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import table_truth

import gonio.fit.color_table as ct
from gonio.color import material_colors
from gonio.color.colorimetry import delta_e00
from gonio.fit.table_uncertainty import color_cells, table_covariance
from gonio.material import Material, sample_material
from gonio.models import get_model

MODEL = "ggx_table2"  # 8 x 6 cells: a few hundred unknowns, fits in a fraction of a second


def _fit_capturing(table, monkeypatch):
    seen = {}
    orig = ct.table_uncertainty_record

    def spy(proj, shape, coef, names, mat):
        seen.update(proj=proj, shape=shape, coef=coef, names=names)
        return orig(proj, shape, coef, names, mat)

    monkeypatch.setattr(ct, "table_uncertainty_record", spy)
    return ct.fit_color_table(table, MODEL, seed=1), seen


def test_fixed_shape_block_is_the_stacked_systems_sandwich(monkeypatch) -> None:
    """Shape held fixed, CT.5 is the sandwich of the linear estimator of Eq. CT.2; computed
    here a second way: the pseudo-inverse of the stacked (data + penalty) system by SVD."""
    table = sample_material(table_truth(), geometry="in-plane", noise=0.02, seed=3)
    res, s = _fit_capturing(table, monkeypatch)
    proj, coef = s["proj"], s["coef"]
    unc = table_covariance(proj, s["shape"], coef, [])
    m = res.material.model
    pos = {n: i for i, n in enumerate(m.flat_names())}
    lobes = proj.lobes([s["shape"]])[0]
    for c, ch in enumerate("rgb"):
        a = np.hstack([proj.basis / np.pi, proj.basis * lobes[c][:, None]]) * proj.w[:, c : c + 1]
        stacked = np.vstack([a, proj.penalty[c]])
        pinv = np.linalg.pinv(stacked)[:, : len(a)]  # x = pinv [W y; 0]
        r = a @ coef[c] - proj.w[:, c] * proj.y[:, c]
        lev = np.einsum("kn,nk->n", pinv, a)  # diag(a pinv)
        ref = (pinv * (r * r / (1.0 - lev))) @ pinv.T
        idx = [pos[f"{n}{lab}_{ch}"] for n in m.table_names for lab in m.table_labels]
        got = unc.cov_z[np.ix_(idx, idx)]
        free = ~unc.at_bound[idx]
        scale = np.sqrt(np.outer(np.diag(ref), np.diag(ref)))[np.ix_(free, free)]
        assert np.abs(got[np.ix_(free, free)] - ref[np.ix_(free, free)]).max() < 1e-6 * scale.max()
    assert not unc.cov_z[-2:].any()  # the shape was held fixed


@pytest.mark.parametrize("model", [MODEL, "abc_table2"])
def test_colour_radii_hold_refits_of_an_unbiased_table(model: str) -> None:
    """40 noise draws of a table the model can represent without penalty bias: the ΔE00
    radius (95 %) of each fit holds the true colour at the six E2194 geometries about 95 %
    of the time (binomial 3 sigma over 240 checks: 0.91-0.99; a radius 2x too small or too
    large fails). ABC's cells are log-scaled parameters: their covariance is in model units."""
    truth = table_truth(model)
    lab_true = material_colors(truth).lab
    held, half, double = [], [], []
    for seed in range(40):
        table = sample_material(truth, geometry="in-plane", noise=0.02, seed=100 + seed)
        fit = ct.fit_color_table(table, model, seed=1)
        rec = fit.material.provenance["uncertainty"]["color"]["geometries"]
        de = delta_e00(material_colors(fit.material).lab, lab_true)
        radius = np.array([g["dE00"] for g in rec])
        held += list(de <= radius)
        half += list(de <= 0.5 * radius)
        double += list(de <= 2.0 * radius)
    rates = (
        f"held {np.mean(held):.3f}, half radius {np.mean(half):.3f}, twice {np.mean(double):.3f}"
    )
    print(f"\n{model}: {rates}")
    assert 0.88 <= np.mean(held) <= 0.995
    assert np.mean(half) < 0.88  # the check can fail: radii half as wide miss it


def test_record_splits_shape_from_cells_and_names_its_method() -> None:
    table = sample_material(table_truth(), geometry="in-plane", noise=0.02, seed=5)
    fit = ct.fit_color_table(table, MODEL, seed=1)
    rec = fit.material.provenance["uncertainty"]
    assert rec["method"] == "sandwich (Eq. CT.5)"
    assert set(rec["parameters"]) == {"alpha", "eta"}
    assert len(rec["cells_se"]) == 2 * 48 * 3
    assert all(v is None or v >= 0 for v in rec["cells_se"].values())
    assert all(g["dE00"] > 0 for g in rec["color"]["geometries"])
    lo, hi = rec["parameters"]["alpha"]["lower"], rec["parameters"]["alpha"]["upper"]
    assert lo < 0.12 < hi
    no_unc = ct.fit_color_table(table, MODEL, seed=1, uncertainty=False)
    assert "uncertainty" not in no_unc.material.provenance
    assert no_unc.material.params == fit.material.params  # the record changes no colour


def test_colour_cells_are_the_only_columns_that_move_the_colours() -> None:
    """Perturbing any entry outside :func:`color_cells` leaves the E2194 fr unchanged."""
    mat = table_truth()
    m = mat.model
    keep = set(color_cells(m, "astm-e2194").tolist())
    x = m.pack(mat.params)
    ref = material_colors(mat).lab
    rng = np.random.default_rng(0)
    outside = [i for i in range(x.size) if i not in keep]
    assert 0 < len(keep) < x.size and outside
    y = x.copy()
    y[outside] *= 1.0 + 0.5 * rng.random(len(outside))
    moved = material_colors(Material(m, m.unpack(y), channels=mat.channels)).lab
    assert np.abs(moved - ref).max() < 1e-9
    inside = sorted(keep - {x.size - 1, x.size - 2})[0]
    y = x.copy()
    y[inside] *= 1.5
    moved = material_colors(Material(m, m.unpack(y), channels=mat.channels)).lab
    assert np.abs(moved - ref).max() > 1e-3


def test_a_failed_covariance_leaves_a_note_and_the_fit(monkeypatch) -> None:
    import gonio.fit.table_uncertainty as tu

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    table = sample_material(table_truth(), geometry="in-plane", noise=0.02, seed=5)
    monkeypatch.setattr(tu, "table_covariance", singular)
    fit = ct.fit_color_table(table, MODEL, seed=1)
    rec = fit.material.provenance["uncertainty"]
    assert rec["method"] is None and "Singular matrix" in rec["note"]
    assert fit.m2 > 0


def test_fit_passes_uncertainty_through_to_the_table_fit() -> None:
    from gonio.fit import fit

    table = sample_material(table_truth(), geometry="in-plane", noise=0.02, seed=5)
    with_unc = fit(table, MODEL, "m2", "hybrid", seed=1)
    without = fit(table, MODEL, "m2", "hybrid", seed=1, uncertainty=False)
    assert with_unc.material.provenance["uncertainty"]["method"] == "sandwich (Eq. CT.5)"
    assert "uncertainty" not in without.material.provenance
    assert np.array_equal(with_unc.x, without.x)


def test_block_sandwich_equals_the_dense_one() -> None:
    """The Schur-complement form (channels coupled only through the shape) against the
    explicit inverse, on random block-bordered matrices of the layout CT.5 builds."""
    from gonio.fit.table_uncertainty import block_sandwich, dense_sandwich

    rng = np.random.default_rng(4)
    for sizes in ((7, 5, 6, 2), (9, 9, 9, 0), (4, 6, 5, 3)):
        owner = np.repeat(np.arange(4), sizes)
        n = owner.size
        coupled = (owner[:, None] == owner[None, :]) | (owner[:, None] == 3) | (owner[None, :] == 3)
        J = rng.standard_normal((3 * n, n))
        H = np.where(coupled, J.T @ J + np.eye(n), 0.0)
        E = rng.standard_normal((2 * n, n))
        M = np.where(coupled, E.T @ E, 0.0)
        ref = dense_sandwich(H, M)
        assert np.allclose(block_sandwich(H, M, owner), ref, rtol=1e-9, atol=1e-12 * abs(ref).max())


def test_colour_jacobian_does_not_step_below_a_physical_limit() -> None:
    """A diffuse albedo fitted at 1e-9 with a positive variance: the central difference would
    step to a negative albedo (refused by the model); it goes one-sided there instead."""
    from gonio.color.uncertainty import color_uncertainty

    m = get_model("abc")
    params = {"kd": [1e-9, 0.2, 0.1], "A": [1.0, 1.0, 1.0], "B": 300.0, "C": 1.2, "eta": 1.6}
    mat = Material(m, params, channels="srgb_linear")
    cov = np.diag(np.full(len(m.flat_names()), 1e-6))
    cu = color_uncertainty(mat, cov, m.log_mask())
    assert np.all(np.isfinite(cu.de00)) and np.all(cu.de00 > 0)
