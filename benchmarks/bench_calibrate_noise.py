"""Benchmark: does self-calibration's lamp distance depend on the photographs' noise?

The rig of ``tests/measure/test_measure_calibrate.py`` (the paper's, camera rolled 1 deg and
5 mm off axis, lens distortion and vignetting, a 30 mm sphere lamp 1000 mm away, stated 2 %
off) is rendered through Mitsuba once per noise setting, with the same seed, and calibrated.
For each setting the table gives every capture's ``light_distance_mm`` and its expanded
uncertainty ``U``, and whether ``|estimate - 1000| <= U`` (the interval holds).

Settings: no camera noise; the test's noise (shot noise at 1 e-/count plus 3 counts of read
noise); shot noise only, at 1 and at 100 e-/count; read noise only; the test's noise with a
single exposure (no bracket merge); the test's noise with a 16-count dark offset; shot noise
on a camera without distortion or vignetting (no lens warp in the simulator).

Run: ``.venv/bin/python benchmarks/bench_calibrate_noise.py [--settings a,b,...]``; writes
``benchmarks/results/bench_calibrate_noise.json``. About a minute per setting.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

from gonio.measure.calibrate import EDGE_WEIGHT, CalibrationError, calibrate_rig
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result
from seeds import parse_seeds

GOLD = {"type": "roughconductor", "material": "Au", "alpha": 0.3}
LENS = {"distortion": (-0.05, 0.0, 0.0, 0.0), "vignetting": (-0.2,)}
NO_LENS = {"distortion": (0.0, 0.0, 0.0, 0.0), "vignetting": ()}
THETAS = (0.0, -20.0, -30.0, -40.0)
TRUE_LAMP_MM = 1000.0
CAMERA_TRUTH = {"roll_deg": 1.0, "distance_mm": 1000.0, "offset_x_mm": 5.0}
BASE = SimulateOptions(width=600, height=400, spp=16, seed=3, brackets=(1.0, 16.0), noise=True)
SETTINGS = {
    "no-noise": {"noise": False},
    "test-noise": {},
    "shot-1e": {"read_noise": 0.0},
    "shot-100e": {"read_noise": 0.0, "electrons_per_count": 100.0},
    "read-only": {"electrons_per_count": 1e6},
    "single-frame": {"brackets": (1.0,)},
    "dark-16": {"dark_offset": 16.0},
    # shot noise, and no lens distortion or vignetting: the simulator then renders the film
    # directly (a box-filtered pixel), instead of warping a 2x oversampled render bilinearly
    # (gonio.measure.perturb.render_photo), which softens the silhouette beyond a box ramp
    "shot-1e-no-lens": {"read_noise": 0.0, "lens": False},
}


def _captures(distance: float) -> tuple[Capture, ...]:
    return tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, distance, Path("x"), Path("x"), lamp_diameter_mm=30.0)
        for i, t in enumerate(THETAS)
    )


def run_setting(name: str, seed: int = BASE.seed, edge_weight: float = 1.0) -> dict:
    changes = dict(SETTINGS[name])
    lens = LENS if changes.pop("lens", True) else NO_LENS
    true = Rig.paper(_captures(TRUE_LAMP_MM)).with_changes(
        roll_deg=1.0, camera_offset_mm=(5.0, 0.0), **lens
    )
    stated = Rig.paper(_captures(980.0)).with_changes(distance_mm=1020.0, **lens)
    opts = dataclasses.replace(BASE, seed=seed, **changes)
    with tempfile.TemporaryDirectory() as tmp:
        path = simulate(true, GOLD, Path(tmp), opts, stated=stated)
        try:
            result = calibrate_rig(load_rig(path), edge_weight=edge_weight)
        except CalibrationError as exc:
            return {"setting": name, "seed": seed, "error": str(exc)}
    lamps = [e for e in result.estimates if e.name.startswith("light_distance_mm")]
    camera = {e.name: e for e in result.estimates if e.name in CAMERA_TRUTH}
    return {
        "camera": {n: (e.after - CAMERA_TRUTH[n]) / e.sigma for n, e in camera.items()},
        "setting": name,
        "seed": seed,
        "edge_weight": edge_weight,
        "light_distance_mm": [e.after for e in lamps],
        "expanded_mm": [e.expanded for e in lamps],
        "holds": [abs(e.after - TRUE_LAMP_MM) <= e.expanded for e in lamps],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", default=",".join(SETTINGS))
    ap.add_argument(
        "--seeds",
        default=str(BASE.seed),
        help="render and noise seeds, e.g. 3,4,5 or 3-10 (several: a bias, not one draw)",
    )
    ap.add_argument(
        "--edge-weight",
        default=str(EDGE_WEIGHT),
        help="factors on the silhouette pixels' weight (calibrate_rig(edge_weight=)), e.g. 1,0.1",
    )
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing here; every benchmark sets it
    seeds = parse_seeds(args.seeds)
    weights = [float(x) for x in args.edge_weight.split(",")]
    rows = [
        {**run_setting(name, seed, ew), "setting": name if len(weights) == 1 else f"{name}@{ew:g}"}
        for ew in weights
        for name in args.settings.split(",")
        for seed in seeds
    ]
    print(f"{'setting':14s} seed  light_distance_mm per capture (U; * the interval misses 1000 mm)")
    for r in rows:
        if "error" in r:
            print(f"{r['setting']:14s} {r['seed']:4d}  calibration refused: {r['error']}")
            continue
        cells = [
            f"{d:7.1f} ({u:4.1f}){'' if ok else '*'}"
            for d, u, ok in zip(r["light_distance_mm"], r["expanded_mm"], r["holds"], strict=True)
        ]
        print(f"{r['setting']:14s} {r['seed']:4d}  " + "  ".join(cells))
    if len(seeds) > 1:
        summarise(rows)
    write_result("bench_calibrate_noise", rows)


def summarise(rows: list[dict]) -> None:
    """Per setting over the seeds: the mean error and its standard error from the seeds' own
    means (the captures of one seed share the fitted camera, so their errors correlate; a
    bias is one beyond ~2 se), the mean error over the stated sigma = U / 2, and how often
    the interval holds the truth."""
    print(
        "\nover the seeds:  mean error [mm] +- se (from the per-seed means)   error / sigma   holds"
    )
    for name in dict.fromkeys(r["setting"] for r in rows):
        ok = [r for r in rows if r["setting"] == name and "error" not in r]
        if not ok:
            continue
        err = np.array([np.array(r["light_distance_mm"]) - TRUE_LAMP_MM for r in ok])
        sig = np.array([np.array(r["expanded_mm"]) / 2.0 for r in ok])
        held = float(np.mean([r["holds"] for r in ok]))
        per_seed = err.mean(axis=1)
        se = per_seed.std(ddof=1) / np.sqrt(len(ok)) if len(ok) > 1 else float("nan")
        cam = {n: np.mean([r["camera"][n] for r in ok]) for n in CAMERA_TRUTH}
        print(
            f"{name:14s} {err.mean():+8.2f} +- {se:4.2f} ({len(ok)} seeds)   "
            f"{np.mean(err / sig):+6.2f}   {held:4.0%}   camera error / sigma: "
            + ", ".join(f"{n} {v:+.2f}" for n, v in cam.items())
        )


if __name__ == "__main__":
    main()
