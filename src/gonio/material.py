"""A material: a model with its parameter values and how they were obtained; JSON IO.

Material JSON (``"gonio_material": 1``)::

    {
      "gonio_material": 1,
      "name": "gold-m2-ga",
      "model": "abc",
      "parameters": {"kd": [r, g, b], "A": [r, g, b], "B": 48.5, "C": 1.70, "eta": 9.02},
      "units": {"kd": "1", ...},
      "convention": "lowetal2012: ...",
      "channels": "camera_rgb",
      "provenance": {"data": "...", "metric": "m2", "optimizer": "ga", "cost": 0.01,
                     "seed": 1, "gonio_version": "0.1.0", ...}
    }

A neural BRDF of a measured material is a material too: ``"model": "nbrdf"`` with
``"source": "blue-metallic-paint"`` (or a path to an ``.npz``). Anywhere a material file is
accepted, the spec ``nbrdf:NAME`` names a shipped neural BRDF directly.

``"reciprocal": true`` (or the spec ``nbrdf:NAME#reciprocal``) makes the material the
Helmholtz-reciprocal part of its model, ``(f(wi, wo) + f(wo, wi)) / 2``
(:func:`reciprocal_material`, Eq. RC.1 of :mod:`gonio.models.reciprocal`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import __version__
from .atomic import atomic_write, json_default
from .errors import GonioError, MaterialError, check_integer
from .models import Model, get_model
from .samples import SampleTable, capture_geometry, in_plane_sweeps
from .table_format import CHANNEL_SPACES

__all__ = [
    "Material",
    "load_material",
    "read_material_json",
    "reciprocal_material",
    "sample_material",
]

FORMAT_VERSION = 1
NBRDF_PREFIX = "nbrdf:"
RECIPROCAL_OPTION = "#reciprocal"


@dataclass
class Material:
    """A model plus parameter values (validated against the model) plus provenance."""

    model: Model  # a model name is looked up (get_model)
    params: dict[str, Any]
    name: str = ""
    channels: str = "model_rgb"
    provenance: dict[str, Any] = field(default_factory=dict)
    source: str | None = None  # neural BRDFs: which network
    #: the file it was read from (:func:`load_material`; not saved): where its provenance's
    #: relative paths start
    origin: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.model, str):
            self.model = get_model(self.model)
        if not isinstance(self.model, Model):
            raise MaterialError(
                f"Material: model must be a model name or a gonio Model, got "
                f"{type(self.model).__name__}"
            )
        if self.channels not in CHANNEL_SPACES:
            raise MaterialError(
                f"channels {self.channels!r} is not one of {', '.join(CHANNEL_SPACES)}"
            )
        self.params = self.model.validate(self.params)
        if not self.name:
            self.name = self.source or self.model.name

    @classmethod
    def from_vector(cls, model: Model, x: ArrayLike, **kwargs: Any) -> Material:
        """Material from a flat parameter vector in :meth:`Model.flat_names` order."""
        return cls(model=model, params=model.unpack(x), **kwargs)

    @property
    def vector(self) -> NDArray[np.float64]:
        return self.model.pack(self.params)

    def evaluate(self, wi: ArrayLike, wo: ArrayLike) -> NDArray[np.float64]:
        """fr (1/sr) at ``(N, 3)`` direction pairs -> ``(N, 3)`` (numpy float64)."""
        return self.model.evaluate(wi, wo, self.params)

    # -------------------------------------------------------------- JSON
    @property
    def is_reciprocal_part(self) -> bool:
        """Whether the model is the reciprocal projection of another (Eq. RC.1)."""
        from .models.reciprocal import Reciprocal

        return isinstance(self.model, Reciprocal)

    def to_dict(self) -> dict[str, Any]:
        model = self.model.inner if self.is_reciprocal_part else self.model  # type: ignore[attr-defined]
        d: dict[str, Any] = {
            "gonio_material": FORMAT_VERSION,
            "name": self.name,
            "model": "nbrdf" if self.source is not None else model.name,
            "parameters": self.params,
            "units": {p.name: p.unit for p in self.model.parameters},
            "convention": self.model.convention,
            "channels": self.channels,
            "provenance": {"gonio_version": __version__, **self.provenance},
        }
        if self.source is not None:
            d["source"] = self.source
        if self.is_reciprocal_part:
            d["reciprocal"] = True
        return d

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the material JSON atomically."""
        path = Path(path)
        with atomic_write(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2, default=json_default)
            fh.write("\n")
        return path

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], origin: str = "material") -> Material:
        if not isinstance(d, Mapping) or "gonio_material" not in d:
            raise MaterialError(f"{origin}: not a gonio material (no 'gonio_material' key)")
        _check_version(d["gonio_material"], origin)
        if "model" not in d:
            raise MaterialError(f"{origin}: no 'model' key")
        try:
            wrap = d.get("reciprocal", False)
            if not isinstance(wrap, bool):
                raise MaterialError(f"'reciprocal' = {wrap!r:.40} must be true or false")
            if d["model"] == "nbrdf":
                mat = _neural_material(str(d.get("source", "")), origin, d)
            elif not isinstance(d["model"], str):
                raise MaterialError(f"'model' = {d['model']!r} must be a model name")
            else:
                mat = cls(
                    model=get_model(d["model"]),
                    params=_mapping(d, "parameters", {}),
                    name=_text(d, "name", ""),
                    channels=_text(d, "channels", "model_rgb"),
                    provenance=_mapping(d, "provenance", {}),
                )
            return reciprocal_material(mat, rename=False) if wrap else mat
        except GonioError as exc:
            raise MaterialError(f"{origin}: {exc}") from None


