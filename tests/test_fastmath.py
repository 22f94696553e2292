"""Eqs. FM.1-FM.2 (gonio.fastmath) against float64 numpy, Dr.Jit's own functions and the fits
that gave their coefficients; and the Ops methods that route float32 lanes through them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gonio import fastmath
from gonio.backend import NUMPY, drjit_ops, has_llvm

needs_llvm = pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend not available")


def _log_fit() -> np.ndarray:
    """P(t) of Eq. FM.1 again: least squares in Chebyshev polynomials at Chebyshev points."""
    t = np.cos(np.linspace(0.0, np.pi, 4001)) / 3.0
    t = t[np.abs(t) > 1e-6]
    f = (np.log1p(t) - t + t * t / 2.0) / t**3
    c = np.polynomial.chebyshev.chebfit(3.0 * t, f, 7)
    return np.polynomial.chebyshev.cheb2poly(c) * 3.0 ** np.arange(8)


def _exp2_fit() -> np.ndarray:
    f = np.linspace(-0.5, 0.5, 20001)
    c = np.polynomial.chebyshev.chebfit(2.0 * f, 2.0**f, 6)
    return np.polynomial.chebyshev.cheb2poly(c) * 2.0 ** np.arange(7)


def test_coefficients_are_the_fits_they_claim() -> None:
    # P(t) divides log1p's remainder by t^3: near t = 0 the cancellation leaves the samples
    # a few ulps apart between machines (numpy's SIMD log1p per CPU), which moves the top
    # coefficients by up to 4e-9 relative (an AMD EPYC, numpy 2.3.5 and 2.4.6, against the
    # machine that wrote them); the accuracy that matters is the next test's, 2e-8 < 6e-8
    np.testing.assert_allclose(fastmath.LOG_COEFFICIENTS, _log_fit(), rtol=2e-8, atol=1e-12)
    np.testing.assert_allclose(fastmath.EXP2_COEFFICIENTS, _exp2_fit(), rtol=1e-9, atol=1e-12)


def test_approximation_errors_lie_below_float32_rounding() -> None:
    """In float64, the polynomials' own errors: 1.5e-8 and 6.2e-9 relative, < 2^-24."""
    t = np.linspace(-1.0 / 3.0, 1.0 / 3.0, 200_001)
    t = t[t != 0.0]
    p = np.polyval(np.asarray(fastmath.LOG_COEFFICIENTS)[::-1], t)
    ln = t - t * t / 2.0 + t**3 * p
    f = np.linspace(-0.5, 0.5, 200_001)
    e = np.polyval(np.asarray(fastmath.EXP2_COEFFICIENTS)[::-1], f)
    err_ln, err_exp2 = np.max(np.abs(ln / np.log1p(t) - 1.0)), np.max(np.abs(e / 2.0**f - 1.0))
    print(f"\nFM.1 {err_ln:.2g}, FM.2 {err_exp2:.2g} relative")  # docs/equations.md quotes them
    assert err_ln < 2e-8  # float32's half-ulp is 6e-8
    assert err_exp2 < 1e-8


