"""Camera colour characterisation: camera RGB -> CIE XYZ (a 3×3 matrix or a root-polynomial).

The camera RGB of a gonio table is *white-normalised per channel*: the perfect diffuser under
the rig's lamp has ``beta = pi fr = (1, 1, 1)`` (Eq. 7 divides by the reference white, and
:func:`gonio.sources.spectral.channel_weights` does the same for spectral data). A
:class:`Characterisation` maps that RGB to XYZ under the *reporting* illuminant and observer
(default D65, CIE 1964 10°) with the perfect diffuser's ``Y = 1``, so the perfect diffuser is
the CIELAB white.

Two ways to get one, both fitted with colour-science's colour-correction maths
(``colour.characterisation``; Finlayson, Mackiewicz, Hurlbert 2015 for the root-polynomial):

* :func:`characterise_sensitivities`: from spectral sensitivities (the shipped Nikon D200 or
  any file :func:`gonio.sources.spectral.load_camera` reads). Training set: the 190
  reflectances of rawtoaces (``colour.characterisation.read_training_data_rawtoaces_v1``) or
  the 24 ColorChecker spectra (``BabelColor Average``). Camera RGB is integrated under the
  rig's illuminant, the target XYZ under the reporting illuminant/observer, so the matrix
  includes the chromatic adaptation. ``method="lstsq"`` is least squares in XYZ with the white
  preserved exactly (``M @ 1 = white``); ``method="de00"`` then minimises the mean CIEDE2000 on
  the training set (Nelder–Mead from the least-squares start).
* :func:`characterise_chart`: from the linear RGB of a photographed ColorChecker Classic
  (patch sampling in :func:`chart_patch_rgb`), reference XYZ from its published spectra.

Matrix file (JSON, :meth:`Characterisation.save`, :func:`read_characterisation`)::

    {"gonio_characterisation": 1, "matrix": [[...], [...], [...]], "white_xyz": [Xn, 1, Zn],
     "illuminant": "D65", "observer": "CIE 1964 10 Degree Standard Observer",
     "rig_illuminant": "A", "method": "lstsq", "source": "nikon-d200",
     "training": {"set": "rawtoaces-190", "n": 190, "dE00_mean": ..., "dE00_max": ...},
     "root_polynomial": null | {"degree": 2, "matrix": [[6 values] x 3]}}
"""

from __future__ import annotations

import inspect
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..atomic import atomic_write
from ..errors import GonioError
from .colorimetry import delta_e00, xyz_to_lab

__all__ = [
    "CHART_REFERENCE",
    "Characterisation",
    "characterise_chart",
    "characterise_sensitivities",
    "chart_patch_rgb",
    "chart_reference_xyz",
    "fit_characterisation",
    "read_characterisation",
    "training_reflectances",
]

Array = NDArray[np.float64]
FORMAT_VERSION = 1
CHART_REFERENCE = "BabelColor Average"
CHART_ROWS, CHART_COLS = 4, 6
TRAINING_SETS = ("rawtoaces", "colorchecker")
_GRID = np.arange(380.0, 781.0, 5.0)