def sample_material(
    material: Material,
    *,
    geometry: str = "in-plane",
    theta_i: tuple[float, ...] = (0.0, 20.0, 30.0, 40.0),
    retro: bool = True,
    step: float = 0.5,
    theta_l: tuple[float, ...] = (0.0, -20.0, -30.0, -40.0),
    points: int = 2000,
    noise: float = 0.0,
    seed: int | None = None,
) -> SampleTable:
    """Sample a material on the paper's in-plane geometry -> :class:`SampleTable`.

    ``geometry="in-plane"``: goniometer sweeps at the incidences ``theta_i`` (degrees) plus,
    with ``retro``, the retro-reflective slice (:func:`gonio.samples.in_plane_sweeps`).
    ``geometry="capture"``: the far-field geometry of the cylinder captures at ``theta_l``
    (:func:`gonio.samples.capture_geometry`). ``noise`` is a relative (multiplicative)
    Gaussian noise level, reproducible with ``seed``.
    """
    if not np.isfinite(noise) or noise < 0:
        raise GonioError(f"noise must be a finite number >= 0, got {noise}")
    seed = None if seed is None else check_integer("seed", seed)
    extra: dict[str, Any] = {}
    if geometry == "in-plane":
        wi, wo, tl, retro_flag = in_plane_sweeps(theta_i, retro=retro, step=step)
        extra["retro"] = retro_flag
    elif geometry == "capture":
        wi, wo, tl = capture_geometry(theta_l, points=points)
    else:
        raise GonioError(f"unknown geometry {geometry!r}; choose 'in-plane' or 'capture'")
    fr = material.evaluate(wi, wo)
    if noise > 0:
        rng = np.random.default_rng(seed)
        fr = np.maximum(fr * (1.0 + noise * rng.standard_normal(fr.shape)), 0.0)
    meta = {
        "source": f"material:{material.name}",
        "channels": material.channels if material.channels in CHANNEL_SPACES else "model_rgb",
        "geometry": geometry,
        "noise": noise,
        "seed": seed,
    }
    return SampleTable.from_vectors(wi, wo, fr, theta_l=tl, extra=extra, meta=meta)


