"""The material a simulated rig photographs: a Mitsuba BSDF dict from a spec, and its fr.

:func:`load_bsdf_spec` turns a gonio material, an ``nbrdf:NAME`` or a Mitsuba BSDF dict into
the dict :func:`gonio.measure.simulate.simulate` renders; :func:`bsdf_fr` evaluates such a
dict at gonio's local directions (the ground truth the simulated measurement is judged by).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError
from ..material import read_material_json

__all__ = ["bsdf_fr", "load_bsdf_spec"]


def load_bsdf_spec(spec: str | Path | Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    """A Mitsuba BSDF dict and a label from a material file, a JSON BSDF dict or a spec.

    Accepted: a gonio material JSON (``"gonio_material"``; rendered through
    :func:`gonio.render.plugins.mitsuba_bsdf_dict`), ``nbrdf:NAME``, a JSON file or string
    holding a Mitsuba BSDF dict such as ``{"type": "roughconductor", "material": "Au",
    "alpha": 0.2}``, or such a dict itself.
    """
    if isinstance(spec, Mapping):
        return _checked_dict(dict(spec), "BSDF dict"), str(spec.get("type"))
    text = str(spec)
    if text.startswith("nbrdf:"):
        return _gonio_material(text), text
    if text.lstrip().startswith("{"):
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GonioError(f"material {text!r}: invalid JSON ({exc})") from None
        return load_bsdf_spec(d)
    path = Path(text)
    d = read_material_json(path)
    if isinstance(d, dict) and "gonio_material" in d:
        return _gonio_material(path), path.stem
    if isinstance(d, dict) and "type" in d:
        return _checked_dict(d, str(path)), path.stem
    raise GonioError(f"{path}: neither a gonio material nor a Mitsuba BSDF dict (no 'type')")


def _checked_dict(d: dict[str, Any], origin: str) -> dict[str, Any]:
    if "type" not in d:
        raise GonioError(f"{origin}: a Mitsuba BSDF dict needs a 'type'")
    mi = _mitsuba()
    try:
        mi.load_dict(dict(d))
    except Exception as exc:
        raise GonioError(f"{origin}: Mitsuba cannot build this BSDF: {exc}") from None
    return d


def _gonio_material(spec: str | Path) -> dict[str, Any]:
    from ..material import load_material
    from ..render.plugins import mitsuba_bsdf_dict

    return dict(mitsuba_bsdf_dict(load_material(spec)))


def _mitsuba() -> Any:
    from ..render.variant import use_mitsuba

    return use_mitsuba()


def bsdf_fr(bsdf: Mapping[str, Any], wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """fr (1/sr, ``(N, 3)``) of a Mitsuba BSDF at gonio's local directions.

    Mitsuba's ``si.wi`` is gonio's ``wo`` (toward the camera) and the ``wo`` argument of
    ``eval`` is gonio's ``wi`` (toward the light); ``eval`` includes the cosine of that
    direction, which is divided out.
    """
    mi = _mitsuba()
    b = mi.load_dict(dict(bsdf))
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.wi = mi.Vector3f(*(wo[:, k].astype(np.float32) for k in range(3)))
    si.uv = mi.Point2f(0.5, 0.5)
    ctx = mi.BSDFContext()
    val = b.eval(ctx, si, mi.Vector3f(*(wi[:, k].astype(np.float32) for k in range(3))))
    out = np.array(val, dtype=np.float64).reshape(3, -1).T if np.ndim(val) else np.array(val)
    out = np.asarray(out, dtype=np.float64)
    if out.shape != wi.shape:
        out = np.asarray(val, dtype=np.float64).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        return out / np.maximum(wi[:, 2:3], 1e-12)
