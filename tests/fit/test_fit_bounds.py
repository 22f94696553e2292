"""Bounds: parsing, search-space maps, and the property that no fit ever leaves its bounds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gonio.errors import GonioError
from gonio.fit import make_bounds, parse_bounds_spec
from gonio.fit.ga import GAOptions, run_ga, stochastic_universal_sampling
from gonio.models import get_model

ABC = get_model("abc")


def test_defaults_and_overrides() -> None:
    b = make_bounds(ABC, {"B": (10, 1e6), "kd": (0.0, 0.2), "A_g": (1, 2)})
    lo, hi = ABC.default_bounds()
    i = b.names.index
    assert (b.lower[i("B")], b.upper[i("B")]) == (10, 1e6)
    assert all(b.upper[i(f"kd_{c}")] == 0.2 for c in "rgb")
    assert (b.lower[i("A_g")], b.upper[i("A_g")]) == (1, 2)
    assert b.lower[i("A_r")] == lo[i("A_r")] and b.upper[i("C")] == hi[i("C")]
    assert list(b.log_mask) == list(ABC.log_mask())


def test_inline_and_files(tmp_path) -> None:
    assert parse_bounds_spec("B=10:1e6, C=0.1:2") == {"B": (10.0, 1e6), "C": (0.1, 2.0)}
    (tmp_path / "b.json").write_text(json.dumps({"C": [0.2, 1.5]}))
    (tmp_path / "b.toml").write_text("eta = [1.2, 3.0]\n")
    assert parse_bounds_spec(tmp_path / "b.json") == {"C": (0.2, 1.5)}
    assert make_bounds(ABC, str(tmp_path / "b.toml")).upper[-1] == 3.0


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"B": (1e6, 10)}, "lower bound 1e\\+06 > upper bound 10"),
        ({"Q": (0, 1)}, "no parameter 'Q'"),
        ({"A": (0, 1)}, "log10 space"),
        ("B=10", "NAME=LO:HI"),
        ("B=a:b", "two numbers"),
        ("missing.json", "no such bounds file"),
    ],
)
def test_bad_bounds(spec, match: str) -> None:
    with pytest.raises(GonioError, match=match):
        make_bounds(ABC, spec)


def test_a_parameter_bounded_twice_is_refused(tmp_path) -> None:
    """``"B=10:1e6,B=20:30"`` took the last silently; so did a JSON file naming B twice, and
    a mapping bounding ``kd`` and its channel ``kd_r``."""
    with pytest.raises(GonioError, match="bounds: B is given twice in 'B=10:1e6,B=20:30'"):
        make_bounds(ABC, "B=10:1e6,B=20:30")
    with pytest.raises(GonioError, match="B is given twice"):
        make_bounds(ABC, "merl,B=10:1e6,B=20:30")
    (tmp_path / "b.json").write_text('{"B": [10, 1e6], "C": [0.1, 2], "B": [20, 30]}')
    with pytest.raises(GonioError, match=r"b\.json: bounds of B are given twice"):
        make_bounds(ABC, str(tmp_path / "b.json"))
    (tmp_path / "b.toml").write_text("B = [10, 1e6]\nB = [20, 30]\n")
    with pytest.raises(GonioError, match=r"b\.toml: cannot parse"):
        make_bounds(ABC, str(tmp_path / "b.toml"))
    with pytest.raises(GonioError, match="kd_r is bounded twice \\(by 'kd' and 'kd_r'\\)"):
        make_bounds(ABC, {"kd": (0, 0.5), "kd_r": (0, 0.2)})
    with pytest.raises(GonioError, match="kd_g is bounded twice"):
        make_bounds(ABC, "kd_g=0:0.2,kd=0:0.5")
    # a named set's ranges are defaults the overrides replace, not a repeat
    assert make_bounds(ABC, "merl,B=20:30").upper[ABC.flat_names().index("B")] == 30


def test_search_space_round_trip(rng: np.random.Generator) -> None:
    b = make_bounds(ABC)
    u = rng.random((50, b.n))
    np.testing.assert_allclose(b.to_unit(b.from_unit(u)), u, atol=1e-12)
    # log-scale entries are searched in log10: the centre is the geometric mean
    c = b.centre()
    k = b.names.index("B")
    assert c[k] == pytest.approx(np.sqrt(b.lower[k] * b.upper[k]), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=9, max_size=9))
def test_from_unit_never_leaves_the_bounds(values) -> None:
    b = make_bounds(ABC, {"B": (20.0, 3e5)})
    x = b.from_unit(np.array(values))
    assert b.contains(x)


@settings(max_examples=15, deadline=None)
@given(
    lo=st.lists(st.floats(0.01, 5.0), min_size=3, max_size=3),
    width=st.lists(st.floats(0.0, 10.0), min_size=3, max_size=3),
    seed=st.integers(0, 2**31),
)
def test_ga_never_leaves_the_bounds(lo, width, seed) -> None:
    """Whatever the bounds (log or linear, fixed or wide), every individual scored is inside."""
    from gonio.fit.bounds import Bounds

    lower = np.array(lo)
    b = Bounds(("a", "b", "c"), lower, lower + np.array(width), np.array([True, False, True]))
    outside = b.upper + 1.0  # the optimum lies outside the box: individuals press on the bounds
    seen = []

    def cost(U: np.ndarray) -> np.ndarray:
        assert U.min() >= 0.0 and U.max() <= 1.0
        x = b.from_unit(U)
        assert b.contains(x)
        seen.append(x)
        return ((x - outside) ** 2).sum(axis=1)

    out = run_ga(cost, 3, np.random.default_rng(seed), GAOptions(population=12, max_generations=25))
    assert b.contains(b.from_unit(out["u"]))
    assert len(seen) == out["nit"] + 1


def test_stochastic_universal_sampling_is_proportional(rng: np.random.Generator) -> None:
    e = np.array([4.0, 2.0, 1.0, 1.0, 0.0])
    for _ in range(20):
        idx = stochastic_universal_sampling(e, 16, rng)
        counts = np.bincount(idx, minlength=5)
        expected = e / e.sum() * 16
        assert np.all(np.abs(counts - expected) < 1.0 + 1e-9)  # SUS: within one of expectation
        assert counts[4] == 0


_TABLE = None


def _small_table():
    global _TABLE
    if _TABLE is None:
        from fitdata import known_table, published

        _TABLE = known_table("abc", published("abc", "red-plastic"), points=8)
    return _TABLE


@settings(max_examples=8, deadline=None)
@given(
    b_lo=st.floats(12.0, 1e4),
    b_span=st.floats(1.0, 1e3),
    c_lo=st.floats(0.03, 2.0),
    c_span=st.floats(0.0, 0.5),
    optimizer=st.sampled_from(["ga", "hybrid"]),
)
def test_fit_results_respect_the_bounds(b_lo, b_span, c_lo, c_span, optimizer) -> None:
    from gonio.fit import fit

    bounds = {"B": (b_lo, b_lo * b_span), "C": (c_lo, c_lo + c_span), "kd_g": (0.0, 0.01)}
    res = fit(
        _small_table(),
        "abc",
        "m2",
        optimizer,
        seed=1,
        bounds=bounds,
        population=10,
        max_generations=5,
    )
    b = make_bounds(ABC, bounds)
    assert b.contains(res.x)
    assert b_lo <= res.params["B"] <= b_lo * b_span and c_lo <= res.params["C"] <= c_lo + c_span


def test_named_sets() -> None:
    """``merl`` (the paper's) narrows the physical defaults; overrides may follow it."""
    default, merl = make_bounds(ABC), make_bounds(ABC, "merl")
    i = default.names.index
    assert default.name == "physical" and default.upper[i("kd_r")] == 1.0
    assert merl.name == "merl" and merl.upper[i("kd_r")] == pytest.approx(0.410883)
    assert merl.lower[i("A_r")] == pytest.approx(0.078094)
    both = make_bounds(ABC, "MERL, kd=0:1")
    assert both.name == "merl+overrides" and both.upper[i("kd_g")] == 1.0
    assert both.lower[i("B")] == merl.lower[i("B")]
    assert make_bounds(ABC, {"B": (10, 1e6)}).name == "physical+overrides"
    lafortune = make_bounds(get_model("lafortune"), "merl")
    assert lafortune.upper[lafortune.names.index("alpha")] == pytest.approx(16600.0)
    with pytest.raises(GonioError, match="no published MERL fits of model 'ward'"):
        make_bounds(get_model("ward"), "merl")
