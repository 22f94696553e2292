"""Benchmark: accuracy and series length of the thin-film reflectance (Eqs. TF.4-TF.7).

Random films in the model's default bounds (v.h uniform in cos over 0-89 deg, half of them on
a conductor base) are evaluated by ``film_reflectance`` (numpy float64) with the adaptive
series (Eq. TF.7: stop once the bound on the rest is below ``TAIL_TOL``, at most ``ORDERS``)
and, in the same run, with the series cut at a fixed number of orders (``--fixed``, default 8:
the model before TF.7), both against the exact per-wavelength Airy formula TF.2 integrated with
the same channel responses. Reported per band of ``|q| = max_(s,p) |r12 r23|``: the largest and
99th-percentile error (linear sRGB) and the mean number of orders TF.7 used.

Prints a table and writes ``benchmarks/results/bench_thin_film.json``.

Usage: ``python benchmarks/bench_thin_film.py [--films 3000] [--fixed 8] [--seed 0]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from gonio.backend import NUMPY
from gonio.models import thin_film as tf

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

BANDS = ((0.0, 0.3), (0.3, 0.43), (0.43, 0.6), (0.6, 0.8), (0.8, 1.0))


def exact_rgb(films: tuple[np.ndarray, ...]) -> np.ndarray:
    """Eq. TF.2 per wavelength (the whole series), 1 nm trapezoid with the model's responses."""
    lam, s = tf.channel_sensitivities()
    w = np.ones(lam.size)
    w[[0, -1]] = 0.5
    cos1, d, eta_f, eta, kappa = (a[:, None] for a in films)
    cos2, *pols = tf._interfaces(NUMPY, cos1, eta_f, eta, kappa)
    e = np.exp(4j * np.pi * eta_f * d * cos2 / lam[None, :])
    R = 0.0
    for r12, (re23, im23) in pols:
        r23 = re23 + 1j * im23
        R = R + 0.5 * np.abs(r12 + r23 * e) ** 2 / np.abs(1.0 + r12 * r23 * e) ** 2
    return (R * w) @ s


def orders_used(films: tuple[np.ndarray, ...]) -> np.ndarray:
    """Orders TF.7 sums per film (the model's loop, counted)."""
    used = np.zeros(films[0].size)
    for m in range(1, tf.ORDERS + 1):
        saved = tf.ORDERS
        try:
            tf.ORDERS = m - 1
            a = np.stack(tf.film_reflectance(NUMPY, *films), -1)
            tf.ORDERS = m
            b = np.stack(tf.film_reflectance(NUMPY, *films), -1)
        finally:
            tf.ORDERS = saved
        used += np.any(a != b, axis=1)
    return used


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--films", type=int, default=3000)
    ap.add_argument("--fixed", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    rng = np.random.default_rng(args.seed)
    n = args.films
    films = (
        rng.uniform(np.cos(np.radians(89.0)), 1.0, n),
        rng.uniform(10.0, 1000.0, n),
        rng.uniform(1.0, 2.5, n),
        rng.uniform(1.0, 4.0, n),
        rng.uniform(0.0, 8.0, n) * (rng.random(n) < 0.5),
    )
    exact = exact_rgb(films)
    adaptive = np.abs(np.stack(tf.film_reflectance(NUMPY, *films), -1) - exact).max(axis=1)
    saved = tf.ORDERS, tf.TAIL_TOL
    try:
        tf.ORDERS, tf.TAIL_TOL = args.fixed, -1.0  # every lane runs all orders
        fixed = np.abs(np.stack(tf.film_reflectance(NUMPY, *films), -1) - exact).max(axis=1)
    finally:
        tf.ORDERS, tf.TAIL_TOL = saved
    used = orders_used(films)
    _, *pols = tf._interfaces(NUMPY, films[0], films[2], films[3], films[4])
    q = np.max([np.abs(r12) * np.hypot(*r23) for r12, r23 in pols], axis=0)
    print(f"TF.7 tol {tf.TAIL_TOL:g}, <= {tf.ORDERS} orders; fixed: {args.fixed} orders")
    print(f"{'|q| band':12s} {'n':>5s} {'TF.7 max':>9s} {'p99':>9s} {'orders':>7s} "
          f"{'fixed max':>10s} {'p99':>9s}")  # fmt: skip
    rows = []
    for lo, hi in BANDS:
        sel = (q >= lo) & (q < hi)
        if not sel.any():
            continue
        row = {"q_lo": lo, "q_hi": hi, "n": int(sel.sum()), "orders_mean": float(used[sel].mean())}
        for key, err in (("adaptive", adaptive), ("fixed", fixed)):
            row[f"{key}_max"] = float(err[sel].max())
            row[f"{key}_p99"] = float(np.percentile(err[sel], 99))
        rows.append(row)
        print(
            f"[{lo:.2f}, {hi:.2f})  {row['n']:5d} {row['adaptive_max']:9.2e} "
            f"{row['adaptive_p99']:9.2e} {row['orders_mean']:7.2f} {row['fixed_max']:10.2e} "
            f"{row['fixed_p99']:9.2e}"
        )
    print(f"mean orders (TF.7): {used.mean():.2f} of {tf.ORDERS}")
    write_result("bench_thin_film", {"fixed_orders": args.fixed, "rows": rows})


if __name__ == "__main__":
    main()
