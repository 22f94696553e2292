"""Goniospectrophotometer data (Murakami GCMS-3B): spectral radiance factor -> sample table.

The GCMS records the spectral radiance factor ``beta(theta_i, theta_r, lambda)`` relative to a
reference white plate that is taken as a perfect reflecting diffuser, so ``fr = beta / pi``
(paper, Sect. 3.2; the paper's instrument: 390-730 nm in 10 nm steps, theta_i and theta_r in
+-80 deg at 5 deg steps).

CSV formats (angles in degrees, the sample table's sign convention of
:mod:`gonio.directions`; ``#`` lines are comments)
----------------------------------------------------------------------------------------
* wide: ``theta_i, theta_r, 390, 400, ..., 730`` (wavelength headers in nm, ``390nm`` or
  ``390 nm`` also accepted), one row per geometry;
* long: ``theta_i, theta_r, wavelength_nm, beta``, one row per geometry and wavelength.

Every geometry must have the same, evenly spaced wavelengths. Negative ``theta_i`` (light on
the other side of the normal) is allowed; the RGB sample table folds it into ``theta_i >= 0``
and keeps the file's angles in the ``gcms_theta_i`` / ``gcms_theta_r`` columns.

Spectral -> RGB (:func:`channel_weights`)
-----------------------------------------
For channel ``c`` with sensitivity ``S_c`` (a camera, or a CIE observer's CMFs) under
illuminant ``E``, weights ``W_c`` on the data wavelengths::

    fr_c = sum_j beta_j W_c(lambda_j) / sum_j W_c(lambda_j) / pi

On a uniform whole-nm grid ``W`` are ASTM E308's (Eq. SP.2, :mod:`gonio.sources.spectral_e308`:
E2022's weights at 10 and 20 nm, the direct sum at 1 and 5 nm, the ends held), the same for
every channel, so a camera whose curves are a mix of the CMFs stays that mix; otherwise the
rectangle rule ``W_c = S_c E`` at the data wavelengths (Eq. SP.1). The table's
``meta["integration"]`` says which. A perfect diffuser (``beta = 1``) gives ``fr = 1/pi``
in every channel. For ``xyz`` this
is the white-normalised ``(X/Xn, Y/Yn, Z/Zn) / pi`` (the white's XYZ is in the table's meta,
``white_xyz``); ``srgb`` is linear sRGB from absolute XYZ adapted (Bradford) from the
illuminant's white to D65, then scaled per channel so the perfect diffuser is exactly 1/pi;
colours outside the sRGB gamut (negative values) are clipped to 0 and counted in
``meta["negative_clipped"]``.

The CSV parsing lives in :mod:`gonio.sources.spectral_csv`, the sensitivities, illuminants,
observers and :func:`channel_weights` in :mod:`gonio.sources.spectral_rgb`; their public
names are importable from here.
"""

from __future__ import annotations

import csv
import json
import os
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..atomic import atomic_write, json_default
from ..directions import in_plane_vectors
from ..errors import GonioError
from ..samples import SampleTable, warn_negative
from .spectral_csv import (
    ANGLE_LIMIT,
    META_PREFIX,
    Array,
    _check_wavelengths,
    _fmt_float,
    _fmt_nm,
    _step,
    parse_gcms_text,
)
from .spectral_csv import STEP_RTOL as STEP_RTOL  # re-exported
from .spectral_rgb import CAMERA_ALIASES as CAMERA_ALIASES  # re-exported
from .spectral_rgb import CAMERAS as CAMERAS  # re-exported
from .spectral_rgb import CMFS_NAME as CMFS_NAME  # re-exported
from .spectral_rgb import (
    OBSERVERS,
    SPACES,
    Sensitivities,
    channel_weights,
    load_camera,
    observer_name,
)

if TYPE_CHECKING:
    from ..material import Material