def _arguments(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """ABC's ``1 + B (1 - n.h)`` over the default bounds (B up to 1e8) and ``y = -C``."""
    u = np.concatenate([10 ** rng.uniform(-9, 8, 2_000_000), rng.random(1_000_000)])
    u = u.astype(np.float32)
    y = -rng.uniform(0.01, 10.0, u.size).astype(np.float32)
    return u, y


@needs_llvm
def test_power_one_plus_is_as_close_to_float64_as_drjit_power() -> None:
    import drjit as dr
    from drjit.llvm import Float

    u, y = _arguments(np.random.default_rng(3))
    x64 = np.float32(1.0) + u  # the lanes' float32 1 + u, so only the power is compared
    ref = np.power(x64.astype(np.float64), y.astype(np.float64))
    fast = np.asarray(drjit_ops().power_one_plus(Float(u), Float(y)), dtype=np.float64)
    theirs = np.asarray(dr.power(Float(x64), Float(y)), dtype=np.float64)
    big = ref > 1e-30
    # float32 rounding of w = y log2 x is ~|w| 2^-24 relative in 2^w: scale it out
    scale = 1.0 + np.abs(y * np.log2(x64.astype(np.float64)))[big]
    err = np.abs(fast - ref)[big] / ref[big] / scale
    err_dr = np.abs(theirs - ref)[big] / ref[big] / scale
    print(f"\npower: max error {err.max():.3g}, Dr.Jit's {err_dr.max():.3g}")
    assert err.max() < 1.5 * err_dr.max() + 1e-8
    assert np.quantile(err, 0.999) < 1.5 * np.quantile(err_dr, 0.999) + 1e-9
    assert np.isfinite(fast).all() and (fast >= 0.0).all()
    assert (fast[ref >= 1e-37] > 0.0).all()  # no early flush to zero


@needs_llvm
def test_power_underflows_to_zero_and_handles_exponent_ends() -> None:
    import drjit as dr
    from drjit.llvm import Float

    ops = drjit_ops()
    out = np.asarray(ops.power_one_plus(Float([1e8, 1e8, 0.0, 1.0]), Float([-10.0, -4.0, -3, 0.5])))
    np.testing.assert_allclose(out, [0.0, (1 + 1e8) ** -4.0, 1.0, math.sqrt(2.0)], rtol=2e-6)
    w = np.array([-127.0, -126.4, -1.0, 0.0, 0.49, 0.51, 126.9], dtype=np.float32)
    got = np.asarray(fastmath.exp2_clamped(dr, Float(w)), dtype=np.float64)
    np.testing.assert_allclose(got[1:], 2.0 ** w[1:].astype(np.float64), rtol=3e-7)
    assert got[0] == 0.0


@needs_llvm
def test_log_one_plus_matches_float64_and_passes_inf_and_nan() -> None:
    import drjit as dr
    from drjit.llvm import Float

    rng = np.random.default_rng(4)
    u = np.concatenate([10 ** rng.uniform(-7, 30, 500_000), rng.random(500_000)]).astype(np.float32)
    x = np.float32(1.0) + u
    ref = np.log(x.astype(np.float64))
    fast = np.asarray(drjit_ops().log_one_plus(Float(u)), dtype=np.float64)
    theirs = np.asarray(dr.log(Float(x)), dtype=np.float64)
    pos = ref > 0
    err = np.abs(fast - ref)[pos] / ref[pos]
    err_dr = np.abs(theirs - ref)[pos] / ref[pos]
    print(f"\nln: max error {err.max():.3g}, Dr.Jit's {err_dr.max():.3g}")
    assert err.max() < 2.0 * err_dr.max() + 1e-8
    assert (fast[~pos] == 0.0).all()  # u rounds away: ln 1 = 0 exactly
    special = np.asarray(drjit_ops().log_one_plus(Float([math.inf, math.nan, 0.0])))
    assert special[0] == math.inf and math.isnan(special[1]) and special[2] == 0.0


@needs_llvm
def test_other_types_take_drjits_own_functions() -> None:
    """float64 lanes and Python floats (Mitsuba's scalar_rgb) are not float32 JIT arrays."""
    import drjit as dr
    from drjit.llvm import Float64

    ops = drjit_ops()
    u = Float64([0.0, 0.3, 5e7])
    np.testing.assert_array_equal(
        np.asarray(ops.power_one_plus(u, -2.5)), np.asarray(dr.power(1.0 + u, -2.5))
    )
    np.testing.assert_array_equal(np.asarray(ops.log_one_plus(u)), np.asarray(dr.log(1.0 + u)))
    assert ops.power_one_plus(3.0, 0.5) == pytest.approx(2.0, rel=1e-15)
    assert ops.log_one_plus(math.e - 1.0) == pytest.approx(1.0, rel=1e-15)
    assert not fastmath.applies(dr, 1.0) and not fastmath.applies(dr, u)


def test_numpy_reference_is_unchanged() -> None:
    """The numpy reference computes exactly what it did: ``log(1 + u)``, ``power(1 + u, y)``."""
    u = np.array([0.0, 1e-9, 0.5, 1e8])
    np.testing.assert_array_equal(NUMPY.log_one_plus(u), np.log(1.0 + u))
    np.testing.assert_array_equal(NUMPY.power_one_plus(u, -1.7), np.power(1.0 + u, -1.7))


@needs_llvm
def test_disabled_traces_drjits_own_functions() -> None:
    """Inside ``disabled()`` float32 lanes give exactly ``dr.power`` (the benchmark's baseline);
    outside, the bit-split route, which differs from it in the last bits somewhere."""
    import drjit as dr
    from drjit.llvm import Float

    u, y = _arguments(np.random.default_rng(5))
    u, y = Float(u[:100_000]), Float(y[:100_000])
    ops = drjit_ops()
    with fastmath.disabled():
        assert not fastmath.applies(dr, u)
        base = np.asarray(ops.power_one_plus(u, y))
    assert fastmath.applies(dr, u)
    np.testing.assert_array_equal(base, np.asarray(dr.power(1.0 + u, y)))
    fast = np.asarray(ops.power_one_plus(u, y))
    assert (fast != base).any()
    np.testing.assert_allclose(fast, base, rtol=1e-4, atol=1e-37)
