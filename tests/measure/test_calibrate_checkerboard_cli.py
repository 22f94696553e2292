"""``gonio calibrate --checkerboard``: the lens distortion from board photographs (OpenCV's
``calibrateCamera``) reaches the calibrated rig file and the JSON report."""

from __future__ import annotations

import json
import logging
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_measure_lens_lamp_hdr import _board_photo
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.measure.images import write_tiff16
from hostile_setups import measure_files

POSES = [
    ((0.1, -0.2, 0.05), (-80, -60, 420)),
    ((-0.25, 0.15, -0.1), (-90, -50, 450)),
    ((0.3, 0.2, 0.2), (-70, -80, 480)),
    ((-0.1, -0.3, 0.3), (-100, -40, 430)),
]


def test_checkerboard_distortion_reaches_the_calibrated_rig(tmp_path: Path, caplog) -> None:
    measure_files(tmp_path)
    k = np.array([[700.0, 0, 239.5], [0, 700.0, 179.5], [0, 0, 1]])
    dist = np.array([-0.05, 0.0, 0.0, 0.0, 0.0])
    args = ["calibrate", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "c.toml"), "--json"]
    for i, (r, t) in enumerate(POSES):
        p = tmp_path / f"board_{i}.tiff"
        write_tiff16(p, _board_photo(k, dist, r, t))
        args += ["--checkerboard", str(p)]
    with caplog.at_level(logging.WARNING, logger="gonio"):
        res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    board = report["checkerboard"]
    assert board["images"] == 4 and board["rms_px"] < 0.2
    assert board["distortion"][0] == pytest.approx(-0.05, abs=0.01)  # the board camera's
    # the boards (480 px wide, f 700 px: 292 px at the photos' 200 px) are not the rig's
    # camera (fov 8.5 deg: 1346 px): the same pixel displacement needs k1 s^2. It was written
    # unconverted, about 20x too weak a correction in the rig's pixels
    s = board["focal_scale"]
    assert s == pytest.approx(1346.0 / (700.0 * 200 / 480), rel=0.02)
    written = tomllib.loads((tmp_path / "c.toml").read_text())["camera"]["distortion"]
    np.testing.assert_allclose(written, board["rig_distortion"], rtol=1e-9)
    k1, k2, p1, p2 = board["distortion"]
    np.testing.assert_allclose(written, [k1 * s**2, k2 * s**4, p1 * s, p2 * s], rtol=1e-9)
    assert "the checkerboard photos' focal length (291.3 px at the rig" in caplog.text


def test_without_checkerboard_the_rig_keeps_no_distortion(tmp_path: Path) -> None:
    measure_files(tmp_path)
    args = ["calibrate", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "c.toml"), "--json"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "checkerboard" not in json.loads(res.stdout)
    assert "distortion" not in tomllib.loads((tmp_path / "c.toml").read_text()).get("camera", {})
