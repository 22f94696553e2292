"""How far a material is from Helmholtz reciprocity, in colour, at multi-angle geometries.

For each geometry ``(wi, wo)`` (:mod:`gonio.color.geometry`) the material is evaluated in both
orientations; the defect is the CIEDE2000 difference of the two colours and the per-channel
ratio of the two ``fr``::

    dE_rec(g) = dE00(Lab(pi f(wi, wo)), Lab(pi f(wo, wi))),
    r_c(g)    = f_c(wo, wi) / f_c(wi, wo)                                          (RC.2)

0 and 1 for every reciprocal BRDF (every analytic gonio model); the Sztrajman et al. (2021)
neural BRDFs are not reciprocal (:mod:`gonio.models.reciprocal`). A table measured on a
goniometer holds one orientation of each pair; a model fitted to it and a truth evaluated in
the other orientation cannot agree better than ``dE_rec`` (the "reciprocity floor" that
``benchmarks/bench_goniochromatic.py`` prints). Tests: ``tests/color/test_reciprocity.py``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from .colorimetry import ColorSpace, color_space, delta_e00
from .geometry import AngleGeometry, geometry_vectors, parse_geometries

__all__ = ["ReciprocityDefect", "reciprocity_defect"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReciprocityDefect:
    """Eq. RC.2 per geometry: ``de00`` ``(G,)``, ``ratio`` ``(G, 3)`` (NaN where fr = 0),
    and both orientations' CIELAB ``lab_forward`` (``wi -> wo``) / ``lab_reverse``."""

    geometries: tuple[AngleGeometry, ...]
    de00: Array
    ratio: Array
    lab_forward: Array
    lab_reverse: Array

    def summary(self) -> dict[str, float]:
        """Mean / max ΔE00 over the geometries and the largest ``|ln r_c|`` (finite ones)."""
        lr = np.abs(np.log(self.ratio[np.isfinite(self.ratio) & (self.ratio > 0)]))
        return {
            "dE00_mean": float(self.de00.mean()),
            "dE00_max": float(self.de00.max()),
            "max_abs_log_ratio": float(lr.max()) if lr.size else float("nan"),
        }

    def rows(self) -> list[dict[str, Any]]:
        """One dict per geometry: ``name``, ``dE00``, ``ratio`` ``[r, g, b]`` (None for NaN)."""
        return [
            {
                "name": g.name,
                "dE00": float(self.de00[k]),
                "ratio": [float(v) if np.isfinite(v) else None for v in self.ratio[k]],
            }
            for k, g in enumerate(self.geometries)
        ]


def reciprocity_defect(
    material: Any,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    space: ColorSpace | None = None,
    characterisation: Any | None = None,
) -> ReciprocityDefect:
    """Eq. RC.2 of a :class:`gonio.material.Material` at ``geometries`` (default ASTM E2194)."""
    geos = parse_geometries(geometries)
    if space is None:
        space = color_space(
            material.channels, getattr(material, "provenance", None), characterisation
        )
    wi, wo = geometry_vectors(geos)
    fwd = np.asarray(material.evaluate(wi, wo), dtype=np.float64)
    rev = np.asarray(material.evaluate(wo, wi), dtype=np.float64)
    if not (np.all(np.isfinite(fwd)) and np.all(np.isfinite(rev))):
        raise GonioError(f"material {material.name}: non-finite fr at a multi-angle geometry")
    lab_f, lab_r = space.to_lab(np.pi * fwd), space.to_lab(np.pi * rev)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(fwd > 0, rev / np.where(fwd > 0, fwd, 1.0), np.nan)
    return ReciprocityDefect(geos, delta_e00(lab_f, lab_r), ratio, lab_f, lab_r)