__all__ = [
    "OBSERVERS",
    "PAPER_THETA",
    "PAPER_WAVELENGTHS",
    "SPACES",
    "GoniochromaticSpectrum",
    "Sensitivities",
    "SpectralSampleTable",
    "channel_weights",
    "load_camera",
    "observer_name",
    "read_gcms_csv",
    "read_spectral_table",
    "synthetic_gcms",
    "upsample_rgb",
]

PAPER_WAVELENGTHS = np.arange(390.0, 731.0, 10.0)
PAPER_THETA = np.arange(-80.0, 81.0, 5.0)


# ====================================================================== the spectral table
@dataclass
class SpectralSampleTable:
    """In-plane spectral radiance factor samples: geometry + wavelengths + ``beta``.

    ``theta_i``, ``theta_r``: ``(N,)`` degrees as in the file (signed, sample-table sign
    convention); ``wavelengths``: ``(L,)`` nm, increasing and evenly spaced; ``beta``:
    ``(N, L)`` spectral radiance factor (unitless, ``beta = pi fr``).
    """

    theta_i: Array
    theta_r: Array
    wavelengths: Array
    beta: Array
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.theta_i = np.asarray(self.theta_i, dtype=np.float64).ravel()
        self.theta_r = np.asarray(self.theta_r, dtype=np.float64).ravel()
        self.wavelengths = np.asarray(self.wavelengths, dtype=np.float64).ravel()
        self.beta = np.ascontiguousarray(np.atleast_2d(np.asarray(self.beta, dtype=np.float64)))
        origin = str(self.meta.get("file", "spectral table"))
        n, nl = self.theta_i.size, self.wavelengths.size
        if self.theta_r.size != n or self.beta.shape != (n, nl):
            raise GonioError(
                f"{origin}: shapes do not match: theta_i {self.theta_i.shape}, theta_r "
                f"{self.theta_r.shape}, wavelengths {self.wavelengths.shape}, beta "
                f"{self.beta.shape} (expected beta ({n}, {nl}))"
            )
        if n == 0:
            raise GonioError(f"{origin}: no geometries")
        _check_wavelengths(origin, self.wavelengths)
        for name, a in (("theta_i", self.theta_i), ("theta_r", self.theta_r)):
            bad = ~np.isfinite(a) | (np.abs(a) > ANGLE_LIMIT)
            if bad.any():
                i = int(np.argmax(bad))
                raise GonioError(
                    f"{origin}: row {i + 1}, {name} = {a[i]!r} is outside -90..90 degrees"
                )
        bad = ~np.isfinite(self.beta)
        if bad.any():
            i, k = np.unravel_index(int(np.argmax(bad)), bad.shape)
            raise GonioError(
                f"{origin}: row {i + 1}, {self.wavelengths[k]:g} nm: beta = "
                f"{self.beta[i, k]!r} (must be finite)"
            )
        self.meta = {"source": "gcms", "quantity": "spectral radiance factor beta", **self.meta}

    def __len__(self) -> int:
        return int(self.theta_i.size)

    @property
    def fr(self) -> Array:
        """Spectral BRDF ``fr = beta / pi`` (1/sr), shape ``(N, L)``."""
        return self.beta / np.pi

    def vectors(self) -> tuple[Array, Array]:
        """``(wi, wo)`` unit vectors ``(N, 3)`` of the geometries."""
        return in_plane_vectors(self.theta_i, self.theta_r)

    def select(self, index: ArrayLike) -> SpectralSampleTable:
        """Rows ``index`` (boolean mask or integer indices) as a new table."""
        idx = np.asarray(index)
        return SpectralSampleTable(
            self.theta_i[idx], self.theta_r[idx], self.wavelengths, self.beta[idx], dict(self.meta)
        )

    # -------------------------------------------------------------- conversion
    def to_rgb(
        self,
        camera: str | os.PathLike[str] | Sensitivities = "nikon-d200",
        illuminant: str | os.PathLike[str] = "A",
        space: str = "camera",
        observer: str = "2",
    ) -> SampleTable:
        """RGB sample table (``fr`` in 1/sr) by :func:`channel_weights`.

        ``theta_l`` is the (folded) incidence angle: the GCMS light is fixed during each
        ``theta_r`` sweep, as in :func:`gonio.samples.in_plane_sweeps`.
        """
        weights, info = channel_weights(self.wavelengths, camera, illuminant, space, observer)
        rgb = self.beta @ weights / np.pi
        negative = rgb < 0  # linear sRGB: colours outside its gamut
        if space == "srgb" and negative.any():
            info["negative_clipped"] = {"cells": int(negative.sum()), "min": float(rgb.min())}
            rgb = np.maximum(rgb, 0.0)
        wi, wo = self.vectors()
        meta = {k: v for k, v in self.meta.items() if k not in ("quantity", "units", "channels")}
        meta.update(info)
        meta.update(
            source="gcms",
            file=self.meta.get("file", ""),
            units="1/sr",
            wavelengths_nm=[
                float(self.wavelengths[0]),
                float(self.wavelengths[-1]),
                float(_step(self.wavelengths)),
            ],
        )
        return SampleTable.from_vectors(
            wi,
            wo,
            rgb,
            theta_l=np.abs(self.theta_i),
            extra={"gcms_theta_i": self.theta_i.copy(), "gcms_theta_r": self.theta_r.copy()},
            meta=meta,
        )

    # -------------------------------------------------------------- IO
    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write ``.csv`` (wide form, meta in a ``# gonio-meta:`` comment) or ``.npz``; atomic.

        Values are written with ``repr`` so that reading back reproduces them exactly.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        meta = {k: v for k, v in self.meta.items() if k != "file"}
        if suffix == ".csv":
            with atomic_write(path, "w", newline="") as fh:
                fh.write(f"{META_PREFIX} {json.dumps(meta, default=json_default)}\n")
                writer = csv.writer(fh, lineterminator="\n")
                writer.writerow(["theta_i", "theta_r", *(_fmt_nm(w) for w in self.wavelengths)])
                for ti, tr, row in zip(self.theta_i, self.theta_r, self.beta, strict=True):
                    writer.writerow([repr(float(ti)), repr(float(tr)), *map(_fmt_float, row)])
        elif suffix == ".npz":
            with atomic_write(path, "wb") as fh:
                np.savez_compressed(
                    fh,
                    theta_i=self.theta_i,
                    theta_r=self.theta_r,
                    wavelengths=self.wavelengths,
                    beta=self.beta,
                    __meta__=np.array(json.dumps(meta, default=json_default)),
                )
        else:
            raise GonioError(f"{path}: unknown spectral table format {suffix!r} (.csv .npz)")
        return path


def read_spectral_table(path: str | os.PathLike[str]) -> SpectralSampleTable:
    """Read a spectral table written by :meth:`SpectralSampleTable.write` (or any GCMS CSV)."""
    path = Path(path)
    if path.suffix.lower() != ".npz":
        return read_gcms_csv(path)
    if not path.is_file():
        raise GonioError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("theta_i", "theta_r", "wavelengths", "beta")}
            meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise GonioError(f"{path}: not a gonio spectral table: {exc}") from None
    if not isinstance(meta, dict):
        meta = {}
    meta["file"] = str(path)
    try:
        return SpectralSampleTable(meta=meta, **arrays)
    except (ValueError, TypeError) as exc:
        raise GonioError(f"{path}: not a gonio spectral table: {exc}") from None


