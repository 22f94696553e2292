"""Multi-angle spectrophotometer exports (X-Rite MA-T6/MA-T12/MA98, BYK-mac i) as CSV.

One row per sample, one group of columns per geometry (``IasA`` names, :mod:`.geometry`)::

    # illuminant: D65          (optional header lines: the CIELAB's illuminant and observer;
    # observer: 10              default D65 and 10 deg, the instruments' usual setting)
    sample,45as-15_L,45as-15_a,45as-15_b,45as15_L,45as15_a,45as15_b,...
    standard,101.2,-1.3,-4.8,...

or spectral reflectance factors (0-1, or percent with ``# units: percent``) per geometry::

    sample,45as15_400,45as15_410,...,45as15_700,45as25_400,...

Every geometry needs ``_L, _a, _b`` (or the same evenly spaced wavelengths as the others);
other columns are ignored except ``sample`` (the name; default ``row N``). Layouts:
``examples/instrument/`` and ``docs/color.md``.

A sample becomes a sample table (:meth:`InstrumentFile.to_table`): channels ``xyz``
(``fr = (X/Xn, Y/Yn, Z/Zn) / pi``, ``meta["white_xyz"]``), one row per geometry, ``theta_i = I``
and ``theta_r = I - A``; spectral rows go through the goniospectrophotometer path
(:meth:`gonio.sources.spectral.SpectralSampleTable.to_rgb`, ``space="xyz"``).
"""

from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GonioError
from .colorimetry import ColorSpace
from .geometry import AngleGeometry
from .multiangle import MultiAngleColors

__all__ = [
    "InstrumentFile",
    "fit_table",
    "is_instrument_csv",
    "open_instrument",
    "read_instrument",
    "read_instrument_csv",
    "short_name",
]

Array = NDArray[np.float64]
_COL_RE = re.compile(
    r"^\s*(-?\d+(?:\.\d+)?)\s*as\s*(-?\d+(?:\.\d+)?)\s*_\s*(L|a|b|\d+(?:\.\d+)?)\s*$",
    re.IGNORECASE,
)
_HEADER_RE = re.compile(r"^#\s*(illuminant|observer|units)\s*:\s*(\S+)", re.IGNORECASE)