@dataclass(frozen=True)
class Characterisation:
    """White-normalised camera RGB -> XYZ (``Y = 1`` for the perfect diffuser).

    ``matrix`` (3×3) is the linear map (for a root-polynomial, the best 3×3 kept for callers
    that need a matrix); ``root_polynomial`` (3×6, degree 2) replaces it in :meth:`to_xyz`.
    """

    matrix: Array
    white_xyz: Array
    illuminant: str = "D65"
    observer: str = "CIE 1964 10 Degree Standard Observer"
    rig_illuminant: str | None = None
    method: str = "lstsq"
    source: str = ""
    training: dict[str, Any] = field(default_factory=dict)
    root_polynomial: Array | None = None

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix, dtype=np.float64)
        w = np.asarray(self.white_xyz, dtype=np.float64)
        if m.shape != (3, 3) or w.shape != (3,) or not (np.isfinite(m).all() and w[1] > 0):
            raise GonioError(f"characterisation {self.source}: need a 3x3 matrix and a white")
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "white_xyz", w / w[1])
        if self.root_polynomial is not None:
            rp = np.asarray(self.root_polynomial, dtype=np.float64)
            if rp.shape != (3, 6) or not np.isfinite(rp).all():
                raise GonioError(f"characterisation {self.source}: root_polynomial must be 3x6")
            object.__setattr__(self, "root_polynomial", rp)

    def to_xyz(self, rgb: ArrayLike) -> Array:
        """Camera RGB ``(..., 3)`` (perfect diffuser = 1) -> XYZ ``(..., 3)``."""
        b = np.asarray(rgb, dtype=np.float64)
        if self.root_polynomial is None:
            return b @ self.matrix.T
        return _root_terms(b) @ self.root_polynomial.T

    def describe(self) -> str:
        t = self.training
        fit = f", {t['set']} dE00 mean {t['dE00_mean']:.3g} max {t['dE00_max']:.3g}" if t else ""
        kind = "root-polynomial" if self.root_polynomial is not None else "3x3"
        return f"{self.source} ({kind} {self.method} to XYZ {self.illuminant}/{self.observer}{fit})"

    def to_dict(self) -> dict[str, Any]:
        return {
            "gonio_characterisation": FORMAT_VERSION,
            "matrix": self.matrix.tolist(),
            "white_xyz": self.white_xyz.tolist(),
            "illuminant": self.illuminant,
            "observer": self.observer,
            "rig_illuminant": self.rig_illuminant,
            "method": self.method,
            "source": self.source,
            "training": dict(self.training),
            "root_polynomial": None
            if self.root_polynomial is None
            else {"degree": 2, "matrix": self.root_polynomial.tolist()},
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON matrix file atomically."""
        path = Path(path)
        with atomic_write(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2)
            fh.write("\n")
        return path

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], origin: str = "characterisation") -> Characterisation:
        if not isinstance(d, Mapping) or "gonio_characterisation" not in d:
            raise GonioError(f"{origin}: not a characterisation (no 'gonio_characterisation')")
        try:
            rp = d.get("root_polynomial")
            return cls(
                matrix=np.asarray(d["matrix"], dtype=np.float64),
                white_xyz=np.asarray(d["white_xyz"], dtype=np.float64),
                illuminant=str(d.get("illuminant", "D65")),
                observer=str(d.get("observer", "")),
                rig_illuminant=d.get("rig_illuminant"),
                method=str(d.get("method", "")),
                source=str(d.get("source", origin)),
                training=dict(d.get("training") or {}),
                root_polynomial=None if rp is None else np.asarray(rp["matrix"], np.float64),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise GonioError(
                f"{origin}: bad characterisation ({type(exc).__name__}: {exc})"
            ) from None


def read_characterisation(path: str | os.PathLike[str]) -> Characterisation:
    """Read a JSON matrix file written by :meth:`Characterisation.save`."""
    path = Path(path)
    if not path.is_file():
        raise GonioError(f"{path}: no such characterisation file")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise GonioError(f"{path}: not a characterisation file (invalid JSON: {exc})") from None
    return Characterisation.from_dict(doc, str(path))


# ====================================================================== spectra -> colour
def _root_terms(rgb: Array) -> Array:
    """Degree-2 root-polynomial terms (R, G, B, sqrt(RG), sqrt(GB), sqrt(RB)), via colour."""
    from colour.characterisation import polynomial_expansion_Finlayson2015

    return np.asarray(
        polynomial_expansion_Finlayson2015(
            np.maximum(rgb, 0.0), degree=2, root_polynomial_expansion=True
        ),
        dtype=np.float64,
    )


def spectral_xyz(
    wavelengths: Array, reflectance: Array, illuminant: str = "D65", observer: str = "10"
) -> tuple[Array, Array, str]:
    """XYZ ``(N, 3)`` of reflectances ``(N, L)`` (perfect diffuser ``Y = 1``), the white, CMFS."""
    from ..sources.spectral import channel_weights

    w, info = channel_weights(wavelengths, illuminant=illuminant, space="xyz", observer=observer)
    white = np.asarray(info["white_xyz"], dtype=np.float64)
    return (reflectance @ w) * white, white, str(info["observer"])


def training_reflectances(name: str = "rawtoaces") -> tuple[Array, Array, str]:
    """``(wavelengths (L,), reflectances (N, L), label)`` on 380-780 nm in 5 nm steps."""
    import colour

    if name == "rawtoaces":
        msds = colour.characterisation.read_training_data_rawtoaces_v1()
        data = msds.copy().align(colour.SpectralShape(380, 780, 5))
        return _GRID, np.asarray(data.values, dtype=np.float64).T, "rawtoaces-190"
    if name == "colorchecker":
        return (*_chart_spectra(), f"colorchecker-24 ({CHART_REFERENCE})")
    raise GonioError(f"training set {name!r}: choose {', '.join(TRAINING_SETS)}")


def _chart_spectra() -> tuple[Array, Array]:
    import colour

    sds = colour.SDS_COLOURCHECKERS[CHART_REFERENCE]
    shape = colour.SpectralShape(380, 780, 5)
    refl = [np.asarray(sd.copy().align(shape).values, dtype=np.float64) for sd in sds.values()]
    return _GRID, np.array(refl)


def chart_reference_xyz(illuminant: str = "D65", observer: str = "10") -> tuple[Array, Array]:
    """XYZ ``(24, 3)`` of the ColorChecker Classic patches (row-major, dark skin first), white."""
    wl, refl = _chart_spectra()
    xyz, white, _ = spectral_xyz(wl, refl, illuminant, observer)
    return xyz, white


# ====================================================================== fitting
def fit_characterisation(
    rgb: ArrayLike,
    xyz: ArrayLike,
    white_xyz: ArrayLike,
    *,
    method: str = "lstsq",
    root_polynomial: bool = False,
    white_preserving: bool = True,
) -> tuple[Array, Array | None]:
    """``(matrix 3×3, root-polynomial 3×6 or None)`` mapping ``rgb`` ``(N, 3)`` to ``xyz``.

    ``lstsq``: least squares in XYZ, colour-science's ``matrix_colour_correction`` (Finlayson
    2015 expansion) when ``white_preserving`` is False, else the same normal equations with the
    linear constraint ``M @ 1 = white`` (the perfect diffuser maps to the white exactly).
    ``de00``: then minimise the mean ΔE00 against ``white`` (Nelder–Mead, deterministic).
    """
    if method not in ("lstsq", "de00"):
        raise GonioError(f"characterisation method {method!r}: choose lstsq or de00")
    rgb = np.asarray(rgb, dtype=np.float64)
    xyz = np.asarray(xyz, dtype=np.float64)
    white = np.asarray(white_xyz, dtype=np.float64)
    m3 = _lstsq(rgb, xyz, white, 1, white_preserving)
    rp = _lstsq(rgb, xyz, white, 2, white_preserving) if root_polynomial else None
    if method == "de00":
        m3 = _minimise_de00(rgb, xyz, white, m3, 1, white_preserving)
        if rp is not None:
            rp = _minimise_de00(rgb, xyz, white, rp, 2, white_preserving)
    return m3, rp


def _terms(rgb: Array, degree: int) -> Array:
    return rgb if degree == 1 else _root_terms(rgb)


def _lstsq(rgb: Array, xyz: Array, white: Array, degree: int, preserve: bool) -> Array:
    if not preserve:
        from colour.characterisation import matrix_colour_correction

        return np.asarray(
            matrix_colour_correction(
                rgb, xyz, method="Finlayson 2015", degree=degree, root_polynomial_expansion=True
            ),
            dtype=np.float64,
        )
    a = _terms(rgb, degree)  # the white (1, 1, 1) has every term = 1: constraint sum(m) = w
    a_free = a[:, :-1] - a[:, -1:]
    rows = []
    for c in range(3):
        sol = np.linalg.lstsq(a_free, xyz[:, c] - white[c] * a[:, -1], rcond=None)[0]
        rows.append([*sol, white[c] - sol.sum()])
    return np.array(rows)


def _minimise_de00(
    rgb: Array, xyz: Array, white: Array, start: Array, degree: int, preserve: bool
) -> Array:
    from scipy.optimize import minimize

    a = _terms(rgb, degree)
    lab_ref = xyz_to_lab(xyz, white)
    k = start.shape[1]

    def unpack(x: Array) -> Array:
        if not preserve:
            return x.reshape(3, k)
        m = x.reshape(3, k - 1)
        return np.hstack([m, (white - m.sum(axis=1))[:, None]])

    def cost(x: Array) -> float:
        lab = xyz_to_lab(a @ unpack(x).T, white)
        return float(np.mean(delta_e00(lab_ref, lab)))

    x0 = (start[:, :-1] if preserve else start).ravel()
    res = minimize(
        cost,
        x0,
        method="Nelder-Mead",
        options={"maxiter": 20000, "xatol": 1e-10, "fatol": 1e-10, "adaptive": True},
    )
    best = res.x if res.fun <= cost(x0) else x0
    return unpack(best)


def _training_stats(lab_ref: Array, lab_fit: Array, label: str) -> dict[str, Any]:
    d = delta_e00(lab_ref, lab_fit)
    return {
        "set": label,
        "n": int(d.size),
        "dE00_mean": float(d.mean()),
        "dE00_max": float(d.max()),
    }


def characterise_sensitivities(
    camera: Any = "nikon-d200",
    *,
    rig_illuminant: str = "A",
    illuminant: str = "D65",
    observer: str = "10",
    method: str = "lstsq",
    root_polynomial: bool = False,
    training: str = "rawtoaces",
) -> Characterisation:
    """Characterise a camera from its spectral sensitivities (see the module docstring)."""
    from ..sources.spectral import channel_weights, load_camera

    cam = load_camera(camera)
    wl, refl, label = training_reflectances(training)
    lo, hi = float(cam.wavelengths[0]), float(cam.wavelengths[-1])
    keep = (wl >= lo - 1e-9) & (wl <= hi + 1e-9)
    wl, refl = wl[keep], refl[:, keep]
    w_cam, info = channel_weights(wl, cam, rig_illuminant, "camera")
    rgb = refl @ w_cam
    xyz, white, obs = spectral_xyz(wl, refl, illuminant, observer)
    m3, rp = fit_characterisation(rgb, xyz, white, method=method, root_polynomial=root_polynomial)
    fitted = _root_terms(rgb) @ rp.T if rp is not None else rgb @ m3.T
    stats = _training_stats(xyz_to_lab(xyz, white), xyz_to_lab(fitted, white), label)
    return Characterisation(
        matrix=m3,
        white_xyz=white,
        illuminant=str(illuminant),
        observer=obs,
        rig_illuminant=str(info["illuminant"]),
        method=method,
        source=cam.name,
        training=stats,
        root_polynomial=rp,
    )


def spectral_to_rgb(spectral: Any, **options: Any) -> Any:
    """``spectral.to_rgb(**options)`` (:class:`gonio.sources.spectral.SpectralSampleTable`), with
    the characterisation of camera RGB recorded in the table's meta.

    Camera RGB computed from a camera's sensitivities has a characterisation fixed by those
    sensitivities (:func:`characterise_sensitivities` under the same illuminant), so the colours
    that ``gonio color``, the fit's colour uncertainty, the study's E2194 ΔE00 and ``gonio
    export`` compute from the table are CIELAB, not "indicative only". Other channel spaces are
    returned as ``to_rgb`` gives them. ``gonio gcms``, the study and the API use this one route.
    """
    table = spectral.to_rgb(**options)
    if table.channels == "camera_rgb":  # to_rgb's own defaults for what the caller left out
        used = inspect.signature(spectral.to_rgb).bind(**options)
        used.apply_defaults()
        char = characterise_sensitivities(
            used.arguments["camera"], rig_illuminant=used.arguments["illuminant"]
        )
        table.meta["characterisation"] = char.to_dict()
    return table


# ====================================================================== the chart photo
def _homography(src: Array, dst: Array) -> Array:
    """3×3 projective map sending the 4 ``src`` points to ``dst`` (DLT, exact for 4 points)."""
    rows = []
    for (x, y), (u, v) in zip(src, dst, strict=True):
        rows.append([x, y, 1, 0, 0, 0, -u * x, -u * y, -u])
        rows.append([0, 0, 0, x, y, 1, -v * x, -v * y, -v])
    _, _, vt = np.linalg.svd(np.asarray(rows, dtype=np.float64))
    h = vt[-1].reshape(3, 3)
    return h / h[2, 2]


def chart_patch_rgb(
    image: ArrayLike,
    corners: ArrayLike | None = None,
    *,
    saturation: float | None = None,
    black_level: float = 0.0,
    inset: float = 0.25,
    samples: int = 11,
    origin: str = "chart",
) -> Array:
    """Mean linear RGB ``(24, 3)`` of the ColorChecker Classic patches in an ``(H, W, 3)`` image.

    ``corners``: pixel ``(x, y)`` of the patch grid's outer corners in the order top-left (dark
    skin), top-right (bluish green), bottom-right (black), bottom-left (white); ``None`` = the
    grid fills the frame. Each patch is sampled on a ``samples``² grid over the central square
    whose edges are ``inset`` of the patch pitch away from the patch cell's edges (0.25: the
    central half, well inside the patch and its black surround). A sample outside the image, or
    at/above ``saturation`` (default: 1 for float images, the dtype maximum for integer ones),
    raises :class:`GonioError` naming the patch.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3:
        raise GonioError(f"{origin}: need an RGB image (H, W, 3), got shape {img.shape}")
    if saturation is None:  # integer: the dtype's maximum; float: 1 if the data are in [0, 1]
        if img.dtype.kind in "ui":
            saturation = float(np.iinfo(img.dtype).max)
        else:
            saturation = 1.0 if float(np.nanmax(img[..., :3])) <= 1.0 else np.inf
    h_px, w_px = img.shape[:2]
    c = (
        np.array([[0, 0], [w_px, 0], [w_px, h_px], [0, h_px]], dtype=np.float64)
        if corners is None
        else np.asarray(corners, dtype=np.float64)
    )
    if c.shape != (4, 2) or not np.isfinite(c).all():
        raise GonioError(f"{origin}: corners must be 4 (x, y) pixel pairs")
    hmat = _homography(
        np.array(
            [[0, 0], [CHART_COLS, 0], [CHART_COLS, CHART_ROWS], [0, CHART_ROWS]], dtype=np.float64
        ),
        c,
    )
    t = np.linspace(inset, 1.0 - inset, samples)
    names = list(_patch_names())
    pixels = []
    for k in range(CHART_ROWS * CHART_COLS):  # every patch in the frame before any is read
        r, col = divmod(k, CHART_COLS)
        uu, vv = np.meshgrid(col + t, r + t)
        q = hmat @ np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)])
        x, y = q[0] / q[2], q[1] / q[2]
        if np.any((x < 0) | (y < 0) | (x >= w_px) | (y >= h_px)):
            raise GonioError(
                f"{origin}: patch {k + 1} ({names[k]}) lies (partly) outside the "
                f"{w_px}x{h_px} image"
            )
        pixels.append((y.astype(int), x.astype(int)))
    out = np.empty((CHART_ROWS * CHART_COLS, 3))
    for k, (yi, xi) in enumerate(pixels):
        vals = img[yi, xi, :3].astype(np.float64)
        n_clip = int(np.any(vals >= saturation, axis=1).sum())
        if n_clip:
            raise GonioError(
                f"{origin}: patch {k + 1} ({names[k]}) is clipped ({n_clip} of {vals.shape[0]} "
                f"samples at the saturation {saturation:g}); reduce the exposure"
            )
        out[k] = vals.mean(axis=0) - black_level
    if np.any(out <= 0):
        k = int(np.flatnonzero((out <= 0).any(axis=1))[0])
        raise GonioError(f"{origin}: patch {k + 1} ({names[k]}) has no signal above the black")
    return out


