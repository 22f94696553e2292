"""OpenPBR/MaterialX and USD files: the libraries validate and open them; round trips; thin film."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.export import thin_film as tf
from gonio.export.brdfs import TARGET_MODELS
from gonio.export.gltf import read_gltf, write_gltf
from gonio.export.openpbr import (
    from_gltf,
    read_inputs,
    read_openpbr,
    to_gltf_params,
    to_openpbr_params,
    validate_document,
    write_openpbr,
)
from gonio.export.usd import read_usd, write_usd
from gonio.material import Material

HOSTILE = 'ink "B" <i>&amp; -- ]]>'
GLTF = {
    "base_color": [0.2123456789, 0.33, 0.47],
    "metallic": 0.125,
    "roughness": 0.41,
    "ior": 1.63,
    "specular": 0.83,
    "specular_color": [1.0, 0.9, 1.7],
}
USD = {
    "diffuse_color": [0.2, 0.31234567, 0.4],
    "metallic": 0.05,
    "roughness": 0.45,
    "ior": 1.52,
    "clearcoat": 0.7,
    "clearcoat_roughness": 0.12,
}


def _f32(params: dict) -> dict:
    return {
        k: [float(np.float32(c)) for c in v] if isinstance(v, list) else float(np.float32(v))
        for k, v in params.items()
    }


def test_openpbr_document_validates_and_round_trips(tmp_path: Path) -> None:
    import MaterialX as mx

    m = Material(TARGET_MODELS["gltf_pbr"], GLTF, name=HOSTILE)
    film = tf.to_openpbr(tf.ThinFilm(1.0, 1.45, 350.0))
    with np.printoptions(legacy="1.13"):  # what importing colour-science sets
        a = write_openpbr(m, tmp_path / "a.mtlx", thin_film=film)
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(a))
    validate_document(doc)  # against MaterialX's own library, in a second reading
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    doc.setDataLibrary(lib)
    shader = doc.getNodes("open_pbr_surface")[0]
    assert shader.getNodeDef().getName() == "ND_open_pbr_surface_surfaceshader"
    back = read_openpbr(a)  # gonio's OpenPBR model of the document's inputs (its film too)
    assert back.name == HOSTILE and back.model.name == "openpbr_surface_film"
    base = {k: v for k, v in back.params.items() if not k.startswith("thin_film")}
    assert base == to_openpbr_params(from_gltf(_f32(GLTF)))  # float32 exactly
    assert back.params["thin_film_thickness"] == pytest.approx(0.35, rel=1e-6)
    inputs, _ = read_inputs(a)
    assert inputs["thin_film_thickness"] == pytest.approx(0.35, rel=1e-7)  # micrometres
    gltf_back = Material(TARGET_MODELS["gltf_pbr"], to_gltf_params(inputs), name=HOSTILE)
    assert gltf_back.params == _f32(GLTF)
    b = write_openpbr(gltf_back, tmp_path / "b.mtlx", thin_film=film)
    assert a.read_bytes() == b.read_bytes()


def test_openpbr_validation_rejects_a_wrong_input(tmp_path: Path) -> None:
    import MaterialX as mx

    doc = mx.createDocument()
    node = doc.addNode("open_pbr_surface", "x", "surfaceshader")
    node.setInputValue("specular_iorr", 1.5)  # a typo MaterialX must refuse
    with pytest.raises(GonioError, match="specular_iorr"):
        validate_document(doc)
    (tmp_path / "bad.mtlx").write_text(mx.writeToXmlString(doc))
    with pytest.raises(GonioError, match="bad"):
        read_openpbr(tmp_path / "bad.mtlx")


def test_openpbr_mapping_is_invertible() -> None:
    assert to_gltf_params(from_gltf(GLTF)) == GLTF


def test_usd_stage_opens_and_round_trips(tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom, UsdShade

    from gonio.export.openpbr import from_usd_preview

    m = Material(TARGET_MODELS["usd_preview"], USD, name=HOSTILE)
    a = write_usd(m, tmp_path / "a.usda", openpbr=from_usd_preview(USD))
    stage = Usd.Stage.Open(str(a))
    sphere = stage.GetPrimAtPath("/Root/Sphere")
    assert sphere.IsA(UsdGeom.Sphere)
    bound, _ = UsdShade.MaterialBindingAPI(sphere).ComputeBoundMaterial()
    assert bound.GetPrim().GetCustomDataByKey("gonio:name") == HOSTILE
    assert bound.GetSurfaceOutput("mtlx").HasConnectedSource()
    back, mx_inputs = read_usd(a)
    assert back.name == HOSTILE and back.params == _f32(USD)
    assert mx_inputs["coat_weight"] == pytest.approx(0.7) and "specular_ior" in mx_inputs
    b = write_usd(back, tmp_path / "b.usda", openpbr=from_usd_preview(back.params))
    assert a.read_bytes() == b.read_bytes()


def _bound_preview(path: Path) -> tuple:
    """usd-core's own reading: the stage (which must outlive its prims), the sphere's bound
    material and its surface shader."""
    from pxr import Usd, UsdShade

    stage = Usd.Stage.Open(str(path))
    sphere = stage.GetPrimAtPath("/Root/Sphere")
    bound, _ = UsdShade.MaterialBindingAPI(sphere).ComputeBoundMaterial()
    return stage, bound, bound.ComputeSurfaceSource()[0]


def test_usd_specular_workflow_stage_has_its_inputs_and_round_trips(tmp_path: Path) -> None:
    """A ``usd_preview_specular`` fit is written with ``useSpecularWorkflow = 1`` and its
    ``specularColor`` (no metallic), usd-core reads those inputs, and read_usd gives the same
    model back (before, every stage was written and read in the metallic workflow)."""
    spec = {**{k: v for k, v in USD.items() if k != "metallic"}, "specular_color": [0.6, 0.4, 0.1]}
    m = Material(TARGET_MODELS["usd_preview_specular"], spec, name="pearl ink")
    a = write_usd(m, tmp_path / "a.usda")
    _stage, bound, shader = _bound_preview(a)
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
    assert shader.GetInput("useSpecularWorkflow").Get() == 1
    assert list(shader.GetInput("specularColor").Get()) == pytest.approx([0.6, 0.4, 0.1])
    assert not shader.GetInput("metallic")  # the specular workflow has none
    assert bound.GetPrim().GetCustomDataByKey("gonio:model") == "usd_preview_specular"
    back, _ = read_usd(a)
    assert back.model.name == "usd_preview_specular" and back.params == _f32(spec)
    # the metallic workflow's stage says so too
    metal = write_usd(Material(TARGET_MODELS["usd_preview"], USD), tmp_path / "m.usda")
    _stage, _, s = _bound_preview(metal)
    assert s.GetInput("useSpecularWorkflow").Get() == 0 and not s.GetInput("specularColor")
    assert read_usd(metal)[0].model.name == "usd_preview"


def test_usd_refuses_an_unknown_workflow(tmp_path: Path) -> None:
    a = write_usd(Material(TARGET_MODELS["usd_preview"], USD), tmp_path / "a.usda")
    a.write_text(a.read_text().replace("useSpecularWorkflow = 0", "useSpecularWorkflow = 2"))
    with pytest.raises(GonioError, match="useSpecularWorkflow = 2"):
        read_usd(a)


def test_usd_refuses_other_files(tmp_path: Path) -> None:
    (tmp_path / "x.usda").write_text("#usda 1.0\n")
    with pytest.raises(GonioError, match="UsdPreviewSurface"):
        read_usd(tmp_path / "x.usda")
    with pytest.raises(GonioError, match="usda"):
        write_usd(Material(TARGET_MODELS["usd_preview"], USD), tmp_path / "x.usd")


def test_thin_film_units_and_round_trips() -> None:
    film = tf.ThinFilm(0.8, 1.38, 420.0)
    g = tf.to_gltf(film)
    assert g["iridescenceThicknessMaximum"] == 420.0 and g["iridescenceIor"] == 1.38
    o = tf.to_openpbr(film)
    assert o["thin_film_thickness"] == pytest.approx(0.42)  # um, not nm
    assert tf.from_gltf(g) == film
    assert tf.from_openpbr(o).thickness_nm == pytest.approx(420.0)
    assert tf.from_gltf({}) == tf.ThinFilm(0.0, 1.3, 400.0)  # glTF defaults
    with pytest.raises(GonioError, match="ior"):
        tf.ThinFilm(1.0, 0.5, 100.0)


def test_a_registered_thin_film_model_reaches_the_gltf_file(tmp_path: Path) -> None:
    # any model can register its film's parameter names (thickness in micrometres here);
    # gonio's own thin_film is registered by gonio.export.thin_film
    tf.register_thin_film("film_test", tf.ThinFilmKeys("d_um", "n_film", thickness_scale=1000.0))
    try:
        film = tf.thin_film_of("film_test", {"d_um": 0.31, "n_film": 1.47})
        assert film == tf.ThinFilm(1.0, 1.47, 310.0)
        m = Material(TARGET_MODELS["gltf_pbr"], GLTF)
        path = write_gltf(m, tmp_path / "f.gltf", iridescence=tf.to_gltf(film))
        _, ext = read_gltf(path)
        assert tf.from_gltf(ext["KHR_materials_iridescence"]) == film
        with pytest.raises(GonioError, match="n_film"):
            tf.thin_film_of("film_test", {"d_um": 0.31})
    finally:
        del tf.THIN_FILM_MODELS["film_test"]
    assert tf.thin_film_of("ggx", {"alpha": 0.1}) is None
    assert tf.thin_film_of("thin_film", {"d": 350.0, "eta_film": 1.45}) == tf.ThinFilm(
        1.0, 1.45, 350.0
    )


def test_specular_workflow_maps_to_an_openpbr_dielectric() -> None:
    """``from_usd_preview`` of a specular-workflow fit (no metallic): a dielectric whose
    ``specular_ior`` gives F0 = max(specularColor) and whose tint is the rest."""
    from gonio.export.openpbr import from_usd_preview

    spec = {
        **{k: v for k, v in USD.items() if k != "metallic"},
        "specular_color": [0.08, 0.04, 0.02],
    }
    out = from_usd_preview(spec)
    r = (out["specular_ior"] - 1.0) / (out["specular_ior"] + 1.0)
    assert out["base_metalness"] == 0.0 and r * r == pytest.approx(0.08)
    assert out["specular_color"] == pytest.approx([1.0, 0.5, 0.25])
    assert from_usd_preview(USD)["base_metalness"] == USD["metallic"]
