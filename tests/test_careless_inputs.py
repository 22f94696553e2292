"""Careless but valid inputs give the right numbers (issue 16, "wrong numbers with exit 0").

The other side of ``test_hostile_corpus.py``: what must be *accepted* is read correctly, checked
against an independent value (the 16-bit reading of the same photographs, a closed form).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.data import published_fit
from gonio.material import Material, sample_material
from gonio.measure.extract import measure_rig
from gonio.measure.images import read_image
from gonio.measure.rig import load_rig
from gonio.models import get_model
from gonio.samples import read_table
from hostile_setups import CAPTURE, RIG_HEAD, measure_files

runner = CliRunner()
MAT = Material(get_model("abc"), published_fit("abc", "blue-metallic-paint"), name="bmp")


@pytest.fixture(scope="module")
def photos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("photos")
    measure_files(d)
    return d


def _measure(d: Path, sample: str, white: str) -> np.ndarray:
    cap = CAPTURE.replace('"s.tiff"', f'"{sample}"').replace('"w.tiff"', f'"{white}"')
    (d / "r.toml").write_text(RIG_HEAD + cap)
    return measure_rig(load_rig(d / "r.toml")).table.rgb


def test_format_comes_from_content_not_name(photos: Path) -> None:
    shutil.copy(photos / "s.tiff", photos / "photo")  # 16-bit TIFF, no extension
    shutil.copy(photos / "w.tiff", photos / "white.png")  # 16-bit TIFF, misnamed
    for name in ("photo", "white.png"):
        img = read_image(photos / name)
        assert img.data.dtype == np.uint16 and img.saturation == 65535
    ref = _measure(photos, "s.tiff", "w.tiff")
    np.testing.assert_array_equal(_measure(photos, "photo", "white.png"), ref)


def test_eight_bit_photographs_agree_with_sixteen_bit(photos: Path) -> None:
    """Eq. 7 is a ratio: the same depth for sample and white gives the same fr (to 8-bit
    quantisation); only mixed depths were 257x off, and those are refused (corpus)."""
    import tifffile

    for name in ("s", "w"):
        data = tifffile.imread(photos / f"{name}.tiff")
        eight = np.round(data / 257.0).astype(np.uint8)
        tifffile.imwrite(photos / f"{name}8.tiff", eight, photometric="rgb")
    ref = _measure(photos, "s.tiff", "w.tiff")
    got = _measure(photos, "s8.tiff", "w8.tiff")
    assert got.shape == ref.shape, (got.shape, ref.shape)
    rel = np.abs(got / ref - 1)
    assert np.median(rel) < 0.02  # dim edge columns carry a few 8-bit counts only
    np.testing.assert_allclose(got.sum(axis=0), ref.sum(axis=0), rtol=0.01)


def test_measured_table_records_the_bit_depths(photos: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.csv"
    r = runner.invoke(app, ["measure", str(photos / "rig.toml"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    caps = read_table(out).meta["captures"]
    assert [c["bit_depth"] for c in caps] == [{"sample": "uint16", "white": "uint16"}]


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("space", ["camera", "xyz", "srgb"])
def test_gcms_with_few_wavelengths(n: int, space: str, tmp_path: Path) -> None:
    """A flat radiance factor beta is fr = beta / pi in every channel (the perfect diffuser
    is 1/pi), whatever the number of wavelengths (docs/gcms.md allows >= 2)."""
    wl = np.linspace(400.0, 700.0, n)
    head = "theta_i,theta_r," + ",".join(f"{w:g}" for w in wl)
    rows = [f"0,{tr}," + ",".join([str(b)] * n) for tr, b in ((10, 0.5), (30, 0.2))]
    (tmp_path / "e.csv").write_text("\n".join([head, *rows]) + "\n")
    for ill in ("A", "D65"):
        args = ["gcms", str(tmp_path / "e.csv"), "-o", str(tmp_path / "t.csv")]
        r = runner.invoke(app, [*args, "--space", space, "--illuminant", ill])
        assert r.exit_code == 0, r.output
        rgb = read_table(tmp_path / "t.csv").rgb
        expect = np.array([[0.5] * 3, [0.2] * 3]) / np.pi
        if space == "xyz":  # Y is the luminance factor; X, Z carry the white point
            np.testing.assert_allclose(rgb[:, 1], expect[:, 1], rtol=1e-9)
        else:
            np.testing.assert_allclose(rgb, expect, rtol=1e-9)


@pytest.mark.parametrize(
    "rows", [[0], [0, 5], [3] * 500], ids=["one-row", "two-rows", "one-row-500x"]
)
def test_degenerate_fits_warn(rows: list[int], caplog: pytest.LogCaptureFixture) -> None:
    from gonio.fit import fit

    table = sample_material(MAT, step=10.0).select(np.array(rows))
    with caplog.at_level(logging.WARNING, logger="gonio"):
        fit(table, "abc", population=8, max_generations=2, seed=0)
    assert any("under-determined" in r.getMessage() for r in caplog.records)


def test_a_full_table_does_not_warn(caplog: pytest.LogCaptureFixture) -> None:
    from gonio.fit import fit

    with caplog.at_level(logging.WARNING, logger="gonio"):
        fit(sample_material(MAT, step=10.0), "abc", population=8, max_generations=2, seed=0)
    assert not any("under-determined" in r.getMessage() for r in caplog.records)
