"""Sweeps and captures as a new user reads them (issue 15): theta_l named for what it is (the
lamp's θL or a sweep's θi), one theta_r convention in every plot, the model drawn on a dense
grid for a sparse instrument file, legends off the data."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from gonio.directions import CAPTURE_THETA_R_LABEL, capture_theta_r, in_plane_vectors
from gonio.material import Material
from gonio.measure import measure_plots
from gonio.report.entries import FitEntry
from gonio.report.plots import DENSE_POINTS, captures, plot_slices
from gonio.samples import SampleTable, capture_geometry, in_plane_sweeps

ASPECULAR = np.array([-15.0, 15.0, 25.0, 45.0, 75.0, 110.0])  # a 6-angle instrument at 45°


def _sweeps(bmp: Material) -> SampleTable:
    wi, wo, tl, flag = in_plane_sweeps((0.0, 20.0, 40.0), step=5.0)
    return SampleTable.from_vectors(wi, wo, bmp.evaluate(wi, wo), theta_l=tl, extra={"retro": flag})


def _instrument(bmp: Material) -> SampleTable:
    theta_r = 45.0 - ASPECULAR
    wi, wo = in_plane_vectors(np.full(6, 45.0), theta_r)
    return SampleTable.from_vectors(wi, wo, bmp.evaluate(wi, wo), theta_l=45.0)


def test_theta_l_is_named_lamp_or_sweep(bmp, cylinder_table) -> None:
    sweeps = _sweeps(bmp)
    assert cylinder_table.theta_l_kind() == "lamp" and sweeps.theta_l_kind() == "sweep"
    no_key = SampleTable.from_in_plane([10.0], [5.0], [[1.0, 1.0, 1.0]])
    assert no_key.theta_l_kind() == "none"
    assert [c.label for c in captures(cylinder_table)][:2] == ["θL = 0°", "θL = −20°"]
    assert [c.label for c in captures(sweeps)][:3] == ["θi = 0°", "θi = 20°", "θi = 40°"]
    # the report's data-subset column says the same
    sub = sweeps.subset_theta_l([0, 40])
    assert FitEntry(bmp, sub).subset == "θi = {0°, 40°}"
    assert FitEntry(bmp, sweeps).subset == "θi = all"
    assert FitEntry(bmp, cylinder_table.subset_theta_l([0, -40])).subset == "θL = {0°, −40°}"


def test_capture_theta_r_on_a_sweep_is_the_tables_theta_r(bmp) -> None:
    sweeps = _sweeps(bmp)
    for cap in captures(sweeps)[:3]:
        got = capture_theta_r(sweeps.wi[cap.rows], sweeps.wo[cap.rows])
        np.testing.assert_allclose(got, sweeps.theta_r[cap.rows], atol=1e-9)


@pytest.mark.parametrize("theta_l", [-20.0, -40.0])
def test_capture_theta_r_on_the_cylinder_is_the_normal_angle(theta_l: float) -> None:
    # Closed form: camera on the axis, normal at angle nu; the light's mean side is -x for a
    # lamp at negative theta_L, so theta_r = -nu along the whole capture (one frame, no fold).
    wi, wo, _ = capture_geometry((theta_l,), points=200)
    nu = np.degrees(np.arctan2(-wo[:, 0], wo[:, 2]))  # wo_x = -sin(nu)
    np.testing.assert_allclose(capture_theta_r(wi, wo), -nu, atol=1e-9)
    per_row = SampleTable.from_vectors(wi, wo, np.ones((len(wi), 3))).theta_r
    assert np.any(np.abs(per_row + nu) > 1.0)  # the per-row sign does fold: the reason


def test_measure_plot_uses_the_same_theta_r(tmp_path: Path, cylinder_table, monkeypatch) -> None:
    t = cylinder_table.subset_theta_l([-40])
    figs = []
    monkeypatch.setattr(measure_plots, "_save", lambda fig, path, writer: figs.append(fig))
    monkeypatch.setattr(measure_plots, "_overlay", lambda res, out, plt, writer: out / "o.png")
    cap = SimpleNamespace(theta_l_deg=-40.0, phi_l_deg=0.0, index=0)
    result = SimpleNamespace(captures=[SimpleNamespace(table=t, capture=cap)])
    measure_plots.write_plots(result, tmp_path)
    ax = figs[0].axes[0]
    assert ax.get_xlabel() == CAPTURE_THETA_R_LABEL
    (panel,) = captures(t)
    np.testing.assert_allclose(np.sort(ax.get_lines()[0].get_xdata()), panel.values)
    _, axes = plot_slices(t, None)
    assert axes[0].get_xlabel() == CAPTURE_THETA_R_LABEL


@pytest.mark.parametrize("quantity", ["fr", "fr_cos"])
def test_sparse_sweep_draws_the_model_on_a_dense_grid(bmp, quantity) -> None:
    table = _instrument(bmp)
    _, (ax,) = plot_slices(table, bmp, quantity=quantity)
    (line,) = ax.get_lines()
    x, y = line.get_xdata(), line.get_ydata()
    assert x.size == DENSE_POINTS and x[0] == pytest.approx((45.0 - ASPECULAR).min())
    assert x[-1] == pytest.approx((45.0 - ASPECULAR).max())
    # independent evaluation at the same angles, the in-plane vectors built again here
    wi, wo = in_plane_vectors(np.full(x.size, 45.0), x)
    want = bmp.evaluate(wi, wo)[:, 1] * (np.cos(np.radians(45.0)) if quantity == "fr_cos" else 1)
    np.testing.assert_allclose(y, want, rtol=1e-12)
    # the curve passes through the model's value at each measured angle
    order = np.argsort(45.0 - ASPECULAR)
    measured_x = (45.0 - ASPECULAR)[order]
    at_data = np.interp(measured_x, x, y)
    model = table.rgb[order, 1] * (table.cos_i[order] if quantity == "fr_cos" else 1.0)
    np.testing.assert_allclose(at_data, model, rtol=0.02)


def test_sweeps_and_retro_dense_cylinder_at_its_rows(bmp, cylinder_table) -> None:
    _, axes = plot_slices(_sweeps(bmp), bmp)
    assert [ax.get_lines()[0].get_xdata().size for ax in axes] == [DENSE_POINTS] * 4
    retro = axes[3].get_lines()[0]
    wi, _ = in_plane_vectors(retro.get_xdata(), -retro.get_xdata())
    np.testing.assert_allclose(retro.get_ydata(), bmp.evaluate(wi, wi)[:, 1], rtol=1e-12)
    _, axes = plot_slices(cylinder_table, bmp)
    caps = captures(cylinder_table)
    assert [ax.get_lines()[0].get_xdata().size for ax in axes] == [c.rows.size for c in caps]


def test_legend_is_off_the_data(bmp, cylinder_table) -> None:
    for table in (_instrument(bmp), cylinder_table):
        fig, axes = plot_slices(table, [bmp, bmp], labels=["fit one", "fit two"])
        FigureCanvasAgg(fig).draw()
        (legend,) = fig.legends
        box = legend.get_window_extent()
        assert not any(ax.get_legend() for ax in axes)
        for ax in axes:
            panel = ax.get_window_extent()
            off = box.x0 >= panel.x1 or box.y0 >= panel.y1 or box.y1 <= panel.y0
            assert off, (box, panel)  # beside, above or below, not on
        assert box.x1 <= fig.bbox.x1 + 0.5
