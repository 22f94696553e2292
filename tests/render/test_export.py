"""Exports: BRDF Explorer GLSL equals Model.evaluate; Mitsuba XML / Python scenes render alike."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.material import load_material
from gonio.models import MODELS
from gonio.render.export import export_material, scene_for_export
from gonio.render.glsl import SHADERS, evaluate_glsl, shader_source
from gonio.render.images import render_dict
from gonio.render.plugins import ensure_plugins

from .conftest import PARAMS, material

mi = ensure_plugins()


def _dirs(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


#: models whose formula BRDF Explorer's GLSL export does not (yet) hold
NO_GLSL = {"thin_film", "thin_film_spread", "abc_table", "ggx_table", "abc_table2", "ggx_table2"}
NO_GLSL |= {"abc_table2f", "ggx_table2f", "abc_table2c", "ggx_table2c"}


def test_every_analytic_model_has_glsl_or_a_clear_refusal() -> None:
    assert set(SHADERS) == set(MODELS) - NO_GLSL
    for name in NO_GLSL & set(MODELS):
        with pytest.raises(GonioError, match="no GLSL"):
            shader_source(name)


@pytest.mark.parametrize("name", sorted(set(PARAMS) - NO_GLSL))
def test_glsl_equals_model_evaluate(name: str) -> None:
    mat = material(name)
    rng = np.random.default_rng(1)
    wi, wo = _dirs(rng, 3000), _dirs(rng, 3000)  # both hemispheres: horizon masking too
    uniforms = dict(zip(mat.model.flat_names(), mat.vector, strict=True))
    got = evaluate_glsl(shader_source(name), uniforms, wi, wo)
    ref = mat.evaluate(wi, wo)
    assert (ref > 0).mean() > 0.2 and (ref == 0).mean() > 0.5
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-14)


def _parse_brdf_file(text: str) -> tuple[dict[str, tuple[float, float, float]], str]:
    lines = text.splitlines()
    assert lines[0] == "analytic"
    p0, p1 = lines.index("::begin parameters"), lines.index("::end parameters")
    params = {}
    for ln in lines[p0 + 1 : p1]:
        kind, name, lo, hi, default = ln.split()
        assert kind == "float"
        params[name] = (float(lo), float(hi), float(default))
    s0, s1 = lines.index("::begin shader"), lines.index("::end shader")
    return params, "\n".join(lines[s0 + 1 : s1])


@pytest.mark.parametrize("name", ["abc", "lafortune", "ggx", "abc_rgb", "ggx_rgb"])
def test_brdf_file_round_trip(tmp_path: Path, name: str) -> None:
    mat = material(name)
    path = export_material(mat, tmp_path / f"{name}.brdf")
    params, shader = _parse_brdf_file(path.read_text())
    assert list(params) == mat.model.flat_names()
    assert re.search(r"vec3 BRDF\(\s*vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y\s*\)", shader)
    for v, (lo, hi, default) in zip(mat.vector, params.values(), strict=True):
        assert lo <= default <= hi and default == v
    rng = np.random.default_rng(2)
    wi, wo = _dirs(rng, 500), _dirs(rng, 500)
    got = evaluate_glsl(shader, {k: d for k, (_, _, d) in params.items()}, wi, wo)
    np.testing.assert_allclose(got, mat.evaluate(wi, wo), rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize(
    ("line", "why"),
    [
        ("float spec = nh ** 2.0;", "outside the subset"),
        ("float spec = 2 * nh;", "not a float literal"),
        ("float spec = mystery * nh;", "not declared"),
        ("float spec = nh if nh else 0.0;", "outside the subset"),
        ("float spec = L.w;", "member"),
    ],
)
def test_glsl_evaluator_rejects_what_is_not_in_the_subset(line: str, why: str) -> None:
    src = shader_source("ward").replace(
        "    float a2 = alpha * alpha;", f"    {line}\n    float a2 = alpha * alpha;"
    )
    uniforms = dict(zip(material("ward").model.flat_names(), material("ward").vector, strict=True))
    wi = wo = np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(GonioError, match=why):
        evaluate_glsl(src, uniforms, wi, wo)


def test_glsl_evaluator_detects_a_changed_formula() -> None:
    mat = material("ggx")
    uniforms = dict(zip(mat.model.flat_names(), mat.vector, strict=True))
    src = shader_source("ggx").replace("4.0 * max(nl * nv", "3.9 * max(nl * nv")
    rng = np.random.default_rng(3)
    wi, wo = _dirs(rng, 200), _dirs(rng, 200)
    assert not np.allclose(evaluate_glsl(src, uniforms, wi, wo), mat.evaluate(wi, wo))


def test_xml_and_python_exports_render_like_the_dict(tmp_path: Path) -> None:
    mat = material("abc")
    ref = render_dict(scene_for_export(mat, "shapes", spp=4, size=32), spp=4, seed=0)
    xml = export_material(mat, tmp_path / "s.xml", scene="shapes", spp=4, size=32)
    assert '<bsdf type="gonio_abc"' in xml.read_text()
    img = np.array(mi.render(mi.load_file(str(xml)), spp=4, seed=0))[..., :3]
    np.testing.assert_allclose(img, ref, rtol=1e-3, atol=1e-5)  # float32 transform rounding
    py = export_material(mat, tmp_path / "s.py", scene="shapes", spp=4, size=32)
    scene = runpy.run_path(str(py), run_name="gonio_export_test")["SCENE"]
    img = render_dict(scene, spp=4, seed=0)
    np.testing.assert_allclose(img, ref, rtol=1e-3, atol=1e-5)  # float32 transform rounding
    names = {p.name for p in tmp_path.iterdir()}
    assert {"s.xml", "s.py", "gonio-sky-v1.exr", "gonio-torus-v1.ply", "gonio-blob-v1.ply"} <= names


def test_neural_material_exports_as_mitsuba_scene_not_brdf(tmp_path: Path) -> None:
    mat = load_material("nbrdf:pearl-paint")
    xml = export_material(mat, tmp_path / "n.xml", spp=2, size=16)
    assert '<bsdf type="gonio_nbrdf"' in xml.read_text()
    assert mi.load_file(str(xml)) is not None
    with pytest.raises(GonioError, match="analytic models"):
        export_material(mat, tmp_path / "n.brdf")
    assert not (tmp_path / "n.brdf").exists()


def test_bad_export_paths(tmp_path: Path) -> None:
    with pytest.raises(GonioError, match=r"\.xml, \.py or \.brdf"):
        export_material(material("ward"), tmp_path / "x.obj")
    with pytest.raises(GonioError, match="does not exist"):
        export_material(material("ward"), tmp_path / "no" / "x.xml")
    assert list(tmp_path.iterdir()) == []
