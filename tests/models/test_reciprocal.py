"""The reciprocal part of a material (Eq. RC.1): definition, identity on reciprocal models,
JSON and spec round trips, Dr.Jit path, bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gonio.backend import has_llvm
from gonio.directions import normalize
from gonio.errors import GonioError
from gonio.material import Material, load_material, reciprocal_material
from gonio.models import Geometry, get_model
from gonio.models.reciprocal import reciprocal_model


def pairs(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        v = normalize(rng.normal(size=(n, 3)))
        v[:, 2] = np.abs(v[:, 2]) + 0.05
        out.append(normalize(v))
    return out[0], out[1]


def test_is_the_average_of_both_orientations():
    raw = load_material("nbrdf:irid-flake-paint1")
    rec = reciprocal_material(raw)
    wi, wo = pairs(2000)
    want = 0.5 * (raw.evaluate(wi, wo) + raw.evaluate(wo, wi))
    np.testing.assert_allclose(rec.evaluate(wi, wo), want, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rec.evaluate(wi, wo), rec.evaluate(wo, wi))
    assert np.abs(raw.evaluate(wi, wo) - want).max() > 1e-2  # the network is not reciprocal
    assert rec.name == "nbrdf:irid-flake-paint1#reciprocal" and rec.channels == raw.channels


@pytest.mark.parametrize("name", ["abc", "ggx_table2", "thin_film", "lafortune"])
def test_identity_on_reciprocal_models(name):
    m = get_model(name)
    mat = Material(m, m.default_params())
    wi, wo = pairs(500)
    np.testing.assert_allclose(
        reciprocal_material(mat).evaluate(wi, wo), mat.evaluate(wi, wo), rtol=1e-12, atol=1e-15
    )
    assert reciprocal_model(reciprocal_model(m)).inner is m  # idempotent


def test_json_and_spec_round_trip(tmp_path):
    rec = load_material("nbrdf:pearl-paint#reciprocal")
    rec.save(tmp_path / "r.json")
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["model"] == "nbrdf" and d["reciprocal"] is True
    back = load_material(tmp_path / "r.json")
    wi, wo = pairs(200)
    np.testing.assert_array_equal(back.evaluate(wi, wo), rec.evaluate(wi, wo))
    abc = reciprocal_material(Material(get_model("abc"), get_model("abc").default_params()))
    abc.save(tmp_path / "a.json")
    assert load_material(tmp_path / "a.json").is_reciprocal_part


def test_bad_inputs(tmp_path):
    with pytest.raises(GonioError, match="unknown option '#recip'"):
        load_material("nbrdf:pearl-paint#recip")
    d = Material(get_model("abc"), get_model("abc").default_params()).to_dict()
    (tmp_path / "b.json").write_text(json.dumps({**d, "reciprocal": "yes"}))
    with pytest.raises(GonioError, match="'reciprocal' = 'yes' must be true or false"):
        load_material(tmp_path / "b.json")


@pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend not available")
def test_drjit_matches_numpy():
    from drjit.llvm import Float

    from gonio.backend import drjit_ops

    rec = load_material("nbrdf:cc-ibiza-sunset#reciprocal")
    wi, wo = pairs(2000)
    ref = rec.evaluate(wi, wo)
    ops = drjit_ops()
    g = Geometry.from_components(
        ops, [Float(wi[:, k]) for k in range(3)], [Float(wo[:, k]) for k in range(3)]
    )
    out = np.stack([np.array(c, dtype=np.float64) for c in rec.model.fr(ops, g, {})], -1)
    big = ref > 1e-2  # float32 network: relative 1e-5 typical
    assert (np.abs(out - ref) / np.maximum(ref, 1e-30))[big].max() < 1e-4
