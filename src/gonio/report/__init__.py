"""Figures and reports: the paper's plots (matplotlib) and an offline HTML report.

* :mod:`gonio.report.plots` -- ``plot_slices`` (Figs. 6, 8, 10), ``plot_relative_errors``
  (Fig. 12), ``plot_convergence``, ``plot_parameters``, ``save_figure`` (PNG, SVG).
* :mod:`gonio.report.capture_groups` -- ``captures``: which rows of a table form one plotted curve.
* :mod:`gonio.report.html` -- ``write_report(fits, table, out_dir)`` -> ``out_dir/index.html``.
"""

from .capture_groups import captures
from .html import FitEntry, RenderOptions, ReportImage, as_entries, write_report
from .plots import (
    history_of,
    plot_convergence,
    plot_parameters,
    plot_relative_errors,
    plot_slices,
    save_figure,
)

__all__ = [
    "FitEntry",
    "RenderOptions",
    "ReportImage",
    "as_entries",
    "captures",
    "history_of",
    "plot_convergence",
    "plot_parameters",
    "plot_relative_errors",
    "plot_slices",
    "save_figure",
    "write_report",
]
