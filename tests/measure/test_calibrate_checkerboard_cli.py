"""``gonio calibrate --checkerboard``: the lens distortion from board photographs (OpenCV's
``calibrateCamera``) reaches the calibrated rig file and the JSON report."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_measure_lens_lamp_hdr import _board_photo
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.measure.images import write_tiff16
from hostile_cases import measure_files

POSES = [
    ((0.1, -0.2, 0.05), (-80, -60, 420)),
    ((-0.25, 0.15, -0.1), (-90, -50, 450)),
    ((0.3, 0.2, 0.2), (-70, -80, 480)),
    ((-0.1, -0.3, 0.3), (-100, -40, 430)),
]


def test_checkerboard_distortion_reaches_the_calibrated_rig(tmp_path: Path) -> None:
    measure_files(tmp_path)
    k = np.array([[700.0, 0, 239.5], [0, 700.0, 179.5], [0, 0, 1]])
    dist = np.array([-0.05, 0.0, 0.0, 0.0, 0.0])
    args = ["calibrate", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "c.toml"), "--json"]
    for i, (r, t) in enumerate(POSES):
        p = tmp_path / f"board_{i}.tiff"
        write_tiff16(p, _board_photo(k, dist, r, t))
        args += ["--checkerboard", str(p)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["checkerboard"]["images"] == 4 and report["checkerboard"]["rms_px"] < 0.2
    written = tomllib.loads((tmp_path / "c.toml").read_text())
    k1 = written["camera"]["distortion"][0]
    assert k1 == pytest.approx(-0.05, abs=0.01)
    assert report["checkerboard"]["distortion"][0] == pytest.approx(k1, rel=1e-9)


def test_without_checkerboard_the_rig_keeps_no_distortion(tmp_path: Path) -> None:
    measure_files(tmp_path)
    args = ["calibrate", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "c.toml"), "--json"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "checkerboard" not in json.loads(res.stdout)
    assert "distortion" not in tomllib.loads((tmp_path / "c.toml").read_text()).get("camera", {})
