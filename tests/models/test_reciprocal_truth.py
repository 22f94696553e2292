"""The fine tensor colour tables against a measured paint's reciprocal truth (issue 12).

The neural BRDF of irid-flake-paint1 (RGL, an iridescent flake paint; not a gonio model) is
not reciprocal (Eq. RC.2: ΔE00 up to 5.3 between the orientations at ASTM E2194). Its
reciprocal part (Eq. RC.1) is sampled on the paper's in-plane sweeps (2 % noise, seed 0, as in
``benchmarks/bench_goniochromatic.py``) and fitted by ``ggx_table2f``; the fit predicts the six
E2194 colours (45 deg incidence, not the table's geometries) within the issue's target, where
its own base model (GGX) misses by ΔE00 > 5 and the raw network differs by its floor.
"""

from __future__ import annotations

from gonio.color import compare_colors, material_colors
from gonio.fit.color_table import fit_color_table
from gonio.material import Material, load_material, sample_material
from gonio.models import get_model


def test_fine_table_meets_the_target_against_the_reciprocal_truth() -> None:
    raw = load_material("nbrdf:irid-flake-paint1")
    truth = load_material("nbrdf:irid-flake-paint1#reciprocal")
    table = sample_material(truth, geometry="in-plane", noise=0.02, seed=0)
    res = fit_color_table(table, "ggx_table2f", seed=1)  # its default_smoothness, 1e-7
    fitted = Material(res.material.model, res.material.params, channels=truth.channels)
    pred = material_colors(fitted)
    s = compare_colors(material_colors(truth), pred).summary()
    assert s["dE00_mean"] <= 1.0 and s["dE00_max"] <= 2.0, s  # measured 0.69 / 1.93
    base = Material(res.base.material.model, res.base.material.params, channels=truth.channels)
    b = compare_colors(material_colors(truth), material_colors(base)).summary()
    assert b["dE00_mean"] > 5.0, b  # the same lobe without the table
    r = compare_colors(material_colors(raw), pred).summary()
    assert r["dE00_max"] > 3.0, r  # the raw network: the other orientation at 45as45


def test_fit_uses_the_models_default_smoothness() -> None:
    assert get_model("ggx_table2f").default_smoothness == 1e-7
    assert get_model("ggx_table2").default_smoothness == 1e-6  # SMOOTHNESS, as before


def test_the_coat_table_extrapolates_to_45as_15_closer_than_the_air_table() -> None:
    """Eq. CT.6 on the same table: ``abc_table2c`` (angles refracted into the coat) predicts
    the extrapolated 45as-15 closer to the truth than ``abc_table2f`` (the same cells in air)
    and meets the target where the air table misses it (measured at seed 0: 45as-15 1.51
    against 2.18; mean / max 0.86 / 1.75 against 1.09 / 2.18)."""
    truth = load_material("nbrdf:irid-flake-paint1#reciprocal")
    table = sample_material(truth, geometry="in-plane", noise=0.02, seed=0)
    want = material_colors(truth)
    out = {}
    for name in ("abc_table2f", "abc_table2c"):
        res = fit_color_table(table, name, seed=1)
        fitted = Material(res.material.model, res.material.params, channels=truth.channels)
        cmp = compare_colors(want, material_colors(fitted))
        out[name] = dict(zip([g.name for g in want.geometries], cmp.de00, strict=True))
        out[name]["summary"] = cmp.summary()
    assert out["abc_table2c"]["45as-15"] < out["abc_table2f"]["45as-15"] - 0.4, out
    coat, air = out["abc_table2c"]["summary"], out["abc_table2f"]["summary"]
    assert coat["dE00_mean"] <= 1.0 and coat["dE00_max"] <= 2.0, coat
    assert air["dE00_max"] > 2.0, air
