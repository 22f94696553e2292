"""`gonio color` through the real typer app: colours of materials and tables, ΔE00 and
pass/fail against a reference, tolerances, plots, reciprocity, bad input."""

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
        ("dE00=inf", "dE00 must be a finite number > 0 (not inf)"),  # it passed everything
        ("dE00=1;45as15:dL=nan", "dL must be a finite number > 0 (not nan)"),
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
    # without --reference it is saved in a standard (-o F.csv/.json, --json), else refused
    plot = tmp_path / "p.png"
    res = runner.invoke(
        app, ["color", "nbrdf:pearl-paint", "--tolerance", "1", "--plot", str(plot)]
    )
    assert res.exit_code == 2 and "--tolerance applies only with --reference" in res.stderr
    assert not plot.exists()
    res = runner.invoke(
        app, ["color", "nbrdf:pearl-paint", "--tolerance", tolerance, "-o", str(out)]
    )
    assert res.exit_code == 2 and message in res.stderr and not out.exists()  # checked there too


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


def test_a_comparison_says_what_it_was_judged_by_and_which_side_lacks_a_geometry(
    tmp_path: Path,
) -> None:
    """A comparison read in a spreadsheet or a log is self-contained: the CSV names its
    reference, its tolerance (as ``--tolerance`` reads it back) and its verdict; the printed
    summary names the standard and the limits; a geometry not compared says which side has
    no colour there (the JSON: ``missing_in_reference`` / ``missing_in_source``)."""
    from gonio.color.tolerance import parse_tolerance, tolerance_text

    std = tmp_path / "std.csv"
    master, batch = (f"{EXAMPLES / 'byk.cxf'}#{s}" for s in ("standard", "batch-1"))
    assert runner.invoke(app, ["color", master, "-o", str(std)]).exit_code == 0  # E2194 only
    tol = "dE00=1,dL=0.8; 45as-15:dE00=3"
    args = ["color", batch, "--geometry", "astm-e2539", "--reference", str(std), "--tolerance", tol]
    out = tmp_path / "cmp.csv"
    res = runner.invoke(app, [*args, "-o", str(out)])
    assert res.exit_code == 1, res.output
    head = dict(r[2:].split(": ", 1) for r in out.read_text().splitlines() if r[:1] == "#")
    assert head["reference"] == str(std) and head["verdict"] == "FAIL"
    assert head["tolerance"] == "dE00=1,dL=0.8; 45as-15:dE00=3,dL=0.8"
    assert parse_tolerance(head["tolerance"]) == parse_tolerance(tol)
    extra = [g.name for g in GEOMETRY_SETS["astm-e2539"][6:]]
    assert f"(not compared: {', '.join(extra)}: the reference has no colour there)" in res.stdout
    assert f"judged against {std}: digital standard (CIELAB) 'standard'" in res.stdout
    assert "tolerance dE00=1,dL=0.8; 45as-15:dE00=3,dL=0.8" in res.stdout
    s = _json(runner.invoke(app, [*args, "--json"]), code=1)["summary"]
    assert s["missing_in_reference"] == extra and s["missing_in_source"] == []
    assert tolerance_text({"dE00": 1.0}) == "dE00=1"
    odd = parse_tolerance("dE00=1.2345678,dH=0.1; 45as15:dL=0.30000000000000004")
    assert parse_tolerance(tolerance_text(odd)) == odd  # exact: it read '1.23457' (:g)


def test_de00_weights_judge_with_the_parametric_factors_and_say_so(tmp_path: Path) -> None:
    """``--de00-weights 2:1:1`` (textiles, effect coatings) judges with ΔE00 at kL = 2: each
    geometry's ΔE00 is Eq. 22 of the same two colours at those factors (recomputed here from
    the printed L*, a*, b* of both sides), lower where lightness differs, so a batch that fails
    1:1:1 can pass 2:1:1; the CSV, the JSON and the summary name the factors."""
    from gonio.color import delta_e00

    master, batch = (f"{EXAMPLES / 'byk.cxf'}#{s}" for s in ("standard", "batch-1"))
    args = ["color", batch, "--reference", master, "--json"]
    one = _json(runner.invoke(app, args), code=1)
    res = runner.invoke(app, [*args, "--de00-weights", "2:1:1"])
    two = json.loads(res.stdout)
    assert one["de00_weights"] == [1.0, 1.0, 1.0] and two["de00_weights"] == [2.0, 1.0, 1.0]
    lab = np.array([[r[k] for k in "Lab"] for r in two["geometries"]])
    ref = np.array([[r[k] for k in "Lab"] for r in two["reference"]["geometries"]])
    got = np.array([r["dE00"] for r in two["geometries"]])
    np.testing.assert_allclose(got, delta_e00(ref, lab, (2.0, 1.0, 1.0)), atol=1e-9)
    base = np.array([r["dE00"] for r in one["geometries"]])
    dl = np.abs([r["dL"] for r in one["geometries"]])
    assert np.any(dl > 0.5) and np.all(got <= base + 1e-12)
    assert np.all(got[dl > 0.5] < base[dl > 0.5] - 0.05)
    assert [r["dL"] for r in two["geometries"]] == [r["dL"] for r in one["geometries"]]
    # a limit between the two: FAIL at 1:1:1, PASS at 2:1:1
    limit = f"dE00={(one['summary']['dE00_max'] + two['summary']['dE00_max']) / 2:.4f}"
    assert two["summary"]["dE00_max"] < one["summary"]["dE00_max"]
    out = tmp_path / "cmp.csv"
    res = runner.invoke(
        app, [*args[:-1], "--tolerance", limit, "--de00-weights", "2:1:1", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "ΔE00(2:1:1) mean" in res.stdout and "ΔE00 kL:kC:kH 2:1:1" in res.stdout
    head = dict(r[2:].split(": ", 1) for r in out.read_text().splitlines() if r[:1] == "#")
    assert head["de00_weights"] == "2:1:1" and head["verdict"] == "PASS"
    assert runner.invoke(app, [*args[:-1], "--tolerance", limit]).exit_code == 1


@pytest.mark.parametrize("weights", ["2:1", "2:1:0", "2:x:1", "1:1:inf", "-1:1:1"])
def test_bad_de00_weights_are_one_line_exit_2_nothing_written(tmp_path: Path, weights) -> None:
    out = tmp_path / "c.csv"
    args = [
        "color",
        "nbrdf:pearl-paint",
        "--reference",
        "nbrdf:blue-metallic-paint",
        "-o",
        str(out),
    ]
    res = runner.invoke(app, [*args, f"--de00-weights={weights}"])
    assert res.exit_code == 2 and "give kL:kC:kH" in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()
    res = runner.invoke(app, ["color", "nbrdf:pearl-paint", "--de00-weights", "2:1:1"])
    assert res.exit_code == 2 and "--de00-weights applies only with --reference" in res.stderr