@dataclass(frozen=True)
class InstrumentFile:
    """The samples of one export: ``lab`` ``(S, G, 3)`` or ``spectra`` ``(S, G, L)``."""

    path: Path
    samples: tuple[str, ...]
    geometries: tuple[AngleGeometry, ...]
    illuminant: str = "D65"
    observer: str = "10"
    lab: Array | None = None
    wavelengths: Array | None = None
    spectra: Array | None = None
    header: dict[str, str] = field(default_factory=dict)
    #: the CIELAB reference white (``Y = 1``) when the file states it (a digital standard,
    #: :mod:`.standard`); else the white of ``illuminant`` and ``observer``
    white_xyz: Array | None = None

    def __post_init__(self) -> None:
        if self.spectra is not None and self.wavelengths is not None:
            _check_fraction(self)

    @property
    def spectral(self) -> bool:
        return self.spectra is not None

    def index(self, sample: str | None) -> int:
        if sample is None or sample == "":
            return 0
        if sample in self.samples:
            return self.samples.index(sample)
        raise GonioError(
            f"{self.path}: no sample {sample!r} (samples: {', '.join(self.samples[:10])})"
        )

    def spectral_table(self, sample: str | None = None) -> Any:
        from ..sources.spectral import SpectralSampleTable

        if self.spectra is None or self.wavelengths is None:
            raise GonioError(f"{self.path}: not a spectral export")
        k = self.index(sample)
        g = self.geometries
        return SpectralSampleTable(
            np.array([x.theta_i for x in g]),
            np.array([x.theta_r for x in g]),
            self.wavelengths,
            self.spectra[k],
            {"source": f"instrument:{self.path.name}#{self.samples[k]}", "file": str(self.path)},
        )

    def colors(
        self, sample: str | None = None, illuminant: str | None = None, observer: str | None = None
    ) -> MultiAngleColors:
        """CIELAB per geometry: the file's own (Lab exports) or integrated (spectral ones);
        an illuminant or observer the file names but colour-science lacks names the file."""
        try:
            return self._colors(sample, illuminant, observer)
        except GonioError as exc:
            if illuminant is None and observer is None and str(self.path) not in str(exc):
                raise GonioError(f"{self.path}: {exc}") from None  # the file's own header
            raise

    def _colors(
        self, sample: str | None, illuminant: str | None, observer: str | None
    ) -> MultiAngleColors:
        from .tables import spectral_colors

        k = self.index(sample)
        name = f"{self.path.name}#{self.samples[k]}"
        if self.spectral:
            c = spectral_colors(
                self.spectral_table(sample),
                self.geometries,
                illuminant=illuminant or self.illuminant,
                observer=observer or self.observer,
                tolerance_deg=1e-6,
            )
            return MultiAngleColors(c.geometries, c.beta, c.xyz, c.lab, c.space, source=name)
        self._same_conditions(illuminant, observer)
        space = self.space()
        lab = np.asarray(self.lab, dtype=np.float64)[k]
        xyz = _lab_to_xyz(lab, space.white_xyz)
        beta = xyz / space.white_xyz
        return MultiAngleColors(self.geometries, beta, xyz, lab, space, source=name)

    def space(self) -> ColorSpace:
        from .characterisation import spectral_xyz

        if self.white_xyz is not None:  # the file's own (observer "": a white no CIE one has)
            from ..sources.spectral import observer_name

            white = np.asarray(self.white_xyz, dtype=np.float64)
            obs = observer_name(self.observer) if self.observer else ""
        else:
            wl = np.arange(380.0, 781.0, 5.0)
            _, white, obs = spectral_xyz(wl, np.ones((1, wl.size)), self.illuminant, self.observer)
        return ColorSpace("xyz", np.diag(white), white, f"{self.illuminant}, {obs}".rstrip(", "))

    def _same_conditions(self, illuminant: str | None, observer: str | None) -> None:
        from ..sources.spectral import observer_name

        if illuminant and illuminant.strip().lower() != self.illuminant.strip().lower():
            raise GonioError(
                f"{self.path}: CIELAB measured under {self.illuminant} cannot be re-computed "
                f"under {illuminant} (a spectral export can)"
            )
        if observer and (
            not self.observer or observer_name(observer) != observer_name(self.observer)
        ):
            raise GonioError(
                f"{self.path}: CIELAB measured for observer {self.observer} cannot be "
                f"re-computed for {observer} (a spectral export can)"
            )

    def to_table(self, sample: str | None = None, observer: str | None = None) -> Any:
        """A sample table (channels ``xyz``) of one sample, one row per geometry."""
        from ..samples import SampleTable

        k = self.index(sample)
        meta: dict[str, Any] = {
            "instrument": {
                "file": str(self.path),
                "sample": self.samples[k],
                "geometries": [g.name for g in self.geometries],
            },
        }
        if self.spectral:
            t = self.spectral_table(sample).to_rgb(
                illuminant=self.illuminant, space="xyz", observer=observer or self.observer
            )
            t.meta.update(meta, source=f"instrument:{self.path.name}#{self.samples[k]}")
            return t
        c = self.colors(sample)
        ok = np.isfinite(c.beta).all(axis=1)  # a digital standard's geometries not measured
        if not ok.any():
            raise GonioError(f"{self.path}: sample {self.samples[k]}: no geometry has a colour")
        g = [x for x, keep in zip(self.geometries, ok, strict=True) if keep]
        if not ok.all():
            missed = [x.name for x, keep in zip(self.geometries, ok, strict=True) if not keep]
            meta["instrument"]["not_measured"] = missed
        return SampleTable.from_in_plane(
            [x.theta_i for x in g],
            [x.theta_r for x in g],
            c.beta[ok] / np.pi,
            theta_l=[x.theta_i for x in g],
            meta={
                **meta,
                "source": f"instrument:{self.path.name}#{self.samples[k]}",
                "channels": "xyz",
                "white_xyz": c.space.white_xyz.tolist(),
                "illuminant": self.illuminant,
                "observer": c.space.note,
                "columns": {"R": "X/Xn/pi", "G": "Y/Yn/pi", "B": "Z/Zn/pi"},
            },
        )


def _lab_to_xyz(lab: Array, white: Array) -> Array:
    import colour

    xy = white[:2] / white.sum()
    return np.asarray(colour.Lab_to_XYZ(lab, xy), dtype=np.float64) * white[1]


def is_instrument_csv(path: str | os.PathLike[str]) -> bool:
    """True when the first non-comment line of a CSV has an ``IasA_...`` column."""
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    return any(_COL_RE.match(c) for c in next(csv.reader([line])))
    except (OSError, UnicodeDecodeError):
        return False
    return False


def split_header(text: str, pattern: re.Pattern[str]) -> tuple[dict[str, str], list[Any]]:
    """``# key: value`` lines that ``pattern`` matches (group 1 the key, lower-cased; group 2
    the value), and the other non-comment, non-blank lines parsed as CSV: ``(line number,
    fields)`` each (a quoted field may not span lines)."""
    header: dict[str, str] = {}
    body = []
    for n, line in enumerate(text.splitlines(), start=1):
        m = pattern.match(line.strip())
        if m:
            header[m.group(1).lower()] = m.group(2)
        elif line.strip() and not line.lstrip().startswith("#"):
            body.append((n, line))
    fields = csv.reader(io.StringIO("\n".join(b[1] for b in body)))
    return header, [(b[0], r) for b, r in zip(body, fields, strict=True)]


