"""Capture planner: what a rig's captures measure, and which lamp angles it is missing.

Each capture's sweep is computed column by column with the per-pixel geometry of
:func:`gonio.measure.cylinder.pixel_geometry` at one row of the sample strip (its middle
row, or the image's when the rig gives none): the incidence and signed viewing angles
``(theta_i, theta_r)`` (:func:`gonio.directions.in_plane_angles`) and Rusinkiewicz's
``(theta_h, theta_d)`` (:func:`gonio.directions.half_diff_from_vectors`). Columns whose
``cos theta_i`` or ``cos theta_r`` is below the rig's ``min_cos`` are not used (the grazing
limit: ``acos(min_cos)``).

A multi-angle geometry ``IasA`` (:mod:`gonio.color.geometry`) is *measured directly* when
some used column is within ``tol_deg`` of it in both ``theta_i`` and ``theta_r`` (a mirror
image, ``theta_r -> theta_r`` with the light on the other side, is the same geometry for an
isotropic sample). In the far field the angle between lamp and camera, ``|theta_L|``, is the
angle between ``wi`` and ``wo`` for the whole sweep, ``|2 I - A|``; so each capture reaches
one ``theta_d = |theta_L| / 2``. For a missed geometry the planner proposes the lamp angle
that brings one column onto it, solved with the rig's near-field geometry (lamp and camera
at finite distances), starting from ``theta_L = -|2 I - A|``. ``45as-15`` needs 105 deg: the
lamp stands behind the axis plane and lights the limb the camera sees (a render of that
capture measures like the others: ``tests/measure/test_measure_plan.py``).

An elliptical rig (``[cylinder] profile = "ellipse"``) is planned with its own geometry, and
:func:`grazing_gain` compares its coverage near grazing with the circular cylinder of the
same half-width (``tests/measure/test_measure_ellipse.py``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..color.geometry import AngleGeometry
from ..directions import half_diff_from_vectors, in_plane_angles
from ..errors import GonioError
from ..limits import CAPTURE_BYTES_PER_POINT, THETA_L_MAX, check_memory, check_samples
from .cylinder import pixel_geometry
from .rig_toml import rig_to_toml
from .rig_types import Capture, Rig

__all__ = ["CapturePlan", "RigPlan", "grazing_gain", "plan_rig", "sweep"]

THETA_L_LIMIT = THETA_L_MAX  # the rig file's |theta_l_deg| bound
GRAZING_START_DEG = 60.0  # where "near grazing" starts for the ellipse-vs-circle comparison


@dataclass
class CapturePlan:
    """The sweep of one capture: per used column ``theta_i``, ``theta_r``, ``theta_h``,
    ``theta_d`` (deg) and the geometries it reaches (name -> angular miss, deg)."""

    theta_l_deg: float
    theta_i: np.ndarray
    theta_r: np.ndarray
    theta_h: np.ndarray
    theta_d: np.ndarray
    grazing_deg: float
    geometries: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        n = int(self.theta_i.size)
        span = float(np.ptp(self.theta_h)) if n else 0.0
        return {
            "theta_l_deg": self.theta_l_deg,
            "columns": n,
            "theta_i_deg": _range(self.theta_i),
            "theta_r_deg": _range(self.theta_r),
            "theta_h_deg": _range(self.theta_h),
            "theta_d_deg": _range(self.theta_d),
            "samples_per_deg_theta_h": n / span if span > 0 else 0.0,
            "grazing_limit_deg": self.grazing_deg,
            "geometries": sorted(self.geometries),
        }


@dataclass
class RigPlan:
    """All captures, the geometries measured and missed, and proposed lamp angles."""

    captures: list[CapturePlan]
    geometries: list[AngleGeometry]
    missed: list[str]
    proposals: dict[str, float | None]  # missed geometry -> theta_L (None: out of reach)
    profile: str = "circle"
    #: elliptical rigs: :func:`grazing_gain` against the circle of the same half-width
    versus_circle: dict[str, list[dict[str, float]]] | None = None
    circle_captures: list[CapturePlan] = field(default_factory=list)  # their sweeps (plot)

    def summary(self) -> dict[str, Any]:
        out = {
            "profile": self.profile,
            "captures": [c.summary() for c in self.captures],
            "measured": [g.name for g in self.geometries if g.name not in self.missed],
            "missed": self.missed,
            "proposed_theta_l_deg": self.proposals,
        }
        if self.versus_circle is not None:
            out["versus_circle"] = self.versus_circle
        return out


def _range(x: np.ndarray) -> list[float]:
    return [float(np.min(x)), float(np.max(x))] if x.size else [math.nan, math.nan]


def sweep(rig: Rig, capture: Capture, width: int, height: int) -> CapturePlan:
    """The used columns of one capture at the middle row of its sample strip."""
    cam = rig.camera(width, height)
    rows = capture.sample_rows or (height // 2, height // 2 + 1)
    row = (rows[0] + rows[1] - 1) // 2
    cols = np.arange(width)
    g = pixel_geometry(
        cam, rig.radius_mm, capture.light_position(), np.full(width, row), cols, rig.semi_axes_mm
    )
    wi, wo = g["wi"], g["wo"]
    ok = g["hit"] & (wi[:, 2] >= rig.min_cos) & (wo[:, 2] >= rig.min_cos)
    ti, tr = in_plane_angles(wi[ok], wo[ok])
    th, _, td, _ = half_diff_from_vectors(wi[ok], wo[ok])
    grazing = math.degrees(math.acos(rig.min_cos))
    return CapturePlan(capture.theta_l_deg, ti, tr, np.degrees(th), np.degrees(td), grazing)


def grazing_gain(
    rig: Rig, width: int, height: int, start_deg: float = GRAZING_START_DEG
) -> dict[str, list[dict[str, float]]]:
    """Coverage near grazing of ``rig`` and of the same rig with a circular cylinder of
    radius ``a`` (the same width in the image), per capture: the largest ``theta_i`` used,
    the used columns with ``theta_i >= start_deg`` and their number per degree of
    ``theta_i`` over ``[start_deg, theta_i max]``, and the same count for ``|theta_r|``. The
    ellipse (``b > a``) spreads the grazing normals over more columns at the price of the
    central ones: with the lamp far from the camera, columns at ``theta_i >= 60`` facing the
    camera can be fewer than on the circle (reported, not hidden). Far field with the lamp at
    the camera, a column ``x`` sees the normal angle ``alpha`` with ``dx / d alpha =
    a cos alpha`` on the circle and ``~ b^2 / (a tan alpha)`` near grazing on the ellipse
    (``tan u = (a/b) tan alpha``, ``x = a sin u``): ``(b / a)^2`` times more columns per
    degree there (checked against the far-field count by test_measure_ellipse.py)."""
    if rig.semi_axes_mm is None:
        raise GonioError("grazing_gain compares an elliptical rig with its circle")
    circle = rig.with_changes(semi_axes_mm=None, radius_mm=rig.semi_axes_mm[0])
    out: dict[str, list[dict[str, float]]] = {}
    for name, r in (("ellipse", rig), ("circle", circle)):
        rows = []
        for cap in r.captures:
            p = sweep(r, cap, width, height)
            ti, tr = p.theta_i, np.abs(p.theta_r)
            top = float(np.max(ti)) if ti.size else math.nan
            n = int(np.sum(ti >= start_deg))
            span = top - start_deg
            rows.append(
                {
                    "theta_l_deg": cap.theta_l_deg,
                    "theta_i_max_deg": top,
                    "theta_r_max_deg": float(np.max(tr)) if tr.size else math.nan,
                    "columns_past_start": n,
                    "columns_per_deg_past_start": n / span if span > 0 else 0.0,
                    "columns_theta_r_past_start": int(np.sum(tr >= start_deg)),
                }
            )
        out[name] = rows
    return out


def _gamma(geom: AngleGeometry) -> float:
    """The far-field angle between lamp and camera that the geometry needs (deg)."""
    return abs(2.0 * geom.illumination_deg - geom.aspecular_deg)


def _miss(plan: CapturePlan, geom: AngleGeometry) -> float:
    """Smallest max(|d theta_i|, |d theta_r|) over the sweep's columns (deg)."""
    if plan.theta_i.size == 0:
        return math.inf
    d = np.maximum(np.abs(plan.theta_i - geom.theta_i), np.abs(plan.theta_r - geom.theta_r))
    return float(np.min(d))


