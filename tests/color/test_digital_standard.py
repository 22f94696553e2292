"""Digital standards: `gonio color MASTER -o standard.csv` (or `--json`) read back as
`--reference`, with its viewing conditions checked and garbage refused (docs/color.md)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "instrument"
MASTER = f"{EXAMPLES / 'byk.cxf'}#standard"  # spectral: integrated under any illuminant
BATCH = f"{EXAMPLES / 'byk.cxf'}#batch-1"


def _save(tmp_path: Path, source: str, ext: str, *opts: str) -> Path:
    """``gonio color SOURCE -o standard.csv`` or ``--json > standard.json``."""
    out = tmp_path / f"standard{ext}"
    if ext == ".json":
        res = runner.invoke(app, ["color", source, *opts, "--json"])
        assert res.exit_code == 0, res.output
        out.write_text(res.stdout)
    else:
        res = runner.invoke(app, ["color", source, *opts, "-o", str(out)])
        assert res.exit_code == 0, res.output
    return out


def _judge(source: str, standard: Path | str, *opts: str) -> tuple[int, dict]:
    res = runner.invoke(app, ["color", source, "--reference", str(standard), *opts, "--json"])
    return res.exit_code, (json.loads(res.stdout) if res.exit_code in (0, 1) else {})


@pytest.mark.parametrize("ext", [".csv", ".json", ".cxf"])
@pytest.mark.parametrize("source", [MASTER, "nbrdf:pearl-paint"])
def test_a_saved_standard_judges_its_own_source_at_de00_zero(
    tmp_path: Path, source: str, ext: str
) -> None:
    """Every format `gonio color` writes reads back as `--reference`: against the source it
    was saved from, ΔE00 = 0 at every geometry (exactly: the CIELAB is written as repr floats)
    and PASS. The CSV and JSON (before: no illuminant/observer, and not readable) name the
    illuminant, observer, white, geometries, source and gonio version."""
    from gonio import __version__

    std = _save(tmp_path, source, ext)
    code, doc = _judge(source, std)
    assert code == 0 and doc["summary"]["verdict"] == "PASS", doc
    assert doc["summary"]["dE00_max"] == 0.0 and doc["summary"]["n"] == 6
    assert [r["dE00"] for r in doc["geometries"]] == [0.0] * 6
    assert [[r[q] for q in "Lab"] for r in doc["reference"]["geometries"]] == [
        [r[q] for q in "Lab"] for r in doc["geometries"]
    ]
    if ext == ".cxf":
        return
    view = ("D65", "10") if source == MASTER else ("D65", "2")  # linear sRGB's white: D65/2
    if ext == ".csv":
        head = dict(
            line[2:].split(": ", 1) for line in std.read_text().splitlines() if line[:1] == "#"
        )
        assert (head["illuminant"], head["observer"]) == view
        assert head["geometries"].split() == [r["name"] for r in doc["geometries"]]
        assert head["format"] == "gonio color" and head["gonio_version"] == __version__
        assert head["source"] == source and len(head["white_xyz"].split()) == 3
    else:
        saved = json.loads(std.read_text())
        assert (saved["illuminant"], saved["observer"]) == view
        assert saved["format"] == "gonio color" and saved["gonio_version"] == __version__
    assert doc["reference"]["kind"] == "digital standard (CIELAB)"


@pytest.mark.parametrize("ext", [".csv", ".json"])
def test_a_d50_2_standard_is_refused_against_a_d65_10_batch(tmp_path: Path, ext: str) -> None:
    """A standard saved under D50/2° against a batch integrated under D65/10° mixes viewing
    conditions: refused (exit 2, nothing written), as for any other reference; asking for
    D65/10° of the standard's CIELAB is refused too; the batch under D50/2° is judged."""
    std = _save(tmp_path, MASTER, ext, "--illuminant", "D50", "--observer", "2")
    out = tmp_path / "verdict.csv"
    res = runner.invoke(app, ["color", BATCH, "--reference", str(std), "-o", str(out)])
    assert res.exit_code == 2 and "are under different whites" in res.stderr, res.output
    assert "D50, CIE 1931 2 Degree" in res.stderr and not out.exists()
    res = runner.invoke(
        app, ["color", BATCH, "--reference", str(std), "--illuminant", "D65", "-o", str(out)]
    )
    assert res.exit_code == 2 and "measured under D50 cannot be re-computed" in res.stderr
    assert not out.exists()
    code, doc = _judge(BATCH, std, "--illuminant", "D50", "--observer", "2")
    assert code == 1 and doc["summary"]["verdict"] == "FAIL" and doc["summary"]["n"] == 6


