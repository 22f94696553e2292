"""Known-answer tables for the fit tests: published MERL fits on the paper's capture geometry."""

from __future__ import annotations

from typing import Any

import numpy as np

from gonio.data import published_fit
from gonio.material import Material
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry

#: a hue-shifting per-channel ABC truth (Eq. PC.1): each channel's lobe has its own width, so
#: no shared-lobe model holds it
PER_CHANNEL_ABC = {
    "kd": [0.05, 0.1, 0.08],
    "A": [8.0, 3.0, 1.0],
    "B": [2000.0, 200.0, 30.0],
    "C": [0.7, 1.2, 0.5],
    "eta": [1.4, 1.6, 2.5],
}


def published(model: str, material: str) -> dict[str, Any]:
    """A published MERL fit shipped in ``gonio/data/fits`` as a gonio parameter set."""
    return published_fit(model, material)


def known_table(
    model: str, params: dict[str, Any], points: int = 50, noise: float = 0.0, seed: int = 7
) -> SampleTable:
    """The model sampled on the far-field capture geometry of the paper's 4 theta_L."""
    wi, wo, tl = capture_geometry(points=points)
    rgb = get_model(model).evaluate(wi, wo, params)
    if noise:
        rgb = rgb * (1.0 + noise * np.random.default_rng(seed).standard_normal(rgb.shape))
        rgb = np.maximum(rgb, 0.0)
    return SampleTable.from_vectors(wi, wo, rgb, theta_l=tl, meta={"source": f"{model} truth"})


def table_truth(model: str = "ggx_table2") -> Material:
    """A colour-shifting table with zero second differences (no penalty bias): the cells
    follow a linear trend in the theta_d knot index, a different one per channel."""
    m = get_model(model)
    if model.startswith("ggx"):
        base = {"kd": [0.30, 0.20, 0.10], "ks": [0.8, 0.9, 1.0], "alpha": 0.12, "eta": 1.6}
    else:  # ABC: its A (the tabulated specular scale) is a log-scaled parameter. The table
        # absorbs the Fresnel factor's theta_d trend, so the fits take eta to its bound (100):
        # a truth with eta = 1.6 there would be a biased truth, not a test of the covariance
        base = {"kd": [0.30, 0.20, 0.10], "A": [2.0, 2.2, 2.4], "B": 300.0, "C": 1.2, "eta": 100.0}
    params = m.from_base(base)
    spec = m.table_names[1]
    for lab in m.table_labels:
        k = int(lab.split("_")[0])
        params[f"kd{lab}"] = [0.30 - 0.02 * k, 0.20 + 0.02 * k, 0.10 + 0.01 * k]
        params[f"{spec}{lab}"] = [
            v * f for v, f in zip(base[spec], (1 + 0.03 * k, 1 - 0.04 * k, 1), strict=True)
        ]
    return Material(m, params, channels="srgb_linear")