def _gap(plan: CapturePlan, geom: AngleGeometry) -> float:
    """Euclidean distance (deg) from the geometry to the sweep's polyline in
    ``(theta_i, theta_r)``: continuous in the lamp angle, unlike the nearest column."""
    if plan.theta_i.size < 2:
        return math.inf
    p = np.stack([plan.theta_i, plan.theta_r], 1)
    a, b = p[:-1], p[1:]
    q = np.array([geom.theta_i, geom.theta_r])
    ab = b - a
    t = np.clip(np.sum((q - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-300), 0.0, 1.0)
    d = a + t[:, None] * ab - q
    return float(np.sqrt(np.min(np.sum(d * d, 1))))


def _propose(
    rig: Rig, base: Capture, geom: AngleGeometry, w: int, h: int, tol: float
) -> float | None:
    """The lamp angle whose sweep passes through ``geom`` (None: beyond the rig's reach)."""
    from scipy.optimize import minimize_scalar

    gamma = _gamma(geom)
    if gamma >= THETA_L_LIMIT - 1.0:
        return None

    def cost(t: float) -> float:
        return _gap(sweep(rig, replace(base, theta_l_deg=t, phi_l_deg=0.0), w, h), geom)

    lo, hi = max(-gamma - 8.0, -THETA_L_LIMIT + 0.5), min(-gamma + 8.0, -0.01)
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 0.005})
    t = round(float(res.x), 2)
    return (
        t
        if _miss(sweep(rig, replace(base, theta_l_deg=t, phi_l_deg=0.0), w, h), geom) <= tol
        else None
    )


