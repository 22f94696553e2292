"""Colour of camera and XYZ data through the real typer app: `gonio characterise`, chart
files, `gonio gcms` colour spaces, ΔE00 and warnings in `gonio eval` and plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color import GEOMETRY_SETS
from gonio.samples import SampleTable, read_table

from .conftest import EXAMPLES, _json

runner = CliRunner()


def test_characterise_cli(tmp_path: Path) -> None:
    out = tmp_path / "d200.json"
    res = runner.invoke(app, ["characterise", "nikon-d200", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "rawtoaces-190: ΔE00 mean" in res.stdout
    doc = json.loads(out.read_text())
    assert doc["gonio_characterisation"] == 1 and np.shape(doc["matrix"]) == (3, 3)
    assert doc["training"]["dE00_mean"] > 0


def test_chart_toml_errors(tmp_path: Path) -> None:
    from gonio.measure.images import write_tiff16

    img = np.full((40, 60, 3), 65535, dtype=np.uint16)  # everything clipped
    write_tiff16(tmp_path / "chart.tiff", img)
    (tmp_path / "chart.toml").write_text('[chart]\nimage = "chart.tiff"\n')
    out = tmp_path / "m.json"
    res = runner.invoke(app, ["characterise", str(tmp_path / "chart.toml"), "-o", str(out)])
    assert res.exit_code == 2 and "patch 1 (dark skin) is clipped" in res.stderr
    assert not out.exists()
    (tmp_path / "chart.toml").write_text(
        '[chart]\nimage = "chart.tiff"\ncorners = [[0, 0], [90, 0], [90, 40], [0, 40]]\n'
    )
    res = runner.invoke(app, ["characterise", str(tmp_path / "chart.toml"), "-o", str(out)])
    assert res.exit_code == 2 and "outside the 60x40 image" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--space", "srgb", "--camera", "nikon-d200"], "--camera nikon-d200 does not apply to "
         "--space srgb (only to --space camera)"),
        (["--space", "xyz", "--camera", "d200"], "--camera d200 does not apply to --space xyz"),
        (["--space", "camera", "--observer", "10"], "--observer 10 does not apply to --space "
         "camera (only to --space xyz)"),
        (["--observer", "2"], "--observer 2 does not apply to --space camera"),
    ],
)  # fmt: skip
def test_gcms_options_of_another_space_are_errors(tmp_path: Path, args, message) -> None:
    """They were ignored: exit 0 with a table that the option did not change."""
    out = tmp_path / "x.csv"
    src = EXAMPLES.parent / "gcms_example.csv"
    res = runner.invoke(app, ["gcms", str(src), "-o", str(out), *args])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()
    res = runner.invoke(app, ["gcms", str(src), "-o", str(out), "--camera", "nikon-d200"])
    assert res.exit_code == 0, res.output


def test_gcms_xyz_says_xyz_and_takes_the_10_degree_observer(tmp_path: Path) -> None:

    src = EXAMPLES.parent / "gcms_example.csv"
    out = tmp_path / "xyz.csv"
    res = runner.invoke(
        app,
        [
            "gcms",
            str(src),
            "-o",
            str(out),
            "--space",
            "xyz",
            "--observer",
            "10",
            "--illuminant",
            "D65",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "columns R, G, B hold X/Xn/pi, Y/Yn/pi, Z/Zn/pi" in res.stdout
    assert "CIE 1964 10 Degree" in res.stdout
    assert "illuminant D65; ASTM E308 (E2022 weights at 10 nm)" in res.stdout
    t = read_table(out)
    assert t.channels == "xyz" and t.meta["observer"] == "CIE 1964 10 Degree Standard Observer"
    assert t.meta["columns"] == {"R": "X/Xn/pi", "G": "Y/Yn/pi", "B": "Z/Zn/pi"}
    # ASTM E308's D65 / 10 deg white (its Table 5 at 10 nm: 94.811, 100, 107.304), the ends
    # of the 390-730 nm data held (Eq. SP.2)
    assert t.meta["integration"] == "ASTM E308 (E2022 weights at 10 nm)"
    np.testing.assert_allclose(t.meta["white_xyz"], [0.94811, 1.0, 1.07304], atol=2e-5)
    two = tmp_path / "xyz2.csv"
    assert (
        runner.invoke(
            app, ["gcms", str(src), "-o", str(two), "--space", "xyz", "--illuminant", "D65"]
        ).exit_code
        == 0
    )
    assert not np.allclose(read_table(two).meta["white_xyz"], t.meta["white_xyz"])
    res = runner.invoke(
        app, ["gcms", str(src), "-o", str(two), "--space", "srgb", "--observer", "10"]
    )
    assert res.exit_code == 2 and "2 deg" in res.stderr


def test_gcms_camera_tables_carry_the_cameras_characterisation(tmp_path: Path) -> None:
    """`gonio gcms --space camera` records the characterisation of its camera under its
    illuminant, so `gonio color` gives the colours `--characterisation nikon-d200` gives,
    without the flag and without the "indicative only" fallback."""
    from gonio.color.characterisation import characterise_sensitivities

    src, out = EXAMPLES.parent / "gcms_example.csv", tmp_path / "cam.csv"
    assert runner.invoke(app, ["gcms", str(src), "-o", str(out)]).exit_code == 0
    meta = read_table(out).meta
    assert meta["channels"] == "camera_rgb"
    assert meta["characterisation"] == characterise_sensitivities("nikon-d200").to_dict()
    plain = runner.invoke(app, ["color", str(out), "--json"])
    flag = runner.invoke(app, ["color", str(out), "--json", "--characterisation", "nikon-d200"])
    assert plain.exit_code == flag.exit_code == 0 and "indicative" not in plain.stderr
    rows = [json.loads(r.stdout)["geometries"] for r in (plain, flag)]
    assert [g["L"] for g in rows[0]] == pytest.approx([g["L"] for g in rows[1]], abs=1e-9)


def test_eval_shows_de00_and_warns_once_for_uncharacterised_camera_rgb(tmp_path: Path) -> None:
    import colour

    from gonio.data import published_fit
    from gonio.material import Material
    from gonio.models import get_model

    geos = GEOMETRY_SETS["astm-e2194"]
    mat = Material(
        get_model("abc"),
        published_fit("abc", "blue-metallic-paint"),
        name="bmp",
        channels="srgb_linear",
    )
    mat.save(tmp_path / "m.json")
    t = SampleTable.from_in_plane(
        [g.theta_i for g in geos],
        [g.theta_r for g in geos],
        np.ones((len(geos), 3)),
        meta={"channels": "srgb_linear"},
    )
    data = np.full((len(geos), 3), 0.05)
    t.with_rgb(data).write(tmp_path / "t.csv")
    doc = _json(
        runner.invoke(app, ["eval", str(tmp_path / "m.json"), str(tmp_path / "t.csv"), "--json"])
    )
    cs = colour.RGB_COLOURSPACES["sRGB"]
    lab = [
        colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.pi * f, cs), cs.whitepoint)
        for f in (data, mat.evaluate(t.wi, t.wo))
    ]
    de = colour.delta_E(*lab, method="CIE 2000")
    assert doc["color"]["samples"]["dE00_max"] == pytest.approx(de.max(), rel=1e-4)
    rows = {r["name"]: r["dE00"] for r in doc["color"]["geometries"]}
    np.testing.assert_allclose([rows[g.name] for g in geos], de, rtol=1e-4)
    # the same numbers declared camera RGB without a characterisation: one warning, no ΔE00
    t.with_rgb(data, channels="camera_rgb").write(tmp_path / "cam.csv")
    cam = Material(mat.model, mat.params, name="bmp", channels="camera_rgb")
    cam.save(tmp_path / "cam.json")
    res = runner.invoke(app, ["eval", str(tmp_path / "cam.json"), str(tmp_path / "cam.csv")])
    assert res.exit_code == 0, res.output
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "camera_rgb without a colour characterisation" in lines[0]
    assert "ΔE00" not in res.stdout
    # mixed spaces: one warning that M1/M2/Err compare different spaces
    res = runner.invoke(app, ["eval", str(tmp_path / "m.json"), str(tmp_path / "cam.csv")])
    assert res.exit_code == 0, res.output
    assert res.stderr.count("different channel spaces") == 1


def test_plot_of_uncharacterised_camera_rgb_warns_once(tmp_path: Path) -> None:
    from gonio.data import published_fit
    from gonio.material import Material, sample_material
    from gonio.models import get_model

    mat = Material(get_model("abc"), published_fit("abc", "blue-metallic-paint"), name="bmp",
                   channels="camera_rgb")  # fmt: skip
    mat.save(tmp_path / "m.json")
    t = sample_material(mat, step=10)
    t.meta["channels"] = "camera_rgb"
    t.write(tmp_path / "t.csv")
    res = runner.invoke(app, ["plot", str(tmp_path / "m.json"), str(tmp_path / "t.csv"), "-o",
                              str(tmp_path / "plots"), "--format", "png"])  # fmt: skip
    assert res.exit_code == 0, res.output
    warned = [x for x in res.stderr.splitlines() if "warning" in x]
    assert len(warned) == 1 and "camera_rgb without a colour characterisation" in warned[0]


def test_gcms_json_says_how_the_spectra_were_integrated(tmp_path: Path) -> None:
    src = EXAMPLES.parent / "gcms_example.csv"
    args = ["gcms", str(src), "-o", str(tmp_path / "t.csv"), "--json"]
    doc = json.loads(runner.invoke(app, args).stdout)
    assert doc["integration"] == "ASTM E308 (E2022 weights at 10 nm)"  # 390-730 nm at 10 nm