def read_instrument_csv(path: str | os.PathLike[str]) -> InstrumentFile:
    """Read an instrument CSV (layouts in the module docstring); one clear error per fault."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise GonioError(f"{path}: cannot read instrument file: {exc}") from None
    header, rows = split_header(text, _HEADER_RE)
    if not rows:
        raise GonioError(f"{path}: empty instrument file (no header row)")
    (_, cols), data = rows[0], rows[1:]
    cols = [c.strip() for c in cols]
    groups = _column_groups(path, cols)
    if not data:
        raise GonioError(f"{path}: no sample rows")
    scale = 0.01 if header.get("units", "").lower() in ("percent", "%") else 1.0
    names = []
    sample_col = next((i for i, c in enumerate(cols) if c.lower() in ("sample", "name")), None)
    values = np.empty((len(data), len(cols)))
    used = sorted({i for g in groups.values() for i in g.values()})
    for s, (line, row) in enumerate(data):
        if len(row) != len(cols):
            raise GonioError(f"{path}: line {line}: {len(row)} fields, the header has {len(cols)}")
        names.append(row[sample_col].strip() if sample_col is not None else f"row {s + 1}")
        for i in used:
            try:
                values[s, i] = float(row[i])
            except ValueError:
                raise GonioError(
                    f"{path}: line {line}, column {cols[i]}: {row[i]!r} is not a number"
                ) from None
            if not np.isfinite(values[s, i]):
                raise GonioError(f"{path}: line {line}, column {cols[i]}: not finite")
    geos = tuple(AngleGeometry.parse(g) for g in groups)
    kinds = {tuple(sorted(q)) for q in groups.values()}
    common = dict(
        path=path,
        samples=tuple(names),
        geometries=geos,
        header=header,
        illuminant=header.get("illuminant", "D65"),
        observer=header.get("observer", "10"),
    )
    if all(set(q) == {"L", "a", "b"} for q in groups.values()):
        lab = np.stack([values[:, [q["L"], q["a"], q["b"]]] for q in groups.values()], axis=1)
        return InstrumentFile(lab=lab, **common)
    first = next(iter(groups))
    for g, q in groups.items():
        if any(k in ("L", "a", "b") for k in q):
            need = {"L", "a", "b"} - set(q)
            what = (
                f"missing column(s) {', '.join(f'{g}_{x}' for x in sorted(need))}"
                if need
                else "mixes CIELAB and spectral columns"
            )
            raise GonioError(f"{path}: geometry {g}: {what}")
    if len(kinds) != 1:
        raise GonioError(f"{path}: {_wavelength_mismatch(groups)}")
    wl_keys = sorted(groups[first], key=float)
    wl = np.array([float(k) for k in wl_keys])
    spectra = np.stack([values[:, [groups[g][k] for k in wl_keys]] for g in groups], axis=1)
    return InstrumentFile(wavelengths=wl, spectra=spectra * scale, **common)


#: a reflectance factor above this (L* ~ 250) is a percentage read as a fraction: the bright
#: near-specular geometries of metallic and pearlescent paints reach ~5 (L* ~ 170)
MAX_REFLECTANCE_FACTOR = 10.0


def _check_fraction(f: InstrumentFile) -> None:
    """Refuse spectra whose largest value (> :data:`MAX_REFLECTANCE_FACTOR`) is a percentage."""
    r = np.asarray(f.spectra, dtype=np.float64)
    s, g, w = np.unravel_index(int(np.argmax(r)), r.shape)
    if r[s, g, w] > MAX_REFLECTANCE_FACTOR:
        raise GonioError(
            f"{f.path}: sample {f.samples[s]!r}, geometry {f.geometries[g].name}, "
            f"{float(np.asarray(f.wavelengths)[w]):g} nm: reflectance factor {r[s, g, w]:g} > "
            f"{MAX_REFLECTANCE_FACTOR:g} is a percentage, not a 0-1 fraction "
            "(CSV: add a '# units: percent' line)"
        )


def _wavelength_mismatch(groups: dict[str, dict[str, int]]) -> str:
    """Which geometry lacks which wavelength columns (nm) the other geometries have."""
    every = set().union(*(set(q) for q in groups.values()))
    for g, q in groups.items():
        if lacking := sorted(every - set(q), key=float):
            cols = ", ".join(f"{g}_{w}" for w in lacking[:5])
            more = f" and {len(lacking) - 5} more" if len(lacking) > 5 else ""
            return f"geometry {g} lacks the wavelength column(s) {cols}{more} the others have"
    return "the geometries have different wavelengths"  # unreachable: some group lacks one


def _column_groups(path: Path, cols: list[str]) -> dict[str, dict[str, int]]:
    groups: dict[str, dict[str, int]] = {}
    for i, c in enumerate(cols):
        m = _COL_RE.match(c)
        if not m:
            continue
        geo = AngleGeometry(float(m.group(1)), float(m.group(2))).name
        q = m.group(3)
        q = {"l": "L", "a": "a", "b": "b"}.get(q.lower()) or f"{float(q):g}"
        if q in groups.setdefault(geo, {}):
            raise GonioError(f"{path}: column {c} appears twice")
        groups[geo][q] = i
    if not groups:
        raise GonioError(
            f"{path}: no geometry columns (expected e.g. 45as15_L, 45as15_a, 45as15_b or "
            "45as15_400 ... 45as15_700)"
        )
    for g, q in groups.items():
        if set(q) & {"L", "a", "b"} and set(q) != {"L", "a", "b"}:
            need = {"L", "a", "b"} - set(q)
            if need:
                raise GonioError(
                    f"{path}: geometry {g}: missing column(s) "
                    f"{', '.join(f'{g}_{x}' for x in sorted(need))}"
                )
    return groups


def open_instrument(path: str | os.PathLike[str]) -> InstrumentFile | None:
    """The instrument CSV, CxF3 file (:func:`gonio.color.cxf.read_cxf`) or digital standard
    (:func:`gonio.color.standard.load_standard`, parsed once) at ``path``; None when it is
    none of them."""
    from .cxf import is_cxf, read_cxf
    from .standard import load_standard

    p = Path(path)
    if is_cxf(p):
        return read_cxf(p)
    std = load_standard(p)
    if std is not None:
        return std
    if p.suffix.lower() == ".csv" and p.is_file() and is_instrument_csv(p):
        return read_instrument_csv(p)
    return None


def read_instrument(path: str | os.PathLike[str]) -> InstrumentFile:
    """:func:`open_instrument`, an error when ``path`` is no instrument file (a CSV's: what
    its columns lack, :func:`read_instrument_csv`)."""
    inst = open_instrument(path)
    if inst is None and Path(path).suffix.lower() == ".csv":
        return read_instrument_csv(path)
    if inst is None:
        raise GonioError(f"{path}: not an instrument file (CSV, CxF3 or a gonio color standard)")
    return inst


def split_sample(spec: str | os.PathLike[str]) -> tuple[str, str | None]:
    """``"file.csv#standard"`` -> ``("file.csv", "standard")``; a ``#`` may be part of the
    file's name (``lot#7.csv#standard``): the first split whose file exists is taken, the
    whole text when it is a file, else the first ``#`` (the error then names that file).
    ``nbrdf:NAME#reciprocal`` is not split (its option)."""
    text = str(spec)
    if "#" not in text or text.startswith("nbrdf:") or Path(text).is_file():
        return text, None
    cuts = [i for i, c in enumerate(text) if c == "#"]
    for i in cuts:
        if Path(text[:i]).is_file():
            return text[:i], text[i + 1 :] or None
    return text[: cuts[0]], text[cuts[0] + 1 :] or None


