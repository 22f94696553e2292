"""The fast engine's lane row (``gonio.fit.engine.fields_read``): each sample's row holds only
the geometry fields the model's formula reads, probed from the formula itself."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from gonio.backend import NUMPY, has_llvm
from gonio.fit import make_bounds
from gonio.fit.engine import _SCALARS, DrJitCost, fields_read
from gonio.metrics import Target
from gonio.models import MODELS, Geometry
from gonio.models.ggx import GGX

needs_llvm = pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend unavailable")
FITTABLE = [n for n, m in MODELS.items() if m.fittable]


def _directions(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    v = rng.normal(size=(2, n, 3))
    v[..., 2] = np.abs(v[..., 2])
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    return v[0], v[1]


def _fr(model: Any, g: Geometry, X: np.ndarray) -> np.ndarray:
    q = model.population_params(X)
    return np.stack(np.broadcast_arrays(*model.fr(NUMPY, g, q)))


@pytest.mark.parametrize("name", FITTABLE)
def test_the_fields_read_give_the_same_values(name: str, rng) -> None:
    """Only the probed fields kept (the others ``None``, so any other read raises): the same
    fr as the full geometry, at random parameters (not the probe's mid-bound ones) and
    directions (not the probe's)."""
    model = MODELS[name]
    X = make_bounds(model).from_unit(rng.random((4, make_bounds(model).n)))
    wi, wo = _directions(300, rng)
    g = Geometry.from_vectors(wi[None], wo[None])  # (1, N): broadcast against (P, 1)
    g = dataclasses.replace(g, model_terms=model.sample_terms(NUMPY, g))
    kept = fields_read(model)
    assert {"cos_i", "cos_o"} <= set(kept) <= set(_SCALARS)
    dropped = dataclasses.replace(g, **{f: None for f in _SCALARS if f not in kept})
    np.testing.assert_array_equal(_fr(model, dropped, X), _fr(model, g, X))


class _ReadsSin2D(GGX):
    """GGX that darkens where theta_d > 30 deg: ``sin2_d`` read only inside a ``where``."""

    name = "ggx_reads_sin2_d"

    def rgb(self, ops: Any, g: Geometry, q: Any) -> tuple[Any, Any, Any]:
        r, gg, b = super().rgb(ops, g, q)
        return r, gg, ops.where(g.sin2_d > 0.25, 0.5 * b, b)


def test_the_probe_finds_a_field_read_only_in_a_branch() -> None:
    assert "sin2_d" not in fields_read(MODELS["ggx"])
    assert "sin2_d" in fields_read(_ReadsSin2D())


def test_the_colour_tables_read_their_angles_from_the_sample_terms() -> None:
    """With the knot intervals precomputed, the tables read their base lobe's fields only."""
    for table, base in (("abc_table2f", "abc"), ("ggx_table2", "ggx")):
        assert fields_read(MODELS[table]) == fields_read(MODELS[base])
        assert "sin2_d" not in fields_read(MODELS[table])


@needs_llvm
@pytest.mark.parametrize("name", ["abc", "lafortune", "abc_table2", "ggx_table2f", "thin_film"])
def test_the_lane_row_changes_no_value(name: str, rng) -> None:
    """The engine's row of read fields (+ sample terms) against the row of all 8 fields:
    per-sample fr and the fused sums bit for bit."""
    model = MODELS[name]
    b = make_bounds(model)
    X = b.from_unit(rng.random((6, b.n)))
    wi, wo = _directions(700, rng)
    fm = np.maximum(model.evaluate(wi, wo, model.unpack(X[0])), 0.0)
    target = Target.build("m2", fm * (1 + 0.05 * rng.standard_normal(fm.shape)), wi[:, 2])
    wi, wo = wi[target.rows], wo[target.rows]
    row = DrJitCost(model, target, wi, wo)
    full = DrJitCost(model, target, wi, wo, all_fields=True)

    def gathered(cost: DrJitCost) -> int:  # entries per lane, both rows
        return cost._row_len + (0 if cost._terms is None else cost._n_terms)

    assert gathered(row) < gathered(full)
    if model.sample_terms(NUMPY, Geometry.from_vectors(wi[:2], wo[:2])) is not None:
        assert row._terms is None and full._terms is not None  # merged into the one row
    for a, c in zip(row.population_fr(X), full.population_fr(X), strict=True):
        np.testing.assert_array_equal(a.numpy(), c.numpy())
    np.testing.assert_array_equal(row.sums(X), full.sums(X))
