"""``gonio measure`` (photographs -> sample table) and ``gonio simulate`` (rig -> photographs)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.table import Table

from ..errors import GonioError
from .common import (
    check_counts,
    check_number,
    check_table_suffix,
    console,
    err_console,
    guarded,
    print_json,
)

if TYPE_CHECKING:
    from ..measure.calibrate import CalibrationResult


@guarded
def measure_command(
    rig: Path = typer.Argument(..., help="Rig file (TOML), see docs/rig.md."),
    output: Path = typer.Option(..., "-o", "--output", help="Sample table (.csv/.parquet/.npz)."),
    plot: Path | None = typer.Option(
        None, "--plot", help="Folder for measured G curves and pixel overlays (PNG)."
    ),
    no_check: bool = typer.Option(
        False, "--no-check", help="Do not fail when the cylinder is not where the rig says."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the per-capture report as JSON."),
    calibrate: bool = typer.Option(
        False, "--calibrate", help="Self-calibrate the rig from the white first (gonio calibrate)."
    ),
    calibrate_fit: str | None = typer.Option(
        None,
        "--calibrate-fit",
        help="Quantities to calibrate first, as gonio calibrate --fit (implies --calibrate), "
        "e.g. roll,distance,offset_x,theta_l,light_distance,highlight.",
    ),
) -> None:
    """Turn the rig's photographs into BRDF samples (paper Sec. 3.2, Eq. 7)."""
    from ..atomic import check_outputs, table_files
    from ..measure.extract import measure_rig, plot_files, write_plots
    from ..measure.rig import load_rig
    from ..measure.simulate import rig_inputs

    check_table_suffix(output)
    rig_obj = load_rig(rig)
    if plot is not None and plot.exists() and not plot.is_dir():
        raise GonioError(f"{plot}: --plot must be a folder")
    planned = table_files(output) + ([] if plot is None else plot_files(rig_obj, plot))
    check_outputs([rig, *rig_inputs(rig_obj)], planned, creates_folders=True)
    cal = None
    if calibrate or calibrate_fit:
        from ..measure.calibrate import DEFAULT_FIT, calibrate_rig

        names = _fit_names(calibrate_fit) if calibrate_fit else DEFAULT_FIT
        cal = calibrate_rig(rig_obj, names)
        rig_obj = cal.rig
    result = measure_rig(rig_obj, check=not no_check)
    result.table.write(output)
    plots = write_plots(result, plot) if plot is not None else []
    reports = [c.report for c in result.captures]
    if json_out:
        out = {
            "table": str(output),
            "rows": len(result.table),
            "captures": reports,
            "plots": [str(p) for p in plots],
        }
        if cal is not None:
            out["calibration"] = _calibration_json(cal)
        print_json(out)
        return
    if cal is not None:
        _print_calibration(cal)
    tab = Table(title=f"{rig} -> {output} ({len(result.table)} samples)", title_justify="left")
    for col in ("θL", "φL", "cols", "valid", "clipped", "θi max", "axis px", "R err %", "elev"):
        tab.add_column(col)
    for r in reports:
        cyl = r["cylinder"]
        tab.add_row(
            f"{r['theta_l_deg']:g}",
            f"{r['phi_l_deg']:g}",
            str(r["columns"]),
            str(r["valid"]),
            str(r["clipped_sample_pixels"] + r["clipped_white_pixels"]),
            f"{r['theta_i_max_deg']:.1f}",
            f"{cyl['axis_error_px']:+.2f}",
            f"{100 * cyl['radius_error']:+.2f}",
            f"{r['elevation_max_deg']:.1f}",
        )
    console.print(tab)
    console.print(
        "clipped: pixels masked; axis px / R err %: fitted cylinder vs the rig; elev: largest "
        "elevation (deg) of wi or wo off the horizontal plane",
        highlight=False,
    )
    if plots:
        console.print(f"plots: {len(plots)} files in {plot}", highlight=False)


def _calibration_json(cal: CalibrationResult) -> dict[str, object]:
    return {
        "estimates": [e.as_dict() for e in cal.estimates],
        **cal.report,
    }


