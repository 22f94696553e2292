"""Figures: captures, slice plots (Figs. 6, 8, 10), Err bars (Fig. 12), convergence, files."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.container import BarContainer

from gonio.errors import GonioError
from gonio.material import Material
from gonio.models import get_model
from gonio.report.plots import (
    captures,
    history_of,
    plot_convergence,
    plot_parameters,
    plot_relative_errors,
    plot_slices,
    save_figure,
)
from gonio.samples import SampleTable, in_plane_sweeps

PNG = b"\x89PNG\r\n\x1a\n"


def test_cylinder_captures_in_paper_order(cylinder_table: SampleTable) -> None:
    caps = captures(cylinder_table)
    assert [c.label for c in caps] == ["θL = 0°", "θL = −20°", "θL = −30°", "θL = −40°"]
    assert [c.x for c in caps] == ["theta_i", "theta_r", "theta_r", "theta_r"]
    rows = np.concatenate([c.rows for c in caps])
    assert sorted(rows.tolist()) == list(range(len(cylinder_table)))  # every row, once
    for c in caps:
        assert np.all(np.diff(c.values) >= 0)
    np.testing.assert_array_equal(caps[0].values, cylinder_table.theta_i[caps[0].rows])


@pytest.mark.parametrize("theta_l", [-20.0, -30.0, -40.0])
def test_signed_theta_r_puts_the_mirror_peak_at_theta_i(
    cylinder_table: SampleTable, bmp: Material, theta_l: float
) -> None:
    # Geometry alone: camera on the cylinder's axis of view, lamp at theta_L from it, so the
    # mirror normal bisects them and the peak sits at theta_r = theta_i = |theta_L| / 2.
    cap = next(
        c for c in captures(cylinder_table) if c.label == f"θL = {theta_l:g}°".replace("-", "−")
    )
    g = bmp.evaluate(cylinder_table.wi[cap.rows], cylinder_table.wo[cap.rows])[:, 1]
    peak = cap.values[int(np.argmax(g))]
    assert abs(peak - abs(theta_l) / 2) < 2.0
    # monotonic along the cylinder: neighbouring x values are close (no fold back)
    assert np.max(np.diff(cap.values)) < 5.0
    assert np.ptp(cap.values) > 90.0


def test_goniometer_sweeps_and_retro_column(bmp: Material) -> None:
    wi, wo, tl, flag = in_plane_sweeps((0.0, 20.0, 40.0), step=2.0)
    table = SampleTable.from_vectors(
        wi, wo, bmp.evaluate(wi, wo), theta_l=tl, extra={"retro": flag}
    )
    caps = captures(table)
    # a sweep's theta_l is its incidence: named θi, not the lamp's θL
    assert [c.label for c in caps] == ["θi = 0°", "θi = 20°", "θi = 40°", "retro (θr = −θi)"]
    for c in caps[:3]:
        assert c.x == "theta_r"
        np.testing.assert_allclose(c.values, table.theta_r[c.rows], atol=1e-9)
    assert caps[3].x == "theta_i"
    np.testing.assert_allclose(table.theta_r[caps[3].rows], -table.theta_i[caps[3].rows], atol=1e-6)


def test_sweeps_without_theta_l_and_panel_cap(bmp: Material) -> None:
    ti = np.repeat([10.0, 30.0, 50.0, 70.0], 50)
    tr = np.tile(np.linspace(-80, 80, 50), 4)
    table = SampleTable.from_in_plane(ti, tr, np.ones((ti.size, 3)))
    assert [c.label for c in captures(table)] == ["θi = 10°", "θi = 30°", "θi = 50°", "θi = 70°"]
    assert [c.label for c in captures(table, max_panels=2)] == ["θi = 10°", "θi = 70°"]
    scattered = SampleTable.from_in_plane(
        np.linspace(1, 80, 40), np.linspace(-70, 70, 40), np.ones((40, 3))
    )
    (cap,) = captures(scattered)
    assert cap.label == "all samples" and not cap.curve


def test_invalid_rows_are_not_plotted(cylinder_table: SampleTable) -> None:
    valid = np.ones(len(cylinder_table), bool)
    valid[::3] = False
    t = cylinder_table.select(np.arange(len(cylinder_table)))
    t.valid = valid
    rows = np.concatenate([c.rows for c in captures(t)])
    assert set(rows.tolist()) == set(np.flatnonzero(valid).tolist())
    t.valid = np.zeros(len(t), bool)
    with pytest.raises(GonioError, match="no valid samples"):
        captures(t)


def test_slices_one_panel_per_capture_with_measured_and_fitted(
    cylinder_table: SampleTable, bmp: Material
) -> None:
    fig, axes = plot_slices(cylinder_table, bmp)
    assert len(axes) == 4 and len(fig.axes) == 4
    caps = captures(cylinder_table)
    for ax, cap in zip(axes, caps, strict=True):
        (line,) = ax.get_lines()
        (points,) = [c for c in ax.collections if isinstance(c, PathCollection)]
        np.testing.assert_allclose(line.get_xdata(), cap.values)  # a cylinder: at the rows
        # the fitted line is the model at the table's own directions (G channel)
        expected = get_model("abc").evaluate(
            cylinder_table.wi[cap.rows], cylinder_table.wo[cap.rows], bmp.params
        )[:, 1]
        np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-12)
        np.testing.assert_allclose(points.get_offsets()[:, 1], cylinder_table.rgb[cap.rows, 1])
    assert axes[0].get_xlabel() == "θi (deg)"
    assert axes[1].get_xlabel() == "θr (deg)\n+ away from the lamp"


def test_slices_labels_and_legend_do_not_overlap(cylinder_table: SampleTable, bmp) -> None:
    """The walk-through's figure: the long θr label ran into its neighbour and the legend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    long = "abc-m2-ga G: no band: chi2red 3e+04 > 10"  # a legend as wide as the walk-through's
    fig, axes = plot_slices(cylinder_table, bmp, labels=[long])
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # constrained layout places everything on the first draw
    renderer = canvas.get_renderer()
    boxes = [ax.xaxis.label.get_window_extent(renderer) for ax in axes]
    boxes += [leg.get_window_extent(renderer) for leg in fig.legends]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), (a, b)


