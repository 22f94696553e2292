"""OpenPBR Surface (1.1, the ``open_pbr_surface`` of MaterialX 1.39) documents with ``materialx``.

The exporter fits gonio's model of OpenPBR itself (:class:`~gonio.export.openpbr_brdf.
OpenPBRSurface`: base_color, base_metalness, specular_weight, specular_color,
specular_roughness, specular_ior; Lambertian base, albedo-scaled specular layer, F82-tint metal)
and writes its parameters one to one (:func:`from_openpbr`), so the fit, the reported error and
an OpenPBR renderer evaluate the same BRDF (checked against MaterialX's generated shader:
``tests/export/test_openpbr_materialx.py``). A glTF fit still maps through the correspondence
the two specifications share (:func:`from_gltf`); a UsdPreviewSurface fit maps its clearcoat to
``coat_*`` (:func:`from_usd_preview`); a thin film maps to ``thin_film_*`` in micrometres
(:mod:`gonio.export.thin_film`). Reading a document gives the ``openpbr_surface`` material of
its inputs, ``openpbr_surface_film`` (:mod:`gonio.export.openpbr_film`) when it has a thin film
(:func:`read_openpbr`; coat, fuzz and the other lobes gonio does not model are ignored there).

Documents are built and written with the MaterialX library (names and strings are escaped by
it), values as the shortest float32 strings (MaterialX stores float32), and validated against
MaterialX's standard data libraries (:func:`validate_document`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from .brdfs import TARGET_MODELS, file_material
from .thin_film import OPENPBR_FILM_DEFAULTS

__all__ = [
    "OPENPBR_NODE",
    "from_gltf",
    "from_openpbr",
    "from_usd_preview",
    "openpbr_inputs",
    "read_openpbr",
    "to_gltf_params",
    "to_openpbr_params",
    "validate_document",
    "write_openpbr",
]

OPENPBR_NODE = "open_pbr_surface"
_COLORS = {"base_color", "specular_color", "coat_color"}


def from_gltf(params: dict[str, Any]) -> dict[str, Any]:
    """OpenPBR inputs of a ``gltf_pbr`` parameter set."""
    return {
        "base_weight": 1.0,
        "base_color": list(params["base_color"]),
        "base_metalness": params["metallic"],
        "specular_weight": params["specular"],
        "specular_color": list(params["specular_color"]),
        "specular_roughness": params["roughness"],
        "specular_ior": params["ior"],
    }


def to_gltf_params(inputs: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`from_gltf` (OpenPBR 1.1 defaults for missing inputs)."""
    return {
        "base_color": list(inputs.get("base_color", [0.8, 0.8, 0.8])),
        "metallic": inputs.get("base_metalness", 0.0),
        "roughness": inputs.get("specular_roughness", 0.3),
        "ior": inputs.get("specular_ior", 1.5),
        "specular": inputs.get("specular_weight", 1.0),
        "specular_color": list(inputs.get("specular_color", [1.0, 1.0, 1.0])),
    }


_OPENPBR_DEFAULTS: dict[str, Any] = {  # OpenPBR 1.1 defaults of the modelled inputs
    "base_color": [0.8, 0.8, 0.8],
    "base_metalness": 0.0,
    "specular_weight": 1.0,
    "specular_color": [1.0, 1.0, 1.0],
    "specular_roughness": 0.3,
    "specular_ior": 1.5,
}


def from_openpbr(params: dict[str, Any]) -> dict[str, Any]:
    """OpenPBR inputs of an ``openpbr_surface`` parameter set (one to one, Lambertian base)."""
    out: dict[str, Any] = {"base_weight": 1.0, "base_diffuse_roughness": 0.0}
    for key in _OPENPBR_DEFAULTS:
        v = params[key]
        out[key] = list(v) if key in _COLORS else v
    return out


def to_openpbr_params(inputs: dict[str, Any]) -> dict[str, Any]:
    """The ``openpbr_surface`` parameters of document inputs (OpenPBR 1.1 defaults if missing).

    ``base_weight`` multiplies ``base_color`` (it does in both the diffuse and the metal lobe).
    """
    out = {k: inputs.get(k, v) for k, v in _OPENPBR_DEFAULTS.items()}
    bw = float(inputs.get("base_weight", 1.0))
    out["base_color"] = [bw * float(c) for c in out["base_color"]]
    out["specular_color"] = [float(c) for c in out["specular_color"]]
    return out


def from_usd_preview(params: dict[str, Any]) -> dict[str, Any]:
    """OpenPBR inputs of a ``usd_preview`` parameter set (clearcoat -> coat, same ior).

    A ``usd_preview_specular`` set (``specular_color`` = F0, no metallic) maps to a dielectric
    whose ``specular_ior`` gives ``F0 = max(specular_color)`` (at most ior 3) and whose
    ``specular_color`` tint is the rest: approximate, as OpenPBR's tint scales the whole
    dielectric lobe (its F90 too), where UsdPreviewSurface's F90 is 1.
    """
    out = {
        "base_weight": 1.0,
        "base_color": list(params["diffuse_color"]),
        "base_metalness": params.get("metallic", 0.0),
        "specular_roughness": params["roughness"],
        "specular_ior": params["ior"],
        "coat_weight": params["clearcoat"],
        "coat_roughness": params["clearcoat_roughness"],
        "coat_ior": params["ior"],
    }
    if "specular_color" in params:
        sc = [float(c) for c in params["specular_color"]]
        f0 = min(max(max(sc), 1e-6), 0.25)  # 0.25: ior 3
        out["specular_ior"] = (1.0 + f0**0.5) / (1.0 - f0**0.5)
        out["specular_color"] = [min(c / f0, 1.0) for c in sc]
    return out