def _fit_names(text: str) -> tuple[str, ...]:
    """``--fit a,b,c`` as a tuple of names."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


def _print_calibration(cal: CalibrationResult) -> None:
    """Each calibrated quantity before and after, with its expanded uncertainty."""
    tab = Table(title="self-calibration (U95 = 2 sigma)", title_justify="left")
    for col in ("quantity", "unit", "rig file", "calibrated", "U95", "change"):
        tab.add_column(col)
    for e in cal.estimates:
        tab.add_row(
            e.name,
            e.unit,
            f"{e.before:.6g}",
            f"{e.after:.6g}",
            f"{e.expanded:.2g}",
            f"{e.after - e.before:+.3g}",
        )
    console.print(tab)
    rms0, rms1 = cal.report["rms_before"], cal.report["rms_after"]
    console.print(
        "white misfit (relative rms) per capture: "
        + ", ".join(f"{a:.3g} -> {b:.3g}" for a, b in zip(rms0, rms1, strict=True)),
        highlight=False,
    )
    for row in cal.report.get("highlight", []):
        if "difference" in row:
            console.print(
                f"capture {row['capture']}: theta_l highlight - shading = "
                f"{row['difference']:+.3g} deg (U95 {row['U95_difference']:.2g})",
                highlight=False,
            )
    for w in cal.report["warnings"]:
        err_console.print(f"gonio: warning: {w}", highlight=False, soft_wrap=True, markup=False)


@guarded
def calibrate_command(
    rig: Path = typer.Argument(..., help="Rig file (TOML) with its photographs."),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="Calibrated rig file (default: RIG.calibrated.toml)."
    ),
    fit: str | None = typer.Option(
        None,
        "--fit",
        help="Comma-separated quantities (default roll,distance,offset_x,theta_l,"
        "light_distance; also radius, principal_point_x, vignetting, phi_l, and highlight: "
        "theta_l from a glossy sample's specular highlight, docs/rig.md).",
    ),
    checkerboard: list[Path] | None = typer.Option(
        None,
        "--checkerboard",
        help="Checkerboard photograph (repeat for several): lens distortion k1, k2, p1, p2 by "
        "OpenCV's calibrateCamera, used for the white's calibration and written to the rig.",
    ),
    pattern: str = typer.Option(
        "9x6", "--pattern", help="The checkerboard's inner corners, COLUMNSxROWS."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the estimates as JSON."),
) -> None:
    """Estimate the rig quantities the white's photographs determine (docs/rig.md)."""
    from ..atomic import atomic_write, check_outputs
    from ..measure.calibrate import DEFAULT_FIT, calibrate_rig
    from ..measure.rig import load_rig, rig_to_toml
    from ..measure.simulate import rig_inputs

    out = output or rig.with_name(rig.stem + ".calibrated.toml")
    if out.suffix.lower() != ".toml":
        raise GonioError(f"{out}: the calibrated rig file must end in .toml")
    if not out.parent.is_dir():
        raise GonioError(f"{out}: folder {out.parent} does not exist")
    names = DEFAULT_FIT if fit is None else _fit_names(fit)
    if not names:
        raise GonioError(f"--fit {fit!r}: name one or more quantities, e.g. roll,distance")
    rig_obj = load_rig(rig)
    check_outputs([rig, *rig_inputs(rig_obj), *(checkerboard or [])], [out])
    lens = None
    if checkerboard:
        from ..measure.lens import calibrate_checkerboard

        lens = calibrate_checkerboard(checkerboard, _pattern(pattern))
        rig_obj = rig_obj.with_changes(distortion=_board_distortion(rig_obj, lens))
    cal = calibrate_rig(rig_obj, names)
    text = rig_to_toml(cal.rig, out.parent.resolve())
    with atomic_write(out, "w") as fh:
        fh.write(text)
    if json_out:
        print_json(
            {"rig": str(out), **({"checkerboard": lens} if lens else {}), **_calibration_json(cal)}
        )
        return
    if lens:
        k1, k2, p1, p2 = lens["rig_distortion"]
        console.print(
            f"lens distortion from {lens['images']} checkerboard photo(s), in the rig camera's "
            f"coordinates: k1 {k1:+.4g}, "
            f"k2 {k2:+.4g}, p1 {p1:+.3g}, p2 {p2:+.3g} (reprojection rms {lens['rms_px']:.3g} px)",
            highlight=False,
        )
    _print_calibration(cal)
    console.print(f"wrote {out}", highlight=False)


