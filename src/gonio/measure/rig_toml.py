"""Writing a rig back as TOML (``rig.toml``): the inverse of :func:`gonio.measure.rig.load_rig`.

Split from :mod:`gonio.measure.rig` (the reader) to keep both short; ``rig`` re-exports
:func:`rig_to_dict` and :func:`rig_to_toml`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .rig_types import Rig

__all__ = ["rig_to_dict", "rig_to_toml"]


def rig_to_dict(rig: Rig, relative_to: Path) -> dict[str, Any]:
    """The rig as the TOML mapping :func:`rig_from_dict` reads (image paths relative)."""

    def rel(p: Path) -> str:
        return os.path.relpath(p, relative_to).replace(os.sep, "/")

    camera: dict[str, Any] = {"distance_mm": float(rig.distance_mm)}
    if rig.fov_deg is not None:
        camera["fov_deg"] = float(rig.fov_deg)
    else:
        camera["focal_length_mm"] = float(rig.focal_length_mm or 0)
        camera["pixel_pitch_um"] = float(rig.pixel_pitch_um or 0)
    if rig.principal_point_px is not None:
        camera["principal_point_px"] = [float(v) for v in rig.principal_point_px]
    if rig.camera_offset_mm != (0.0, 0.0):
        camera["offset_mm"] = [float(v) for v in rig.camera_offset_mm]
    if rig.saturation is not None:
        camera["saturation"] = float(rig.saturation)
    if rig.roll_deg:
        camera["roll_deg"] = float(rig.roll_deg)
    if any(rig.distortion):
        camera["distortion"] = [float(v) for v in rig.distortion]
    if rig.vignetting:
        camera["vignetting"] = [float(v) for v in rig.vignetting]
    if rig.flat_field is not None:
        camera["flat_field"] = rel(rig.flat_field)
    camera["read_noise"] = float(rig.read_noise)
    camera["electrons_per_count"] = float(rig.electrons_per_count)
    camera["clip_margin"] = float(rig.clip_margin)
    camera["channels"] = str(rig.channels)
    if rig.characterisation is not None:
        camera["characterisation"] = str(rig.characterisation)
    rho = [float(v) for v in rig.white_reflectance]
    captures = []
    for c in rig.captures:
        cap: dict[str, Any] = {
            "theta_l_deg": float(c.theta_l_deg),
            "phi_l_deg": float(c.phi_l_deg),
            "light_distance_mm": float(c.light_distance_mm),
        }
        if c.lamp_diameter_mm:
            cap["lamp_diameter_mm"] = float(c.lamp_diameter_mm)
            cap["lamp_shape"] = str(c.lamp_shape)
        cap["sample"] = _files(c.sample_frames or (c.sample,), rel)
        if not c.same_photo:
            cap["white"] = _files(c.white_frames or (c.white,), rel)
        for key in ("sample_exposures", "white_exposures"):
            e = getattr(c, key)
            if e is not None:
                cap[key] = [float(v) for v in e]
        for key in ("dark", "white_dark"):
            p = getattr(c, key)
            if p is not None:
                cap[key] = rel(p)
        for key in ("sample_rows", "white_rows"):
            rows = getattr(c, key)
            if rows is not None:
                cap[key] = [int(rows[0]), int(rows[1])]
        if c.exposure_ratio == "exif":
            cap["exposure_ratio"] = "exif"
        elif c.exposure_ratio is not None:
            cap["exposure_ratio"] = float(c.exposure_ratio)
        captures.append(cap)
    return {
        "cylinder": _cylinder(rig),
        "camera": camera,
        "white": {"reflectance": rho[0] if len(set(rho)) == 1 else rho},
        "capture": captures,
    }


def _cylinder(rig: Rig) -> dict[str, Any]:
    """The ``[cylinder]`` table: the circle's radius or the ellipse's semi-axes."""
    if rig.semi_axes_mm is None:
        return {"radius_mm": float(rig.radius_mm)}
    return {"profile": "ellipse", "semi_axes_mm": [float(v) for v in rig.semi_axes_mm]}


def _files(paths: tuple[Path, ...], rel: Any) -> str | list[str]:
    """One file name, or a list of them (a bracket)."""
    names = [rel(p) for p in paths]
    return names[0] if len(names) == 1 else names


def rig_to_toml(rig: Rig, relative_to: Path, extra: Mapping[str, Any] | None = None) -> str:
    """TOML text of a rig, image paths relative to ``relative_to`` (the rig file's folder).

    Written by ``tomli_w``: every string is quoted by the TOML writer, so no value can add
    keys or sections. ``extra`` adds sections (e.g. ``[simulate]`` provenance).
    """
    import tomli_w

    data = rig_to_dict(rig, relative_to)
    data.update(extra or {})
    return "# gonio rig file (see docs/rig.md)\n" + tomli_w.dumps(data)
