"""Multi-angle colour of *data*: a sample table, a spectral table, and what a rig can reach.

A table reaches a geometry when it has samples near it in the isotropic half/difference
angles ``(theta_h, theta_d)`` (Rusinkiewicz 1998; :func:`gonio.directions.
half_diff_from_vectors`): the colour is the inverse-distance mean of the (at most
:data:`NEIGHBOURS`) samples within ``tolerance_deg`` of the geometry in that plane (the exact
sample when one coincides), else the geometry is *not measured* (NaN, ``measured = False``).

The cylinder rig measures one lamp–camera angle per capture: capture ``theta_l`` sees every
``theta_h`` at the single ``theta_d = |theta_l| / 2``. For a geometry ``IasA``,
``wi . wo = cos(2 I - A)``: the lamp-camera angle is ``|2 I - A|`` and ``theta_d`` half of
it, so a capture reaches the geometry when ``| |theta_l| - |2 I - A| | <= tolerance`` (the
paper's ``theta_l = -20`` reaches ``45as110``; ``45as45`` needs 45 deg).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..directions import half_diff_from_vectors
from ..errors import GonioError
from .colorimetry import ColorSpace, color_space, xyz_to_lab
from .geometry import AngleGeometry, geometry_vectors, parse_geometries
from .multiangle import MultiAngleColors

__all__ = [
    "NEIGHBOURS",
    "coverage_lines",
    "e2539_reach",
    "geometry_coverage",
    "measurement_advice",
    "rig_coverage",
    "spectral_colors",
    "table_colors",
]

Array = NDArray[np.float64]
NEIGHBOURS = 4
DEFAULT_TOLERANCE_DEG = 2.0
HULL_EPS_DEG = 1e-6  # a geometry on the hull's edge is inside


def _hd_deg(wi: ArrayLike, wo: ArrayLike) -> Array:
    th, _, td, _ = half_diff_from_vectors(np.atleast_2d(wi), np.atleast_2d(wo))
    return np.degrees(np.stack([np.ravel(th), np.ravel(td)], axis=1))


def _neighbours(
    table_hd: Array, geo_hd: Array, tolerance_deg: float, table_wi: Array, geo_wi: Array
) -> list[tuple[NDArray[np.intp], Array]]:
    """Per geometry: indices and inverse-distance weights of the samples within tolerance.

    Ties in ``(theta_h, theta_d)`` (e.g. a sample and its reciprocal, ``wi`` and ``wo``
    swapped) go to the sample whose ``wi`` is closest to the geometry's.
    """
    out = []
    for g, gwi in zip(geo_hd, geo_wi, strict=True):
        d = np.hypot(*(table_hd - g).T)
        near = np.flatnonzero(d <= tolerance_deg)
        tie = -(table_wi[near] @ gwi)
        near = near[np.lexsort((tie, np.round(d[near], 9)))][:NEIGHBOURS]
        if near.size and d[near[0]] < 1e-9:
            near = near[:1]
            w = np.ones(1)
        else:
            w = 1.0 / d[near] if near.size else np.zeros(0)
        out.append((near, w / w.sum() if w.size else w))
    return out


def _near_means(
    values: Callable[[NDArray[np.intp]], Array],
    table_hd: Array,
    geo_hd: Array,
    tolerance_deg: float,
    table_wi: Array,
    geo_wi: Array,
) -> tuple[Array, Array, NDArray[np.int_]]:
    """Per geometry: the inverse-distance mean of ``values(indices)`` ``(n, 3)`` over the
    samples of :func:`_neighbours` (NaN where none), the nearest one's distance (deg) and
    their number."""
    mean = np.full((len(geo_hd), 3), np.nan)
    dist = np.full(len(geo_hd), np.nan)
    count = np.zeros(len(geo_hd), dtype=int)
    for k, (idx, w) in enumerate(_neighbours(table_hd, geo_hd, tolerance_deg, table_wi, geo_wi)):
        if idx.size:
            mean[k] = w @ values(idx)
            dist[k] = float(np.hypot(*(table_hd[idx[0]] - geo_hd[k])))
            count[k] = idx.size
    return mean, dist, count


def table_colors(
    table: Any,
    geometries: str | Sequence[str | AngleGeometry],
    space: ColorSpace,
    *,
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
) -> MultiAngleColors:
    """CIELAB of a :class:`gonio.samples.SampleTable` where it covers the geometries."""
    geos = parse_geometries(geometries)
    ok = np.asarray(table.mask, dtype=bool)
    wi, wo, rgb = table.wi[ok], table.wo[ok], table.rgb[ok]
    hd = _hd_deg(wi, wo)
    gwi, gwo = geometry_vectors(geos)
    ghd = _hd_deg(gwi, gwo)
    beta, dist, count = _near_means(lambda i: np.pi * rgb[i], hd, ghd, tolerance_deg, wi, gwi)
    xyz = space.to_xyz(beta)
    reach = [
        "extrapolated" if not inside else "measured" if n else "interpolated"
        for n, inside in zip(count, _inside_hull(hd, ghd), strict=True)
    ]
    return MultiAngleColors(
        geos,
        beta,
        xyz,
        xyz_to_lab(xyz, space.white_xyz),
        space,
        source=str(table.meta.get("source", "table")),
        distance_deg=dist,
        neighbours=count,
        tolerance_deg=tolerance_deg,
        reach=tuple(reach),
    )


def _inside_hull(hd: Array, ghd: Array) -> NDArray[np.bool_]:
    """Per geometry ``ghd`` ``(G, 2)``: inside the convex hull of the samples ``hd``."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(hd)  # equations: unit outward normals n, offsets c (n.x + c <= 0)
    except (QhullError, ValueError):  # fewer than 3 samples or all on one line
        return np.zeros(len(ghd), dtype=bool)
    return np.all(ghd @ hull.equations[:, :2].T + hull.equations[:, 2] <= HULL_EPS_DEG, 1)


