"""Benchmark: goniochromatic models judged in colour (issue 12), on data no model made.

For each material, an in-plane table on the paper's sweeps (incidences 0, 20, 30, 40 deg plus
the retro-reflective slice, 0.5 deg steps, 2 % multiplicative noise, seed 0) is fitted by every
model (M2, hybrid GA + LM, seed 1); the fitted material then *predicts* the six ASTM E2194
multi-angle colours (45 deg incidence, aspecular -15 .. 110 deg, none of them in the table),
compared with the truth's by CIEDE2000 (:mod:`gonio.color`).

Truths (none is an analytic gonio model, so no model fits its own data):

* neural BRDFs of measured materials (Sztrajman et al. 2021 fits of RGL / MERL measurements):
  ``cc-ibiza-sunset`` (colour-changing paint), ``irid-flake-paint1`` (iridescent flakes),
  ``pearl-paint`` (MERL pearlescent), ``satin-rosaline`` (two-colour satin; not shipped: read
  from ``../shared/data/nbrdf/rgl-isotropic``);
* ``gcms``: ``examples/gcms_example.csv`` (the red -> green interference ink; spectral body
  colour plus gloss), converted to linear sRGB under D65; its truth colours are the generating
  spectrum (:class:`gonio.sources.spectral.GoniochromaticSpectrum`) at the E2194 geometries,
  integrated with the same weights. This table is the file's own sweeps (0.5 % noise).

Two truths (``--truth raw|reciprocal|both``, default both): the neural BRDFs are not
Helmholtz-reciprocal (:func:`gonio.color.reciprocity_defect`), and the in-plane sweeps reach
five of the six E2194 ``(theta_h, theta_d)`` points only in the *other* orientation (45as15 at
theta_i = 30, theta_r = 45 on the mirror side), so no reciprocal model can match the raw
network closer than the "reciprocity floor" (ΔE00 of ``f(wi, wo)`` against ``f(wo, wi)`` at
each geometry; printed per material). ``reciprocal``: the truth is the network's reciprocal
part ``(f(wi, wo) + f(wo, wi)) / 2`` (:func:`gonio.material.reciprocal_material`), and the
in-plane table is sampled from it (same sweeps, 2 % noise, seed 0). The GCMS spectrum is
reciprocal (floor 0): its reciprocal rows are its raw rows.

Prints one table per truth (ΔE00 mean / max per model and material, M2 cost, fit time; the
time also as a ratio to ``abc``'s fit of the same table in the same run, after one warm-up
``abc`` fit per table, as in :mod:`bench_table_fit`: the machine is shared and noisy) and
writes ``benchmarks/results/bench_goniochromatic.json`` with the per-geometry ΔE00 and floors.

``--noise-seed 0-4`` (or ``0,2,3``) repeats every fit on tables with other noise draws (the GCMS
table draws none: it is fitted once and its rows repeated) and adds
a table of the worst ΔE00 mean / max over the draws, with the model whose worst max is least.

``--select`` also chooses each table's model from the table alone, by leave-one-capture-out
(:mod:`gonio.fit.selection`, ``gonio select``), among the run's models, and prints its worst
ΔE00 over the draws beside the best model's, which is chosen with the truth in hand
(:mod:`selection_report`).

``--line A`` adds, per fit, the ΔE00 along one aspecular line: the geometries ``I as A`` for
``I`` = 20, 22.5, ... 60 deg (``--line -15``: the line ``theta_h`` = 7.5 deg through 45as-15,
``theta_d = I + 7.5``; the in-plane sweeps reach it up to ``I`` = 40), and a table of each
model's mean and max ΔE00 over the noise draws at every ``I``: where along the line a fit
leaves the truth, and whether by bias (the mean) or noise (the spread).

``--geometries astm-e2539`` judges the fits at ASTM E2539's eleven geometries (E2194's six
plus the 15 deg illumination set of interference pigments; the fits' ΔE00 radii are stated
at E2194 only).

``--materials`` takes names and the sets of :data:`MATERIAL_SETS`: ``stated`` (the default:
the materials above) and ``rgl-effect`` (15 more colour-changing, iridescent, satin and effect
paints of the RGL fits, on which no model's knots or smoothness were chosen: a held-out check).
``--theta-i`` sets the sweeps' incidences (default the paper's 0, 20, 30, 40 deg; adding 45
puts 45as-15 and 45as110 in the table). The run ends with, per material, the model whose worst
max over the draws is least inside the table's ``(theta_h, theta_d)`` reach, and the one
least at the extrapolated geometries (:func:`gonio.color.tables.geometry_coverage`, the rule
``gonio fit`` reports), and how many materials meet max <= 2 on each side.

Usage: ``python benchmarks/bench_goniochromatic.py [--materials stated,rgl-effect,a,b]
[--models x,y] [--truth raw|reciprocal|both] [--noise-seed N | A-B | A,B,...] [--line A]
[--theta-i 0,20,30,40,45] [--geometries astm-e2539] [--select] [--smoothness auto|default|L]``

``--smoothness auto`` fits every colour table at the lambda its own table chooses by
leave-one-capture-out (Eq. CT.7, :mod:`gonio.fit.table_smoothness`; with ``--select`` the
selection's folds choose it too); a number fits them all at that lambda.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from gonio.color import compare_colors, geometry_vectors, material_colors, reciprocity_defect
from gonio.color.geometry import GEOMETRY_SETS, AngleGeometry
from gonio.color.multiangle import MultiAngleColors
from gonio.color.tables import geometry_coverage, synthetic_colors
from gonio.directions import half_diff_from_vectors
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.fit.color_table import fit_color_table
from gonio.fit.table_smoothness import parse_smoothness
from gonio.material import Material, load_material, reciprocal_material, sample_material
from gonio.sources.spectral import GoniochromaticSpectrum, channel_weights, read_gcms_csv

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from draws import least_worst, meets_target, worst_by_model
from record import write_result
from seeds import parse_seeds
from selection_report import score_models, selection_report, spread_report

GCMS = Path(__file__).parents[1] / "examples" / "gcms_example.csv"
SHARED = next(
    (
        p / "data" / "nbrdf" / "rgl-isotropic"
        for p in (Path(__file__).parents[2] / "shared", Path("/work/shared"))
        if p.is_dir()
    ),
    Path("shared-data-not-found"),
)
MATERIALS = ("cc-ibiza-sunset", "irid-flake-paint1", "pearl-paint", "satin-rosaline", "gcms")
#: ``--materials`` set names: the issue's stated materials, and the 15 other colour-changing,
#: iridescent, satin and effect ("vch") paints of the RGL fits in ../shared/data, which no
#: model's knots or smoothness were chosen on (a held-out check of the stated figures)
MATERIAL_SETS = {
    "stated": MATERIALS,
    "rgl-effect": (
        *(f"cc-{n}" for n in ("amber-citrine", "blue-agat", "green-malachite")),
        *(f"cc-{n}" for n in ("iris-purple-gem", "nothern-aurora")),
        "irid-flake-paint2",
        *(f"satin-{n}" for n in ("blue", "gold", "purple", "white")),
        *(f"vch-{n}" for n in ("dragon-eye-red", "frozen-amethyst", "golden-yellow")),
        *(f"vch-{n}" for n in ("silk-blue", "ultra-pink")),
    ),
}
PAPER_THETA_I = (0.0, 20.0, 30.0, 40.0)  #: the paper's in-plane sweeps (deg; ``--theta-i``)
MODELS = (
    "abc",
    "ggx",
    "abc_rgb",
    "ggx_rgb",
    "thin_film",
    "thin_film_spread",
    "abc_table",
    "ggx_table",
    "abc_table2",
    "ggx_table2",
    "abc_table2f",
    "ggx_table2f",
    "abc_table2c",
    "ggx_table2c",
)


@dataclass(frozen=True)
class Options:
    """What every fit of a run shares: the sweeps' incidences (deg), the ``--line`` and the
    multi-angle geometries the fits are judged at (``--geometries``)."""

    theta_i: tuple[float, ...] = PAPER_THETA_I
    line: float | None = None
    geometries: str = "astm-e2194"
    select: bool = False
    #: the colour tables' lambda: None (each model's default), "auto" (Eq. CT.7) or a number
    smoothness: float | str | None = None


class _SpectrumAsMaterial:
    """The GCMS generating spectrum in linear sRGB (D65) with a material's ``evaluate``
    (only to measure its reciprocity floor)."""

    channels, provenance = "srgb_linear", {}

    def __init__(self, spectral: Any) -> None:
        params = dict(spectral.meta.get("synthetic_model") or {})
        params.pop("name", None)
        self.name, self.spectrum, self.wl = "gcms", GoniochromaticSpectrum(**params), spectral
        self.weights = channel_weights(spectral.wavelengths, illuminant="D65", space="srgb")[0]

    def evaluate(self, wi: Any, wo: Any) -> Any:
        return self.spectrum.beta(wi, wo, self.wl.wavelengths) @ self.weights / np.pi


def gcms_table() -> Any:
    """The GCMS example as a linear-sRGB table (its own sweeps)."""
    return read_gcms_csv(GCMS).to_rgb(illuminant="D65", space="srgb")


def neural_truth(name: str) -> Material:
    """The neural BRDF ``name``: shipped, or the RGL fits in ../shared/data (benchmark only)."""
    try:
        return load_material(f"nbrdf:{name}")
    except GonioError:
        path = SHARED / f"{name.replace('-', '_')}_rgb.npz"
        if not path.is_file():
            raise
        return load_material(f"nbrdf:{path.resolve()}")


def truth_of(
    name: str,
    truth: str = "raw",
    noise_seed: int = 0,
    geometries: Any = "astm-e2194",
    theta_i: tuple[float, ...] = PAPER_THETA_I,
) -> tuple[Any, MultiAngleColors, str]:
    """``(in-plane table, truth colours at geometries, channel space)`` of one benchmark
    material; ``truth`` ``"reciprocal"``: table and colours of its reciprocal part (Eq. RC.1).
    ``noise_seed`` draws the table's 2 % noise, ``theta_i`` its sweeps' incidences (deg; the
    GCMS file is its own sweeps: neither applies)."""
    colors = truth_colors(name, truth, geometries)
    if name == "gcms":  # reciprocal spectrum: both truths are the same
        return gcms_table(), colors, "srgb_linear"
    mat = truth_material(name, truth)
    table = sample_material(mat, geometry="in-plane", theta_i=theta_i, noise=0.02, seed=noise_seed)
    return table, colors, mat.channels


@cache
def truth_material(name: str, truth: str = "raw") -> Material:
    """The neural BRDF ``name`` (``truth`` ``"reciprocal"``: its reciprocal part), loaded once
    per run, not once per noise draw and table."""
    mat = neural_truth(name)
    return reciprocal_material(mat) if truth == "reciprocal" else mat


@cache
def truth_colors(name: str, truth: str, geometries: Any) -> MultiAngleColors:
    """The truth's colours at ``geometries`` (a set name or a tuple of geometries), once per
    run: they do not depend on the noise draw (read-only; :func:`truth_of`'s second item)."""
    if name == "gcms":  # the generating spectrum's colours
        return synthetic_colors(read_gcms_csv(GCMS), geometries)
    return material_colors(truth_material(name, truth), geometries)


def line_geometries(aspecular: float) -> tuple[AngleGeometry, ...]:
    """The geometries ``I as A`` for ``I`` = 20, 22.5, ... 60 deg whose detector is above the
    horizon (``--line``)."""
    incidences = np.arange(20.0, 60.0 + 1e-9, 2.5)
    return tuple(AngleGeometry(i, aspecular) for i in incidences if abs(i - aspecular) < 89.0)


def reciprocity_floor(name: str, opts: Options = Options()) -> dict[str, Any]:
    """ΔE00 of ``f(wi, wo)`` against ``f(wo, wi)`` per geometry (Eq. RC.2), and where the
    in-plane table has the geometry (:func:`table_reach`)."""
    mat = _SpectrumAsMaterial(read_gcms_csv(GCMS)) if name == "gcms" else neural_truth(name)
    d = reciprocity_defect(mat, opts.geometries)
    reach = table_reach(truth_of(name, "raw", theta_i=opts.theta_i)[0], d.geometries)
    names = [g.name for g in d.geometries]
    return {"geometries": names, "dE00": d.de00.tolist(), **d.summary(), **reach}


def table_reach(table: Any, geos: Any) -> dict[str, list[Any]]:
    """Per geometry: distance (deg) of the nearest table sample in ``(theta_h, theta_d)``
    and whether a sample has the geometry's own orientation (``wi`` and ``wo`` within 0.1
    deg; otherwise the table holds at best its reciprocal, ``wi`` and ``wo`` swapped)."""
    th, _, td, _ = half_diff_from_vectors(table.wi, table.wo)
    gwi, gwo = geometry_vectors(geos)
    gh, _, gd, _ = half_diff_from_vectors(gwi, gwo)
    dist = np.degrees(np.hypot(th[None] - gh[:, None], td[None] - gd[:, None])).min(axis=1)
    ang = np.maximum(
        np.arccos(np.clip(gwi @ table.wi.T, -1, 1)), np.arccos(np.clip(gwo @ table.wo.T, -1, 1))
    )
    own = np.degrees(ang.min(axis=1)) < 0.1
    return {"table_distance_deg": dist.tolist(), "own_orientation_in_table": own.tolist()}


def run(
    materials: list[str],
    models: list[str],
    truths: list[str],
    noise_seed: int = 0,
    opts: Options = Options(),
) -> list[dict[str, Any]]:
    rows = []
    for name in materials:
        for kind in truths:
            if kind == "reciprocal" and name == "gcms" and "raw" in truths:
                rows += [{**r, "truth": kind} for r in rows if r["material"] == name]
                continue
            if name == "gcms":  # its own sweeps, no noise drawn: the same fits for every seed
                key = (kind, tuple(models), opts)
                if key not in _GCMS_ROWS:
                    _GCMS_ROWS[key] = fit_all(name, models, kind, noise_seed, opts)
                rows += [dict(r) for r in _GCMS_ROWS[key]]
                continue
            rows += fit_all(name, models, kind, noise_seed, opts)
    return [{**r, "noise_seed": noise_seed} for r in rows]


_GCMS_ROWS: dict[tuple[str, tuple[str, ...], Options], list[dict[str, Any]]] = {}


def worst_over_seeds(rows: list[dict[str, Any]]) -> None:
    """Per truth: the worst ΔE00 mean and max of each model over the noise draws; ``*`` marks
    the model whose worst max is least (the one to trust on an unseen draw); then on how many
    materials that model meets the issue's target (worst max <= 2, worst mean <= 1)."""
    seeds = sorted({r["noise_seed"] for r in rows})
    models = list(dict.fromkeys(r["model"] for r in rows))
    for kind in dict.fromkeys(r["truth"] for r in rows):
        print(f"\nWorst ΔE00 (mean / max) over noise seeds {seeds}; truth: {kind}")
        print(f"{'material':18s}" + "".join(f"{m:>16s}" for m in models))
        met: list[str] = []
        materials = list(dict.fromkeys(r["material"] for r in rows))
        for mat in materials:
            cells = worst_by_model([r for r in rows if (r["material"], r["truth"]) == (mat, kind)])
            best = least_worst(cells)
            met += [mat] if meets_target(cells[best]) else []
            print(
                f"{mat:18s}"
                + "".join(
                    f"{a:8.2f}/{b:6.2f}{'*' if m == best else ' '}" for m, (a, b) in cells.items()
                )
            )
        missed = ", ".join(m for m in materials if m not in met) or "none"
        print(f"  the * model meets mean <= 1, max <= 2 on {len(met)} of {len(materials)}")
        print(f"  materials (missed: {missed})")
        radius_coverage([r for r in rows if r["truth"] == kind], models)


def line_report(rows: list[dict[str, Any]]) -> None:
    """Per truth and material: each model's ΔE00 along the ``--line`` geometries, the mean
    over the noise draws and (with more than one draw) the max."""
    seeds = sorted({r["noise_seed"] for r in rows})
    for kind in dict.fromkeys(r["truth"] for r in rows):
        for mat in dict.fromkeys(r["material"] for r in rows):
            rs = [r for r in rows if (r["truth"], r["material"]) == (kind, mat)]
            geos = rs[0]["line"]["geometries"]
            print(f"\nΔE00 along {geos[0]} .. {geos[-1]}: {mat}, truth {kind}, seeds {seeds}")
            print(f"{'I (deg)':18s}" + "".join(f"{g.split('as')[0]:>6s}" for g in geos))
            for m in dict.fromkeys(r["model"] for r in rs):
                de = np.array([r["line"]["dE00"] for r in rs if r["model"] == m])
                print(f"{m + ' mean':18s}" + "".join(f"{v:6.2f}" for v in de.mean(axis=0)))
                if len(de) > 1:
                    print(f"{m + ' max':18s}" + "".join(f"{v:6.2f}" for v in de.max(axis=0)))


def reach_summary(rows: list[dict[str, Any]]) -> None:
    """Per truth and material, at the geometries inside the table's ``(theta_h, theta_d)``
    reach and at those outside it (extrapolated; :func:`gonio.color.tables.geometry_coverage`,
    the rule ``gonio fit`` reports), the model whose worst ΔE00 max over the noise
    draws there is least, with that max (and, in the table, its worst mean over all the
    geometries, the extrapolated ones included, so it can exceed the max); then how many
    materials meet max <= 2 on each side (the issue's target, which the paper's sweeps reach
    only on the first)."""
    for kind in dict.fromkeys(r["truth"] for r in rows):
        print(f"\nBest model per material, worst over the noise draws; truth: {kind}")
        print(f"{'material':20s}{'in the table: model':>20s}{'mean*':>6s}{'max':>6s}", end="")
        print(f"{'extrapolated: model':>22s}{'max':>6s}  geometries")
        met: dict[bool, list[bool]] = {False: [], True: []}
        for mat in dict.fromkeys(r["material"] for r in rows):
            worst: dict[str, np.ndarray] = {}  # model -> (max in table, max outside, mean)
            for r in (r for r in rows if (r["truth"], r["material"]) == (kind, mat)):
                de, out = np.array(r["dE00"]), np.array(r["extrapolated"], bool)
                now = [de[~out].max(initial=0.0), de[out].max(initial=0.0), r["dE00_mean"]]
                worst[r["model"]] = np.maximum(worst.get(r["model"], 0.0), now)
            first = next(r for r in rows if r["material"] == mat)
            outside = [
                g for g, o in zip(first["geometries"], first["extrapolated"], strict=True) if o
            ]
            inside = min(worst, key=lambda m: (worst[m][0], worst[m][2]))
            line = f"{mat:20s}{inside:>20s}{worst[inside][2]:6.2f}{worst[inside][0]:6.2f}"
            met[False].append(worst[inside][0] <= 2.0)
            if outside:
                beyond = min(worst, key=lambda m: (worst[m][1], worst[m][2]))
                line += f"{beyond:>22s}{worst[beyond][1]:6.2f}  {','.join(outside)}"
                met[True].append(worst[beyond][1] <= 2.0)
            print(line)
        print(
            f"  max <= 2.0 in the table: {sum(met[False])} of {len(met[False])} materials; "
            f"at the extrapolated geometries: {sum(met[True])} of {len(met[True])} "
            "(mean*: over every geometry, the extrapolated ones too)"
        )


def radius_coverage(rows: list[dict[str, Any]], models: list[str]) -> None:
    """How often each model's own 95 % ΔE00 radius holds the truth's colour, over materials
    and noise draws: at the geometries inside the table's reach, and at the extrapolated ones
    (:func:`gonio.color.tables.geometry_coverage`)."""
    print("  the fit's 95 % ΔE00 radius holds the truth (in the table / extrapolated):")
    for m in models:
        held: dict[bool, list[bool]] = {False: [], True: []}
        for r in rows:
            if r["model"] == m and r.get("dE00_radius"):
                for de, rad, out in zip(
                    r["dE00"], r["dE00_radius"], r["extrapolated"], strict=True
                ):
                    if rad is not None:  # radii are stated at E2194 only
                        held[out].append(de <= rad)
        cells = [f"{np.mean(v):4.0%} of {len(v):3d}" if v else "   -      " for v in held.values()]
        print(f"    {m:14s} {cells[0]} / {cells[1]}")


def fit_all(
    name: str, models: list[str], kind: str, noise_seed: int = 0, opts: Options = Options()
) -> list[dict[str, Any]]:
    """Every model fitted to ``name``'s in-plane table of truth ``kind``, judged in colour
    (and along the aspecular ``opts.line``, if given)."""
    table, truth, channels = truth_of(name, kind, noise_seed, opts.geometries, opts.theta_i)
    on_line = None
    if opts.line is not None:
        line = line_geometries(opts.line)
        on_line = truth_colors(name, kind, line)
    outside = [c == "extrapolated" for c in geometry_coverage(table, truth.geometries)]
    fit_one(table, truth, channels, "abc")  # warm-up: imports and compiled kernels are not fit time
    abc_s = fit_one(table, truth, channels, "abc")["fit_s"] if "abc" not in models else None
    rows = []
    held_out = score_models(table, models, opts.smoothness) if opts.select else {}
    for model in models:
        one = fit_one(table, truth, channels, model, on_line, _lambda(opts, held_out.get(model)))
        row = {"material": name, "truth": kind, **one}
        rows.append({**row, "extrapolated": outside, "cv": held_out.get(model)})
        r = rows[-1]
        abc_s = r["fit_s"] if model == "abc" else abc_s
        r["abc_s"], r["ratio"] = abc_s, r["fit_s"] / abc_s
        print(
            f"  {name:18s} {kind:10s} {model:10s} dE00 mean {r['dE00_mean']:6.2f} "
            f"max {r['dE00_max']:6.2f}  M2 {r['m2']:.3e}  {r['fit_s']:6.2f} s "
            f"= {r['ratio']:5.2f} x abc",
            flush=True,
        )
    return rows


def _lambda(opts: Options, held_out: dict[str, Any] | None) -> float | str | None:
    """The smoothness to fit a table at: with ``--select --smoothness auto`` the one the
    selection's folds chose (Eq. CT.7 on the same folds and seed: choosing again repeats
    them, the run's largest cost); otherwise ``--smoothness`` as given."""
    if opts.smoothness == "auto" and held_out and not held_out["error"]:
        return held_out["smoothness"] if held_out["smoothness"] is not None else "auto"
    return opts.smoothness


def fit_one(
    table: Any,
    truth: MultiAngleColors,
    channels: str,
    model: str,
    on_line: MultiAngleColors | None = None,
    smoothness: float | str | None = None,
) -> dict[str, Any]:
    """One model's fit of ``table`` and its colours against ``truth`` at the truth's
    geometries (and along a line of geometries against ``on_line``); colour tables at
    ``smoothness`` (None: the model's default_smoothness; "auto": Eq. CT.7)."""
    t0 = time.perf_counter()
    lam = None
    if "_table" in model:  # variable projection over the shape (Eq. CT.2)
        res = fit_color_table(table, model, seed=1, smoothness=smoothness)
        fun, lam = res.m2, res.extra["smoothness"]
    else:
        res = fit(table, model, "m2", "hybrid", seed=1)
        fun = res.fun
    seconds = time.perf_counter() - t0
    fitted = Material(res.material.model, res.material.params, channels=channels)
    cmp = compare_colors(truth, material_colors(fitted, truth.geometries))
    color = (res.material.provenance.get("uncertainty") or {}).get("color") or {}
    by_name = {g["name"]: float(g["dE00"]) for g in color.get("geometries", [])}  # E2194 only
    radius = [by_name.get(g.name) for g in truth.geometries] if by_name else None
    line = None
    if on_line is not None:
        along = compare_colors(on_line, material_colors(fitted, on_line.geometries))
        line = {"geometries": [g.name for g in on_line.geometries], "dE00": along.de00.tolist()}
    return {
        "line": line,
        "model": model,
        "channels": channels,
        "n_samples": len(table),
        "m2": float(fun),
        "fit_s": seconds,
        "smoothness": lam,
        **cmp.summary(),
        "dE00": [float(v) for v in cmp.de00],
        "dE00_radius": radius,  # the fit's own 95 % radius (delta method / Eq. CT.5)
        "geometries": [g.name for g in truth.geometries],
        "params": {
            k: (list(map(float, v)) if isinstance(v, list | tuple) else float(v))
            for k, v in res.material.params.items()
        },
    }


def geo_set(rows: list[dict[str, Any]]) -> str:
    """The rows' geometries, by their set's name when they are one."""
    names = rows[0]["geometries"]
    for key, geos in GEOMETRY_SETS.items():
        if names == [g.name for g in geos]:
            return key.upper()
    return ",".join(names)


def report(rows: list[dict[str, Any]], floors: dict[str, dict[str, Any]]) -> None:
    """Reciprocity floors, then per truth a ΔE00 mean/max table: materials down, models
    across; the best model marked ``*``."""
    print("\nReciprocity floor: ΔE00 of f(wi, wo) against f(wo, wi) at each geometry")
    geos = next(iter(floors.values()))["geometries"]
    print(f"{'material':18s}" + "".join(f"{g:>9s}" for g in geos) + "     mean      max")
    for mat, f in floors.items():
        vals = [*f["dE00"], f["dE00_mean"], f["dE00_max"]]
        print(f"{mat:18s}" + "".join(f"{v:9.2f}" for v in vals))
    for mat, f in floors.items():  # the GCMS file has its own sweeps
        cells = [
            "own" if own else ("rec" if d < 1e-6 else f"{d:.2f}")
            for d, own in zip(f["table_distance_deg"], f["own_orientation_in_table"], strict=True)
        ]
        print(f"{'  in table ' + mat[:7]:18s}" + "".join(f"{c:>9s}" for c in cells))
    print("  in table: own = the geometry itself is a sample; rec = only its reciprocal (wi, wo")
    print("  swapped); a number = the nearest sample's distance in (theta_h, theta_d), deg")
    models = list(dict.fromkeys(r["model"] for r in rows))
    for kind in dict.fromkeys(r["truth"] for r in rows):
        seed = rows[0]["noise_seed"]
        print(
            f"\nΔE00 (mean / max) at {geo_set(rows)}, predicted from in-plane fits; truth: {kind}"
        )
        print(f"(noise seed {seed})")
        print(f"{'material':18s}" + "".join(f"{m:>16s}" for m in models))
        for mat in dict.fromkeys(r["material"] for r in rows):
            cells = {
                r["model"]: r
                for r in rows
                if r["material"] == mat and r["truth"] == kind and r["noise_seed"] == seed
            }
            best = min(cells, key=lambda m: cells[m]["dE00_mean"])
            line = f"{mat:18s}"
            for m in models:
                mark = "*" if m == best else " "
                line += f"{cells[m]['dE00_mean']:8.2f}/{cells[m]['dE00_max']:6.2f}{mark}"
            print(line)
        print(f"\nfit time / abc's fit time (same table, same run); truth: {kind}")
        print(f"{'material':24s}" + "".join(f"{m:>12s}" for m in models))
        for mat in dict.fromkeys(r["material"] for r in rows):
            cells = {r["model"]: r for r in rows if r["material"] == mat and r["truth"] == kind}
            abc_s = next(iter(cells.values()))["abc_s"]
            ratios = "".join(f"{cells[m]['ratio']:12.2f}" for m in models)
            print(f"{mat:16s} ({abc_s:4.2f}s){ratios}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--materials",
        default="stated",
        help=f"names or sets ({', '.join(MATERIAL_SETS)}), comma-separated",
    )
    ap.add_argument(
        "--theta-i",
        default=",".join(f"{t:g}" for t in PAPER_THETA_I),
        help="incidences (deg) of the in-plane sweeps (default: the paper's)",
    )
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--truth", choices=("raw", "reciprocal", "both"), default="both")
    ap.add_argument(
        "--noise-seed", default="0", help="seed(s) of the tables' 2 %% noise: N, A-B or A,B,..."
    )
    ap.add_argument(
        "--geometries",
        default="astm-e2194",
        help="judge at these: astm-e2194 (default), astm-e2539 (adds 15 deg illumination), ...",
    )
    ap.add_argument(
        "--select",
        action="store_true",
        help="also choose each table's model by leave-one-capture-out (gonio select) and "
        "compare it with the best model (chosen with the truth)",
    )
    ap.add_argument(
        "--line", type=float, default=None, help="aspecular A (deg): ΔE00 along I as A, I 20..60"
    )
    ap.add_argument(
        "--smoothness",
        default=None,
        help="the colour tables' lambda: default (each model's), auto (Eq. CT.7) or a number",
    )
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    materials = [m for v in args.materials.split(",") for m in MATERIAL_SETS.get(v, (v,))]
    truths = ["raw", "reciprocal"] if args.truth == "both" else [args.truth]
    opts = Options(
        tuple(float(v) for v in args.theta_i.split(",")),
        args.line,
        args.geometries,
        args.select,
        parse_smoothness(args.smoothness),
    )
    floors = {name: reciprocity_floor(name, opts) for name in materials}
    seeds = parse_seeds(args.noise_seed)
    models = args.models.split(",")
    rows = [r for seed in seeds for r in run(materials, models, truths, seed, opts)]
    report(rows, floors)
    if len(seeds) > 1:
        worst_over_seeds(rows)
    reach_summary(rows)
    if args.line is not None:
        line_report(rows)
    selected = selection_report(rows) if args.select else None
    if args.select:
        selected["spread"] = spread_report(rows)
    doc = {
        "selection": selected,
        "rows": rows,
        "reciprocity_floor": floors,
        "noise_seeds": seeds,
        "theta_i": opts.theta_i,
        "smoothness": opts.smoothness,
    }
    write_result("bench_goniochromatic", {**doc, "numpy": np.__version__})


if __name__ == "__main__":
    main()
