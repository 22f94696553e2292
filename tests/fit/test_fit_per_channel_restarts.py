"""Per-channel-lobe fits (Eq. PC.1): default restarts and the channel-by-channel composite."""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import PER_CHANNEL_ABC

from gonio.fit import fit
from gonio.fit.problem import FitProblem
from gonio.fit.search import channel_composite
from gonio.material import Material, sample_material
from gonio.models import get_model

TRUTH = PER_CHANNEL_ABC


@pytest.fixture(scope="module")
def table():
    truth = Material(get_model("abc_rgb"), TRUTH, channels="srgb_linear")
    return sample_material(truth, geometry="in-plane", step=2.0)


def test_composite_takes_each_channel_from_the_run_that_fits_it_best(table) -> None:
    """Run 0 misses the blue channel, run 1 the red one: the composite is the truth."""
    prob = FitProblem(table, "abc_rgb", "m2", engine="numpy")
    truth = prob.model.pack(TRUTH)
    names = list(prob.bounds.names)
    runs = []
    for ch in ("b", "r"):
        x = truth.copy()
        x[names.index(f"eta_{ch}")] = 100.0
        x[names.index(f"B_{ch}")] *= 3.0
        runs.append(prob.bounds.to_unit(x))
    f_best = min(prob.cost64(prob.bounds.from_unit(u)) for u in runs)
    out = channel_composite(prob, runs, "ga", f_best)
    assert out is not None
    u, info = out
    assert info["channels_from_run"] == [0, 0, 1]  # red from run 0, blue from run 1
    np.testing.assert_allclose(prob.bounds.from_unit(u), truth, rtol=1e-9)
    assert info["cost"] < 1e-9 * f_best
    # no composite for a shared-lobe model, or from a single run
    assert channel_composite(prob, runs[:1], "ga", f_best) is None


def test_default_restarts_reach_the_per_channel_truth(table) -> None:
    """Seed 2: one run puts blue's eta on its bound 100 (measured 2026-12-17); the default
    (two runs for per-channel lobes) reaches the truth's cost; seeded runs repeat bit for bit."""
    kw = dict(restarts=1, retry_at_bound=0, uncertainty=False)
    one = fit(table, "abc_rgb", "m2", "hybrid", seed=2, **kw)
    assert max(one.params["eta"]) == pytest.approx(100.0)
    # the retry at a bound alone (one run, then one more because eta ended on 100) also gets there
    retried = fit(table, "abc_rgb", "m2", "hybrid", seed=2, restarts=1, uncertainty=False)
    assert retried.extra["retried_at_bound"] == 1 and retried.fun < 1e-10
    default = fit(table, "abc_rgb", "m2", "hybrid", seed=2, uncertainty=False)
    assert len(default.extra["restarts"]) == 2
    assert default.fun < 1e-10
    np.testing.assert_allclose(default.params["eta"], TRUTH["eta"], rtol=1e-4)
    again = fit(table, "abc_rgb", "m2", "hybrid", seed=2, uncertainty=False)
    np.testing.assert_array_equal(again.x, default.x)
    shared = fit(table, "abc", "m2", "hybrid", seed=2, uncertainty=False)
    assert shared.extra.get("restarts") is None  # one run for a shared-lobe model
