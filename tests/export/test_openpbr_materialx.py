"""gonio's OpenPBR model against MaterialX's own generated OpenPBR shader, run in Chromium.

MaterialX (an implementation gonio did not write) emits ESSL for ``open_pbr_surface`` with one
directional light; headless Chromium evaluates it at random directions on a flat patch
(harness: ``benchmarks/bench_openpbr_reference.py``). The ratio gonio / MaterialX of fr must
be 1 within the float32 and albedo-fit differences; the glTF proxy the export used before
fails the same bound (so the test can tell the two apart).
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest

from gonio.export.brdfs import TARGET_MODELS
from gonio.export.openpbr import to_gltf_params, to_openpbr_params

pytestmark = pytest.mark.skipif(
    shutil.which("chromium") is None,
    reason="Debian chromium is not installed (scripts/setup.sh installs it when run as root)",
)
BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_openpbr_reference.py"

SETS = {
    "tinted dielectric": {
        "base_color": [0.2, 0.4, 0.6],
        "specular_roughness": 0.25,
        "specular_ior": 1.7,
        "specular_color": [1.0, 0.8, 0.6],
    },
    "F82-tinted metal": {
        "base_color": [0.95, 0.7, 0.4],
        "base_metalness": 1.0,
        "specular_roughness": 0.35,
        "specular_color": [0.9, 0.5, 0.3],
    },
    "half metal, specular 0.5": {
        "base_color": [0.3, 0.5, 0.3],
        "base_metalness": 0.5,
        "specular_weight": 0.5,
        "specular_roughness": 0.5,
    },
}


def _harness():
    spec = importlib.util.spec_from_file_location("bench_openpbr_reference", BENCH)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_openpbr_model_matches_materialx_generated_shader(tmp_path: Path) -> None:
    bench = _harness()
    rng = np.random.default_rng(5)
    d = rng.normal(size=(2, 120, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.15
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    full = [{**bench.DEFAULTS, **s} for s in SETS.values()]
    out = bench.run(full, np.hstack([d[0], d[1]]), str(tmp_path))
    assert "error" not in out, out.get("error")
    fr_mx = np.array(out["sets"]) / d[0][None, :, 2:3]
    for k, name in enumerate(SETS):
        ours = TARGET_MODELS["openpbr_surface"].evaluate(d[0], d[1], to_openpbr_params(full[k]))
        ratio = (ours / fr_mx[k]).ravel()
        # measured (5 sets of the benchmark + these): median 0.999-1.001, p1-p99 0.98-1.03
        assert abs(np.median(ratio) - 1.0) < 0.005, name
        lo, hi = np.percentile(ratio, [1, 99])
        assert lo > 0.96 and hi < 1.04, (name, lo, hi)
    proxy = TARGET_MODELS["gltf_pbr"].evaluate(d[0], d[1], to_gltf_params(full[2]))
    assert np.median(proxy / fr_mx[2]) > 1.08  # the glTF proxy: +16 % in the benchmark


FILMS = {
    "film 1.6 on glass": {"specular_roughness": 0.3, "thin_film_thickness": 0.4,
                          "thin_film_ior": 1.6},
    "film 1.3 on glass": {"specular_roughness": 0.3, "thin_film_thickness": 0.3,
                          "thin_film_ior": 1.3},
    "film 2.2 on ior 1.8": {"specular_roughness": 0.5, "specular_ior": 1.8,
                            "thin_film_thickness": 0.25, "thin_film_ior": 2.2},
    "film 1.4 on a metal": {"base_color": [0.9, 0.6, 0.3], "base_metalness": 1.0,
                            "specular_roughness": 0.3, "thin_film_thickness": 0.3,
                            "thin_film_ior": 1.4},
}  # fmt: skip


def test_openpbr_thin_film_matches_materialx_generated_shader(tmp_path: Path) -> None:
    """``thin_film_*`` (`gonio.export.openpbr_film`) against MaterialX's own shader: the ratio
    of fr is 1 within the same bounds as the film-less model, near highlights too (a dark
    base, so the film's lobe carries the colour); the film-less model misses these sets."""
    from gonio.export.openpbr_film import OpenPBRFilm

    bench = _harness()
    rng = np.random.default_rng(7)
    d = rng.normal(size=(2, 200, 3))
    d[..., 2] = np.abs(d[..., 2]) + 0.05
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    full = [
        {**bench.DEFAULTS, "base_color": [0.05, 0.05, 0.05], "thin_film_weight": 1.0, **s}
        for s in FILMS.values()
    ]
    out = bench.run(full, np.hstack([d[0], d[1]]), str(tmp_path))
    assert "error" not in out, out.get("error")
    fr_mx = np.array(out["sets"]) / d[0][None, :, 2:3]
    for k, name in enumerate(FILMS):
        film = {key: v for key, v in full[k].items() if key.startswith("thin_film")}
        params = {**to_openpbr_params(full[k]), **film}
        ratio = (OpenPBRFilm().evaluate(d[0], d[1], params) / fr_mx[k]).ravel()
        assert abs(np.median(ratio) - 1.0) < 0.005, name
        lo, hi = np.percentile(ratio, [1, 99])
        assert lo > 0.96 and hi < 1.04, (name, lo, hi)
        bare = TARGET_MODELS["openpbr_surface"].evaluate(d[0], d[1], to_openpbr_params(full[k]))
        lo, hi = np.percentile(bare / fr_mx[k], [1, 99])
        assert lo < 0.96 or hi > 1.04, name  # the film is seen: the check can fail


def test_viewer_draws_the_openpbr_fit_like_the_numpy_model(tmp_path: Path) -> None:
    from gonio.export.targets import export_to
    from gonio.material import Material, sample_material
    from gonio.models import get_model
    from gonio.report.export_page import write_export_report
    from gonio.report.viewer import VIEWER_SIZE

    from ..report.test_viewer import GGX, _expected_pixels, _probe

    src = Material(get_model("ggx"), GGX, name="ggx-paint", channels="srgb_linear")
    table = sample_material(src, theta_i=(10.0, 50.0), step=3.0)
    res = export_to(src, "openpbr", tmp_path / "x.mtlx", table=table)
    assert res.material.model.name == "openpbr_surface"
    o = _probe(tmp_path, write_export_report(src, [res], tmp_path))
    assert o["state"] == "ready", o
    assert len(o["pixels"]) == 2  # the source and its OpenPBR fit
    g = np.arange(20, VIEWER_SIZE - 20, 19)
    ij = np.array([(i, j) for i in g for j in g])
    ij = ij[(((ij + 0.5) / VIEWER_SIZE * 2 - 1) ** 2).sum(axis=1) < 0.9]
    img = np.array(o["pixels"][1]).reshape(VIEWER_SIZE, VIEWER_SIZE, 4)
    got = img[ij[:, 1], ij[:, 0], :3]
    want = _expected_pixels(res.material, ij)
    assert want.max() > 100 and want.min() < 60  # highlights and shade are probed
    assert np.abs(got - want).max() <= 2, np.abs(got - want).max()
