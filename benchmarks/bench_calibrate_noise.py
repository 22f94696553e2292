"""Benchmark: does self-calibration's lamp distance depend on the photographs' noise?

The rig of ``tests/measure/test_measure_calibrate.py`` (the paper's, camera rolled 1 deg and
5 mm off axis, lens distortion and vignetting, a 30 mm sphere lamp 1000 mm away, stated 2 %
off) is rendered through Mitsuba once per noise setting, with the same seed, and calibrated.
For each setting the table gives every capture's ``light_distance_mm`` and its expanded
uncertainty ``U``, and whether ``|estimate - 1000| <= U`` (the interval holds).

Settings: no camera noise; the test's noise (shot noise at 1 e-/count plus 3 counts of read
noise); shot noise only, at 1 and at 100 e-/count; read noise only; the test's noise with a
single exposure (no bracket merge); the test's noise with a 16-count dark offset.

Run: ``.venv/bin/python benchmarks/bench_calibrate_noise.py [--settings a,b,...]``; writes
``benchmarks/results/bench_calibrate_noise.json``. About a minute per setting.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

from gonio.measure.calibrate import CalibrationError, calibrate_rig
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

GOLD = {"type": "roughconductor", "material": "Au", "alpha": 0.3}
LENS = {"distortion": (-0.05, 0.0, 0.0, 0.0), "vignetting": (-0.2,)}
THETAS = (0.0, -20.0, -30.0, -40.0)
TRUE_LAMP_MM = 1000.0
BASE = SimulateOptions(width=600, height=400, spp=16, seed=3, brackets=(1.0, 16.0), noise=True)
SETTINGS = {
    "no-noise": {"noise": False},
    "test-noise": {},
    "shot-1e": {"read_noise": 0.0},
    "shot-100e": {"read_noise": 0.0, "electrons_per_count": 100.0},
    "read-only": {"electrons_per_count": 1e6},
    "single-frame": {"brackets": (1.0,)},
    "dark-16": {"dark_offset": 16.0},
}


def _captures(distance: float) -> tuple[Capture, ...]:
    return tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, distance, Path("x"), Path("x"), lamp_diameter_mm=30.0)
        for i, t in enumerate(THETAS)
    )


def run_setting(name: str) -> dict:
    true = Rig.paper(_captures(TRUE_LAMP_MM)).with_changes(
        roll_deg=1.0, camera_offset_mm=(5.0, 0.0), **LENS
    )
    stated = Rig.paper(_captures(980.0)).with_changes(distance_mm=1020.0, **LENS)
    opts = dataclasses.replace(BASE, **SETTINGS[name])
    with tempfile.TemporaryDirectory() as tmp:
        path = simulate(true, GOLD, Path(tmp), opts, stated=stated)
        try:
            result = calibrate_rig(load_rig(path))
        except CalibrationError as exc:
            return {"setting": name, "error": str(exc)}
    lamps = [e for e in result.estimates if e.name.startswith("light_distance_mm")]
    return {
        "setting": name,
        "light_distance_mm": [e.after for e in lamps],
        "expanded_mm": [e.expanded for e in lamps],
        "holds": [abs(e.after - TRUE_LAMP_MM) <= e.expanded for e in lamps],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", default=",".join(SETTINGS))
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing here; every benchmark sets it
    rows = [run_setting(name) for name in args.settings.split(",")]
    print(f"{'setting':14s} light_distance_mm per capture (U; * the interval misses 1000 mm)")
    for r in rows:
        if "error" in r:
            print(f"{r['setting']:14s} calibration refused: {r['error']}")
            continue
        cells = [
            f"{d:7.1f} ({u:4.1f}){'' if ok else '*'}"
            for d, u, ok in zip(r["light_distance_mm"], r["expanded_mm"], r["holds"], strict=True)
        ]
        print(f"{r['setting']:14s} " + "  ".join(cells))
    write_result("bench_calibrate_noise", rows)


if __name__ == "__main__":
    main()
