"""The goniochromatic benchmark's ``--line`` diagnosis (``benchmarks/bench_goniochromatic.py``):
the geometries ``I as A`` lie on one line of constant ``theta_h``, and the ΔE00 along it is
the one the E2194 comparison gives where the two share a geometry."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from gonio.color import geometry_vectors
from gonio.directions import half_diff_from_vectors

BENCH = Path(__file__).parents[2] / "benchmarks"


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "bench_goniochromatic", BENCH / "bench_goniochromatic.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_line_is_constant_theta_h_through_45as_minus_15() -> None:
    geos = _bench().line_geometries(-15.0)
    incidence = np.array([g.illumination_deg for g in geos])
    assert incidence[0] == 20.0 and incidence[-1] == 60.0 and np.allclose(np.diff(incidence), 2.5)
    th, _, td, _ = half_diff_from_vectors(*geometry_vectors(geos))
    assert np.allclose(np.degrees(th), 7.5) and np.allclose(np.degrees(td), incidence + 7.5)
    grazing = _bench().line_geometries(-40.0)  # detector at I + 40 < 89 deg only
    assert max(g.illumination_deg for g in grazing) == 47.5


def test_line_error_at_45_is_the_e2194_error_at_45as_minus_15() -> None:
    bench = _bench()
    table, truth, channels = bench.truth_of("pearl-paint", "reciprocal")
    line = bench.truth_of("pearl-paint", "reciprocal", 0, bench.line_geometries(-15.0))[1]
    row = bench.fit_one(table, truth, channels, "abc", line)
    at45 = row["line"]["geometries"].index("45as-15")
    assert row["line"]["dE00"][at45] == pytest.approx(
        row["dE00"][row["geometries"].index("45as-15")], rel=1e-9
    )
    assert row["line"]["dE00"][at45] > 0.1  # ABC misses the pearl's colour there
