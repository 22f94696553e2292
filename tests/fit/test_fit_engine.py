"""The fused Dr.Jit cost against the float64 numpy reference; determinism; kernel reuse."""

from __future__ import annotations

import numpy as np
import pytest
from fitdata import known_table, published

from gonio.backend import aligned_buffer, has_llvm
from gonio.errors import GonioError
from gonio.fit import FitProblem, make_bounds
from gonio.fit.engine import DrJitCost, NumpyCost
from gonio.metrics import METRICS, Target
from gonio.models import get_model
from gonio.samples import capture_geometry

needs_llvm = pytest.mark.skipif(not has_llvm(), reason="Dr.Jit LLVM backend unavailable")
FITTABLE = ["abc", "lafortune", "cook_torrance", "cook_torrance_cf", "ward", "ggx"]


def _population(model, rng: np.random.Generator, P: int = 24) -> np.ndarray:
    b = make_bounds(model)
    return b.from_unit(rng.random((P, b.n)))


@needs_llvm
@pytest.mark.parametrize("model_name", [*FITTABLE, "ggx_table", "abc_table2f"])
@pytest.mark.parametrize("metric", list(METRICS))
def test_fast_path_equals_reference(model_name: str, metric: str, rng) -> None:
    model = get_model(model_name)
    wi, wo, _ = capture_geometry(points=40)
    truth = model.unpack(_population(model, rng, 1)[0])
    fm = model.evaluate(wi, wo, truth) * (1 + 0.05 * rng.standard_normal((len(wi), 3)))
    fm = np.maximum(fm, 0)
    fm[::7, 1] = -1e-4  # dark-subtracted noise: used by M1/RMSE/Err, left out of M2/cbrt
    target = Target.build(metric, fm, wi[:, 2], weight=rng.random(len(wi)) + 0.5)
    wi, wo = wi[target.rows], wo[target.rows]
    X = _population(model, rng)
    ref = NumpyCost(model, target, wi, wo)(X)
    fast = DrJitCost(model, target, wi, wo)(X)
    fast64 = DrJitCost(model, target, wi, wo, "float64")(X)
    np.testing.assert_allclose(fast64, ref, rtol=1e-9)
    np.testing.assert_allclose(fast, ref, rtol=2e-4)


@needs_llvm
@pytest.mark.parametrize("model_name", FITTABLE)
def test_population_fr_equals_reference_lane_for_lane(model_name: str, rng) -> None:
    """The per-sample geometry gathered into P x N lanes gives numpy's fr (float32 accuracy)."""
    import drjit as dr

    model = get_model(model_name)
    f32 = lambda a: a.astype(np.float32).astype(np.float64)  # noqa: E731 -- same inputs for both
    wi, wo, _ = capture_geometry(points=40)
    wi, wo = f32(wi), f32(wo)
    below = rng.random(len(wi)) < 0.05  # some samples below the horizon must come back 0
    wo[below, 2] *= -1
    X = f32(_population(model, rng))
    if model_name == "lafortune":  # float32 error of ratio^alpha grows as alpha * 2^-24
        X[:, -1] = np.minimum(X[:, -1], 100.0)
    target = Target.build("m1", np.ones((len(wi), 3)), np.abs(wi[:, 2]))
    fast = DrJitCost(model, target, wi, wo).population_fr(X)
    dr.eval(*fast)
    fast = np.stack([np.asarray(c).reshape(len(X), len(wi)) for c in fast], axis=-1)
    ref = model.evaluate_population(X, wi, wo)
    assert np.all(fast[:, below] == 0) and np.all(ref[:, below] == 0)
    big = ref > 1e-20
    rel = np.abs(fast - ref)[big] / ref[big]
    assert np.quantile(rel, 0.999) < 1e-5
    assert rel.max() < 1e-4


