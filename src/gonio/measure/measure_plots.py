"""Diagnostic plots of ``gonio measure --plot``: measured curves and the pixels used per photo.

Split from :mod:`gonio.measure.extract` (which re-exports :func:`write_plots` and
:func:`plot_files`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .images import read_image

if TYPE_CHECKING:
    from .extract import CaptureResult, MeasureResult
    from .rig_types import Capture, Rig

__all__ = ["plot_files", "write_plots"]


def write_plots(result: MeasureResult, out_dir: str | Path) -> list[Path]:
    """Measured G-channel curves per capture and an overlay of the pixels used per photo.

    ``curves_theta_l_<t>.png``: fr_G against theta_r, signed once per capture as ``gonio plot``
    signs it (:func:`gonio.directions.capture_theta_r`; the "measured" curves of the paper's
    Figs. 6 and 10) with theta_i on a second panel; ``pixels_capture_<n>.png``: the
    photograph (G channel, scaled) with the sample pixels used in blue, the white pixels in
    green and clipped pixels in red. ``<n>`` is the capture's number in messages (1-based, the
    rig file's order). Written atomically; returns the paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_write
    from ..directions import CAPTURE_THETA_R_LABEL, capture_theta_r

    out = Path(out_dir)
    if not out.is_dir():
        out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for res in result.captures:
        t = res.table
        cap = res.capture
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
        ok = t.mask
        theta_r = capture_theta_r(t.wi, t.wo)  # signed once per capture, as in gonio plot
        panels = ((axes[0], theta_r, CAPTURE_THETA_R_LABEL), (axes[1], t.theta_i, "θi (deg)"))
        for ax, x, name in panels:
            ax.plot(x[ok], t.rgb[ok, 1], ".", ms=3, color="tab:green", label="valid")
            if (~ok).any():
                ax.plot(x[~ok], t.rgb[~ok, 1], "x", ms=3, color="0.5", label="invalid")
            ax.set_xlabel(name)
            ax.set_ylabel("fr G (1/sr)")
            ax.set_yscale("log" if (t.rgb[ok, 1] > 0).all() and ok.any() else "linear")
            ax.grid(alpha=0.3)
        axes[0].set_title(f"measured, theta_L = {cap.theta_l_deg:g} deg, phi_L = {cap.phi_l_deg:g}")
        axes[1].legend()
        p = _curves_name(out, cap)
        _save(fig, p, atomic_write)
        paths.append(p)
        paths.append(_overlay(res, out, plt, atomic_write))
    return paths


def plot_files(rig: Rig, out_dir: str | Path) -> list[Path]:
    """The files :func:`write_plots` writes for ``rig`` into ``out_dir``."""
    out = Path(out_dir)
    return [f(out, c) for c in rig.captures for f in (_curves_name, _pixels_name)]


def _curves_name(out: Path, cap: Capture) -> Path:
    return out / f"curves_capture_{cap.index + 1}_theta_l_{cap.theta_l_deg:g}.png"


def _pixels_name(out: Path, cap: Capture) -> Path:
    return out / f"pixels_capture_{cap.index + 1}.png"


def _save(fig: Any, path: Path, atomic_write: Any) -> None:
    import matplotlib.pyplot as plt

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)


def _overlay(res: CaptureResult, out: Path, plt: Any, atomic_write: Any) -> Path:
    img = read_image(res.capture.sample).data[..., 1].astype(np.float32)
    step = max(1, math.ceil(max(img.shape) / 1200))
    top = float(np.percentile(img, 99.5)) or 1.0
    grey = np.clip(img / top, 0, 1)
    rgb = np.repeat(grey[..., None], 3, axis=2) * 0.7
    h = img.shape[0]
    used = np.zeros((h, img.shape[1], 3), dtype=bool)
    cols_keep = np.zeros(img.shape[1], bool)
    cols_keep[res.table.extra["column"].astype(int)] = True
    strips = (
        (res.sample_rows, res.sample_mask, res.sample_clip, 2),
        (res.white_rows, res.white_mask, res.white_clip, 1),
    )
    for rows, mask, clip, chan in strips:
        used[rows[0] : rows[1], :, chan] |= mask & cols_keep[None, :]
        used[rows[0] : rows[1], :, 0] |= clip
    for c in range(3):
        rgb[..., c] = np.where(used[..., c], 0.35 + 0.65 * rgb[..., c], rgb[..., c])
    fig, ax = plt.subplots(figsize=(8, 8 * h / img.shape[1]), constrained_layout=True)
    ax.imshow(rgb[::step, ::step], interpolation="nearest")
    ax.set_title(f"{res.capture.sample.name}: sample (blue), white (green), clipped (red)")
    ax.set_axis_off()
    p = _pixels_name(out, res.capture)
    _save(fig, p, atomic_write)
    return p
