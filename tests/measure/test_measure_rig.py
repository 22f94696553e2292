"""Rig file parsing and validation: every error names the file and the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from measure_helpers import RIG_TEXT, capture_text

from gonio.errors import GonioError
from gonio.measure.rig import RigError, load_rig, rig_to_toml


def _touch(tmp: Path, *names: str) -> None:
    for n in names:
        (tmp / n).write_bytes(b"")


def test_example_rig_parses(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "s.tiff", "w.tiff", "d.tiff")
    p = write_rig(capture_text(0.0, 4.6, sample="s.tiff", white="w.tiff", dark="d.tiff"))
    rig = load_rig(p)
    assert rig.radius_mm == 56.0 and rig.distance_mm == 1000.0 and rig.fov_deg == 8.5
    assert rig.white_reflectance == (0.7866, 0.7866, 0.7866)
    cap = rig.captures[0]
    assert cap.sample == (tmp_path / "s.tiff").resolve()
    assert cap.dark == (tmp_path / "d.tiff").resolve()
    # lamp direction (sin tL cos pL, sin pL, cos tL cos pL) at 1 m
    pos = cap.light_position()
    assert np.allclose(
        pos, 1000 * np.array([0, math.sin(math.radians(4.6)), math.cos(math.radians(4.6))])
    )


def test_shipped_example_rig_parses() -> None:
    example = Path(__file__).parents[2] / "examples" / "rig_example.toml"
    rig = load_rig(example, check_files=False)
    assert [c.theta_l_deg for c in rig.captures] == [0.0, -20.0, -30.0, -40.0]
    assert rig.captures[0].phi_l_deg == pytest.approx(4.6)


def test_light_direction_sign_convention(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "s.tiff", "w.tiff")
    rig = load_rig(write_rig(capture_text(-40.0, 0.0, sample="s.tiff", white="w.tiff")))
    pos = rig.captures[0].light_position()
    # theta_L < 0: left of the camera (world -x), same height
    assert pos[0] < 0 and abs(pos[1]) < 1e-9
    assert pos[0] == pytest.approx(-1000 * math.sin(math.radians(40)))


def test_focal_length_and_pixel_pitch(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "s.tiff", "w.tiff")
    head = RIG_TEXT.replace("fov_deg = 8.5", "focal_length_mm = 200.0\npixel_pitch_um = 6.0")
    rig = load_rig(write_rig(capture_text(0.0, 4.6, sample="s.tiff", white="w.tiff"), head))
    cam = rig.camera(3000, 2000)
    assert cam.f_px == pytest.approx(200.0e3 / 6.0)
    # fov form: f = (W/2) / tan(fov/2)
    rig2 = rig.with_changes(fov_deg=10.0, focal_length_mm=None)
    assert rig2.camera(600, 400).f_px == pytest.approx(300 / math.tan(math.radians(5)))


def test_strips_and_overrides(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "p.tiff")
    head = RIG_TEXT + "[camera.x]\n"  # unknown sub-tables are ignored
    head = RIG_TEXT.replace(
        "fov_deg = 8.5", "fov_deg = 8.5\nprincipal_point_px = [301.5, 199.0]\noffset_mm = [2, -3]"
    )
    cap = capture_text(
        0.0, 4.6, sample="p.tiff", sample_rows=[10, 50], white_rows=[60, 90], exposure_ratio=2.5
    )
    rig = load_rig(write_rig(cap, head))
    c = rig.captures[0]
    assert c.same_photo and c.sample_rows == (10, 50) and c.white_rows == (60, 90)
    assert c.exposure_ratio == 2.5
    cam = rig.camera(600, 400)
    assert (cam.cx, cam.cy) == (301.5, 199.0)
    assert cam.position == (2.0, -3.0, 1000.0)


def test_rig_to_toml_round_trip(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "p.tiff", "d.tiff")
    cap = capture_text(
        -20.0,
        0.0,
        sample="p.tiff",
        dark="d.tiff",
        sample_rows=[10, 50],
        white_rows=[60, 90],
        exposure_ratio="exif",
    )
    rig = load_rig(write_rig(cap))
    again = tmp_path / "again.toml"
    again.write_text(rig_to_toml(rig, tmp_path))
    rig2 = load_rig(again)
    assert rig2.captures == rig.captures
    assert rig2.radius_mm == rig.radius_mm and rig2.fov_deg == rig.fov_deg


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("radius_mm = 56.0", "radius_mm = -56.0"), "[cylinder] radius_mm = -56 must be > 0"),
        (("radius_mm = 56.0", ""), "missing field [cylinder] radius_mm"),
        (("fov_deg = 8.5", "fov_deg = 180.0"), "fov_deg = 180 must be in (0, 180)"),
        (("fov_deg = 8.5", ""), "needs fov_deg, or focal_length_mm"),
        (("distance_mm = 1000.0", "distance_mm = 50.0"), "must exceed the radius"),
        (("reflectance = 0.7866", "reflectance = 1.7"), "[white] reflectance"),
        (("reflectance = 0.7866", 'reflectance = "N9"'), "[white] reflectance"),
        (("distance_mm = 1000.0", 'distance_mm = "far"'), "distance_mm = 'far' is not a finite"),
    ],
)
def test_bad_fields_name_file_and_field(tmp_path: Path, write_rig, change, message) -> None:
    _touch(tmp_path, "s.tiff", "w.tiff")
    head = RIG_TEXT.replace(*change)
    p = write_rig(capture_text(0.0, 4.6, sample="s.tiff", white="w.tiff"), head)
    with pytest.raises(RigError) as exc:
        load_rig(p)
    assert str(p) in str(exc.value) and message in str(exc.value)


def test_missing_image_names_file_and_field(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "s.tiff")
    p = write_rig(capture_text(0.0, 4.6, sample="s.tiff", white="nowhere.tiff"))
    with pytest.raises(RigError, match=r"\[\[capture\]\] #1 white: image file .*nowhere.tiff"):
        load_rig(p)
    assert load_rig(p, check_files=False).captures[0].white.name == "nowhere.tiff"


def test_missing_white_and_strip_rows(tmp_path: Path, write_rig) -> None:
    _touch(tmp_path, "s.tiff")
    with pytest.raises(RigError, match="has no white"):
        load_rig(write_rig(capture_text(0.0, 4.6, sample="s.tiff")))
    with pytest.raises(RigError, match="need sample_rows and white_rows"):
        load_rig(write_rig(capture_text(0.0, 4.6, sample="s.tiff", white_rows=[1, 5])))
    with pytest.raises(RigError, match="sample_rows"):
        load_rig(
            write_rig(
                capture_text(0.0, 4.6, sample="s.tiff", white_rows=[1, 5], sample_rows=[9, 3])
            )
        )


def test_other_rig_errors(tmp_path: Path, write_rig) -> None:
    with pytest.raises(GonioError, match="no such rig file"):
        load_rig(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[cylinder\nradius_mm = 3")
    with pytest.raises(RigError, match="not a valid TOML"):
        load_rig(bad)
    with pytest.raises(RigError, match=r"no \[\[capture\]\]"):
        load_rig(write_rig(""))
    _touch(tmp_path, "s.tiff", "w.tiff")
    with pytest.raises(RigError, match="theta_l_deg 140"):
        load_rig(write_rig(capture_text(140.0, 0.0, sample="s.tiff", white="w.tiff")))
    with pytest.raises(RigError, match="light_distance_mm"):
        load_rig(
            write_rig(
                capture_text(0.0, 0.0, sample="s.tiff", white="w.tiff").replace("1000.0", "-1.0")
            )
        )


@pytest.mark.parametrize(
    ("distance", "extra", "gap"),
    [("1.0", "", "1"), ("56.0", "", "56"), ("60.0", "lamp_diameter_mm = 10.0\n", "60")],
)
def test_a_lamp_inside_the_cylinder_is_refused(
    tmp_path: Path, write_rig, distance: str, extra: str, gap: str
) -> None:
    """light_distance_mm = 1 (metres for millimetres) put the lamp inside the cylinder and
    gonio measure said only 'cylinder not found ... (relative rms inf)'."""
    _touch(tmp_path, "s.tiff", "w.tiff")
    cap = capture_text(0.0, 0.0, sample="s.tiff", white="w.tiff").replace("1000.0", distance)
    with pytest.raises(RigError) as exc:
        load_rig(write_rig(cap + extra))
    msg = str(exc.value)
    assert f"[[capture]] #1 light_distance_mm = {distance[:-2]} puts the lamp inside" in msg
    assert f"({gap} mm from its axis, radius 56 mm); lengths are in mm" in msg


def test_a_folder_given_as_a_photograph_is_called_a_folder(tmp_path: Path, write_rig) -> None:
    """It was 'image file ... does not exist', though it does, as a folder."""
    _touch(tmp_path, "w.tiff")
    (tmp_path / "s.tiff").mkdir()
    with pytest.raises(RigError, match=r"sample: image file .*s\.tiff is a folder, not an image"):
        load_rig(write_rig(capture_text(0.0, 0.0, sample="s.tiff", white="w.tiff")))


def test_a_photograph_under_the_home_folder_is_found(
    tmp_path: Path, write_rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``sample = "~/s.tiff"`` was read as a folder named ``~`` beside the rig file."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    _touch(home, "s.tiff")
    _touch(tmp_path, "w.tiff")
    rig = load_rig(write_rig(capture_text(0.0, 0.0, sample="~/s.tiff", white="w.tiff")))
    assert rig.captures[0].sample == (home / "s.tiff").resolve()
