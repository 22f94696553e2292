"""Search bounds of a fit and the search space the optimisers work in.

Parameters that span decades (``Model.log_mask()``: ABC ``A``, ``B``, ``eta``; Lafortune
``alpha``) are searched in ``log10`` space, the others linearly. The GA works in the unit cube
of that search space; every vector handed back is clipped to ``[lower, upper]`` in model units,
so bounds are never violated, not even by rounding of ``10**log10(x)``.

Named sets (:data:`NAMED_BOUNDS`): ``physical`` (the default: each model's
``Parameter.lower/upper``, wide enough for every physical material, e.g. ABC kd up to 1) and
``merl`` (the seed paper's GA bounds: the ranges of the published MERL fits shipped in
``gonio/data/fits``, for ``abc`` and ``lafortune``; the GA searches a smaller box, but kd stops at
0.411, below any white paper, because MERL's scale is 2-3x below absolute).

Overrides can be given as a mapping ``name -> (lo, hi)`` where ``name`` is a parameter (``kd``,
all channels) or a flat entry (``kd_r``); as an inline string ``"B=10:1e6,C=0.1:2"``, which may
start with a set name (``"merl,kd=0:1"``); or as a JSON/TOML file holding such a mapping
(``{"B": [10, 1e6]}``). Equal bounds fix a parameter. Each flat entry is bounded once: a name
given twice, or a parameter and one of its channels (``kd`` and ``kd_r``), is an error.
:attr:`Bounds.name` records the choice (``physical``, ``merl``, ``merl+overrides``, ...) for
the material's provenance.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GonioError
from ..models import Model

__all__ = ["NAMED_BOUNDS", "Bounds", "make_bounds", "parse_bounds_spec"]

Array = NDArray[np.float64]

NAMED_BOUNDS = ("physical", "merl")


@dataclass(frozen=True)
class Bounds:
    """Lower/upper bounds of a model's flat vector and the maps to search space and unit cube."""

    names: tuple[str, ...]
    lower: Array
    upper: Array
    log_mask: NDArray[np.bool_]
    name: str = "physical"

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def search_lower(self) -> Array:
        return np.where(
            self.log_mask, np.log10(np.where(self.log_mask, self.lower, 1.0)), self.lower
        )

    @property
    def search_upper(self) -> Array:
        return np.where(
            self.log_mask, np.log10(np.where(self.log_mask, self.upper, 1.0)), self.upper
        )

    def clip(self, x: ArrayLike) -> Array:
        """Clip model-unit vectors ``(..., n)`` into the bounds."""
        return np.clip(np.asarray(x, dtype=np.float64), self.lower, self.upper)

    def to_search(self, x: ArrayLike) -> Array:
        """Model units -> search space (``log10`` on log-scale entries)."""
        x = self.clip(x)
        return np.where(self.log_mask, np.log10(np.maximum(x, 1e-300)), x)

    def from_search(self, z: ArrayLike) -> Array:
        """Search space -> model units, clipped into the bounds."""
        z = np.clip(np.asarray(z, dtype=np.float64), self.search_lower, self.search_upper)
        return self.clip(np.where(self.log_mask, 10.0 ** np.where(self.log_mask, z, 0.0), z))

    def from_unit(self, u: ArrayLike) -> Array:
        """Unit cube ``[0, 1]^n`` -> model units."""
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        lo, hi = self.search_lower, self.search_upper
        return self.from_search(lo + u * (hi - lo))

    def to_unit(self, x: ArrayLike) -> Array:
        """Model units -> unit cube (fixed parameters map to 0)."""
        lo, hi = self.search_lower, self.search_upper
        width = np.where(hi > lo, hi - lo, 1.0)
        return np.clip((self.to_search(x) - lo) / width, 0.0, 1.0)

    def centre(self) -> Array:
        """Centre of the search box, in model units (geometric mean on log-scale entries)."""
        return self.from_unit(np.full(self.n, 0.5))

    def contains(self, x: ArrayLike) -> bool:
        x = np.asarray(x, dtype=np.float64)
        return bool(np.all((x >= self.lower) & (x <= self.upper)))

    def as_dict(self) -> dict[str, list[float]]:
        return {
            k: [float(lo), float(hi)]
            for k, lo, hi in zip(self.names, self.lower, self.upper, strict=True)
        }


def _split_named(spec: str | Path) -> tuple[str | None, str]:
    """``"merl,B=10:1e6"`` -> ``("merl", "B=10:1e6")``; a spec without a set name -> None."""
    text = str(spec).strip()
    head, _, rest = text.partition(",")
    if head.strip().lower() in NAMED_BOUNDS:
        return head.strip().lower(), rest.strip()
    return None, text


