"""The colour-table projection by normal equations (Eq. CT.3) against scipy's BVLS (Eq. CT.2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear
from threadpoolctl import threadpool_limits

from gonio.fit import fit
from gonio.fit import table_projection as tp
from gonio.fit.color_table import fit_color_table
from gonio.models import get_model
from gonio.sources.spectral import read_gcms_csv

GCMS = Path(__file__).parents[2] / "examples" / "gcms_example.csv"


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    """As the fit runs it: BLAS threads spinning on a busy 2-core machine cost ~100x here."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="module")
def gcms_table():
    return read_gcms_csv(GCMS).to_rgb(illuminant="D65", space="srgb")


@pytest.fixture(scope="module")
def base_fits(gcms_table):
    return {
        name: fit(gcms_table, name, "m2", "hybrid", seed=1, uncertainty=False).material
        for name in ("abc", "ggx")
    }


def _projection(table, model_name, base):
    m = get_model(model_name)
    scale = np.array([np.maximum(np.asarray(base.params[n], float), 1e-3) for n in m.table_names])
    shape = {p.name: float(base.params[p.name]) for p in m.parameters if not p.per_channel}
    return tp.TableProjection(table, m, scale, 1e-6), shape


def _cost(r: np.ndarray) -> float:
    return float(r @ r)


@pytest.mark.parametrize("model_name", ["abc_table", "ggx_table", "abc_table2", "ggx_table2"])
def test_normal_equations_give_the_stacked_bvls_solution(gcms_table, base_fits, model_name):
    """At the base shape and at shapes around it: the same colours and cost as BVLS on the
    stacked (N + penalty) x 2K system, the colours inside their bounds."""
    m = get_model(model_name)
    proj, shape = _projection(gcms_table, model_name, base_fits[m.base_model.name[:3]])
    rng = np.random.default_rng(0)
    shapes = [shape] + [
        {k: v * float(np.exp(rng.normal(0.0, 0.2))) for k, v in shape.items()} for _ in range(3)
    ]
    for s in shapes:
        s = {k: float(np.clip(v, m.parameter(k).lower, m.parameter(k).upper)) for k, v in s.items()}
        r_fast, x_fast = proj.solve([s])
        r_ref, x_ref = tp.stacked_bvls(proj, s)
        assert _cost(r_fast[0]) <= _cost(r_ref) * (1 + 1e-9) + 1e-15
        assert _cost(r_fast[0]) >= _cost(r_ref) * (1 - 1e-6)  # BVLS is optimal to ~1e-10
        scale = np.maximum(np.abs(x_ref).max(axis=1, keepdims=True), 1e-12)
        np.testing.assert_allclose(x_fast[0] / scale, x_ref / scale, atol=1e-5)
        assert (x_fast >= proj.lo).all() and (x_fast <= proj.hi).all()
    if model_name.endswith("2"):
        assert proj.n_active_set > 0  # the bounds were active: the active-set path was tested


