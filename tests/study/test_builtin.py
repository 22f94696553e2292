"""The built-in study: the paper's structure, and its generated inputs checked independently."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from gonio.material import load_material
from gonio.sources.merl import cell_centre_vectors, read_merl
from gonio.sources.spectral import read_spectral_table
from gonio.study.demo import BUILTIN_DIR, builtin_study, demo_study


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("builtin")
    return out, builtin_study(out)


def test_builtin_study_has_the_papers_structure(built) -> None:
    _, study = built
    combos = Counter((f.sample, f.model, f.optimizer) for f in study.fits)
    # the subset table: ABC + GA, {M1, M2} x {theta_L 0, {0, -40}, all, GCMS}, per print sample
    for s in ("gold", "blue-green"):
        assert combos[(s, "abc", "ga")] == 8
        assert {(f.metric, f.subset) for f in study.fits if f.sample == s and f.model == "abc"} == {
            (m, sub) for m in ("m1", "m2") for sub in ("theta0", "theta0-40", "all", "gcms")
        }
        assert combos[(s, "lafortune", "nelder-mead")] == 1  # Lafortune (NM, M1) against ABC
    # blue metallic paint: in-plane against full BRDF, judged on the full BRDF
    assert {(f.metric, f.subset) for f in study.fits if f.sample == "bmp"} == {
        (m, sub) for m in ("m1", "m2") for sub in ("in-plane", "full")
    }
    assert study.samples["bmp"].evaluate == "full"
    assert study.subsets["theta0-40"].theta_l == (0.0, -40.0)
    # the goniochromatic part: every new model, M2 + hybrid, on the same captures
    gonio = {"abc_rgb", "ggx_rgb", "thin_film", "ggx_table", "ggx_table2", "ggx_table2f"}
    assert {
        (f.sample, f.model, f.metric, f.subset, f.optimizer) for f in study.fits if f.model in gonio
    } == {(s, m, "m2", "all", "hybrid") for s in ("gold", "blue-green") for m in gonio}
    assert len(study.fits) == 22 + 12  # the paper's part unchanged, plus the new part


def test_demo_fits_the_goniochromatic_models(tmp_path: Path) -> None:
    study = demo_study(tmp_path)
    combos = {(f.sample, f.model, f.metric) for f in study.fits}
    for s in ("gold", "blue-green"):
        for m in ("abc", "lafortune"):
            assert {(s, m, "m1"), (s, m, "m2")} <= combos
        for m in ("abc_rgb", "thin_film", "ggx_table2", "ggx_table2f"):  # per-channel, film, tables
            assert (s, m, "m2") in combos
    assert len(study.fits) == 16


def test_generated_merl_file_is_the_neural_brdf(built) -> None:
    out, _ = built
    path = out / "inputs" / "blue-metallic-paint.binary"
    assert path.stat().st_size == 12 + 3 * 90 * 90 * 180 * 8
    assert not list(BUILTIN_DIR.glob("*.binary")), "the MERL file is never shipped"
    merl = read_merl(path)
    rng = np.random.default_rng(3)
    i, j, k = rng.integers(0, 90, 200), rng.integers(0, 90, 200), rng.integers(0, 180, 200)
    wi, wo = cell_centre_vectors(i, j, k)
    up = (wi[:, 2] > 0.05) & (wo[:, 2] > 0.05)
    expected = load_material("nbrdf:blue-metallic-paint").evaluate(wi[up], wo[up])
    got = merl.fr[:, i[up], j[up], k[up]].T
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9)


def test_generated_gcms_spectra_give_back_the_materials_rgb(built) -> None:
    out, _ = built
    for sample, material in (("gold", "gold.json"), ("blue-green", "blue-green.json")):
        # linear sRGB, as the materials and the built-in rig declare (study.toml: space "srgb")
        table = read_spectral_table(out / "inputs" / f"{sample}-gcms.npz").to_rgb(space="srgb")
        truth = load_material(BUILTIN_DIR / material).evaluate(table.wi, table.wo)
        ratio = table.rgb / np.maximum(truth, 1e-12)
        assert np.median(np.abs(ratio - 1)) < 0.02  # 1 % noise, spectral upsampling
        assert 500 < len(table) < 1200  # the GCMS grid: +-80 deg in 5 deg steps, no retro


def test_inputs_are_made_once(built) -> None:
    out, _ = built
    before = {p.name: p.stat().st_mtime_ns for p in (out / "inputs").iterdir()}
    builtin_study(out)
    demo_study(out)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "inputs").iterdir()} == before
