"""Benchmark: 512 x 512 at 64 spp of a gonio ABC sphere on llvm_ad_rgb (target < 2 s).

Baseline, measured in the same run: the same scene with Mitsuba's built-in ``roughconductor``
(C++ BSDF). Each configuration is rendered once to warm up (``cold_s``: tracing and LLVM
compilation, or a kernel-cache hit), then ``--repeat`` interleaved rounds; we report the best
and median wall time and ``ratio`` = best / baseline best. The machine is shared: the best
time is the least load-sensitive figure.

``--tables`` adds the same ABC material as the colour tables ``abc_table2`` (48 cells) and
``abc_table2f`` (192 cells), every cell holding ABC's colours (the same image).

``--packet-width 16`` also renders the gonio ABC scene with Dr.Jit's LLVM kernels compiled for
16-lane packets (the fitting engine's width, :mod:`gonio.packets`; renders keep Dr.Jit's own).

Usage: ``python benchmarks/bench_render.py [--size 512] [--spp 64] [--repeat 3] [--tables]
[--packet-width 16]``
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

from gonio.material import Material
from gonio.models import get_model
from gonio.packets import llvm_packets
from gonio.render.plugins import mitsuba_bsdf_dict
from gonio.render.scenes import build_scene
from gonio.render.variant import use_mitsuba

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

ABC = {"kd": [0.05, 0.08, 0.12], "A": [2.0, 1.6, 1.1], "B": 400.0, "C": 0.8, "eta": 1.6}


def _time_interleaved(
    scenes: dict[str, dict], spp: int, repeat: int
) -> dict[str, dict[str, float]]:
    """Cold render of each, then ``repeat`` rounds rendering every configuration in turn.

    Interleaving exposes both configurations to the same background load (the machine is
    shared); ``best_s`` (the minimum) is the least load-sensitive number.
    """
    times: dict[str, list[float]] = {k: [] for k in scenes}
    cold: dict[str, float] = {}
    loaded = {k: mi_scene(d) for k, d in scenes.items()}
    for k, scene in loaded.items():
        t0 = time.perf_counter()
        render_scene(scene, spp, 0)
        cold[k] = time.perf_counter() - t0
    for r in range(repeat):
        for k, scene in loaded.items():
            t0 = time.perf_counter()
            render_scene(scene, spp, r + 1)
            times[k].append(time.perf_counter() - t0)
    return {
        k: {"cold_s": cold[k], "best_s": min(v), "median_s": statistics.median(v)}
        for k, v in times.items()
    }


def mi_scene(d: dict) -> object:
    return use_mitsuba().load_dict(d)


def render_scene(scene: object, spp: int, seed: int) -> None:
    """One render to a numpy image (as ``gonio render`` does, minus the scene loading)."""
    import drjit as dr
    import numpy as np

    img = use_mitsuba().render(scene, spp=spp, seed=seed)
    dr.eval(img)
    np.array(img)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--packet-width",
        type=int,
        default=0,
        help="also render the gonio ABC scene at this LLVM packet width (0: no)",
    )
    ap.add_argument(
        "--tables",
        action="store_true",
        help="also render the ABC material as the colour tables abc_table2 and abc_table2f",
    )
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    mi = use_mitsuba()
    material = Material(get_model("abc"), ABC, name="bench-abc")
    baseline_bsdf = {"type": "roughconductor", "alpha": 0.2, "distribution": "ggx"}
    configs = [
        ("mitsuba roughconductor (baseline)", baseline_bsdf),
        ("gonio_abc plugin", mitsuba_bsdf_dict(material)),
    ]
    for name in ("abc_table2", "abc_table2f") if args.tables else ():
        table = get_model(name)  # the same colours in every cell: the same image as abc
        configs.append(
            (f"gonio_{name} plugin", mitsuba_bsdf_dict(Material(table, table.from_base(ABC))))
        )
    scenes = {
        label: build_scene("sphere", [bsdf], size=args.size, spp=args.spp)
        for label, bsdf in configs
    }
    rows = _time_interleaved(scenes, args.spp, args.repeat)
    if args.packet_width:  # the gonio plugin at another LLVM packet width, same run
        with llvm_packets(args.packet_width):
            wide = {f"gonio_abc plugin, {args.packet_width} lanes": scenes["gonio_abc plugin"]}
            rows |= _time_interleaved(wide, args.spp, args.repeat)
    base = rows["mitsuba roughconductor (baseline)"]["best_s"]
    print(f"variant {mi.variant()}, {args.size}x{args.size} at {args.spp} spp, sphere scene")
    print(f"{'configuration':36s} {'cold s':>8s} {'best s':>8s} {'median s':>9s} {'ratio':>6s}")
    for label, r in rows.items():
        r["ratio_to_baseline"] = r["best_s"] / base
        print(
            f"{label:36s} {r['cold_s']:8.3f} {r['best_s']:8.3f} {r['median_s']:9.3f} "
            f"{r['ratio_to_baseline']:6.2f}"
        )
    gonio = rows["gonio_abc plugin"]
    target = 2.0
    verdict = "met" if gonio["best_s"] < target else "NOT met"
    print(f"target: gonio_abc best < {target} s -> {verdict} (ratio = best / baseline best)")
    out = {
        "benchmark": "render",
        "variant": mi.variant(),
        "size": args.size,
        "spp": args.spp,
        "repeat": args.repeat,
        "machine": platform.platform(),
        "processor": platform.processor(),
        "target_s": target,
        "results": rows,
    }
    write_result("bench_render", out)


if __name__ == "__main__":
    main()