def test_batched_shapes_give_the_one_by_one_solutions(gcms_table, base_fits):
    proj, shape = _projection(gcms_table, "abc_table2", base_fits["abc"])
    shapes = [shape, {**shape, "B": shape["B"] * 2.0}, {**shape, "C": shape["C"] * 0.8}]
    r_all, x_all = proj.solve(shapes)
    for p, s in enumerate(shapes):
        r_one, x_one = proj.solve([s])
        np.testing.assert_allclose(x_all[p], x_one[0], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(r_all[p], r_one[0], rtol=1e-9, atol=1e-12)


def _random_box_qp(rng: np.random.Generator, n: int):
    a = rng.normal(size=(3 * n, n)) * rng.uniform(0.1, 10.0, size=n)
    b = rng.normal(size=3 * n) * 3.0
    lo, hi = -rng.uniform(0.0, 0.5, size=n), rng.uniform(0.0, 0.5, size=n)
    return a, b, lo, hi


@pytest.mark.parametrize("seed", range(6))
def test_box_qp_matches_bvls_and_warm_starts_do_not_change_it(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b, lo, hi = _random_box_qp(rng, 30)
    G, h = a.T @ a, a.T @ b
    ref = lsq_linear(a, b, bounds=(lo, hi), method="bvls", tol=1e-14).x
    x, status = tp.solve_box_qp(G, h, lo, hi)
    assert (status != 0).sum() >= 2  # a problem with active bounds
    np.testing.assert_allclose(x, ref, atol=1e-8)
    assert (x >= lo).all() and (x <= hi).all()
    for warm in (status, -status, np.ones_like(status)):  # right, wrong and all-upper starts
        np.testing.assert_allclose(tp.solve_box_qp(G, h, lo, hi, warm)[0], ref, atol=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_primal_active_set_finishes_where_the_fast_iteration_stops(seed: int, monkeypatch) -> None:
    """With no all-at-once pass allowed (as when it cycles) the one-change-at-a-time primal
    method answers, from a wrong warm start too, with the BVLS solution; BVLS is not called."""
    rng = np.random.default_rng(seed)
    a, b, lo, hi = _random_box_qp(rng, 30)
    G, h = a.T @ a, a.T @ b
    ref = lsq_linear(a, b, bounds=(lo, hi), method="bvls", tol=1e-14).x
    monkeypatch.setattr(tp, "lsq_linear", None)  # calling it would fail the test
    for warm in (None, np.ones(30, dtype=np.int8), -np.ones(30, dtype=np.int8)):
        x, status = tp.solve_box_qp(G, h, lo, hi, warm, max_iter=0)
        np.testing.assert_allclose(x, ref, atol=1e-8)
        assert (x >= lo).all() and (x <= hi).all()
        assert (status != 0).sum() >= 2


@pytest.mark.parametrize("seed", range(3))
def test_banded_box_qp_is_the_dense_one(seed: int) -> None:
    """A band matrix (half-width 6 of 80) solved with ``band``: the dense solution, through
    the all-at-once iteration and through the primal method."""
    rng = np.random.default_rng(seed)
    n, w = 80, 3
    a = np.triu(np.tril(rng.normal(size=(2 * n, n)), w), -w) * rng.uniform(0.1, 10.0, size=n)
    G, h = a.T @ a + 1e-3 * np.eye(n), a.T @ (rng.normal(size=2 * n) * 3.0)
    assert np.abs(np.subtract(*np.nonzero(G))).max() <= 2 * w
    lo, hi = -rng.uniform(0.0, 0.3, size=n), rng.uniform(0.0, 0.3, size=n)
    dense, status = tp.solve_box_qp(G, h, lo, hi)
    assert (status != 0).sum() >= 5
    for max_iter in (None, 0):
        x, _ = tp.solve_box_qp(G, h, lo, hi, max_iter=max_iter, band=2 * w)
        np.testing.assert_allclose(x, dense, atol=1e-9)


@pytest.mark.parametrize("model_name", ["ggx_table2", "abc_table2f"])
def test_the_band_order_holds_every_entry_of_the_normal_equations(
    gcms_table, base_fits, model_name
) -> None:
    """Every non-zero of G (Eq. CT.3) lies within the projection's band in its order: the
    banded solves drop nothing."""
    m = get_model(model_name)
    proj, shape = _projection(gcms_table, model_name, base_fits[m.base_model.name[:3]])
    G, _ = proj.normal_equations(proj.lobes([shape, {**shape, "eta": 2.0}]))
    o = proj._perm
    i, j = np.nonzero(np.abs(G[..., o[:, None], o[None, :]]).max(axis=(0, 1)) > 0)
    assert np.abs(i - j).max() <= proj.band < proj.k  # a true band, narrower than 2K / 2


def test_box_qp_fallback_is_bvls_and_clips_its_overshoot(monkeypatch) -> None:
    """With neither active-set method allowed to finish the BVLS fallback answers; BVLS may end
    1e-19 outside its bounds (it did on the demo's colour-changing paint), which the solve clips."""
    rng = np.random.default_rng(7)
    a, b, lo, hi = _random_box_qp(rng, 20)
    G, h = a.T @ a, a.T @ b
    exact = tp.solve_box_qp(G, h, lo, hi)[0]
    real = tp.lsq_linear
    monkeypatch.setattr(tp, "_primal_active_set", lambda *args: None)

    def overshooting(*args, **kwargs):
        sol = real(*args, **kwargs)
        sol.x = np.where(sol.x <= lo, lo - 2e-19, sol.x)
        return sol

    monkeypatch.setattr(tp, "lsq_linear", overshooting)
    x, _ = tp.solve_box_qp(G, h, lo, hi, max_iter=0)
    np.testing.assert_allclose(x, exact, atol=1e-7)
    assert (x >= lo).all() and (x <= hi).all()


@pytest.mark.parametrize("model_name", ["abc_table2", "ggx_table2f"])
def test_projection_jacobian_is_the_derivative_of_the_projected_residual(
    gcms_table, base_fits, model_name
) -> None:
    """The variable-projection Jacobian (colours held at their optimum, active set fixed)
    against central differences of whole projections, shape by shape, at a shape where the
    bounds are active; the lobe's derivative is by central differences."""
    m = get_model(model_name)
    proj, shape = _projection(gcms_table, model_name, base_fits[m.base_model.name[:3]])
    names = list(shape)
    r0 = proj.solve([shape])[0][0]
    assert any(st is not None and st.any() for st in proj._status)  # bounds are active
    state = proj._last
    eps = 1e-5
    plus = [{**shape, k: shape[k] * (1 + eps)} for k in names]
    minus = [{**shape, k: shape[k] * (1 - eps)} for k in names]
    lobes = proj.lobes(plus + minus)
    steps = np.array([2 * eps * shape[k] for k in names])[:, None, None]
    proj._last = state
    J = proj.jacobian((lobes[: len(names)] - lobes[len(names) :]) / steps)
    assert J.shape == (r0.size, len(names))
    for j, k in enumerate(names):
        fd = (proj.solve([plus[j]])[0][0] - proj.solve([minus[j]])[0][0]) / (2 * eps * shape[k])
        scale = np.abs(fd).max()
        np.testing.assert_allclose(J[:, j] / scale, fd / scale, atol=1e-5, err_msg=k)


def test_seeded_table_fits_are_bit_reproducible(gcms_table) -> None:
    one = fit_color_table(gcms_table, "ggx_table2", seed=1)
    two = fit_color_table(gcms_table, "ggx_table2", seed=1)
    assert one.m2 == two.m2
    assert one.material.params == two.material.params
    lo = {p.name: p.lower for p in one.material.model.parameters}
    hi = {p.name: p.upper for p in one.material.model.parameters}
    for k, v in one.material.params.items():  # every colour and shape inside its bounds
        assert np.all(np.asarray(v) >= lo[k]) and np.all(np.asarray(v) <= hi[k]), k


def test_a_singular_batch_is_solved_by_least_norm() -> None:
    G = np.array([[[1.0, 0.0], [0.0, 0.0]], [[2.0, 0.0], [0.0, 1.0]]])
    h = np.array([[1.0, 0.0], [2.0, 3.0]])
    np.testing.assert_allclose(tp._solve_batch(G, h), [[1.0, 0.0], [1.0, 3.0]])
