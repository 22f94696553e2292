"""``gonio color`` (multi-angle CIELAB, ΔE00, flop index) and ``gonio characterise``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from .common import ExitCode, console, err_console, guarded, json_text, print_json

GEOMETRY_HELP = "astm-e2194, astm-e2539, din6175-2 or a list such as 45as15,45as110."
CHAR_HELP = "Camera RGB -> XYZ: nikon-d200, a sensitivity file, chart.toml or matrix.json."


def _note(text: str) -> None:
    err_console.print(f"gonio: note: {text}", highlight=False, soft_wrap=True)


@guarded
def color_command(
    source: str = typer.Argument(
        ...,
        help="Material JSON, nbrdf:NAME, sample table, instrument CSV/CxF3 (file.csv#SAMPLE), "
        "or a rig file (rig.toml: which geometries its captures reach).",
    ),
    geometry: str = typer.Option("astm-e2194", "--geometry", help=GEOMETRY_HELP),
    illuminant: str | None = typer.Option(
        None,
        "--illuminant",
        help="CIE illuminant for spectral data and characterisations (default D65).",
    ),
    observer: str | None = typer.Option(
        None, "--observer", help="2 (CIE 1931) or 10 (CIE 1964, default)."
    ),
    reference: str | None = typer.Option(
        None,
        "--reference",
        help="Reference (standard): same kinds as SOURCE, or a digital standard that -o "
        "(.csv/.cxf) or --json wrote.",
    ),
    tolerance: str | None = typer.Option(
        None,
        "--tolerance",
        help="Pass/fail against --reference: 1.0 (ΔE00, default), dE00=1,dL=..,dC=..,dH=.., "
        "per geometry of --geometry 'dE00=1; 45as15:dE00=2' (each key once)",
    ),
    de00_weights: str | None = typer.Option(
        None,
        "--de00-weights",
        help="ΔE00 parametric factors kL:kC:kH against --reference (CIE 142): 1:1:1 "
        "(default), 2:1:1 (textiles, effect coatings: lightness weighs half).",
    ),
    characterisation: str | None = typer.Option(None, "--characterisation", help=CHAR_HELP),
    table_tolerance: float = typer.Option(
        2.0, "--table-tolerance", help="Tables: max distance (deg) in (theta_h, theta_d)."
    ),
    reciprocity: bool = typer.Option(
        False,
        "--reciprocity",
        help="Materials: ΔE00 between f(wi, wo) and f(wo, wi) per geometry (0 if reciprocal).",
    ),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
    output: Path | None = typer.Option(
        None,
        "-o",
        "--output",
        help="Write the rows as CSV (.csv, with its illuminant, observer and white: a digital "
        "standard for --reference), the --json document (.json: a standard too), or the "
        "CIELAB per geometry as multi-angle CxF3 (.cxf: the source, and --reference as the "
        "standard).",
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="Figure (.png/.svg/.pdf): L*, a*, b*, C* vs angle, a*b*, swatches."
    ),
) -> ExitCode | None:
    """CIELAB, C*ab, h_ab per multi-angle geometry, flop index; ΔE00 against --reference."""
    from ..atomic import check_outputs
    from ..color import compare_colors, parse_geometries
    from ..color.sources import source_colors
    from ..color.standard import standard_header
    from ..color.tables import coverage_lines
    from ..color.tolerance import (
        judge,
        parse_tolerance,
        parse_weights,
        tolerance_text,
        verdict,
        weights_text,
    )
    from ..errors import GonioError
    from ..sources.spectral import observer_name

    geos = parse_geometries(geometry)
    if observer is not None:
        observer_name(observer)
    if illuminant is not None:
        _check_illuminant(illuminant)
    saving = not reference and (
        json_out or (output is not None and output.suffix.lower() in (".csv", ".json"))
    )
    for given, flag, what in ((tolerance, "--tolerance", "pass/fail"), (de00_weights,
                              "--de00-weights", "ΔE00")):  # fmt: skip
        if given is not None and not (reference or saving):
            raise GonioError(
                f"{flag} applies only with --reference ({what} against it) or with -o F.csv / "
                "F.json or --json (a digital standard that carries it for later batches)"
            )
    limits = parse_tolerance(tolerance, geos) if reference or tolerance else {}
    weights = parse_weights(de00_weights)
    if not (math.isfinite(table_tolerance) and table_tolerance > 0):
        raise GonioError(f"--table-tolerance {table_tolerance}: must be a finite number > 0")
    _check_output(output, (".csv", ".json", ".cxf"), "colours")
    _check_output(plot, (".png", ".svg", ".pdf"), "figures")
    from ..color.sources import split_sample

    inputs = [split_sample(s)[0] for s in (source, reference, characterisation) if s]
    check_outputs(inputs, [output, plot])
    if source.lower().endswith(".toml"):  # a rig file: which geometries its captures reach
        if reference or output or plot:
            raise GonioError(f"{source}: a rig file has no colours (only its coverage)")
        _rig_coverage(Path(source), geos, table_tolerance, json_out)
        return
    char = characterisation_option(characterisation, illuminant, observer)
    opts = dict(
        illuminant=illuminant,
        observer=observer,
        characterisation=char,
        tolerance_deg=table_tolerance,
    )
    test = source_colors(source, geos, **opts)
    if reciprocity and test.kind != "material":
        raise GonioError(
            f"{source}: --reciprocity needs a material (JSON or nbrdf:NAME), not a {test.kind}"
        )
    ref = source_colors(reference, geos, **opts, reference=True) if reference else None
    for n in dict.fromkeys(test.notes + (ref.notes if ref else [])):
        _note(n)
    if ref is not None:
        _same_white(source, test.colors.space, reference, ref.colors.space)
    rows = test.colors.rows()
    header = standard_header(test.colors, source, test.kind, reference, test.name)
    if saving:  # a standard that carries how batches are judged against it
        if tolerance is not None:
            header["tolerance"] = tolerance_text(limits)
        if de00_weights is not None:
            header["de00_weights"] = weights_text(weights)
    elif ref is not None:
        limits, weights = _judging(reference, ref, geos, tolerance, de00_weights, limits, weights)
    doc: dict[str, Any] = {
        **{k: v for k, v in header.items() if k not in ("geometries", "reference")},
        "channels": test.colors.space.channels,
        "geometry": geometry,
        "geometries": rows,
        "flop_index": test.colors.flop_index,
    }
    if test.coverage is not None:
        doc["rig_coverage"] = test.coverage
    if test.fit_coverage is not None:  # a fit: which colours its data measure
        _add_fit_reach(rows, test.fit_coverage)
        doc["fit_coverage"] = coverage_lines(test.fit_coverage)
    if reciprocity:
        doc["reciprocity"] = _reciprocity(source, geos, test.colors.space, rows)
    if ref is not None:
        cmp = compare_colors(ref.colors, test.colors, weights)
        judge(rows, cmp.differences, limits)
        doc["reference"] = {"source": reference, "sample": ref.name, "kind": ref.kind}
        if ref.standard is not None:  # a digital standard: where it was saved from
            doc["reference"]["standard"] = ref.standard
        doc["reference"] |= {"flop_index": ref.colors.flop_index, "geometries": ref.colors.rows()}
        doc["tolerance"] = limits
        doc["de00_weights"] = list(weights)
        doc["summary"] = verdict(cmp.summary(), rows, ref.colors, test.colors)
        header |= {"tolerance": tolerance_text(limits), "de00_weights": weights_text(weights),
                   "verdict": doc["summary"]["verdict"]}  # fmt: skip
    _write_output(output, doc, header, rows, test, ref)
    if plot is not None:
        _write_plot(plot, test, ref, source, reference)
    if json_out:
        print_json(doc)
    else:
        _print_table(doc, rows, ref is not None)
    if ref is not None and doc["summary"]["verdict"] != "PASS":
        return ExitCode(1)  # a QC gate: FAIL or INCOMPLETE is not a pass (errors exit 2)
    return None


def _judging(
    reference: str,
    ref: Any,
    geos: Any,
    tolerance: str | None,
    de00_weights: str | None,
    limits: dict[str, Any],
    weights: tuple[float, float, float],
) -> tuple[dict[str, Any], tuple[float, float, float]]:
    """The limits and ΔE00 factors to judge by: the options, else those a digital standard
    was saved with (a note says which; an option given replaces the standard's)."""
    from ..color.tolerance import parse_tolerance, parse_weights, tolerance_text, weights_text

    std = ref.standard or {}
    saved, said = std.get("tolerance"), []
    if saved is not None:
        kept = getattr(ref.table, "geometries", ())  # the standard's own, beyond --geometry
        own = tuple({g.name: g for g in (*geos, *kept)}.values())
        if tolerance is None:
            limits = parse_tolerance(saved, own)
            said.append(f"tolerance {tolerance_text(limits)}")
        elif parse_tolerance(saved, own) != limits:
            _note(f"{reference}: --tolerance replaces the standard's own ({saved})")
    if std.get("de00_weights") is not None:
        k = parse_weights(std["de00_weights"])
        if de00_weights is None:
            weights = k
            said.append(f"ΔE00 kL:kC:kH {weights_text(k)}")
        elif k != weights:
            _note(f"{reference}: --de00-weights replaces the standard's own ({weights_text(k)})")
    if said:
        _note(f"{reference}: judged by the standard's own {' and '.join(said)}")
    return limits, weights


def _same_white(source: str, a: Any, reference: str, b: Any) -> None:
    """Refuse ΔE00 between colours under different reference whites (another illuminant or
    observer): each L*a*b* is relative to its own white, so the difference mixes viewing
    conditions (D65/2° against D65/10° moves a saturated colour by several ΔE00)."""
    import numpy as np

    from ..errors import GonioError

    wa, wb = (np.asarray(s.white_xyz, dtype=np.float64) for s in (a, b))
    wa, wb = wa / wa[1], wb / wb[1]
    if not np.allclose(wa, wb, rtol=2e-3, atol=0.0):
        raise GonioError(
            f"{source} and --reference {reference} are under different whites (XYZ "
            f"{np.round(wa, 4).tolist()}: {a.note}; {np.round(wb, 4).tolist()}: {b.note}): "
            "ΔE00 between them would mix viewing conditions; give both under one illuminant "
            "and observer (--illuminant / --observer set a spectral source's)"
        )


#: how a fitted material's colour at a geometry stands to the data it was fitted to
FIT_REACH = {
    "measured": "measured",
    "interpolated": "between sweeps",
    "extrapolated": "extrapolated",
}


def _add_fit_reach(rows: list[dict[str, Any]], coverage: dict[str, Any]) -> None:
    """Each row's ``fit_data``: measured, between sweeps or extrapolated in the fitted data
    (``provenance["coverage"]``, the E2194 and E2539 sets; others are not in the record)."""
    status: dict[str, str] = {}
    for key in ("astm-e2539", "astm-e2194"):
        status.update(coverage.get(key) or {})
    for r in rows:
        if r["name"] in status:
            r["fit_data"] = FIT_REACH.get(status[r["name"]], status[r["name"]])


def _reciprocity(source: str, geos: Any, space: Any, rows: list[dict[str, Any]]) -> dict:
    """Eq. RC.2 of the material ``source``; each row gets ``dE00_reciprocity``."""
    from ..color import reciprocity_defect
    from ..color.sources import split_sample
    from ..material import load_material

    d = reciprocity_defect(load_material(split_sample(source)[0]), geos, space=space)
    for row, r in zip(rows, d.rows(), strict=True):
        row["dE00_reciprocity"] = r["dE00"]
    return {"summary": d.summary(), "geometries": d.rows()}


def _rig_coverage(path: Path, geos: Any, tolerance_deg: float, json_out: bool) -> None:
    """Print which geometries a rig's lamp angles reach (:func:`..color.tables.rig_coverage`)."""
    from ..color.tables import rig_coverage
    from ..measure.rig import load_rig

    rig = load_rig(path, check_files=False)
    cov = rig_coverage([c.theta_l_deg for c in rig.captures], geos, tolerance_deg=tolerance_deg)
    if json_out:
        print_json({"source": str(path), "kind": "rig", "rig_coverage": cov})
        return
    for g in cov:
        state = f"measured by theta_l {g['captures']}" if g["measured"] else "needs a model"
        console.print(
            f"rig {g['name']}: lamp-camera {g['lamp_camera_deg']:g} deg, {state}", highlight=False
        )


def _check_output(path: Path | None, suffixes: tuple[str, ...], what: str) -> None:
    from ..errors import GonioError

    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise GonioError(f"{path}: {what} are written as {' or '.join(suffixes)}")


def _write_plot(path: Path, test: Any, ref: Any, source: str, reference: str | None) -> None:
    from ..report.color_plots import plot_multiangle
    from ..report.plots import save_figure

    def short(spec: str) -> str:
        return spec if spec.startswith("nbrdf:") else Path(spec).name

    sets, labels = [test.colors], [short(source)]
    if ref is not None:
        sets = [ref.colors, test.colors]
        labels = [f"{short(str(reference))} (reference)", short(source)]
    fig, _ = plot_multiangle(sets, labels, title="multi-angle colour")
    save_figure(fig, path.with_suffix(""), (path.suffix.lower().lstrip("."),))


def _check_illuminant(name: str) -> None:
    import numpy as np

    from ..sources.spectral import channel_weights

    channel_weights(np.arange(400.0, 701.0, 10.0), illuminant=name, space="xyz")


def characterisation_option(
    spec: str | None, illuminant: str | None = None, observer: str | None = None
) -> Any:
    """The ``--characterisation`` of a command (None when not given); D65, 10 deg unless said."""
    if spec is None:
        return None
    from ..measure.chart import load_characterisation

    return load_characterisation(spec, illuminant=illuminant or "D65", observer=observer or "10")


def _write_output(path: Path | None, doc: Any, header: Any, rows: Any, test: Any, ref: Any):
    """``-o``: the rows as CSV (with ``header``: a digital standard; a comparison's also
    names its tolerance and verdict), the ``--json`` document, or CxF3 (:func:`_write_cxf`)."""
    from ..atomic import atomic_write
    from ..color.standard import write_standard_csv

    if path is None:
        return
    if path.suffix.lower() == ".cxf":
        _write_cxf(path, test, ref)
    elif path.suffix.lower() == ".json":
        text = json_text(doc)
        with atomic_write(path, "w") as fh:
            fh.write(text)
    else:
        write_standard_csv(path, header, rows)


def _write_cxf(path: Path, test: Any, ref: Any | None) -> None:
    """CxF3 of the colours: the reference as the ``Standard``, the source as the ``Target``
    (alone: the ``Standard``), each named by its short name (``#SAMPLE`` or the sample
    picked, else its file's stem: :attr:`ColorSource.name`)."""
    from .. import __version__
    from ..color.cxf import write_cxf

    objects = [(ref.name, "Standard", ref.colors)] if ref else []
    objects.append((test.name, "Target" if ref else "Standard", test.colors))
    write_cxf(path, objects, creator=f"gonio {__version__}")


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "—" if v is None else format(v, spec)


def _print_table(doc: dict[str, Any], rows: list[dict[str, Any]], with_ref: bool) -> None:
    t = Table(title=f"{doc['source']} ({doc['kind']}, {doc['channels']})", title_justify="left")
    cols = ["geometry", "L*", "a*", "b*", "C*ab", "h_ab"]
    de = _de00_name(doc) if with_ref else "ΔE00"
    if with_ref:
        cols += [de, "ΔL*", "ΔC*", "ΔH*", "pass"]
    if any("how" in r for r in rows):
        cols.append("data")
    if any("fit_data" in r for r in rows):
        cols.append("fitted data")
    if "reciprocity" in doc:
        cols.append("ΔE00 f(wo,wi)")
    for c in cols:
        t.add_column(c, justify="right")
    for r in rows:
        cells = [r["name"], *(_fmt(r[k]) for k in "LabC"), _fmt(r["h"], ".1f")]
        if with_ref:
            cells += [_fmt(r.get(k)) for k in ("dE00", "dL", "dC", "dH")]
            cells.append("—" if r.get("pass") is None else ("pass" if r["pass"] else "FAIL"))
        if "data" in cols:
            cells.append(r.get("how", ""))
        if "fitted data" in cols:
            cells.append(r.get("fit_data", ""))
        if "reciprocity" in doc:
            cells.append(_fmt(r.get("dE00_reciprocity")))
        t.add_row(*cells)
    console.print(t)
    fi = doc["flop_index"]
    line = f"flop index (X-Rite): {_fmt(fi)}"
    if with_ref:
        s = doc["summary"]
        line += (
            f"   reference: {_fmt(doc['reference']['flop_index'])}   {de} mean "
            f"{_fmt(s['dE00_mean'])}, max {_fmt(s['dE00_max'])} over {s['n']} geometries: "
            f"{s['verdict']}" + _not_compared(s)
        )
    console.print(line, highlight=False)
    if with_ref:
        console.print(_reference_line(doc), highlight=False, soft_wrap=True)
    if "reciprocity" in doc:
        s = doc["reciprocity"]["summary"]
        console.print(
            f"reciprocity (ΔE00 of f(wi, wo) against f(wo, wi)): mean {_fmt(s['dE00_mean'])}, "
            f"max {_fmt(s['dE00_max'])}; 0 for a reciprocal BRDF",
            highlight=False,
        )
    for line in doc.get("fit_coverage") or []:
        console.print(f"  {line}", highlight=False)
    for g in doc.get("rig_coverage") or []:
        state = f"measured by theta_l {g['captures']}" if g["measured"] else "needs a model"
        console.print(
            f"  rig {g['name']}: lamp-camera {g['lamp_camera_deg']:g} deg, {state}", highlight=False
        )


def _de00_name(doc: dict[str, Any]) -> str:
    """``ΔE00``, or ``ΔE00(2:1:1)`` when the comparison's kL:kC:kH are not 1:1:1."""
    from ..color.tolerance import REFERENCE_WEIGHTS, weights_text

    k = tuple(doc.get("de00_weights", REFERENCE_WEIGHTS))
    return "ΔE00" if k == REFERENCE_WEIGHTS else f"ΔE00({weights_text(k)})"


def _not_compared(summary: dict[str, Any]) -> str:
    """`` (not compared: 15as-45: the reference has no colour there; ...)``, or nothing."""
    said = [
        f"{', '.join(summary[key])}: the {side} has no colour there"
        for key, side in (("missing_in_reference", "reference"), ("missing_in_source", "source"))
        if summary[key]
    ]
    return f" (not compared: {'; '.join(said)})" if said else ""


def _reference_line(doc: dict[str, Any]) -> str:
    """What the sample was judged against, and by which limits: the reference (a digital
    standard's provenance) and the ``--tolerance`` as it reads back."""
    from ..color.standard import describe
    from ..color.tolerance import tolerance_text, weights_text

    ref = doc["reference"]
    what = describe(ref["standard"]) if "standard" in ref else repr(ref["sample"])
    return (
        f"judged against {ref['source']}: {ref['kind']} {what}; "
        f"tolerance {tolerance_text(doc['tolerance'])}; ΔE00 kL:kC:kH "
        f"{weights_text(tuple(doc['de00_weights']))}"
    )


@guarded
def characterise_command(
    spec: str = typer.Argument(
        "nikon-d200", help="nikon-d200, a sensitivity file (.json/.csv) or a chart.toml."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Matrix file to write (.json)."),
    rig_illuminant: str = typer.Option("A", "--rig-illuminant", help="The rig lamp (spectral)."),
    illuminant: str = typer.Option("D65", "--illuminant", help="Reporting illuminant."),
    observer: str = typer.Option("10", "--observer", help="Reporting observer: 2 or 10."),
    method: str = typer.Option("lstsq", "--method", help="lstsq (XYZ) or de00 (mean ΔE00)."),
    root_polynomial: bool = typer.Option(
        False, "--root-polynomial", help="Also fit a degree-2 root-polynomial (Finlayson 2015)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Fit camera RGB -> XYZ, write the matrix file and print its training/patch ΔE00."""
    from ..atomic import check_outputs
    from ..errors import GonioError
    from ..measure.chart import load_characterisation

    if output.suffix.lower() != ".json":
        raise GonioError(f"{output}: the matrix file is JSON (.json)")
    check_outputs([spec], [output])
    char = load_characterisation(
        spec,
        illuminant=illuminant,
        observer=observer,
        rig_illuminant=rig_illuminant,
        method=method,
        root_polynomial=root_polynomial,
    )
    char.save(output)
    if json_out:
        print_json({**char.to_dict(), "output": str(output)})
        return
    t = char.training
    console.print(
        f"{char.describe()}\n  {t.get('set')}: ΔE00 mean {t.get('dE00_mean', float('nan')):.3f},"
        f" max {t.get('dE00_max', float('nan')):.3f} over {t.get('n')} -> {output}",
        highlight=False,
    )


def eval_color_report(material: Any, table: Any) -> dict[str, Any]:
    """``gonio eval``'s colour section (:func:`gonio.color.evaluation.fit_color_report`)."""
    from ..color.evaluation import fit_color_report

    return fit_color_report(material, table)


def print_eval_colors(rep: dict[str, Any], said: set[str] = frozenset()) -> None:
    """ΔE00 per capture/sweep and per standard geometry, under the M1/M2/Err table
    (notes already in ``said``, :func:`warn_channels`'s lines, are not repeated)."""
    for n in rep["notes"]:
        if n not in said:
            _note(n)
    if "samples" not in rep:
        return
    t = Table(
        title=f"ΔE00 (CIEDE2000) of the fit against the data ({rep['space']})", title_justify="left"
    )
    for c in ("geometry", "n", "ΔE00 mean", "median", "p95", "max"):
        t.add_column(c, justify="right")
    for g in [{"theta_l": "all", **rep["samples"]}, *rep["per_theta_l"]]:
        t_l = g["theta_l"]
        label = (
            "all samples"
            if t_l == "all"
            else ("no theta_l (retro)" if t_l is None else f"theta_l {t_l:g}")
        )
        t.add_row(
            label,
            str(g["n"]),
            *(_fmt(g[k]) for k in ("dE00_mean", "dE00_median", "dE00_p95", "dE00_max")),
        )
    for r in rep["geometries"]:
        if r["measured"]:
            t.add_row(r["name"], "", _fmt(r["dE00"]), "", "", "")
    console.print(t)
    missing = [r["name"] for r in rep["geometries"] if not r["measured"]]
    if missing:
        console.print(
            f"  not measured by the table (ASTM E2194): {', '.join(missing)}", highlight=False
        )


def warn_channels(materials: Sequence[Any], table: Any | None = None) -> set[str]:
    """One warning line each: camera RGB without a characterisation (rendered, reported or
    colour-evaluated as if it were a colour space), and a material compared with a table in
    another channel space (M1/M2/Err then compare numbers that mean different things)."""
    from ..color.colorimetry import uncharacterised_warning

    said: set[str] = set()

    def _warn(text: str) -> None:
        if text not in said:
            said.add(text)
            err_console.print(f"gonio: warning: {text}", highlight=False, soft_wrap=True)

    if table is not None:
        w = uncharacterised_warning(
            f"table {table.meta.get('source', 'table')}", table.channels, table.meta
        )
        if w:
            _warn(w)
    for m in materials:
        meta = {**(table.meta if table is not None else {}), **m.provenance}
        if table is not None and m.channels == table.channels == "camera_rgb":
            continue  # the table's warning covers its fit
        w = uncharacterised_warning(f"material {m.name}", m.channels, meta)
        if w:
            _warn(w)
        if table is not None and {m.channels, table.channels} == {"srgb_linear", "model_rgb"}:
            continue  # model_rgb is linear sRGB by convention (MERL has no published primaries)
        if table is not None and m.channels != table.channels:
            _warn(
                f"material {m.name} is {m.channels} but the table is {table.channels}: M1, M2 "
                "and Err compare numbers in different channel spaces (ΔE00 converts each)"
            )
    return said


def register(app: typer.Typer) -> None:
    app.command("color")(color_command)
    app.command("characterise")(characterise_command)