def plan_rig(
    rig: Rig,
    geometries: list[AngleGeometry] | tuple[AngleGeometry, ...],
    width: int,
    height: int,
    tol_deg: float = 1.0,
) -> RigPlan:
    """Coverage of every capture and the geometries measured within ``tol_deg``."""
    if width < 16 or height < 16:
        raise GonioError(f"image size {width}x{height}: give at least 16x16 pixels")
    # one row of ``width`` pixels per sweep (docs/limits.md)
    check_samples(f"image size {width}x{height}", width)
    check_memory(f"image size {width}x{height}", width * CAPTURE_BYTES_PER_POINT)
    if not (math.isfinite(tol_deg) and tol_deg > 0):
        raise GonioError(f"tolerance {tol_deg:g} deg must be a finite number > 0")
    plans = []
    for cap in rig.captures:
        p = sweep(rig, cap, width, height)
        for g in geometries:
            m = _miss(p, g)
            if m <= tol_deg:
                p.geometries[g.name] = m
        plans.append(p)
    missed = [g.name for g in geometries if not any(g.name in p.geometries for p in plans)]
    proposals: dict[str, float | None] = {}
    extra: list[CapturePlan] = []  # greedy: one proposed lamp may reach several geometries
    todo = sorted((g for g in geometries if g.name in missed), key=_gamma)
    for g in todo:
        if any(_miss(e, g) <= tol_deg for e in extra):
            proposals[g.name] = next(e.theta_l_deg for e in extra if _miss(e, g) <= tol_deg)
            continue
        t = _propose(rig, rig.captures[0], g, width, height, tol_deg)
        proposals[g.name] = t
        if t is not None:
            extra.append(
                sweep(rig, replace(rig.captures[0], theta_l_deg=t, phi_l_deg=0.0), width, height)
            )
    if rig.semi_axes_mm is None:
        return RigPlan(plans, list(geometries), missed, proposals)
    circle = rig.with_changes(semi_axes_mm=None, radius_mm=rig.semi_axes_mm[0])
    circles = [sweep(circle, cap, width, height) for cap in circle.captures]
    gain = grazing_gain(rig, width, height)
    return RigPlan(plans, list(geometries), missed, proposals, rig.profile, gain, circles)


def with_proposals(rig: Rig, plan: RigPlan) -> Rig:
    """The rig with one extra capture per reachable proposed lamp angle: capture 1's settings
    (rows, exposures, dark frames) and photographs of its own still to be taken, named as
    the rig's files are (``capture_3.tiff`` -> ``capture_4.tiff``; :func:`proposed_files`)."""
    caps = list(rig.captures)
    taken = {f for c in caps for f in _capture_files(c)}
    for t in sorted({t for t in plan.proposals.values() if t is not None}):
        ref = caps[0]
        files = {}
        for which in ("sample",) if ref.same_photo else ("sample", "white"):
            names = proposed_files([c.frames(which) for c in caps], len(caps), taken)
            taken.update(names)
            files[which] = names[0]
            files[f"{which}_frames"] = names if len(names) > 1 else ()
        if ref.same_photo:
            files["white"], files["white_frames"] = files["sample"], files["sample_frames"]
        new = replace(ref, index=len(caps), theta_l_deg=t, phi_l_deg=0.0, **files)
        caps.append(new)
    return rig.with_changes(captures=tuple(caps))