def _f32(v: Any) -> str:
    """Shortest text of ``v`` as float32 (not ``str``: colour-science sets numpy's legacy
    print options, under which ``str(np.float32)`` keeps 6 digits)."""
    return np.format_float_positional(np.float32(v), unique=True, trim="0")


def _document(name: str, inputs: dict[str, Any]) -> Any:
    import MaterialX as mx

    doc = mx.createDocument()
    doc.setDocString(f"gonio material {name}")
    node_name = doc.createValidChildName(
        "gonio_" + "".join(c if c.isalnum() else "_" for c in name)
    )
    shader = doc.addNode(OPENPBR_NODE, node_name, "surfaceshader")
    for key, value in inputs.items():
        if key in _COLORS:
            shader.addInput(key, "color3").setValueString(", ".join(_f32(c) for c in value))
        else:
            shader.addInput(key, "float").setValueString(_f32(value))
    doc.addMaterialNode(node_name + "_material", shader)
    return doc


def validate_document(doc: Any) -> None:
    """Validate against MaterialX's standard libraries; :class:`GonioError` with its message."""
    import MaterialX as mx

    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    check = mx.createDocument()
    check.copyContentFrom(doc)
    check.setDataLibrary(lib)
    ok, message = check.validate()
    if not ok:
        raise GonioError(f"MaterialX validation failed: {message.strip()}")
    shaders = check.getNodes(OPENPBR_NODE)
    if not shaders or shaders[0].getNodeDef() is None:
        raise GonioError("MaterialX document has no open_pbr_surface with a node definition")


def openpbr_inputs(material: Material) -> dict[str, Any]:
    """The ``open_pbr_surface`` inputs of an ``openpbr_surface`` (with or without its film) or
    ``gltf_pbr`` fit: what the ``.mtlx`` export and USD's MaterialX network hold."""
    makers = {
        "openpbr_surface": from_openpbr,
        "openpbr_surface_film": _from_openpbr_film,
        "gltf_pbr": from_gltf,
    }
    if material.model.name not in makers:
        raise GonioError(
            f"material {material.name!r}: OpenPBR export writes an openpbr_surface or gltf_pbr "
            f"fit, not {material.model.name}"
        )
    return makers[material.model.name](material.params)


def write_openpbr(
    material: Material, path: str | Path, thin_film: dict[str, float] | None = None
) -> Path:
    """Write a validated ``.mtlx`` of an ``openpbr_surface`` or ``gltf_pbr`` material (plus a
    thin film) atomically."""
    import MaterialX as mx

    path = Path(path)
    if path.suffix.lower() != ".mtlx":
        raise GonioError(f"{path}: the OpenPBR export writes .mtlx")
    inputs = openpbr_inputs(material)
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    if thin_film:
        inputs.update(thin_film)
    doc = _document(material.name, inputs)
    validate_document(doc)
    with atomic_write(path, "w") as fh:
        fh.write(mx.writeToXmlString(doc))
    return path


def read_inputs(path: str | Path) -> tuple[dict[str, Any], str]:
    """The ``open_pbr_surface`` inputs of a validated document, and the document's name."""
    import MaterialX as mx

    path = Path(path)
    doc = mx.createDocument()
    try:
        mx.readFromXmlFile(doc, str(path))
    except Exception as exc:  # MaterialX raises its own exception types
        raise GonioError(f"{path}: not a MaterialX document ({exc})") from None
    try:
        validate_document(doc)
    except GonioError as exc:
        raise GonioError(f"{path}: {exc}") from None
    shader = doc.getNodes(OPENPBR_NODE)[0]
    out: dict[str, Any] = {}
    for inp in shader.getInputs():
        v = inp.getValue()
        out[inp.getName()] = [float(c) for c in v.asTuple()] if hasattr(v, "asTuple") else float(v)
    return out, doc.getDocString().removeprefix("gonio material ")


def read_openpbr(path: str | Path) -> Material:
    """A document's OpenPBR inputs as the ``openpbr_surface`` material of gonio's model, or
    ``openpbr_surface_film`` (:mod:`gonio.export.openpbr_film`) when it has a thin film."""
    inputs, name = read_inputs(path)
    params = to_openpbr_params(inputs)
    if float(inputs.get("thin_film_weight", 0.0)) > 0.0:
        from .openpbr_film import OpenPBRFilm

        for key, default in OPENPBR_FILM_DEFAULTS.items():
            params[key] = float(inputs.get(key, default))
        return file_material(path, OpenPBRFilm(), params, name)
    return file_material(path, TARGET_MODELS["openpbr_surface"], params, name)


def _from_openpbr_film(params: dict[str, Any]) -> dict[str, Any]:
    """OpenPBR inputs of an ``openpbr_surface_film`` parameter set, its film included."""
    return {**from_openpbr(params), **{k: float(params[k]) for k in OPENPBR_FILM_DEFAULTS}}