def short_name(spec: str | os.PathLike[str]) -> str:
    """A colour set's short name: its ``#SAMPLE``, else its file's stem (``nbrdf:NAME`` as
    it is); the full ``spec`` is its provenance."""
    file, sample = split_sample(spec)
    return sample or Path(file).stem or file


def fit_table(spec: str | os.PathLike[str], model: str) -> tuple[Any, list[str]] | None:
    """The sample table to fit from an instrument file, and the warnings to print; None when
    ``spec`` is no instrument file (:func:`open_instrument`: it is read and parsed once).

    Warns when ``model`` has more free parameters than the file has independent geometries
    (each geometry is one (wi, wo) pair: three numbers that the shape parameters share).
    """
    from ..models import get_model

    path, sample = split_sample(spec)
    inst = open_instrument(path)
    if inst is None:
        return None
    name = Path(path).name
    table = inst.to_table(sample)
    notes = []
    missed = table.meta["instrument"].get("not_measured")
    if missed:
        notes.append(f"{name}: {', '.join(missed)} not measured: left out of the fit")
    n_par, n_geo = len(get_model(model).flat_names()), len(table.rgb)
    if n_par > n_geo:
        notes.append(
            f"{name}: model {model} has {n_par} free parameters but the file has "
            f"{n_geo} independent geometries: the fit is under-determined (its angular shape "
            "between them is a guess)"
        )
    return table, notes
