"""``gonio color`` SOURCE/REF resolution: material, ``nbrdf:NAME``, sample table, instrument file.

:func:`source_colors` returns the :class:`MultiAngleColors` of any of them plus the notes to
print once (assumptions about the channel space, geometries that need a model).

* material JSON / ``nbrdf:NAME``: fr exactly at each geometry (:func:`material_colors`);
* sample table (``.csv`` with its sidecar, ``.parquet``, ``.npz``): the samples near each
  geometry (:func:`gonio.color.tables.table_colors`); for a rig's capture table also which
  geometries its lamp angles can reach (:func:`gonio.color.tables.rig_coverage`);
* instrument CSV (``IasA_L``... columns; ``file.csv#SAMPLE`` picks a row, default the first)
  or CxF3 file (``file.cxf#SAMPLE``, :mod:`gonio.color.cxf`), or a digital standard that
  ``gonio color -o F.csv`` / ``--json`` wrote (:mod:`gonio.color.standard`).

RGB sources carry their own white (linear sRGB and ``model_rgb``: D65, 2°; ``xyz``: its
``white_xyz``; camera RGB: its characterisation's). ``illuminant``/``observer`` apply to
spectral data and to characterisations built from sensitivities.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import GonioError
from .colorimetry import SRGB_CHANNELS, color_space_or_fallback
from .geometry import AngleGeometry, parse_geometries
from .instrument import short_name, split_sample
from .multiangle import MultiAngleColors, material_colors
from .standard import describe, provenance
from .tables import DEFAULT_TOLERANCE_DEG, table_colors

__all__ = ["ColorSource", "source_colors", "split_sample"]

TABLE_SUFFIXES = (".csv", ".parquet", ".npz")


@dataclass
class ColorSource:
    """What :func:`source_colors` found: the colours, the kind of source, notes, rig coverage."""

    colors: MultiAngleColors
    kind: str
    notes: list[str] = field(default_factory=list)
    coverage: list[dict[str, Any]] | None = None
    table: Any = None
    #: a fitted material's ``provenance["coverage"]``: where the data it was fitted to reach
    fit_coverage: dict[str, Any] | None = None
    #: the short name of the colour set (``#SAMPLE`` or the one picked, else the file's stem)
    name: str = ""
    #: a digital standard's provenance (:func:`gonio.color.standard.provenance`)
    standard: dict[str, str] | None = None


def source_colors(
    spec: str,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    illuminant: str | None = None,
    observer: str | None = None,
    characterisation: Any | None = None,
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
    reference: bool = False,
) -> ColorSource:
    """Colours of ``spec`` at ``geometries`` (see the module docstring); ``reference``: it is
    the standard to judge against, which a comparison file is refused as (:func:`_refuse`)."""
    from ..material import NBRDF_PREFIX, load_material
    from .instrument import open_instrument

    geos = parse_geometries(geometries)
    text, sample = split_sample(str(spec))
    path = Path(text)
    inst = None if text.startswith(NBRDF_PREFIX) else open_instrument(path)
    if inst is None and (text.startswith(NBRDF_PREFIX) or path.suffix.lower() == ".json"):
        mat = load_material(text)
        space = color_space_or_fallback(mat.channels, mat.provenance, characterisation)
        out = ColorSource(material_colors(mat, geos, space=space), "material")
        out.name = short_name(text)
        out.notes += _space_notes(space.note, mat.channels, illuminant, observer)
        out.fit_coverage = (mat.provenance or {}).get("coverage") or None
        return out
    if not path.is_file():
        raise GonioError(f"{text}: no such file (a material JSON, nbrdf:NAME, table or export)")
    if inst is not None:
        prov = provenance(inst)
        if reference and prov is not None and "reference" in prov:
            _refuse(path, prov)  # before its colours: their errors would hide this one
        c = inst.colors(sample, illuminant, observer)
        kind = "instrument (spectral)" if inst.spectral else "instrument (CIELAB)"
        out = ColorSource(_restrict(c, geos, inst), kind, table=inst)
        out.name = inst.samples[inst.index(sample)]
        out.notes.append(f"{path.name}: sample {out.name!r}, {c.space.note}")
        if prov is not None:
            _standard(out, path, prov, c.space.note)
        return out
    if path.suffix.lower() not in TABLE_SUFFIXES:
        raise GonioError(
            f"{text}: unknown source type (material .json, nbrdf:NAME, table "
            f"{' '.join(TABLE_SUFFIXES)}, instrument .csv or CxF3 .cxf)"
        )
    from ..samples import read_table

    table = read_table(path)
    space = color_space_or_fallback(table.channels, table.meta, characterisation)
    c = table_colors(table, geos, space, tolerance_deg=tolerance_deg)
    out = ColorSource(c, "table", table=table, name=path.stem)
    out.notes += _space_notes(space.note, table.channels, illuminant, observer)
    need = [g.name for g, m in zip(c.geometries, c.measured, strict=True) if not m]
    if _is_capture_table(table) and need:  # the samples decide, not the lamps' nominal angles
        out.notes.append(
            f"{path.name}: the samples of its captures (theta_l "
            f"{', '.join(f'{t:g}' for t in sorted(set(table.theta_l.tolist())))}) do not "
            f"reach {', '.join(need)} (none within {tolerance_deg:g} deg): those need a "
            "fitted model"
        )
    return out


def _refuse(path: Path, prov: dict[str, str]) -> None:
    """A comparison (``gonio color SAMPLE --reference STD`` written with ``-o``/``--json``)
    holds its sample's colours in its rows, not the standard's: no reference."""
    raise GonioError(
        f"{path}: a comparison ({prov['sample']!r} judged against {prov['reference']}), not a "
        f"standard: its rows ('geometries') are the colours of {prov['sample']!r}, not of its "
        f"reference. Give the standard itself ({prov['reference']}) as --reference, or save "
        "one: gonio color MASTER -o standard.csv"
    )


def _standard(out: ColorSource, path: Path, prov: dict[str, str], note: str) -> None:
    """A digital standard's kind and note (its provenance); a comparison (:func:`_refuse`) as
    SOURCE is read as its sample's colours."""
    out.kind = (
        "comparison (CIELAB of its sample)" if "reference" in prov else "digital standard (CIELAB)"
    )
    out.standard = prov
    out.notes[-1] = f"{path.name}: {out.kind} {describe(prov)}, {note}"


