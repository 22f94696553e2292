"""Pixel-footprint correction of measured samples (Eq. FP.1, docs/equations.md).

``gonio measure`` reports each image column as one sample: the mean over the strip's rows of
the pixel values, at the mean of the pixels' directions. A pixel integrates its own area, and
the rows of a column see slightly different out-of-plane directions (the lamp and camera are
1 m away, the strip is ~24 mm tall: wi_y and wo_y vary by about +-0.7 deg). Averaging a
peaked BRDF over those directions gives less than its value at the mean direction:

    mean_rows f = f(w_bar) + 1/2 f_yy var(y) + O(y^4)              (rows)
    mean_px   f = f(x_c)  + 1/24 f_xx (1 px)^2 + O(px^4)           (pixel width, box filter)

so a sample under a highlight is biased low by about ``1/2 f'' sigma^2`` (on a noise-free
render of MERL red-plastic's ABC fit more than 0.05 % in B at theta_h < 4 deg, and within 1e-4
of Eq. FP.1: ``tests/fit/test_footprint.py``). It is coherent over the
highlight, so a fit of 1700 samples moves A and eta along their ridge by more than their
standard errors.

Eq. FP.1, the model's own footprint average of sample ``k``:

    fbar_k = 1/2 [f(w_i^+, w_o^+) + f(w_i^-, w_o^-)]                              (two-point rule)
             + (fbar_{k-1} - 2 fbar_k + fbar_{k+1}) / 24                  (neighbour columns)

with ``w^+-`` the mean directions moved out of plane by +-1 standard deviation of the rows'
``wi_y``, ``wo_y`` (stored by ``gonio measure`` as ``footprint_i``, ``footprint_o``; the two
move together: both fall with the row height). The two-point rule is exact for a quadratic in
the row offset; the second difference uses the neighbouring columns of the same capture.

:func:`footprint_bias` gives ``fbar - f`` for a fitted material; the fitter subtracts it from
the data and polishes again (one step: the bias is second order in the parameter error).
Floor 3 (fit): takes a table and a material.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from ..material import Material
from ..samples import SampleTable
from .hybrid import polish
from .problem import FitProblem

__all__ = [
    "FOOTPRINT_COLUMNS",
    "correct_table",
    "footprint_bias",
    "footprint_step",
    "footprint_wanted",
    "has_footprint",
]

Array = NDArray[np.float64]
FOOTPRINT_COLUMNS = ("footprint_i", "footprint_o")


def has_footprint(table: SampleTable) -> bool:
    """Whether ``table`` carries the row footprint of ``gonio measure``."""
    return all(k in table.extra for k in FOOTPRINT_COLUMNS)


def tilted(w: Array, dy: Array) -> Array:
    """Unit vectors ``w`` with their out-of-plane (``y``) component moved by ``dy``, the
    in-plane direction kept: ``(cos e' u, sin e')`` with ``sin e' = w_y + dy``."""
    h = np.hypot(w[:, 0], w[:, 2])
    y = np.clip(w[:, 1] + dy, -1.0, 1.0)
    c = np.sqrt(1.0 - y * y) / np.maximum(h, 1e-300)
    return np.stack([w[:, 0] * c, y, w[:, 2] * c], axis=1)


def _neighbours(table: SampleTable) -> tuple[Array, Array, Array]:
    """Indices of each sample's left and right neighbour columns in the same capture and a
    mask of the samples that have both (else no pixel-width term)."""
    n = len(table)
    col = np.asarray(table.extra.get("column", np.full(n, -10)), dtype=np.int64)
    cap = np.asarray(table.extra.get("capture", np.zeros(n)), dtype=np.int64)
    key = cap * (1 << 32) + col
    order = np.argsort(key, kind="stable")
    sk = key[order]

    def find(k: Array) -> Array:
        pos = np.clip(np.searchsorted(sk, k), 0, n - 1)
        return np.where(sk[pos] == k, order[pos], -1)

    left, right = find(key - 1), find(key + 1)
    ok = (left >= 0) & (right >= 0) & (col >= 0)
    return np.where(ok, left, 0), np.where(ok, right, 0), ok


def footprint_bias(material: Any, table: SampleTable) -> Array:
    """``fbar_k - f_k`` ``(N, 3)`` of ``material`` on ``table``'s samples (Eq. FP.1)."""
    wi, wo = table.wi, table.wo
    si = np.asarray(table.extra["footprint_i"], dtype=np.float64)
    so = np.asarray(table.extra["footprint_o"], dtype=np.float64)
    f0 = np.asarray(material.evaluate(wi, wo), dtype=np.float64)
    fp = np.asarray(material.evaluate(tilted(wi, si), tilted(wo, so)), dtype=np.float64)
    fm = np.asarray(material.evaluate(tilted(wi, -si), tilted(wo, -so)), dtype=np.float64)
    rows = 0.5 * (fp + fm)
    left, right, ok = _neighbours(table)
    cols = np.where(ok[:, None], (rows[left] - 2.0 * rows + rows[right]) / 24.0, 0.0)
    return rows + cols - f0


def correct_table(table: SampleTable, bias: Array) -> SampleTable:
    """``table`` with ``bias`` taken off its values (kept >= 0), so that the model's point
    value is compared with what the pixels would have averaged to at the mean direction."""
    rgb = np.maximum(table.rgb - bias, 0.0)
    meta = {**table.meta, "footprint_corrected": True}
    return replace(table, rgb=rgb, meta=meta)


def footprint_wanted(footprint: bool | None, table: SampleTable, opt: str) -> bool:
    """Whether the fit takes the footprint step: by default the hybrids on a table that has
    the footprint columns; asked for on a table without them: :class:`GonioError`."""
    if footprint is None:
        return opt in ("hybrid", "hybrid-nm") and has_footprint(table)
    if footprint and not has_footprint(table):
        raise GonioError(
            "footprint correction asked for, but the table has no footprint columns "
            f"({', '.join(FOOTPRINT_COLUMNS)}); only tables written by gonio measure have them"
        )
    return bool(footprint)


def footprint_step(
    problem: FitProblem, table: SampleTable, x: np.ndarray, opt: str
) -> tuple[FitProblem, np.ndarray, dict[str, Any]]:
    """Eq. FP.1: take the fitted model's footprint bias off the data, polish again."""
    model = problem.model
    bias = footprint_bias(Material.from_vector(model, x, channels=table.channels), table)
    fixed = FitProblem(
        correct_table(table, bias),
        model,
        problem.metric,
        bounds=problem.bounds,
        theta_l=problem.subset,
        engine="auto" if problem.engine.startswith("drjit") else "numpy",
    )
    method = "nelder-mead" if opt == "hybrid-nm" else "lm"
    pol = polish(fixed, fixed.bounds.to_unit(x), method)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(bias) / np.maximum(np.abs(table.rgb), 1e-300)
    record = {
        "corrected": True,
        "polish": method,
        "median_rel_bias": float(np.median(rel)),
        "max_rel_bias": float(np.max(rel)),
    }
    return fixed, fixed.bounds.from_unit(pol["u"]), record
