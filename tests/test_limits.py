"""Work-size limits (docs/limits.md): refused before any array is made, overridable, exact."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from gonio.data import published_fit
from gonio.errors import GonioError
from gonio.limits import (
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MEMORY_MB,
    check_memory,
    check_samples,
    max_samples,
    memory_budget_mb,
)
from gonio.material import Material, sample_material
from gonio.models import get_model
from gonio.samples import capture_geometry, in_plane_sweeps, sweep_rows

MAT = Material(get_model("abc"), published_fit("abc", "blue-metallic-paint"), name="bmp")


@pytest.fixture(autouse=True)
def _no_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("GONIO_MAX_SAMPLES", raising=False)
    monkeypatch.delenv("GONIO_MEMORY_MB", raising=False)


def test_defaults_are_the_documented_ones() -> None:
    assert max_samples() == DEFAULT_MAX_SAMPLES == 5_000_000
    assert memory_budget_mb() == DEFAULT_MEMORY_MB == 4096


def test_limits_refuse_beyond_and_accept_within() -> None:
    check_samples("x", DEFAULT_MAX_SAMPLES)
    with pytest.raises(GonioError, match="exceed the limit of 5,000,000"):
        check_samples("x", DEFAULT_MAX_SAMPLES + 1)
    check_memory("x", DEFAULT_MEMORY_MB * 2**20)
    with pytest.raises(GonioError, match="memory budget of 4096 MB"):
        check_memory("x", DEFAULT_MEMORY_MB * 2**20 + 1)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(GonioError):
            check_samples("x", bad)
        with pytest.raises(GonioError):
            check_memory("x", bad)


def test_environment_overrides(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GONIO_MAX_SAMPLES", "100")
    with pytest.raises(GonioError, match="GONIO_MAX_SAMPLES"):
        sample_material(MAT, step=5.0)  # 4 x 36 + 18 = 162 rows
    monkeypatch.setenv("GONIO_MAX_SAMPLES", "162")
    assert len(sample_material(MAT, step=5.0)) == 162
    monkeypatch.setenv("GONIO_MEMORY_MB", "0.01")  # 10 kB < 162 rows x 400 B
    with pytest.raises(GonioError, match="GONIO_MEMORY_MB"):
        sample_material(MAT, step=5.0)
    for text in ("lots", "-1", "nan", "0"):
        monkeypatch.setenv("GONIO_MEMORY_MB", text)
        with pytest.raises(GonioError, match="GONIO_MEMORY_MB"):
            memory_budget_mb()


@pytest.mark.parametrize("step", [0.1, 0.25, 0.3, 0.5, 0.7, 1.0, 2.5, 3.0, 7.0, 89.0, 200.0])
@pytest.mark.parametrize("retro", [True, False])
def test_row_estimate_equals_the_rows_made(step: float, retro: bool) -> None:
    theta_i = (0.0, 20.0, 30.0, 40.0)
    wi, _, _, _ = in_plane_sweeps(theta_i, retro=retro, step=step)
    assert sweep_rows(theta_i, retro=retro, step=step) == len(wi)


def test_capture_points_bound_the_rows() -> None:
    wi, _, _ = capture_geometry((0.0, -20.0), points=300)
    assert 0 < len(wi) <= 2 * 300


@pytest.mark.parametrize(
    "kwargs",
    [
        {"step": 1e-4},  # 7.1 M rows: the 97 s run
        {"step": 1e-7},  # 7e9 rows: would need TBs
        {"geometry": "capture", "points": 1_000_000_000},
    ],
)
def test_refusal_allocates_nothing(kwargs: dict[str, object]) -> None:
    tracemalloc.start()
    try:
        with pytest.raises(GonioError, match=r"limit|budget"):
            sample_material(MAT, **kwargs)  # type: ignore[arg-type]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000  # bytes: no array of the requested size was started


def test_simulate_and_fit_budgets(monkeypatch: pytest.MonkeyPatch) -> None:
    from gonio.fit import fit
    from gonio.measure.rig import load_rig
    from gonio.measure.simulate import SimulateOptions, make_bands

    bsdf = {"type": "diffuse"}
    rig = load_rig(Path(__file__).parents[1] / "examples" / "rig_example.toml", check_files=False)
    make_bands(rig, bsdf, SimulateOptions(width=64, height=48), "d")
    with pytest.raises(GonioError, match=r"200000 x 100000 pixels.*memory budget"):
        make_bands(rig, bsdf, SimulateOptions(width=200_000, height=100_000), "d")
    table = sample_material(MAT, step=10.0)
    with pytest.raises(GonioError, match=r"population 10000000000 x \d+ samples"):
        fit(table, "abc", population=10**10, seed=0)
    monkeypatch.setenv("GONIO_MEMORY_MB", str(1e-3))  # 1 kB: every fit population is refused
    with pytest.raises(GonioError, match="memory budget"):
        fit(table, "abc", population=8, seed=0)
    assert np.isfinite(table.rgb).all()


def test_capture_geometry_takes_the_rigs_lamp_angles() -> None:
    """A capture past 90 deg, as the planner proposes for 45as-15 (theta_l about -100), can be
    sampled, as the rig file accepts it (|theta_l| < 135): its samples are lit and seen, at
    the capture's lamp-camera angle (far field)."""
    wi, wo, _ = capture_geometry((-100.0,), points=400)
    assert len(wi) > 100 and (wi[:, 2] > 0).all() and (wo[:, 2] > 0).all()
    angle = np.degrees(np.arccos(np.clip(np.sum(wi * wo, axis=1), -1.0, 1.0)))
    np.testing.assert_allclose(angle, 100.0, atol=1e-6)  # far field: the lamp-camera angle
    with pytest.raises(GonioError, match=r"outside \(-135, 135\)"):
        capture_geometry((140.0,), points=10)
