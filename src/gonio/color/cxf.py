"""Multi-angle CxF3 (ISO 17972-1) files as :class:`gonio.color.instrument.InstrumentFile`.

The parts read (element names of the CxF3-core schema; namespaces ignored)::

    CxF/Resources/ObjectCollection/Object[@Name]/ColorValues/
        ReflectanceSpectrum[@ColorSpecification, @StartWL]  "r400 r410 ..." (factor, 0-3)
        ColorCIELab[@ColorSpecification]/L, A, B
    CxF/Resources/ColorSpecificationCollection/ColorSpecification[@Id]/
        TristimulusSpec/Illuminant ("D65"), Observer ("10_Degree" | "2_Degree")
        MeasurementSpec/WavelengthRange[@StartWL, @Increment]
        MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle/IlluminationAngle, Aspecular

One ColorSpecification per geometry; every Object needs a value at every geometry the file
names (else one clear error). Out-of-plane angles (``BRDFAngle/Azimuth``) are refused: gonio's
``IasA`` geometries are in the plane of incidence. Example: ``examples/instrument/byk.cxf``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError
from .geometry import AngleGeometry

__all__ = ["is_cxf", "read_cxf", "standard_white", "write_cxf"]


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(el: ET.Element, *names: str) -> ET.Element | None:
    for name in names:
        el = next((c for c in el if _local(c.tag) == name), None)  # type: ignore[assignment]
        if el is None:
            return None
    return el


def _all(el: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in el.iter() if _local(c.tag) == name]


def is_cxf(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is an XML file whose root element is ``CxF``."""
    p = Path(path)
    if p.suffix.lower() not in (".cxf", ".xml") or not p.is_file():
        return False
    try:
        for _, el in ET.iterparse(p, events=("start",)):
            return _local(el.tag) == "CxF"
    except (ET.ParseError, OSError):
        return False
    return False


def _num(path: Path, el: ET.Element | None, what: str) -> float:
    try:
        v = float((el.text if el is not None else "") or "")
    except ValueError:
        raise GonioError(f"{path}: {what}: not a number") from None
    if not np.isfinite(v):
        raise GonioError(f"{path}: {what}: not finite")
    return v


def _specs(path: Path, root: ET.Element) -> dict[str, dict[str, Any]]:
    """ColorSpecification Id -> geometry, wavelength start/increment, illuminant, observer."""
    out: dict[str, dict[str, Any]] = {}
    for cs in _all(root, "ColorSpecification"):
        sid = cs.get("Id")
        if sid is None:
            continue
        angle = _child(cs, "MeasurementSpec", "GeometryChoice", "MultiAngle", "BRDFAngle")
        if angle is None:
            continue
        if _child(angle, "Azimuth") is not None and _num(path, _child(angle, "Azimuth"), sid):
            raise GonioError(f"{path}: ColorSpecification {sid}: out-of-plane (Azimuth) angle")
        geo = AngleGeometry(
            _num(path, _child(angle, "IlluminationAngle"), f"{sid} IlluminationAngle"),
            _num(path, _child(angle, "Aspecular"), f"{sid} Aspecular"),
        )
        wr = _child(cs, "MeasurementSpec", "WavelengthRange")
        tri = _child(cs, "TristimulusSpec")
        ill = _child(tri, "Illuminant") if tri is not None else None
        obs = _child(tri, "Observer") if tri is not None else None
        out[sid] = {
            "geometry": geo,
            "start": None if wr is None else wr.get("StartWL"),
            "step": None if wr is None else wr.get("Increment"),
            "illuminant": (ill.text or "D65").strip() if ill is not None else "D65",
            "observer": (obs.text or "10").strip().split("_")[0] if obs is not None else "10",
        }
    if not out:
        raise GonioError(f"{path}: no multi-angle ColorSpecification (MultiAngle/BRDFAngle)")
    return out


