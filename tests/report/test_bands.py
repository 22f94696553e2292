"""Delta-method bands of fitted fr (``gonio.report.bands``) against Monte Carlo draws."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.fit import fit
from gonio.material import Material, load_material, sample_material
from gonio.models import get_model
from gonio.report.bands import fr_band


@pytest.fixture(scope="module")
def fitted() -> tuple[Material, object]:
    """ABC fitted to a GGX material's in-plane sweeps with 2 % noise (not its own model)."""
    truth = Material(
        get_model("ggx"), {"kd": [0.2, 0.3, 0.4], "ks": [1, 1, 1], "alpha": 0.2, "eta": 1.5}
    )
    table = sample_material(truth, geometry="in-plane", noise=0.02, seed=0)
    return fit(table, "abc", "m2", "hybrid", seed=1).material, table


def test_band_matches_monte_carlo_draws_of_the_covariance(fitted) -> None:
    """sd of fr over 4,000 draws ``z ~ N(z_fit, Cov(z))`` against the first-order sd."""
    mat, table = fitted
    rows = np.linspace(0, len(table) - 1, 40).astype(int)
    wi, wo = table.wi[rows], table.wo[rows]
    band = fr_band(mat, wi, wo)
    assert band is not None and band.level == 0.95
    np.testing.assert_allclose(band.fr, mat.evaluate(wi, wo), rtol=1e-12)
    rec = mat.provenance["uncertainty"]
    cov = np.asarray(rec["cov_search"])
    log = np.array([s == "log10" for s in rec["search"]])
    x = mat.model.pack(mat.params)
    z = np.where(log, np.log10(x), x)
    draws = np.random.default_rng(3).multivariate_normal(z, cov, size=4000)
    fr = mat.model.evaluate_population(np.where(log, 10.0**draws, draws), wi, wo)
    np.testing.assert_allclose(band.sd, fr.std(axis=0), rtol=0.08)
    assert np.all(band.lower < band.fr) and np.all(band.upper > band.fr)
    assert np.all(band.sd > 0)
    whole = fr_band(mat, table.wi, table.wo)  # every sample: a thin band (docs/uncertainty.md)
    assert np.max(whole.half_width / whole.fr) < 0.01


def test_no_band_without_a_delta_method_record(fitted) -> None:
    mat, table = fitted
    bare = Material(mat.model, mat.params, name="bare")
    assert fr_band(bare, table.wi[:3], table.wo[:3]) is None
    boot = Material(mat.model, mat.params, provenance={"uncertainty": {"method": "bootstrap"}})
    assert fr_band(boot, table.wi[:3], table.wo[:3]) is None