def _restrict(c: MultiAngleColors, geos: tuple[AngleGeometry, ...], inst: Any) -> MultiAngleColors:
    """The instrument's colours at the requested geometries (NaN where it has none)."""
    import numpy as np

    names = [g.name for g in c.geometries]
    idx = [names.index(g.name) if g.name in names else -1 for g in geos]
    pick = np.array([max(i, 0) for i in idx])
    have = np.array([i >= 0 for i in idx])

    def sel(a: Any) -> Any:
        out = np.where(have[:, None], a[pick], np.nan)
        return out

    return MultiAngleColors(
        geos, sel(c.beta), sel(c.xyz), sel(c.lab), c.space, measured=have, source=c.source
    )


def _is_capture_table(table: Any) -> bool:
    src = str(table.meta.get("source", ""))
    return src.startswith("gonio measure") or table.meta.get("geometry") == "capture"


def _space_notes(
    note: str, channels: str, illuminant: str | None, observer: str | None
) -> list[str]:
    notes = [note] if note else []
    if channels in SRGB_CHANNELS and (
        (illuminant and illuminant.upper() != "D65") or (observer and observer not in ("2",))
    ):
        notes.append(
            f"{channels} carries its own white (D65, CIE 1931 2 deg); --illuminant/--observer "
            "apply to spectral data and characterisations only"
        )
    return notes