def _board_distortion(rig: Any, lens: dict[str, Any]) -> tuple[float, ...]:
    """The checkerboard fit's distortion in the rig camera's normalised coordinates (stored
    in ``lens`` as ``rig_distortion`` and ``focal_scale``), warning when the boards' focal
    length, at the rig photographs' size, is not the rig's."""
    import logging

    from ..measure.images import read_image
    from ..measure.lens import distortion_for_camera

    h, w = read_image(rig.captures[0].frames("sample")[0], linear=False).shape
    dist, scale = distortion_for_camera(lens, rig.camera(w, h).f_px, w)
    lens["rig_distortion"], lens["focal_scale"] = list(dist), scale
    if abs(scale - 1.0) > 0.05:
        logging.getLogger("gonio").warning(
            "the checkerboard photos' focal length (%.4g px at the rig photographs' %d px "
            "width) is %.3gx the rig's (%.4g px): the distortion is converted to the rig's "
            "pixels, but another zoom, focus or camera has a distortion of its own",
            rig.camera(w, h).f_px / scale,
            w,
            1.0 / scale,
            rig.camera(w, h).f_px,
        )
    return dist


def _pattern(text: str) -> tuple[int, int]:
    """``--pattern 9x6`` as ``(9, 6)`` inner corners."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and int(p) >= 2 for p in parts):
        raise GonioError(f"--pattern {text!r}: give the inner corners as COLUMNSxROWS, e.g. 9x6")
    return int(parts[0]), int(parts[1])


@guarded
def simulate_command(
    rig: Path = typer.Argument(..., help="Rig file (TOML): geometry and captures to render."),
    material: str = typer.Option(
        ...,
        "--material",
        "-m",
        help="gonio material JSON, nbrdf:NAME, or a Mitsuba BSDF dict (JSON file or string).",
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for the images + rig.toml."),
    width: int = typer.Option(600, help="Image width (px)."),
    height: int = typer.Option(400, help="Image height (px)."),
    spp: int = typer.Option(32, help="Samples per pixel."),
    seed: int = typer.Option(1, help="Seed (render and noise)."),
    layout: str = typer.Option("strips", help="strips (one photo) or separate (sample + white)."),
    exposure: str = typer.Option("auto", help="auto, or gain in counts per unit radiance."),
    noise: bool = typer.Option(False, "--noise", help="Add shot and read noise."),
    dark_offset: float | None = typer.Option(
        None,
        help="Dark offset (counts); writes dark frames. Default: 64 with --noise (a camera's "
        "black level: read noise is then not clipped at 0), else 0.",
    ),
    brackets: str | None = typer.Option(
        None, help="HDR bracket: exposure multiples per photograph, e.g. 1,16."
    ),
    flat_field: bool = typer.Option(False, "--flat-field", help="Also write a flat-field frame."),
) -> None:
    """Render a physically based capture set of a rig with Mitsuba 3 (for tests and demos)."""
    from ..atomic import check_outputs
    from ..measure.rig import load_rig
    from ..measure.simulate import (
        SimulateOptions,
        load_bsdf_spec,
        planned_files,
        rig_inputs,
        simulate,
    )

    check_counts(width=width, height=height, spp=spp, seed=seed)
    if dark_offset is None:
        dark_offset = 64.0 if noise else 0.0
    check_number("--dark-offset", dark_offset, 0.0)
    try:
        exp: float | str = exposure if exposure == "auto" else float(exposure)
    except ValueError:
        raise GonioError(f"--exposure {exposure!r} is not 'auto' or a number") from None
    if exp != "auto":
        check_number("--exposure", float(exp), 0.0)
        if float(exp) == 0:
            raise GonioError("--exposure 0: the gain must be > 0")
    rig_obj = load_rig(rig, check_files=False)
    opts = SimulateOptions(
        width=width,
        height=height,
        spp=spp,
        seed=seed,
        layout=layout,
        exposure=exp,
        noise=noise,
        dark_offset=dark_offset,
        brackets=tuple(_brackets(brackets)),
        flat_field=flat_field,
    )
    check_outputs(
        [rig, material, *rig_inputs(rig_obj)],
        planned_files(rig_obj, output, opts),
        creates_folders=True,
    )
    bsdf, label = load_bsdf_spec(material)
    path = simulate(rig_obj, bsdf, output, opts, label=label)
    console.print(f"wrote {len(rig_obj.captures)} captures and {path}", highlight=False)


def _brackets(text: str | None) -> list[float]:
    from .common import float_list

    vals = float_list(text, "--brackets") or []
    if vals and (len(vals) < 2 or min(vals) <= 0):
        raise GonioError(f"--brackets {text!r}: give two or more exposure multiples > 0")
    return vals


@guarded
def plan_command(
    rig: Path = typer.Argument(..., help="Rig file (TOML); photographs are optional."),
    geometries: str = typer.Option(
        "astm-e2194", "--geometries", help="astm-e2194, astm-e2539, din6175-2 or 45as15,..."
    ),
    size: str | None = typer.Option(
        None, "--size", help="Image WxH (default: the first photograph's, else 600x400)."
    ),
    tol: float = typer.Option(1.0, "--tol", help="Angular tolerance (deg) of a direct hit."),
    plot: Path | None = typer.Option(None, "--plot", help="Coverage plot (PNG)."),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="Rig file with the proposed captures added."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the plan as JSON."),
) -> None:
    """Coverage per capture, the multi-angle geometries measured, and lamp angles to add."""
    from ..atomic import atomic_write, check_outputs
    from ..color.geometry import parse_geometries
    from ..measure.plan import plan_rig, plot_coverage, proposals_toml
    from ..measure.rig import load_rig
    from ..measure.simulate import rig_inputs

    for p, suffix in ((plot, ".png"), (output, ".toml")):
        if p is not None and p.suffix.lower() != suffix:
            raise GonioError(f"{p}: must be a {suffix} file")
    rig_obj = load_rig(rig, check_files=False)
    check_outputs([rig, *rig_inputs(rig_obj)], [plot, output])
    w, h = _plan_size(rig_obj, size)
    plan = plan_rig(rig_obj, parse_geometries(geometries), w, h, tol)
    if plot is not None:
        plot_coverage(plan, plot)
    if output is not None:
        text = proposals_toml(rig_obj, plan, output.parent.resolve())
        with atomic_write(output, "w") as fh:
            fh.write(text)
    if json_out:
        print_json({"size": [w, h], **plan.summary()})
        return
    tab = Table(title=f"{rig}: coverage at {w}x{h} px", title_justify="left")
    for col in ("θL", "cols", "θi", "θr", "θh", "θd", "cols/° θh", "geometries"):
        tab.add_column(col)
    for c in plan.summary()["captures"]:
        rng = lambda k, c=c: f"{c[k][0]:.1f}..{c[k][1]:.1f}"  # noqa: E731
        tab.add_row(
            f"{c['theta_l_deg']:g}",
            str(c["columns"]),
            rng("theta_i_deg"),
            rng("theta_r_deg"),
            rng("theta_h_deg"),
            rng("theta_d_deg"),
            f"{c['samples_per_deg_theta_h']:.1f}",
            " ".join(c["geometries"]) or "-",
        )
    console.print(tab)
    grazing = plan.captures[0].grazing_deg if plan.captures else float("nan")
    console.print(f"grazing limit: θi, θr <= {grazing:.1f}° (min_cos)", highlight=False)
    console.print("missed: " + (" ".join(plan.missed) or "none"), highlight=False)
    gain = plan.versus_circle or {"ellipse": [], "circle": []}
    for e, c in zip(gain["ellipse"], gain["circle"], strict=True):
        console.print(
            f"ellipse vs circle of the same width, θL {e['theta_l_deg']:g}: θi max "
            f"{e['theta_i_max_deg']:.1f}° vs {c['theta_i_max_deg']:.1f}°, columns past 60° "
            f"{e['columns_past_start']} vs {c['columns_past_start']}",
            highlight=False,
        )
    for name, t in plan.proposals.items():
        how = f"add θL = {t:g}°" if t is not None else "out of reach of the rig's θL range"
        console.print(f"  {name}: {how}", highlight=False)


def _plan_size(rig: object, size: str | None) -> tuple[int, int]:
    if size is not None:
        try:
            w, h = (int(t) for t in size.lower().split("x"))
        except ValueError:
            raise GonioError(f"--size {size!r} is not WxH, e.g. 600x400") from None
        return w, h
    from ..measure.images import read_image

    first = rig.captures[0].sample  # type: ignore[attr-defined]
    if first is not None and Path(first).is_file():
        return read_image(first, linear=False).shape[::-1]
    return 600, 400


def register(app: typer.Typer) -> None:
    app.command("measure")(measure_command)
    app.command("calibrate")(calibrate_command)
    app.command("plan")(plan_command)
    app.command("simulate")(simulate_command)
