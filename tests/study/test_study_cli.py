"""``gonio study`` end to end through the CLI: outputs, Eq. 12 check, resumability, bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import colour
import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.material import load_material
from gonio.samples import read_table
from gonio.study.colors import GEOMETRY_NAMES
from gonio.study.demo import BUILTIN_DIR
from gonio.study.lock import LOCK_NAME
from study.study_helpers import FIT, hand_de00, study_text, write_inputs

runner = CliRunner()


@pytest.fixture
def study(tmp_path: Path) -> Path:
    write_inputs(tmp_path)
    path = tmp_path / "study.toml"
    path.write_text(study_text())
    return path


def run(*args: str) -> object:
    return runner.invoke(app, [str(a) for a in args])


def snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    return {
        str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != LOCK_NAME  # the lock records who runs: it changes
    }


@pytest.mark.slow
def test_tiny_study_end_to_end_and_resume(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = run("study", study, "-o", out, "--quiet", "--workers", "2")  # the process pool
    assert res.exit_code == 0, res.output
    with (out / "err_table.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["sample"], r["metric"]) for r in rows] == [
        ("shiny", "m1"), ("shiny", "m2"), ("matte", "m1"), ("matte", "m2")
    ]  # fmt: skip
    for col in ("M1", "M2", "Err", "Err_R", "M1_B", "time_s", "cost", "subset", "optimizer"):
        assert col in rows[0]
    for r in rows:
        # Independent check of the Err column: Eq. 12 by hand from the written material JSON
        mat = load_material(out / "materials" / f"{r['job']}.json")
        table = read_table(tmp_path / f"{r['sample']}.csv")
        fm, fe = table.rgb, mat.evaluate(table.wi, table.wo)
        err = np.mean(np.mean(np.abs(fm - fe), axis=0) / fm.max(axis=0))
        assert float(r["Err"]) == pytest.approx(err, rel=1e-5)
        m1 = np.sum(np.sqrt(np.mean(((fm - fe) * table.cos_i[:, None]) ** 2, axis=0)))
        assert float(r["M1"]) == pytest.approx(m1, rel=1e-5)
        # ΔE00 columns by hand: model_rgb read as linear sRGB (D65), CIEDE2000 by colour-science
        cs = colour.RGB_COLOURSPACES["sRGB"]
        lab_m, lab_e = (
            colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.pi * f, cs), cs.whitepoint) for f in (fm, fe)
        )
        de = colour.delta_E(lab_m, lab_e, method="CIE 2000")
        assert float(r["dE00_mean"]) == pytest.approx(de.mean(), rel=1e-4)
        assert float(r["dE00_max"]) == pytest.approx(de.max(), rel=1e-4)
        # "all" fits all rows: the final cost is the metric on the evaluation data
        assert float(r["cost"]) == pytest.approx(float(r[r["metric"].upper()]), rel=1e-5)
        # every study fit carries its intervals and warnings (issue 13)
        unc = mat.provenance["uncertainty"]
        assert list(unc["parameters"]) == mat.model.flat_names()
        assert isinstance(mat.provenance["warnings"], list)
    with (out / "subset_table.csv").open() as fh:
        pivot = list(csv.DictReader(fh))
    assert [(p["sample"], p["metric"], p["Err θL = all"]) for p in pivot] == [
        (r["sample"], r["metric"], r["Err"]) for r in rows
    ]
    # the ΔE00 column of the pivot is the err_table's (checked by hand above)
    assert [p["dE00_mean θL = all"] for p in pivot] == [r["dE00_mean"] for r in rows]
    assert list(pivot[0])[-2:] == ["Err θL = all", "dE00_mean θL = all"]
    # the report's summary shows mean / max ΔE00 beside Err, and the study draws its bars
    index = (out / "index.html").read_text()
    for r in rows:
        cell = f"{float(r['dE00_mean']):.3g} / {float(r['dE00_max']):.3g}"
        assert f'<td class="n">{cell}</td>' in index, cell
    assert (out / "figures" / "de00-abc.png").is_file()
    assert (out / "index.html").read_text().count("shiny") > 0
    assert "95% confidence intervals" in (out / "index.html").read_text()
    assert (out / "figures" / "err-abc.png").is_file()
    assert (out / "figures" / "slices-matte-abc-m2.png").is_file()
    before = snapshot(out)
    again = run("study", study, "-o", out, "--json")
    assert again.exit_code == 0, again.output
    assert snapshot(out) == before, "a rerun of a finished study must not touch any output"
    assert "4 already done" in again.output or json.loads(again.stdout)["rows"]


def test_changed_settings_never_overwrite_finished_results(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run("study", study, "-o", out, "--quiet").exit_code == 0
    before = snapshot(out / "jobs")
    study.write_text(study_text(fit=FIT.replace("16", "20")))
    res = run("study", study, "-o", out)  # with progress output: still one line
    assert res.exit_code == 2
    assert "other settings" in res.output and len(res.output.strip().splitlines()) == 1
    assert snapshot(out / "jobs") == before


BAD = {
    "missing file": (lambda t: t.replace('"matte.csv"', '"nope.csv"'), "no such file"),
    "unknown model": (lambda t: t.replace('["abc"]', '["abcd"]'), "unknown model 'abcd'"),
    "unknown metric": (lambda t: t.replace('"m2"]', '"m9"]'), "unknown metric 'm9'"),
    "unknown optimiser": (lambda t: t.replace('["ga"]', '["annealing"]'), "annealing"),
    "unknown subset": (lambda t: t.replace('["all"]', '["theta7"]'), "unknown subset 'theta7'"),
    "no gcms data": (lambda t: t.replace('["all"]', '["gcms"]'), "has no gcms data"),
    "duplicate job": (
        lambda t: t.replace("[report]", '[[fits]]\nsamples = ["shiny"]\nmetrics = ["m1"]\n'
                            "[report]"),
        "duplicate job name 'shiny--abc--m1--all--ga--s1'",
    ),
    "duplicate sample": (lambda t: t.replace('name = "matte"', 'name = "shiny"'),
                         "duplicate sample name 'shiny'"),
    "unknown key": (lambda t: t.replace("[[fits]]", "[[fits]]\nmodel = 'abc'"), "unknown key"),
    "unknown fit option": (lambda t: t.replace("[fit]", "[fit]\ngenerations = 3"),
                           "unknown fit option 'generations'"),
    "bad toml": (lambda t: t + "\n[[[", "not a valid TOML"),
    "unknown sample option": (
        lambda t: t.replace('table = "matte.csv"', 'table = "matte.csv"\noptions = {points = 3}'),
        "unknown key 'points'",
    ),
    "unknown simulate option": (
        lambda t: t.replace('table = "matte.csv"',
                            'table = "matte.csv"\noptions = {simulate = {pixels = 3}}'),
        "unknown key 'pixels'",
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_files_exit_2_with_one_line(case: str, study: Path, tmp_path: Path) -> None:
    change, message = BAD[case]
    study.write_text(change(study_text()))
    out = tmp_path / "out"
    res = run("study", study, "-o", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert len(res.output.strip().splitlines()) == 1, res.output
    assert not out.exists(), "validation happens before anything is written"


def test_missing_study_file_and_dead_scheduler(study: Path, tmp_path: Path) -> None:
    res = run("study", tmp_path / "none.toml", "-o", tmp_path / "out")
    assert res.exit_code == 2 and "no such study file" in res.output
    res = run("study", study, "-o", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:9",
              "--timeout", "1")  # fmt: skip
    assert res.exit_code == 2 and "did not answer within 1 s" in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_demo_quick_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    res = run("demo", "-o", out, "--quick", "--quiet")
    assert res.exit_code == 0, res.output
    assert f"report: {(out / 'index.html').resolve()}" in res.output.replace("\n", "")
    with (out / "err_table.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # per-channel lobes, thin film, the colour table and its fine-knot variant (Eq. CT.2)
    gonio = ("abc_rgb", "thin_film", "ggx_table2", "ggx_table2f")
    assert {(r["sample"], r["model"], r["metric"]) for r in rows} == {
        (s, m, k) for s in ("gold", "blue-green") for m in ("abc", "lafortune")
        for k in ("m1", "m2")
    } | {(s, m, "m2") for s in ("gold", "blue-green") for m in gonio}  # fmt: skip
    de = {(r["sample"], r["model"], r["metric"]): float(r["dE00_mean"]) for r in rows}
    for s in ("gold", "blue-green"):  # measured materials: the colour table follows the hue
        assert de[(s, "ggx_table2", "m2")] < 0.5 * de[(s, "abc", "m2")], de
    e2194 = {(r["sample"], r["model"], r["metric"]): r for r in rows}
    for g in ("45as75", "45as110"):  # where the captures reach, the fine knots follow the paint
        fine = {
            s: float(e2194[(s, "ggx_table2f", "m2")][f"dE00_{g}"]) for s in ("gold", "blue-green")
        }
        coarse = float(e2194[("blue-green", "ggx_table2", "m2")][f"dE00_{g}"])
        assert fine["blue-green"] < coarse and fine["gold"] <= 1.0, (g, fine, coarse)
    # ΔE00 per ASTM E2194 geometry against the truth material, for every fit; the paper's
    # captures reach theta_d <= 20 deg: the four geometries beyond are marked extrapolated
    for r in rows:
        assert r["extrapolated"] == "45as-15 45as15 45as25 45as45", r["job"]
        values = [float(r[f"dE00_{g}"]) for g in GEOMETRY_NAMES]
        assert float(r["dE00_E2194_mean"]) == pytest.approx(np.mean(values), rel=1e-5)
        assert float(r["dE00_E2194_max"]) == pytest.approx(max(values), rel=1e-5)
    for r in (r for r in rows if r["metric"] == "m2" and r["model"] in ("abc", "thin_film")):
        fitted = load_material(out / "materials" / f"{r['job']}.json")
        truth = load_material(BUILTIN_DIR / f"{r['sample']}.json")
        for g in GEOMETRY_NAMES:  # each cell by hand (colour-science), from the JSON
            hand = hand_de00(fitted, truth, float(g.split("as")[1]))
            assert float(r[f"dE00_{g}"]) == pytest.approx(hand, rel=1e-4, abs=1e-4), (r, g)
    with (out / "subset_table.csv").open() as fh:
        assert "dE00_E2194_mean θL = all" in next(csv.reader(fh))
    for s in ("gold", "blue-green"):
        # the simulated capture, measured, agrees with the material it was rendered from
        rig = out / "captures" / s / "rig.toml"
        assert rig.is_file() and len(list(rig.parent.glob("*.tiff"))) == 4
        table = read_table(out / "data" / f"{s}.capture.npz")
        assert table.theta_l_values() == [-40.0, -30.0, -20.0, 0.0]
        truth = load_material(BUILTIN_DIR / f"{s}.json")
        ref = truth.evaluate(table.wi, table.wo)
        ok = table.mask[:, None] & (ref > 1e-6)  # measured (neural) BRDFs reach 0 in places
        assert ok.mean() > 0.5
        ratio = table.rgb[ok] / ref[ok]
        assert np.median(np.abs(ratio - 1.0)) < 0.02
        assert (out / "renders" / f"{s}--reference.png").is_file()
    assert len(list((out / "renders").glob("*.png"))) == 16 + 2  # every fit, two references
    for m in gonio:  # the new models rendered by the Mitsuba plugins too
        assert (out / "renders" / f"blue-green--{m}--m2--all--hybrid--s1.png").is_file()
    html = (out / "index.html").read_text()
    assert "blue-green" in html and "lafortune" in html.lower()
    angles = html[html.index('<section id="angles">') :].split("</section>")[0]
    assert angles.count("<tr>") == len(rows) + 1  # header + one row per fit
    assert angles.count('class="n extrapolated"') == 4 * len(rows)
