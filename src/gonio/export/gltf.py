"""glTF 2.0 export of a :class:`~gonio.export.brdfs.GltfPBR` material with ``pygltflib``.

The file holds one UV sphere (positions, normals, indices; no textures) whose material carries
``pbrMetallicRoughness`` (``baseColorFactor``, ``metallicFactor``, ``roughnessFactor``),
``KHR_materials_ior`` and ``KHR_materials_specular``, plus ``KHR_materials_iridescence`` when a
thin-film mapping is given (:mod:`gonio.export.thin_film`). ``.gltf`` embeds the buffer as a
data URI; ``.glb`` is the binary container. pygltflib writes the JSON (``json``), so names are
data, never markup.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_write
from ..errors import GonioError
from ..material import Material
from .brdfs import TARGET_MODELS, file_material
from .thin_film import ThinFilm, from_gltf, to_gltf

__all__ = ["read_gltf", "sphere_mesh", "write_gltf"]

IOR = "KHR_materials_ior"
SPECULAR = "KHR_materials_specular"
IRIDESCENCE = "KHR_materials_iridescence"
SUFFIXES = (".gltf", ".glb")


def sphere_mesh(
    n_theta: int = 32, n_phi: int = 64
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint32]]:
    """Unit UV sphere: positions = normals ``(V, 3)`` float32 and CCW triangles ``(F, 3)``."""
    t = np.linspace(0.0, np.pi, n_theta + 1)
    p = np.linspace(0.0, 2.0 * np.pi, n_phi + 1)
    tt, pp = np.meshgrid(t, p, indexing="ij")
    # glTF is +Y up: y = cos(theta)
    pos = np.stack([np.sin(tt) * np.sin(pp), np.cos(tt), np.sin(tt) * np.cos(pp)], axis=-1)
    pos = pos.reshape(-1, 3).astype(np.float32)
    faces = []
    w = n_phi + 1
    for i in range(n_theta):
        for j in range(n_phi):
            a, b, c, d = i * w + j, (i + 1) * w + j, (i + 1) * w + j + 1, i * w + j + 1
            if i > 0:
                faces.append((a, b, d))
            if i < n_theta - 1:
                faces.append((d, b, c))
    return pos, pos.copy(), np.array(faces, dtype=np.uint32)


def _material_json(material: Material, iridescence: dict[str, Any] | None) -> dict[str, Any]:
    p = material.params
    ext: dict[str, Any] = {
        IOR: {"ior": float(p["ior"])},
        SPECULAR: {
            "specularFactor": float(p["specular"]),
            "specularColorFactor": [float(c) for c in p["specular_color"]],
        },
    }
    if iridescence:
        ext[IRIDESCENCE] = dict(iridescence)
    return {
        "name": material.name,
        "pbrMetallicRoughness": {
            "baseColorFactor": [*(float(c) for c in p["base_color"]), 1.0],
            "metallicFactor": float(p["metallic"]),
            "roughnessFactor": float(p["roughness"]),
        },
        "extensions": ext,
    }


def write_gltf(
    material: Material, path: str | Path, iridescence: dict[str, Any] | None = None
) -> Path:
    """Write a ``.gltf`` (embedded buffer) or ``.glb`` holding a sphere with the material."""
    import pygltflib as g

    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise GonioError(f"{path}: the glTF export writes .gltf or .glb")
    if material.model.name not in ("gltf_pbr", "gltf_pbr_iridescence"):
        raise GonioError(f"material {material.name!r}: glTF export needs a gltf_pbr fit")
    if material.model.name == "gltf_pbr_iridescence":  # the film is the material's own
        if iridescence is not None:
            raise GonioError(f"material {material.name!r}: its film is in its parameters")
        q = material.params
        film = ThinFilm(1.0, float(q["iridescence_ior"]), float(q["iridescence_thickness"]))
        iridescence = to_gltf(film)
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    pos, nrm, faces = sphere_mesh()
    blob = faces.tobytes() + pos.tobytes() + nrm.tobytes()
    ni, nv = faces.nbytes, pos.nbytes
    mat = _material_json(material, iridescence)
    gl = g.GLTF2(
        asset=g.Asset(version="2.0", generator="gonio export"),
        scene=0,
        scenes=[g.Scene(nodes=[0])],
        nodes=[g.Node(mesh=0, name=material.name)],
        meshes=[
            g.Mesh(
                name=material.name,
                primitives=[
                    g.Primitive(
                        attributes=g.Attributes(POSITION=1, NORMAL=2), indices=0, material=0
                    )
                ],
            )
        ],
        materials=[g.Material(**mat)],
        accessors=[
            g.Accessor(bufferView=0, componentType=g.UNSIGNED_INT, count=faces.size, type=g.SCALAR),
            g.Accessor(
                bufferView=1,
                componentType=g.FLOAT,
                count=len(pos),
                type=g.VEC3,
                min=pos.min(axis=0).tolist(),
                max=pos.max(axis=0).tolist(),
            ),
            g.Accessor(bufferView=2, componentType=g.FLOAT, count=len(nrm), type=g.VEC3),
        ],
        bufferViews=[
            g.BufferView(buffer=0, byteOffset=0, byteLength=ni, target=g.ELEMENT_ARRAY_BUFFER),
            g.BufferView(buffer=0, byteOffset=ni, byteLength=nv, target=g.ARRAY_BUFFER),
            g.BufferView(buffer=0, byteOffset=ni + nv, byteLength=nv, target=g.ARRAY_BUFFER),
        ],
        buffers=[g.Buffer(byteLength=len(blob))],
        extensionsUsed=sorted(mat["extensions"]),
    )
    gl.set_binary_blob(blob)
    if path.suffix.lower() == ".glb":
        data: bytes = b"".join(gl.save_to_bytes())
    else:
        gl.convert_buffers(g.BufferFormat.DATAURI)
        data = gl.gltf_to_json().encode("utf-8")
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return path


def read_gltf(path: str | Path, index: int = 0) -> tuple[Material, dict[str, Any]]:
    """Material ``index`` of a glTF file as a :class:`GltfPBR` material, plus its extensions."""
    import pygltflib as g

    path = Path(path)
    try:
        gl = g.GLTF2().load(str(path))
    except Exception as exc:  # pygltflib raises many kinds on a broken file
        raise GonioError(f"{path}: not a readable glTF file ({exc})") from None
    if gl is None or not gl.materials or index >= len(gl.materials):
        raise GonioError(f"{path}: no material {index}")
    m = gl.materials[index]
    pbr = m.pbrMetallicRoughness or g.PbrMetallicRoughness()
    ext = dict(m.extensions or {})
    spec = ext.get(SPECULAR, {})
    try:
        params = {
            "base_color": [float(c) for c in (pbr.baseColorFactor or [1, 1, 1, 1])[:3]],
            "metallic": float(1.0 if pbr.metallicFactor is None else pbr.metallicFactor),
            "roughness": float(1.0 if pbr.roughnessFactor is None else pbr.roughnessFactor),
            "ior": float(ext.get(IOR, {}).get("ior", 1.5)),
            "specular": float(spec.get("specularFactor", 1.0)),
            "specular_color": [float(c) for c in spec.get("specularColorFactor", [1.0] * 3)],
        }
        film = ext.get(IRIDESCENCE)
        if film and float(film.get("iridescenceFactor", 0.0)) > 0.0:
            return _iridescent(path, params, film, m.name or path.stem), ext
    except (TypeError, ValueError, AttributeError) as exc:
        raise GonioError(
            f"{path}: material {index} has a value that is not a number ({exc})"
        ) from None
    return file_material(path, TARGET_MODELS["gltf_pbr"], params, m.name or path.stem), ext


def _iridescent(path: Path, params: dict[str, Any], film: dict[str, Any], name: str) -> Material:
    """A ``KHR_materials_iridescence`` material as :class:`GltfIridescence` (factor 1 and no
    thickness texture: the thickness is ``iridescenceThicknessMaximum``)."""
    from .gltf_iridescence import GltfIridescence

    factor = float(film.get("iridescenceFactor", 0.0))
    if factor != 1.0 or "iridescenceThicknessTexture" in film or "iridescenceTexture" in film:
        raise GonioError(
            f"{path}: KHR_materials_iridescence with factor {factor:g} or a texture; gonio "
            "reads a film at factor 1 without textures"
        )
    f = from_gltf(film)
    params = {**params, "iridescence_ior": f.ior, "iridescence_thickness": f.thickness_nm}
    return file_material(path, GltfIridescence(), params, name)
