"""Reciprocity defect (Eq. RC.2): 0 for every analytic model, a closed form for a constructed
non-reciprocal BRDF, and the measured neural BRDFs are not reciprocal."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from gonio.backend import Ops
from gonio.color import geometry_vectors, parse_geometries, reciprocity_defect
from gonio.material import Material, load_material
from gonio.models import MODELS, Geometry, Model

RHO, SLOPE = 0.4, 0.5


class Tilted(Model):
    """Grey, deliberately non-reciprocal: ``fr = rho / pi (1 + s (cos_i - cos_o))``."""

    name = "tilted-test"
    parameters = ()
    fittable = False

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        v = RHO / ops.pi * (1.0 + SLOPE * (g.cos_i - g.cos_o))
        return v, v, v


def cie_lightness(y: np.ndarray) -> np.ndarray:
    """CIE 1976 L* of a luminance factor (Y_n = 1), written out."""
    e, k = 216 / 24389, 24389 / 27
    return np.where(y > e, 116 * np.cbrt(y) - 16, k * y)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_analytic_models_are_reciprocal(name):
    model = MODELS[name]
    mat = Material(model, model.default_params(), channels="srgb_linear")
    d = reciprocity_defect(mat, "astm-e2539")  # includes E2194
    assert d.de00.max() < 1e-12
    assert np.nanmax(np.abs(d.ratio - 1.0)) < 1e-12


def test_closed_form_for_a_non_reciprocal_grey():
    """Neutral colours: ΔE00 = |ΔL*| / S_L (CIE 142-2001, ΔC = ΔH = 0), ratio (1-sx)/(1+sx)."""
    mat = Material(Tilted(), {}, channels="srgb_linear")
    geos = parse_geometries("astm-e2194")
    wi, wo = geometry_vectors(geos)
    x = SLOPE * (wi[:, 2] - wo[:, 2])
    l_f, l_r = cie_lightness(RHO * (1 + x)), cie_lightness(RHO * (1 - x))
    lbar = 0.5 * (l_f + l_r)
    s_l = 1 + 0.015 * (lbar - 50) ** 2 / np.sqrt(20 + (lbar - 50) ** 2)
    want = np.abs(l_f - l_r) / s_l
    d = reciprocity_defect(mat, geos)
    assert want.min() > 0.5  # the construct is far from reciprocal at every geometry
    np.testing.assert_allclose(d.de00, want, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d.ratio, np.repeat(((1 - x) / (1 + x))[:, None], 3, 1), rtol=1e-12)
    s = d.summary()
    assert s["dE00_max"] == pytest.approx(want.max()) and s["dE00_mean"] == pytest.approx(
        want.mean()
    )
    assert [r["name"] for r in d.rows()] == [g.name for g in geos]


def test_neural_brdfs_are_not_reciprocal():
    """Measured today (benchmarks/bench_goniochromatic.py prints the same floor)."""
    ibiza = reciprocity_defect(load_material("nbrdf:cc-ibiza-sunset"))
    pearl = reciprocity_defect(load_material("nbrdf:pearl-paint"))
    assert ibiza.de00.max() > 5.0  # 7.1 at 45as25
    assert pearl.de00.max() < 1.0  # MERL data are reciprocal; the network nearly so (0.38)
    fixed = reciprocity_defect(load_material("nbrdf:cc-ibiza-sunset#reciprocal"))
    assert fixed.de00.max() == 0.0