def spectral_colors(
    spectral: Any,
    geometries: str | Sequence[str | AngleGeometry],
    *,
    illuminant: str = "D65",
    observer: str = "10",
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
) -> MultiAngleColors:
    """CIELAB of a :class:`gonio.sources.spectral.SpectralSampleTable` (spectra integrated
    with ``illuminant`` and ``observer``, CIE 15:2004 §7) at the geometries it covers."""
    from ..sources.spectral import channel_weights

    geos = parse_geometries(geometries)
    w, info = channel_weights(
        spectral.wavelengths, illuminant=illuminant, space="xyz", observer=observer
    )
    white = np.asarray(info["white_xyz"], dtype=np.float64)
    wi, wo = spectral.vectors()
    hd = _hd_deg(wi, wo)
    gwi, gwo = geometry_vectors(geos)
    ghd = _hd_deg(gwi, gwo)
    beta_xyz, dist, count = _near_means(
        lambda i: spectral.beta[i] @ w, hd, ghd, tolerance_deg, wi, gwi
    )
    space = ColorSpace(
        "xyz",
        np.diag(white),
        white,
        f"spectral, illuminant {info['illuminant']}, {info['observer']}, {info['integration']}",
    )
    xyz = space.to_xyz(beta_xyz)
    return MultiAngleColors(
        geos,
        beta_xyz,
        xyz,
        xyz_to_lab(xyz, white),
        space,
        source=str(spectral.meta.get("source", "spectral")),
        distance_deg=dist,
        neighbours=count,
        tolerance_deg=tolerance_deg,
    )


def synthetic_colors(
    spectral: Any, geometries: str | Sequence[str | AngleGeometry] = "astm-e2194"
) -> MultiAngleColors:
    """Linear-sRGB (D65) colours of a synthetic GCMS file's generating spectrum
    (``meta["synthetic_model"]``, a :class:`~gonio.sources.spectral.GoniochromaticSpectrum`)
    at ``geometries``: the truth where the file's own sweeps have no sample."""
    from ..sources.spectral import GoniochromaticSpectrum, channel_weights

    params = dict(spectral.meta.get("synthetic_model") or {})
    if params.pop("name", None) != "goniochromatic":
        raise GonioError("synthetic_colors: the file has no goniochromatic synthetic_model")
    weights, _ = channel_weights(spectral.wavelengths, illuminant="D65", space="srgb")
    geos = parse_geometries(geometries)
    wi, wo = geometry_vectors(geos)
    beta = GoniochromaticSpectrum(**params).beta(wi, wo, spectral.wavelengths) @ weights
    space = color_space("srgb_linear")
    return MultiAngleColors(
        geos, beta, space.to_xyz(beta), space.to_lab(beta), space, source="synthetic model"
    )