def test_slices_all_channels_fr_cos_log_and_two_fits(
    cylinder_table: SampleTable, bmp: Material
) -> None:
    other = Material(bmp.model, {**bmp.params, "B": 30.0}, name="other")
    _, axes = plot_slices(
        cylinder_table, [bmp, other], channels="all", quantity="fr_cos", yscale="log"
    )
    cap = captures(cylinder_table)[2]
    ax = axes[2]
    assert len(ax.get_lines()) == 6 and ax.get_yscale() == "log"  # 3 channels x 2 fits
    red_measured = ax.collections[0].get_offsets()[:, 1]
    cos_i = cylinder_table.wi[cap.rows, 2]
    np.testing.assert_allclose(red_measured, cylinder_table.rgb[cap.rows, 0] * cos_i)
    assert "cos" in ax.get_ylabel()


def test_slices_bad_options(cylinder_table: SampleTable, bmp: Material) -> None:
    for kwargs, msg in (
        ({"channels": "X"}, "unknown channel"),
        ({"quantity": "beta"}, "unknown quantity"),
        ({"yscale": "symlog"}, "y scale"),
        ({"labels": ["a", "b"]}, "labels"),
        ({"max_panels": 0}, "max_panels"),
    ):
        with pytest.raises(GonioError, match=msg):
            plot_slices(cylinder_table, bmp, **kwargs)


