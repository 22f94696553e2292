"""Mitsuba 3 scene of a material using built-in plugins only (no gonio import to load it).

The material is a :class:`~gonio.export.brdfs.MitsubaBlend` fit written as::

    blendbsdf(weight = 0.5,
              bsdf_0 = diffuse(reflectance = 2 kd),
              bsdf_1 = roughconductor(distribution = ggx, alpha, eta, k,
                                      specular_reflectance = 2 ks))

The weight 0.5 makes the scaling exact in binary (``x 2`` on writing, ``x 0.5`` on reading), so
parameters survive a write -> read -> write unchanged. Reflectances may exceed 1 (a measured
lobe's scale need not be an albedo), so they are ``srgb`` textures with ``unbounded = true``
(Mitsuba refuses an ``rgb`` reflectance above 1). The XML is built with
:mod:`xml.etree.ElementTree`, so every user string is escaped by the library.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from .brdfs import TARGET_MODELS, file_material

__all__ = ["native_bsdf", "native_scene", "read_native", "scene_xml", "write_native"]

BLEND_WEIGHT = 0.5


def _texture(rgb: Any) -> dict[str, Any]:
    return {"type": "srgb", "color": [float(c) for c in rgb], "unbounded": True}


def native_bsdf(material: Material) -> dict[str, Any]:
    """The ``mi.load_dict`` dictionary of a :class:`MitsubaBlend` material (built-ins only)."""
    if material.model.name != "mitsuba_blend":
        raise GonioError(
            f"material {material.name!r}: the native Mitsuba export writes a mitsuba_blend fit, "
            f"not model {material.model.name!r}"
        )
    p = material.params
    scale = 1.0 / BLEND_WEIGHT
    return {
        "type": "blendbsdf",
        "weight": BLEND_WEIGHT,
        "bsdf_0": {"type": "diffuse", "reflectance": _texture(np.multiply(p["kd"], scale))},
        "bsdf_1": {
            "type": "roughconductor",
            "distribution": "ggx",
            "alpha": float(p["alpha"]),
            "eta": float(p["eta"]),
            "k": float(p["k"]),
            "specular_reflectance": _texture(np.multiply(p["ks"], scale)),
        },
    }


def native_scene(
    material: Material, scene: str = "sphere", spp: int = 64, size: int = 512
) -> dict[str, Any]:
    """A gonio scene (:mod:`gonio.render.scenes`) holding the native BSDF."""
    from ..render.scenes import build_scene

    return build_scene(scene, [native_bsdf(material)], size=size, spp=spp)


# ------------------------------------------------------------------ XML
def scene_xml(scene: dict[str, Any], comment: str = "") -> str:
    """Mitsuba 3 XML of a ``mi.load_dict`` scene dictionary: the one writer gonio has
    (:func:`gonio.render.export.dict_to_xml`, user strings quoted as XML data)."""
    from ..render.export import dict_to_xml

    return dict_to_xml({"type": "scene", **scene}, header=comment)


def write_native(
    material: Material,
    path: str | Path,
    scene: str = "sphere",
    spp: int = 64,
    size: int = 512,
) -> Path:
    """Write the native scene XML (assets copied beside it) atomically; return the path."""
    from ..render.export import _relocate_assets

    path = Path(path)
    if path.suffix.lower() != ".xml":
        raise GonioError(f"{path}: the native Mitsuba export writes .xml")
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    d = _relocate_assets(native_scene(material, scene, spp, size), path.parent)
    note = (
        f"gonio material {material.name!r} as Mitsuba 3 built-in plugins "
        "(blendbsdf of diffuse + roughconductor); load with plain mi.load_file(path)"
    )
    text = scene_xml(d, comment=note)
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return path


def _props(el: ET.Element) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for child in el:
        name = child.get("name", "")
        if child.tag == "float":
            out[name] = float(child.get("value", "nan"))
        elif child.tag == "rgb":
            out[name] = [float(c) for c in child.get("value", "").replace(",", " ").split()]
        elif child.tag in ("texture", "bsdf"):
            out[name] = {"type": child.get("type"), **_props(child)}
        elif child.tag == "string":
            out[name] = child.get("value")
    return out


def read_native(path: str | Path, name: str = "") -> Material:
    """Read a native scene's ``blendbsdf`` back into a :class:`MitsubaBlend` material."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise GonioError(f"{path}: not a Mitsuba XML scene ({exc})") from None
    el = root.find(".//bsdf[@type='blendbsdf']")
    if el is None:
        raise GonioError(f"{path}: no blendbsdf in the scene")
    try:
        d = _props(el)
        w = float(d["weight"])
        diffuse, conductor = d["bsdf_0"], d["bsdf_1"]
        params = {
            "kd": [c * (1.0 - w) for c in diffuse["reflectance"]["color"]],
            "ks": [c * w for c in conductor["specular_reflectance"]["color"]],
            "alpha": conductor["alpha"],
            "eta": conductor["eta"],
            "k": conductor["k"],
        }
    except (KeyError, TypeError) as exc:
        raise GonioError(f"{path}: the blendbsdf lacks {exc}") from None
    except ValueError as exc:
        why = f"the blendbsdf has a value that is not a number ({exc})"
        raise GonioError(f"{path}: {why}") from None
    return file_material(path, TARGET_MODELS["mitsuba_blend"], params, name or path.stem)
