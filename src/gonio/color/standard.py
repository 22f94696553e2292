"""Digital standards: the multi-angle CIELAB that ``gonio color -o F.csv`` and ``--json`` write,
read back as an :class:`gonio.color.instrument.InstrumentFile` (one sample, CIELAB per geometry).

A QC engineer measures the master once (``gonio color MASTER -o standard.csv``) and judges every
later batch against it (``gonio color BATCH --reference standard.csv``). Both files say under
which viewing conditions their CIELAB holds, so that check (``gonio color``'s same-white rule)
works as for any other reference. The CSV::

    # format: gonio color
    # gonio_version: 0.1.0
    # source: byk.cxf#standard
    # kind: instrument (spectral)
    # illuminant: D65           (the CIE names of the white, cxf.standard_white; absent for a
    # observer: 10               white no standard illuminant has)
    # white_xyz: 0.9481 1.0 1.0730    (the CIELAB reference white, Y = 1, as repr floats)
    # geometries: 45as-15 45as15 45as25 45as45 45as75 45as110
    name,illumination_deg,aspecular_deg,measured,L,a,b,C,h,...,wi_x,...,wo_z

The JSON (``--json``) carries the same keys at its top level beside ``geometries`` (the rows).
Read back, only ``name``, ``L``, ``a``, ``b`` (and ``measured``, ``illumination_deg``,
``aspecular_deg`` when present) are used; every fault is one error naming the file and the row.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError
from .geometry import AngleGeometry, parse_geometries
from .multiangle import MultiAngleColors

__all__ = [
    "FORMAT",
    "describe",
    "load_standard",
    "provenance",
    "read_standard",
    "standard_header",
    "write_standard_csv",
]

#: the ``format`` of a digital standard (its first header line / JSON key)
FORMAT = "gonio color"
_KEYS = ("format", "gonio_version", "source", "sample", "kind", "reference", "illuminant",
         "observer", "white_xyz", "geometries", "tolerance", "de00_weights")  # fmt: skip
_HEADER_RE = re.compile(rf"^#\s*({'|'.join(_KEYS)})\s*:\s*(.*?)\s*$", re.IGNORECASE)
#: the columns an old (un-described) ``gonio color -o`` CSV has, to refuse it by name
_ROW_COLUMNS = {"name", "illumination_deg", "aspecular_deg", "L", "a", "b"}


def standard_header(
    colors: MultiAngleColors,
    source: str,
    kind: str,
    reference: str | None = None,
    sample: str | None = None,
) -> dict[str, Any]:
    """What makes a colour set self-describing: format, gonio version, source (as given: the
    provenance), sample (its short name, :func:`gonio.color.sources.ColorSource.name`), kind,
    the CIE illuminant and observer of its white (:func:`gonio.color.cxf.standard_white`;
    ``None`` for a white no standard illuminant has), ``white_xyz`` and the geometry names."""
    from .. import __version__
    from .cxf import standard_white
    from .instrument import short_name

    try:
        ill, obs = standard_white(colors.space.white_xyz)
    except GonioError:
        ill = obs = None
    out: dict[str, Any] = {"format": FORMAT, "gonio_version": __version__, "source": source,
                           "sample": sample or short_name(source), "kind": kind}  # fmt: skip
    if reference is not None:
        out["reference"] = reference
    out |= {
        "illuminant": ill,
        "observer": obs,
        "white_xyz": [float(v) for v in colors.space.white_xyz],
        "geometries": [g.name for g in colors.geometries],
    }
    return out


def write_standard_csv(
    path: str | os.PathLike[str], header: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]
) -> None:
    """``header`` (:func:`standard_header`) as ``# key: value`` lines, then one row per
    geometry (``wi``/``wo`` as ``wi_x ... wo_z``), atomically."""
    from ..atomic import atomic_write

    buf = io.StringIO()
    for key, v in header.items():
        if isinstance(v, list):
            v = " ".join(repr(float(x)) if key == "white_xyz" else str(x) for x in v)
        if v is not None:
            buf.write(f"# {key}: {v}\n")
    keys = [k for k in rows[0] if k not in ("wi", "wo")]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*keys, "wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z"])
    for r in rows:
        w.writerow([("" if r[k] is None else r[k]) for k in keys] + r["wi"] + r["wo"])
    with atomic_write(path, "w", newline="") as fh:
        fh.write(buf.getvalue())


def _csv_sniff(p: Path) -> bool:
    """A ``.csv`` whose ``# format:`` line is gonio color's (or, without one, whose first row
    has an old ``gonio color -o`` CSV's columns); reads only up to its first row."""
    if not p.is_file() or p.suffix.lower() != ".csv":
        return False
    try:
        with open(p, encoding="utf-8-sig") as fh:
            for line in fh:
                m = _HEADER_RE.match(line.strip())
                if m and m.group(1).lower() == "format":
                    return m.group(2).lower() == FORMAT
                if line.strip() and not line.lstrip().startswith("#"):
                    return {c.strip() for c in next(csv.reader([line]))} >= _ROW_COLUMNS
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return False


