"""USD export (``usd-core``): a sphere bound to a UsdPreviewSurface material and, beside it on
the same ``UsdShade.Material``, an OpenPBR MaterialX network (``outputs:mtlx:surface``).

The UsdPreviewSurface inputs hold a :class:`~gonio.export.brdfs.UsdPreviewSurface` fit
(metallic workflow: ``useSpecularWorkflow = 0``, ``metallic``) or a
:class:`~gonio.export.brdfs.UsdPreviewSpecular` fit (specular workflow: ``useSpecularWorkflow =
1``, ``specularColor``); USD stores them as 32-bit floats, so they survive a round trip to
float32 precision. The MaterialX network is one
``ND_open_pbr_surface_surfaceshader`` shader with the inputs it is given: ``gonio export`` gives
the OpenPBR target's own fit, thin film included (:func:`gonio.export.targets.export_to`);
:func:`gonio.export.openpbr.from_usd_preview` maps the preview fit instead (renderers that read
MaterialX take the network, the others the preview surface). The user's material name is prim
metadata (``customData``), never a path: prim names are sanitised identifiers.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from .brdfs import TARGET_MODELS, file_material

__all__ = ["read_usd", "write_usd"]

#: gonio parameter -> UsdPreviewSurface input (each model writes and reads those it has)
COLOR_INPUTS = {"diffuse_color": "diffuseColor", "specular_color": "specularColor"}
PREVIEW_INPUTS = {
    "metallic": "metallic",
    "roughness": "roughness",
    "ior": "ior",
    "clearcoat": "clearcoat",
    "clearcoat_roughness": "clearcoatRoughness",
}
OPENPBR_ID = "ND_open_pbr_surface_surfaceshader"
#: ``useSpecularWorkflow`` -> the gonio model of that workflow
WORKFLOWS = {0: "usd_preview", 1: "usd_preview_specular"}


def _identifier(name: str) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "material"
    return ident if not ident[0].isdigit() else "_" + ident


def _stage_text(material: Material, openpbr: dict[str, Any] | None) -> str:
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    sphere = UsdGeom.Sphere.Define(stage, "/Root/Sphere")
    sphere.CreateRadiusAttr(1.0)
    path = f"/Root/Materials/{_identifier(material.name)}"
    mat = UsdShade.Material.Define(stage, path)
    mat.GetPrim().SetCustomDataByKey("gonio:name", material.name)
    mat.GetPrim().SetCustomDataByKey("gonio:model", material.model.name)
    shader = UsdShade.Shader.Define(stage, path + "/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    p = material.params
    workflow = material.model.use_specular_workflow  # type: ignore[attr-defined]
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(int(workflow))
    for key, name in COLOR_INPUTS.items():
        if key in p:
            value = Gf.Vec3f(*(float(c) for c in p[key]))
            shader.CreateInput(name, Sdf.ValueTypeNames.Color3f).Set(value)
    for key, name in PREVIEW_INPUTS.items():
        if key in p:
            shader.CreateInput(name, Sdf.ValueTypeNames.Float).Set(float(p[key]))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    if openpbr:
        mx = UsdShade.Shader.Define(stage, path + "/OpenPBR")
        mx.CreateIdAttr(OPENPBR_ID)
        for name, value in openpbr.items():
            if isinstance(value, list | tuple):
                mx.CreateInput(name, Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*value))
            else:
                mx.CreateInput(name, Sdf.ValueTypeNames.Float).Set(float(value))
        mat.CreateSurfaceOutput("mtlx").ConnectToSource(mx.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(sphere.GetPrim()).Bind(mat)
    return stage.GetRootLayer().ExportToString()


def _pxr_message(exc: BaseException) -> str:
    """The first message of a pxr error, without its C++ function and source file."""
    found = re.search(
        r"Error in '[^']*' at line \d+ in file \S+ : '(.*?)'\s*(?:\n|$)", str(exc), re.S
    )
    return " ".join((found.group(1) if found else str(exc)).split())


def write_usd(material: Material, path: str | Path, openpbr: dict[str, Any] | None = None) -> Path:
    """Write a ``.usda`` stage with the sphere and its material atomically; return the path."""
    path = Path(path)
    if path.suffix.lower() != ".usda":
        raise GonioError(f"{path}: the USD export writes .usda")
    if material.model.name not in WORKFLOWS.values():
        raise GonioError(
            f"material {material.name!r}: USD export needs a usd_preview or "
            f"usd_preview_specular fit, not {material.model.name}"
        )
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    text = _stage_text(material, openpbr)
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return path


def read_usd(path: str | Path) -> tuple[Material, dict[str, Any]]:
    """The UsdPreviewSurface of a stage as a ``usd_preview`` (``useSpecularWorkflow`` 0 or
    unset) or ``usd_preview_specular`` (1) material, plus the OpenPBR inputs."""
    from pxr import Usd, UsdShade

    path = Path(path)
    try:
        stage = Usd.Stage.Open(str(path)) if path.is_file() else None
    except Exception as exc:  # pxr's Tf.ErrorException: "Error in 'fn' at line N in file F : 'why'"
        raise GonioError(f"{path}: USD cannot open the stage ({_pxr_message(exc)})") from None
    if stage is None:
        raise GonioError(f"{path}: USD cannot open the stage")
    preview = openpbr = None
    name = path.stem
    for prim in stage.Traverse():
        if prim.IsA(UsdShade.Material):
            name = str(prim.GetCustomDataByKey("gonio:name") or name)
        if prim.IsA(UsdShade.Shader):
            ident = UsdShade.Shader(prim).GetIdAttr().Get()
            if ident == "UsdPreviewSurface" and preview is None:
                preview = UsdShade.Shader(prim)
            elif ident == OPENPBR_ID and openpbr is None:
                openpbr = UsdShade.Shader(prim)
    if preview is None:
        raise GonioError(f"{path}: no UsdPreviewSurface shader in the stage")

    def value(shader: Any, name: str) -> Any:
        inp = shader.GetInput(name)
        if not inp:
            raise GonioError(f"{path}: the UsdPreviewSurface has no input {name!r}")
        if (v := inp.Get()) is None:
            raise GonioError(f"{path}: the UsdPreviewSurface input {name!r} has no value")
        return v

    inp = preview.GetInput("useSpecularWorkflow")
    workflow = inp.Get() if inp else None
    workflow = 0 if workflow is None else workflow
    if workflow not in WORKFLOWS:
        raise GonioError(
            f"{path}: useSpecularWorkflow = {workflow!r}; UsdPreviewSurface has 0 or 1"
        )
    model = TARGET_MODELS[WORKFLOWS[workflow]]
    params: dict[str, Any] = {}
    for p in model.parameters:
        if p.name in COLOR_INPUTS:
            params[p.name] = [float(c) for c in value(preview, COLOR_INPUTS[p.name])]
        else:
            params[p.name] = float(value(preview, PREVIEW_INPUTS[p.name]))
    mx: dict[str, Any] = {}
    if openpbr is not None:
        for inp in openpbr.GetInputs():
            v = inp.Get()
            mx[inp.GetBaseName()] = [float(c) for c in v] if hasattr(v, "__len__") else float(v)
    return file_material(path, model, params, name), mx