def parse_bounds_spec(spec: str | Path) -> dict[str, tuple[float, float]]:
    """Bounds from an inline ``"B=10:1e6,C=0.1:2"`` string or a JSON/TOML file path."""
    text = str(spec).strip()
    path = Path(text)
    if path.suffix.lower() in (".json", ".toml") or path.is_file():
        if not path.is_file():
            raise GonioError(f"{path}: no such bounds file")
        try:
            raw: Any = (
                tomllib.loads(path.read_text())
                if path.suffix.lower() == ".toml"
                else json.loads(path.read_text(), object_pairs_hook=_unique_keys)
            )
        except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise GonioError(f"{path}: cannot parse bounds file: {exc}") from None
        except _RepeatedKey as exc:
            raise GonioError(f"{path}: bounds of {exc} are given twice") from None
        if not isinstance(raw, Mapping):
            raise GonioError(f"{path}: bounds file must hold a mapping name -> [lo, hi]")
        return {str(k): _pair(v, f"{path}: {k}") for k, v in raw.items()}
    out: dict[str, tuple[float, float]] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2:
            raise GonioError(f"bounds: {item!r} is not NAME=LO:HI (e.g. B=10:1e6)")
        if name.strip() in out:
            raise GonioError(f"bounds: {name.strip()} is given twice in {text!r}")
        out[name.strip()] = _pair((lo, hi), f"bounds: {item!r}")
    if not out:
        raise GonioError(f"bounds: {text!r} gives no bounds (expected e.g. B=10:1e6,C=0.1:2)")
    return out


class _RepeatedKey(Exception):
    """A JSON object names a key twice (``json`` keeps the last silently)."""


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _RepeatedKey(k)
        out[k] = v
    return out


def _pair(v: Any, where: str) -> tuple[float, float]:
    try:
        lo, hi = (float(t) for t in v)
    except (TypeError, ValueError):
        raise GonioError(f"{where}: bounds must be two numbers [lo, hi], got {v!r}") from None
    return lo, hi


def make_bounds(
    model: Model, bounds: Mapping[str, Any] | str | Path | Bounds | None = None
) -> Bounds:
    """The model's default bounds, overridden by ``bounds`` (see the module docstring)."""
    if isinstance(bounds, Bounds):
        return bounds
    names = tuple(model.flat_names())
    lower, upper = (np.array(a, dtype=np.float64) for a in model.default_bounds())
    log_mask = model.log_mask()
    set_name = "physical"
    if isinstance(bounds, str | Path):
        named, rest = _split_named(bounds)
        if named is not None:
            set_name = named
            _apply(model, names, lower, upper, log_mask, _named_set(model, named))
        bounds = parse_bounds_spec(rest) if rest else None
    if bounds:
        set_name += "+overrides"
        _apply(model, names, lower, upper, log_mask, bounds)
    return Bounds(names, lower, upper, log_mask, set_name)


def _named_set(model: Model, name: str) -> dict[str, tuple[float, float]]:
    """The overrides of a named set (``physical``: none)."""
    if name == "physical":
        return {}
    from ..data import published_ranges

    try:
        return published_ranges(model.name)
    except GonioError:
        raise GonioError(
            f"bounds 'merl': there are no published MERL fits of model {model.name!r} "
            "(only of abc and lafortune); use the default (physical) bounds or give them"
        ) from None


def _apply(
    model: Model,
    names: tuple[str, ...],
    lower: Array,
    upper: Array,
    log_mask: NDArray[np.bool_],
    bounds: Mapping[str, Any],
) -> None:
    """Write the overrides ``bounds`` into ``lower``/``upper`` (checked, also against the
    parameters' physical ranges)."""
    owner = {
        name: p
        for p in model.parameters
        for name in ([f"{p.name}_{c}" for c in "rgb"] if p.per_channel else [p.name])
    }
    set_by: dict[int, str] = {}  # flat index -> the key that bounded it
    for key, value in bounds.items():
        lo, hi = _pair(value, f"bounds {key}")
        if key in names:
            idx = [names.index(key)]
        elif any(p.name == key for p in model.parameters):
            idx = [
                i
                for i, nm in enumerate(names)
                if nm == key or (nm.rsplit("_", 1)[0] == key and model.parameter(key).per_channel)
            ]
        else:
            raise GonioError(
                f"bounds: model {model.name!r} has no parameter {key!r} "
                f"(parameters: {', '.join(names)})"
            )
        for i in idx:
            if i in set_by:
                raise GonioError(
                    f"bounds: {names[i]} is bounded twice (by {set_by[i]!r} and {key!r})"
                )
            set_by[i] = key
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise GonioError(f"bounds {key}: {lo}:{hi} must be finite")
            if lo > hi:
                raise GonioError(f"bounds {key}: lower bound {lo:g} > upper bound {hi:g}")
            if log_mask[i] and lo <= 0:
                raise GonioError(
                    f"bounds {key}: {key} is searched in log10 space, its lower bound must "
                    f"be > 0 (got {lo:g})"
                )
            p_lo, p_hi, p_open = owner[names[i]].physical_limits()
            if lo < p_lo or hi > p_hi or (p_open and lo <= p_lo):
                raise GonioError(
                    f"bounds {key}: {lo:g}:{hi:g} leaves the physical range "
                    f"{'(' if p_open else '['}{p_lo:g}, {p_hi:g}] of {key}"
                )
            lower[i], upper[i] = lo, hi
