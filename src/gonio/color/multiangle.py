"""Multi-angle colour of a material: CIELAB at standard geometries, and ΔE00 against a reference.

``material_colors`` evaluates ``fr`` exactly at each geometry (:mod:`gonio.color.geometry`),
forms the radiance factor ``beta = pi fr`` and converts it with the channel space of the
material (:mod:`gonio.color.colorimetry`). ``compare`` gives ΔE00, ΔL*, ΔC*ab, ΔH*ab per
geometry and the flop index of both sides.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from .colorimetry import ColorSpace, color_space, flop_index, lab_differences, lab_to_lch
from .geometry import AngleGeometry, geometry_vectors, parse_geometries

__all__ = ["ColorComparison", "MultiAngleColors", "compare_colors", "material_colors"]

Array = NDArray[np.float64]
FLOP_GEOMETRIES = ("45as15", "45as45", "45as110")


@dataclass(frozen=True)
class MultiAngleColors:
    """Colour at a set of geometries: ``beta`` (radiance factor), XYZ and CIELAB, ``(G, 3)``.

    ``measured[g]`` is False where a table does not reach geometry ``g`` (values are NaN).
    """

    geometries: tuple[AngleGeometry, ...]
    beta: Array
    xyz: Array
    lab: Array
    space: ColorSpace
    measured: NDArray[np.bool_] = field(default=None)  # type: ignore[assignment]
    source: str = ""
    #: tables only: distance (deg, in (theta_h, theta_d)) of the nearest sample used, the
    #: number of samples averaged and the tolerance (see :mod:`gonio.color.tables`)
    distance_deg: Array | None = None
    neighbours: NDArray[np.int_] | None = None
    tolerance_deg: float | None = None
    #: tables only: ``measured`` / ``interpolated`` / ``extrapolated`` per geometry, the
    #: classification of :func:`gonio.color.tables.geometry_coverage` (the fit's coverage)
    reach: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.measured is None:
            object.__setattr__(self, "measured", np.all(np.isfinite(self.lab), axis=1))

    @property
    def lch(self) -> Array:
        return lab_to_lch(self.lab)

    def index(self, name: str) -> int | None:
        for k, g in enumerate(self.geometries):
            if g.name == name:
                return k
        return None

    @property
    def flop_index(self) -> float | None:
        """X-Rite flop index when 45as15, 45as45 and 45as110 are all present and measured."""
        ks = [self.index(n) for n in FLOP_GEOMETRIES]
        if any(k is None or not self.measured[k] for k in ks):
            return None
        l15, l45, l110 = (float(self.lab[k, 0]) for k in ks)  # type: ignore[index]
        fi = float(flop_index(l15, l45, l110))
        return fi if np.isfinite(fi) else None  # L*45 = 0: undefined

    def rows(self) -> list[dict[str, Any]]:
        """One dict per geometry: name, angles, wi, wo, L, a, b, C, h (None where not measured)."""
        out = []
        lch = self.lch
        for k, g in enumerate(self.geometries):
            ok = bool(self.measured[k])
            row: dict[str, Any] = {
                "name": g.name,
                "illumination_deg": g.illumination_deg,
                "aspecular_deg": g.aspecular_deg,
                "wi": g.wi.tolist(),
                "wo": g.wo.tolist(),
                "measured": ok,
            }
            for key, v in zip("LabCh", (*self.lab[k], lch[k, 1], lch[k, 2]), strict=True):
                row[key] = float(v) if ok else None
            if self.distance_deg is not None:
                row["how"] = _how(self, k)
            if self.reach is not None:
                row["reach"] = self.reach[k]
                row["distance_deg"] = float(self.distance_deg[k]) if ok else None
            out.append(row)
        return out


def _how(c: MultiAngleColors, k: int) -> str:
    if not c.measured[k]:
        return f"not measured (no sample within {c.tolerance_deg:g} deg)"
    n = 0 if c.neighbours is None else int(c.neighbours[k])
    how = "nearest sample" if n == 1 else f"mean of {n} samples"
    how += f" within {c.tolerance_deg:g} deg"
    if c.reach is not None and c.reach[k] == "extrapolated":
        how += ", at the data's edge (outside their (θh, θd) hull: extrapolated)"
    return how


def material_colors(
    material: Any,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    characterisation: Any | None = None,
    space: ColorSpace | None = None,
) -> MultiAngleColors:
    """CIELAB of a :class:`gonio.material.Material` at each geometry (fr evaluated exactly)."""
    geos = parse_geometries(geometries)
    if space is None:
        space = color_space(
            material.channels, getattr(material, "provenance", None), characterisation
        )
    wi, wo = geometry_vectors(geos)
    beta = np.pi * np.asarray(material.evaluate(wi, wo), dtype=np.float64)
    if not np.all(np.isfinite(beta)):
        raise GonioError(f"material {material.name}: non-finite fr at a multi-angle geometry")
    xyz = space.to_xyz(beta)
    return MultiAngleColors(geos, beta, xyz, space.to_lab(beta), space, source=material.name)


@dataclass(frozen=True)
class ColorComparison:
    """Per-geometry differences of ``test`` against ``reference`` (``NaN`` where not both)."""

    reference: MultiAngleColors
    test: MultiAngleColors
    differences: dict[str, Array]

    @property
    def de00(self) -> Array:
        return self.differences["dE00"]

    def summary(self) -> dict[str, Any]:
        """ΔE00 mean / max over the geometries both sides have (``None`` if none), their
        number, and ``missing``: the geometries asked for that one side does not have."""
        ok = np.isfinite(self.de00)
        d = self.de00[ok]
        missing = [g.name for g, k in zip(self.reference.geometries, ok, strict=True) if not k]
        if d.size == 0:
            return {"dE00_mean": None, "dE00_max": None, "n": 0, "missing": missing}
        return {"dE00_mean": float(d.mean()), "dE00_max": float(d.max()), "n": int(d.size),
                "missing": missing}  # fmt: skip


def compare_colors(
    reference: MultiAngleColors,
    test: MultiAngleColors,
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> ColorComparison:
    """ΔE00 (with the parametric factors ``weights`` kL:kC:kH, :func:`~.colorimetry.delta_e00`)
    and ΔL*, ΔC*ab, ΔH*ab of ``test`` against ``reference``, matched by geometry name."""
    names = [g.name for g in reference.geometries]
    if names != [g.name for g in test.geometries]:
        raise GonioError(
            f"cannot compare colours at different geometries: {names} vs "
            f"{[g.name for g in test.geometries]}"
        )
    return ColorComparison(reference, test, lab_differences(reference.lab, test.lab, weights))
