"""Inputs for the study tests: sample tables of known ABC materials and a tiny study file."""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np

from gonio.material import Material
from gonio.models import get_model
from gonio.samples import PAPER_THETA_L, SampleTable, capture_geometry

TRUTH = {
    "shiny": {"kd": [0.05, 0.04, 0.02], "A": [2.0, 1.5, 0.8], "B": 300.0, "C": 1.0, "eta": 1.5},
    "matte": {"kd": [0.10, 0.15, 0.20], "A": [0.3, 0.3, 0.3], "B": 30.0, "C": 1.5, "eta": 1.6},
}
FIT = "population = 16\nmax_generations = 6\nstall_generations = 6\n"


def write_inputs(folder: Path) -> None:
    """Two capture-geometry sample tables of known ABC materials."""
    wi, wo, tl = capture_geometry(PAPER_THETA_L, points=120)
    for name, params in TRUTH.items():
        mat = Material(get_model("abc"), params, name=name)
        SampleTable.from_vectors(wi, wo, mat.evaluate(wi, wo), theta_l=tl).write(
            folder / f"{name}.csv"
        )


def study_text(extra_fits: str = "", fit: str = FIT, optimizer: str = "ga") -> str:
    return f"""
name = "tiny"
workers = 0
[fit]
{fit}
[[sample]]
name = "shiny"
table = "shiny.csv"

[[sample]]
name = "matte"
table = "matte.csv"

[[fits]]
models = ["abc"]
metrics = ["m1", "m2"]
optimizers = ["{optimizer}"]
subsets = ["all"]
{extra_fits}
[report]
renders = false
"""


def hand_de00(fit: Material, truth: Material, aspecular: float) -> float:
    """CIEDE2000 at 45asA by colour-science: wi at 45 deg, wo at 45 - A deg on the other
    side of the normal (A = 0 the mirror direction), beta = pi fr read as linear sRGB, the
    reference white that of RGB = (1, 1, 1) (gonio's convention; colour's rounded D65 xy
    differs by ~1e-3 ΔE00)."""
    ti, tr = np.radians(45.0), np.radians(45.0 - aspecular)
    wi = np.array([[np.sin(ti), 0.0, np.cos(ti)]])
    wo = np.array([[-np.sin(tr), 0.0, np.cos(tr)]])
    cs = colour.RGB_COLOURSPACES["sRGB"]
    white = colour.XYZ_to_xy(colour.RGB_to_XYZ(np.ones(3), cs))
    lab = [
        colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.pi * m.evaluate(wi, wo)[0], cs), white)
        for m in (truth, fit)
    ]
    return float(colour.delta_E(*lab, method="CIE 2000"))
