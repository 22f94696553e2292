"""Benchmark: a 24-megapixel 16-bit capture (sample + white photographs) -> BRDF samples.

Target (issue 4): under 1 s on this machine for the extraction from images in memory.
Reported as ratios against a baseline measured in the same run: one plain numpy pass over
the same pixels (``astype(float32)`` + column sum of the strip rows of both photographs),
the least any extraction has to do. Also timed: reading the two TIFFs from disk, and the
extraction over the full height of the frames (48 MP of strip pixels).

Run: ``.venv/bin/python benchmarks/bench_measure.py [--repeat 3]``; writes
``benchmarks/results/bench_measure.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gonio.measure.cylinder import ColumnGeometry, predicted_white_profile
from gonio.measure.extract import measure_images
from gonio.measure.images import Image, read_image, write_tiff16
from gonio.measure.rig import Capture, Rig

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

W, H = 6000, 4000


def make_capture(seed: int = 1) -> tuple[Rig, Capture, np.ndarray, np.ndarray]:
    """A 6000x4000 pair: white = the rig's Lambertian profile, sample = 0.4 x white, noise."""
    rig = Rig.paper()
    cap = Capture(0, -30.0, 0.0, 1000.0, Path("sample.tiff"), Path("white.tiff"))
    geom = ColumnGeometry.build(rig.camera(W, H), rig.radius_mm, cap.light_position())
    prof = predicted_white_profile(geom, np.arange(H // 2 - 5, H // 2 + 5))
    prof = 40000.0 * prof / prof.max()
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 30.0, size=(H, 1, 3)).astype(np.float32)
    white = np.clip(prof[None, :, None] + noise + 200, 0, 65535).astype(np.uint16)
    sample = np.clip(0.4 * prof[None, :, None] + noise[::-1] + 200, 0, 65535).astype(np.uint16)
    return rig, cap, sample, white


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    rig, cap, sample, white = make_capture()
    s_img = Image(Path("sample.tiff"), sample, 65535.0)
    w_img = Image(Path("white.tiff"), white, 65535.0)
    rows = (H // 4, H - H // 4)  # the default strip: the central half of the frame
    cap_half = dataclasses.replace(cap, sample_rows=rows, white_rows=rows)
    cap_full = dataclasses.replace(cap, sample_rows=(0, H), white_rows=(0, H))

    def baseline() -> None:
        for img in (sample, white):
            img[rows[0] : rows[1]].astype(np.float32).sum(axis=0)

    def extract_half() -> None:
        measure_images(rig, cap_half, s_img, w_img)

    def extract_full() -> None:
        measure_images(rig, cap_full, s_img, w_img)

    extract_half()  # warm-up (imports, scipy)
    t_base = best_of(baseline, args.repeat)
    t_half = best_of(extract_half, args.repeat)
    t_full = best_of(extract_full, args.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        sp, wp = Path(tmp) / "sample.tiff", Path(tmp) / "white.tiff"
        write_tiff16(sp, sample)
        write_tiff16(wp, white)
        t_read = best_of(lambda: (read_image(sp), read_image(wp)), args.repeat)
    res = measure_images(rig, cap_half, s_img, w_img)
    rows_out = len(res.table)
    results = {
        "benchmark": "bench_measure",
        "image": f"{W}x{H} 16-bit RGB, sample + white",
        "strip_pixels": 2 * (rows[1] - rows[0]) * W,
        "baseline_numpy_pass_s": t_base,
        "extract_s": t_half,
        "extract_ratio_to_baseline": t_half / t_base,
        "extract_full_height_s": t_full,
        "extract_full_height_ratio": t_full / t_base,
        "read_two_tiffs_s": t_read,
        "end_to_end_s": t_read + t_half,
        "samples": rows_out,
        "target_s": 1.0,
        "meets_target": t_half < 1.0,
        "repeat": args.repeat,
        "machine": platform.platform(),
        "python": platform.python_version(),
    }
    print(f"{'step':<34}{'time (s)':>10}{'x baseline':>12}")
    for name, t in (
        ("baseline: numpy pass over strips", t_base),
        ("extract (central half, 24 MP)", t_half),
        ("extract (full height, 48 MP)", t_full),
        ("read sample + white TIFF", t_read),
        ("read + extract", t_read + t_half),
    ):
        print(f"{name:<34}{t:>10.3f}{t / t_base:>12.2f}")
    print(f"samples: {rows_out}; target < 1 s for extract: {'met' if t_half < 1 else 'MISSED'}")
    write_result("bench_measure", results)


if __name__ == "__main__":
    main()