# ====================================================================== CSV reader
def read_gcms_csv(path: str | os.PathLike[str]) -> SpectralSampleTable:
    """Read a GCMS CSV (wide or long form, see the module docstring) and validate it.

    Raises :class:`GonioError` naming the file, line and column for: an empty file, unknown
    or duplicate columns, non-numeric/empty/NaN cells, angles outside +-90 deg,
    duplicate geometries, wavelengths missing from the grid or differing between geometries.
    Negative beta (dark-subtracted noise) is kept, with one warning that counts it.
    """
    path = Path(path)
    if not path.is_file():
        raise GonioError(f"{path}: no such file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise GonioError(
            f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})"
        ) from None
    except OSError as exc:
        raise GonioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    meta, ti, tr, wl, beta = parse_gcms_text(path, text)
    meta["file"] = str(path)
    table = SpectralSampleTable(ti, tr, wl, beta, meta)
    warn_negative(str(path), table.beta, "beta")  # kept: dark-subtracted noise
    return table


# ====================================================================== synthetic data
@dataclass(frozen=True)
class GoniochromaticSpectrum:
    """Analytic goniochromatic test material: interference-coloured body + neutral gloss.

    ``beta(lambda) = base + amplitude exp(-(lambda - lambda_p)^2 / (2 width^2)) + pi f_spec``
    with the thin-film peak ``lambda_p = peak_nm sqrt(1 - sin^2(theta_d) / film_index^2)``,
    ``theta_d`` half the angle between ``wi`` and ``wo`` (in plane ``|theta_i + theta_r| / 2``),
    so the hue moves toward blue away from retro-reflection; ``f_spec`` is the specular lobe
    of gonio's GGX model (``models/ggx.py``, ``kd = 0``, neutral ``ks``).
    """

    base: float = 0.04
    amplitude: float = 0.45
    peak_nm: float = 640.0
    film_index: float = 1.45
    width_nm: float = 35.0
    ks: float = 1.0
    alpha: float = 0.2
    eta: float = 1.5

    def beta(self, wi: ArrayLike, wo: ArrayLike, wavelengths: ArrayLike) -> Array:
        """Spectral radiance factor ``(N, L)`` at ``(N, 3)`` directions and ``(L,)`` nm."""
        from ..models import get_model

        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
        wl = np.asarray(wavelengths, dtype=np.float64)[None, :]
        cos2d = np.clip(np.sum(wi * wo, axis=1), -1.0, 1.0)
        sin_d = np.sin(0.5 * np.arccos(cos2d))
        peak = self.peak_nm * np.sqrt(1.0 - (sin_d / self.film_index) ** 2)
        body = self.base + self.amplitude * np.exp(
            -0.5 * ((wl - peak[:, None]) / self.width_nm) ** 2
        )
        params = {"kd": (0.0,) * 3, "ks": (self.ks,) * 3, "alpha": self.alpha, "eta": self.eta}
        spec = get_model("ggx").evaluate(wi, wo, params)[:, 0]
        return body + np.pi * spec[:, None]


