"""Intervals and warnings where issue 13 wants them: `gonio fit --bootstrap N` (stdout, JSON,
the material file), `gonio eval` (printed from the material's provenance) and the HTML report;
bad bootstrap arguments -> one line, exit 2, no file, before any fitting."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color.geometry import GEOMETRY_SETS
from gonio.material import load_material
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry, read_table

runner = CliRunner()
WARD = {"rho_d": [0.3, 0.2, 0.1], "rho_s": [0.12, 0.08, 0.05], "alpha": 0.2}


def _noisy(model: str, params, points: int = 25, seed: int = 2) -> SampleTable:
    """The model on the capture geometry, 1 % + 0.2 %-of-peak noise, se_R/G/B stated."""
    wi, wo, tl = capture_geometry(points=points)
    fr = get_model(model).evaluate(wi, wo, params)
    se = 0.01 * fr + 0.002 * fr.max(axis=0)
    y = np.maximum(fr + se * np.random.default_rng(seed).standard_normal(fr.shape), 0.0)
    extra = {f"se_{c}": se[:, k] for k, c in enumerate("RGB")}
    return SampleTable.from_vectors(wi, wo, y, theta_l=tl, extra=extra)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> tuple[Path, Path, dict]:
    """`gonio fit --bootstrap 12 --json` of a Ward table with alpha bounded below its truth
    0.2 (so a bound warning is due), close enough that the model still fits within ~3x the
    noise (chi2_red < 10, checked below; further off, the fit would get no ΔE00 radii)."""
    d = tmp_path_factory.mktemp("unc")
    table = _noisy("ward", WARD).write(d / "t.csv")
    out = d / "m.json"
    args = ["fit", str(table), "--model", "ward", "--metric", "m2", "--optimizer", "hybrid"]
    args += ["--engine", "numpy", "--bounds", "alpha=0.01:0.18", "--bootstrap", "12"]
    res = runner.invoke(app, [*args, "--bootstrap-seed", "4", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return table, out, json.loads(res.stdout)


def test_fit_json_and_material_carry_both_intervals(fitted) -> None:
    _, out, summary = fitted
    prov = load_material(out).provenance
    names = get_model("ward").flat_names()
    for key in ("uncertainty", "bootstrap"):
        assert list(summary[key]["parameters"]) == names
        assert summary[key]["parameters"] == prov[key]["parameters"]
    assert "cov_search" not in summary["uncertainty"]  # the JSON summary leaves it out
    assert len(prov["uncertainty"]["cov_search"]) == len(names)
    assert prov["bootstrap"]["draws"] == 12 and prov["bootstrap"]["seed"] == 4
    for name, p in prov["uncertainty"]["parameters"].items():
        assert p["lower"] <= p["value"] <= p["upper"], name
    alpha = prov["uncertainty"]["parameters"]["alpha"]
    assert alpha["at_bound"] and (alpha["lower"], alpha["upper"]) == (0.01, 0.18)
    assert any(w.startswith("alpha = 0.18 ends at its upper bound") for w in prov["warnings"])
    assert prov["uncertainty"]["chi2_red"] < 10 and prov["uncertainty"]["color"]["geometries"]
    assert summary["warnings"] == prov["warnings"]


def test_eval_prints_the_intervals_and_warnings(fitted) -> None:
    table, out, _ = fitted
    res = runner.invoke(app, ["eval", str(out), str(table)])
    assert res.exit_code == 0, res.output
    prov = load_material(out).provenance
    assert "95% confidence intervals" in res.stdout
    for name, p in prov["uncertainty"]["parameters"].items():
        row = next(line for line in res.stdout.splitlines() if re.search(rf"\b{name}\b", line))
        if not p["at_bound"]:
            assert f"[{p['lower']:.4g}, {p['upper']:.4g}]" in row, row
    assert "ΔE00 at 95% (delta)" in res.stdout
    beyond = ", ".join(prov["coverage"]["extrapolated_geometries"])
    assert f"beyond the fitted data's (θh, θd) reach (extrapolated): {beyond}" in res.stdout
    warned = [line for line in res.stderr.splitlines() if line.startswith("gonio: warning:")]
    assert len(warned) == len(prov["warnings"]) >= 1
    js = json.loads(runner.invoke(app, ["eval", str(out), str(table), "--json"]).stdout)
    assert js["uncertainty"]["parameters"] == prov["uncertainty"]["parameters"]


def test_eval_says_the_warnings_are_the_fits_and_whether_on_this_table(fitted, tmp_path) -> None:
    table, out, _ = fitted
    own = runner.invoke(app, ["eval", str(out), str(table)])
    warned = [line for line in own.stderr.splitlines() if line.startswith("gonio: warning:")]
    assert warned and all("(the fit's, on its own data) " in line for line in warned)
    other = tmp_path / "other.csv"
    t = read_table(table)
    t.with_rgb(t.rgb * 1.5).write(other)
    res = runner.invoke(app, ["eval", str(out), str(other)])
    warned = [line for line in res.stderr.splitlines() if line.startswith("gonio: warning:")]
    assert warned and all("(the fit's, on its own data, not this table) " in w for w in warned)


def test_report_shows_intervals_colour_and_warnings(fitted, tmp_path) -> None:
    from gonio.report import write_report

    table, out, _ = fitted
    mat = load_material(out)
    page = write_report([mat], read_table(table), tmp_path / "r").read_text()
    text = html.unescape(page)
    assert "95% confidence intervals" in text
    for name, p in mat.provenance["bootstrap"]["parameters"].items():
        if not p["at_bound"]:
            assert f"[{p['lower']:.4g}, {p['upper']:.4g}]" in text, name
    geometries = mat.provenance["uncertainty"]["color"]["geometries"]
    assert [g["name"] for g in geometries] == [g.name for g in GEOMETRY_SETS["astm-e2194"]]
    for g in geometries:
        assert f"<th>{g['name']}</th>" in text
    for w in mat.provenance["warnings"]:
        assert f"Warning: {w}" in text
    cov = mat.provenance["coverage"]
    beyond = cov["extrapolated_geometries"]
    assert beyond  # the capture geometry does not reach 45as-15
    between = [n for n, c in cov["astm-e2194"].items() if c == "interpolated"]
    tail = f"; between sweeps or captures: {', '.join(between)}." if between else "."
    assert f"(extrapolated): {', '.join(beyond)}{tail}" in text


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--bootstrap", "1"], "at least 2 draws"),
        (["--bootstrap", "5", "--block", "0"], "block length"),
        (["--bootstrap", "5", "--workers", "0"], "workers"),
    ],
)
def test_bad_bootstrap_arguments(extra, match, tmp_path) -> None:
    table = _noisy("ward", WARD, points=8).write(tmp_path / "t.csv")
    out = tmp_path / "m.json"
    res = runner.invoke(app, ["fit", str(table), "--model", "ward", "-o", str(out), *extra])
    assert res.exit_code == 2, res.output
    assert match in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_extrapolated_geometries_come_with_what_to_measure(fitted, tmp_path) -> None:
    """The advice names the sweeps' incidences for the E2194 geometries beyond or between
    the data, and a sweep at that incidence holds the geometry: a table with it no longer
    extrapolates there."""
    from gonio.color.tables import geometry_coverage, measurement_advice
    from gonio.material import sample_material
    from gonio.report import write_report

    table, out, _ = fitted
    prov = load_material(out).provenance
    beyond = prov["coverage"]["extrapolated_geometries"]
    unmeasured = [n for n, c in prov["coverage"]["astm-e2194"].items() if c != "measured"]
    assert beyond and set(beyond) <= set(unmeasured)
    advice = measurement_advice(unmeasured)
    res = runner.invoke(app, ["eval", str(out), str(table)])
    assert advice in " ".join(res.stdout.split()), res.stdout
    page = write_report([load_material(out)], read_table(table), tmp_path / "r").read_text()
    assert "T" + advice[1:] in html.unescape(page)
    assert measurement_advice(["45as-15", "15as-45", "45as110"]).startswith(
        "to measure them: in-plane sweeps at θi = 15°, 45°,"
    )
    assert measurement_advice([]) == ""
    mat = load_material("nbrdf:pearl-paint")
    paper = sample_material(mat, geometry="in-plane")
    plus = sample_material(mat, geometry="in-plane", theta_i=(0.0, 20.0, 30.0, 40.0, 45.0))
    names = ["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"]
    before = dict(zip(names, geometry_coverage(paper), strict=True))
    after = dict(zip(names, geometry_coverage(plus), strict=True))
    assert before["45as-15"] == "extrapolated" and after["45as-15"] == "measured"
    assert before["45as110"] == "interpolated" and after["45as110"] == "measured"


def test_a_model_that_misses_its_data_gets_a_note_instead_of_radii(tmp_path) -> None:
    """ABC on the in-plane sweeps of a measured paint (the neural gold-metallic-paint) whose
    se_R/G/B are its 1 % noise: chi2_red ~ 1e4, far above 10. The record, `gonio fit` and
    `gonio eval` then say why there is no ΔE00 radius (a radius from the covariance scaled by
    chi2_red describes the misfit: 7.6-212 ΔE00 in the demo) and warn; the bootstrap still gives
    radii. Ward on its own noisy table keeps its radii and has no such warning."""
    import dataclasses

    from gonio.material import sample_material

    nbrdf = load_material("nbrdf:gold-metallic-paint")
    paint = sample_material(nbrdf, points=60, noise=0.01, seed=3)
    extra = {f"se_{c}": 0.01 * paint.rgb[:, k] for k, c in enumerate("RGB")}
    tables = {
        "abc": dataclasses.replace(paint, extra=extra),
        "ward": _noisy("ward", WARD),
    }
    common = ["--metric", "m2", "--optimizer", "hybrid", "--engine", "numpy", "--json"]
    records = {}
    for model, extra_args in (("abc", ["--bootstrap", "8"]), ("ward", [])):
        table = tables[model].write(tmp_path / f"{model}.csv")
        out = tmp_path / f"{model}.json"
        args = ["fit", str(table), "--model", model, *common, *extra_args, "-o", str(out)]
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        records[model] = load_material(out).provenance
    misfit, own = records["abc"], records["ward"]
    assert misfit["uncertainty"]["chi2_red"] > 100 and own["uncertainty"]["chi2_red"] < 10
    note = misfit["uncertainty"]["color"]
    assert "geometries" not in note and note["note"].startswith("no ΔE00 radius")
    assert any(w.startswith("the model misses the data") for w in misfit["warnings"])
    assert not any(w.startswith("the model misses the data") for w in own["warnings"])
    assert len(own["uncertainty"]["color"]["geometries"]) == 6
    boot = misfit["bootstrap"]["color"]["geometries"]
    assert len(boot) == 6 and all(np.isfinite(g["dE00"]) for g in boot)
    res = runner.invoke(app, ["eval", str(tmp_path / "abc.json"), str(tmp_path / "abc.csv")])
    assert res.exit_code == 0, res.output
    flat = " ".join(res.output.split())
    assert "no ΔE00 radius: the model misses the data" in flat
    assert "ΔE00 at 95% (bootstrap)" in flat


def test_a_misfit_in_camera_rgb_keeps_the_colour_note() -> None:
    """Camera RGB has no colour without a characterisation: that note stays, misfit or not."""
    import dataclasses

    from gonio.fit import fit
    from gonio.material import sample_material

    paint = sample_material(
        load_material("nbrdf:gold-metallic-paint"), points=60, noise=0.01, seed=3
    )
    extra = {f"se_{c}": 0.01 * paint.rgb[:, k] for k, c in enumerate("RGB")}
    table = dataclasses.replace(paint, extra=extra, meta={**paint.meta, "channels": "camera_rgb"})
    prov = fit(table, "abc", "m2", "hybrid", seed=1, engine="numpy").material.provenance
    assert prov["uncertainty"]["chi2_red"] > 100
    assert prov["uncertainty"]["color"]["note"].startswith("no colour uncertainty: camera_rgb")
    assert any(w.startswith("the model misses the data") for w in prov["warnings"])


def test_e2539_geometries_between_the_sweeps_are_named_with_what_to_measure(
    fitted, tmp_path
) -> None:
    """The paper's sweeps (0, 20, 30, 40°) hold E2539's 15° set only partly: 15as-45 and
    15as80 lie between them (3.5° from a sample). The coverage record says so, `gonio eval`
    prints it with the 15° sweep to add, and a table with that sweep measures them all."""
    from gonio.color.tables import e2539_reach
    from gonio.fit.diagnostics import data_coverage
    from gonio.material import sample_material

    mat = load_material("nbrdf:pearl-paint")
    paper = data_coverage(sample_material(mat, geometry="in-plane"))
    fifteen = [g.name for g in GEOMETRY_SETS["astm-e2539"] if g.illumination_deg == 15.0]
    assert set(paper["astm-e2539"]) >= set(fifteen) and len(fifteen) == 5
    between = [n for n in fifteen if paper["astm-e2539"][n] == "interpolated"]
    assert between == ["15as-45", "15as80"]
    line = e2539_reach(paper)
    assert line.startswith("E2539 15° geometries between sweeps: 15as-45, 15as80; to measure")
    assert "θi = 15°" in line
    plus = sample_material(mat, geometry="in-plane", theta_i=(0.0, 15.0, 20.0, 30.0, 40.0))
    assert e2539_reach(data_coverage(plus)) == ""
    table, out, _ = fitted  # the capture geometry: some of the 15° set is not measured
    shown = e2539_reach(load_material(out).provenance["coverage"])
    res = runner.invoke(app, ["eval", str(out), str(table)])
    assert shown and shown in " ".join(res.stdout.split())
    from gonio.report import write_report

    page = write_report([load_material(out)], read_table(table), tmp_path / "r").read_text()
    assert shown in html.unescape(page)


def test_geometries_between_the_sweeps_get_the_advice_too() -> None:
    """A geometry between the sweeps (45as110 on the paper's) is as unmeasured as one beyond
    them: the advice names it, in E2194's order; with none unmeasured there is no advice.
    The CLI and the report print these same lines (`coverage_lines`, one definition)."""
    from gonio.color.tables import coverage_lines, measurement_advice
    from gonio.fit.diagnostics import data_coverage
    from gonio.material import sample_material

    paper = data_coverage(sample_material(load_material("nbrdf:pearl-paint"), geometry="in-plane"))
    lines = coverage_lines(paper)
    assert lines[0].endswith("(extrapolated): 45as-15; between sweeps or captures: 45as110")
    assert lines[1] == measurement_advice(["45as-15", "45as110"])
    only_between = {
        "extrapolated_geometries": [],
        "astm-e2194": {g.name: "measured" for g in GEOMETRY_SETS["astm-e2194"]}
        | {"45as110": "interpolated"},
    }
    assert coverage_lines(only_between)[1] == measurement_advice(["45as110"])
    measured = {**only_between, "astm-e2194": dict.fromkeys(only_between["astm-e2194"], "measured")}
    assert coverage_lines(measured) == [
        "E2194 geometries beyond the fitted data's (θh, θd) reach (extrapolated): none"
    ]
