"""The export report's WebGL viewer: its GLSL against the numpy models, and a real browser.

Headless Chromium (software WebGL2) loads the page; the test reads the canvas back and
compares pixels at known directions with Eq. V1 of :mod:`gonio.report.viewer` evaluated by
the numpy model, within 8-bit tolerance.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pytest

from gonio.color import color_space
from gonio.export.brdfs import TARGET_MODELS
from gonio.export.targets import export_to
from gonio.material import Material, sample_material
from gonio.models import get_model
from gonio.render.glsl import evaluate_glsl
from gonio.report.export_page import write_export_report
from gonio.report.viewer import VIEWER_GAIN, VIEWER_SIZE, panel_spec, srgb8, viewer_glsl

from .test_report_chromium import CHROMIUM, chromium
from .test_report_html import parse

GGX = {"kd": [0.15, 0.25, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.2, "eta": 1.5}
GLTF = {
    "base_color": [0.7, 0.3, 0.1],
    "metallic": 0.6,
    "roughness": 0.45,
    "ior": 1.7,
    "specular": 0.8,
    "specular_color": [1.0, 1.4, 0.6],
}
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium is not installed")


def _directions(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    d = np.random.default_rng(seed).normal(size=(2, n, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.05
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return d[0], d[1]


USD = {"diffuse_color": [0.9, 0.6, 0.2], "metallic": 0.4, "roughness": 0.25, "ior": 1.8,
       "clearcoat": 0.6, "clearcoat_roughness": 0.15}  # fmt: skip
USD_SPECULAR = {"diffuse_color": [0.1, 0.4, 0.6], "specular_color": [0.8, 0.5, 0.1],
                "roughness": 0.25, "ior": 1.6, "clearcoat": 0.5,
                "clearcoat_roughness": 0.15}  # fmt: skip
BLEND = {"kd": [0.1, 0.2, 0.3], "ks": [0.8, 0.6, 0.9], "alpha": 0.15, "eta": 1.3, "k": 2.1}


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("gltf_pbr", {**GLTF, "metallic": 0.0}),
        ("gltf_pbr", GLTF),
        ("gltf_pbr", {**GLTF, "metallic": 1.0}),
        ("mitsuba_blend", BLEND),
        ("mitsuba_blend", {**BLEND, "k": 0.0}),
        ("usd_preview", USD),
        ("usd_preview", {**USD, "metallic": 0.0, "clearcoat": 0.0}),
        ("usd_preview_specular", USD_SPECULAR),
        ("usd_preview_specular", {**USD_SPECULAR, "clearcoat": 0.0}),
    ],
)
def test_target_glsl_equals_the_numpy_target_model(name: str, params: dict) -> None:
    model = TARGET_MODELS[name]
    wi, wo = _directions(300, 4)
    uniforms = dict(zip(model.flat_names(), model.pack(params), strict=True))
    got = evaluate_glsl(viewer_glsl(name), uniforms, wi, wo)
    ref = model.evaluate(wi, wo, params)
    assert ref.max() > 1.0  # the specular peak is probed
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-14)


def test_srgb8_is_iec_61966_2_1() -> None:
    import colour

    x = np.linspace(-0.1, 1.2, 301)
    ref = np.round(255 * colour.cctf_encoding(np.clip(x, 0, 1), "sRGB")).astype(int)
    assert np.array_equal(srgb8(x), ref)


def test_panels_are_formulas_or_tables() -> None:
    from gonio.material import load_material

    g = panel_spec("g", Material(get_model("ggx"), GGX))
    assert g["names"][0] == "kd_r" and g["table"] is None
    n = panel_spec("n", load_material("nbrdf:pearl-paint"))
    assert n["table"]["shape"] == [32, 32, 16] and n["names"] == []
    assert "tabulated" in n["label"]
    # camera RGB without a characterisation has no colour: no panel
    assert panel_spec("c", Material(get_model("ggx"), GGX, channels="camera_rgb")) is None


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Material]]:
    out = tmp_path_factory.mktemp("export")
    src = Material(get_model("ggx"), GGX, name="ggx-paint", channels="srgb_linear")
    table = sample_material(src, theta_i=(10.0, 50.0), step=3.0)
    results = [
        export_to(src, t, out / f"x-{t}{s}", table=table, scene={"size": 16, "spp": 4})
        for t, s in (("gltf", ".gltf"), ("mitsuba-native", ".xml"), ("mitsuba", ".xml"))
    ]
    return write_export_report(src, results, out), [src, results[0].material, results[1].material]


def test_the_page_holds_the_fidelity_table_and_swatches(page: tuple) -> None:
    path, _ = page
    text = path.read_text()
    for word in ("45as-15", "45as110", "ΔE00", "no colour shift", "source M2", "swatch"):
        assert word in text
    assert "http://" not in text and "https://" not in text  # offline, no CDN
    assert text.count("<canvas") == 0  # canvases are made by the script
    assert "Not shown" not in text  # the source and both fits have GLSL
    parsed = parse(path)  # well-formed: every tag closed, no repeated attribute
    assert parsed.errors == [] and parsed.stack == []
    assert parsed.external == ["script", "script"]  # the JSON data and the viewer, both inline


PROBE = """<script>
window.addEventListener("load", function () {
  var r = document.getElementById("gonio-viewer"), o = {state: r.getAttribute("data-state"),
    error: r.getAttribute("data-error"),
    fallback: document.getElementById("gonio-viewer-fallback").hidden};
  if (window.gonioViewer && o.state === "ready") {
    gonioViewer.setLight(%s);
    o.pixels = gonioViewer.panels.map(function (p) { return p.pixels(); });
    o.readouts = gonioViewer.panels.map(function (p) { return p.readout.textContent; });
  }
  document.body.setAttribute("data-probe", JSON.stringify(o));
});
</script>"""
LIGHT = [0.48, 0.36, 0.8]


def _probe(tmp: Path, page: Path, *flags: str) -> dict:
    probe = page.with_name("probe.html")
    probe.write_text(page.read_text().replace("</body>", PROBE % json.dumps(LIGHT) + "</body>"))
    res = chromium(tmp, *flags, "--dump-dom", probe.as_uri())
    assert res.returncode == 0, res.stderr[-2000:]
    m = re.search(r'data-probe="([^"]*)"', res.stdout)
    assert m, "the page did not finish loading"
    return json.loads(html.unescape(m.group(1)))


def _expected_pixels(material: Material, ij: np.ndarray, fr_of=None) -> np.ndarray:
    """Eq. V1 with the numpy model at pixel centres ``ij`` (column, row from the bottom)."""
    s = VIEWER_SIZE
    p = (ij + 0.5) / s * 2.0 - 1.0
    n = np.column_stack([p, np.sqrt(1.0 - (p**2).sum(axis=1))])
    x = np.array([1.0, 0.0, 0.0]) - n * n[:, :1]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(n, x)
    light = np.array(LIGHT) / np.linalg.norm(LIGHT)
    frame = np.stack([x, y, n], axis=1)  # rows: X, Y, N
    wi = frame @ light
    wo = frame @ np.array([0.0, 0.0, 1.0])
    fr = material.evaluate(wi, wo) if fr_of is None else fr_of(wi, wo)
    to_srgb = np.array(panel_spec("", material)["to_srgb"]).reshape(3, 3)
    return srgb8((fr * np.maximum(wi[:, 2:3], 0.0) * VIEWER_GAIN) @ to_srgb.T)


@needs_chromium
def test_chromium_draws_the_numpy_model(tmp_path: Path, page: tuple) -> None:
    path, materials = page
    o = _probe(tmp_path, path)
    assert o["state"] == "ready", o
    assert o["fallback"] is True  # the no-WebGL note is hidden once the viewer runs
    assert len(o["pixels"]) == 3  # the source, its glTF and Mitsuba-native fits side by side
    g = np.arange(20, VIEWER_SIZE - 20, 19)
    ij = np.array([(i, j) for i in g for j in g])
    ij = ij[(((ij + 0.5) / VIEWER_SIZE * 2 - 1) ** 2).sum(axis=1) < 0.9]
    for material, pixels in zip(materials, o["pixels"], strict=True):
        img = np.array(pixels).reshape(VIEWER_SIZE, VIEWER_SIZE, 4)
        assert (img[..., :3].sum(axis=2) > 0).mean() > 0.5  # not blank: the lit sphere
        got = img[ij[:, 1], ij[:, 0], :3]
        want = _expected_pixels(material, ij)
        assert want.max() > 100 and want.min() < 60  # highlights and shade are probed
        assert np.abs(got - want).max() <= 2, np.abs(got - want).max()
    # the comparison sees a 10 % change in roughness
    src = materials[0]
    other = Material(src.model, {**src.params, "alpha": 0.22}, channels=src.channels)
    got = np.array(o["pixels"][0]).reshape(VIEWER_SIZE, VIEWER_SIZE, 4)[ij[:, 1], ij[:, 0], :3]
    assert np.abs(got - _expected_pixels(other, ij)).max() > 4


@needs_chromium
def test_chromium_readout_is_fr_and_cielab(tmp_path: Path, page: tuple) -> None:
    path, materials = page
    o = _probe(tmp_path, path)
    ti, to = np.radians(45.0), np.radians(30.0)  # the sliders' start
    wi = np.array([[np.sin(ti), 0.0, np.cos(ti)]])
    wo = np.array([[-np.sin(to), 0.0, np.cos(to)]])
    space = color_space("srgb_linear")
    for material, text in zip(materials, o["readouts"], strict=True):
        nums = [float(v) for v in re.findall(r"-?\d+\.\d+", text)]
        fr = material.evaluate(wi, wo)[0]
        np.testing.assert_allclose(nums[:3], fr, rtol=2e-3)  # printed to 4 digits
        np.testing.assert_allclose(nums[3:6], space.to_lab(np.pi * fr), atol=0.06)


@needs_chromium
def test_without_webgl_the_page_says_so_and_prints(tmp_path: Path, page: tuple) -> None:
    path, _ = page
    o = _probe(tmp_path, path, "--disable-3d-apis")
    assert o["state"] == "no-webgl" and o["fallback"] is False, o
    pdf = tmp_path / "page.pdf"
    res = chromium(tmp_path, "--disable-3d-apis", f"--print-to-pdf={pdf}", path.as_uri())
    assert res.returncode == 0 and pdf.read_bytes()[:5] == b"%PDF-", res.stderr[-2000:]
    assert pdf.stat().st_size > 20_000  # tables and swatches, not an empty page


@needs_chromium
def test_fit_report_with_viewer_draws_the_abc_fit(tmp_path: Path, bmp, cylinder_table) -> None:
    from gonio.report.html import write_report

    plain = write_report([bmp], cylinder_table, tmp_path / "plain").read_text()
    assert "<script" not in plain  # without --viewer the report stays script-free
    path = write_report([bmp], cylinder_table, tmp_path / "rep", viewer=True)
    text = path.read_text()
    assert "Multi-angle colour" in text and "45as110" in text and "https://" not in text
    o = _probe(tmp_path, path)
    assert o["state"] == "ready" and len(o["pixels"]) == 1, o
    g = np.arange(24, VIEWER_SIZE - 24, 24)
    ij = np.array([(i, j) for i in g for j in g])
    ij = ij[(((ij + 0.5) / VIEWER_SIZE * 2 - 1) ** 2).sum(axis=1) < 0.9]
    img = np.array(o["pixels"][0]).reshape(VIEWER_SIZE, VIEWER_SIZE, 4)
    want = _expected_pixels(bmp, ij)
    assert want.max() > 100
    assert np.abs(img[ij[:, 1], ij[:, 0], :3] - want).max() <= 2


def test_tabulated_lookup_is_the_table_and_close_to_the_material() -> None:
    from gonio.material import load_material
    from gonio.report.tabulated import lookup, table_error, tabulate

    pearl = load_material("nbrdf:pearl-paint")
    tab = tabulate(pearl)
    # at a cell centre (phi_h = 0 there) the lookup returns the stored value
    from gonio.directions import vectors_from_half_diff

    th, td, pd = ((3 + 0.5) / 32) ** 2 * np.pi / 2, (5 + 0.5) / 32 * np.pi / 2, 2.5 / 16 * np.pi
    wi, wo = vectors_from_half_diff(th, 0.0, td, pd)
    np.testing.assert_allclose(lookup(tab, wi[None], wo[None])[0], tab[2, 5, 3], rtol=1e-6)
    err = table_error(pearl, tab)
    print(f"\npearl-paint: median relative error of the viewer's table {err:.4f}")
    assert err < 0.02  # measured 0.004 (median relative, fr cos)
    for name in ("spectralon", "blue-metallic-paint"):  # measured 0.007 and 0.014 (docs/export.md)
        other = load_material(f"nbrdf:{name}")
        err = table_error(other, tabulate(other))
        print(f"\n{name}: median relative error of the viewer's table {err:.4f}")
        assert err < 0.02, (name, err)


@needs_chromium
def test_chromium_draws_a_neural_brdf_from_its_table(tmp_path: Path) -> None:
    from gonio.material import load_material
    from gonio.report.page import document
    from gonio.report.tabulated import lookup, tabulate
    from gonio.report.viewer import viewer_section

    pearl = load_material("nbrdf:pearl-paint")
    path = tmp_path / "index.html"
    path.write_text(document("t", viewer_section([("pearl", pearl)])))
    o = _probe(tmp_path, path)
    assert o["state"] == "ready" and len(o["pixels"]) == 1, o
    assert "tabulated" in path.read_text()
    g = np.arange(24, VIEWER_SIZE - 24, 24)
    ij = np.array([(i, j) for i in g for j in g])
    ij = ij[(((ij + 0.5) / VIEWER_SIZE * 2 - 1) ** 2).sum(axis=1) < 0.9]
    img = np.array(o["pixels"][0]).reshape(VIEWER_SIZE, VIEWER_SIZE, 4)[ij[:, 1], ij[:, 0], :3]
    tab = tabulate(pearl)
    want = _expected_pixels(pearl, ij, lambda wi, wo: lookup(tab, wi, wo))
    assert want.max() > 100
    assert np.abs(img - want).max() <= 2, np.abs(img - want).max()
    # and the picture is the measured material's, not only the table's
    exact = _expected_pixels(pearl, ij)
    assert np.median(np.abs(img - exact)) <= 2


def test_cli_report_viewer_flag(tmp_path: Path, bmp, cylinder_table) -> None:
    from typer.testing import CliRunner

    from gonio.cli.main import app

    mat, table = bmp.save(tmp_path / "bmp.json"), tmp_path / "t.csv"
    cylinder_table.write(table)
    args = ["report", str(mat), str(table), "--no-render"]
    res = CliRunner().invoke(app, [*args, "-o", str(tmp_path / "a"), "--viewer"])
    assert res.exit_code == 0, res.output
    assert 'id="gonio-viewer-data"' in (tmp_path / "a" / "index.html").read_text()
    res = CliRunner().invoke(app, [*args, "-o", str(tmp_path / "b")])
    assert res.exit_code == 0 and "<script" not in (tmp_path / "b" / "index.html").read_text()