def test_relative_error_bars_fig12() -> None:
    rows = [
        {"sample": s, "subset": sub, "metric": m, "Err": 0.01 * (i + 1)}
        for i, (s, sub, m) in enumerate(
            (s, sub, m)
            for s in ("gold", "blue-green")
            for sub in ("GCMS", "θL = all", "θL = 0°")
            for m in ("M1", "M2")
        )
    ]
    _, axes = plot_relative_errors(rows[:-1])  # blue-green lacks one M2 bar
    assert [ax.get_title() for ax in axes] == ["gold", "blue-green"]
    heights = [
        [round(p.get_height(), 12) for b in ax.containers if isinstance(b, BarContainer) for p in b]
        for ax in axes
    ]
    assert sorted(heights[0]) == pytest.approx([0.01 * k for k in range(1, 7)])
    assert len(heights[1]) == 5
    assert [t.get_text() for t in axes[0].get_xticklabels()] == ["GCMS", "θL = all", "θL = 0°"]
    with pytest.raises(GonioError, match="distinct hues"):
        plot_relative_errors(rows + rows[:1])
    with pytest.raises(GonioError, match="numeric"):
        plot_relative_errors([{"sample": "a", "Err": "high"}])


def test_convergence_from_history_and_material(bmp: Material) -> None:
    hist = {"best": [4.0, 2.0, 1.0, 0.5], "mean": [8.0, 5.0, 3.0, 1.0], "nfev": [10, 20, 30, 40]}
    _, ax = plot_convergence(hist)
    best, mean = ax.get_lines()
    np.testing.assert_allclose(best.get_ydata(), hist["best"])
    np.testing.assert_allclose(mean.get_ydata(), hist["mean"])
    assert ax.get_yscale() == "log"
    fitted = Material(bmp.model, bmp.params, provenance={"history": hist})
    assert history_of(fitted) == {"best": hist["best"], "mean": hist["mean"]}
    assert history_of(bmp) is None
    assert history_of({"best": []}) is None
    with pytest.raises(GonioError, match="history"):
        plot_convergence(bmp)
    _, ax = plot_convergence({"best": [1.0, 0.0]})
    assert ax.get_yscale() == "linear"  # a zero cost cannot go on a log axis


def test_parameter_table(bmp: Material) -> None:
    _, ax = plot_parameters(bmp)
    texts = {cell.get_text().get_text() for cell in ax.tables[0].get_celld().values()}
    assert {"kd", "A", "B", "C", "eta"} <= texts
    assert "0.4951, 0.46984, 1.0979" in texts


def test_save_figure_png_svg_deterministic(tmp_path, cylinder_table: SampleTable, bmp) -> None:
    fig, _ = plot_slices(cylinder_table, bmp)
    paths = save_figure(fig, tmp_path / "slices.png")
    assert [p.name for p in paths] == ["slices.png", "slices.svg"]
    png = paths[0].read_bytes()
    assert png.startswith(PNG) and len(png) > 10_000
    root = ET.fromstring(paths[1].read_bytes())
    assert root.tag.endswith("svg")
    first = paths[1].read_bytes()
    again, _ = plot_slices(cylinder_table, bmp)  # same inputs -> the same bytes
    save_figure(again, tmp_path / "slices")
    assert paths[1].read_bytes() == first and paths[0].read_bytes() == png
    with pytest.raises(GonioError, match="format"):
        save_figure(fig, tmp_path / "x", formats=("gif",))
    with pytest.raises(GonioError, match="does not exist"):
        save_figure(fig, tmp_path / "missing" / "x")


def test_dense_captures_thin_the_points_not_the_line(cylinder_table: SampleTable, bmp) -> None:
    _, axes = plot_slices(cylinder_table, bmp, max_points=50)
    cap = captures(cylinder_table)[1]
    (line,) = axes[1].get_lines()
    points = axes[1].collections[0].get_offsets()
    assert line.get_xdata().size == cap.rows.size
    assert 25 <= len(points) <= 50
    np.testing.assert_allclose(points[:, 0], cap.values[:: int(np.ceil(cap.rows.size / 50))])
