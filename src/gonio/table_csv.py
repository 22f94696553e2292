"""CSV text of a sample table: exact floats out, one clear error per bad cell in.

The CSV layer of :mod:`gonio.samples` (``SampleTable.write``, ``read_table``): floats are
written by ``repr`` so they read back bit for bit; a bad row or cell is a
:class:`~gonio.errors.SampleTableError` naming the file, row and column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import SampleTableError

__all__ = ["read_csv", "write_csv"]


def write_csv(fh: Any, cols: Mapping[str, NDArray[Any]]) -> None:
    """Rows of ``cols`` to an open text file: floats exactly (``repr``), NaN as empty."""
    names = list(cols)
    writer = csv.writer(fh)
    writer.writerow(names)
    data = [np.asarray(cols[k]) for k in names]
    for row in zip(*data, strict=True):
        writer.writerow([_cell_text(v) for v in row])


def _cell_text(v: Any) -> str:
    if isinstance(v, np.floating | float):
        return "" if math.isnan(v) else repr(float(v))
    if isinstance(v, np.integer | int):
        return str(int(v))
    return str(v)


def read_csv(path: Path, numeric: set[str]) -> dict[str, NDArray[Any]]:
    """The columns of a CSV sample table (``#`` lines skipped): ``numeric`` ones as float64
    (an empty angle cell is NaN), the others float64 where they parse, else text."""
    with open(path, newline="", encoding="utf-8-sig") as fh:
        lines = (line for line in fh if not line.startswith("#"))
        reader = csv.reader(lines)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise SampleTableError(f"{path}: empty file") from None
        rows = list(reader)
    if len(set(header)) != len(header):
        raise SampleTableError(f"{path}: duplicate column names in header")
    out: dict[str, list[Any]] = {h: [] for h in header}
    for r, row in enumerate(rows, start=1):
        if not row:
            continue
        if len(row) != len(header):
            raise SampleTableError(
                f"{path}: row {r} has {len(row)} fields, the header has {len(header)}"
            )
        for name, cell in zip(header, row, strict=True):
            out[name].append(_parse_cell(path, r, name, cell) if name in numeric else cell)
    cols: dict[str, NDArray[Any]] = {}
    for name, values in out.items():
        if name in numeric:
            cols[name] = np.asarray(values, dtype=np.float64)
        else:
            try:
                cols[name] = np.asarray(values, dtype=np.float64)
            except ValueError:
                cols[name] = np.asarray(values, dtype=object)
    return cols


def _parse_cell(path: Path, row: int, column: str, cell: str) -> float:
    cell = cell.strip()
    if cell == "":
        if column in ("theta_l", "theta_i", "theta_r"):
            return math.nan
        raise SampleTableError(f"{path}: row {row}, column {column} is empty")
    try:
        return float(cell)
    except ValueError:
        raise SampleTableError(
            f"{path}: row {row}, column {column}: {cell!r} is not a number"
        ) from None
