"""The export's data is the table the material was fitted to, found from the material file,
never an unrelated table of the same name in the working folder (a QC walk-through found it)."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from gonio.export.targets import source_table
from gonio.fit import fit
from gonio.material import Material, load_material, sample_material
from gonio.samples import read_table

GGX = {"kd": [0.15, 0.25, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.2, "eta": 1.5}
QUICK = {"population": 8, "max_generations": 2, "stall_generations": 2, "uncertainty": False}


def _data(seed: int):
    return sample_material(
        Material("ggx", GGX), theta_i=(10.0, 50.0), step=3.0, noise=0.03, seed=seed
    )


def _fitted(folder: Path) -> Path:
    folder.mkdir()
    _data(5).write(folder / "gold.csv")
    mat = fit(folder / "gold.csv", "ggx", optimizer="nelder-mead", seed=1, **QUICK).material
    return mat.save(folder / "gold-ggx.json")


def _is_the_data(table, path: Path) -> bool:
    data = read_table(path)
    return len(table) == len(data) and np.array_equal(table.rgb, data.rgb)


def test_fit_records_where_its_data_is_and_what_it_holds(tmp_path: Path) -> None:
    mat = load_material(_fitted(tmp_path / "a"))
    assert Path(mat.provenance["data"]) == (tmp_path / "a" / "gold.csv").resolve()
    assert len(mat.provenance["data_digest"]) == 16
    assert _is_the_data(source_table(mat), tmp_path / "a" / "gold.csv")


def test_the_data_is_found_beside_a_moved_material_and_not_in_the_working_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    _fitted(tmp_path / "a")
    shutil.move(tmp_path / "a", tmp_path / "b")  # the recorded absolute path is gone
    other = tmp_path / "elsewhere"
    other.mkdir()
    _data(9).write(other / "gold.csv")  # an unrelated table of the same name
    monkeypatch.chdir(other)
    mat = load_material(Path("..") / "b" / "gold-ggx.json")
    with caplog.at_level(logging.WARNING, logger="gonio"):
        table = source_table(mat)
    assert _is_the_data(table, tmp_path / "b" / "gold.csv")
    assert not _is_the_data(table, other / "gold.csv")
    assert "not found" not in caplog.text


def test_a_relative_path_starts_at_the_material_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Materials written before the digest: a bare "gold.csv" is the material folder's."""
    (tmp_path / "a").mkdir()
    _data(5).write(tmp_path / "a" / "gold.csv")
    Material("ggx", GGX, provenance={"data": "gold.csv"}).save(tmp_path / "a" / "m.json")
    (tmp_path / "cwd").mkdir()
    _data(9).write(tmp_path / "cwd" / "gold.csv")
    monkeypatch.chdir(tmp_path / "cwd")
    table = source_table(load_material(tmp_path / "a" / "m.json"))
    assert _is_the_data(table, tmp_path / "a" / "gold.csv")


def test_changed_or_missing_data_is_said_and_not_used(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = _fitted(tmp_path / "a")
    _data(9).write(tmp_path / "a" / "gold.csv")  # other numbers under the recorded name
    with caplog.at_level(logging.WARNING, logger="gonio"):
        table = source_table(load_material(path))
    assert "holds other numbers than the table it was fitted to" in caplog.text
    assert not _is_the_data(table, tmp_path / "a" / "gold.csv")
    assert len(table) > 2 * len(_data(5))  # the material's own dense samples
    (tmp_path / "a" / "gold.csv").unlink()
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="gonio"):
        source_table(load_material(path))
    assert "its data table" in caplog.text and "is not found" in caplog.text


def test_a_colour_table_fit_records_its_data_and_export_fits_to_it(tmp_path: Path) -> None:
    """A colour-table fit (``abc_table*``: the base fit, then variable projection) wrote no
    ``data``/``data_digest``, so ``gonio export`` of it fitted the targets to samples of the
    fit instead of the measured table every other fit's export uses."""
    _data(5).write(tmp_path / "gold.csv")
    mat = fit(tmp_path / "gold.csv", "abc_table", seed=1, **QUICK).material
    prov = mat.provenance
    assert prov["data"] == str((tmp_path / "gold.csv").resolve())
    assert prov["data_digest"] and prov["metric"] == "m2" and prov["optimizer"] == "varpro"
    back = load_material(mat.save(tmp_path / "gold-table.json"))
    assert _is_the_data(source_table(back), tmp_path / "gold.csv")