_UPSAMPLE_EDGES_NM = (490.0, 585.0)
_UPSAMPLE_SOFTNESS_NM = 12.0


def _upsample_basis(wl: Array) -> Array:
    """Three smooth, non-negative spectra summing to 1 (blue, green, red bands) ``(L, 3)``."""
    s1 = 1.0 / (1.0 + np.exp(-(wl - _UPSAMPLE_EDGES_NM[0]) / _UPSAMPLE_SOFTNESS_NM))
    s2 = 1.0 / (1.0 + np.exp(-(wl - _UPSAMPLE_EDGES_NM[1]) / _UPSAMPLE_SOFTNESS_NM))
    return np.stack([1.0 - s1, s1 - s2, s2], axis=1)


def upsample_rgb(
    rgb: ArrayLike,
    wavelengths: ArrayLike = PAPER_WAVELENGTHS,
    camera: str | os.PathLike[str] | Sensitivities = "nikon-d200",
    illuminant: str | os.PathLike[str] = "A",
    space: str = "camera",
) -> tuple[Array, Array]:
    """A plausible ``beta`` ``(N, L)`` whose :func:`channel_weights` RGB is ``rgb`` ``(N, 3)``.

    ``beta = pi B w`` on three smooth band spectra ``B`` (a partition of unity, so a grey
    ``rgb`` gives a flat spectrum), ``w >= 0`` by non-negative least squares (exact when the
    colour is inside the bands' gamut). Returns ``(beta, relative RGB error per row)``.
    """
    from scipy.optimize import nnls

    wl = np.asarray(wavelengths, dtype=np.float64)
    rgb = np.atleast_2d(np.asarray(rgb, dtype=np.float64))
    W, _ = channel_weights(wl, camera, illuminant, space)
    B = _upsample_basis(wl)
    M = W.T @ B  # channel response to each band (3 x 3)
    target = np.pi * rgb
    w = np.linalg.solve(M, target.T).T
    for i in np.flatnonzero((w < 0).any(axis=1)):
        w[i] = nnls(M, target[i])[0]
    beta = w @ B.T
    got = beta @ W
    err = np.linalg.norm(got - target, axis=1) / np.maximum(np.linalg.norm(target, axis=1), 1e-300)
    return beta, err


