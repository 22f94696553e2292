"""Test helpers shared across the suite (importable as ``gonio_testing``)."""

from __future__ import annotations

import numpy as np

from gonio.models import Model


def random_upper_dirs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform directions on the upper hemisphere, shape (n, 3)."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


def random_params(model: Model, rng: np.random.Generator) -> np.ndarray:
    """A flat parameter vector drawn uniformly in the search space of the default bounds."""
    lo, hi = model.default_bounds()
    log = model.log_mask()
    u = rng.random(lo.size)
    llo = np.log10(np.where(log, lo, 1.0))
    lhi = np.log10(np.where(log, hi, 1.0))
    return np.where(log, 10 ** (llo + u * (lhi - llo)), lo + u * (hi - lo))


def drjit_relative_errors(model: Model, params: dict, seed: int, n: int = 20_000) -> np.ndarray:
    """``|fr_drjit - fr_numpy| / fr_numpy`` of ``model`` at ``params`` on ``n`` random pairs
    of upper directions (float32-representable, so both paths see the same inputs)."""
    from drjit.llvm import Float

    from gonio.backend import drjit_ops
    from gonio.models import Geometry

    d = np.random.default_rng(seed).normal(size=(2, n, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.05
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d = d.astype(np.float32).astype(np.float64)
    ops = drjit_ops()
    g = Geometry.from_components(
        ops, [Float(d[0][:, k]) for k in range(3)], [Float(d[1][:, k]) for k in range(3)]
    )
    ref = model.evaluate(d[0], d[1], params)
    fast = np.stack([np.asarray(c) for c in model.fr(ops, g, params)], axis=-1)
    return np.abs(fast - ref) / np.maximum(ref, 1e-12)
