"""Colour-table models (Eq. CT.1) and their variable-projection fit (Eq. CT.2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gonio.backend import NUMPY
from gonio.color import compare_colors, material_colors
from gonio.color.multiangle import MultiAngleColors
from gonio.color.tables import synthetic_colors
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.fit.color_table import fit_color_table, knot_coverage
from gonio.models import Geometry, get_model
from gonio.models.color_table import KNOTS_DEG, hat_basis, sin2_d
from gonio.sources.spectral import read_gcms_csv
from gonio_testing import random_upper_dirs

GCMS = Path(__file__).parents[2] / "examples" / "gcms_example.csv"
BASES = {
    "abc_table": {"kd": [0.1, 0.2, 0.05], "A": [2.0, 1.0, 0.5], "B": 300.0, "C": 0.8, "eta": 1.6},
    "ggx_table": {"kd": [0.1, 0.2, 0.05], "ks": [1.0, 0.6, 0.3], "alpha": 0.2, "eta": 1.5},
}
BASES |= {f"{k}2": v for k, v in BASES.items()}  # the theta_d x theta_h tensor tables


@pytest.mark.parametrize(("name", "theta_h_knots"), [("abc_table2", 6), ("ggx_table2f", 24)])
def test_tensor_basis_is_a_partition_of_unity(name: str, theta_h_knots: int) -> None:
    model = get_model(name)
    rng = np.random.default_rng(3)
    g = Geometry.from_vectors(random_upper_dirs(rng, 2000), random_upper_dirs(rng, 2000))
    b = np.stack(model.table_basis(NUMPY, g), -1)
    assert b.shape[1] == len(model.table_labels) == 8 * theta_h_knots
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)


def test_hat_basis_is_a_partition_of_unity_and_interpolates_at_knots() -> None:
    theta = np.linspace(0.0, 90.0, 901)
    b = np.stack(hat_basis(NUMPY, np.sin(np.radians(theta)) ** 2), -1)
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
    assert (b >= 0).all()
    knots = np.stack(hat_basis(NUMPY, np.sin(np.radians(KNOTS_DEG)) ** 2), -1)
    np.testing.assert_allclose(knots, np.eye(len(KNOTS_DEG)), atol=1e-12)
    # linear in sin^2 theta_d between two knots (closed form)
    s, s1, s2 = (math.sin(math.radians(t)) ** 2 for t in (15.0, 10.0, 20.0))
    got = hat_basis(NUMPY, np.array([s]))
    assert got[1][0] == pytest.approx((s2 - s) / (s2 - s1))


def test_sin2_d_is_the_difference_angle() -> None:
    rng = np.random.default_rng(2)
    wi, wo = random_upper_dirs(rng, 500), random_upper_dirs(rng, 500)
    g = Geometry.from_vectors(wi, wo)
    np.testing.assert_allclose(sin2_d(NUMPY, g), 1.0 - g.cos_d**2, atol=1e-12)


@pytest.mark.parametrize("name", sorted(BASES))
def test_equal_colours_at_every_knot_give_the_base_model(name: str) -> None:
    model = get_model(name)
    base = model.base_model()
    rng = np.random.default_rng(1)
    wi, wo = random_upper_dirs(rng, 3000), random_upper_dirs(rng, 3000)
    q = BASES[name]
    np.testing.assert_allclose(
        model.evaluate(wi, wo, model.from_base(q)), base.evaluate(wi, wo, q), rtol=1e-12
    )


def _gcms() -> tuple[object, MultiAngleColors]:
    spectral = read_gcms_csv(GCMS)
    return spectral.to_rgb(illuminant="D65", space="srgb"), synthetic_colors(spectral)


def test_fit_predicts_the_gcms_examples_e2194_colours() -> None:
    """The red -> green ink: the generating spectrum (no gonio model) at 45 deg incidence,
    which the file's sweeps (0..60 deg incidence, 5 deg steps) do not contain."""
    table, truth = _gcms()
    res = fit_color_table(table, "ggx_table", seed=1)
    de = compare_colors(truth, material_colors(res.material)).de00
    assert de.mean() <= 1.0 and de.max() <= 2.0, de
    assert res.m2 < res.base.fun  # the table improves on its own base model's fit
    base = compare_colors(truth, material_colors(res.base.material)).de00
    assert base.mean() > 5.0  # ... which misses the colours by far
    # gonio.fit.fit dispatches colour-table models to the same fit
    via_fit = fit(table, "ggx_table", "m2", "hybrid", seed=1)
    assert via_fit.fun == res.m2 and via_fit.optimizer == "varpro"
    with pytest.raises(GonioError, match="only the m2 metric"):
        fit(table, "ggx_table", "m1", seed=1)


def test_coverage_names_the_extrapolated_knots() -> None:
    table, _ = _gcms()
    g_cos = np.sum(table.wo * (table.wi + table.wo), axis=1) / np.linalg.norm(
        table.wi + table.wo, axis=1
    )
    near = table.select(np.degrees(np.arccos(np.clip(g_cos, -1, 1))) < 33.0)
    cov = knot_coverage(near)
    assert cov["theta_d_range_deg"][1] < 33.0
    assert cov["extrapolated_knots_deg"] == [50.0, 60.0, 70.0]
    assert knot_coverage(table)["extrapolated_knots_deg"] == []
