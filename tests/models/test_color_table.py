"""Colour-table models (Eq. CT.1) and their variable-projection fit (Eq. CT.2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gonio.backend import NUMPY, has_llvm
from gonio.color import compare_colors, material_colors
from gonio.color.multiangle import MultiAngleColors
from gonio.color.tables import synthetic_colors
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.fit.color_table import fit_color_table, knot_coverage
from gonio.models import Geometry, get_model
from gonio.models.color_table import KNOTS_DEG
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
    b = model.table_basis(g)
    assert b.shape[1] == len(model.table_labels) == 8 * theta_h_knots
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)


def _interp_basis(knots_deg: tuple[float, ...], s: np.ndarray) -> np.ndarray:
    """Hat functions in ``s = sin^2`` by numpy's own linear interpolation (constant beyond the
    last knot): the independent reference for ``table_cells``."""
    knots = np.sin(np.radians(knots_deg)) ** 2
    eye = np.eye(len(knots))
    return np.stack([np.interp(s, knots, eye[k]) for k in range(len(knots))], -1)


@pytest.mark.parametrize("name", ["abc_table", "ggx_table2", "abc_table2f"])
def test_table_basis_is_numpys_linear_interpolation(name: str) -> None:
    model = get_model(name)
    rng = np.random.default_rng(4)
    wi, wo = random_upper_dirs(rng, 3000), random_upper_dirs(rng, 3000)
    wi[:40], wo[:40] = wo[:40], wo[:40]  # theta_d = 0: the first knot exactly
    g = Geometry.from_vectors(wi, wo)
    want = _interp_basis(model.d_knots, g.sin2_d)
    if model.h_knots:
        bh = _interp_basis(model.h_knots, g.sin2_h)
        want = (want[:, :, None] * bh[:, None, :]).reshape(len(wi), -1)
    np.testing.assert_allclose(model.table_basis(g), want, atol=1e-12)
    theta = np.linspace(0.0, 90.0, 901)  # theta_d only: every angle, knots included
    s = np.sin(np.radians(np.r_[theta, KNOTS_DEG])) ** 2
    i, f = NUMPY.interval(tuple(np.sin(np.radians(KNOTS_DEG)) ** 2), s)
    dense = np.zeros((s.size, len(KNOTS_DEG)))
    dense[np.arange(s.size), i] += 1.0 - f
    dense[np.arange(s.size), i + 1] += f
    np.testing.assert_allclose(dense, _interp_basis(KNOTS_DEG, s), atol=1e-12)
    np.testing.assert_allclose(dense[-len(KNOTS_DEG) :], np.eye(len(KNOTS_DEG)), atol=1e-12)


def _random_table(model, rng: np.random.Generator) -> dict:
    lo, hi = model.default_bounds()
    hi = np.minimum(hi, 5.0)
    return model.unpack(lo + (hi - lo) * rng.random(lo.size))


@pytest.mark.parametrize("name", ["abc_table", "ggx_table2", "abc_table2f", "ggx_table2f"])
def test_sparse_evaluation_equals_the_dense_sum_over_every_cell(name: str) -> None:
    """Eq. CT.1 evaluated on the 2 or 4 non-zero cells equals the sum over all K cells of the
    scattered basis times each cell's colour (the fit's design matrix), on random colours."""
    model = get_model(name)
    rng = np.random.default_rng(5)
    wi, wo = random_upper_dirs(rng, 1500), random_upper_dirs(rng, 1500)
    params = _random_table(model, rng)
    g = Geometry.from_vectors(wi, wo)
    basis = model.table_basis(g)
    lobe = model.base_model.lobe(model, NUMPY, g, params)
    cells = model.cell_values(params)  # (K, 6)
    dense = basis @ cells[:, :3] / np.pi + (basis @ cells[:, 3:]) * lobe[:, None]
    dense *= g.upper[:, None]
    np.testing.assert_allclose(model.evaluate(wi, wo, params), dense, rtol=1e-12, atol=1e-14)
    X = np.stack([model.pack(params), model.pack(_random_table(model, rng))])
    pop = model.evaluate_population(X, wi, wo)
    np.testing.assert_allclose(pop[0], dense, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(pop[1], model.evaluate(wi, wo, model.unpack(X[1])), rtol=1e-12)


@pytest.mark.skipif(not has_llvm(), reason="needs the Dr.Jit LLVM backend")
@pytest.mark.parametrize("name", ["ggx_table", "abc_table2f"])
def test_drjit_lanes_gather_each_individuals_cells(name: str) -> None:
    """The fast path (per-lane cell gathers of a population) against numpy float64."""
    from gonio.fit.engine import DrJitCost
    from gonio.metrics import Target

    model = get_model(name)
    rng = np.random.default_rng(6)
    wi, wo = random_upper_dirs(rng, 700), random_upper_dirs(rng, 700)
    X = np.stack([model.pack(_random_table(model, rng)) for _ in range(3)])
    want = model.evaluate_population(X, wi, wo)
    cost = DrJitCost(model, Target.build("m2", want[0], wi[:, 2]), wi, wo)
    got = np.stack([c.numpy().reshape(3, -1) for c in cost.population_fr(X)], -1)
    np.testing.assert_allclose(got, want, rtol=2e-4, atol=1e-6 * want.max())


def test_sin2_d_is_the_difference_angle() -> None:
    rng = np.random.default_rng(2)
    wi, wo = random_upper_dirs(rng, 500), random_upper_dirs(rng, 500)
    g = Geometry.from_vectors(wi, wo)
    np.testing.assert_allclose(g.sin2_d, 1.0 - g.cos_d**2, atol=1e-12)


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


def _snell_angles(wi: np.ndarray, wo: np.ndarray, n: float) -> tuple[np.ndarray, np.ndarray]:
    """theta_d', theta_h' (rad) by the vector form of Snell's law (ray ``i``, normal ``z``:
    ``t = i / n + (cos_i / n - cos_t) z``) and arc cosines: a second implementation of
    Eq. CT.6."""

    def refract(w: np.ndarray) -> np.ndarray:
        i = -w  # the ray travels into the surface
        cos_i = -i[:, 2]
        cos_t = np.sqrt(1.0 - (1.0 - cos_i**2) / n**2)
        t = i / n + (cos_i / n - cos_t)[:, None] * np.array([0.0, 0.0, 1.0])
        return -t  # back to a direction pointing out of the surface, inside the coat

    lp, vp = refract(wi), refract(wo)
    h = lp + vp
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    return np.arccos(np.clip(np.sum(lp * h, axis=1), -1, 1)), np.arccos(np.clip(h[:, 2], -1, 1))


def test_coat_angles_are_snells_refracted_angles() -> None:
    """Eq. CT.6 against the vector form of Snell's law, in-plane against the closed form
    ``theta_d' = (a' + b') / 2``, ``theta_h' = |b' - a'| / 2`` (``sin a' = sin a / n``), and
    ``n = 1`` against the air angles of :class:`Geometry`."""
    from gonio.models.color_table import coat_angles

    rng = np.random.default_rng(11)
    wi, wo = random_upper_dirs(rng, 4000), random_upper_dirs(rng, 4000)
    sin2_d, sin2_h = coat_angles(NUMPY, wi.T, wo.T, 1.5)
    td, th = _snell_angles(wi, wo, 1.5)
    np.testing.assert_allclose(sin2_d, np.sin(td) ** 2, atol=1e-12)
    np.testing.assert_allclose(sin2_h, np.sin(th) ** 2, atol=1e-12)
    np.testing.assert_allclose(coat_angles(NUMPY, wo.T, wi.T, 1.5), (sin2_d, sin2_h), atol=0)
    a, b = np.radians(np.linspace(0.0, 89.0, 90)), np.radians(np.linspace(89.0, 0.0, 90))
    wi = np.stack([-np.sin(a), 0 * a, np.cos(a)], 1)  # in-plane, on opposite sides
    wo = np.stack([np.sin(b), 0 * b, np.cos(b)], 1)
    ap, bp = np.arcsin(np.sin(a) / 1.5), np.arcsin(np.sin(b) / 1.5)
    sin2_d, sin2_h = coat_angles(NUMPY, wi.T, wo.T, 1.5)
    np.testing.assert_allclose(sin2_d, np.sin((ap + bp) / 2) ** 2, atol=1e-12)
    np.testing.assert_allclose(sin2_h, np.sin(np.abs(bp - ap) / 2) ** 2, atol=1e-12)
    g = Geometry.from_vectors(wi, wo)
    np.testing.assert_allclose(
        coat_angles(NUMPY, wi.T, wo.T, 1.0), (g.sin2_d, g.sin2_h), atol=1e-12
    )


def test_coat_table_indexes_the_refracted_angles() -> None:
    """``abc_table2c``'s basis is the tensor interpolation at the refracted angles (Eq. CT.6) on
    its refracted knots; 45as-15 (theta_i 45, theta_r 60 deg) lies 2.46 deg of theta_d' beyond
    the 40 deg sweep's sample at the same aspecular angle (theta_r 55 deg; 5 deg in air)."""
    model = get_model("abc_table2c")
    assert model.table_coat_index == 1.5 and model.d_knots[-1] == pytest.approx(38.79)
    rng = np.random.default_rng(12)
    wi, wo = random_upper_dirs(rng, 2000), random_upper_dirs(rng, 2000)
    td, th = _snell_angles(wi, wo, 1.5)
    want = _interp_basis(model.d_knots, np.sin(td) ** 2)[:, :, None]
    want = (want * _interp_basis(model.h_knots, np.sin(th) ** 2)[:, None, :]).reshape(2000, -1)
    np.testing.assert_allclose(model.table_basis(Geometry.from_vectors(wi, wo)), want, atol=1e-9)
    ref = [np.arcsin(np.sin(np.radians(t)) / 1.5) for t in (40.0, 55.0, 45.0, 60.0)]
    reach, target = np.degrees(ref[0] + ref[1]) / 2, np.degrees(ref[2] + ref[3]) / 2
    assert target - reach == pytest.approx(2.46, abs=0.01)
    from gonio.fit.diagnostics import data_coverage
    from gonio.samples import SampleTable

    t = SampleTable.from_vectors(wi, wo, np.ones((2000, 3)))
    assert data_coverage(t, model)["coat_index"] == 1.5  # the cells' knots are refracted
    assert "coat_index" not in data_coverage(t, get_model("abc_table2f"))