@needs_llvm
def test_fast_costs_are_deterministic_and_reuse_one_kernel(rng) -> None:
    import drjit as dr

    table = known_table("abc", published("abc", "red-plastic"), points=60, noise=0.02)
    problem = FitProblem(table, "abc", "m2", engine="drjit")
    U = rng.random((100, problem.n))
    first = problem.cost_unit(U)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    again = [problem.cost_unit(U) for _ in range(3)]
    other = problem.cost_unit(rng.random((100, problem.n)))  # new values, same shapes
    history = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    for a in again:
        assert np.array_equal(a, first)  # bit for bit
    assert not np.array_equal(other, first)
    jit = [k for k in history if k["type"] == dr.KernelType.JIT]
    assert jit and all(k.get("cache_hit", 0) for k in jit), "a kernel was recompiled"
    assert len({k["hash"] for k in jit}) == 1


@needs_llvm
@pytest.mark.parametrize("model_name", ["thin_film", "abc_rgb", "abc_table2f"])
def test_lanes_read_rows_by_packet_gathers(model_name: str, rng) -> None:
    """The population's parameters, the samples' scalar geometry and the thin film's table
    reach the lanes as packet gathers (a vector load + transpose per row), none entry by entry:
    an unaligned buffer (numpy's, mapped where it lies) or a gather per column would show up
    as ``llvm.masked.gather`` calls. Several tables, so an allocation aligned by chance
    cannot pass for the rule."""
    import re

    import drjit as dr

    model = get_model(model_name)
    wi, wo, _ = capture_geometry(points=30)
    target = Target.build("m2", np.ones((len(wi), 3)), wi[:, 2])
    cost = DrJitCost(model, target, wi, wo)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for P in (3, 5, 7, 9):
            dr.kernel_history_clear()
            fr = cost.population_fr(_population(model, rng, P))
            dr.eval(*fr)
            jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            irs = [k["ir"].getvalue() for k in jit]
            assert not any(re.search(r"call <\d+ x float> @llvm\.masked\.gather", ir) for ir in irs)
            assert max(len(re.findall(r"call fastcc .*@gather_", ir)) for ir in irs) >= 3
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


@needs_llvm
@pytest.mark.parametrize("deg", [(0.0, 10.0, 20.0, 70.0), (0.0, 1.0, 2.0, 9.0, 10.0, 75.0, 90.0)])
def test_drjit_interval_lookup_equals_numpys_search(deg, rng) -> None:
    """The fast path's knot interval (a bin of sqrt x and one comparison) against numpy's
    ``searchsorted``, at random points, at every knot and just either side of it."""
    import drjit as dr

    from gonio.backend import NUMPY, drjit_ops

    knots = tuple(np.sin(np.radians(deg)) ** 2)
    c = np.asarray(knots, dtype=np.float32).astype(np.float64)
    x = np.r_[rng.random(5000), c, np.nextafter(c, -1.0), np.nextafter(c, 2.0), 1.0]
    x = np.clip(x, 0.0, 1.0).astype(np.float32).astype(np.float64)
    i, f = drjit_ops().interval(knots, dr.llvm.Float(x))
    ri, rf = NUMPY.interval(tuple(c), x)
    np.testing.assert_array_equal(i.numpy(), ri)
    np.testing.assert_allclose(f.numpy(), rf, atol=2e-6)


def test_interval_bins_refuse_knots_outside_the_unit_interval() -> None:
    from gonio.backend import interval_bins

    with pytest.raises(ValueError, match="increase within"):
        interval_bins((0.0, 0.5, 1.5))
    with pytest.raises(ValueError, match="increase within"):
        interval_bins((0.0, 0.5, 0.5))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_aligned_buffer_is_aligned_and_equal(dtype) -> None:
    for n in range(1, 40):
        values = np.arange(n * 3, dtype=np.float64).reshape(n, 3) / 7.0
        out = aligned_buffer(values, dtype)
        assert out.ctypes.data % 64 == 0 and out.dtype == dtype
        np.testing.assert_array_equal(out, values.ravel().astype(dtype))


