"""`gonio color` and `gonio fit` on multi-angle instrument files (MA-T6/BYK CSV, CxF3) through
the real typer app: reading, writing CxF3, illuminants and observers, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.samples import SampleTable

from .conftest import EXAMPLES, _json

runner = CliRunner()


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
