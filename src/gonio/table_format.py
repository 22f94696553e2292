"""The sample table's file format: its columns, units and channel spaces, and reading a file.

What :mod:`gonio.samples` writes and reads back: the column names (the table in that module's
docstring), the accepted units of R, G, B (fr in 1/sr) and channel spaces, the metadata
defaults, and :func:`read_table`, which reads ``.csv`` (+ ``.meta.json`` sidecar, see
:func:`meta_path`), ``.parquet`` or ``.npz`` and validates the columns into a
:class:`~gonio.samples.SampleTable` (every error names the file, the row and the column).
Writing stays with the table (:meth:`~gonio.samples.SampleTable.write`), which checks its
columns here before it writes. Floor 1, beside samples.py: measure and sources build tables,
the fitter and the report read them; ``gonio.samples.read_table`` is the documented path.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .directions import in_plane_angles
from .errors import SampleTableError
from .table_csv import read_csv

if TYPE_CHECKING:
    from .samples import SampleTable

__all__ = [
    "CHANNEL_SPACES",
    "FR_UNITS",
    "REQUIRED_COLUMNS",
    "TABLE_SUFFIXES",
    "meta_path",
    "read_table",
]

log = logging.getLogger("gonio")


VECTOR_COLUMNS = ("wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z")
ANGLE_COLUMNS = ("theta_i", "theta_r", "theta_l")
RGB_COLUMNS = ("R", "G", "B")
REQUIRED_COLUMNS = VECTOR_COLUMNS + ANGLE_COLUMNS + RGB_COLUMNS
OPTIONAL_COLUMNS = ("weight", "valid")
FR_UNITS = "1/sr"  #: the unit of a table's R, G, B (the BRDF fr), as its metadata says it
FR_UNIT_NAMES = (FR_UNITS, "sr^-1", "sr-1", "1/steradian")  #: accepted spellings of it
CHANNEL_SPACES = ("camera_rgb", "srgb_linear", "xyz", "model_rgb")
TABLE_SUFFIXES = (".csv", ".parquet", ".npz")  #: the file formats of :func:`read_table`


def meta_path(path: Path) -> Path:
    """The metadata sidecar of a CSV table: ``TABLE.csv`` -> ``TABLE.csv.meta.json``."""
    return path.with_name(path.name + ".meta.json")


def read_table(path: str | os.PathLike[str]) -> SampleTable:
    """Read and validate a sample table (``.csv``, ``.parquet`` or ``.npz``)."""
    path = Path(path)
    if not path.is_file():
        raise SampleTableError(f"{path}: no such file")
    suffix = path.suffix.lower()
    meta: dict[str, Any] = {}
    try:
        if suffix == ".csv":
            cols = read_csv(path, set(REQUIRED_COLUMNS + OPTIONAL_COLUMNS))
            sidecar = meta_path(path)
            if sidecar.is_file():
                meta = _read_sidecar(sidecar)
            else:
                log.warning(
                    "%s: no metadata sidecar %s: values read as fr in 1/sr, channels model_rgb "
                    "(linear sRGB by convention); write the sidecar to state units, channels "
                    "and white (docs/tables.md)",
                    path,
                    sidecar.name,
                )
        elif suffix == ".parquet":
            import pyarrow.parquet as pq

            tbl = pq.read_table(path)
            cols = {name: tbl.column(name).to_numpy() for name in tbl.column_names}
            raw = (tbl.schema.metadata or {}).get(b"gonio")
            meta = json.loads(raw) if raw else {}
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                cols = {k: z[k] for k in z.files if k != "__meta__"}
                meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
        else:
            raise SampleTableError(f"{path}: unknown table format {suffix!r} (.csv .parquet .npz)")
    except SampleTableError:
        raise
    except Exception as exc:  # corrupt file of a known format
        raise SampleTableError(f"{path}: cannot read table: {exc}") from exc
    if not isinstance(meta, dict):
        where = meta_path(path) if suffix == ".csv" else f"{path} metadata"
        raise SampleTableError(f"{where}: must be a JSON object, not {type(meta).__name__}")
    channels = meta.get("channels", "model_rgb")
    if not isinstance(channels, str) or channels not in CHANNEL_SPACES:
        where = meta_path(path) if suffix == ".csv" else f"{path} metadata"
        raise SampleTableError(
            f"{where}: channels {channels!r:.40} is not one of {', '.join(CHANNEL_SPACES)}"
        )
    units = meta.get("units", FR_UNITS)
    if units not in FR_UNIT_NAMES:
        where = meta_path(path) if suffix == ".csv" else f"{path} metadata"
        raise SampleTableError(f"{where}: {_units_message(units)}")
    return _from_columns(cols, meta, str(path))


def _units_message(units: Any) -> str:
    return (
        f"units {units!r:.40} are not fr in 1/sr: R, G, B must be the BRDF fr (1/sr); "
        "a radiance factor beta is fr = beta / pi (a percentage: beta / 100 first)"
    )


def _read_sidecar(sidecar: Path) -> Any:
    """The parsed JSON of a CSV table's sidecar; its errors name the sidecar, not the table."""
    try:
        return json.loads(sidecar.read_text())
    except json.JSONDecodeError as exc:
        raise SampleTableError(
            f"{sidecar}: not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg})"
        ) from None
    except UnicodeDecodeError:
        raise SampleTableError(f"{sidecar}: not valid JSON (not UTF-8 text)") from None
    except RecursionError:
        raise SampleTableError(f"{sidecar}: not valid JSON (nested too deeply)") from None


