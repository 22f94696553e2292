"""Spectral -> RGB: camera sensitivities, illuminants, CIE observers, channel weights.

See :mod:`gonio.sources.spectral` for the integral (:func:`channel_weights`): for channel
``c`` with sensitivity ``S_c`` under illuminant ``E``, ``fr_c = sum(beta W_c) / sum(W_c) /
pi`` with ASTM E308's weights ``W_c`` on uniform whole-nm grids (Eq. SP.2), else the
rectangle rule ``W_c = S_c E`` (Eq. SP.1).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import GonioError
from .spectral_csv import Array, _check_wavelengths, _csv_rows, _number, _wavelength

SPACES = {"camera": "camera_rgb", "xyz": "xyz", "srgb": "srgb_linear"}
CAMERAS = {"nikon-d200": "nikon_d200_380_780_5.json"}
CAMERA_ALIASES = {"nikon_d200": "nikon-d200", "d200": "nikon-d200", "nikon-d200": "nikon-d200"}
CMFS_NAME = "CIE 1931 2 Degree Standard Observer"
#: ``--observer`` values -> colour-science CMFS names (CIE 15:2004 standard observers).
OBSERVERS = {
    "2": CMFS_NAME,
    "10": "CIE 1964 10 Degree Standard Observer",
}


# ====================================================================== sensitivities
@dataclass(frozen=True)
class Sensitivities:
    """Three spectral sensitivity curves: ``values`` ``(M, 3)`` at ``wavelengths`` ``(M,)`` nm."""

    name: str
    wavelengths: Array
    values: Array
    labels: tuple[str, str, str] = ("R", "G", "B")

    def at(self, wl: Array) -> Array:
        """Curves at ``wl`` (nm) -> ``(L, 3)``: colour-science linear interpolation.

        Raises :class:`GonioError` if ``wl`` is outside the curves' range.
        """
        lo, hi = float(self.wavelengths[0]), float(self.wavelengths[-1])
        if wl[0] < lo - 1e-9 or wl[-1] > hi + 1e-9:
            raise GonioError(
                f"{self.name}: sensitivities cover {lo:g}-{hi:g} nm but the data span "
                f"{wl[0]:g}-{wl[-1]:g} nm"
            )
        import colour

        msds = colour.MultiSpectralDistributions(
            self.values,
            self.wavelengths,
            labels=list(self.labels),
            interpolator=colour.LinearInterpolator,
        )
        return np.asarray(msds[np.clip(wl, lo, hi)], dtype=np.float64).reshape(wl.size, 3)


def load_camera(spec: str | os.PathLike[str] | Sensitivities = "nikon-d200") -> Sensitivities:
    """Camera sensitivities: ``nikon-d200`` (shipped), or a file.

    Files: rawtoaces JSON (``spectral_data.data.main = {"380": [r, g, b], ...}``, the format of
    the shipped D200 curves) or CSV ``wavelength, r, g, b`` (a header line is optional); a
    :class:`Sensitivities` is returned as is.
    """
    if isinstance(spec, Sensitivities):
        return spec
    key = CAMERA_ALIASES.get(str(spec).strip().lower())
    if key is not None:
        return _shipped_camera(key)
    path = Path(spec)
    if not path.is_file():
        raise GonioError(
            f"camera {str(spec)!r}: not a file and not a built-in camera ({', '.join(CAMERAS)})"
        )
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except (UnicodeDecodeError, OSError) as exc:
        raise GonioError(f"{path}: cannot read sensitivities: {exc}") from None
    if path.suffix.lower() == ".json":
        wl, vals, labels = _camera_json(path, text)
    else:
        wl, vals, labels = _camera_csv(path, text)
    return _checked_curves(str(path), wl, vals, labels)


@lru_cache(maxsize=4)
def _shipped_camera(key: str) -> Sensitivities:
    ref = resources.files("gonio.data") / "camera" / CAMERAS[key]
    wl, vals, labels = _camera_json(Path(str(ref)), ref.read_text(encoding="utf-8"))
    return _checked_curves(key, wl, vals, labels)


def _camera_json(path: Path, text: str) -> tuple[list[float], list[list[float]], list[str]]:
    try:
        doc = json.loads(text)
        sd = doc["spectral_data"]
        data = sd["data"]["main"]
        labels = [str(s) for s in sd.get("index", {}).get("main", ["R", "G", "B"])]
        items = sorted((float(k), [float(x) for x in v]) for k, v in data.items())
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise GonioError(
            f"{path}: not a sensitivity JSON (needs spectral_data.data.main = "
            f"{{wavelength: [r, g, b]}}): {type(exc).__name__}: {exc}"
        ) from None
    return [w for w, _ in items], [v for _, v in items], labels


def _camera_csv(path: Path, text: str) -> tuple[list[float], list[list[float]], list[str]]:
    _, rows = _csv_rows(path, text)
    labels = ["R", "G", "B"]
    if rows and _wavelength(rows[0][1][0]) is None:  # a header line
        labels = [c.strip() for c in rows[0][1][1:4]]
        rows = rows[1:]
    wl: list[float] = []
    vals: list[list[float]] = []
    for line, row in rows:
        if len(row) != 4:
            raise GonioError(f"{path}: line {line}: need 4 fields (wavelength, r, g, b)")
        wl.append(_number(path, line, "wavelength", row[0]))
        vals.append([_number(path, line, c, x) for c, x in zip("rgb", row[1:], strict=True)])
    return wl, vals, labels


def _checked_curves(
    name: str, wl: list[float], vals: list[list[float]], labels: list[str]
) -> Sensitivities:
    w = np.asarray(wl, dtype=np.float64)
    if w.size < 2:
        raise GonioError(f"{name}: need sensitivities at 2 or more wavelengths, got {w.size}")
    if any(len(v) != 3 for v in vals):
        raise GonioError(f"{name}: every wavelength needs exactly 3 values (R, G, B)")
    v = np.asarray(vals, dtype=np.float64)
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
        raise GonioError(f"{name}: sensitivities contain NaN/inf")
    if np.any(np.diff(w) <= 0):
        raise GonioError(f"{name}: wavelengths must be distinct")
    if np.any(v < 0):
        raise GonioError(f"{name}: negative sensitivity")
    if np.any(v.max(axis=0) <= 0):
        raise GonioError(f"{name}: a channel is zero at every wavelength")
    lab = [*labels, "R", "G", "B"][:3]
    return Sensitivities(name, w, v, (lab[0], lab[1], lab[2]))


# ====================================================================== illuminants, weights
def fluorescent_alias(name: str) -> str:
    """``F1`` ... ``F12`` (CxF3's and instruments' spelling) -> colour-science's ``FL1`` ...
    ``FL12``; other names unchanged."""
    text = str(name).strip()
    if len(text) > 1 and text[0] in "Ff" and text[1:].isdigit() and 1 <= int(text[1:]) <= 12:
        return f"FL{int(text[1:])}"
    return text


def _illuminant(spec: str | os.PathLike[str], wl: Array) -> tuple[Array, str]:
    """Illuminant SPD at ``wl`` and its name: a colour-science name (A, D65, ...) or a CSV."""
    return _illuminant_at(_illuminant_spd(spec), wl)


Spd = tuple[Callable[[Array], Array], tuple[float, float], str, str]  #: :func:`_illuminant_spd`


def _illuminant_at(spd: Spd, wl: Array) -> tuple[Array, str]:
    """:func:`_illuminant` of an illuminant already resolved (read once per call)."""
    at, (lo, hi), name, origin = spd
    if wl[0] < lo - 1e-9 or wl[-1] > hi + 1e-9:
        raise GonioError(
            f"{origin}: the spectrum covers {lo:g}-{hi:g} nm but the data span "
            f"{wl[0]:g}-{wl[-1]:g} nm"
        )
    e = at(np.clip(wl, lo, hi))
    if not np.all(np.isfinite(e)) or np.any(e < 0) or e.max() <= 0:
        raise GonioError(f"{origin}: the spectrum must be finite, >= 0 and not all zero")
    return e, name


def _illuminant_spd(spec: str | os.PathLike[str]) -> Spd:
    """``(values at nm, (lo, hi) nm covered, name, origin)`` of an illuminant: linear
    interpolation of its table; CIE A from its defining formula (Planck 2856 K) anywhere."""
    import colour

    text = str(spec).strip()
    if not Path(text).is_file():  # F11 as CxF3 and instruments write it: FL11 in colour
        text = fluorescent_alias(text)
    names = {k.lower(): k for k in colour.SDS_ILLUMINANTS}
    if text.lower() == "a":
        return _cie_a, (0.0, math.inf), "A", "illuminant A"
    if text.lower() in names:
        name = names[text.lower()]
        sd = colour.SDS_ILLUMINANTS[name]
        origin = f"illuminant {name}"
    else:
        path = Path(text)
        if not path.is_file():
            raise GonioError(
                f"illuminant {text!r}: not a file and not a CIE illuminant name (A, D65, D50, "
                "E, FL2, ... as in colour.SDS_ILLUMINANTS)"
            )
        sd = _illuminant_csv(path)
        name, origin = str(path), str(path)
    sd = sd.copy()
    sd.interpolator = colour.LinearInterpolator
    coverage = (float(sd.wavelengths[0]), float(sd.wavelengths[-1]))
    return lambda nm: np.asarray(sd[nm], dtype=np.float64), coverage, name, origin


def _cie_a(nm: Array) -> Array:
    """CIE illuminant A at ``nm`` (CIE 15:2004 Eq. 3.1: Planck at 2848 K with c2 = 1.435e7
    nm K, ``S(560 nm) = 100``), at any wavelength."""
    nm = np.asarray(nm, dtype=np.float64)
    c = 1.435e7 / 2848.0
    return 100.0 * (560.0 / nm) ** 5 * np.expm1(c / 560.0) / np.expm1(c / nm)


def _illuminant_csv(path: Path) -> Any:
    import colour

    try:
        text = path.read_bytes().decode("utf-8-sig")
    except (UnicodeDecodeError, OSError) as exc:
        raise GonioError(f"{path}: cannot read illuminant: {exc}") from None
    _, rows = _csv_rows(path, text)
    if rows and _wavelength(rows[0][1][0]) is None:
        rows = rows[1:]
    wl, e = [], []
    for line, row in rows:
        if len(row) != 2:
            raise GonioError(f"{path}: line {line}: need 2 fields (wavelength, power)")
        wl.append(_number(path, line, "wavelength", row[0]))
        e.append(_number(path, line, "power", row[1]))
    w = np.asarray(wl)
    if w.size < 2 or np.any(np.diff(w) <= 0):
        raise GonioError(f"{path}: need 2 or more increasing wavelengths")
    return colour.SpectralDistribution(np.asarray(e), w, name=str(path))


def channel_weights(
    wavelengths: ArrayLike,
    camera: str | os.PathLike[str] | Sensitivities = "nikon-d200",
    illuminant: str | os.PathLike[str] = "A",
    space: str = "camera",
    observer: str = "2",
) -> tuple[Array, dict[str, Any]]:
    """Weights ``W`` ``(L, 3)`` with ``fr_rgb = beta @ W / pi``, and the table meta.

    ``space``: ``camera`` (``camera`` curves, default the shipped Nikon D200), ``xyz`` (CIE
    1931 2 deg or, with ``observer="10"``, CIE 1964 10 deg; white-normalised) or ``srgb``
    (linear sRGB from the 2 deg observer, Bradford-adapted to D65). Each column of ``W`` sums
    to 1, so ``beta = 1`` gives ``fr = 1/pi`` (see module docstring). Data wavelengths past
    the end of an illuminant table that reaches E308's 780 nm (colour-science's D65, D50, ...
    stop there) get no weight, as in E308's tables and colour's ``sd_to_XYZ``.
    """
    wl = np.asarray(wavelengths, dtype=np.float64).ravel()
    _check_wavelengths("data", wl)
    spd = _illuminant_spd(illuminant)  # read once (a CSV file), used by every step below
    lo, hi = spd[1]
    keep = np.ones(wl.size, dtype=bool)
    if hi >= E308_END_NM and wl[0] >= lo - 1e-9:  # else the error names the whole data span
        keep = wl <= hi + 1e-9
    if keep.all() or keep.sum() < 2:
        return _channel_weights(wl, camera, spd, space, observer)
    w, info = _channel_weights(wl[keep], camera, spd, space, observer)
    info["integration"] += f" (no weight beyond {hi:g} nm, the illuminant's end)"
    out = np.zeros((wl.size, 3))
    out[keep] = w
    return out, info


def _channel_weights(
    wl: Array,
    camera: str | os.PathLike[str] | Sensitivities,
    spd: Spd,
    space: str,
    observer: str,
) -> tuple[Array, dict[str, Any]]:
    """:func:`channel_weights` on wavelengths the illuminant ``spd`` covers."""
    import colour

    if space not in SPACES:
        raise GonioError(f"space {space!r} is not one of {', '.join(SPACES)}")
    obs = observer_name(observer)
    e, ill_name = _illuminant_at(spd, wl)
    info: dict[str, Any] = {"channels": SPACES[space], "illuminant": ill_name}
    if space == "camera":
        cam = load_camera(camera)
        curves, nm = cam.at, cam.wavelengths
    elif space == "srgb" and obs != CMFS_NAME:
        raise GonioError(f"space srgb is defined on the CIE 1931 2 deg observer, not {obs}")
    else:
        curves, nm = (lambda x: _cmfs(x, obs)), colour.MSDS_CMFS[obs].wavelengths
    cover = (float(nm[0]), float(nm[-1]))
    raw, info["integration"] = _weights(wl, curves, cover, spd)
    if "E2022" not in info["integration"]:  # the products at the data's wavelengths only
        _warn_if_undersampled(spd, wl, e, obs)
    if space == "camera":
        info.update(camera=cam.name, camera_labels=list(cam.labels))
        return _normalised(raw, f"camera {cam.name}"), info
    xyz_raw = raw
    white = xyz_raw.sum(axis=0)
    white = white / white[1]
    info["camera"] = None
    info["observer"] = obs
    if space == "xyz":
        info["white_xyz"] = white.tolist()
        info["normalisation"] = "(X/Xn, Y/Yn, Z/Zn)/pi; Xn, Yn, Zn = white_xyz (Yn = 1)"
        info["columns"] = {"R": "X/Xn/pi", "G": "Y/Yn/pi", "B": "Z/Zn/pi"}
        return _normalised(xyz_raw, obs), info
    m = _xyz_to_srgb_matrix(white)
    w = (xyz_raw / xyz_raw[:, 1].sum()) @ m.T
    info["normalisation"] = "linear sRGB (Bradford to D65), per channel: white = 1/pi"
    return w / w.sum(axis=0), info


RECTANGLE = "rectangle rule on the data's wavelengths"
E308_END_NM = 780.0  #: the last wavelength of ASTM E308's weighting tables (360-780 nm)


def _weights(
    wl: Array,
    curves: Callable[[Array], Array],
    curves_cover: tuple[float, float],
    spd: Spd,
) -> tuple[Array, str]:
    """The weights ``(L, 3)`` of the data's wavelengths for three ``curves`` (an observer's
    CMFs or a camera's sensitivities, defined on ``curves_cover`` nm) under ``spd``, and
    how they were integrated: ASTM E308 on a uniform whole-nm grid (Eq. SP.2,
    :func:`gonio.sources.spectral_e308.e308_weights`; the same quadrature for every curve, so
    a camera whose curves are a mix of the CMFs stays that mix), else the rectangle rule (Eq.
    SP.1)."""
    from .spectral_e308 import e308_weights

    at, (lo, hi), _, _ = spd
    top = max(E308_END_NM, float(wl[-1]))  # E308's tables end at 780 nm (or the data's end)
    coverage = (max(lo, curves_cover[0]), min(hi, curves_cover[1], top))
    direct = curves(wl) * at(wl)[:, None]  # also checks that the curves cover the data
    weighted = e308_weights(wl, curves, at, coverage)
    return (direct, RECTANGLE) if weighted is None else weighted


#: the white's X, Y, Z sampled at the data's wavelengths may differ this much (relative)
#: from a 1 nm integral over the same range before :func:`channel_weights` warns
UNDERSAMPLED = 0.01


def _warn_if_undersampled(spd: Spd, wl: Array, e: Array, obs: str) -> None:
    """Warn once when the rectangle rule on the data's wavelengths misses the illuminant's
    structure: a line illuminant (FL11's lines at 435 and 545 nm) between 10 nm data points
    (FL11 at 10 nm: the white's Z 0.521 against colour-science's ASTM E308 0.656)."""
    if wl.size < 2 or np.min(np.diff(wl)) <= 1.0:
        return
    from ..backend import warn_once

    fine = np.unique(np.concatenate([np.arange(np.ceil(wl[0]), np.floor(wl[-1]) + 1.0), wl]))
    e_fine, name = _illuminant_at(spd, fine)
    point = _cmfs(wl, obs).T @ (e * np.gradient(wl))
    exact = np.trapezoid(_cmfs(fine, obs) * e_fine[:, None], fine, axis=0)
    off = float(np.max(np.abs((point / point[1]) / (exact / exact[1]) - 1.0)))
    if off > UNDERSAMPLED:
        warn_once(
            f"undersampled:{name}:{wl[0]}:{wl[-1]}:{wl.size}",
            f"illuminant {name}: its spectrum has structure finer than the data's "
            f"{np.median(np.diff(wl)):g} nm step (the white sampled at the data's wavelengths is "
            f"{100 * off:.0f} % off a 1 nm integral): colours under it are approximate; measure "
            "at a finer step or report under a smooth illuminant (D65, D50, A)",
        )


def _normalised(raw: Array, what: str) -> Array:
    s = raw.sum(axis=0)
    if np.any(s <= 0):
        raise GonioError(f"{what}: a channel has no response over the data's wavelengths")
    return raw / s


def observer_name(observer: str) -> str:
    """``"2"`` / ``"10"`` (or a colour-science CMFS name) -> the CMFS name; else GonioError."""
    import colour

    text = str(observer).strip().lower().removesuffix("deg").removesuffix("°").strip()
    if text in OBSERVERS:
        return OBSERVERS[text]
    names = {k.lower(): k for k in colour.MSDS_CMFS}
    if text in names and "standard observer" in names[text].lower():
        return names[text]
    raise GonioError(
        f"observer {observer!r}: not a CIE standard observer (use 2 for CIE 1931 2 deg or "
        "10 for CIE 1964 10 deg)"
    )


def _cmfs(wl: Array, name: str = CMFS_NAME) -> Array:
    import colour

    cmfs = colour.MSDS_CMFS[name]
    lo, hi = float(cmfs.wavelengths[0]), float(cmfs.wavelengths[-1])
    if wl[0] < lo or wl[-1] > hi:
        raise GonioError(
            f"{name} CMFs cover {lo:g}-{hi:g} nm but the data span {wl[0]:g}-{wl[-1]:g} nm"
        )
    cmfs = cmfs.copy()
    cmfs.interpolator = colour.LinearInterpolator
    return np.asarray(cmfs[wl], dtype=np.float64).reshape(wl.size, 3)


def _xyz_to_srgb_matrix(white_xyz: Array) -> Array:
    """Absolute XYZ under a white ``white_xyz`` -> linear sRGB (Bradford to D65)."""
    import colour
    from colour.adaptation import matrix_chromatic_adaptation_VonKries

    srgb = colour.RGB_COLOURSPACES["sRGB"]
    d65 = colour.xy_to_XYZ(srgb.whitepoint)
    cat = matrix_chromatic_adaptation_VonKries(white_xyz, d65, transform="Bradford")
    return np.asarray(srgb.matrix_XYZ_to_RGB, dtype=np.float64) @ cat
