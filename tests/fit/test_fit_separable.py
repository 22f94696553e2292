"""Variable projection: the 2x2 box solver and the projected scales against independent solvers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from gonio.data import published_fit
from gonio.fit import fit
from gonio.fit.problem import FitProblem
from gonio.fit.separable import solve_box_2x2
from gonio.material import Material, sample_material
from gonio.models import get_model

BMP = published_fit("abc", "blue-metallic-paint")


def test_box_solver_matches_bounded_least_squares(rng: np.random.Generator) -> None:
    for _ in range(300):
        M = rng.normal(size=(20, 2)) * rng.uniform(0.1, 10, 2)
        y = rng.normal(size=20) * 3
        lo = rng.uniform(-2, 0.5, 2)
        hi = lo + rng.uniform(0.0, 3, 2)
        S = M.T @ M
        r = M.T @ y
        d, s = solve_box_2x2(S[0, 0], S[0, 1], S[1, 1], r[0], r[1], lo[0], hi[0], lo[1], hi[1])
        ref = lsq_linear(M, y, bounds=(lo, hi + 1e-15), method="bvls").x

        def q(x, M=M, y=y):
            return float(np.sum((M @ x - y) ** 2))

        assert q(np.array([float(d), float(s)])) <= q(ref) + 1e-9 * max(1.0, q(ref))
        assert lo[0] <= d <= hi[0] and lo[1] <= s <= hi[1]


@pytest.fixture(scope="module")
def table():
    return sample_material(
        Material(get_model("abc"), BMP), geometry="capture", points=150, noise=0.02, seed=5
    )


@pytest.mark.parametrize("engine", ["numpy", "auto"])
def test_projection_gives_the_m1_optimal_scales(table, engine: str) -> None:
    """For M1 the linearisation is exact: projected kd, A = bounded weighted least squares."""
    prob = FitProblem(table, "abc", "m1", engine=engine)
    rng = np.random.default_rng(2)
    U = rng.random((6, prob.n))
    X = prob.bounds.from_unit(prob.project_unit(U))
    model = get_model("abc")
    names = list(prob.bounds.names)
    cos = prob.target.cos_i
    w = np.sqrt(prob.target.weight)
    for k in range(len(U)):
        q = model.unpack(X[k])
        lobe = model.evaluate(prob.wi, prob.wo, dict(q, kd=[0.0] * 3, A=[1.0] * 3))[:, 0]
        for c, ch in enumerate("rgb"):
            M = np.stack([w * cos / np.pi, w * cos * lobe], -1)
            y = w * cos * prob.target.measured[:, c]
            lo = [
                prob.bounds.lower[names.index(f"kd_{ch}")],
                prob.bounds.lower[names.index(f"A_{ch}")],
            ]
            hi = [
                prob.bounds.upper[names.index(f"kd_{ch}")],
                prob.bounds.upper[names.index(f"A_{ch}")],
            ]
            ref = lsq_linear(M, y, bounds=(lo, hi), method="bvls").x

            def cost(x, M=M, y=y):
                return float(np.sum((M @ x - y) ** 2))

            got = np.array([q["kd"][c], q["A"][c]])
            assert cost(got) <= cost(ref) * (1 + 1e-4) + 1e-14
        # the nonlinear coordinates are untouched
        for name in ("B", "C", "eta"):
            j = names.index(name)
            assert X[k, j] == pytest.approx(prob.bounds.from_unit(U)[k, j], rel=1e-12)


def test_paper_ga_is_still_available_and_reproducible(table) -> None:
    a = fit(table, "abc", "m2", "ga", seed=3, separable=False, max_generations=30)
    b = fit(table, "abc", "m2", "ga", seed=3, separable=False, max_generations=30)
    assert np.array_equal(a.x, b.x)
    assert a.material.provenance["separable"] is False
    c = fit(table, "abc", "m2", "ga", seed=3)
    assert c.material.provenance["separable"] is True
    assert c.fun <= a.fun


def test_material_provenance_records_the_run(table, tmp_path) -> None:
    from gonio.material import load_material

    res = fit(table, "abc", "m1", "ga", seed=1, max_generations=20)
    back = load_material(res.material.save(tmp_path / "m.json"))
    prov = back.provenance
    assert prov["nit"] == res.nit and prov["time_s"] == pytest.approx(res.time_s)
    assert prov["history"]["best"] == pytest.approx(res.history["best"])
    assert prov["history"]["best"][-1] >= res.fun * (1 - 1e-5)  # float32 GA vs float64 final


@pytest.mark.parametrize("engine", ["numpy", "auto"])
@pytest.mark.parametrize("metric", ["m1", "rmse", "m2", "cbrt"])
def test_cost_of_the_projected_population_equals_a_full_evaluation(
    table, metric: str, engine: str
) -> None:
    """M1/RMSE: the projected costs come from the projection's sums (closed form, no kernel);
    other metrics: one more evaluation. Either way they are the float64 reference costs."""
    prob = FitProblem(table, "abc", metric, engine=engine)
    U = prob.project_unit(np.random.default_rng(8).random((40, prob.n)))
    X = prob._projected[1]
    assert (prob._projected[2] is not None) == (metric in ("m1", "rmse"))
    nfev = prob.nfev
    fast = prob.cost_unit(U)
    assert prob.nfev == nfev + len(U)
    reference = np.array([prob.cost64(x) for x in X])  # float64 numpy, full evaluation
    exact = engine == "numpy" or metric in ("m1", "rmse")  # float64 sums of the lobe
    np.testing.assert_allclose(fast, reference, rtol=2e-6 if exact else 1e-4)
    if engine == "numpy":
        np.testing.assert_allclose(fast, reference, rtol=1e-9)
    np.testing.assert_allclose(prob.cost_unit(U.copy()), fast, rtol=1e-4)  # not the cached one


def test_linearised_costs_are_m2_linearised_at_the_data(table) -> None:
    """The hybrid's GA phase scores M2 by sum_c sqrt(sum_n w t'(fm)^2 (fe - fm)^2)."""
    prob = FitProblem(table, "abc", "m2")
    prob.linearised = True
    U = prob.project_unit(np.random.default_rng(3).random((8, prob.n)))
    got = prob.cost_unit(U)
    model, t = get_model("abc"), prob.target
    fe = model.evaluate_population(prob._projected[1], prob.wi, prob.wo)  # (P, N, 3)
    slope = prob.target.cos_i[:, None] / (1.0 + t.measured * prob.target.cos_i[:, None])
    sums = np.einsum("n,pnc->pc", t.weight, (slope * (fe - t.measured)) ** 2)
    np.testing.assert_allclose(got, np.sqrt(sums).sum(axis=1) * 1.0, rtol=1e-4)
    assert not np.allclose(got, prob.cost(prob._projected[1]), rtol=1e-3)  # not M2 itself


def test_hybrid_under_m2_polishes_the_metric_itself(table) -> None:
    hybrid = fit(table, "abc", "m2", "hybrid", seed=2)
    ga = fit(table, "abc", "m2", "ga", seed=2)
    assert "linearised" in hybrid.material.provenance["ga_metric"]
    assert hybrid.fun <= ga.fun * (1 + 1e-9)
    assert "ga_metric" not in fit(table, "abc", "m1", "hybrid", seed=2).material.provenance
