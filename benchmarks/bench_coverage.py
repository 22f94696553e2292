"""Benchmark: do the reported 95 % intervals hold on rendered captures? (issue 13, done means)

The published ABC fit of a MERL material (default red-plastic) is rendered through gonio's
Mitsuba plugin on the paper's rig (four captures, theta_L = 0, -20, -30, -40), photographed
``--replicates`` times with independent render seeds and shot + read noise
(:func:`gonio.measure.simulate.simulate`), measured by ``gonio measure``'s code
(:func:`gonio.measure.extract.measure_rig`, which states ``se_R/G/B``) and fitted (ABC, M2,
hybrid). For each parameter and each ASTM E2194 geometry (ΔE00 radius) it prints

* **spread / se**: the replicates' standard deviation over the RMS reported standard error
  (search coordinates: log10 for A, B, eta). 1 when the intervals have the right width.
* **cover mean**: how often the interval holds the mean of the *other* replicates (what the
  noise alone predicts: about 95 % x sqrt(1 + 1/(n-1)) widening, i.e. ~95 %).
* **cover truth**: how often it holds the rendered material's own value; lower when
  ``gonio measure`` has a bias that the per-sample standard errors do not contain.
* **bias / se**: (mean - truth) over the RMS reported standard error.

The exposure has a black level of ``--dark-offset`` counts (default 64, about 20 read-noise
sigma), as real sensors do. At 0 the simulated dark frame's read noise is clipped at 0 (mean
``read_noise / sqrt(2 pi)``, about 1.2 counts), the dark subtraction removes that much from
every pixel, and the dim channels' diffuse level comes out low by 2-5 standard errors.

Also the measured samples' median relative error against the material's ``eval`` at the
directions ``gonio measure`` reports, and the time per replicate (render, measure, fit); no
speed claims. Run: ``.venv/bin/python benchmarks/bench_coverage.py [--replicates 20]``; writes
``benchmarks/results/bench_coverage.json``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gonio.color import delta_e00, material_colors
from gonio.color.geometry import GEOMETRY_SETS
from gonio.data import published_fit
from gonio.fit import fit, make_bounds
from gonio.fit.diagnostics import bootstrap_fit
from gonio.material import Material
from gonio.measure.extract import measure_rig
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate
from gonio.models import get_model
from gonio.render.plugins import mitsuba_bsdf_dict

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

THETA_L = (0.0, -20.0, -30.0, -40.0)


def paper_rig() -> Rig:
    caps = tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate(THETA_L)
    )
    return Rig.paper(caps, channels="srgb_linear")  # Mitsuba's RGB variants render linear sRGB


def _intervals(rec: dict[str, Any], cov: Any) -> dict[str, Any]:
    par = rec["parameters"].values()
    geometries = rec["color"].get("geometries")
    return {
        "cov": np.asarray(cov),
        "lower": np.array([p["lower"] for p in par]),
        "upper": np.array([p["upper"] for p in par]),
        "de00": np.array([g["dE00"] for g in geometries])
        if geometries
        else np.full(len(GEOMETRY_SETS["astm-e2194"]), np.nan),  # a misfit: a note, no radii
    }


def replicate(material: Material, k: int, args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    """Render, measure and fit one independently noised capture set (and bootstrap it)."""
    opts = SimulateOptions(
        width=args.width,
        height=args.height,
        spp=args.spp,
        seed=1000 + k,
        noise=True,
        dark_offset=args.dark_offset,
    )
    t0 = time.perf_counter()
    path = simulate(paper_rig(), mitsuba_bsdf_dict(material), tmp / f"r{k}", opts)
    t1 = time.perf_counter()
    table = measure_rig(load_rig(path)).table
    t2 = time.perf_counter()
    res = fit(table, "abc", "m2", optimizer="hybrid", seed=1)
    t3 = time.perf_counter()
    prov = res.material.provenance
    unc = prov["uncertainty"]
    colors = material_colors(res.material)
    methods = {"delta": _intervals(unc, unc["cov_search"])}
    if args.bootstrap:
        boot = bootstrap_fit(res, table, args.bootstrap, seed=k)
        methods["bootstrap"] = _intervals(prov["bootstrap"], boot.cov_z)
    t4 = time.perf_counter()
    truth_fr = material.evaluate(table.wi, table.wo)
    se = np.stack([table.extra[f"se_{c}"] for c in "RGB"], 1)
    return {
        "x": res.x,
        "methods": methods,
        "lab": colors.lab,
        "geometries": [g.name for g in colors.geometries],
        "chi2_red": unc["chi2_red"],
        "median_rel_error": float(np.median(np.abs(table.rgb - truth_fr) / truth_fr)),
        "median_rel_se": float(np.median(se / truth_fr)),
        "samples": len(table),
        "warnings": prov["warnings"],
        "times_s": [t1 - t0, t2 - t1, t3 - t2, t4 - t3],
    }


def summarise(reps: list[dict[str, Any]], material: Material, method: str) -> dict[str, Any]:
    """Spread, coverage and bias per parameter and per geometry for one interval method."""
    model = get_model("abc")
    bounds = make_bounds(model)
    truth = model.pack(material.params)
    X = np.array([r["x"] for r in reps])
    m = [r["methods"][method] for r in reps]
    lo, hi = np.array([q["lower"] for q in m]), np.array([q["upper"] for q in m])
    n = len(reps)
    others = (X.sum(axis=0)[None] - X) / (n - 1)  # leave-one-out mean of the other replicates
    Z = bounds.to_search(X)
    se_z = np.sqrt(np.mean([np.diag(q["cov"]) for q in m], axis=0))
    params = {}
    for k, name in enumerate(bounds.names):
        params[name] = {
            "truth": float(truth[k]),
            "mean": float(X[:, k].mean()),
            "spread_over_se": float(Z[:, k].std(ddof=1) / se_z[k]),
            "cover_mean": float(np.mean((others[:, k] >= lo[:, k]) & (others[:, k] <= hi[:, k]))),
            "cover_truth": float(np.mean((truth[k] >= lo[:, k]) & (truth[k] <= hi[:, k]))),
            "bias_over_se": float((Z[:, k].mean() - bounds.to_search(truth)[k]) / se_z[k]),
        }
    lab_true = material_colors(material).lab
    labs, radii = np.array([r["lab"] for r in reps]), np.array([q["de00"] for q in m])
    lab_others = (labs.sum(axis=0)[None] - labs) / (n - 1)
    colour = {}
    for g, name in enumerate(reps[0]["geometries"]):
        d_true = delta_e00(np.broadcast_to(lab_true[g], labs[:, g].shape), labs[:, g])
        d_mean = delta_e00(lab_others[:, g], labs[:, g])
        has = np.isfinite(radii[:, g])  # fits above CHI2_RED_MAX have no radius
        colour[name] = {
            "median_radius": float(np.median(radii[has, g])) if has.any() else None,
            "cover_mean": float(np.mean(d_mean[has] <= radii[has, g])) if has.any() else None,
            "cover_truth": float(np.mean(d_true[has] <= radii[has, g])) if has.any() else None,
            "with_radius": int(has.sum()),
            "median_dE00_to_truth": float(np.median(d_true)),
        }
    totals = {
        "parameters_cover_mean": float(np.mean([p["cover_mean"] for p in params.values()])),
        "parameters_cover_truth": float(np.mean([p["cover_truth"] for p in params.values()])),
        "colour_cover_mean": _mean([c["cover_mean"] for c in colour.values()]),
        "colour_cover_truth": _mean([c["cover_truth"] for c in colour.values()]),
    }
    return {"parameters": params, "colour": colour, **totals}


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def _pct(v: float | None, width: int) -> str:
    return f"{'no radius':>{width}}" if v is None else f"{v:>{width}.0%}"


def print_tables(method: str, summary: dict[str, Any]) -> None:
    print(f"\n[{method}]")
    print(
        f"{'parameter':<10}{'truth':>10}{'mean':>10}{'spread/se':>11}{'cover mean':>12}"
        f"{'cover truth':>13}{'bias/se':>9}"
    )
    for name, p in summary["parameters"].items():
        print(
            f"{name:<10}{p['truth']:>10.5g}{p['mean']:>10.5g}{p['spread_over_se']:>11.2f}"
            f"{p['cover_mean']:>12.0%}{p['cover_truth']:>13.0%}{p['bias_over_se']:>9.2f}"
        )
    print(
        f"{'geometry':<10}{'ΔE00 radius':>12}{'cover mean':>12}{'cover truth':>13}"
        f"{'ΔE00 to truth':>15}"
    )
    for name, c in summary["colour"].items():
        radius = "-" if c["median_radius"] is None else f"{c['median_radius']:.3g}"
        print(
            f"{name:<10}{radius:>12}{_pct(c['cover_mean'], 12)}{_pct(c['cover_truth'], 13)}"
            f"{c['median_dE00_to_truth']:>15.3g}"
        )
    print(
        f"all parameters: cover mean {summary['parameters_cover_mean']:.0%}, cover truth "
        f"{summary['parameters_cover_truth']:.0%}; all geometries: cover mean "
        f"{_pct(summary['colour_cover_mean'], 0)}, cover truth "
        f"{_pct(summary['colour_cover_truth'], 0)} (radii of fits with chi2_red <= 10 only)"
    )


def print_footer(reps: list[dict[str, Any]]) -> None:
    t = np.median([r["times_s"] for r in reps], axis=0)
    err = np.median([r["median_rel_error"] for r in reps])
    se = np.median([r["median_rel_se"] for r in reps])
    chi = np.median([r["chi2_red"] for r in reps])
    print(
        f"\nmeasured fr against eval: median |relative error| {err:.3%}, median se/fr {se:.3%}, "
        f"median chi2_red of the fits {chi:.2f}; {reps[0]['samples']} samples per replicate"
    )
    print(
        f"per replicate (median): render {t[0]:.1f} s, measure {t[1]:.2f} s, fit {t[2]:.2f} s, "
        f"bootstrap {t[3]:.1f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=20)
    ap.add_argument("--material", default="red-plastic")
    ap.add_argument("--width", type=int, default=600)
    ap.add_argument("--height", type=int, default=400)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--bootstrap", type=int, default=0, help="also bootstrap N draws each")
    ap.add_argument(
        "--dark-offset",
        type=float,
        default=64.0,
        help="black level in counts (0: the dark frame's read noise is clipped at 0)",
    )
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    material = Material(get_model("abc"), published_fit("abc", args.material), name=args.material)
    reps = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.replicates):
            reps.append(replicate(material, k, args, Path(tmp)))
            print(f"replicate {k + 1}/{args.replicates}", flush=True)
    methods = list(reps[0]["methods"])
    summaries = {m: summarise(reps, material, m) for m in methods}
    for m in methods:
        print_tables(m, summaries[m])
    print_footer(reps)
    results = {
        "benchmark": "bench_coverage",
        "material": args.material,
        "replicates": args.replicates,
        "image": f"{args.width}x{args.height}, {args.spp} spp, shot + read noise",
        "dark_offset": args.dark_offset,
        "bootstrap_draws": args.bootstrap,
        **summaries,
        "median_rel_error": float(np.median([r["median_rel_error"] for r in reps])),
        "median_rel_se": float(np.median([r["median_rel_se"] for r in reps])),
        "chi2_red": [r["chi2_red"] for r in reps],
        "warnings": sorted({w for r in reps for w in r["warnings"]}),
        "times_s_median": list(np.median([r["times_s"] for r in reps], axis=0)),
        "machine": platform.platform(),
        "python": platform.python_version(),
    }
    write_result("bench_coverage", results)


if __name__ == "__main__":
    main()