def _default_meta(meta: Mapping[str, Any] | None) -> dict[str, Any]:
    out: dict[str, Any] = {"units": FR_UNITS, "channels": "model_rgb", "source": "unknown"}
    out.update(meta or {})
    if out["units"] not in FR_UNIT_NAMES:
        raise SampleTableError(_units_message(out["units"]))
    if not isinstance(out["channels"], str) or out["channels"] not in CHANNEL_SPACES:
        raise SampleTableError(
            f"channels {out['channels']!r} is not one of {', '.join(CHANNEL_SPACES)}"
        )
    return out


def _hint(cols: Mapping[str, Any]) -> str:
    """What a table with the wrong columns probably is, and the command that converts it."""
    names = set(cols)
    if {"theta_i", "theta_r"} <= names and not names & {"R", "G", "B"}:  # angles, no RGB
        return (
            "; this looks like goniospectrophotometer data (theta_i, theta_r, spectra): "
            "convert it with `gonio gcms FILE -o table.csv` first"
        )
    return ""


def _from_columns(
    cols: Mapping[str, NDArray[Any]], meta: dict[str, Any], origin: str
) -> SampleTable:
    from .samples import SampleTable  # here: samples imports this module

    missing = [c for c in VECTOR_COLUMNS + RGB_COLUMNS if c not in cols]
    if missing:
        raise SampleTableError(f"{origin}: missing column(s) {', '.join(missing)}{_hint(cols)}")
    n = np.asarray(cols["wi_x"]).size
    if n == 0:
        raise SampleTableError(f"{origin}: the table has no rows")
    for name, col in cols.items():
        if np.shape(col) != (n,):
            raise SampleTableError(f"{origin}: column {name} has shape {np.shape(col)}, not ({n},)")

    def f64(name: str) -> NDArray[np.float64]:
        try:
            return np.asarray(cols[name], dtype=np.float64)
        except (TypeError, ValueError):
            raise SampleTableError(f"{origin}: column {name} is not numeric") from None

    wi = np.stack([f64(c) for c in VECTOR_COLUMNS[:3]], axis=1)
    wo = np.stack([f64(c) for c in VECTOR_COLUMNS[3:]], axis=1)
    rgb = np.stack([f64(c) for c in RGB_COLUMNS], axis=1)
    known = set(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)
    table = SampleTable(
        wi=wi,
        wo=wo,
        rgb=rgb,
        theta_i=np.zeros(n),
        theta_r=np.zeros(n),
        theta_l=f64("theta_l") if "theta_l" in cols else np.full(n, np.nan),
        weight=f64("weight") if "weight" in cols else None,
        valid=(f64("valid") != 0) if "valid" in cols else None,
        extra={k: np.asarray(v) for k, v in cols.items() if k not in known},
        meta=_default_meta(meta),
    )
    table.checked(origin)
    table.theta_i, table.theta_r = in_plane_angles(wi, wo)
    return table
