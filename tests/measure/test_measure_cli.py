"""``gonio simulate`` and ``gonio measure``: round trip, plots, and bad input (exit code 2, one
line on stderr, no output file)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from measure_helpers import RIG_TEXT, capture_text, lambert_image
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.measure.images import write_tiff16
from gonio.measure.rig import Rig, load_rig
from gonio.samples import read_table

runner = CliRunner()
W, H = 600, 400


def _run(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def test_simulate_then_measure_round_trip(tmp_path: Path, write_rig) -> None:
    rig = write_rig(capture_text(-30.0, 0.0, sample="a.tiff", white="b.tiff"))
    mat = tmp_path / "plastic.json"
    mat.write_text(
        json.dumps(
            {
                "type": "roughplastic",
                "alpha": 0.2,
                "diffuse_reflectance": {"type": "rgb", "value": 0.4},
            }
        )
    )
    out = tmp_path / "sim"
    r = _run(
        "simulate",
        rig,
        "--material",
        mat,
        "-o",
        out,
        "--width",
        240,
        "--height",
        160,
        "--spp",
        4,
        "--noise",
        "--dark-offset",
        300,
    )
    assert r.exit_code == 0, r.output
    assert (out / "rig.toml").is_file() and (out / "capture_0.tiff").is_file()
    assert (out / "dark_0.tiff").is_file()
    table = tmp_path / "t.csv"
    plots = tmp_path / "plots"
    r = _run("measure", out / "rig.toml", "-o", table, "--plot", plots)
    assert r.exit_code == 0, r.output
    t = read_table(table)
    assert len(t) > 100 and np.all(t.theta_l == -30.0)
    assert t.meta["captures"][0]["cylinder"]["radius_error"] == pytest.approx(0, abs=0.01)
    pngs = sorted(p.name for p in plots.glob("*.png"))
    # numbered as messages number the capture ("capture 1 (theta_l -30)"), not 0-based
    assert pngs == ["curves_capture_1_theta_l_-30.png", "pixels_capture_1.png"]
    assert all((plots / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    r = _run("measure", out / "rig.toml", "-o", tmp_path / "t.npz", "--json")
    assert r.exit_code == 0
    assert json.loads(r.stdout)["captures"][0]["theta_l_deg"] == -30.0


def test_simulate_inline_mitsuba_dict(tmp_path: Path, write_rig) -> None:
    rig = write_rig(capture_text(0.0, 4.6, sample="a.tiff", white="b.tiff"))
    spec = '{"type": "roughconductor", "material": "Au", "alpha": 0.3}'
    r = _run(
        "simulate",
        rig,
        "-m",
        spec,
        "-o",
        tmp_path / "s",
        "--width",
        160,
        "--height",
        100,
        "--spp",
        2,
    )
    assert r.exit_code == 0, r.output
    assert load_rig(tmp_path / "s" / "rig.toml").captures[0].same_photo


def _write_lambert(tmp: Path, name: str, theta: float, phi: float, rho: float = 0.5) -> None:
    rig = Rig.paper()
    data = lambert_image(rig, theta, phi, W, H, [(0, H, rho)])
    write_tiff16(tmp / name, np.round(data).astype(np.uint16))


def _bad(tmp_path: Path, rig: Path, needle: str) -> None:
    out = tmp_path / "out.csv"
    r = _run("measure", rig, "-o", out)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not out.exists() and not list(tmp_path.glob(".out.csv*"))


def test_good_lambert_capture_measures(tmp_path: Path, write_rig) -> None:
    _write_lambert(tmp_path, "s.tiff", -20.0, 0.0, 0.3)
    _write_lambert(tmp_path, "w.tiff", -20.0, 0.0, 0.7866)
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="w.tiff"))
    r = _run("measure", rig, "-o", tmp_path / "t.csv")
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(read_table(tmp_path / "t.csv").rgb, 0.3 / math.pi, rtol=3e-3)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (("radius_mm = 56.0", "radius_mm = -56.0"), "radius_mm = -56 must be > 0"),
        (("fov_deg = 8.5", "fov_deg = 180.0"), "fov_deg = 180"),
        (("distance_mm = 1000.0\n", ""), "missing field [camera] distance_mm"),
        (("radius_mm = 56.0", "radius_mm = 62.0"), "cylinder not where"),
    ],
)
def test_bad_rig_fields(tmp_path: Path, write_rig, change, needle) -> None:
    _write_lambert(tmp_path, "s.tiff", -20.0, 0.0)
    _write_lambert(tmp_path, "w.tiff", -20.0, 0.0)
    rig = write_rig(
        capture_text(-20.0, 0.0, sample="s.tiff", white="w.tiff"), RIG_TEXT.replace(*change)
    )
    _bad(tmp_path, rig, needle)


def test_bad_images(tmp_path: Path, write_rig) -> None:
    _write_lambert(tmp_path, "s.tiff", -20.0, 0.0)
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="missing.tiff"))
    _bad(tmp_path, rig, "white: image file")
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff"))
    _bad(tmp_path, rig, "has no white")
    write_tiff16(tmp_path / "small.tiff", np.zeros((H, W - 1, 3), np.uint16))
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="small.tiff"))
    _bad(tmp_path, rig, "small.tiff: image is 599x400 pixels")
    (tmp_path / "junk.tiff").write_bytes(b"II*\x00 junk")
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="junk.tiff"))
    _bad(tmp_path, rig, "junk.tiff: cannot read image")
    write_tiff16(tmp_path / "black.tiff", np.zeros((H, W, 3), np.uint16))
    rig = write_rig(capture_text(-20.0, 0.0, sample="s.tiff", white="black.tiff"))
    _bad(tmp_path, rig, "cylinder not found")
    _write_lambert(tmp_path, "w.tiff", -20.0, 0.0)
    write_tiff16(tmp_path / "sat.tiff", np.full((H, W, 3), 65535, np.uint16))
    rig = write_rig(capture_text(-20.0, 0.0, sample="sat.tiff", white="w.tiff"))
    _bad(tmp_path, rig, "entirely clipped")
    _bad(tmp_path, tmp_path / "nope.toml", "no such rig file")


def test_bad_output_and_simulate_input(tmp_path: Path, write_rig) -> None:
    _write_lambert(tmp_path, "s.tiff", -20.0, 0.0)
    rig = write_rig(
        capture_text(
            -20.0, 0.0, sample="s.tiff", white="s.tiff", sample_rows=[10, 20], white_rows=[30, 40]
        )
    )
    r = _run("measure", rig, "-o", tmp_path / "t.xlsx")
    assert r.exit_code == 2 and "unknown table format" in r.stderr
    out = tmp_path / "sim"
    for material, needle in (
        (tmp_path / "none.json", "no such material file"),
        ('{"type": "no_such_bsdf"}', "Mitsuba cannot build this BSDF"),
        ('{"alpha": 0.1}', "needs a 'type'"),
    ):
        r = _run("simulate", rig, "-m", material, "-o", out)
        assert r.exit_code == 2 and needle in r.stderr, r.stderr
        assert not out.exists()
    r = _run("simulate", rig, "-m", '{"type": "diffuse"}', "-o", out, "--layout", "mosaic")
    assert r.exit_code == 2 and "layout" in r.stderr and not out.exists()