def read_cxf(path: str | os.PathLike[str]) -> Any:
    """Read a multi-angle CxF3 file (see the module docstring); one clear error per fault."""
    from .instrument import InstrumentFile

    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise GonioError(f"{path}: cannot read CxF3 XML: {exc}") from None
    specs = _specs(path, root)
    objects = _all(root, "Object")
    if not objects:
        raise GonioError(f"{path}: no Object (sample) in the ObjectCollection")
    geos = list(dict.fromkeys(s["geometry"].name for s in specs.values()))
    names, lab, spectra = [], [], []
    grids: list[tuple[str, np.ndarray]] = []  # (object geometry, wavelengths) per spectrum
    for k, obj in enumerate(objects):
        name = obj.get("Name") or obj.get("Id") or f"object {k + 1}"
        names.append(name)
        lab_g: dict[str, list[float]] = {}
        spec_g: dict[str, np.ndarray] = {}
        values = _child(obj, "ColorValues")
        for v in list(values) if values is not None else []:
            sid = v.get("ColorSpecification", "")
            kind = _local(v.tag)
            if kind not in ("ReflectanceSpectrum", "ColorCIELab"):
                continue
            if sid not in specs:
                raise GonioError(f"{path}: {name}: {kind} names unknown ColorSpecification {sid!r}")
            s, g = specs[sid], specs[sid]["geometry"].name
            if kind == "ColorCIELab":
                lab_g[g] = [_num(path, _child(v, q), f"{name} {g} {q}") for q in "LAB"]
                continue
            try:
                r = np.array([float(t) for t in (v.text or "").split()])
            except ValueError:
                raise GonioError(f"{path}: {name} {g}: spectrum is not numbers") from None
            start = v.get("StartWL") or s["start"]
            if not np.all(np.isfinite(r)):
                bad = int(np.count_nonzero(~np.isfinite(r)))
                raise GonioError(f"{path}: {name} {g}: {bad} NaN/inf value(s) in the spectrum")
            if start is None or s["step"] is None or r.size < 2:
                raise GonioError(f"{path}: {name} {g}: spectrum without StartWL/Increment")
            grids.append((f"{name} {g}", float(start) + float(s["step"]) * np.arange(r.size)))
            spec_g[g] = r
        have = spec_g if spec_g else lab_g
        missing = [g for g in geos if g not in have]
        if missing:
            raise GonioError(f"{path}: {name}: no value at geometry {', '.join(missing)}")
        (spectra if spec_g else lab).append([have[g] for g in geos])
    if spectra and lab:
        raise GonioError(f"{path}: some objects are spectral, others CIELAB only")
    wl = _common_grid(path, grids) if grids else None
    first = next(iter(specs.values()))
    views = {(v["illuminant"], v["observer"]) for v in specs.values()}
    if len(views) > 1:  # one white per file: colours under others are not comparable
        raise GonioError(
            f"{path}: ColorSpecifications under different illuminants / observers "
            f"({', '.join(f'{i} {o} deg' for i, o in sorted(views))}): one white per file"
        )
    common = dict(
        path=path,
        samples=tuple(names),
        geometries=tuple(AngleGeometry.parse(g) for g in geos),
        illuminant=first["illuminant"],
        observer=first["observer"],
        header={"format": "CxF3"},
    )
    if spectra:
        return InstrumentFile(wavelengths=wl, spectra=np.array(spectra, dtype=np.float64), **common)
    return InstrumentFile(lab=np.array(lab, dtype=np.float64), **common)


