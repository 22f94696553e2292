"""Scenes for showing materials, rendered with the gonio Mitsuba plugins.

=========  =====  ==========================================================================
scene      slots  content
=========  =====  ==========================================================================
sphere     1      a sphere under a point light and a procedural sky-like environment map
shapes     1      sphere, torus, blob and cylinder on a grey floor (same lighting)
cornell    3      a Cornell box with three objects (Fig. 1); materials rotate over objects
                  (blob left, torus back, sphere right; tile k starts with material k)
havran     1      a rippled dome under one point light + dim environment, after Havran et
                  al. 2016 [18] (a procedural reconstruction, not their published mesh)
=========  =====  ==========================================================================

Scene builders return a ``mi.load_dict`` dictionary; every asset (environment map, meshes)
is a generated file referenced by name so the same dictionary can be exported as XML.
Coordinates: y is up, the camera looks down -z.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from ..limits import check_render
from . import meshes
from .variant import use_mitsuba

__all__ = ["SCENES", "Scene", "build_scene", "environment_map", "get_scene"]

SIZE_RANGE = (16, 4096)
SPP_RANGE = (1, 65536)


# ------------------------------------------------------------------ assets
def environment_map(height: int = 128) -> NDArray[np.float32]:
    """A procedural sky (lat-long, y up): bright zenith, warm horizon, dark ground, 2 windows."""
    w = 2 * height
    th = (np.arange(height) + 0.5) / height * np.pi  # from +y
    ph = (np.arange(w) + 0.5) / w * 2 * np.pi
    tt, pp = np.meshgrid(th, ph, indexing="ij")
    up = np.cos(tt)
    sky = np.where(
        up[..., None] > 0,
        np.array([0.45, 0.6, 0.9]) * (0.4 + 0.6 * up[..., None])
        + np.array([0.5, 0.4, 0.3]) * np.exp(-8 * up[..., None]),
        np.array([0.12, 0.1, 0.08]) * (1 + up[..., None]) + 0.02,
    )
    for ph0, th0, wd, ht, gain in ((0.8, 1.0, 0.35, 0.25, 6.0), (3.6, 0.7, 0.25, 0.2, 3.0)):
        box = (np.abs(np.angle(np.exp(1j * (pp - ph0)))) < wd) & (np.abs(tt - th0) < ht)
        sky = sky + gain * box[..., None] * np.array([1.0, 0.97, 0.9])
    return sky.astype(np.float32)


def _asset(name: str, make: Callable[[Path], Any]) -> str:
    """Path of a generated asset in the cache folder, generated once."""
    path = meshes.cache_dir() / name
    if not path.is_file():
        make(path)
    return str(path)


def _envmap_file() -> str:
    def make(path: Path) -> None:
        mi = use_mitsuba()
        tmp = path.with_name(f".{os.getpid()}.{path.name}")
        mi.Bitmap(environment_map()).write(str(tmp))
        os.replace(tmp, path)

    return _asset("gonio-sky-v1.exr", make)


def _mesh_file(name: str, mesh: Callable[[], meshes.Mesh]) -> str:
    return _asset(f"gonio-{name}-v1.ply", lambda p: meshes.write_ply(p, mesh()))


# ------------------------------------------------------------------ building blocks
def _sensor(
    mi: Any,
    size: int,
    spp: int,
    seed: int,
    origin: Sequence[float],
    target: Sequence[float],
    fov: float,
) -> dict[str, Any]:
    return {
        "type": "perspective",
        "fov": fov,
        "to_world": mi.ScalarTransform4f().look_at(origin=origin, target=target, up=[0, 1, 0]),
        "film": {
            "type": "hdrfilm",
            "width": size,
            "height": size,
            "pixel_format": "rgb",
            "rfilter": {"type": "box"},
        },
        "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
    }


def _diffuse(rgb: Sequence[float]) -> dict[str, Any]:
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(rgb)}}


def _lights(mi: Any, env_scale: float, point: Sequence[float], power: float) -> dict[str, Any]:
    return {
        "env": {"type": "envmap", "filename": _envmap_file(), "scale": env_scale},
        "lamp": {
            "type": "point",
            "position": list(point),
            "intensity": {"type": "rgb", "value": [power] * 3},
        },
    }


def _scene_sphere(mi: Any, bsdfs: list[dict], size: int, spp: int, seed: int) -> dict:
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},  # exact: a convex object cannot see itself
        "sensor": _sensor(mi, size, spp, seed, [0, 0, 4.2], [0, 0, 0], 33.0),
        "object": {"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "bsdf": bsdfs[0]},
        **_lights(mi, 0.6, [3.0, 3.0, 3.0], 25.0),
    }


def _scene_shapes(mi: Any, bsdfs: list[dict], size: int, spp: int, seed: int) -> dict:
    T = mi.ScalarTransform4f
    b = bsdfs[0]
    torus = _mesh_file("torus", lambda: meshes.torus_mesh(1.0, 0.38))
    blob = _mesh_file("blob", meshes.blob_mesh)
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 4},
        "sensor": _sensor(mi, size, spp, seed, [0, 2.6, 6.5], [0, 0.2, 0], 40.0),
        "sphere": {"type": "sphere", "center": [-1.3, 0.0, 0.9], "radius": 0.7, "bsdf": b},
        "torus": {
            "type": "ply",
            "filename": torus,
            "bsdf": b,
            "to_world": T().translate([1.35, -0.35, 0.9]).scale(0.6),
        },
        "blob": {
            "type": "ply",
            "filename": blob,
            "bsdf": b,
            "to_world": T().translate([1.1, 0.05, -1.1]).scale(0.7),
        },
        "cylinder": {
            "type": "cylinder",
            "radius": 0.55,
            "bsdf": b,
            "to_world": T().translate([-1.2, -0.7, -1.2]).rotate([1, 0, 0], -90).scale([1, 1, 1.6]),
        },
        "cylinder_cap": {
            "type": "disk",
            "bsdf": b,
            "to_world": T().translate([-1.2, 0.9, -1.2]).rotate([1, 0, 0], -90).scale(0.55),
        },
        "floor": {
            "type": "rectangle",
            "bsdf": _diffuse([0.4, 0.4, 0.4]),
            "to_world": T().translate([0, -0.7, 0]).rotate([1, 0, 0], -90).scale(6),
        },
        **_lights(mi, 0.5, [3.0, 5.0, 4.0], 60.0),
    }


def _scene_cornell(mi: Any, bsdfs: list[dict], size: int, spp: int, seed: int) -> dict:
    T = mi.ScalarTransform4f
    torus = _mesh_file("torus", lambda: meshes.torus_mesh(1.0, 0.38))
    blob = _mesh_file("blob", meshes.blob_mesh)
    white, red, green = (
        _diffuse([0.73] * 3),
        _diffuse([0.63, 0.07, 0.05]),
        _diffuse([0.14, 0.45, 0.09]),
    )

    def wall(bsdf: dict, t: Any) -> dict:
        return {"type": "rectangle", "bsdf": bsdf, "to_world": t}

    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 6},
        "sensor": _sensor(mi, size, spp, seed, [0, 0, 3.9], [0, 0, 0], 38.0),
        "floor": wall(white, T().translate([0, -1, 0]).rotate([1, 0, 0], -90)),
        "ceiling": wall(white, T().translate([0, 1, 0]).rotate([1, 0, 0], 90)),
        "back": wall(white, T().translate([0, 0, -1])),
        "left": wall(red, T().translate([-1, 0, 0]).rotate([0, 1, 0], 90)),
        "right": wall(green, T().translate([1, 0, 0]).rotate([0, 1, 0], -90)),
        "light": {
            "type": "rectangle",
            "to_world": T().translate([0, 0.99, 0]).rotate([1, 0, 0], 90).scale(0.25),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [17.0] * 3}},
        },
        "obj_left": {
            "type": "ply",
            "filename": blob,
            "bsdf": bsdfs[0],
            "to_world": T().translate([-0.55, -0.63, 0.15]).scale(0.34),
        },
        "obj_middle": {
            "type": "ply",
            "filename": torus,
            "bsdf": bsdfs[1],
            "to_world": T().translate([0.0, -0.5, -0.45]).rotate([1, 0, 0], 70).scale(0.36),
        },
        "obj_right": {
            "type": "sphere",
            "center": [0.55, -0.68, 0.2],
            "radius": 0.32,
            "bsdf": bsdfs[2],
        },
    }


def _scene_havran(mi: Any, bsdfs: list[dict], size: int, spp: int, seed: int) -> dict:
    surface = _mesh_file("havran", meshes.havran_surface_mesh)
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 4},
        "sensor": _sensor(mi, size, spp, seed, [0, 2.3, 2.6], [0, 0.1, 0], 42.0),
        "surface": {"type": "ply", "filename": surface, "bsdf": bsdfs[0]},
        **_lights(mi, 0.15, [-2.5, 3.0, 0.8], 22.0),
    }


@dataclass(frozen=True)
class Scene:
    """A named scene: ``slots`` material slots and a builder of its Mitsuba dictionary."""

    name: str
    slots: int
    description: str
    build: Callable[..., dict[str, Any]]
    slot_names: tuple[str, ...] = ("object",)  # what each slot is, for captions


SCENES: dict[str, Scene] = {
    s.name: s
    for s in (
        Scene("sphere", 1, "sphere, point light + environment map", _scene_sphere),
        Scene("shapes", 1, "sphere, torus, blob, cylinder on a floor", _scene_shapes),
        Scene(
            "cornell",
            3,
            "Cornell box with three objects (paper Fig. 1)",
            _scene_cornell,
            ("blob (left)", "torus (back)", "sphere (right)"),
        ),
        Scene("havran", 1, "rippled dome after Havran et al. 2016 (reconstruction)", _scene_havran),
    )
}


def get_scene(name: str) -> Scene:
    """The scene called ``name``; :class:`GonioError` listing the scenes otherwise."""
    try:
        return SCENES[name]
    except KeyError:
        raise GonioError(f"unknown scene {name!r}; scenes: {', '.join(SCENES)}") from None


def check_size_spp(size: int, spp: int) -> None:
    """Validate image size (pixels) and samples per pixel."""
    if not SIZE_RANGE[0] <= size <= SIZE_RANGE[1]:
        raise GonioError(f"--size {size} is out of range {SIZE_RANGE[0]}..{SIZE_RANGE[1]}")
    if not SPP_RANGE[0] <= spp <= SPP_RANGE[1]:
        raise GonioError(f"--spp {spp} is out of range {SPP_RANGE[0]}..{SPP_RANGE[1]}")
    check_render(size, spp)


def build_scene(
    name: str, bsdfs: Sequence[dict[str, Any]], size: int = 512, spp: int = 64, seed: int = 0
) -> dict[str, Any]:
    """Mitsuba dictionary of scene ``name`` with BSDF dictionaries for its slots.

    Fewer BSDFs than slots are repeated cyclically (one material fills the Cornell box).
    """
    scene = get_scene(name)
    check_size_spp(size, spp)
    if not bsdfs:
        raise GonioError(f"scene {name!r} needs at least one material")
    slots = [dict(bsdfs[k % len(bsdfs)]) for k in range(scene.slots)]
    mi = use_mitsuba()
    return scene.build(mi, slots, size, spp, seed)