def _json_doc(p: Path) -> dict[str, Any] | None:
    """The parsed document of a ``.json`` standard, None when ``p`` is not one."""
    if not p.is_file() or p.suffix.lower() != ".json":
        return None
    try:
        doc = json.loads(p.read_bytes().decode("utf-8-sig"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    return doc if _standard_json(doc) else None


def _standard_json(doc: Any) -> bool:
    return (
        isinstance(doc, dict)
        and isinstance(doc.get("geometries"), list)
        and "model" not in doc
        and (doc.get("format") == FORMAT or "white_xyz" in doc)
    )


def load_standard(path: str | os.PathLike[str]) -> Any | None:
    """The digital standard ``path`` (CSV or JSON, see the module docstring) as an
    :class:`gonio.color.instrument.InstrumentFile` of one sample, its file read and parsed
    once; None when the file is no standard (then nothing else is read)."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        doc = _json_doc(p)
        return None if doc is None else _from_json(p, doc)
    if not _csv_sniff(p):
        return None
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise GonioError(f"{p}: cannot read the colour standard: {exc}") from None
    return _from_csv(p, text)


def read_standard(path: str | os.PathLike[str]) -> Any:
    """:func:`load_standard`, an error when ``path`` is no digital standard."""
    std = load_standard(path)
    if std is None:
        raise GonioError(
            f"{path}: not a gonio color standard (a .csv with '# format: {FORMAT}' or a .json "
            "with 'geometries' and 'white_xyz'): save one with gonio color MASTER -o standard.csv"
        )
    return std


def _from_json(path: Path, doc: dict[str, Any]) -> Any:
    rows = [(f"geometries[{k}]", r) for k, r in enumerate(doc["geometries"])]
    if not all(isinstance(r, dict) for _, r in rows):
        raise GonioError(f"{path}: 'geometries' must be a list of objects (one per geometry)")
    meta = {k: doc.get(k) for k in _KEYS if k not in ("geometries", "reference")}
    ref = doc.get("reference")  # a comparison's: the block of the standard it was judged against
    if ref is not None:
        meta["reference"] = ref.get("source", "?") if isinstance(ref, dict) else ref
    if isinstance(doc.get("geometry"), str):
        meta["geometries"] = [g.name for g in _parse(path, doc["geometry"], "'geometry'")]
    if isinstance(meta.get("tolerance"), dict):  # the limits as --json writes them
        from .tolerance import tolerance_text

        meta["tolerance"] = _checked(path, "'tolerance'", tolerance_text, meta["tolerance"])
    if isinstance(meta.get("de00_weights"), list):
        meta["de00_weights"] = ":".join(str(v) for v in meta["de00_weights"])
    return _standard(path, meta, rows)


def _checked(path: Path, where: str, parse: Any, value: Any, *args: Any) -> Any:
    """``parse(value, *args)``, its fault one error naming the file and the key."""
    try:
        return parse(value, *args)
    except (GonioError, TypeError, ValueError, KeyError) as exc:
        raise GonioError(f"{path}: {where}: {exc}") from None


def _from_csv(path: Path, text: str) -> Any:
    from .instrument import split_header

    header, body = split_header(text, _HEADER_RE)
    if not body:
        raise GonioError(f"{path}: no header row (name,L,a,b,...)")
    (line, cols), data = body[0], body[1:]
    cols = [c.strip() for c in cols]
    lacking = sorted({"name", "L", "a", "b"} - set(cols))
    if lacking:
        raise GonioError(
            f"{path}: line {line}: the header row lacks column(s) {', '.join(lacking)} "
            "(a gonio color CSV has name, L, a, b)"
        )
    rows = []
    for n, r in data:
        if len(r) != len(cols):
            raise GonioError(f"{path}: line {n}: {len(r)} fields, the header has {len(cols)}")
        rows.append((f"line {n}", dict(zip(cols, (v.strip() for v in r), strict=True))))
    meta: dict[str, Any] = dict(header)
    if "white_xyz" in meta:
        meta["white_xyz"] = meta["white_xyz"].split()
    if "geometries" in meta:
        meta["geometries"] = [g.name for g in _parse(path, meta["geometries"], "'# geometries'")]
    return _standard(path, meta, rows)


def _parse(path: Path, spec: str, where: str) -> tuple[AngleGeometry, ...]:
    try:
        return parse_geometries(",".join(re.split(r"[\s,]+", spec.strip())))
    except (GonioError, ValueError) as exc:
        raise GonioError(f"{path}: {where}: {exc}") from None


def _standard(path: Path, meta: Mapping[str, Any], rows: list[tuple[str, Any]]) -> Any:
    """The :class:`InstrumentFile` of a standard's header ``meta`` and its rows ``(where,
    row)``; one error naming the file (and the row) per fault."""
    from .instrument import InstrumentFile, short_name

    if meta.get("format") not in (None, FORMAT):
        raise GonioError(f"{path}: format {meta['format']!r} is not {FORMAT!r}")
    if not rows:
        raise GonioError(f"{path}: no geometry rows")
    white = _white(path, meta.get("white_xyz"))
    ill, obs = _viewing(path, meta.get("illuminant"), meta.get("observer"), white)
    geos: list[AngleGeometry] = []
    lab = np.full((len(rows), 3), np.nan)
    for k, (where, r) in enumerate(rows):
        g = _row_geometry(path, where, r)
        if g.name in [x.name for x in geos]:
            raise GonioError(f"{path}: {where}: geometry {g.name} appears twice")
        geos.append(g)
        if str(r.get("measured", True)).strip().lower() in ("false", "0"):
            continue  # a geometry the source does not reach: not compared (INCOMPLETE)
        for j, q in enumerate("Lab"):
            lab[k, j] = _number(path, f"{where}, column {q}", r.get(q))
    names = [g.name for g in geos]
    _check_judging(path, meta, geos)
    listed = meta.get("geometries")
    if listed is not None:
        for name in listed:
            if name not in names:
                raise GonioError(f"{path}: geometry {name} (in its header) has no row")
        for (where, _), name in zip(rows, names, strict=True):
            if name not in listed:
                raise GonioError(f"{path}: {where}: geometry {name} is not in its header")
    return InstrumentFile(
        path=path,
        samples=(str(meta.get("sample") or short_name(str(meta.get("source") or path.stem))),),
        geometries=tuple(geos),
        illuminant=ill,
        observer=obs,
        lab=lab[None],
        header={"format": FORMAT, **{k: str(v) for k, v in meta.items() if v is not None}},
        white_xyz=white,
    )


def _row_geometry(path: Path, where: str, r: Mapping[str, Any]) -> AngleGeometry:
    """The row's ``IasA`` geometry, its angle columns (when present) agreeing with its name."""
    name = str(r.get("name") or "").strip()
    if not name:
        raise GonioError(f"{path}: {where}: no geometry name")
    try:
        g = AngleGeometry.parse(name)
    except (GonioError, ValueError):
        raise GonioError(f"{path}: {where}: {name!r} is not a geometry (IasA: 45as15)") from None
    for col, want in (("illumination_deg", g.illumination_deg), ("aspecular_deg", g.aspecular_deg)):
        if r.get(col) not in (None, "") and _number(path, f"{where}, {col}", r[col]) != want:
            raise GonioError(f"{path}: {where}: {col} {r[col]} disagrees with its name {name}")
    return g


def _number(path: Path, where: str, v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise GonioError(f"{path}: {where}: {v!r} is not a number") from None
    if not np.isfinite(x):
        raise GonioError(f"{path}: {where}: {v!r} is not finite")
    return x


def _white(path: Path, v: Any) -> np.ndarray | None:
    if v is None:
        return None
    if not isinstance(v, list | tuple) or len(v) != 3:
        raise GonioError(f"{path}: white_xyz {v!r}: not three numbers (X Y Z, Y = 1)")
    w = np.array([_number(path, "white_xyz", x) for x in v])
    if not (np.all(w > 0) and abs(w[1] - 1.0) < 1e-9):
        raise GonioError(f"{path}: white_xyz {w.tolist()}: needs X, Z > 0 and Y = 1")
    return w


def _viewing(path: Path, ill: Any, obs: Any, white: np.ndarray | None) -> tuple[str, str]:
    """The standard's illuminant and observer, checked against its white: names without a
    white take the white of the names; a white without names is named by
    :func:`~gonio.color.cxf.standard_white` (or kept as it is, observer ``""``)."""
    from ..sources.spectral import observer_name
    from ..sources.spectral_rgb import fluorescent_alias
    from .cxf import standard_white

    if (ill is None) != (obs is None):
        raise GonioError(f"{path}: it names an illuminant or an observer, not both")
    try:
        named = None if white is None else standard_white(white)
    except GonioError:
        named = None
    if ill is None:
        if white is None:
            raise GonioError(
                f"{path}: no illuminant, observer or white_xyz: its CIELAB holds under unknown "
                "viewing conditions (written by an older gonio color: write it again)"
            )
        return named or (f"white XYZ {np.round(white, 5).tolist()}", "")
    ill, obs = str(ill).strip(), str(obs).strip()
    try:
        cmfs = observer_name(obs)
    except GonioError as exc:
        raise GonioError(f"{path}: {exc}") from None
    if white is not None and (
        named is None
        or fluorescent_alias(named[0]).upper() != fluorescent_alias(ill).upper()
        or observer_name(named[1]) != cmfs
    ):
        raise GonioError(
            f"{path}: illuminant {ill}, observer {obs} but its white_xyz "
            f"{np.round(white, 5).tolist()} is "
            + (f"{named[0]}/{named[1]}'s" if named else "no CIE standard illuminant's")
        )
    return ill, obs


def _check_judging(path: Path, meta: Mapping[str, Any], geos: Sequence[AngleGeometry]) -> None:
    """A standard's own ``tolerance`` and ``de00_weights`` (saved with ``gonio color MASTER
    -o std.csv --tolerance ... --de00-weights ...``) must read as the options would."""
    from .tolerance import parse_tolerance, parse_weights

    if meta.get("tolerance") is not None:
        _checked(path, "its tolerance", parse_tolerance, str(meta["tolerance"]), geos)
    if meta.get("de00_weights") is not None:
        _checked(path, "its de00_weights", parse_weights, str(meta["de00_weights"]))


def provenance(inst: Any) -> dict[str, str] | None:
    """Where a digital standard (an :class:`InstrumentFile` that :func:`load_standard` read)
    came from: its sample's short name, the ``source`` it was saved from, that source's
    ``kind``, the ``gonio_version`` that saved it, the ``tolerance`` and ``de00_weights`` saved
    with it and, for a comparison, its ``reference``; None for any other instrument file."""
    head = getattr(inst, "header", {}) or {}
    if head.get("format") != FORMAT:
        return None
    keys = ("source", "kind", "gonio_version", "reference", "tolerance", "de00_weights")
    return {"sample": inst.samples[0], **{k: head[k] for k in keys if k in head}}


def describe(prov: Mapping[str, str]) -> str:
    """``'standard' (saved from byk.cxf#standard, instrument (spectral), by gonio 0.1.0)``."""
    said = [f"saved from {prov['source']}" if "source" in prov else "",
            prov.get("kind", ""),
            f"by gonio {prov['gonio_version']}" if "gonio_version" in prov else ""]  # fmt: skip
    return f"{prov['sample']!r} ({', '.join(s for s in said if s)})"
