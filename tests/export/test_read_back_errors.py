"""A target file with a bad value is one GonioError that names the file.

Each reader got a file gonio wrote, edited by hand (as a user or another tool may): a NaN
input, a value that is not a number, a stage USD cannot parse. Before, these came out as
pxr's ``Tf.ErrorException`` with its C++ source line, a bare ``ValueError``, or a
``ModelError`` that did not say which file held the value.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from gonio.errors import GonioError
from gonio.export.brdfs import TARGET_MODELS
from gonio.export.gltf import read_gltf, write_gltf
from gonio.export.mitsuba_native import read_native, write_native
from gonio.export.usd import read_usd, write_usd
from gonio.material import Material

GLTF = {"base_color": [0.2, 0.3, 0.4], "metallic": 0.1, "roughness": 0.4, "ior": 1.5,
        "specular": 1.0, "specular_color": [1.0, 1.0, 1.0]}  # fmt: skip
USD = {"diffuse_color": [0.2, 0.3, 0.4], "specular_color": [0.5, 0.4, 0.1], "roughness": 0.4,
       "ior": 1.5, "clearcoat": 0.0, "clearcoat_roughness": 0.1}  # fmt: skip
BLEND = {"kd": [0.1, 0.2, 0.3], "ks": [0.5, 0.5, 0.5], "alpha": 0.2, "eta": 1.5, "k": 0.0}


def _gltf(tmp: Path, edit: Callable[[dict], None]) -> Path:
    p = write_gltf(Material(TARGET_MODELS["gltf_pbr"], GLTF), tmp / "m.gltf")
    d = json.loads(p.read_text())
    edit(d["materials"][0])
    p.write_text(json.dumps(d))
    return p


def _usd(tmp: Path, old: str, new: str) -> Path:
    p = write_usd(Material(TARGET_MODELS["usd_preview_specular"], USD), tmp / "m.usda")
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    return p


def _native(tmp: Path, weight: str) -> Path:
    """The native scene with the blend weight's value replaced by ``weight``."""
    p = write_native(Material(TARGET_MODELS["mitsuba_blend"], BLEND), tmp / "m.xml", size=16)
    text, n = re.subn(r'(<float name="weight" value=")[^"]*"', rf'\g<1>{weight}"', p.read_text())
    assert n == 1
    p.write_text(text)
    return p


CASES = {
    "glTF NaN roughness": (
        lambda t: _gltf(t, lambda m: m["pbrMetallicRoughness"].update(roughnessFactor="NaN")),
        read_gltf,
        "not finite",
    ),
    "glTF ior not a number": (
        lambda t: _gltf(t, lambda m: m["extensions"].update(KHR_materials_ior={"ior": "x"})),
        read_gltf,
        "not a number",
    ),
    "USD NaN roughness": (
        lambda t: _usd(t, "float inputs:roughness = 0.4", "float inputs:roughness = nan"),
        read_usd,
        "'roughness' is not finite",
    ),
    "USD colour of 4": (
        lambda t: _usd(t, "specularColor = (0.5, 0.4, 0.1)", "specularColor = (1, 2, 3, 4)"),
        read_usd,
        "USD cannot open the stage (Tuple dimensions error",
    ),
    "USD input without a value": (
        lambda t: _usd(t, "float inputs:roughness = 0.4", "float inputs:roughness"),
        read_usd,
        "input 'roughness' has no value",
    ),
    "USD syntax": (
        lambda t: _usd(t, "#usda 1.0", "#usda 1.0\n(\n"),
        read_usd,
        "USD cannot open the stage (",
    ),
    "Mitsuba NaN weight": (
        lambda t: _native(t, "nan"),
        read_native,
        "is not finite",
    ),
    "Mitsuba weight not a number": (
        lambda t: _native(t, "w"),
        read_native,
        "not a number",
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_value_in_a_target_file_names_the_file(tmp_path: Path, case: str) -> None:
    make, read, what = CASES[case]
    path = make(tmp_path)
    with pytest.raises(GonioError) as err:
        read(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and what in message, message
    assert "\n" not in message and ".cpp" not in message and ".h " not in message, message