def _common_grid(path: Path, grids: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """The wavelengths every spectrum shares, or one error naming a spectrum off the grid most
    of them share (the odd one, not the one read after it)."""

    def key(w: np.ndarray) -> tuple[float, ...]:
        return tuple(np.round(w, 6))

    counts: dict[tuple[float, ...], int] = {}
    for _, w in grids:
        counts[key(w)] = counts.get(key(w), 0) + 1
    if len(counts) == 1:
        return grids[0][1]
    common = max(counts, key=lambda k: counts[k])
    where, w = next((n, w) for n, w in grids if key(w) != common)
    raise GonioError(
        f"{path}: {where}: wavelengths {_span(w)} differ from the {counts[common]} other "
        f"spectra's {_span(np.asarray(common))}"
    )


def _span(w: np.ndarray) -> str:
    step = f" in {w[1] - w[0]:g} nm steps" if w.size > 1 else ""
    return f"{w[0]:g}-{w[-1]:g} nm{step}"


# ----------------------------------------------------------------------------- writing
_NS = "http://colorexchangeformat.com/CxF3-core"


def standard_white(white_xyz: Any) -> tuple[str, str]:
    """``(illuminant, observer)`` of a CIELAB reference white (``Y = 1``): the CIE standard
    illuminant and observer whose white it is (chromaticity within 2e-4), as CxF3 names them;
    :class:`GonioError` for any other white (CxF3 would need it as a custom spectrum)."""
    import colour

    from ..sources.spectral_rgb import fluorescent_alias

    w = np.asarray(white_xyz, dtype=np.float64)
    xy = w[:2] / w.sum()
    for obs, key in (("2", "CIE 1931 2 Degree Standard Observer"),
                     ("10", "CIE 1964 10 Degree Standard Observer")):  # fmt: skip
        for name in ("D65", "D50", "A", "C", "D55", "D75", "E", "F2", "F7", "F11"):
            ref = colour.CCS_ILLUMINANTS[key].get(fluorescent_alias(name))  # F11: FL11 there
            if ref is not None and np.all(np.abs(np.asarray(ref) - xy) < 2e-4):
                return name, obs
    raise GonioError(
        f"CIELAB white xy ({xy[0]:.4f}, {xy[1]:.4f}) is not a CIE standard illuminant that "
        "CxF3 can name: write CSV instead"
    )


def write_cxf(
    path: str | os.PathLike[str],
    objects: list[tuple[str, str, Any]],
    creator: str = "gonio",
) -> Path:
    """Multi-angle CxF3 of CIELAB colours, atomically: ``objects`` are ``(name, object_type,
    colors)`` with ``object_type`` ``"Standard"`` or ``"Target"`` and ``colors`` a
    :class:`gonio.color.multiangle.MultiAngleColors`; one ``ColorCIELab`` per geometry, one
    ``ColorSpecification`` per geometry (``Colorimetric_Reflectance``, the illuminant and
    observer of the colours' white, ``MultiAngle/BRDFAngle``), the elements :func:`read_cxf`
    reads. Geometries where any object has no colour (a table that does not reach them) are
    left out; none left, or objects with other whites or geometries, is an error."""
    import datetime

    from ..atomic import atomic_write

    path = Path(path)
    first = objects[0][2]
    white = standard_white(first.space.white_xyz)
    for name, _, c in objects:
        if [g.name for g in c.geometries] != [g.name for g in first.geometries]:
            raise GonioError(f"{path}: {name}: other geometries than {objects[0][0]}")
        if standard_white(c.space.white_xyz) != white:
            raise GonioError(f"{path}: {name}: another CIELAB white than {objects[0][0]}")
    keep = [k for k in range(len(first.geometries)) if all(c.measured[k] for *_, c in objects)]
    if not keep:
        raise GonioError(f"{path}: no geometry has a colour for every object")
    ET.register_namespace("cc", _NS)

    def sub(parent: ET.Element, tag: str, text: str | None = None, **attrs: str) -> ET.Element:
        el = ET.SubElement(parent, f"{{{_NS}}}{tag}", attrs)
        el.text = text
        return el

    root = ET.Element(f"{{{_NS}}}CxF")
    info = sub(root, "FileInformation")
    sub(info, "Creator", creator)
    sub(info, "CreationDate", datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%S"))
    sub(info, "Description", "multi-angle CIELAB (gonio color)")
    res = sub(root, "Resources")
    coll = sub(res, "ObjectCollection")
    for k, (name, kind, c) in enumerate(objects):
        values = sub(sub(coll, "Object", ObjectType=kind, Name=name, Id=f"o{k + 1}"), "ColorValues")
        for j in keep:
            lab = sub(values, "ColorCIELab", ColorSpecification=f"CS{c.geometries[j].name}")
            for q, v in zip("LAB", c.lab[j], strict=True):
                sub(lab, q, repr(float(v)))
    specs = sub(res, "ColorSpecificationCollection")
    for j in keep:
        g = first.geometries[j]
        cs = sub(specs, "ColorSpecification", Id=f"CS{g.name}")
        tri = sub(cs, "TristimulusSpec")
        sub(tri, "Illuminant", white[0])
        sub(tri, "Observer", f"{white[1]}_Degree")
        sub(tri, "Method", "E308")
        ms = sub(cs, "MeasurementSpec")
        sub(ms, "MeasurementType", "Colorimetric_Reflectance")
        angle = sub(sub(sub(ms, "GeometryChoice"), "MultiAngle"), "BRDFAngle", Notation=g.name)
        sub(angle, "IlluminationAngle", repr(float(g.illumination_deg)))
        sub(angle, "Aspecular", repr(float(g.aspecular_deg)))
    ET.indent(root)
    with atomic_write(path, "wb") as fh:
        fh.write(ET.tostring(root, encoding="UTF-8", xml_declaration=True))
    return path