def rig_coverage(
    theta_l_deg: ArrayLike,
    geometries: str | Sequence[str | AngleGeometry] = "astm-e2194",
    *,
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
) -> list[dict[str, Any]]:
    """Which geometries the rig's captures reach (see module docstring); one dict each.

    ``{"name", "theta_d_deg", "captures": [theta_l...], "measured": bool}`` (the captures'
    ``theta_l`` as the rig gives them, sign included): ``measured`` is
    False when no capture's ``|theta_l|`` is within ``tolerance_deg`` of the geometry's
    lamp–camera angle ``|2 I - A|`` (then the colour there needs a fitted model).
    """
    tl = np.unique(np.asarray(theta_l_deg, dtype=np.float64).ravel())
    out = []
    for g in parse_geometries(geometries):
        angle = abs(2.0 * g.illumination_deg - g.aspecular_deg)
        hits = [float(t) for t in tl if abs(abs(t) - angle) <= tolerance_deg]  # signed, as given
        out.append(
            {
                "name": g.name,
                "lamp_camera_deg": angle,
                "theta_d_deg": angle / 2.0,
                "captures": hits,
                "measured": bool(hits),
            }
        )
    return out


def geometry_coverage(
    table: Any, geometries: Any = "astm-e2194", *, tolerance_deg: float = DEFAULT_TOLERANCE_DEG
) -> list[str]:
    """Per geometry: ``measured``, ``interpolated`` or ``extrapolated`` from the valid samples
    of ``table``, in the isotropic half/difference plane ``(theta_h, theta_d)``:
    ``extrapolated`` outside the convex hull of the samples' ``(theta_h, theta_d)``;
    ``measured`` inside, with a sample within ``tolerance_deg`` (:func:`table_colors` reaches
    it); ``interpolated`` inside, with no sample that near (between two captures or sweeps)."""
    from .colorimetry import color_space

    colors = table_colors(
        table, geometries, color_space("srgb_linear"), tolerance_deg=tolerance_deg
    )
    return list(colors.reach or ())  # only where it reaches matters here, not the colour


def coverage_lines(coverage: Mapping[str, Any]) -> list[str]:
    """The sentences on where the fitted data reach (``provenance["coverage"]``) that `gonio
    fit` / `gonio eval` print and the report shows: E2194's geometries beyond or between the
    data, what to measure for both, E2539's 15° set (:func:`e2539_reach`) and a colour table's
    cells without data. Empty without a record."""
    if not coverage:
        return []
    beyond = list(coverage.get("extrapolated_geometries") or [])
    between = [n for n, c in (coverage.get("astm-e2194") or {}).items() if c == "interpolated"]
    text = "E2194 geometries beyond the fitted data's (θh, θd) reach (extrapolated): "
    text += ", ".join(beyond) if beyond else "none"
    if between:
        text += f"; between sweeps or captures: {', '.join(between)}"
    lines = [text]
    unmeasured = [n for n, c in (coverage.get("astm-e2194") or {}).items() if c != "measured"]
    if unmeasured or beyond:  # in E2194's order (records before the status map: beyond)
        lines.append(measurement_advice(unmeasured or beyond))
    if e2539 := e2539_reach(coverage):
        lines.append(e2539)
    if "table_cells" in coverage:
        n, k = coverage["table_cells"], coverage["table_cells_with_data"]
        lines.append(
            f"colour table: {k} of {n} cells have data; the other {n - k} are set by the "
            "smoothness penalty alone (extrapolated; list in provenance.coverage)"
        )
    return lines


def e2539_reach(coverage: Mapping[str, Any]) -> str:
    """One sentence on E2539's 15° illumination set from ``provenance["coverage"]`` (empty
    when every one is measured, or the record predates it): which are between the sweeps or
    beyond them, and what to measure."""
    status = coverage.get("astm-e2539") or {}
    e2194 = set(coverage.get("astm-e2194") or {})
    rest = {n: c for n, c in status.items() if n not in e2194 and c != "measured"}
    if not rest:
        return ""
    parts = [
        f"{label}: {', '.join(n for n, c in rest.items() if c == kind)}"
        for kind, label in (("interpolated", "between sweeps"), ("extrapolated", "extrapolated"))
        if kind in rest.values()
    ]
    return f"E2539 15° geometries {'; '.join(parts)}; {measurement_advice(list(rest))}"


def measurement_advice(names: Sequence[str]) -> str:
    """What to measure so that the geometries ``names`` (``IasA``) are no longer extrapolated:
    an in-plane sweep at each incidence ``I`` holds ``I as A`` (``theta_r = I - A``); on the
    cylinder rig ``gonio plan`` proposes the lamp angles. Empty for no names."""
    if not names:
        return ""
    geos = parse_geometries(list(names))
    incidences = ", ".join(f"{i:g}°" for i in sorted({g.illumination_deg for g in geos}))
    listed = ",".join(g.name for g in geos)
    return (
        f"to measure them: in-plane sweeps at θi = {incidences}, or on the cylinder the "
        f"captures that `gonio plan RIG --geometries {listed}` proposes"
    )
