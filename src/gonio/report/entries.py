"""The fits a report shows: :class:`FitEntry` (material, sample table, labels),
:class:`ReportImage`, and :func:`as_entries`, which normalises what
:func:`gonio.report.html.write_report` accepts."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import GonioError
from ..material import Material
from ..samples import SampleTable
from .capture_groups import deg_label, theta_l_name
from .page import PNG_SIGNATURE

__all__ = ["PROVENANCE_KEYS", "FitEntry", "ReportImage", "as_entries"]

PROVENANCE_KEYS = ("metric", "optimizer", "seed", "cost", "nfev", "nit", "time_s", "engine")


@dataclass(frozen=True)
class ReportImage:
    """One PNG for the report: a caption and the image (bytes, or a path to a PNG file)."""

    caption: str
    png: bytes | str | os.PathLike[str]

    def data(self) -> bytes:
        raw = self.png if isinstance(self.png, bytes) else _read_png(Path(self.png))
        if not raw.startswith(PNG_SIGNATURE):
            raise GonioError(f"report image {self.caption!r} is not a PNG")
        return raw


@dataclass
class FitEntry:
    """One fit in a report: a material judged against a sample table.

    ``sample`` groups fits (one panel of the Err chart per sample, Fig. 12); ``subset`` names
    the data the fit used (e.g. ``"θL = {0°, −40°}"``, ``"GCMS"``). Empty fields are filled
    from the material's provenance and the table's metadata. ``scores`` (the output of
    :func:`gonio.metrics.score`) is computed when not given; ``history`` (``best``/``mean`` per
    generation) is taken from the material's provenance when not given.
    """

    material: Material
    table: SampleTable
    label: str = ""
    sample: str = ""
    subset: str = ""
    material_path: str | None = None
    table_path: str | None = None
    images: Sequence[ReportImage] = ()
    scores: Mapping[str, Any] | None = None
    history: Mapping[str, Any] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        prov = self.material.provenance
        self.label = self.label or self.material.name
        self.sample = self.sample or str(prov.get("sample") or self.table.meta.get("sample") or "")
        self.subset = self.subset or _subset_label(self.table, prov)
        self.images = [
            im if isinstance(im, ReportImage) else ReportImage(*im) for im in self.images
        ]
        for key in PROVENANCE_KEYS:
            if key not in self.info and prov.get(key) is not None:
                self.info[key] = prov[key]


def _subset_label(table: SampleTable, prov: Mapping[str, Any]) -> str:
    """``θL = {0°, −40°}`` for rig captures, ``θi = {0°, 40°}`` for goniometer sweeps."""
    if prov.get("subset"):
        return str(prov["subset"])
    name = theta_l_name(table)
    wanted = table.meta.get("subset_theta_l") or prov.get("subset_theta_l")
    if wanted:
        return f"{name} = {{" + ", ".join(deg_label(float(t)) for t in wanted) + "}"
    values = table.theta_l_values()
    if len(values) > 1:
        return f"{name} = all"
    if values:
        return f"{name} = {deg_label(values[0])}"
    return str(table.meta.get("source", "")) or "all samples"


def as_entries(
    fits: Iterable[Any], table: SampleTable | None = None, table_path: str | None = None
) -> list[FitEntry]:
    """Normalise what :func:`write_report` accepts into :class:`FitEntry` objects.

    Each item is a :class:`FitEntry`; a :class:`~gonio.material.Material` (judged against
    ``table``); a FitResult-like object with ``.material`` (and ``.history``); a
    ``(material, table)`` or ``(material, table, label)`` tuple; or a mapping with the
    :class:`FitEntry` fields.
    """
    out: list[FitEntry] = []
    for k, item in enumerate(fits):
        if isinstance(item, FitEntry):
            out.append(item)
        elif isinstance(item, Mapping):
            fields = _entry_fields(dict(item), k)
            fields.setdefault("table", table)
            if fields["table"] is None:
                raise GonioError(f"report entry {k + 1}: no sample table")
            out.append(FitEntry(**fields))
        elif isinstance(item, tuple):
            if len(item) not in (2, 3):
                raise GonioError(f"report entry {k + 1}: expected (material, table[, label])")
            out.append(FitEntry(_material(item[0], k), item[1], *item[2:]))
        else:
            if table is None:
                raise GonioError(f"report entry {k + 1}: no sample table to judge it against")
            out.append(_from_object(item, table, table_path, k))
    if not out:
        raise GonioError("a report needs at least one fit")
    return out


def _entry_fields(fields: dict[str, Any], k: int) -> dict[str, Any]:
    known = set(FitEntry.__dataclass_fields__)
    unknown = sorted(set(fields) - known)
    if unknown:
        raise GonioError(f"report entry {k + 1}: unknown field(s) {', '.join(unknown)}")
    fields["material"] = _material(fields.get("material"), k)
    return fields


def _material(obj: Any, k: int) -> Material:
    if isinstance(obj, Material):
        return obj
    mat = getattr(obj, "material", None)
    if isinstance(mat, Material):
        return mat
    raise GonioError(f"report entry {k + 1}: {type(obj).__name__} is not a material")


def _from_object(obj: Any, table: SampleTable, table_path: str | None, k: int) -> FitEntry:
    material = _material(obj, k)
    entry = FitEntry(material, table, table_path=table_path, history=getattr(obj, "history", None))
    for key in PROVENANCE_KEYS:  # a FitResult knows how it was obtained
        value = getattr(obj, "fun" if key == "cost" else key, None)
        if value is not None and not callable(value):
            entry.info[key] = value
    return entry


def _read_png(path: Path) -> bytes:
    if not path.is_file():
        raise GonioError(f"{path}: no such image file")
    return path.read_bytes()
