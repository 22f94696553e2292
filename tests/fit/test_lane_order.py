"""The fast engine's packing of lanes (``Model.sample_order_key``, ``population_order_key``):
samples and individuals of similar work share a SIMD packet, and no value changes."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.backend import has_llvm
from gonio.fit import engine, make_bounds
from gonio.fit.engine import DrJitCost, NumpyCost, block_order
from gonio.metrics import Target
from gonio.models import Geometry, get_model

needs_llvm = pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend unavailable")


def _directions(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random direction pairs, 5 % of them with the view below the horizon."""
    v = rng.normal(size=(n, 6))
    wi = v[:, :3] / np.linalg.norm(v[:, :3], axis=1, keepdims=True)
    wo = v[:, 3:] / np.linalg.norm(v[:, 3:], axis=1, keepdims=True)
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    wo[rng.random(n) < 0.05, 2] *= -1
    return wi, wo


def _problem(rng: np.random.Generator, n: int, P: int = 40):
    model = get_model("thin_film")
    b = make_bounds(model)
    X = b.from_unit(rng.random((P, b.n)))
    wi, wo = _directions(n, rng)
    fm = model.evaluate(wi, wo, model.unpack(X[0])) * (1 + 0.05 * rng.standard_normal((n, 3)))
    target = Target.build("m2", np.maximum(fm, 0.0), wi[:, 2], weight=rng.random(n) + 0.5)
    return model, X, target, wi[target.rows], wo[target.rows]


def test_block_order_sorts_each_block_and_is_a_permutation(rng) -> None:
    key = rng.random(2500)
    order = block_order(key, block=1000)
    assert np.array_equal(np.sort(order), np.arange(2500))
    for k in range(0, 2500, 1000):  # each block's samples stay in the block, sorted
        part = order[k : k + 1000]
        assert part.min() >= k and part.max() < k + 1000
        assert np.all(np.diff(key[part]) >= 0)
    assert not np.all(np.diff(key[order]) >= 0)  # blocks, not one global sort


@needs_llvm
def test_only_models_with_a_key_are_reordered(rng) -> None:
    wi, wo = _directions(300, rng)
    target = Target.build("m2", np.ones((300, 3)), wi[:, 2])
    assert DrJitCost(get_model("abc"), target, wi, wo)._order is None
    order = DrJitCost(get_model("thin_film"), target, wi, wo)._order
    g = Geometry.from_vectors(wi, wo)
    assert np.array_equal(order, np.argsort(g.cos_d, kind="stable"))
    assert DrJitCost(get_model("thin_film"), target, wi, wo, order_lanes=False)._order is None


@needs_llvm
def test_reordered_lanes_give_the_same_values(rng) -> None:
    """fr and residuals come back in the caller's order, bit for bit as without the packing;
    the sums are those of the numpy reference (they are only added in another order)."""
    model, X, target, wi, wo = _problem(rng, 2600)  # several blocks of 1024
    on = DrJitCost(model, target, wi, wo)
    off = DrJitCost(model, target, wi, wo, order_lanes=False)
    assert not np.array_equal(on._order, np.arange(len(wi)))
    fr_on = np.stack([c.numpy() for c in on.population_fr(X)], -1)
    fr_off = np.stack([c.numpy() for c in off.population_fr(X)], -1)
    assert np.array_equal(fr_on, fr_off)
    ref = model.evaluate_population(X, wi, wo)
    np.testing.assert_allclose(fr_on.reshape(ref.shape), ref, rtol=2e-4, atol=1e-5)
    assert np.array_equal(on.residuals(X[:3]), off.residuals(X[:3]), equal_nan=True)
    np.testing.assert_allclose(on.sums(X), off.sums(X), rtol=1e-12)
    np.testing.assert_allclose(on(X), NumpyCost(model, target, wi, wo)(X), rtol=2e-4)
    omega = rng.random((len(wi), 3))
    np.testing.assert_allclose(on.lobe_sums(X, omega), off.lobe_sums(X, omega), rtol=1e-12)
    np.testing.assert_allclose(
        on.lobe_sums(X, omega), NumpyCost(model, target, wi, wo).lobe_sums(X, omega), rtol=2e-4
    )


@needs_llvm
def test_sorted_population_gives_the_same_sums_bit_for_bit(rng, monkeypatch) -> None:
    """A lane's sums do not depend on where its individual sits among the lanes."""
    monkeypatch.setattr(engine, "_RANK_MIN_SAMPLES", 0)
    model, X, target, wi, wo = _problem(rng, 900, P=64)
    cost = DrJitCost(model, target, wi, wo)
    rank = cost._population_rank(X)
    assert rank is not None and not np.array_equal(rank, np.arange(len(X)))
    key = model.population_order_key(X, cost._population_ref)
    assert np.all(np.diff(key[rank]) >= 0) and np.ptp(key) >= 1.0  # orders do differ
    ranked = cost.sums(X)
    cost._population_ref = None  # the same engine with the individuals as given
    assert np.array_equal(ranked, cost.sums(X), equal_nan=True)


@needs_llvm
def test_small_tables_keep_the_population_order(rng) -> None:
    model, X, target, wi, wo = _problem(rng, 500)
    assert DrJitCost(model, target, wi, wo)._population_rank(X) is None  # key costs > it saves
