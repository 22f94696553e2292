"""The UsdPreviewSurface model against Pixar's own shader code, compiled as C++.

usd-core ships the reference GLSL of UsdPreviewSurface (``usdShaders/.../previewSurface.glslfx``).
Its lighting section (``SchlickFresnel`` ... ``evaluateLight``) is cut out of that file as is and
compiled with g++ against a small GLSL prelude (``vec3``, ``mix``, ...), then evaluated at random
directions: an implementation gonio did not write.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gonio.export.brdfs import TARGET_MODELS

PRELUDE = r"""
#include <cmath>
#include <cstdio>
struct vec3 {
    float x, y, z;
    vec3() : x(0), y(0), z(0) {}
    explicit vec3(float a) : x(a), y(a), z(a) {}
    vec3(float a, float b, float c) : x(a), y(b), z(c) {}
    vec3& operator*=(vec3 o) { x *= o.x; y *= o.y; z *= o.z; return *this; }
    vec3& operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
};
inline vec3 operator+(vec3 a, vec3 b) { return vec3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline vec3 operator-(vec3 a, vec3 b) { return vec3(a.x - b.x, a.y - b.y, a.z - b.z); }
inline vec3 operator-(float s, vec3 a) { return vec3(s - a.x, s - a.y, s - a.z); }
inline vec3 operator*(vec3 a, vec3 b) { return vec3(a.x * b.x, a.y * b.y, a.z * b.z); }
inline vec3 operator*(vec3 a, float s) { return vec3(a.x * s, a.y * s, a.z * s); }
inline vec3 operator*(float s, vec3 a) { return a * s; }
inline vec3 operator/(vec3 a, float s) { return vec3(a.x / s, a.y / s, a.z / s); }
inline float max(float a, float b) { return a > b ? a : b; }
inline float pow(float x, float y) { return std::pow(x, y); }
inline vec3 mix(vec3 a, vec3 b, float t) { return a * (1.0f - t) + b * t; }
const float PI = 3.14159265358979f;
struct LightingContributions { vec3 diffuse; vec3 specular; };
"""


def _reference_section() -> str:
    import pxr

    path = Path(pxr.__file__).parent / "pluginfo/usdShaders/resources/shaders/previewSurface.glslfx"
    text = path.read_text()
    start = text.index("#define EPSILON")
    end = text.index("-- glsl Preview.LightIntegration")
    section = text[start:end]
    assert "evaluateLight" in section and "NormalDistribution" in section
    return section


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
@pytest.mark.parametrize(
    "params",
    [
        {"diffuse_color": [0.2, 0.5, 0.7], "metallic": 0.0, "roughness": 0.35, "ior": 1.5,
         "clearcoat": 0.0, "clearcoat_roughness": 0.1},
        {"diffuse_color": [0.9, 0.6, 0.2], "metallic": 0.7, "roughness": 0.25, "ior": 1.8,
         "clearcoat": 0.6, "clearcoat_roughness": 0.15},
        # the specular workflow (useSpecularWorkflow = 1): the shader is given metallic 0.5,
        # which it ignores there
        {"diffuse_color": [0.2, 0.5, 0.7], "specular_color": [0.6, 0.3, 0.05], "roughness": 0.3,
         "ior": 1.5, "clearcoat": 0.0, "clearcoat_roughness": 0.1},
        {"diffuse_color": [0.05, 0.3, 0.6], "specular_color": [0.9, 0.8, 0.2], "roughness": 0.2,
         "ior": 1.7, "clearcoat": 0.5, "clearcoat_roughness": 0.12},
    ],
)  # fmt: skip
def test_usd_preview_equals_pixars_reference_shader(tmp_path: Path, params: dict) -> None:
    """Both workflows: ``usd_preview`` (metallic) and ``usd_preview_specular``."""
    rng = np.random.default_rng(11)
    d = rng.normal(size=(200, 2, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d[:, :, 2] = np.abs(d[:, :, 2]) + 0.02  # clear of the horizon: float32 there is noisy
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d = d.astype(np.float32).astype(np.float64)
    rows = ",\n".join(
        "{" + ", ".join(f"{c!r}f" for c in r) + "}" for r in d.reshape(-1, 6).tolist()
    )
    p = params
    specular = "specular_color" in p
    dc = ", ".join(f"{c!r}f" for c in p["diffuse_color"])
    sc = ", ".join(f"{c!r}f" for c in p.get("specular_color", [1.0, 1.0, 1.0]))
    metallic = p.get("metallic", 0.5)
    main = f"""
static const float D[{len(d)}][6] = {{
{rows}
}};
int main() {{
    for (int k = 0; k < {len(d)}; ++k) {{
        vec3 L(D[k][0], D[k][1], D[k][2]), V(D[k][3], D[k][4], D[k][5]);
        vec3 Hs = L + V;
        float n = std::sqrt(Hs.x * Hs.x + Hs.y * Hs.y + Hs.z * Hs.z);
        vec3 H = Hs / n;
        float EdotH = V.x * H.x + V.y * H.y + V.z * H.z;
        LightingContributions c = evaluateLight(
            vec3({dc}), {str(specular).lower()}, {p["ior"]!r}f, {metallic!r}f, 1.0f, vec3({sc}),
            {p["roughness"]!r}f, {p["clearcoat"]!r}f, vec3(1.0f), {p["clearcoat_roughness"]!r}f,
            1.0f, L.z, V.z, H.z, EdotH, vec3(1.0f), vec3(1.0f));
        vec3 f = c.diffuse + c.specular;
        std::printf("%.9g %.9g %.9g\\n", f.x, f.y, f.z);
    }}
    return 0;
}}
"""
    src = tmp_path / "preview.cpp"
    src.write_text(PRELUDE + _reference_section() + main)
    exe = tmp_path / "preview"
    subprocess.run(
        ["g++", "-std=c++17", "-O0", str(src), "-o", str(exe)], check=True, capture_output=True
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    got = np.array(out.split(), dtype=np.float64).reshape(len(d), 3)  # = fr (n.l)
    model = TARGET_MODELS["usd_preview_specular" if specular else "usd_preview"]
    ref = model.evaluate(d[:, 0], d[:, 1], params) * d[:, 0, 2:3]
    assert ref.max() > 0.5  # the lobes are probed
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-6 * ref.max())