def test_plot_slices_shades_the_band_around_each_fitted_line(fitted) -> None:
    from matplotlib.collections import PolyCollection

    from gonio.report.plots import plot_slices

    mat, table = fitted
    _, axes = plot_slices(table, mat)
    for ax in axes:
        (line,) = ax.get_lines()
        (fill,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert "95% band" in fill.get_label()
        y = line.get_ydata()
        x = line.get_xdata()
        verts = fill.get_paths()[0].vertices  # the outline: both edges at the line's x
        at_x = [verts[verts[:, 0] == v, 1] for v in x]
        assert all(len(e) >= 2 for e in at_x)
        bottom, top = np.array([e.min() for e in at_x]), np.array([e.max() for e in at_x])
        assert np.all(bottom < y) and np.all(top > y)
    _, axes = plot_slices(table, mat, bands=False)
    assert not any(isinstance(c, PolyCollection) for ax in axes for c in ax.collections)


def test_gonio_plot_draws_the_band_unless_asked_not_to(fitted, tmp_path, monkeypatch) -> None:
    from typer.testing import CliRunner

    from gonio.cli.main import app
    from gonio.report import plots

    mat, table = fitted
    mat.save(tmp_path / "m.json")
    table.write(tmp_path / "t.csv")
    seen: list[bool] = []
    real = plots.plot_slices
    monkeypatch.setattr(
        plots, "plot_slices", lambda *a, **k: (seen.append(k["bands"]), real(*a, **k))[1]
    )
    for flag, out in (([], "a"), (["--no-bands"], "b")):
        args = [
            "plot",
            str(tmp_path / "m.json"),
            str(tmp_path / "t.csv"),
            "-o",
            str(tmp_path / out),
        ]
        res = CliRunner().invoke(app, [*args, "--format", "png", *flag])
        assert res.exit_code == 0, res.output
        assert (tmp_path / out / "slices-abc-m2-hybrid.png").is_file()
    assert seen == [True, False]


def test_a_poorly_pinned_fit_gets_a_wide_band_but_keeps_its_axes(fitted) -> None:
    """Variances 1e6 times larger (a parameter the data hardly pin, e.g. eta at 100): the band
    is finite and 1000 times wider, no overflow; the panels' y range still fits the points
    and the line, not the band."""
    import copy
    import warnings

    from gonio.report.plots import plot_slices

    mat, table = fitted
    wide = copy.deepcopy(mat)
    rec = wide.provenance["uncertainty"]
    rec["cov_search"] = (np.asarray(rec["cov_search"]) * 1e6).tolist()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow in 10**z would raise here
        narrow, broad = fr_band(mat, table.wi, table.wo), fr_band(wide, table.wi, table.wo)
        np.testing.assert_allclose(broad.sd, 1e3 * narrow.sd, rtol=1e-6)
        _, plain = plot_slices(table, mat, bands=False)
        _, shaded = plot_slices(table, wide)
    for a, b in zip(plain, shaded, strict=True):
        assert a.get_ylim() == b.get_ylim()


def _stated(table, se_fraction: float):
    """The table with stated standard errors ``se_fraction x fr`` (se_R, se_G, se_B)."""
    import dataclasses

    extra = dict(table.extra)
    for c, name in enumerate(("se_R", "se_G", "se_B")):
        extra[name] = se_fraction * table.rgb[:, c]
    return dataclasses.replace(table, extra=extra)


def test_a_fit_far_outside_its_stated_noise_gets_a_note_not_a_band(fitted) -> None:
    """Stated errors of 0.01 % where the noise is 2 %: chi2_red ~ 1e5, the scaled band would
    describe the misfit; the plot says so instead. Stated 2 %: chi2_red ~ 3, the band."""
    from matplotlib.collections import PolyCollection

    from gonio.report.bands import CHI2_RED_MAX, plotted_band
    from gonio.report.plots import plot_slices

    _, table = fitted
    for se, drawn in ((1e-4, False), (0.02, True)):
        t = _stated(table, se)
        mat = fit(t, "abc", "m2", "hybrid", seed=1).material
        chi2 = mat.provenance["uncertainty"]["chi2_red"]
        assert (chi2 <= CHI2_RED_MAX) == drawn, chi2
        band = plotted_band(mat, t.wi[:5], t.wo[:5])
        assert isinstance(band, tuple) == drawn and isinstance(band, str) != drawn
        _, axes = plot_slices(t, mat)
        fills = [c for c in axes[0].collections if isinstance(c, PolyCollection)]
        assert bool(fills) == drawn
        labels = axes[0].get_legend_handles_labels()[1]
        assert any("no band: \u03c7\u00b2red" in lb for lb in labels) != drawn


def test_a_colour_table_fit_says_why_it_has_no_band() -> None:
    """A colour-table record (Eq. CT.5) keeps each cell's se, not the cells' covariance: the
    legend says so instead of drawing nothing silently; an analytic fit without a record
    (uncertainty=False) stays silent."""
    from gonio.fit.color_table import fit_color_table
    from gonio.report.bands import plotted_band
    from gonio.report.plots import plot_slices

    table = sample_material(load_material("nbrdf:pearl-paint"), noise=0.02, seed=2)
    mat = fit_color_table(table, "ggx_table2", seed=1).material
    note = plotted_band(mat, table.wi[:5], table.wo[:5])
    assert isinstance(note, str) and note.startswith("no band: colour table")
    _, axes = plot_slices(table, mat)
    assert any("no band: colour table" in lb for lb in axes[0].get_legend_handles_labels()[1])
    bare = fit(table, "abc", "m2", "hybrid", seed=1, uncertainty=False).material
    assert plotted_band(bare, table.wi[:5], table.wo[:5]) is None
