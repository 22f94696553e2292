"""Benchmark (fidelity): gonio's OpenPBR model against MaterialX's own OpenPBR shader code.

gonio fits and scores an OpenPBR export as its model ``openpbr_surface``
(:mod:`gonio.export.openpbr_brdf`). This measures it, and the glTF BRDF of the same parameters
(the proxy used before), against an implementation gonio did not write: MaterialX's ESSL
shader generator emits ``open_pbr_surface`` (no environment light, one directional light of
intensity 1), headless Chromium runs it on a flat patch (normal +z) into a float target at
random directions, and ``fr = output / cos(theta_i)``.

Prints, per parameter set and model, the ratio gonio / MaterialX of fr (median, 5th and 95th
percentile) and writes ``benchmarks/results/bench_openpbr_reference.json``. The first set also
compares with ``base_color / pi``: with ``specular_weight = 0`` and ``base_diffuse_roughness =
0`` OpenPBR's base would be Lambertian but for the albedo scaling's ``F90 = 1`` term.
The pass/fail version is ``tests/export/test_openpbr_materialx.py`` (which uses :func:`run`).

Usage: ``python benchmarks/bench_openpbr_reference.py`` (needs chromium).
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from gonio.export.brdfs import TARGET_MODELS
from gonio.export.openpbr import to_gltf_params, to_openpbr_params

sys.path.insert(0, str(Path(__file__).parent))
from record import write_result


def generate(inputs: dict) -> tuple[str, str, dict]:
    """ESSL vertex and pixel code of ``open_pbr_surface`` and its public uniforms' values."""
    import MaterialX as mx
    import MaterialX.PyMaterialXGenGlsl as gg
    import MaterialX.PyMaterialXGenShader as gs

    doc = mx.createDocument()
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    doc.importLibrary(lib)
    n = doc.addNode("open_pbr_surface", "s", "surfaceshader")
    doc.addMaterialNode("m", n)
    g = gg.EsslShaderGenerator.create()
    ctx = gs.GenContext(g)
    ctx.registerSourceCodeSearchPath(mx.getDefaultDataSearchPath())
    o = ctx.getOptions()
    o.hwSpecularEnvironmentMethod = gs.SPECULAR_ENVIRONMENT_NONE
    o.hwMaxActiveLightSources = 1
    o.hwShadowMap = False
    o.hwAmbientOcclusion = False
    gs.HwShaderGenerator.bindLightShader(doc.getNodeDef("ND_directional_light"), 1, ctx)
    sh = g.generate("s", n, ctx)
    b = sh.getStage("pixel").getUniformBlock("PublicUniforms")
    uni = {}
    for i in range(b.size()):
        v = b[i]
        name = v.getVariable()
        t = v.getType().getName()
        val = inputs.get(name)
        if val is None:
            s = v.getValue().getValueString()
            val = (
                [float(x) for x in s.split(",")]
                if t == "color3"
                else (s == "true" if t == "boolean" else float(s))
            )
        uni[name] = [t, val]
    return sh.getSourceCode("vertex"), sh.getSourceCode("pixel"), uni


JS = Path(__file__).with_name("openpbr_reference.js")
FIX = "uniform bool u_refractionTwoSided;"


def run(sets: list[dict], dirs: np.ndarray, tmp: str) -> dict:
    """fr cos of each parameter set at each ``dirs`` row ``(l, v)``, from MaterialX's ESSL."""
    vs, ps, _ = generate({})
    if "uniform bool u_refractionTwoSided" not in ps:  # MaterialX 1.39 ESSL: used, not declared
        ps = ps.replace("precision highp float;", "precision highp float;\n" + FIX, 1)
    uni = [generate(s)[2] for s in sets]
    data = json.dumps({"vs": vs, "ps": ps, "sets": uni, "dirs": np.asarray(dirs).tolist()})
    page = Path(tmp) / "h.html"
    page.write_text(
        '<!DOCTYPE html><html><body><script type="application/json" id="d">'
        + data.replace("</", "<\\/")
        + f"</script><script>{JS.read_text()}</script></body></html>"
    )
    cmd = [str(shutil.which("chromium")), "--headless", "--no-sandbox", "--disable-gpu",
           f"--user-data-dir={tmp}/prof", "--dump-dom", page.as_uri()]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    m = re.search(r'data-out="([^"]*)"', r.stdout)
    if not m:
        return {"error": r.stderr[-2000:]}
    return json.loads(html.unescape(m.group(1)))


SETS = {
    "lambert check (specular_weight 0)": {
        "base_color": [0.2, 0.4, 0.6],
        "specular_weight": 0.0,
        "base_diffuse_roughness": 0.0,
    },
    "dielectric, roughness 0.4": {"base_color": [0.2, 0.4, 0.6], "specular_roughness": 0.4},
    "dielectric, roughness 0.15, ior 1.7": {
        "base_color": [0.5, 0.2, 0.1],
        "specular_roughness": 0.15,
        "specular_ior": 1.7,
    },
    "metal, roughness 0.3": {
        "base_color": [0.9, 0.6, 0.3],
        "base_metalness": 1.0,
        "specular_roughness": 0.3,
    },
    "half metal, specular 0.5": {
        "base_color": [0.3, 0.5, 0.3],
        "base_metalness": 0.5,
        "specular_weight": 0.5,
        "specular_roughness": 0.5,
    },
}
DEFAULTS = {
    "base_weight": 1.0,
    "base_color": [0.8, 0.8, 0.8],
    "base_metalness": 0.0,
    "specular_weight": 1.0,
    "specular_color": [1.0, 1.0, 1.0],
    "specular_roughness": 0.3,
    "specular_ior": 1.5,
}


def main() -> int:
    if shutil.which("chromium") is None:
        print("skipped: needs Debian chromium (scripts/setup.sh installs it)")
        return 0
    rng = np.random.default_rng(1)
    d = rng.normal(size=(2, 200, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.1
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    with tempfile.TemporaryDirectory() as tmp:
        o = run(list(SETS.values()), np.hstack([d[0], d[1]]), tmp)
    if "error" in o:
        print(o["error"][:2000])
        return 1
    fr_mx = np.array(o["sets"]) / d[0][None, :, 2:3]
    rows = []
    head = f"{'parameters':40s} {'model':16s} {'median':>8s} {'p5':>8s} {'p95':>8s}"
    print(head + "  (gonio / MaterialX fr)")
    for k, (name, inputs) in enumerate(SETS.items()):
        full = {**DEFAULTS, **inputs}
        refs = {
            "openpbr_surface": TARGET_MODELS["openpbr_surface"].evaluate(
                d[0], d[1], to_openpbr_params(full)
            ),
            "gltf_pbr": TARGET_MODELS["gltf_pbr"].evaluate(d[0], d[1], to_gltf_params(full)),
        }
        if k == 0:
            refs["lambert"] = np.broadcast_to(np.array(full["base_color"]) / np.pi, fr_mx[k].shape)
        for model, ref in refs.items():
            ratio = (ref / np.maximum(fr_mx[k], 1e-12)).ravel()
            med, p5, p95 = np.median(ratio), np.percentile(ratio, 5), np.percentile(ratio, 95)
            print(f"{name:40s} {model:16s} {med:8.3f} {p5:8.3f} {p95:8.3f}")
            rows.append(
                {"set": name, "model": model, "inputs": full, "median": med, "p5": p5, "p95": p95}
            )
    write_result("bench_openpbr_reference", {"benchmark": "openpbr_reference", "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