def synthetic_gcms(
    source: GoniochromaticSpectrum | Material | None = None,
    *,
    theta_i: ArrayLike = PAPER_THETA,
    theta_r: ArrayLike = PAPER_THETA,
    wavelengths: ArrayLike = PAPER_WAVELENGTHS,
    retro_gap_deg: float = 5.0,
    camera: str | os.PathLike[str] | Sensitivities = "nikon-d200",
    illuminant: str | os.PathLike[str] = "A",
    space: str | None = None,
    noise: float = 0.0,
    seed: int = 0,
) -> SpectralSampleTable:
    """GCMS-like spectral data of an analytic spectral model or of a gonio material.

    Geometry: every ``(theta_i, theta_r)`` pair of the two grids (degrees, default the GCMS's
    +-80 in 5 deg steps) except near retro-reflection, ``|theta_i + theta_r| < retro_gap_deg``,
    which the instrument cannot measure. ``source``: a :class:`GoniochromaticSpectrum`
    (default) or a :class:`~gonio.material.Material`, whose RGB ``fr`` is turned into spectra
    by :func:`upsample_rgb` for ``camera``/``illuminant``/``space`` (``space`` defaults to the
    material's channels; ``model_rgb`` is treated as camera RGB), so that ``to_rgb`` with the
    same settings gives back the material's values. ``noise``: relative Gaussian noise
    (``seed`` makes it reproducible); beta is clipped at 0.
    """
    ti, tr = np.meshgrid(
        np.asarray(theta_i, float).ravel(), np.asarray(theta_r, float).ravel(), indexing="ij"
    )
    ti, tr = ti.ravel(), tr.ravel()
    keep = np.abs(ti + tr) >= retro_gap_deg
    ti, tr = ti[keep], tr[keep]
    wl = np.asarray(wavelengths, dtype=np.float64).ravel()
    wi, wo = in_plane_vectors(ti, tr)
    meta: dict[str, Any] = {"source": "gcms", "synthetic": True, "retro_gap_deg": retro_gap_deg}
    if source is None or isinstance(source, GoniochromaticSpectrum):
        model = source or GoniochromaticSpectrum()
        beta = model.beta(wi, wo, wl)
        meta["synthetic_model"] = {"name": "goniochromatic", **asdict(model)}
    else:
        channels = getattr(source, "channels", "model_rgb")
        sp = space or {"srgb_linear": "srgb", "xyz": "xyz"}.get(channels, "camera")
        beta, err = upsample_rgb(source.evaluate(wi, wo), wl, camera, illuminant, sp)
        meta.update(
            material=source.name,
            upsampled={
                "camera": camera.name if isinstance(camera, Sensitivities) else str(camera),
                "illuminant": str(illuminant),
                "space": sp,
                "max_rel_rgb_error": float(err.max()) if err.size else 0.0,
            },
        )
    if noise > 0:
        rng = np.random.default_rng(seed)
        beta = np.maximum(beta * (1.0 + noise * rng.standard_normal(beta.shape)), 0.0)
        meta.update(noise=noise, seed=seed)
    return SpectralSampleTable(ti, tr, wl, beta, meta)
