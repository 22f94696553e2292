"""`gonio color` and `gonio characterise` through the real typer app."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color import GEOMETRY_SETS
from gonio.samples import SampleTable, read_table

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "instrument"


def _json(res, code: int = 0) -> dict:
    """The JSON of a run that exited with ``code`` (1: a comparison that is not a PASS)."""
    assert res.exit_code == code, res.output
    return json.loads(res.stdout)


def test_color_nbrdf_equals_hand_computation_from_eval_predict(tmp_path: Path) -> None:
    import colour

    geos = GEOMETRY_SETS["astm-e2194"]
    table = SampleTable.from_in_plane(
        [g.theta_i for g in geos], [g.theta_r for g in geos], np.ones((len(geos), 3))
    )
    table.write(tmp_path / "dirs.csv")
    res = runner.invoke(
        app,
        [
            "eval",
            "nbrdf:cc-ibiza-sunset",
            str(tmp_path / "dirs.csv"),
            "--predict",
            str(tmp_path / "pred.csv"),
        ],
    )
    assert res.exit_code == 0, res.output
    fr = read_table(tmp_path / "pred.csv").rgb
    # by hand: beta = pi fr, linear sRGB -> XYZ (IEC 61966-2-1's matrix), CIELAB against the
    # white of that matrix (beta = 1 -> L* = 100, a* = b* = 0; IEC's 4-digit matrix puts it
    # 1e-4 in xy from the nominal D65 point, which would shift a*, b* by ~0.01)
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ)
    xyz = np.pi * fr @ m.T
    lab = colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(m.sum(axis=1)))
    c = np.hypot(lab[:, 1], lab[:, 2])
    h = np.degrees(np.arctan2(lab[:, 2], lab[:, 1])) % 360
    fi = 2.69 * (lab[1, 0] - lab[5, 0]) ** 1.11 / lab[3, 0] ** 0.86

    doc = _json(
        runner.invoke(app, ["color", "nbrdf:cc-ibiza-sunset", "--geometry", "astm-e2194", "--json"])
    )
    rows = doc["geometries"]
    assert [r["name"] for r in rows] == [g.name for g in geos]
    for k, r in enumerate(rows):
        assert set(r) >= {
            "name",
            "illumination_deg",
            "aspecular_deg",
            "wi",
            "wo",
            "L",
            "a",
            "b",
            "C",
            "h",
        }
        np.testing.assert_allclose([r["L"], r["a"], r["b"]], lab[k], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose([r["C"], r["h"]], [c[k], h[k]], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(r["wi"], geos[k].wi, atol=1e-15)
    assert doc["flop_index"] == pytest.approx(fi, rel=1e-6)
    assert doc["channels"] == "srgb_linear"


def test_color_reference_gives_de00_and_pass_fail(tmp_path: Path) -> None:
    out = tmp_path / "c.csv"
    doc = _json(
        runner.invoke(
            app,
            [
                "color",
                "nbrdf:cc-ibiza-sunset",
                "--reference",
                "nbrdf:cc-ibiza-sunset",
                "--json",
                "-o",
                str(out),
            ],
        )
    )
    assert all(r["dE00"] == 0 and r["pass"] for r in doc["geometries"])
    assert doc["summary"]["pass"] and doc["reference"]["flop_index"] == doc["flop_index"]
    body = [r for r in out.read_text().splitlines() if not r.startswith("#")]  # its header
    assert body[0].startswith("name,illumination_deg")  # tests/color/test_digital_standard.py
    doc = _json(
        runner.invoke(
            app,
            [
                "color",
                "nbrdf:pearl-paint",
                "--reference",
                "nbrdf:blue-metallic-paint",
                "--json",
                "--tolerance",
                "dE00=50",
            ],
        )
    )
    assert all(r["pass"] for r in doc["geometries"]) and doc["tolerance"] == {"dE00": 50.0}
    for r in doc["geometries"]:
        assert {"dE00", "dL", "dC", "dH"} <= set(r) and r["dE00"] > 1
    # a per-geometry limit replaces the common one there only
    args = ["color", "nbrdf:pearl-paint", "--reference", "nbrdf:blue-metallic-paint", "--json"]
    doc = _json(runner.invoke(app, [*args, "--tolerance", "dE00=50; 45as-15:dE00=0.5"]), code=1)
    passed = {r["name"]: r["pass"] for r in doc["geometries"]}
    assert passed.pop("45as-15") is False and all(passed.values())
    assert not doc["summary"]["pass"] and doc["summary"]["verdict"] == "FAIL"
    assert doc["tolerance"]["by_geometry"] == {"45as-15": {"dE00": 0.5}}
    bad = runner.invoke(app, [*args, "--tolerance", "45as:dE00=1"])
    assert bad.exit_code == 2 and "is not one geometry" in bad.stderr


@pytest.mark.parametrize(
    ("tolerance", "message"),
    [
        ("dE00=1;45as11:dE00=5", "geometry '45as11' is not in --geometry (45as-15, 45as15,"),
        ("dE00=1,dE00=3", "dE00 is given twice"),
        ("dE00=1;dE00=3", "dE00 is given twice"),
        ("45as15:dE00=1,dL=1,dL=2", "dL is given twice for 45as15"),
        ("45as15:dE00=1;45AS15.0:dE00=2", "geometry 45as15 is given twice"),
    ],
)
def test_tolerance_typos_repeats_and_no_reference_are_errors(
    tmp_path: Path, tolerance: str, message: str
) -> None:
    out = tmp_path / "c.csv"
    args = ["color", "nbrdf:pearl-paint", "--reference", "nbrdf:blue-metallic-paint"]
    res = runner.invoke(app, [*args, "--tolerance", tolerance, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()
    res = runner.invoke(app, ["color", "nbrdf:pearl-paint", "--tolerance", "1", "-o", str(out)])
    assert res.exit_code == 2 and "--tolerance applies only with --reference" in res.stderr
    assert not out.exists()


def test_color_instrument_files_and_cylinder_reference(tmp_path: Path) -> None:
    doc = _json(
        runner.invoke(
            app,
            [
                "color",
                f"{EXAMPLES / 'ma-t6_lab.csv'}#cc-ibiza-sunset",
                "--reference",
                "nbrdf:cc-ibiza-sunset",
                "--json",
            ],
        )
    )
    # the example file holds the rounded CIELAB of the same network
    assert max(r["dE00"] for r in doc["geometries"]) < 0.02
    doc = _json(
        runner.invoke(
            app,
            [
                "color",
                str(EXAMPLES / "byk_spectral.csv"),
                "--geometry",
                "astm-e2539",
                "--json",
            ],
        )
    )
    assert len(doc["geometries"]) == 11 and all(r["measured"] for r in doc["geometries"])


def test_color_of_a_rig_table_says_what_it_measures(tmp_path: Path) -> None:
    from gonio.material import load_material, sample_material

    t = sample_material(
        load_material("nbrdf:cc-ibiza-sunset"), geometry="capture", theta_l=(-20.0,), points=4000
    )
    t.write(tmp_path / "cap.csv")
    res = runner.invoke(app, ["color", str(tmp_path / "cap.csv"), "--json"])
    doc = _json(res)
    assert "rig_coverage" not in doc  # the samples say what is measured, not nominal angles
    rows = {r["name"]: r for r in doc["geometries"]}
    assert rows["45as110"]["measured"] and not rows["45as15"]["measured"]
    assert rows["45as110"]["reach"] == "measured" and rows["45as15"]["reach"] != "measured"
    assert rows["45as15"]["how"].startswith("not measured")
    assert "need a fitted model" in res.stderr and "45as15" in res.stderr


def test_characterise_cli(tmp_path: Path) -> None:
    out = tmp_path / "d200.json"
    res = runner.invoke(app, ["characterise", "nikon-d200", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "rawtoaces-190: ΔE00 mean" in res.stdout
    doc = json.loads(out.read_text())
    assert doc["gonio_characterisation"] == 1 and np.shape(doc["matrix"]) == (3, 3)
    assert doc["training"]["dE00_mean"] > 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["color", "nbrdf:cc-ibiza-sunset", "--geometry", "astm-e9999"], "unknown geometry"),
        (["color", "nbrdf:cc-ibiza-sunset", "--illuminant", "D42"], "illuminant"),
        (["color", "nbrdf:cc-ibiza-sunset", "--observer", "7"], "observer"),
        (
            ["color", "nbrdf:cc-ibiza-sunset", "--reference", "nbrdf:x", "--tolerance", "dQ=1"],
            "tolerance",
        ),
        (["characterise", "nikon-d200", "--observer", "5"], "observer"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_written(tmp_path: Path, args, message) -> None:
    out = tmp_path / ("m.json" if args[0] == "characterise" else "c.csv")
    res = runner.invoke(app, [*args, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def _instrument(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "inst.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("sample,45as15_L,45as15_a\ns1,50,1\n", "missing column(s) 45as15_b"),
        ("sample,45as15_L,45as15_a,45as15_b\ns1,50,x,2\n", "column 45as15_a: 'x' is not"),
        (
            "sample,45as15_400,45as15_410,45as25_400\ns1,0.1,0.2,0.3\n",
            "geometry 45as25 lacks the wavelength column(s) 45as25_410",
        ),
        ("sample,45as15_L,45as15_a,45as15_b\ns1,50,1\n", "line 2: 3 fields, the header has 4"),
    ],
)
def test_bad_instrument_files(tmp_path: Path, text: str, message: str) -> None:
    out = tmp_path / "c.csv"
    res = runner.invoke(app, ["color", str(_instrument(tmp_path, text)), "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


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
    cam = Material(
        get_model("abc"),
        published_fit("abc", "blue-metallic-paint"),
        name="bmp",
        channels="camera_rgb",
    )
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


def test_color_plot_and_swatches(tmp_path: Path) -> None:
    import colour

    from gonio.color.sources import source_colors
    from gonio.report.color_plots import swatch_srgb

    c = source_colors("nbrdf:cc-ibiza-sunset", "astm-e2194").colors
    # linear sRGB source: the swatch is the sRGB encoding of beta itself (clipped)
    want = np.clip(colour.cctf_encoding(np.clip(c.beta, 0, None), "sRGB"), 0, 1)
    np.testing.assert_allclose(swatch_srgb(c), want, atol=2e-3)
    out = tmp_path / "c.png"
    ref = f"{EXAMPLES / 'ma-t6_lab.csv'}#cc-ibiza-sunset"
    res = runner.invoke(
        app, ["color", "nbrdf:cc-ibiza-sunset", "--reference", ref, "--observer", "2",
              "--plot", str(out)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert out.read_bytes().startswith(b"\x89PNG")
    bad = runner.invoke(app, ["color", "nbrdf:cc-ibiza-sunset", "--plot", str(tmp_path / "c.gif")])
    assert bad.exit_code == 2 and "figures are written as" in bad.stderr
    assert not (tmp_path / "c.gif").exists()


def test_fit_from_an_instrument_file_warns_when_underdetermined(tmp_path: Path) -> None:
    from gonio.material import load_material

    spec = f"{EXAMPLES / 'ma-t6_lab.csv'}#cc-ibiza-sunset"
    out = tmp_path / "m.json"
    res = runner.invoke(
        app, ["fit", spec, "--model", "lafortune", "--optimizer", "nelder-mead", "-o", str(out),
              "--quiet"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "free parameters but the file has 6 independent geometries" in res.stderr
    mat = load_material(out)
    assert mat.channels == "xyz" and len(mat.provenance["white_xyz"]) == 3
    # the fitted material against the instrument: the same geometries, ΔE00 at each
    doc = _json(runner.invoke(app, ["color", str(out), "--reference", spec, "--observer", "2",
                                    "--json"]), code=1)  # fmt: skip
    assert doc["summary"]["n"] == 6 and doc["channels"] == "xyz"
    assert doc["summary"]["verdict"] == "FAIL"  # Lafortune misses the paint's colour shift


def test_cxf3_file_equals_the_same_numbers_as_csv(tmp_path: Path) -> None:
    from gonio.color.cxf import read_cxf
    from gonio.color.instrument import read_instrument_csv

    cxf, csv_ = read_cxf(EXAMPLES / "byk.cxf"), read_instrument_csv(EXAMPLES / "byk_spectral.csv")
    assert cxf.samples == csv_.samples and cxf.geometries == csv_.geometries
    assert (cxf.illuminant, cxf.observer) == ("D65", "10")
    np.testing.assert_allclose(cxf.wavelengths, csv_.wavelengths)
    np.testing.assert_allclose(cxf.spectra, csv_.spectra, atol=5e-6)
    a = _json(runner.invoke(app, ["color", f"{EXAMPLES / 'byk.cxf'}#batch-1", "--geometry",
                                  "astm-e2539", "--reference", str(EXAMPLES / "byk.cxf"),
                                  "--json"]), code=1)  # fmt: skip
    b = _json(runner.invoke(app, ["color", f"{EXAMPLES / 'byk_spectral.csv'}#batch-1",
                                  "--geometry", "astm-e2539", "--reference",
                                  str(EXAMPLES / "byk_spectral.csv"), "--json"]),
              code=1)  # fmt: skip
    assert a["summary"]["verdict"] == b["summary"]["verdict"] == "FAIL"
    assert a["summary"]["dE00_max"] == pytest.approx(b["summary"]["dE00_max"], abs=1e-3)
    assert a["summary"]["dE00_max"] > 0.05  # batch-1 differs from the standard


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace('ColorSpecification="CS45as15"', 'ColorSpecification="CSx"', 1),
         "unknown ColorSpecification 'CSx'"),
        (lambda t: t.replace("<cc:Aspecular>15<", "<cc:Aspecular>fifteen<", 1),
         "Aspecular: not a number"),
        (lambda t: t.replace("0.57998 ", "0.57998 x ", 1), "spectrum is not numbers"),
        (lambda t: t.replace("0.57998", "nan", 1), "1 NaN/inf value(s) in the spectrum"),
        (lambda t: t[: len(t) // 2], "cannot read CxF3 XML"),
    ],
)  # fmt: skip
def test_bad_cxf_files_exit_2(tmp_path: Path, edit, message: str) -> None:
    bad = tmp_path / "bad.cxf"
    bad.write_text(edit((EXAMPLES / "byk.cxf").read_text()))
    out = tmp_path / "o.csv"
    res = runner.invoke(app, ["color", str(bad), "-o", str(out)])
    assert res.exit_code == 2 and message in res.stderr and not out.exists(), res.stderr


def test_color_of_a_rig_file_lists_what_its_captures_reach() -> None:
    rig = Path(__file__).resolve().parents[2] / "examples" / "rig_example.toml"
    doc = _json(runner.invoke(app, ["color", str(rig), "--json"]))
    by = {g["name"]: g for g in doc["rig_coverage"]}
    # lamp-camera angle |2I - A|: 45as110 -> 20 (theta_l -20, signed as the rig gives it),
    # 45as75 -> 15 (none), 45as45 -> 45
    assert by["45as110"]["captures"] == [-20.0] and not by["45as75"]["measured"]
    assert not by["45as45"]["measured"] and not by["45as15"]["measured"]
    res = runner.invoke(app, ["color", str(rig), "--reference", "nbrdf:pearl-paint"])
    assert res.exit_code == 2 and "rig file has no colours" in res.stderr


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


def test_color_reciprocity_column_against_colour_science() -> None:
    """--reciprocity: ΔE00 of the two orientations (colour-science's CIEDE2000 as the check)."""
    import colour

    from gonio.color import color_space, geometry_vectors
    from gonio.material import load_material

    doc = _json(runner.invoke(app, ["color", "nbrdf:cc-ibiza-sunset", "--reciprocity", "--json"]))
    mat = load_material("nbrdf:cc-ibiza-sunset")
    wi, wo = geometry_vectors(GEOMETRY_SETS["astm-e2194"])
    space = color_space(mat.channels)
    lab_f = space.to_lab(np.pi * mat.evaluate(wi, wo))
    lab_r = space.to_lab(np.pi * mat.evaluate(wo, wi))
    want = colour.delta_E(lab_f, lab_r, method="CIE 2000")
    got = [r["dE00_reciprocity"] for r in doc["geometries"]]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert doc["reciprocity"]["summary"]["dE00_max"] > 5.0
    fixed = _json(
        runner.invoke(app, ["color", "nbrdf:cc-ibiza-sunset#reciprocal", "--reciprocity", "--json"])
    )
    assert fixed["reciprocity"]["summary"]["dE00_max"] == 0.0
    text = runner.invoke(app, ["color", "nbrdf:cc-ibiza-sunset", "--reciprocity"])
    assert text.exit_code == 0 and "ΔE00 f(wo,wi)" in text.stdout and "reciprocity" in text.stdout


def test_color_of_a_fit_says_which_colours_its_data_measure(tmp_path: Path) -> None:
    """A fitted material's multi-angle colours come with how the data it was fitted to reach
    each geometry (its provenance's coverage): on the paper's sweeps 45as-15 is extrapolated
    and 45as110 between the sweeps, the others measured; the advice on what to measure
    follows. A material that is not a fit (nbrdf:NAME) has no such column."""
    from gonio.color.tables import coverage_lines
    from gonio.fit import fit
    from gonio.material import load_material, sample_material

    table = sample_material(load_material("nbrdf:pearl-paint"), geometry="in-plane", noise=0.01)
    mat = fit(table, "ward", "m2", "hybrid", seed=1, engine="numpy").material
    path = mat.save(tmp_path / "w.json")
    doc = _json(runner.invoke(app, ["color", str(path), "--json"]))
    reach = {r["name"]: r["fit_data"] for r in doc["geometries"]}
    assert reach["45as-15"] == "extrapolated" and reach["45as110"] == "between sweeps"
    assert {reach[g] for g in ("45as15", "45as25", "45as45", "45as75")} == {"measured"}
    assert doc["fit_coverage"] == coverage_lines(mat.provenance["coverage"])
    res = runner.invoke(app, ["color", str(path)])
    flat = " ".join(res.stdout.split())
    assert "fitted data" in flat and "extrapolated" in flat and "to measure them" in flat
    plain = _json(runner.invoke(app, ["color", "nbrdf:pearl-paint", "--json"]))
    assert "fit_coverage" not in plain and all("fit_data" not in r for r in plain["geometries"])


def test_colours_written_as_cxf3_read_back_as_the_same_cielab(tmp_path: Path) -> None:
    """`gonio color -o F.cxf` writes the multi-angle CIELAB as CxF3 (the reference as the
    Standard, the source as the Target) with the illuminant and observer of the colours'
    white; read back (gonio's CxF3 reader, a second parser of the same elements), every value
    and the ΔE00 summary are the ones printed."""
    import xml.etree.ElementTree as ET

    from gonio.color.cxf import read_cxf

    out = tmp_path / "pearl.cxf"
    args = ["color", "nbrdf:pearl-paint", "--reference", "nbrdf:gold-metallic-paint"]
    shown = _json(runner.invoke(app, [*args, "--json"]), code=1)  # FAIL: other paints
    assert runner.invoke(app, [*args, "-o", str(out)]).exit_code == 1 and out.is_file()
    back = read_cxf(out)
    assert back.samples == ("nbrdf:gold-metallic-paint", "nbrdf:pearl-paint")
    assert [g.name for g in back.geometries] == [g["name"] for g in shown["geometries"]]
    assert (back.illuminant, back.observer) == ("D65", "2")  # linear sRGB's white
    for k, rows in ((0, shown["reference"]["geometries"]), (1, shown["geometries"])):
        want = [[g["L"], g["a"], g["b"]] for g in rows]
        np.testing.assert_allclose(back.lab[k], want, rtol=1e-12)
    kinds = [
        o.get("ObjectType") for o in ET.parse(out).getroot().iter() if o.tag.endswith("}Object")
    ]
    assert kinds == ["Standard", "Target"]
    back_args = ["color", f"{out}#nbrdf:pearl-paint", "--reference",
                 f"{out}#nbrdf:gold-metallic-paint", "--json"]  # fmt: skip
    again = _json(runner.invoke(app, back_args), code=1)
    assert again["summary"]["dE00_max"] == pytest.approx(shown["summary"]["dE00_max"], rel=1e-9)


def test_cxf3_refuses_a_white_it_cannot_name_before_writing(tmp_path: Path) -> None:
    from gonio.color.cxf import standard_white
    from gonio.errors import GonioError

    assert standard_white([0.96422, 1.0, 0.82521]) == ("D50", "2")
    assert standard_white([0.94811, 1.0, 1.07304]) == ("D65", "10")
    with pytest.raises(GonioError, match="not a CIE standard illuminant"):
        standard_white([1.1, 1.0, 0.5])
    table = tmp_path / "t.csv"  # an XYZ table under a white no standard illuminant has
    meta = {"channels": "xyz", "white_xyz": [1.1, 1.0, 0.5]}
    SampleTable.from_in_plane([30.0], [30.0], [[0.1, 0.1, 0.05]], theta_l=[30.0], meta=meta).write(
        table
    )
    out = tmp_path / "t.cxf"
    res = runner.invoke(app, ["color", str(table), "-o", str(out)])
    assert res.exit_code == 2 and "not a CIE standard illuminant" in res.stderr
    assert not out.exists()


def test_gcms_json_says_how_the_spectra_were_integrated(tmp_path: Path) -> None:
    src = EXAMPLES.parent / "gcms_example.csv"
    args = ["gcms", str(src), "-o", str(tmp_path / "t.csv"), "--json"]
    doc = json.loads(runner.invoke(app, args).stdout)
    assert doc["integration"] == "ASTM E308 (E2022 weights at 10 nm)"  # 390-730 nm at 10 nm


def test_cxf3_names_fl11_of_a_10_nm_spectral_export(tmp_path: Path) -> None:
    """Integrated by the rectangle rule, a 10 nm export's FL11 white (Z 0.521) was no standard
    white, so its CxF3 could not be written; by ASTM E308 (Eq. SP.2) it is FL11's."""
    out = tmp_path / "fl11.cxf"
    src = f"{EXAMPLES / 'byk.cxf'}#batch-1"
    res = runner.invoke(
        app, ["color", src, "--illuminant", "FL11", "--observer", "10", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert "<cc:Illuminant>F11</cc:Illuminant>" in text and "10_Degree" in text


def test_a_tables_colours_are_labelled_as_the_fit_classifies_their_reach(tmp_path: Path) -> None:
    """One classification (gonio.color.tables.geometry_coverage) for `gonio color TABLE` and
    the fit: a geometry with samples within the tolerance but outside their (θh, θd) hull is
    'extrapolated' in both, and its row says so (it read 'interpolated (4 samples)')."""
    from gonio.color.tables import geometry_coverage
    from gonio.material import load_material, sample_material

    full = sample_material(load_material("nbrdf:pearl-paint"), theta_i=(45.0,), step=0.5)
    near = np.abs(full.theta_r) <= 10.0  # a short stretch of one sweep through 45as45
    table = full.select(near & (full.theta_l == 45.0))
    table.write(tmp_path / "short.csv")
    doc = _json(runner.invoke(app, ["color", str(tmp_path / "short.csv"), "--json"]))
    rows = {r["name"]: r for r in doc["geometries"]}
    assert [r["reach"] for r in doc["geometries"]] == geometry_coverage(table)
    assert rows["45as45"]["measured"] and rows["45as45"]["reach"] == "extrapolated"
    assert "outside their (θh, θd) hull: extrapolated" in rows["45as45"]["how"]


def test_a_comparison_missing_geometries_is_incomplete_not_a_pass(tmp_path: Path) -> None:
    """QC: every geometry asked for must be compared. A table that reaches two of the six
    E2194 geometries is INCOMPLETE (exit 1) even within tolerance, and one that reaches none
    says so in strict JSON (no NaN) instead of 'PASS over 0 geometries'."""
    from gonio.material import load_material, sample_material

    t = sample_material(
        load_material("nbrdf:pearl-paint"), geometry="capture", theta_l=(-20.0,), points=4000
    )
    t.write(tmp_path / "cap.csv")
    args = ["color", str(tmp_path / "cap.csv"), "--reference", "nbrdf:pearl-paint"]
    res = runner.invoke(app, [*args, "--tolerance", "dE00=50", "--json"])
    doc = json.loads(res.stdout, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    s = doc["summary"]
    assert res.exit_code == 1 and s["verdict"] == "INCOMPLETE" and not s["pass"]
    assert 0 < s["n"] < 6 and "45as15" in s["missing"] and "45as110" not in s["missing"]
    text = runner.invoke(app, [*args, "--tolerance", "dE00=50"])
    assert text.exit_code == 1 and "INCOMPLETE (not compared: " in text.stdout
    same = runner.invoke(app, ["color", "nbrdf:pearl-paint", "--reference", "nbrdf:pearl-paint"])
    assert same.exit_code == 0 and "PASS" in same.stdout
    none = runner.invoke(app, [*args, "--geometry", "45as15,45as25", "--json"])
    s = json.loads(none.stdout, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))["summary"]
    assert none.exit_code == 1 and s["n"] == 0 and s["dE00_mean"] is None
    assert s["verdict"] == "INCOMPLETE"


def test_fluorescent_illuminants_are_read_as_cxf3_and_instruments_spell_them(
    tmp_path: Path,
) -> None:
    """CxF3 and instruments write F11; colour-science knows FL11. Both spellings are read."""
    from gonio.color.cxf import read_cxf
    from gonio.sources.spectral_rgb import fluorescent_alias

    assert [fluorescent_alias(n) for n in ("F11", "f2", "FL7", "D65", "F13")] == [
        "FL11", "FL2", "FL7", "D65", "F13"
    ]  # fmt: skip
    out = tmp_path / "o.cxf"
    args = ["color", f"{EXAMPLES / 'byk.cxf'}#batch-1", "--reference", str(EXAMPLES / "byk.cxf")]
    assert runner.invoke(app, [*args, "-o", str(out)]).exit_code == 1  # FAIL, written
    f11 = tmp_path / "f11.cxf"
    f11.write_text(out.read_text().replace("<cc:Illuminant>D65", "<cc:Illuminant>F11"))
    assert read_cxf(f11).illuminant == "F11"
    res = runner.invoke(app, ["color", str(f11), "--json"])
    assert res.exit_code == 0, res.output
    spectral = runner.invoke(app, [*args[:2], "--illuminant", "F11", "--json"])
    assert spectral.exit_code == 0 and "illuminant FL11" in spectral.stderr


def test_colours_under_different_whites_are_not_compared(tmp_path: Path) -> None:
    """ma-t6_lab.csv holds D65/2° CIELAB, byk.cxf D65/10° spectra: a ΔE00 between them mixes
    viewing conditions, so it is refused (it printed a table and FAIL); under one observer it
    runs."""
    args = ["color", f"{EXAMPLES / 'ma-t6_lab.csv'}#cc-ibiza-sunset", "--reference",
            f"{EXAMPLES / 'byk.cxf'}#standard"]  # fmt: skip
    out = tmp_path / "mix.csv"
    res = runner.invoke(app, [*args, "-o", str(out)])
    assert res.exit_code == 2 and "are under different whites" in res.stderr
    assert "CIE 1964 10 Degree" in res.stderr and not out.exists()
    same = runner.invoke(app, [*args, "--observer", "2", "-o", str(out)])
    assert same.exit_code in (0, 1) and out.is_file(), same.output  # compared (PASS or FAIL)


def test_an_instrument_file_with_a_hash_in_its_name(tmp_path: Path) -> None:
    """QC lot numbers carry '#': 'lot#7.csv#SAMPLE' is the file 'lot#7.csv' (it was 'lot')."""
    from gonio.color.sources import split_sample

    lot = tmp_path / "lot#7.csv"
    lot.write_text((EXAMPLES / "ma-t6_lab.csv").read_text())
    assert split_sample(f"{lot}#cc-ibiza-sunset") == (str(lot), "cc-ibiza-sunset")
    assert split_sample(str(lot)) == (str(lot), None)
    assert split_sample("nbrdf:pearl-paint#reciprocal") == ("nbrdf:pearl-paint#reciprocal", None)
    a = _json(runner.invoke(app, ["color", f"{lot}#cc-ibiza-sunset", "--json"]))
    b = _json(runner.invoke(app, ["color", f"{EXAMPLES / 'ma-t6_lab.csv'}#cc-ibiza-sunset",
                                  "--json"]))  # fmt: skip
    assert a["geometries"] == b["geometries"]


def test_a_cxf3_file_mixing_observers_is_refused(tmp_path: Path) -> None:
    """Its colours were all read under the first ColorSpecification's observer."""
    text = (EXAMPLES / "byk.cxf").read_text()
    assert text.count("10_Degree") > 1
    mixed = tmp_path / "mixed.cxf"
    mixed.write_text(text.replace("10_Degree", "2_Degree", 1))
    res = runner.invoke(app, ["color", f"{mixed}#batch-1"])
    assert res.exit_code == 2 and "different illuminants / observers" in res.stderr
    assert "mixed.cxf" in res.stderr


def test_an_unknown_illuminant_in_an_instrument_header_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "badill.csv"
    bad.write_text(
        (EXAMPLES / "ma-t6_lab.csv").read_text().replace("illuminant: D65", "illuminant: D66")
    )
    res = runner.invoke(app, ["color", f"{bad}#cc-ibiza-sunset"])
    assert res.exit_code == 2 and "badill.csv: illuminant 'D66'" in res.stderr
