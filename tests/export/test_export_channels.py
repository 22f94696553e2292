"""Export colours (Eq. EX.1): a camera-RGB or XYZ material reaches the files as linear sRGB."""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color.characterisation import Characterisation
from gonio.errors import GonioError
from gonio.export.channels import srgb_table, with_characterisation
from gonio.export.gltf import read_gltf
from gonio.export.targets import export_to, source_table
from gonio.material import Material
from gonio.models import get_model

runner = CliRunner()
GGX = {"kd": [0.15, 0.25, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.2, "eta": 1.5}
#: a linear camera (camera RGB -> XYZ) with an illuminant-A-like white: not sRGB, not D65
CAMERA = Characterisation(
    matrix=np.array([[0.52, 0.32, 0.14], [0.25, 0.68, 0.07], [0.02, 0.12, 0.21]]),
    white_xyz=np.array([0.98, 1.0, 0.35]),
    source="test camera",
)
SRGB = colour.RGB_COLOURSPACES["sRGB"]


def _camera_of(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB -> the test camera's RGB with the same CIELAB (Eq. EX.1 inverted), by
    colour-science's sRGB matrix: the independent route."""
    xyz = np.asarray(rgb) @ np.asarray(SRGB.matrix_RGB_to_XYZ).T
    d65 = np.asarray(SRGB.matrix_RGB_to_XYZ).sum(axis=1)
    return np.linalg.solve(CAMERA.matrix, (xyz * (CAMERA.white_xyz / d65)).T).T


def _camera_ggx() -> Material:
    """The GGX paint in the test camera's RGB: the same BRDF (GGX is linear in kd, ks)."""
    params = dict(GGX, kd=list(_camera_of(GGX["kd"])), ks=list(_camera_of(GGX["ks"])))
    assert min(params["kd"] + params["ks"]) > 0  # a physical material in either space
    return with_characterisation(
        Material(get_model("ggx"), params, name="ggx-paint", channels="camera_rgb"), CAMERA
    )


def test_conversion_keeps_every_colours_cielab() -> None:
    """Eq. EX.1 on XYZ data of a non-D65 white: CIELAB of the converted sRGB under D65 equals
    CIELAB of the source under its white (colour-science's XYZ_to_Lab, both sides)."""
    white = np.array([1.0985, 1.0, 0.3558])  # illuminant A
    mat = Material(get_model("ggx"), GGX, channels="xyz", provenance={"white_xyz": white.tolist()})
    table = source_table(Material(get_model("ggx"), GGX))
    out = srgb_table(mat, table)
    assert out.channels == "srgb_linear" and out.meta["converted_from"] == "xyz"
    beta_in, beta_out = np.pi * table.rgb, np.pi * out.rgb
    lab_in = colour.XYZ_to_Lab(beta_in * white, colour.XYZ_to_xy(white))
    xyz_out = beta_out @ np.asarray(SRGB.matrix_RGB_to_XYZ).T
    white_out = np.asarray(SRGB.matrix_RGB_to_XYZ).sum(axis=1)  # XYZ of sRGB (1, 1, 1)
    lab_out = colour.XYZ_to_Lab(xyz_out, colour.XYZ_to_xy(white_out))
    np.testing.assert_allclose(lab_out, lab_in, atol=1e-6)
    srgb = Material(get_model("ggx"), GGX, channels="srgb_linear")
    assert srgb_table(srgb, table) is table  # linear sRGB: nothing to convert


def test_a_camera_material_exports_the_same_gltf_as_its_srgb_twin(tmp_path: Path) -> None:
    """The camera-RGB twin of a linear-sRGB material (the same BRDF, other primaries and white)
    exports to the same glTF base colour and the same ΔE00 as the sRGB one: the file holds
    linear sRGB, and the fidelity is the target's BRDF, not the channel space."""
    twin = export_to(_camera_ggx(), "gltf", tmp_path / "camera.gltf")
    ref = export_to(Material(get_model("ggx"), GGX, name="ggx-paint"), "gltf", tmp_path / "s.gltf")
    got, want = read_gltf(twin.path)[0].params, read_gltf(ref.path)[0].params
    np.testing.assert_allclose(got["base_color"], want["base_color"], rtol=0.02, atol=2e-3)
    assert max(twin.de00.values()) == pytest.approx(max(ref.de00.values()), abs=0.15)
    assert "converted from camera_rgb" in twin.limitation()
    assert "converted" not in ref.limitation()


def test_camera_rgb_without_a_characterisation_is_refused_before_any_file(tmp_path: Path) -> None:
    mat = Material(get_model("ggx"), GGX, channels="camera_rgb")
    with pytest.raises(GonioError, match="characterisation"):
        export_to(mat, "gltf", tmp_path / "x.gltf")
    assert not list(tmp_path.iterdir())


def test_the_plugin_scene_carries_the_conversion_and_says_so(tmp_path: Path) -> None:
    """The gonio plugin scene writes the camera-RGB model itself with Eq. EX.1's 3×3, which
    the plugin applies (``tests/render/test_plugins.py``); camera RGB it cannot convert is
    refused before any file."""
    r = export_to(_camera_ggx(), "mitsuba", tmp_path / "scene.xml")
    assert "the plugin converts them to linear sRGB" in r.limitation()
    assert "to_srgb_00" in r.path.read_text()
    bare = Material(get_model("ggx"), GGX, channels="camera_rgb")
    with pytest.raises(GonioError, match="characterisation"):
        export_to(bare, "mitsuba", tmp_path / "bare.xml")
    assert not (tmp_path / "bare.xml").exists()


def test_cli_export_takes_a_characterisation(tmp_path: Path) -> None:
    src = tmp_path / "cam.json"
    Material(get_model("ggx"), GGX, name="cam", channels="camera_rgb").save(src)
    out = tmp_path / "cam.gltf"
    res = runner.invoke(app, ["export", str(src), "--to", "gltf", "-o", str(out)])
    assert res.exit_code != 0 and "characterisation" in res.output and not out.exists()
    res = runner.invoke(
        app, ["export", str(src), "--to", "gltf", "-o", str(out), "--characterisation",
              "nikon-d200"]
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert out.is_file() and "converted from camera_rgb" in res.output


def test_a_colour_table_fit_keeps_the_cameras_characterisation() -> None:
    """A table fit of camera-RGB data records the characterisation, as the analytic fits do,
    so `gonio color` and `gonio export` can turn its colours into CIELAB."""
    from gonio.fit.color_table import fit_color_table
    from gonio.material import sample_material

    table = sample_material(_camera_ggx(), theta_i=(0.0, 20.0, 40.0), step=2.0)
    table.meta.update(channels="camera_rgb", characterisation=CAMERA.to_dict())
    res = fit_color_table(table, "ggx_table", seed=1)
    assert res.material.provenance["characterisation"] == CAMERA.to_dict()


def test_the_brdf_explorer_shader_returns_the_srgb_twins_values(tmp_path: Path) -> None:
    """The .brdf file of a camera-RGB material wraps its GLSL in Eq. EX.1's 3×3: evaluated
    (gonio's GLSL-subset evaluator) it gives the linear-sRGB twin's shader values."""
    from gonio.render.glsl import evaluate_glsl

    def shader(m: Material, name: str) -> tuple[str, dict[str, float], object]:
        r = export_to(m, "brdf", tmp_path / name)
        text = r.path.read_text()
        src = text.split("::begin shader\n", 1)[1].split("::end shader", 1)[0]
        vals = dict(zip(m.model.flat_names(), m.model.pack(m.params), strict=True))
        return src, {k: float(v) for k, v in vals.items()}, r

    cam_src, cam_vals, r = shader(_camera_ggx(), "cam.brdf")
    srgb_src, srgb_vals, _ = shader(Material(get_model("ggx"), GGX, name="p"), "srgb.brdf")
    assert "gonio_fr" in cam_src and "gonio_fr" not in srgb_src
    assert "the shader converts them to linear sRGB" in r.limitation()
    rng = np.random.default_rng(8)
    wi, wo = (np.abs(rng.normal(size=(500, 3))) for _ in range(2))
    wi, wo = (w / np.linalg.norm(w, axis=1, keepdims=True) for w in (wi, wo))
    got = evaluate_glsl(cam_src, cam_vals, wi, wo)
    want = evaluate_glsl(srgb_src, srgb_vals, wi, wo)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
