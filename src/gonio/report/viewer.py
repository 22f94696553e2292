"""The report's interactive viewer (WebGL2, offline) and its multi-angle swatch strip.

The viewer (``viewer.js`` beside this file, inlined into the page) draws each material on a
sphere seen along +z, lit by a distant lamp the user drags; sliders set an in-plane geometry
``(theta_i, theta_o)`` at which it reads back fr from the GPU and shows it with its CIELAB.
Its shaders are the GLSL that :mod:`gonio.render.glsl` generates for BRDF Explorer (tested
against the numpy models there), plus :data:`TARGET_SHADERS` for the export targets' BRDFs
(tested against :mod:`gonio.export.brdfs` in ``tests/report/test_viewer.py``).

Pixel of a sphere point with normal ``n`` (Eq. V1): ``sRGB8(T · fr(l, v) (n.l) g)`` with
``v = (0, 0, 1)``, ``T`` the channel space -> linear sRGB matrix and gain ``g = pi`` (a white
Lambertian facing the lamp shows 1). The swatch strip is static HTML: colour patches of the
radiance factor ``beta = pi fr`` at the ASTM E2194 geometries, so the page prints and reads
without WebGL.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ..material import Material
from ..render.glsl import SHADERS, brdf_function

__all__ = [
    "TARGET_SHADERS",
    "VIEWER_CSS",
    "VIEWER_GAIN",
    "panel_spec",
    "srgb8",
    "swatch_strip",
    "viewer_block",
    "viewer_glsl",
    "viewer_section",
]

VIEWER_CSS = """<style>
.swatch { display: inline-block; width: 28px; height: 18px; vertical-align: middle;
  margin-right: 5px; border: 1px solid #888; }
#gonio-viewer canvas { border: 1px solid #888; touch-action: none; }
#gonio-viewer .patch { width: 60px; height: 18px; border: 1px solid #888; }
#gonio-viewer .readout { font-family: monospace; font-size: 12px; }
#gonio-viewer .controls label { display: block; margin: 4px 0; }
@media print { #gonio-viewer .controls { display: none; } }
</style>"""

VIEWER_GAIN = float(np.pi)
VIEWER_SIZE = 192

_SEPARABLE_GGX = """\
    float t = nh * nh * (a2 - 1.0) + 1.0;
    float D = a2 / (PI * max(t * t, 1e-12));
    float cl = max(nl, 0.0);
    float cv = max(nv, 0.0);
    float G1l = 2.0 * cl / max(cl + sqrt(a2 + (1.0 - a2) * cl * cl), 1e-12);
    float G1v = 2.0 * cv / max(cv + sqrt(a2 + (1.0 - a2) * cv * cv), 1e-12);
    float S = D * G1l * G1v / (4.0 * max(nl * nv, 1e-12));
"""


def _usd_lobe(name: str, roughness: str) -> str:
    return f"""\
    float r{name} = max({roughness}, 0.001);
    float al{name} = r{name} * r{name};
    float a2{name} = al{name} * al{name};
    float den{name} = nh * nh * (a2{name} - 1.0) + 1.0;
    float D{name} = (a2{name} + 0.001) / (PI * den{name} * den{name});
    float k{name} = 0.5 * al{name};
    float G{name} = nv / (nv * (1.0 - k{name}) + k{name}) * (nl / (nl * (1.0 - k{name}) + k{name}));
    float L{name} = G{name} * D{name} / (4.0 * nl * nv + 0.001);
"""


def _usd_preview_glsl(specular_workflow: bool) -> str:
    """UsdPreviewSurface in either workflow: only F0, F90 and the diffuse weight differ."""
    if specular_workflow:
        fresnel = """\
    vec3 f0 = vec3(specular_color_r, specular_color_g, specular_color_b);
    vec3 F = f0 + (one - f0) * w;
    vec3 diffuse = (one - F) * c * (1.0 / PI);
"""
    else:
        fresnel = """\
    vec3 spec = one * (1.0 - metallic) + c * metallic;
    vec3 f0 = spec * ((1.0 - metallic) * R2 + metallic);
    vec3 F = f0 + (spec - f0) * w;
    vec3 diffuse = (one - F) * c * ((1.0 - metallic) / PI);
"""
    return (
        _usd_lobe("b", "roughness")
        + _usd_lobe("c", "clearcoat_roughness")
        + """\
    float w1 = 1.0 - vh;
    float w = w1 * w1 * w1 * w1 * w1;
    float R = (1.0 - ior) / (1.0 + ior);
    float R2 = R * R;
    float coat = clearcoat * (R2 + (1.0 - R2) * w) * Lc;
    vec3 one = vec3(1.0, 1.0, 1.0);
    vec3 c = vec3(diffuse_color_r, diffuse_color_g, diffuse_color_b);
"""
        + fresnel
        + "    return upper * (diffuse + F * Lb + vec3(coat, coat, coat));\n"
    )


# gonio.export.brdfs once more (MitsubaBlend, GltfPBR, UsdPreviewSurface in both workflows), in
# the GLSL subset
TARGET_SHADERS: dict[str, str] = {
    "mitsuba_blend": "    float a2 = alpha * alpha;\n"
    + _SEPARABLE_GGX
    + """\
    float c2 = vh * vh;
    float s2 = max(1.0 - c2, 0.0);
    float s4 = s2 * s2;
    float t1 = eta * eta - k * k - s2;
    float a2pb2 = sqrt(max(t1 * t1 + 4.0 * k * k * eta * eta, 0.0));
    float ca = sqrt(max(0.5 * (a2pb2 + t1), 0.0));
    float term1 = a2pb2 + c2;
    float term2 = 2.0 * vh * ca;
    float term3 = a2pb2 * c2 + s4;
    float term4 = term2 * s2;
    float rs = (term1 - term2) / max(term1 + term2, 1e-12);
    float rp = rs * (term3 - term4) / max(term3 + term4, 1e-12);
    float F = 0.5 * (rs + rp);
    return upper * (vec3(kd_r, kd_g, kd_b) / PI + vec3(ks_r, ks_g, ks_b) * (F * S));
""",
    "usd_preview": _usd_preview_glsl(specular_workflow=False),
    "usd_preview_specular": _usd_preview_glsl(specular_workflow=True),
    "gltf_pbr": """\
    float a = roughness * roughness;
    float a2 = a * a;
"""
    + _SEPARABLE_GGX
    + """\
    float w1 = 1.0 - vh;
    float w = w1 * w1 * w1 * w1 * w1;
    float r0 = (ior - 1.0) / (ior + 1.0);
    float f0r = min(r0 * r0 * specular_color_r, 1.0) * specular;
    float f0g = min(r0 * r0 * specular_color_g, 1.0) * specular;
    float f0b = min(r0 * r0 * specular_color_b, 1.0) * specular;
    vec3 f0 = vec3(f0r, f0g, f0b);
    vec3 fd = f0 + (vec3(specular, specular, specular) - f0) * w;
    float dw = 1.0 - max(max(fd.x, fd.y), fd.z);
    vec3 c = vec3(base_color_r, base_color_g, base_color_b);
    vec3 diel = fd * S + c * (dw / PI);
    vec3 metal = (c + (vec3(1.0, 1.0, 1.0) - c) * w) * S;
    return upper * (diel * (1.0 - metallic) + metal * metallic);
""",
}


def _hat_sum(name: str, table: Any, hats: str) -> str:
    """GLSL lines ``float name = sum_i hm_i sum_j table[i, j] hats_j`` (straight-line code)."""
    lines = []
    for i, row in enumerate(table):
        terms = " + ".join(f"{float(v)!r} * {hats}{j}" for j, v in enumerate(row))
        lines.append(f"    float {name}r{i} = {terms};\n")
    total = " + ".join(f"hm{i} * {name}r{i}" for i in range(len(table)))
    return "".join(lines) + f"    float {name} = {total};\n"


@lru_cache(maxsize=1)
def openpbr_glsl_body() -> str:
    """GLSL of :class:`gonio.export.openpbr_brdf.OpenPBRSurface`, its albedo table inlined."""
    from ..export.openpbr_brdf import GRID, albedo_tables

    ta, tb = albedo_tables()
    h = float(GRID - 1)
    hats = "".join(
        f"    float hm{i} = max(1.0 - abs(tm - {float(i)!r}), 0.0);\n"
        f"    float ha{i} = max(1.0 - abs(ta - {float(i)!r}), 0.0);\n"
        for i in range(GRID)
    )
    return (
        f"""\
    float al = clamp(specular_roughness * specular_roughness, 1e-08, 1.0);
    float a2 = al * al;
    float mo = max(nv, 1e-08);
    float t = nh * nh * a2 + sin2h;
    float D = a2 / (PI * max(t * t, 1e-12));
    float cl2 = max(nl * nl, 1e-12);
    float cv2 = max(nv * nv, 1e-12);
    float laml = 0.5 * (sqrt(1.0 + a2 * (max(1.0 - cl2, 0.0) / cl2)) - 1.0);
    float lamv = 0.5 * (sqrt(1.0 + a2 * (max(1.0 - cv2, 0.0) / cv2)) - 1.0);
    float S = D * (1.0 / (1.0 + laml + lamv)) / (4.0 * max(nl * mo, 1e-12));
    float tm = clamp(sqrt(max(mo, 0.0)), 0.0, 1.0) * {h!r};
    float ta = clamp(sqrt(max(al, 0.0)), 0.0, 1.0) * {h!r};
"""
        + hats
        + _hat_sum("EA", ta, "ha")
        + _hat_sum("EB", tb, "ha")
        + """\
    float loss = (1.0 - (EA + EB)) / max(EA + EB, 1e-12);
    float r0 = (specular_ior - 1.0) / (specular_ior + 1.0);
    float f0w = clamp(specular_weight * r0 * r0, 0.0, 0.99999);
    float e = (2.0 * step(1.0, specular_ior) - 1.0) * sqrt(f0w);
    float eta = (1.0 + e) / (1.0 - e);
    float g = sqrt(max(eta * eta + vh * vh - 1.0, 0.0));
    float gpc = g + vh;
    float gmc = g - vh;
    float num = vh * gpc - 1.0;
    float den = vh * gmc + 1.0;
    float Fd = (gmc * gmc) * (den * den + num * num) / max(2.0 * gpc * gpc * den * den, 1e-12);
    float compd = 1.0 + Fd * loss;
    float thr = 1.0 - (f0w * EA + EB) * compd;
    vec3 one = vec3(1.0, 1.0, 1.0);
    vec3 c = vec3(base_color_r, base_color_g, base_color_b);
    vec3 tint = vec3(specular_color_r, specular_color_g, specular_color_b);
    vec3 diel = tint * (Fd * S * compd) + c * (thr / PI);
    float w1 = 1.0 - vh;
    float w5 = w1 * w1 * w1 * w1 * w1;
    float mb = 1.0 / 7.0;
    float ob = 1.0 - mb;
    float ob5 = ob * ob * ob * ob * ob;
    vec3 sbar = c + (one - c) * ob5;
    vec3 fa = sbar * (one - tint) / (mb * ob5 * ob);
    vec3 Fm = c + (one - c) * w5 - fa * (vh * w5 * w1);
    vec3 metal = Fm * (specular_weight * S) * (one + Fm * loss);
    return upper * (diel * (1.0 - base_metalness) + metal * base_metalness);
"""
    )


def viewer_glsl(model_name: str) -> str | None:
    """``vec3 BRDF(L, V, N, X, Y)`` of a model, or None when gonio has no GLSL of it."""
    body = SHADERS.get(model_name) or TARGET_SHADERS.get(model_name)
    if model_name == "openpbr_surface":
        body = openpbr_glsl_body()
    return brdf_function(body) if body else None


def _to_srgb(material: Material) -> tuple[np.ndarray, Any]:
    """Channel space -> linear sRGB matrix, and the channel space."""
    from ..color import color_space
    from ..color.colorimetry import _srgb_matrix

    space = color_space(material.channels)
    return np.linalg.solve(_srgb_matrix(), space.matrix), space


def panel_spec(label: str, material: Material) -> dict[str, Any] | None:
    """The viewer's data of one material (None: no GLSL, or a channel space without colour).

    Neural BRDFs have no GLSL: they are drawn from a table (:mod:`gonio.report.tabulated`).
    """
    from ..errors import GonioError

    glsl = viewer_glsl(material.model.name)
    table = None
    if glsl is None and getattr(material.model, "is_neural", False):
        from .tabulated import TABLE_SHAPE, TABULATED_GLSL, table_data, tabulate

        glsl, table = TABULATED_GLSL, table_data(tabulate(material))
        label += " (tabulated {}x{}x{})".format(*TABLE_SHAPE)
    if glsl is None:
        return None
    try:
        to_srgb, space = _to_srgb(material)
    except GonioError:
        return None
    names = [] if table else list(material.model.flat_names())
    values = [] if table else material.model.pack(material.params)
    return {
        "label": label,
        "glsl": glsl,
        "table": table,
        "names": names,
        "values": [float(v) for v in values],
        "to_srgb": to_srgb.ravel().tolist(),
        "to_srgb_columns": to_srgb.T.ravel().tolist(),
        "to_xyz": space.matrix.ravel().tolist(),
        "white": space.white_xyz.tolist(),
    }


def srgb8(linear: Any) -> np.ndarray:
    """IEC 61966-2-1 encoding of linear sRGB, clipped to [0, 1], as 0..255 integers."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    e = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.round(255.0 * e).astype(int)


def _json_script(obj: Any) -> str:
    text = json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")
    return f'<script type="application/json" id="gonio-viewer-data">{text}</script>'


def viewer_section(materials: Sequence[tuple[str, Material]], title: str = "Viewer") -> str:
    """The viewer's ``<section>``: side-by-side spheres of the materials gonio has GLSL of."""
    made = [(lb, panel_spec(lb, m)) for lb, m in materials]
    specs = [s for _, s in made if s is not None]
    skipped = [lb for lb, s in made if s is None]
    note = (
        f" Not shown (no GLSL of the model): {html.escape(', '.join(skipped))}." if skipped else ""
    )
    if not specs:
        return (
            f'<section id="viewer"><h2>{html.escape(title)}</h2>'
            f"<p>No material here has a GLSL shader.{note}</p></section>"
        )
    js = resources.files("gonio.report").joinpath("viewer.js").read_text(encoding="utf-8")
    data = {"size": VIEWER_SIZE, "gain": VIEWER_GAIN, "panels": specs}
    return (
        f'<section id="viewer"><h2>{html.escape(title)}</h2>\n'
        "<p>Spheres seen from above, lit by a distant lamp: drag on a sphere to move the lamp. "
        "The sliders set an in-plane geometry (θo = θi is the mirror direction) at which fr "
        f"is read back from the GPU, with its CIELAB and colour patch.{note}</p>\n"
        '<p id="gonio-viewer-fallback">The interactive viewer needs JavaScript and WebGL2; '
        "the tables and swatches on this page hold the same numbers.</p>\n"
        f'<div id="gonio-viewer"></div>\n{_json_script(data)}\n<script>\n{js}</script>\n'
        "</section>"
    )


def swatch_strip(materials: Sequence[tuple[str, Material]], geometries: str = "astm-e2194") -> str:
    """A table: one row per material, one colour patch with L*a*b* per geometry."""
    from ..color import material_colors
    from ..errors import GonioError

    rows, names = [], None
    for label, m in materials:
        try:
            colors = material_colors(m, geometries)
            to_srgb, _ = _to_srgb(m)
        except GonioError as exc:
            rows.append(f"<tr><th>{html.escape(label)}</th><td>{html.escape(str(exc))}</td></tr>")
            continue
        names = names or [g.name for g in colors.geometries]
        cells = []
        for beta, lab in zip(colors.beta, colors.lab, strict=True):
            r, g, b = srgb8(to_srgb @ beta)
            cells.append(
                f'<td><span class="swatch" style="background:rgb({r},{g},{b})"></span>'
                f"{lab[0]:.1f}, {lab[1]:.1f}, {lab[2]:.1f}</td>"
            )
        rows.append(f"<tr><th>{html.escape(label)}</th>{''.join(cells)}</tr>")
    head = "".join(f"<th>{html.escape(n)}</th>" for n in names or [])
    return (
        '<table class="swatches"><thead><tr><th>material</th>'
        f"{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def viewer_block(materials: Sequence[tuple[str, Material]]) -> str:
    """For a fit report: the swatch strip of the materials and the viewer of them."""
    return (
        f'{VIEWER_CSS}\n<section id="colour"><h2>Multi-angle colour (ASTM E2194)</h2>\n'
        "<p>Radiance factor β = π fr at each geometry as a colour patch (linear sRGB, clipped) "
        f"and its L*, a*, b*.</p>\n{swatch_strip(materials)}</section>\n"
        + viewer_section(materials, "Interactive viewer: the fits side by side")
    )