def _patch_names() -> list[str]:
    import colour

    return list(colour.SDS_COLOURCHECKERS[CHART_REFERENCE])


def characterise_chart(
    patch_rgb: ArrayLike,
    *,
    illuminant: str = "D65",
    observer: str = "10",
    method: str = "lstsq",
    root_polynomial: bool = False,
    source: str = "chart",
    rig_illuminant: str | None = None,
) -> Characterisation:
    """Characterise from the 24 patch RGBs of a chart photo (any exposure, black removed).

    Fits raw RGB -> reference XYZ (no white constraint: the exposure is unknown), then expresses
    the matrix on white-normalised RGB: the perfect diffuser's raw RGB is ``w = M⁻¹ white`` and
    the table matrix is ``M diag(w)``, so ``(1, 1, 1)`` maps to the white exactly.
    """
    raw = np.asarray(patch_rgb, dtype=np.float64)
    if raw.shape != (CHART_ROWS * CHART_COLS, 3):
        raise GonioError(f"{source}: need 24 patch RGB triples, got shape {raw.shape}")
    xyz, white = chart_reference_xyz(illuminant, observer)
    m_raw, _ = fit_characterisation(raw, xyz, white, white_preserving=False)
    w_raw = np.linalg.solve(m_raw, white)
    if np.any(w_raw <= 0):
        raise GonioError(f"{source}: the fitted white has a non-positive channel {w_raw}")
    rgb = raw / w_raw
    m3, rp = fit_characterisation(rgb, xyz, white, method=method, root_polynomial=root_polynomial)
    fitted = _root_terms(rgb) @ rp.T if rp is not None else rgb @ m3.T
    label = f"colorchecker-24 patches ({CHART_REFERENCE} reference)"
    stats = _training_stats(xyz_to_lab(xyz, white), xyz_to_lab(fitted, white), label)
    stats["white_raw_rgb"] = w_raw.tolist()
    from ..sources.spectral import observer_name

    return Characterisation(
        matrix=m3,
        white_xyz=white,
        illuminant=str(illuminant),
        observer=observer_name(observer),
        rig_illuminant=rig_illuminant,
        method=method,
        source=source,
        training=stats,
        root_polynomial=rp,
    )
