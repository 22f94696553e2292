"""`gonio render` and `gonio export` through the real typer app, good and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app

from .conftest import material

runner = CliRunner()


@pytest.fixture
def abc(tmp_path: Path) -> Path:
    return material("abc").save(tmp_path / "abc.json")


@pytest.fixture
def ggx(tmp_path: Path) -> Path:
    return material("ggx").save(tmp_path / "ggx.json")


def test_render_two_materials_to_a_labelled_png(tmp_path: Path, abc: Path, ggx: Path) -> None:
    out = tmp_path / "grid.png"
    args = ["render", str(abc), str(ggx), "-o", str(out), "--spp", "2", "--size", "32", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    from PIL import Image

    img = np.asarray(Image.open(out))
    assert img.shape[1] == 2 * 32 + 4 and img.shape[0] > 32  # two tiles + a label band
    info = json.loads(res.stdout)
    assert info["tiles"] == ["test-abc", "test-ggx"] and info["scene"] == "sphere"


def test_render_exr_and_neural_spec(tmp_path: Path, abc: Path) -> None:
    out = tmp_path / "x.exr"
    args = ["render", str(abc), "nbrdf:pearl-paint", "-o", str(out), "--spp", "1", "--size", "16"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--scene", "moon"], "unknown scene 'moon'"),
        (["--size", "8"], "--size 8 is out of range"),
        (["--spp", "0"], "--spp 0 is out of range"),
    ],
)
def test_render_bad_options(tmp_path: Path, abc: Path, extra: list[str], message: str) -> None:
    out = tmp_path / "o.png"
    res = runner.invoke(app, ["render", str(abc), "-o", str(out), *extra])
    assert res.exit_code == 2
    assert message in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_render_bad_paths_and_materials(tmp_path: Path, abc: Path) -> None:
    res = runner.invoke(app, ["render", str(abc), "-o", str(tmp_path / "no" / "o.png")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(app, ["render", str(abc), "-o", str(tmp_path / "o.jpg")])
    assert res.exit_code == 2 and ".png or .exr" in res.output
    bad = tmp_path / "bad.json"
    d = json.loads(abc.read_text())
    d["model"] = "phong"
    bad.write_text(json.dumps(d))
    res = runner.invoke(app, ["render", str(bad), "-o", str(tmp_path / "o.png")])
    assert res.exit_code == 2 and "unknown model 'phong'" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["abc.json", "bad.json"]


def test_export_cli(tmp_path: Path, abc: Path) -> None:
    for suffix in (".xml", ".py", ".brdf"):
        out = tmp_path / f"e{suffix}"
        res = runner.invoke(app, ["export", str(abc), "-o", str(out), "--size", "16"])
        assert res.exit_code == 0, res.output
        assert out.stat().st_size > 0
    res = runner.invoke(app, ["export", "nbrdf:pearl-paint", "-o", str(tmp_path / "n.brdf")])
    assert res.exit_code == 2 and "cannot hold nbrdf:pearl-paint: a neural BRDF" in res.output
    assert not (tmp_path / "n.brdf").exists()
    res = runner.invoke(app, ["export", str(abc), "-o", str(tmp_path / "e.txt")])
    assert res.exit_code == 2
