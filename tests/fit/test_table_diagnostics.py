"""The colour-table fits' warnings and misfit rules (:func:`gonio.fit.diagnostics.table_warnings`,
:func:`gonio.fit.color_table.table_uncertainty_record`): the same rules as the other models'.
Before, a table fit had no warnings at all, and the demo's ggx_table2 fits of the rig's captures
(chi2_red ~1e4 against the captures' stated noise) carried ΔE00 radii of up to 63."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from fitdata import table_truth
from typer.testing import CliRunner

import gonio.fit.color_table as ct
from gonio.cli.main import app
from gonio.fit.diagnostics import STRUCTURE_WARN, table_warnings
from gonio.fit.uncertainty import CHI2_RED_MAX, ParameterUncertainty
from gonio.material import load_material, sample_material
from gonio.models import get_model
from gonio.samples import SampleTable


def _stated(table: SampleTable, relative: float, seed: int) -> SampleTable:
    """``table`` (noise-free) with Gaussian noise of ``relative`` x value + 0.2 % of the
    channel's peak added, and that standard deviation stated as se_R/G/B."""
    fr = table.rgb
    se = relative * fr + 0.002 * fr.max(axis=0)
    y = np.maximum(fr + se * np.random.default_rng(seed).standard_normal(fr.shape), 0.0)
    extra = {**table.extra, **{f"se_{c}": se[:, k] for k, c in enumerate("RGB")}}
    return dataclasses.replace(table, rgb=y, extra=extra)


@pytest.fixture(scope="module")
def gold() -> SampleTable:
    """The neural gold-metallic-paint on the paper's sweeps, 1 % noise stated."""
    clean = sample_material(
        load_material("nbrdf:gold-metallic-paint"), geometry="in-plane", noise=0.0, seed=3
    )
    return _stated(clean, 0.01, 4)


@pytest.mark.parametrize("seed", [1, 2])
def test_chi2_red_of_a_table_on_its_own_model_is_one(seed: int) -> None:
    """The table's own model with 2 % stated noise: chi2_red against the stated errors is ~1
    (an error in its units or its degrees of freedom moves it off), the residuals are not
    structured, no warning, and the colour radii are given."""
    table = _stated(
        sample_material(table_truth(), geometry="in-plane", noise=0.0, seed=3), 0.02, seed
    )
    prov = ct.fit_color_table(table, "ggx_table2", seed=1).material.provenance
    rec = prov["uncertainty"]
    assert 0.9 < rec["chi2_red"] < 1.2
    assert abs(rec["residual_autocorrelation"]) < 0.2
    assert prov["warnings"] == []
    assert len(rec["color"]["geometries"]) == 6


def test_a_table_that_misses_its_stated_errors_gets_a_note_not_radii(gold) -> None:
    """The coarse abc_table misses the gold paint's peak by chi2_red ~30 against its 1 % noise:
    the colour record is the misfit note and the fit warns; the fine ggx_table2 follows the
    same data (chi2_red < 10) and keeps its radii."""
    coarse = ct.fit_color_table(gold, "abc_table", seed=1).material.provenance
    assert coarse["uncertainty"]["chi2_red"] > 2 * CHI2_RED_MAX
    note = coarse["uncertainty"]["color"]
    assert "geometries" not in note and note["note"].startswith("no ΔE00 radius")
    assert any(w.startswith("the model misses the data") for w in coarse["warnings"])
    fine = ct.fit_color_table(gold, "ggx_table2", seed=1).material.provenance
    assert fine["uncertainty"]["chi2_red"] < CHI2_RED_MAX
    assert len(fine["uncertainty"]["color"]["geometries"]) == 6
    assert not any(w.startswith("the model misses the data") for w in fine["warnings"])


def test_without_stated_errors_a_structured_misfit_warns(gold) -> None:
    """The same misfit with the noise estimated from the residuals: no chi2_red, radii kept,
    and the residuals' autocorrelation along the captures (~0.66) gives the warning."""
    table = dataclasses.replace(gold, extra={})
    prov = ct.fit_color_table(table, "abc_table", seed=1).material.provenance
    rec = prov["uncertainty"]
    assert rec["chi2_red"] is None and len(rec["color"]["geometries"]) == 6
    assert rec["residual_autocorrelation"] > STRUCTURE_WARN
    assert any(w.startswith("the residuals follow the angles") for w in prov["warnings"])
    assert not any(w.startswith("the model misses the data") for w in prov["warnings"])


def test_table_warnings_name_the_shape_and_count_the_colours_at_bounds() -> None:
    """A shape parameter at its bound gets the analytic models' line; table colours at a
    bound are counted in one line, by table and side."""
    m = get_model("ggx_table2")
    mat = table_truth("ggx_table2")
    b = m.default_bounds()
    names = m.flat_names()
    x = np.asarray(m.pack(mat.params), dtype=np.float64)
    at = np.zeros(x.size, dtype=bool)
    for name in ("kd0_0_g", "kd0_1_g", "kd1_0_b"):
        k = names.index(name)
        x[k], at[k] = 0.0, True
    k = names.index("alpha")
    x[k], at[k] = b[1][k], True
    from gonio.fit.bounds import make_bounds

    unc = ParameterUncertainty(
        names=tuple(names),
        x=x,
        bounds=make_bounds(m),
        cov_z=np.zeros((x.size, x.size)),
        method="sandwich (Eq. CT.5)",
        noise="per-sample residuals (HC2 sandwich)",
        at_bound=at,
    )
    lines = table_warnings(unc, m)
    assert lines[0].startswith(f"alpha = {b[1][k]:.6g} ends at its upper bound")
    n_cells = 2 * 3 * len(m.table_labels)
    assert lines[1].startswith(
        f"3 of {n_cells} table colours end at a bound (kd: 3 at its lower bound)"
    )
    assert len(lines) == 2


def test_gonio_fit_prints_the_table_fits_warnings(gold, tmp_path) -> None:
    """`gonio fit` prints them and writes them to the material's provenance."""
    path = gold.write(tmp_path / "gold.csv")
    out = tmp_path / "m.json"
    res = CliRunner().invoke(app, ["fit", str(path), "--model", "abc_table", "-o", str(out)])
    assert res.exit_code == 0, res.output
    flat = " ".join(res.output.split())
    assert "warning: the model misses the data by chi2_red" in flat
    assert "no ΔE00 radius: the model misses the data" in flat
    assert json.loads(out.read_text())["provenance"]["warnings"]


def test_a_table_fits_bootstrap_refits_by_its_own_estimator(gold) -> None:
    """Each draw refits Eq. CT.2 with the fit's smoothness and scale (``provenance.table_fit``)
    from the fit's shape. It used to be the plain LM polish of every cell on exact M2 with no
    smoothness penalty: another estimator, whose draws of the coarse table's B on this paint
    all lay below the fit's own value. Now the draws bracket it; a table fit without the
    settings is refused."""
    from gonio.errors import GonioError
    from gonio.fit import fit
    from gonio.fit.diagnostics import bootstrap_fit

    result = fit(gold, "abc_table", "m2", "hybrid", seed=1)
    settings = result.material.provenance["table_fit"]
    assert settings["smoothness"] > 0 and len(settings["scale"]) == 2
    unc = bootstrap_fit(result, gold, 8, seed=2)
    for name in ("B", "C"):
        k = list(unc.names).index(name)
        assert unc.draws[:, k].min() < result.x[k] < unc.draws[:, k].max(), name
    del result.material.provenance["table_fit"]
    with pytest.raises(GonioError, match="table_fit"):
        bootstrap_fit(result, gold, 4, seed=2)