def _capture_files(c: Capture) -> tuple[Path, ...]:
    """A capture's photographs (sample and white, brackets' frames), each once."""
    return tuple(dict.fromkeys((*c.frames("sample"), *c.frames("white"))))


_NUMBERED = re.compile(r"^(.*?)(\d+)(\D*)$")


def proposed_files(
    existing: list[tuple[Path, ...]], index: int, taken: set[Path]
) -> tuple[Path, ...]:
    """New file names for capture ``index`` (0-based), one per frame of the first capture's
    ``existing`` files (one tuple per capture): the rig's numbering continued past its
    largest number when all its names are one prefix, a number and one suffix
    (``IMG_0107.tif`` -> ``IMG_0108.tif``), else
    ``<name>_capture<index + 1>``; never a name in ``taken`` or already on disk."""
    matches = [(_NUMBERED.match(f.stem), f) for fs in existing for f in fs]
    numbered = [(int(m[2]), f) for m, f in matches if m]
    if len(numbered) < len(matches) or len({(m[1], m[3], f.suffix) for m, f in matches if m}) > 1:
        numbered = []  # not one numbered pattern: name after the first file instead
    out: list[Path] = []
    for frame in existing[0]:
        if numbered:
            top, ref = max(numbered)
            m = _NUMBERED.match(ref.stem)
            assert m is not None
            width = len(m[2]) if m[2].startswith("0") else 1
            n = top + 1
            while True:
                cand = ref.with_name(f"{m[1]}{n:0{width}d}{m[3]}{ref.suffix}")
                if cand not in taken and not cand.exists():
                    break
                n += 1
            numbered.append((n, cand))
        else:
            k = 0
            while True:
                extra = f"_{k}" if k else ""
                cand = frame.with_name(f"{frame.stem}_capture{index + 1}{extra}{frame.suffix}")
                if cand not in taken and cand not in out and not cand.exists():
                    break
                k += 1
        out.append(cand)
    return tuple(out)


def proposals_toml(rig: Rig, plan: RigPlan, relative_to: Path) -> str:
    """TOML text of :func:`with_proposals`, each new ``[[capture]]`` after a comment that says
    which geometries it is for and that its photographs are still to be taken."""
    full = with_proposals(rig, plan)
    head, *blocks = rig_to_toml(full, relative_to).split("\n[[capture]]\n")
    out = head
    for k, block in enumerate(blocks):
        note = ""
        if k >= len(rig.captures):
            c = full.captures[k]
            names = " ".join(sorted(n for n, t in plan.proposals.items() if t == c.theta_l_deg))
            files = ", ".join(_rel(f, relative_to) for f in _capture_files(c))
            note = (
                f"# proposed by gonio plan for {names}: to be photographed at theta_l_deg = "
                f"{c.theta_l_deg:g} into {files} (not taken yet)\n"
                "# its rows, exposures and dark frames are capture 1's: check them at this "
                "lamp angle (a brighter highlight may need shorter exposures)\n"
            )
        out += "\n" + note + "[[capture]]\n" + block
    return out


def _rel(p: Path, folder: Path) -> str:
    return os.path.relpath(p, folder).replace(os.sep, "/")


def plot_coverage(plan: RigPlan, path: str | Path) -> Path:
    """``(theta_i, theta_r)`` of every capture's sweep with the geometries marked (PNG); for an
    elliptical rig the circle's sweeps are drawn underneath in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_write

    fig, ax = plt.subplots(figsize=(6, 5))
    for i, c in enumerate(plan.circle_captures):  # an elliptical rig: the circle underneath
        label = "circle of the same width" if i == 0 else None
        ax.plot(c.theta_i, c.theta_r, ".", ms=2, color="0.75", label=label)
    for c in plan.captures:
        ax.plot(c.theta_i, c.theta_r, ".", ms=2, label=f"θL {c.theta_l_deg:g}°")
    for g in plan.geometries:
        hit = g.name not in plan.missed
        ax.plot(g.theta_i, g.theta_r, "o" if hit else "x", color="k" if hit else "r", ms=7)
        ax.annotate(
            g.name, (g.theta_i, g.theta_r), fontsize=7, xytext=(4, 4), textcoords="offset points"
        )
    ax.set_xlabel("θi (deg)")
    ax.set_ylabel("θr (deg, + past the normal)")
    ax.set_title("coverage (o measured, x missed)")
    ax.legend(fontsize=7, markerscale=4)
    out = Path(path)
    with atomic_write(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return out
