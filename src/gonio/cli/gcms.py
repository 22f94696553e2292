"""``gonio gcms``: goniospectrophotometer CSV (spectral radiance factor) -> sample table."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, guarded, print_json

SPACE_HELP = (
    "camera (camera RGB), xyz (white-normalised CIE XYZ in the R, G, B columns; see --observer) "
    "or srgb (linear)."
)


@guarded
def gcms_command(
    file: Path = typer.Argument(
        ...,
        help="GCMS CSV: wide (theta_i, theta_r, 390, 400, ...) "
        "or long (theta_i, theta_r, wavelength_nm, beta).",
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Sample table (.csv .parquet .npz)."),
    camera: str | None = typer.Option(
        None,
        "--camera",
        help="nikon-d200 (default) or a sensitivity file (.json / .csv); --space camera only.",
    ),
    illuminant: str = typer.Option(
        "A", "--illuminant", help="CIE illuminant name (A, D65, ...) or a CSV wavelength,power."
    ),
    space: str = typer.Option("camera", "--space", help=SPACE_HELP),
    observer: str | None = typer.Option(
        None,
        "--observer",
        help="--space xyz: 2 (CIE 1931, default) or 10 (CIE 1964 10 deg); srgb is on 2; "
        "not with --space camera.",
    ),
    spectral_out: Path | None = typer.Option(
        None, "--spectral-out", help="Also write the spectral table (.csv wide form or .npz)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary."),
) -> None:
    """Convert spectral radiance factor beta to fr = beta/pi in RGB (perfect diffuser = 1/pi)."""
    from ..atomic import check_outputs, table_files
    from ..color.characterisation import spectral_to_rgb
    from ..errors import GonioError
    from ..sources.spectral import read_gcms_csv

    if camera is not None and space in ("xyz", "srgb"):
        raise GonioError(
            f"--camera {camera} does not apply to --space {space} (only to --space camera)"
        )
    if observer is not None and space == "camera":  # srgb: 2 deg, checked by channel_weights
        raise GonioError(
            f"--observer {observer} does not apply to --space camera (only to --space xyz)"
        )
    camera = "nikon-d200" if camera is None else camera
    observer = "2" if observer is None else observer
    for out, kinds in ((output, (".csv", ".parquet", ".npz")), (spectral_out, (".csv", ".npz"))):
        if out is None:
            continue
        if out.suffix.lower() not in kinds:
            raise GonioError(f"{out}: unknown table format (use {' '.join(kinds)})")
    check_outputs(table_files(file), [*table_files(output), *table_files(spectral_out)])
    spectral = read_gcms_csv(file)
    table = spectral_to_rgb(
        spectral, camera=camera, illuminant=illuminant, space=space, observer=observer
    )  # camera RGB with its characterisation: what gonio color, fit and export turn into CIELAB
    table.write(output)
    if spectral_out is not None:
        spectral.write(spectral_out)
    summary = {
        "file": str(file),
        "geometries": len(spectral),
        "wavelengths_nm": [float(spectral.wavelengths[0]), float(spectral.wavelengths[-1])],
        "channels": table.channels,
        "camera": table.meta.get("camera"),
        "illuminant": table.meta.get("illuminant"),
        "integration": table.meta.get("integration"),
        "observer": table.meta.get("observer") if table.channels == "xyz" else None,
        "columns": table.meta.get("columns"),
        "output": str(output),
        "spectral_out": None if spectral_out is None else str(spectral_out),
    }
    if json_out:
        print_json(summary)
    else:
        console.print(
            f"{file}: {len(spectral)} geometries x {spectral.wavelengths.size} wavelengths "
            f"({spectral.wavelengths[0]:g}-{spectral.wavelengths[-1]:g} nm) -> {output} "
            f"({table.channels}, illuminant {table.meta.get('illuminant')}; "
            f"{table.meta.get('integration')})",
            highlight=False,
        )
        if table.channels == "xyz":
            console.print(
                f"  columns R, G, B hold X/Xn/pi, Y/Yn/pi, Z/Zn/pi ({table.meta['observer']}, "
                f"white_xyz {[round(v, 5) for v in table.meta['white_xyz']]} in the meta)",
                highlight=False,
            )


def register(app: typer.Typer) -> None:
    app.command("gcms")(gcms_command)
