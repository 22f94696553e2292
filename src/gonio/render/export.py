"""Exports of a material: Mitsuba 3 scene (XML or Python dict), BRDF Explorer ``.brdf``.

* ``.xml``: a Mitsuba 3 scene (one of :data:`gonio.render.scenes.SCENES`) whose material is the
  gonio plugin (``<bsdf type="gonio_abc">``). Its assets (environment map, meshes) are copied
  beside it. Load it with ``gonio.render.ensure_plugins(); mi.load_file("out.xml")``: the
  plugin is Python code registered by gonio.
* ``.py``: a Python script holding the same scene as a ``mi.load_dict`` dictionary (``SCENE``);
  running it renders ``<name>.exr``.
* ``.brdf``: Disney BRDF Explorer file (GLSL, :mod:`gonio.render.glsl`), analytic models only.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..atomic import atomic_write
from ..errors import GonioError
from .glsl import brdf_explorer_file
from .plugins import _is_neural, mitsuba_bsdf_dict, render_conversion
from .scenes import build_scene
from .variant import use_mitsuba

if TYPE_CHECKING:
    from ..material import Material

__all__ = ["dict_to_xml", "export_material", "scene_for_export"]

EXPORT_SUFFIXES = (".xml", ".py", ".brdf")
_TAGS = {
    "bsdf": {
        "diffuse",
        "roughconductor",
        "conductor",
        "plastic",
        "roughplastic",
        "principled",
        "blendbsdf",
    },
    "shape": {"sphere", "ply", "obj", "rectangle", "disk", "cylinder", "cube"},
    "emitter": {"envmap", "point", "area", "constant", "directional"},
    "sensor": {"perspective", "orthographic"},
    "film": {"hdrfilm"},
    "sampler": {"independent", "stratified", "multijitter"},
    "integrator": {"path", "direct"},
    "rfilter": {"gaussian", "box", "tent"},
    "texture": {"srgb"},
}
_POINTS = {"center", "position", "origin", "target"}


def _tag(plugin_type: str) -> str:
    if plugin_type.startswith("gonio_"):
        return "bsdf"
    for tag, names in _TAGS.items():
        if plugin_type in names:
            return tag
    raise GonioError(f"XML export: unknown plugin type {plugin_type!r}")


def _num(v: float) -> str:
    return repr(float(v))


def _xml_node(key: str | None, d: dict[str, Any], indent: int) -> list[str]:
    pad = "    " * indent
    t = d["type"]
    if t == "rgb":
        vals = ", ".join(_num(c) for c in np.broadcast_to(d["value"], 3))
        return [f'{pad}<rgb name={quoteattr(key or "value")} value="{vals}"/>']
    name = f" name={quoteattr(key)}" if key and indent > 1 else ""
    ident = f" id={quoteattr(key)}" if key and indent == 1 else ""
    out = [f"{pad}<{_tag(t)} type={quoteattr(t)}{ident}{name}>"]
    for k, v in d.items():
        if k != "type":
            out += _xml_property(k, v, indent + 1)
    out.append(f"{pad}</{_tag(t)}>")
    return out


def _xml_property(k: str, v: Any, indent: int) -> list[str]:
    pad = "    " * indent
    if isinstance(v, dict):
        return _xml_node(k, v, indent)
    if isinstance(v, bool):
        return [f'{pad}<boolean name={quoteattr(k)} value="{str(v).lower()}"/>']
    if isinstance(v, int):
        return [f'{pad}<integer name={quoteattr(k)} value="{v}"/>']
    if isinstance(v, float):
        return [f'{pad}<float name={quoteattr(k)} value="{_num(v)}"/>']
    if isinstance(v, str):
        return [f"{pad}<string name={quoteattr(k)} value={quoteattr(v)}/>"]
    if isinstance(v, list | tuple) and len(v) == 3 and k in _POINTS:
        x, y, z = (_num(c) for c in v)
        return [f'{pad}<point name={quoteattr(k)} x="{x}" y="{y}" z="{z}"/>']
    if isinstance(v, list | tuple) and len(v) == 3:
        return [f'{pad}<rgb name={quoteattr(k)} value="{", ".join(_num(c) for c in v)}"/>']
    if hasattr(v, "matrix"):
        m = np.array(v.matrix, dtype=np.float64).reshape(4, 4)
        vals = " ".join(_num(c) for c in m.ravel())
        return [
            f"{pad}<transform name={quoteattr(k)}>",
            f'{pad}    <matrix value="{vals}"/>',
            f"{pad}</transform>",
        ]
    raise GonioError(f"XML export: cannot write property {k!r} = {v!r}")


def dict_to_xml(scene: dict[str, Any], header: str = "") -> str:
    """A Mitsuba 3 XML document of a ``mi.load_dict`` scene dictionary (the subset gonio uses)."""
    if scene.get("type") != "scene":
        raise GonioError("XML export: the dictionary is not a scene")
    lines = ['<?xml version="1.0" encoding="utf-8"?>']
    lines += [f"<!-- {_comment_safe(c)} -->" for c in header.splitlines() if c.strip()]
    lines.append('<scene version="3.0.0">')
    for k, v in scene.items():
        if k != "type":
            lines += _xml_node(k, v, 1) if isinstance(v, dict) else _xml_property(k, v, 1)
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def _comment_safe(text: str) -> str:
    """Text for an XML comment, which may not contain ``--`` nor end in ``-``."""
    return text.replace("-", "\\u002d") if "--" in text or text.endswith("-") else text


def _relocate_assets(d: Any, folder: Path) -> Any:
    """Copy every file a scene references into ``folder``; return the dict with bare names."""
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            if k == "filename" and isinstance(v, str):
                src = Path(v)
                dst = folder / src.name
                if not dst.exists() or dst.stat().st_size != src.stat().st_size:
                    # atomic_write joins the command's transaction: no asset without the scene
                    with open(src, "rb") as fin, atomic_write(dst, "wb") as fout:
                        shutil.copyfileobj(fin, fout)
                out[k] = src.name
            else:
                out[k] = _relocate_assets(v, folder)
        return out
    return d


def scene_for_export(
    material: Material, scene: str = "sphere", spp: int = 64, size: int = 512
) -> dict[str, Any]:
    """The scene dictionary of a material (assets in gonio's cache folder)."""
    return build_scene(scene, [mitsuba_bsdf_dict(material)], size=size, spp=spp)


def _py_value(v: Any, indent: int, key: str = "") -> str:
    pad = "    " * indent
    if isinstance(v, dict):
        items = [f"{pad}    {k!r}: {_py_value(x, indent + 1, k)}," for k, x in v.items()]
        return "{\n" + "\n".join(items) + f"\n{pad}}}"
    if hasattr(v, "matrix"):
        m = np.array(v.matrix, dtype=np.float64).reshape(4, 4).tolist()
        return f"mi.ScalarTransform4f({m!r})"
    if key == "filename":
        return f"os.path.join(HERE, {v!r})"
    if isinstance(v, float):
        return repr(float(v))
    return repr(v)


def _python_script(d: dict[str, Any], material: Material) -> str:
    # user strings (the material's name) appear only as Python literals (repr), never in code
    # or docstrings
    return (
        '"""Mitsuba 3 scene of a gonio material (MATERIAL_NAME, MODEL below).\n\n'
        "Generated by `gonio export`. Run it to render <this file>.exr; assets are beside it.\n"
        '"""\n\n'
        "import os\n\n"
        "import gonio.render\n\n"
        f"MATERIAL_NAME = {material.name!r}\n"
        f"MODEL = {material.model.name!r}\n\n"
        "mi = gonio.render.ensure_plugins()  # sets the variant, registers the gonio plugins\n"
        "HERE = os.path.dirname(os.path.abspath(__file__))\n\n"
        f"SCENE = {_py_value(d, 0)}\n\n"
        'if __name__ == "__main__":\n'
        "    image = mi.render(mi.load_dict(SCENE))\n"
        '    mi.Bitmap(image).write(os.path.splitext(os.path.abspath(__file__))[0] + ".exr")\n'
    )


def export_material(
    material: Material,
    path: str | os.PathLike[str],
    scene: str = "sphere",
    spp: int = 64,
    size: int = 512,
) -> Path:
    """Write ``path`` (.xml, .py or .brdf, chosen by suffix) atomically; return it."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise GonioError(
            f"{path}: export format must be .xml, .py or .brdf, not {path.suffix or '(none)'!r}"
        )
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    header = (
        f"gonio material {material.name!r}, model {material.model.name} "
        f"({material.model.convention})"
    )
    if suffix == ".brdf":
        if _is_neural(material.model):
            raise GonioError(
                f"{path}: BRDF Explorer export is for analytic models, "
                f"not the neural BRDF {material.name!r}"
            )
        values = dict(
            zip(material.model.flat_names(), material.model.pack(material.params), strict=True)
        )
        to_srgb = render_conversion(material)  # Eq. EX.1: the shader returns linear sRGB
        text = brdf_explorer_file(material.model, values, comment=header, to_srgb=to_srgb)
    else:
        use_mitsuba()
        d = _relocate_assets(scene_for_export(material, scene, spp, size), path.parent)
        if suffix == ".xml":
            note = header + "\nload with: gonio.render.ensure_plugins(); mi.load_file(path)"
            text = dict_to_xml(d, header=note)
        else:
            text = _python_script(d, material)
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return path
