"""ASTM E308 tristimulus weights for spectra on a uniform whole-nanometre grid (Eq. SP.2).

An instrument reports CIE XYZ by ASTM E308: ``X = sum_j W_x(lambda_j) beta(lambda_j)`` over the
measured wavelengths. At 10 and 20 nm steps (and any other whole step but 1 and 5 nm) the
weights are ASTM E2022's: each 1 nm product ``E(lambda) x(lambda)`` of illuminant and
colour-matching function is shared among the neighbouring measured wavelengths by the Lagrange
interpolation of the spectrum between them (cubic inside, quadratic at the ends), so a spectrum
smooth between its samples is integrated as if it were known at every nanometre. At 1 and 5 nm
steps E308 sums the products at the measured wavelengths directly. Where the data stop short of
E308's 360-780 nm, the weights of the missing wavelengths are added to the first and last ones
(E308 7.3.2: the end values are held). The weights are for bandpass-corrected data, as
instruments export them.

The rectangle rule on the data's wavelengths (Eq. SP.1, ``W = E x`` there, no ends held) is the
fallback for the grids E308 does not weight (a step or wavelengths off the whole nanometre,
fewer than 4 wavelengths); it samples a line illuminant (FL11 at 435 and 545 nm) at the lines'
feet, and gonio warns about that (:func:`gonio.sources.spectral_rgb.channel_weights`).

colour-science computes the E2022 weights (``tristimulus_weighting_factors_ASTME2022``,
``adjust_tristimulus_weighting_factors_ASTME308``); gonio gives them the illuminant at 1 nm
interpolated linearly from its table and the curves on the same range.
``tests/sources/test_spectral_e308.py`` checks them against the published E308-90 Tables 5.19
(D65, 10 deg) and 5.1 (A, 2 deg) at 10 nm, against the 1 nm sum of analytic spectra
(independent of colour-science's weights) and against colour's ``sd_to_XYZ(method="ASTM
E308")``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .spectral_csv import Array

__all__ = ["DIRECT_STEPS", "MIN_WAVELENGTHS", "e308_step", "e308_weights"]

MIN_WAVELENGTHS = 4  #: E2022's cubic Lagrange weights need this many measured wavelengths
DIRECT_STEPS = (1, 5)  #: steps E308 sums directly; every other step: E2022's weights


def e308_step(wl: Array) -> int | None:
    """The grid step (whole nm) when ``wl`` is uniform on whole nanometres with at least
    :data:`MIN_WAVELENGTHS` points, else ``None`` (the rectangle rule applies)."""
    wl = np.asarray(wl, dtype=np.float64)
    if wl.size < MIN_WAVELENGTHS or np.any(np.abs(wl - np.round(wl)) > 1e-6):
        return None
    step = np.diff(np.round(wl))
    if step[0] < 1 or np.any(step != step[0]):
        return None
    return int(step[0])


def e308_weights(
    wl: Array,
    curves: Callable[[Array], Array],
    illuminant: Callable[[Array], Array],
    coverage: tuple[float, float],
) -> tuple[Array, str] | None:
    """Eq. SP.2: ASTM E308's weights ``(L, 3)`` of the data wavelengths ``wl`` (nm) and how
    they were made, or ``None`` when :func:`e308_step` refuses the grid.

    ``curves(nm) -> (n, 3)`` (an observer's CMFs or a camera's sensitivities) and
    ``illuminant(nm) -> (n,)`` at whole nanometres; ``coverage``: the range (nm) both are
    defined on. 1 and 5 nm steps: E308's direct sum of the products at the grid's
    wavelengths; any other step (E308 tabulates 10 and 20 nm): E2022's weights on the data's
    grid extended over ``coverage``. Either way the weights beyond the data are folded into
    the first and last wavelengths (E308 7.3.2, the end values held). Un-normalised: the
    caller scales them.
    """
    import colour
    from colour.colorimetry import (
        adjust_tristimulus_weighting_factors_ASTME308,
        tristimulus_weighting_factors_ASTME2022,
    )

    step = e308_step(wl)
    if step is None:
        return None
    first, last = round(float(wl[0])), round(float(wl[-1]))
    lo = first - step * math.floor((first - coverage[0]) / step + 1e-9)
    hi = last + step * math.floor((coverage[1] - last) / step + 1e-9)
    if step in DIRECT_STEPS:
        grid = np.arange(lo, hi + step / 2, step, dtype=np.float64)
        w = curves(grid) * illuminant(grid)[:, None]
        return _fold_ends(w, grid, first, last), f"ASTM E308 (direct sum at {step} nm)"
    nm = np.arange(lo, hi + 1, dtype=np.float64)
    observer = colour.MultiSpectralDistributions(curves(nm), nm)
    light = colour.SpectralDistribution(illuminant(nm), nm)
    shape = colour.SpectralShape(lo, hi, step)
    w = tristimulus_weighting_factors_ASTME2022(observer, light, shape, k=1)
    w = adjust_tristimulus_weighting_factors_ASTME308(
        w, shape, colour.SpectralShape(first, last, step)
    )
    w = np.asarray(w, dtype=np.float64).reshape(wl.size, 3)
    return w, f"ASTM E308 (E2022 weights at {step} nm)"


def _fold_ends(w: Array, grid: Array, first: float, last: float) -> Array:
    """The rows of ``w`` (on ``grid``) below ``first`` added to it, those above ``last`` to it."""
    inside = (grid >= first - 1e-9) & (grid <= last + 1e-9)
    out = w[inside].copy()
    out[0] += w[grid < first - 1e-9].sum(axis=0)
    out[-1] += w[grid > last + 1e-9].sum(axis=0)
    return out
