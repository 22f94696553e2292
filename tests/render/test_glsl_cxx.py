"""The BRDF Explorer GLSL compiled as C++ (static types, float32) against Model.evaluate.

A second check of the generated shaders: the numpy evaluator of ``gonio.render.glsl`` is
dynamically typed, so here g++ compiles the same text with GLSL's types (``float``/``vec3``),
catching type errors BRDF Explorer's GLSL compiler would reject, and runs it in float32.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gonio.material import Material
from gonio.models import get_model
from gonio.render.glsl import SHADERS, shader_source

from .conftest import PARAMS as ALL_PARAMS
from .conftest import material

PARAMS = {k: v for k, v in ALL_PARAMS.items() if k in SHADERS}  # models with a GLSL export

PRELUDE = r"""
#include <cmath>
#include <cstdio>
namespace glsl {
struct vec3 {
    float x, y, z;
    vec3(float a, float b, float c) : x(a), y(b), z(c) {}
};
inline vec3 operator+(vec3 a, vec3 b) { return vec3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline vec3 operator-(vec3 a, vec3 b) { return vec3(a.x - b.x, a.y - b.y, a.z - b.z); }
inline vec3 operator*(vec3 a, vec3 b) { return vec3(a.x * b.x, a.y * b.y, a.z * b.z); }
inline vec3 operator*(vec3 a, float s) { return vec3(a.x * s, a.y * s, a.z * s); }
inline vec3 operator*(float s, vec3 a) { return a * s; }
inline vec3 operator/(vec3 a, float s) { return vec3(a.x / s, a.y / s, a.z / s); }
inline vec3 operator-(vec3 a) { return vec3(-a.x, -a.y, -a.z); }
inline float dot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline float sqrt(float x) { return std::sqrt(x); }
inline float exp(float x) { return std::exp(x); }
inline float log(float x) { return std::log(x); }
inline float pow(float x, float y) { return std::pow(x, y); }
inline float abs(float x) { return std::fabs(x); }
inline float max(float a, float b) { return a > b ? a : b; }
inline float min(float a, float b) { return a < b ? a : b; }
inline float clamp(float x, float lo, float hi) { return min(max(x, lo), hi); }
inline float step(float edge, float x) { return x < edge ? 0.0f : 1.0f; }
inline vec3 normalize(vec3 a) { return a / sqrt(dot(a, a)); }
"""


def _program(
    dirs: np.ndarray, materials: dict[str, Material], sources: dict[str, str] | None = None
) -> str:
    """The C++ program printing every material's fr (``sources``: GLSL in place of the
    model's own shader, by material name)."""
    parts = [PRELUDE]
    for name, mat in sorted(materials.items()):
        uniforms = "\n".join(
            f"const float {k} = {float(v)!r};"
            for k, v in zip(mat.model.flat_names(), mat.vector, strict=True)
        )
        source = (sources or {}).get(name) or shader_source(mat.model.name)
        parts.append(f"namespace m_{name} {{\n{uniforms}\n{source}\n}}")
    parts.append("}  // namespace glsl\nusing namespace glsl;\n")
    rows = ",\n".join("{" + ", ".join(f"{c!r}f" for c in r) + "}" for r in dirs.tolist())
    parts.append(f"static const float D[{len(dirs)}][6] = {{\n{rows}\n}};")
    calls = "\n".join(
        f"        {{ vec3 f = m_{n}::BRDF(L, V, N, X, Y); "
        f'std::printf("%.9g %.9g %.9g\\n", f.x, f.y, f.z); }}'
        for n in sorted(materials)
    )
    parts.append(
        "int main() {\n"
        "    vec3 N(0.0f, 0.0f, 1.0f), X(1.0f, 0.0f, 0.0f), Y(0.0f, 1.0f, 0.0f);\n"
        f"    for (int k = 0; k < {len(dirs)}; ++k) {{\n"
        "        vec3 L(D[k][0], D[k][1], D[k][2]), V(D[k][3], D[k][4], D[k][5]);\n"
        f"{calls}\n"
        "    }\n    return 0;\n}\n"
    )
    return "\n".join(parts)


def _run(
    tmp_path: Path,
    d: np.ndarray,
    materials: dict[str, Material],
    sources: dict[str, str] | None = None,
) -> np.ndarray:
    """fr of every material at the direction pairs ``d`` ``(K, 2, 3)``, C++ float32: (K, M, 3)."""
    src = tmp_path / "brdf.cpp"
    src.write_text(_program(d.reshape(-1, 6), materials, sources))
    exe = tmp_path / "brdf"
    flags = ["-std=c++17", "-O1", "-Wall", "-Werror", "-Wno-unused-variable"]
    subprocess.run(["g++", *flags, str(src), "-o", str(exe)], check=True, capture_output=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return np.array(out.split(), dtype=np.float64).reshape(len(d), len(materials), 3)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_glsl_compiles_with_static_types_and_matches_the_models(tmp_path: Path) -> None:
    assert set(SHADERS) == set(PARAMS)
    rng = np.random.default_rng(4)
    d = rng.normal(size=(300, 2, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d[:, :, 2] = np.abs(d[:, :, 2])
    d = d.astype(np.float32).astype(np.float64)
    got = _run(tmp_path, d, {name: material(name) for name in PARAMS})
    for k, name in enumerate(sorted(PARAMS)):
        ref = material(name).evaluate(d[:, 0], d[:, 1])
        np.testing.assert_allclose(got[:, k], ref, rtol=2e-3, atol=1e-6 * ref.max(), err_msg=name)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_sharp_lobes_are_smooth_in_float32(tmp_path: Path) -> None:
    """Near the mirror direction of a sharp ABC lobe (B = 8e6, the sharpest MERL fit) and a
    narrow Cook-Torrance and Ward lobe, ``1 - n.h`` formed by cancellation in float32 has
    steps of 6e-8, i.e. errors of tens of percent in fr; the shader's ``sin^2 h / (1 + n.h)``
    keeps float32 within 1 % of the float64 model."""
    ti = np.radians(30.0)
    offsets = np.radians(np.linspace(0.0, 0.1, 101))  # up to 0.1 deg off the mirror direction
    one = np.ones_like(offsets)
    wi = np.stack([np.sin(ti) * one, 0 * one, np.cos(ti) * one])
    tr = ti + offsets
    wo = np.stack([-np.sin(tr), 0 * tr, np.cos(tr)])
    d = np.stack([wi.T, wo.T], axis=1).astype(np.float32).astype(np.float64)
    sharp = {
        "abc": {"kd": [0.0] * 3, "A": [1.0] * 3, "B": 8e6, "C": 1.5, "eta": 1.5},
        "cook_torrance": {"kd": [0.0] * 3, "ks": [1.0] * 3, "m": 5e-4, "eta": 1.5},
        "ward": {"rho_d": [0.0] * 3, "rho_s": [1.0] * 3, "alpha": 5e-4},
    }
    mats = {f"{k}_sharp": Material(get_model(k), p, name=k) for k, p in sharp.items()}
    got = _run(tmp_path, d, mats)
    for k, name in enumerate(sorted(mats)):
        ref = mats[name].evaluate(d[:, 0], d[:, 1])
        assert ref[:, 0].max() / ref[:, 0].min() > 5, name  # the offsets span the lobe
        np.testing.assert_allclose(got[:, k], ref, rtol=1e-2, err_msg=name)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_the_srgb_wrapper_compiles_and_applies_its_matrix(tmp_path: Path) -> None:
    """Eq. EX.1's wrapper (:func:`gonio.render.glsl.converted_shader`, what a camera-RGB
    material's .brdf file holds) compiles with static types and returns ``C @ fr``."""
    from gonio.render.glsl import converted_shader

    c = np.array([[1.6, -0.5, -0.1], [-0.2, 1.3, -0.1], [0.0, -0.3, 1.3]])
    rng = np.random.default_rng(6)
    d = rng.normal(size=(100, 2, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d[:, :, 2] = np.abs(d[:, :, 2])
    d = d.astype(np.float32).astype(np.float64)
    mat = material("ggx")
    got = _run(tmp_path, d, {"ggx": mat}, {"ggx": converted_shader(shader_source("ggx"), c)})
    ref = mat.evaluate(d[:, 0], d[:, 1]) @ c.T
    np.testing.assert_allclose(got[:, 0], ref, rtol=2e-3, atol=1e-6 * np.abs(ref).max())