def _edit_csv(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        assert old in text
        return text.replace(old, new, 1)

    return edit


def _drop_row(name: str) -> Callable[[str], str]:
    return lambda text: "\n".join(r for r in text.splitlines() if not r.startswith(f"{name},"))


def _nan_l(text: str) -> str:
    lines = text.splitlines()
    k = next(i for i, r in enumerate(lines) if r.startswith("45as25,"))
    cells = lines[k].split(",")
    cells[4] = "nan"  # L
    lines[k] = ",".join(cells)
    return "\n".join(lines)


CSV_FAULTS = [
    (_nan_l, "line 13, column L: 'nan' is not finite"),
    (_drop_row("45as45"), "geometry 45as45 (in its header) has no row"),
    (
        _edit_csv("measured,L,a,b", "measured,Lstar,a,b"),
        "line 10: the header row lacks column(s) L",
    ),
    (_edit_csv("\n45as15,45,15,", "\n45as15,45,"), "line 12: 14 fields, the header has 15"),
    (_edit_csv("\n45as15,45,15,", "\n45sa15,45,15,"), "line 12: '45sa15' is not a geometry"),
    (_edit_csv("\n45as15,45,15,", "\n45as15,45,25,"), "line 12: aspecular_deg 25 disagrees"),
    (lambda t: t + t.splitlines()[-1] + "\n", "line 17: geometry 45as110 appears twice"),
    (_edit_csv("# illuminant: D65", "# illuminant: D50"), "illuminant D50, observer 10 but"),
    (_edit_csv("# observer: 10", "# observer: 7"), "observer '7': not a CIE standard observer"),
    (_edit_csv("# white_xyz: ", "# white_xyz: 0.9 "), "white_xyz ['0.9', "),
    (
        lambda t: "\n".join(r for r in t.splitlines() if not r.startswith("#")),
        "no illuminant, observer or white_xyz",
    ),
]


def _json_edit(change: Callable[[dict], None]) -> Callable[[str], str]:
    def edit(text: str) -> str:
        doc = json.loads(text)
        change(doc)
        return json.dumps(doc)

    return edit


JSON_FAULTS = [
    (_json_edit(lambda d: d["geometries"][2].update(L=float("nan"))), "geometries[2], column L"),
    (_json_edit(lambda d: d["geometries"].pop(3)), "geometry 45as45 (in its header) has no row"),
    (_json_edit(lambda d: d["geometries"][1].pop("b")), "geometries[1], column b: None"),
    (_json_edit(lambda d: d.update(observer="2")), "illuminant D65, observer 2 but"),
    (_json_edit(lambda d: d["geometries"][0].update(name="")), "geometries[0]: no geometry name"),
    # a file cut short (a full disk, a copy interrupted): said so, not "not a material file"
    (lambda t: t[: len(t) // 2], "invalid JSON, so not a whole gonio material or colour standard"),
]


FAULTS = [(".csv", *f) for f in CSV_FAULTS] + [(".json", *f) for f in JSON_FAULTS]


@pytest.mark.parametrize(("ext", "edit", "message"), FAULTS)
def test_a_garbage_standard_is_one_line_naming_file_and_row(
    tmp_path: Path, ext: str, edit: Callable[[str], str], message: str
) -> None:
    """Right columns, wrong contents (CSV or JSON): one stderr line naming the file (and the
    row), exit 2, no verdict file."""
    std = _save(tmp_path, MASTER, ext)
    bad = tmp_path / f"bad{ext}"
    bad.write_text(edit(std.read_text()))
    out = tmp_path / "verdict.csv"
    res = runner.invoke(app, ["color", BATCH, "--reference", str(bad), "-o", str(out)])
    assert res.exit_code == 2, res.output
    err = res.stderr.strip().splitlines()[-1]
    assert f"bad{ext}: " in err and message in err, res.stderr
    assert sum(line.startswith("gonio: error") for line in res.stderr.splitlines()) == 1
    assert not out.exists()


def test_a_geometry_the_master_did_not_reach_is_not_compared(tmp_path: Path) -> None:
    """A standard row with ``measured`` False (a table that did not reach the geometry) is
    read as no colour there: the batch is INCOMPLETE, not a PASS, and names it."""
    std = _save(tmp_path, MASTER, ".csv")
    lines = std.read_text().splitlines()
    k = next(i for i, r in enumerate(lines) if r.startswith("45as110,"))
    cells = lines[k].split(",")
    cells[3:9] = ["False", "", "", "", "", ""]
    lines[k] = ",".join(cells)
    std.write_text("\n".join(lines) + "\n")
    code, doc = _judge(MASTER, std)
    assert code == 1 and doc["summary"]["verdict"] == "INCOMPLETE"
    assert doc["summary"]["missing"] == ["45as110"] and doc["summary"]["dE00_max"] == 0.0


def _unmeasured(std: Path, names: tuple[str, ...]) -> Path:
    """The standard with the rows ``names`` marked not measured (no colour)."""
    lines = std.read_text().splitlines()
    for k, row in enumerate(lines):
        cells = row.split(",")
        if cells[0] in names:
            cells[3:9] = ["False", "", "", "", "", ""]
            lines[k] = ",".join(cells)
    std.write_text("\n".join(lines) + "\n")
    return std


def test_a_standard_fits_without_its_unmeasured_geometries(tmp_path: Path) -> None:
    """``gonio fit standard.csv``: a geometry the master did not reach is left out of the
    table, with a warning naming it (it was a NaN row: 'row 6, column R is NaN/inf'); a
    standard with no measured geometry is refused, and nothing is written."""
    std = _unmeasured(_save(tmp_path, MASTER, ".csv"), ("45as110",))
    out = tmp_path / "fit.json"
    res = runner.invoke(app, ["fit", str(std), "--model", "lafortune", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "45as110 not measured: left out of the fit" in res.output
    assert json.loads(out.read_text())["provenance"]["n_samples"] == 5
    every = ("45as-15", "45as15", "45as25", "45as45", "45as75", "45as110")
    none = _unmeasured(_save(tmp_path, MASTER, ".csv"), every)
    res = runner.invoke(
        app, ["fit", str(none), "--model", "lafortune", "-o", str(tmp_path / "n.json")]
    )
    assert res.exit_code != 0 and "no geometry has a colour" in res.output, res.output
    assert not (tmp_path / "n.json").exists()


def test_a_white_no_cie_illuminant_has_and_an_older_json_read_by_their_white(
    tmp_path: Path,
) -> None:
    """An XYZ table under a white no CIE illuminant has: its CSV standard (CxF3 refuses it)
    states only ``white_xyz`` and reads back at ΔE00 = 0, refusing a named illuminant. A
    ``--json`` of an older gonio (no names, but ``white_xyz``) is named by its white."""
    from gonio.samples import SampleTable

    meta = {"channels": "xyz", "white_xyz": [1.1, 1.0, 0.5]}
    fr = [[0.1, 0.1, 0.05], [0.2, 0.1, 0.1]]
    table = tmp_path / "t.csv"
    t = SampleTable.from_in_plane([30.0, 45.0], [30.0, 30.0], fr, theta_l=[30.0, 45.0], meta=meta)
    t.write(table)
    geo = ["--geometry", "30as0,45as15"]
    std = _save(tmp_path, str(table), ".csv", *geo)
    assert "# illuminant" not in std.read_text() and "# white_xyz: 1.1 1.0 0.5" in std.read_text()
    code, doc = _judge(str(table), std, *geo)
    assert code == 0 and doc["summary"]["dE00_max"] == 0.0 and doc["summary"]["n"] == 2
    res = runner.invoke(app, ["color", str(table), *geo, "--reference", str(std), "--illuminant",
                              "D65"])  # fmt: skip
    assert res.exit_code == 2 and "under white XYZ [1.1, 1.0, 0.5] cannot be" in res.stderr
    old = _save(tmp_path, "nbrdf:pearl-paint", ".json")
    doc = json.loads(old.read_text())
    for key in ("format", "gonio_version", "illuminant", "observer"):
        del doc[key]
    old.write_text(json.dumps(doc))
    code, doc = _judge("nbrdf:pearl-paint", old)
    assert code == 0 and doc["summary"]["dE00_max"] == 0.0


def test_a_standard_json_is_parsed_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``gonio color BATCH --reference std.json`` parses the standard once (it was three
    times: is it a standard, which kind of instrument file, then read), and so does
    ``gonio fit std.json`` (it was four: the CLI asked whether it is an instrument file)."""
    std = _save(tmp_path, MASTER, ".json")
    text, calls = std.read_text(), []
    loads = json.loads

    def counting(s, *a, **k):
        calls.append(s if isinstance(s, str) else s.decode("utf-8-sig"))
        return loads(s, *a, **k)

    monkeypatch.setattr(json, "loads", counting)
    code, _ = _judge(BATCH, std)
    assert code == 1 and sum(c.strip() == text.strip() for c in calls) == 1
    calls.clear()
    out = tmp_path / "fit.json"
    res = runner.invoke(app, ["fit", str(std), "--model", "lafortune", "-o", str(out)])
    assert res.exit_code == 0 and out.is_file(), res.output
    assert sum(c.strip() == text.strip() for c in calls) == 1


def test_a_standard_is_named_short_and_keeps_its_source_as_provenance(tmp_path: Path) -> None:
    """A standard's sample is its source's short name (``#SAMPLE``, the sample picked by
    default, else the file's stem), and the full source path is its provenance: written as
    ``sample`` beside ``source``, shown when it is judged against (the note, the printed
    'judged against' line, the JSON's ``reference.standard``), and ``std.csv#standard``
    selects it. Before, the sample was named by the full path. A standard without ``sample``
    (an older gonio's) is named by the short name of its ``source``."""
    std = _save(tmp_path, MASTER, ".csv")
    assert "# sample: standard\n" in std.read_text()
    assert f"# source: {MASTER}\n" in std.read_text()
    code, doc = _judge(BATCH, f"{std}#standard")
    assert code == 1 and doc["reference"]["sample"] == "standard"
    prov = doc["reference"]["standard"]
    assert prov["sample"] == "standard" and prov["source"] == MASTER
    assert prov["kind"] == "instrument (spectral)" and "gonio_version" in prov
    res = runner.invoke(app, ["color", BATCH, "--reference", str(std)])
    assert f"standard.csv: digital standard (CIELAB) 'standard' (saved from {MASTER}" in (
        res.stderr
    )
    assert f"judged against {std}: digital standard (CIELAB) 'standard'" in res.stdout
    first = f"{EXAMPLES / 'ma-t6_lab.csv'}"  # no #SAMPLE: its first sample is taken
    res = runner.invoke(app, ["color", first, "-o", str(tmp_path / "m.csv")])
    assert "# sample: cc-ibiza-sunset\n" in (tmp_path / "m.csv").read_text()
    res = runner.invoke(app, ["color", first, "-o", str(tmp_path / "m.cxf")])
    assert 'Name="cc-ibiza-sunset"' in (tmp_path / "m.cxf").read_text()
    old = tmp_path / "old.csv"
    old.write_text("".join(r for r in std.read_text().splitlines(True) if "# sample" not in r))
    code, doc = _judge(MASTER, old)
    assert code == 0 and doc["reference"]["sample"] == "standard"


@pytest.mark.parametrize("ext", [".csv", ".json"])
def test_a_comparison_is_refused_as_a_standard(tmp_path: Path, ext: str) -> None:
    """The output of ``gonio color BATCH --reference STD -o cmp.csv`` (or ``.json``) holds the
    batch's colours in its rows (the JSON's ``reference`` block is a copy): read back as
    ``--reference`` it judged the next sample against batch-1, silently (exit 1, 'FAIL'). It
    is refused, naming the sample and the standard to give instead (before its colours are
    computed: under --illuminant D50 the error was 'CIELAB measured under D65 cannot be
    re-computed'); as SOURCE it is the batch's colours, judged as the batch was."""
    std = _save(tmp_path, MASTER, ".csv")
    cmp = tmp_path / f"cmp{ext}"
    res = runner.invoke(app, ["color", BATCH, "--reference", str(std), "-o", str(cmp)])
    assert res.exit_code == 1 and cmp.is_file(), res.output
    out = tmp_path / "verdict.csv"
    res = runner.invoke(app, ["color", MASTER, "--reference", str(cmp), "-o", str(out)])
    assert res.exit_code == 2 and not out.exists(), res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and f"cmp{ext}: a comparison ('batch-1' judged against {std})" in err[0]
    assert f"Give the standard itself ({std}) as --reference" in err[0]
    d50 = runner.invoke(app, ["color", MASTER, "--reference", str(cmp), "--illuminant", "D50"])
    assert d50.exit_code == 2 and f"cmp{ext}: a comparison ('batch-1'" in d50.stderr  # not D65
    code, again = _judge(str(cmp), std)
    code0, first = _judge(BATCH, std)
    assert code == code0 == 1 and again["summary"]["dE00_max"] == first["summary"]["dE00_max"]
    assert again["kind"] == "comparison (CIELAB of its sample)"
    if ext == ".csv":  # an older gonio's comparison: no sample, tolerance or verdict lines
        drop = ("# sample", "# tolerance", "# verdict")
        old = tmp_path / "old.csv"
        old.write_text(
            "".join(r for r in cmp.read_text().splitlines(True) if not r.startswith(drop))
        )
        res = runner.invoke(app, ["color", MASTER, "--reference", str(old), "-o", str(out)])
        assert res.exit_code == 2 and not out.exists(), res.output
        assert f"old.csv: a comparison ('batch-1' judged against {std})" in res.stderr


def test_o_json_writes_the_json_a_standard_reads_back_from(tmp_path: Path) -> None:
    """``-o std.json`` writes what ``--json`` prints (``--json std.json`` is a usage error:
    ``--json`` is a flag), a standard judging its source at ΔE00 = 0."""
    out = tmp_path / "std.json"
    res = runner.invoke(app, ["color", MASTER, "-o", str(out), "--json"])
    assert res.exit_code == 0 and out.read_text() == res.stdout
    code, doc = _judge(MASTER, out)
    assert code == 0 and doc["summary"]["dE00_max"] == 0.0


@pytest.mark.parametrize("ext", [".csv", ".json"])
def test_a_standard_carries_its_tolerance_and_de00_weights(tmp_path: Path, ext: str) -> None:
    """``gonio color MASTER -o std --tolerance ... --de00-weights 2:1:1`` saves how batches are
    judged: a later ``--reference std`` without the options judges by them (a note says so),
    exactly as if they were given; an option given replaces the standard's (a note says so);
    without -o F.csv/.json the options still need --reference."""
    tol = "dE00=1.5; 45as-15:dE00=4,dL=2"
    std = _save(tmp_path, MASTER, ext, "--tolerance", tol, "--de00-weights", "2:1:1")
    text = std.read_text()
    assert ("# tolerance: dE00=1.5; 45as-15:dE00=4,dL=2" in text) == (ext == ".csv")
    (tmp_path / "p").mkdir()
    plain = _save(tmp_path / "p", MASTER, ext)  # the same master, saved without them
    saved = runner.invoke(app, ["color", BATCH, "--reference", str(std), "--json"])
    given = runner.invoke(app, ["color", BATCH, "--reference", str(plain), "--json",
                                "--tolerance", tol, "--de00-weights", "2:1:1"])  # fmt: skip
    assert saved.exit_code == given.exit_code and saved.exit_code in (0, 1), saved.output
    a, b = json.loads(saved.stdout), json.loads(given.stdout)
    assert a["tolerance"] == b["tolerance"] == {"dE00": 1.5, "by_geometry": {
        "45as-15": {"dE00": 4.0, "dL": 2.0}}}  # fmt: skip
    assert a["de00_weights"] == b["de00_weights"] == [2.0, 1.0, 1.0]
    assert [r["dE00"] for r in a["geometries"]] == [r["dE00"] for r in b["geometries"]]
    assert [r["pass"] for r in a["geometries"]] == [r["pass"] for r in b["geometries"]]
    assert "judged by the standard's own tolerance dE00=1.5; 45as-15:dE00=4,dL=2 and ΔE00 " \
        "kL:kC:kH 2:1:1" in saved.stderr  # fmt: skip
    # an option replaces the standard's: 1:1:1 judges larger ΔE00 than 2:1:1 where L* differs
    over = runner.invoke(app, ["color", BATCH, "--reference", str(std), "--json",
                               "--de00-weights", "1:1:1", "--tolerance", "3"])  # fmt: skip
    c = json.loads(over.stdout)
    assert c["de00_weights"] == [1.0, 1.0, 1.0] and c["tolerance"] == {"dE00": 3.0}
    assert "--de00-weights replaces the standard's own (2:1:1)" in over.stderr
    assert "--tolerance replaces the standard's own" in over.stderr
    assert max(r["dE00"] for r in c["geometries"]) > max(r["dE00"] for r in a["geometries"])
    # a limit at a geometry of the standard that this run does not ask for is not in the way
    (tmp_path / "w").mkdir()
    wide = _save(tmp_path / "w", MASTER, ext, "--geometry", "astm-e2539", "--tolerance",
                 "dE00=1; 15as-45:dE00=3")  # fmt: skip
    code, d = _judge(BATCH, wide)
    assert code in (0, 1) and d["tolerance"]["by_geometry"] == {"15as-45": {"dE00": 3.0}}
    res = runner.invoke(app, ["color", MASTER, "--tolerance", "1", "-o", str(tmp_path / "x.cxf")])
    assert res.exit_code == 2 and "or with -o F.csv / F.json" in res.stderr
    assert not (tmp_path / "x.cxf").exists()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("# tolerance: dE00=1", "# tolerance: dE00=x"), "its tolerance: "),
        (lambda t: t.replace("# tolerance: dE00=1", "# tolerance: 15as99:dE00=1"), "its tolerance"),
        (lambda t: t.replace("# de00_weights: 2:1:1", "# de00_weights: 2:1"), "its de00_weights"),
    ],
)
def test_a_standards_own_tolerance_is_checked_like_the_options(
    tmp_path: Path, edit: Callable[[str], str], message: str
) -> None:
    std = _save(tmp_path, MASTER, ".csv", "--tolerance", "dE00=1", "--de00-weights", "2:1:1")
    bad = tmp_path / "bad.csv"
    bad.write_text(edit(std.read_text()))
    out = tmp_path / "verdict.csv"
    res = runner.invoke(app, ["color", BATCH, "--reference", str(bad), "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert f"bad.csv: {message}" in res.stderr and not out.exists(), res.stderr
