"""From radiance factor in a table's channels to CIE XYZ, CIELAB, ΔE00 and the flop index.

A channel space (``SampleTable.channels`` / ``Material.channels``) says what R, G, B mean.
Every space here is white-normalised: the perfect diffuser (radiance factor ``beta = pi fr =
1`` in every channel) has ``Y = 1`` and is the CIELAB reference white (``L* = 100``), so
``L* > 100`` near a metallic's specular peak is expected and kept.

* ``srgb_linear``: linear Rec. 709 primaries, D65 white, XYZ = M_709 · beta (IEC 61966-2-1).
  The RGL neural BRDFs are in this space.
* ``model_rgb``: RGB of unstated primaries (MERL, hand-made materials): treated as linear sRGB
  by convention, and the result says so.
* ``xyz``: channels ``beta_X = X / X_n`` etc. (``gonio gcms --space xyz``), with the white
  ``meta["white_xyz"]`` (``Y_n = 1``): XYZ = white ⊙ beta.
* ``camera_rgb``: needs a characterisation (a 3×3 matrix camera → XYZ and its white).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GonioError

__all__ = [
    "SRGB_CHANNELS",
    "UNCHARACTERISED_NOTE",
    "ColorSpace",
    "color_space",
    "color_space_or_fallback",
    "delta_e00",
    "flop_index",
    "is_uncharacterised",
    "lab_differences",
    "lab_to_lch",
    "srgb_matrix",
    "to_srgb",
    "uncharacterised_warning",
    "xyz_to_lab",
]

Array = NDArray[np.float64]
#: the channel spaces that are linear sRGB (``model_rgb`` by convention): nothing to convert
SRGB_CHANNELS = ("srgb_linear", "model_rgb")


@dataclass(frozen=True)
class ColorSpace:
    """How radiance factors in a channel space become CIE XYZ: ``XYZ = beta @ matrix.T``.

    ``white_xyz`` is the XYZ of ``beta = (1, 1, 1)`` (``Y = 1``): the CIELAB reference white.
    ``note`` says what was assumed (printed once by the callers that convert).
    """

    channels: str
    matrix: Array
    white_xyz: Array
    note: str = ""
    #: a camera characterisation with a non-linear ``to_xyz`` (root-polynomial), else None
    transform: Any = None

    def to_xyz(self, beta: ArrayLike) -> Array:
        """Radiance factor ``(..., 3)`` in this space -> XYZ ``(..., 3)`` (perfect diffuser Y=1)."""
        b = np.asarray(beta, dtype=np.float64)
        if self.transform is not None:
            return np.asarray(self.transform.to_xyz(b), dtype=np.float64)
        return b @ self.matrix.T

    def to_lab(self, beta: ArrayLike) -> Array:
        return xyz_to_lab(self.to_xyz(beta), self.white_xyz)


def to_srgb(space: ColorSpace, beta: ArrayLike) -> Array:
    """Eq. EX.1: radiance factors ``(..., 3)`` in ``space`` -> linear sRGB (D65), each colour's
    CIELAB kept: ``M_sRGB^-1 diag(W_D65 / W_src) XYZ_src(beta)`` (the source white scaled onto
    D65 in XYZ; ``L*, a*, b*`` depend on ``XYZ / W`` only). What export files and renders hold."""
    m = _srgb_matrix()
    xyz = space.to_xyz(beta) * (m.sum(axis=1) / space.white_xyz)
    return xyz @ np.linalg.inv(m).T


def srgb_matrix(space: ColorSpace) -> Array:
    """Eq. EX.1 as the 3×3 ``C`` with ``beta_sRGB = C beta``: :func:`to_srgb` of the space's
    linear part (a root-polynomial characterisation: its best 3×3, ``matrix``)."""
    return to_srgb(replace(space, transform=None), np.eye(3)).T


def _srgb_matrix() -> Array:
    import colour

    return np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ, dtype=np.float64)


def color_space(
    channels: str,
    meta: Mapping[str, Any] | None = None,
    characterisation: Any | None = None,
) -> ColorSpace:
    """The :class:`ColorSpace` of a table's or material's channels.

    ``characterisation``: for ``camera_rgb``, any object with ``matrix`` (3×3, camera -> XYZ)
    and ``white_xyz`` (a :class:`gonio.color.characterisation.Characterisation`, whose
    root-polynomial is used when it has one); else the one stored in ``meta["characterisation"]``
    (``gonio measure`` writes it there); without either, camera RGB cannot be turned into
    colour and this raises (:func:`color_space_or_fallback` falls back to linear sRGB instead).
    """
    meta = meta or {}
    if channels == "srgb_linear":
        m = _srgb_matrix()
        return ColorSpace(channels, m, m.sum(axis=1))
    if channels == "model_rgb":
        m = _srgb_matrix()
        return ColorSpace(
            channels, m, m.sum(axis=1), "model_rgb treated as linear sRGB (D65) by convention"
        )
    if channels == "xyz":
        white = np.asarray(meta.get("white_xyz", _d65_white()), dtype=np.float64)
        if white.shape != (3,) or not np.all(np.isfinite(white)) or white[1] <= 0:
            raise GonioError(f"xyz channels: white_xyz {white.tolist()} is not a valid white")
        white = white / white[1]
        return ColorSpace(channels, np.diag(white), white)
    if channels == "camera_rgb":
        if characterisation is None and isinstance(meta.get("characterisation"), Mapping):
            from .characterisation import Characterisation

            characterisation = Characterisation.from_dict(
                meta["characterisation"], "table meta characterisation"
            )
        if characterisation is None:
            raise GonioError(
                "camera_rgb channels need a colour characterisation (camera RGB -> XYZ); "
                "give one (e.g. --characterisation nikon-d200)"
            )
        m = np.asarray(characterisation.matrix, dtype=np.float64)
        white = np.asarray(characterisation.white_xyz, dtype=np.float64)
        if m.shape != (3, 3) or white.shape != (3,):
            raise GonioError("characterisation: matrix must be 3x3 and white_xyz 3 values")
        nonlinear = getattr(characterisation, "root_polynomial", None) is not None
        return ColorSpace(
            channels,
            m,
            white / white[1],
            f"camera_rgb via {getattr(characterisation, 'source', 'characterisation')}",
            characterisation if nonlinear else None,
        )
    raise GonioError(
        f"unknown channel space {channels!r}; expected camera_rgb, srgb_linear, xyz or model_rgb"
    )


UNCHARACTERISED_NOTE = (
    "camera_rgb has no colour characterisation: treated as linear sRGB (D65), colours are "
    "indicative only (give --characterisation nikon-d200|chart.toml|matrix.json)"
)


def color_space_or_fallback(
    channels: str,
    meta: Mapping[str, Any] | None = None,
    characterisation: Any | None = None,
) -> ColorSpace:
    """:func:`color_space`, but uncharacterised camera RGB falls back to linear sRGB.

    The fallback's ``note`` is :data:`UNCHARACTERISED_NOTE`; callers print it once.
    """
    meta = meta or {}
    stored = isinstance(meta.get("characterisation"), Mapping)
    if channels == "camera_rgb" and characterisation is None and not stored:
        m = _srgb_matrix()
        return ColorSpace(channels, m, m.sum(axis=1), UNCHARACTERISED_NOTE)
    return color_space(channels, meta, characterisation)


def is_uncharacterised(channels: str, meta: Mapping[str, Any] | None = None) -> bool:
    """True for camera RGB with no characterisation in ``meta`` (a table's meta, a material's
    provenance): then colour, renders and reports of it are indicative only."""
    return channels == "camera_rgb" and not isinstance(
        (meta or {}).get("characterisation"), Mapping
    )


def uncharacterised_warning(what: str, channels: str, meta: Mapping[str, Any] | None) -> str | None:
    """The one warning line for :func:`is_uncharacterised` data (None when characterised)."""
    if not is_uncharacterised(channels, meta):
        return None
    return (
        f"{what}: camera_rgb without a colour characterisation: its colours are camera RGB, "
        "not a colour space (name one in the rig file: [camera] characterisation = ...)"
    )


def _d65_white() -> Array:
    return _srgb_matrix().sum(axis=1)


def xyz_to_lab(xyz: ArrayLike, white_xyz: ArrayLike) -> Array:
    """CIE 1976 L*a*b* of ``xyz`` ``(..., 3)`` against the reference white (CIE 15:2004 §8.2.1).

    Uses colour-science's ``XYZ_to_Lab`` with the white's chromaticity; both are scaled so the
    white has ``Y = 1``.
    """
    import colour

    w = np.asarray(white_xyz, dtype=np.float64)
    xyz = np.asarray(xyz, dtype=np.float64) / w[1]
    xy = w[:2] / w.sum()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.asarray(colour.XYZ_to_Lab(xyz, xy), dtype=np.float64)


def lab_to_lch(lab: ArrayLike) -> Array:
    """``(L*, C*ab, h_ab)`` with the hue angle in degrees in [0, 360)."""
    lab = np.asarray(lab, dtype=np.float64)
    c = np.hypot(lab[..., 1], lab[..., 2])
    h = np.degrees(np.arctan2(lab[..., 2], lab[..., 1])) % 360.0
    return np.stack([lab[..., 0], c, h], axis=-1)


def delta_e00(
    lab_reference: ArrayLike,
    lab_test: ArrayLike,
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> Array:
    """CIEDE2000 colour difference (CIE 142-2001, ISO/CIE 11664-6; the implementation notes of
    Sharma, Wu, Dalal 2005, Eqs. 1-22), with the parametric factors ``weights = (kL, kC, kH)``.

    ``(1, 1, 1)`` is the reference condition graphic-arts QC uses; ``(2, 1, 1)`` the textile
    and effect-coating convention, which halves the weight of lightness differences. Symmetric
    in its two arguments (the mean hue of Eq. 14 is taken on the shorter arc).
    """
    kl, kc, kh = _weights(weights)
    r = np.asarray(lab_reference, dtype=np.float64)
    t = np.asarray(lab_test, dtype=np.float64)
    l1, a1, b1 = r[..., 0], r[..., 1], r[..., 2]
    l2, a2, b2 = t[..., 0], t[..., 1], t[..., 2]
    c_mean7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2.0) ** 7
    g = 0.5 * (1.0 - np.sqrt(c_mean7 / (c_mean7 + 25.0**7)))  # Eq. 4
    a1p, a2p = (1.0 + g) * a1, (1.0 + g) * a2  # Eq. 5
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)  # Eq. 6
    h1p = np.where(c1p == 0.0, 0.0, np.degrees(np.arctan2(b1, a1p)) % 360.0)  # Eq. 7
    h2p = np.where(c2p == 0.0, 0.0, np.degrees(np.arctan2(b2, a2p)) % 360.0)
    dl = l2 - l1  # Eq. 8
    dc = c2p - c1p  # Eq. 9
    dh_angle = h2p - h1p  # Eq. 10
    dh_angle = np.where(dh_angle > 180.0, dh_angle - 360.0, dh_angle)
    dh_angle = np.where(dh_angle < -180.0, dh_angle + 360.0, dh_angle)
    dh_angle = np.where(c1p * c2p == 0.0, 0.0, dh_angle)
    dh = 2.0 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh_angle) / 2.0)  # Eq. 11
    l_mean = (l1 + l2) / 2.0  # Eq. 12
    c_mean = (c1p + c2p) / 2.0  # Eq. 13
    h_sum = h1p + h2p  # Eq. 14
    h_mean = np.where(
        np.abs(h1p - h2p) <= 180.0,
        h_sum / 2.0,
        np.where(h_sum < 360.0, h_sum + 360.0, h_sum - 360.0) / 2.0,
    )
    h_mean = np.where(c1p * c2p == 0.0, h_sum, h_mean)
    hr = np.radians(h_mean)
    tt = (  # Eq. 15
        1.0
        - 0.17 * np.cos(hr - np.radians(30.0))
        + 0.24 * np.cos(2.0 * hr)
        + 0.32 * np.cos(3.0 * hr + np.radians(6.0))
        - 0.20 * np.cos(4.0 * hr - np.radians(63.0))
    )
    d_theta = 30.0 * np.exp(-(((h_mean - 275.0) / 25.0) ** 2))  # Eq. 16
    c_mean7p = c_mean**7
    rc = 2.0 * np.sqrt(c_mean7p / (c_mean7p + 25.0**7))  # Eq. 17
    sl = 1.0 + 0.015 * (l_mean - 50.0) ** 2 / np.sqrt(20.0 + (l_mean - 50.0) ** 2)  # Eq. 18
    sc = 1.0 + 0.045 * c_mean  # Eq. 19
    sh = 1.0 + 0.015 * c_mean * tt  # Eq. 20
    rt = -np.sin(np.radians(2.0 * d_theta)) * rc  # Eq. 21
    fl, fc, fh = dl / (kl * sl), dc / (kc * sc), dh / (kh * sh)
    return np.sqrt(fl**2 + fc**2 + fh**2 + rt * fc * fh)  # Eq. 22


def _weights(weights: tuple[float, float, float]) -> tuple[float, float, float]:
    """``(kL, kC, kH)`` checked: three finite numbers > 0."""
    try:
        kl, kc, kh = (float(k) for k in weights)
    except (TypeError, ValueError):
        raise GonioError(f"ΔE00 weights must be three numbers kL:kC:kH, got {weights!r}") from None
    if not all(np.isfinite(k) and k > 0.0 for k in (kl, kc, kh)):
        raise GonioError(f"ΔE00 weights kL:kC:kH must be finite and > 0, got {kl:g}:{kc:g}:{kh:g}")
    return kl, kc, kh


def lab_differences(
    lab_reference: ArrayLike,
    lab_test: ArrayLike,
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> dict[str, Array]:
    """ΔE00 (with the parametric factors ``weights``, :func:`delta_e00`) and the CIELAB
    differences ΔL*, Δa*, Δb*, ΔC*ab, ΔH*ab (test − reference), which no weight changes.

    ``ΔH*ab = sign(Δh) sqrt(ΔE*ab² − ΔL*² − ΔC*ab²)`` (CIE 15:2004 §8.2.2).
    """
    r = np.asarray(lab_reference, dtype=np.float64)
    t = np.asarray(lab_test, dtype=np.float64)
    d = t - r
    lr, lt = lab_to_lch(r), lab_to_lch(t)
    dc = lt[..., 1] - lr[..., 1]
    dh_sq = np.maximum(d[..., 1] ** 2 + d[..., 2] ** 2 - dc**2, 0.0)
    dh_angle = (lt[..., 2] - lr[..., 2] + 180.0) % 360.0 - 180.0
    return {
        "dE00": delta_e00(r, t, weights),
        "dL": d[..., 0],
        "da": d[..., 1],
        "db": d[..., 2],
        "dC": dc,
        "dH": np.sign(dh_angle) * np.sqrt(dh_sq),
    }


def flop_index(l15: ArrayLike, l45: ArrayLike, l110: ArrayLike) -> Array:
    """X-Rite flop index ``FI = 2.69 (L*15 − L*110)^1.11 / (L*45)^0.86``.

    From X-Rite's MA-series documentation ("A guide to understanding color tolerancing" /
    MA98 user guide; the aspecular angles 15, 45 and 110 deg at 45 deg illumination). A reverse
    flop (``L*15 < L*110``) gives a negative index: ``sign(d) |d|^1.11`` (gonio's extension:
    X-Rite's formula is defined for ``L*15 >= L*110``). NaN where ``L*45 <= 0`` (undefined).
    """
    d = np.asarray(l15, dtype=np.float64) - np.asarray(l110, dtype=np.float64)
    l45 = np.asarray(l45, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        fi = 2.69 * np.sign(d) * np.abs(d) ** 1.11 / np.maximum(l45, 1e-12) ** 0.86
    return np.where(l45 > 0.0, fi, np.nan)
