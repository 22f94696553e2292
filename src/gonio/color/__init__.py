"""Colorimetry in the language of print: multi-angle geometries, CIELAB, ΔE00, flop index.

Floor 3 of the pipeline (beside ``fit/`` and ``sources/``): it reads materials and tables and
knows nothing of fitting or rendering.
"""

from .colorimetry import (
    ColorSpace,
    color_space,
    delta_e00,
    flop_index,
    lab_differences,
    lab_to_lch,
    xyz_to_lab,
)
from .geometry import GEOMETRY_SETS, AngleGeometry, geometry_vectors, parse_geometries
from .multiangle import ColorComparison, MultiAngleColors, compare_colors, material_colors
from .reciprocity import ReciprocityDefect, reciprocity_defect

__all__ = [
    "GEOMETRY_SETS",
    "AngleGeometry",
    "ColorComparison",
    "ColorSpace",
    "MultiAngleColors",
    "ReciprocityDefect",
    "color_space",
    "compare_colors",
    "delta_e00",
    "flop_index",
    "geometry_vectors",
    "lab_differences",
    "lab_to_lch",
    "material_colors",
    "parse_geometries",
    "reciprocity_defect",
    "xyz_to_lab",
]
