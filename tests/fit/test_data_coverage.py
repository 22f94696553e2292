"""Where the fitted data reach: E2194 geometries and colour-table cells (provenance.coverage)."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.directions import half_diff_from_vectors
from gonio.fit.diagnostics import data_coverage
from gonio.material import Material, sample_material
from gonio.models import get_model


@pytest.fixture(scope="module")
def in_plane_table():
    """The paper's in-plane sweeps (incidences 0, 20, 30, 40 deg and the retro slice)."""
    mat = Material(
        get_model("ggx"), {"kd": [0.2, 0.3, 0.4], "ks": [1, 1, 1], "alpha": 0.2, "eta": 1.5}
    )
    return sample_material(mat, geometry="in-plane", noise=0.0, seed=0)


def _support(knots: tuple[float, ...], i: int) -> tuple[float, float]:
    lo = knots[i - 1] if i > 0 else -1.0
    hi = knots[i + 1] if i + 1 < len(knots) else 91.0
    return lo, hi


@pytest.mark.parametrize("name", ["abc_table2f", "ggx_table2", "abc_table"])
def test_cells_without_data_match_a_count_in_degrees(in_plane_table, name):
    """The cells reported without data are those whose hat support (open interval between the
    neighbouring knots, in theta_d and theta_h) holds no sample: counted here in degrees from
    the samples' own half/difference angles, not through the model's basis."""
    model = get_model(name)
    cov = data_coverage(in_plane_table, model)
    t = in_plane_table.valid_only()
    th, _, td, _ = half_diff_from_vectors(t.wi, t.wo)
    th, td = np.degrees(th), np.degrees(td)
    h_knots = model.h_knots or (0.0,)
    empty = []
    for k in range(len(model.d_knots)):
        dlo, dhi = _support(model.d_knots, k)
        for j in range(len(h_knots)):
            hlo, hhi = _support(h_knots, j) if model.h_knots else (-1.0, 91.0)
            e = 0.01  # a sample on a support's edge has (nearly) zero weight there
            inside = (td > dlo + e) & (td < dhi - e) & (th > hlo + e) & (th < hhi - e)
            if not inside.any():
                empty.append([model.d_knots[k]] + ([h_knots[j]] if model.h_knots else []))
    assert cov["table_cells"] == len(model.d_knots) * len(h_knots)
    assert cov["extrapolated_cells_deg"] == empty
    assert cov["table_cells_with_data"] == cov["table_cells"] - len(empty)
    if model.h_knots:  # the sweeps leave tensor cells empty, not all; theta_d knots all reached
        assert 0 < len(empty) < cov["table_cells"]


def test_e2194_geometries_beyond_the_sweeps(in_plane_table):
    """45as-15 (theta_d 52.5, theta_h 7.5) lies beyond the incidences <= 40 deg; 45as45 is on
    the 0 deg sweep (theta_i 0, theta_r 45 by reciprocity) and so is measured."""
    cov = data_coverage(in_plane_table)
    assert cov["astm-e2194"]["45as-15"] == "extrapolated"
    assert cov["astm-e2194"]["45as45"] == "measured"
    assert "45as-15" in cov["extrapolated_geometries"]
    assert "table_cells" not in cov  # not a colour-table model


def test_fit_provenance_carries_the_coverage(in_plane_table):
    from gonio.fit import fit

    res = fit(in_plane_table, "ggx", "m2", "hybrid", seed=1, max_generations=5)
    assert res.material.provenance["coverage"] == data_coverage(in_plane_table)
    quiet = fit(in_plane_table, "ggx", "m2", "hybrid", seed=1, max_generations=5, uncertainty=False)
    assert "coverage" not in quiet.material.provenance


def test_a_colour_table_fits_only_the_theta_l_subset(in_plane_table):
    """``theta_l`` selects the sweeps a colour table is fitted to (it was ignored before): the
    fit sees only their samples, and its coverage is that of the subset."""
    from gonio.fit import fit

    sub = in_plane_table.subset_theta_l([0, 40])
    res = fit(in_plane_table, "ggx_table2", "m2", "hybrid", seed=1, theta_l=[0, 40])
    prov = res.material.provenance
    assert prov["subset_theta_l"] == [0.0, 40.0]
    assert res.n_samples == int(sub.mask.sum()) < int(in_plane_table.mask.sum())
    assert prov["coverage"] == data_coverage(sub, get_model("ggx_table2"))
    assert prov["coverage"] != data_coverage(in_plane_table, get_model("ggx_table2"))
    numpy = fit(in_plane_table, "ggx_table2", seed=1, theta_l=[0, 40], engine="numpy")
    assert numpy.engine == "numpy"  # the base fit's options reach it


def test_the_table_fit_passes_its_own_basis(in_plane_table):
    """The fit hands its projection's basis over (no second N x K basis): same record."""
    from gonio.fit.color_table import fit_color_table

    res = fit_color_table(in_plane_table, "ggx_table2", seed=1)
    assert res.material.provenance["coverage"] == data_coverage(
        in_plane_table, get_model("ggx_table2")
    )


@pytest.mark.parametrize("name", ["abc_table", "ggx_table2", "abc_table2f"])
def test_knot_coverage_follows_the_cells_rule(in_plane_table, name):
    """A theta_d knot is extrapolated (``knot_coverage``) exactly when every cell of it is
    (``data_coverage``): one rule for both, on the model's own knots, and its rows are
    counted in degrees from the samples' theta_d (open support between the neighbours)."""
    from gonio.fit.color_table import knot_coverage

    model = get_model(name)
    knots = knot_coverage(in_plane_table, model)
    cells = data_coverage(in_plane_table, model)["extrapolated_cells_deg"]
    n_h = model.table_dims[1]
    empty = [k for k in model.d_knots if sum(c[0] == k for c in cells) == n_h]
    assert knots["extrapolated_knots_deg"] == empty
    t = in_plane_table.valid_only()
    td = np.degrees(half_diff_from_vectors(t.wi, t.wo)[2])
    for i, k in enumerate(model.d_knots):  # samples on a support's end by rounding: either
        lo, hi = _support(model.d_knots, i)
        inside = np.sum((td > lo + 1e-6) & (td < hi - 1e-6))
        assert (
            inside
            <= knots["rows_per_knot"][f"{k:g}"]
            <= np.sum((td > lo - 1e-6) & (td < hi + 1e-6))
        )