def reciprocal_material(material: Material, *, rename: bool = True) -> Material:
    """The Helmholtz-reciprocal part of ``material`` (Eq. RC.1), evaluated by the same
    :meth:`Material.evaluate`; same parameters, channels, source and provenance."""
    from .models.reciprocal import reciprocal_model

    if material.is_reciprocal_part:
        return material
    name = material.name
    if rename:
        name = f"{name}{RECIPROCAL_OPTION}" if material.source else f"{name}-reciprocal"
    return Material(
        model=reciprocal_model(material.model),
        params=material.params,
        name=name,
        channels=material.channels,
        provenance={**material.provenance, "reciprocal": "(f(wi, wo) + f(wo, wi)) / 2"},
        source=material.source,
    )


def load_material(spec: str | os.PathLike[str]) -> Material:
    """Load a material from a JSON file or a spec such as ``nbrdf:blue-metallic-paint``
    (``nbrdf:NAME#reciprocal``: its reciprocal part, :func:`reciprocal_material`)."""
    text = str(spec)
    if text.startswith(NBRDF_PREFIX):
        source, hash_, option = text[len(NBRDF_PREFIX) :].partition("#")
        if hash_ and option != RECIPROCAL_OPTION[1:]:
            raise MaterialError(
                f"{text}: unknown option '#{option}' (the only one is {RECIPROCAL_OPTION})"
            )
        mat = _neural_material(source, text)
        return reciprocal_material(mat) if hash_ else mat
    path = Path(spec)
    material = Material.from_dict(read_material_json(path), str(path))
    material.origin = str(path)
    return material


def read_material_json(path: Path) -> Any:
    """The parsed JSON of a material file, or one clear :class:`MaterialError`."""
    if not path.is_file():
        raise MaterialError(f"{path}: no such material file")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MaterialError(
            f"{path}: invalid JSON, so not a whole gonio material or colour standard (cut "
            f"short?): {exc}"
        ) from None
    except RecursionError:
        raise MaterialError(f"{path}: not a material file (JSON nested too deeply)") from None


def _neural_material(source: str, origin: str, d: Mapping[str, Any] | None = None) -> Material:
    from .data import nbrdf_channels
    from .models.neural import load_neural_brdf  # the network and its weights

    if not source:
        raise MaterialError(f"{origin}: a neural material needs a 'source'")
    model = load_neural_brdf(source)
    d = d or {}
    try:
        return Material(
            model=model,
            params={},
            name=_text(d, "name", "") or model.name,
            channels=_text(d, "channels", nbrdf_channels(Path(source).stem)),
            provenance=_mapping(d, "provenance", {"source": f"neural BRDF {source}"}),
            source=source,
        )
    except GonioError as exc:
        raise MaterialError(f"{origin}: {exc}") from None


def _mapping(d: Mapping[str, Any], key: str, default: dict[str, Any]) -> dict[str, Any]:
    v = d.get(key, default)
    if not isinstance(v, Mapping):
        raise MaterialError(f"'{key}' must be a JSON object, not {type(v).__name__} {v!r:.40}")
    return dict(v)


def _check_version(version: Any, origin: str) -> None:
    """Refuse a ``gonio_material`` format that is not a version number or newer than ours."""
    number = isinstance(version, int | float) and not isinstance(version, bool)
    if not (number and math.isfinite(version) and version == int(version)):
        raise MaterialError(
            f"{origin}: gonio_material {version!r:.40} is not a format version (this gonio "
            f"reads {FORMAT_VERSION})"
        )
    if version > FORMAT_VERSION:
        raise MaterialError(
            f"{origin}: gonio_material format {int(version)} is newer than this gonio reads "
            f"({FORMAT_VERSION}); upgrade gonio"
        )
    if version < 1:
        raise MaterialError(f"{origin}: gonio_material format {int(version)} does not exist")


def _text(d: Mapping[str, Any], key: str, default: str) -> str:
    v = d.get(key, default)
    if not isinstance(v, str):
        raise MaterialError(f"'{key}' must be a string, not {type(v).__name__} {v!r:.40}")
    return v