def test_numpy_engine_and_engine_errors() -> None:
    table = known_table("abc", published("abc", "red-plastic"), points=20)
    problem = FitProblem(table, "abc", "m1", engine="numpy")
    assert problem.engine == "numpy"
    x = get_model("abc").pack(published("abc", "red-plastic"))
    assert problem.cost(x[None])[0] == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(GonioError, match="unknown engine"):
        FitProblem(table, "abc", "m1", engine="cuda")


def test_numpy_fallback_without_llvm(monkeypatch, caplog) -> None:
    import gonio.backend as backend
    import gonio.fit.engine as engine

    monkeypatch.setattr(engine, "has_llvm", lambda: False)
    monkeypatch.setattr(backend, "_WARNED", set())
    table = known_table("abc", published("abc", "red-plastic"), points=10)
    with caplog.at_level("WARNING", logger="gonio"):
        p1 = FitProblem(table, "abc", "m2")
        p2 = FitProblem(table, "abc", "m2")
    assert p1.engine == p2.engine == "numpy"
    assert sum("numpy float64 path" in r.message for r in caplog.records) == 1  # said once
    with pytest.raises(GonioError, match="LLVM backend is unavailable"):
        FitProblem(table, "abc", "m2", engine="drjit")


@needs_llvm
def test_engine_packet_width_follows_the_environment() -> None:
    """Default: 16 lanes where Dr.Jit picks 8 (AVX2); ``GONIO_LLVM_WIDTH`` overrides it, and
    a malformed value is refused by name with the default kept. Dr.Jit's own width (what
    Mitsuba renders with) is left as it was."""
    import os
    import subprocess
    import sys

    from gonio.packets import engine_packet_width

    if engine_packet_width() is None:
        pytest.skip("this drjit build does not expose its LLVM target")
    code = (
        "from gonio.packets import engine_packet_width as e, llvm_packet_width as w\n"
        "print(e(), w())"
    )

    def widths(value: str | None) -> tuple[int, int, str]:
        env = {k: v for k, v in os.environ.items() if k != "GONIO_LLVM_WIDTH"}
        if value is not None:
            env["GONIO_LLVM_WIDTH"] = value
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        engine, own = run.stdout.split()[-2:]
        return int(engine), int(own), run.stderr

    default, native, _ = widths(None)
    assert default == (16 if native == 8 else native)
    assert widths("8")[:2] == (8, native) and widths("32")[:2] == (32, native)
    assert widths("0")[:2] == (native, native)
    bad, _, err = widths("12")
    assert bad == default and "GONIO_LLVM_WIDTH='12' is not 0 or a power of two" in err


@needs_llvm
@pytest.mark.parametrize("model_name", ["abc_rgb", "thin_film", "abc_table2f"])
def test_packet_width_does_not_change_the_numbers(model_name: str, rng) -> None:
    """The same lanes compiled for 8- and 16-lane packets (seen in the kernels' IR) give the
    same fr and the same fitting sums, and Dr.Jit's own width is restored afterwards."""
    import drjit as dr

    from gonio.packets import engine_packet_width, llvm_packet_width, set_engine_packet_width

    if engine_packet_width() is None:
        pytest.skip("this drjit build does not expose its LLVM target")
    own = llvm_packet_width()
    model = get_model(model_name)
    wi, wo, _ = capture_geometry(points=30)
    X = _population(model, rng, 5)
    target = Target.build("m2", model.evaluate(wi, wo, model.unpack(X[0])), wi[:, 2])
    cost = DrJitCost(model, target, wi, wo)
    out = {}
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for w in (8, 16):
            set_engine_packet_width(w)
            dr.kernel_history_clear()
            fr = np.stack([c.numpy() for c in cost.population_fr(X)], -1)
            out[w] = fr, cost(X)
            irs = [k["ir"].getvalue() for k in dr.kernel_history() if "ir" in k]
            assert any(f"<{w} x float>" in ir for ir in irs)
            assert llvm_packet_width() == own
    finally:
        set_engine_packet_width(None)
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    np.testing.assert_allclose(out[8][0], out[16][0], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(out[8][1], out[16][1], rtol=1e-5)
