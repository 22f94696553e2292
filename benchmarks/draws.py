"""Worst ΔE00 over the noise draws, per model, and the issue's target (issue 12: mean <= 1,
max <= 2 at every draw): one definition for ``bench_goniochromatic``'s reports."""

from __future__ import annotations

from typing import Any

TARGET_MEAN, TARGET_MAX = 1.0, 2.0  #: ΔE00 at the multi-angle geometries, at every draw


def worst_by_model(rows: list[dict[str, Any]]) -> dict[str, tuple[float, float]]:
    """``model -> (worst mean, worst max)`` over the rows (one material's draws), in the
    rows' model order."""
    out: dict[str, tuple[float, float]] = {}
    for m in dict.fromkeys(r["model"] for r in rows):
        mr = [r for r in rows if r["model"] == m]
        out[m] = (max(r["dE00_mean"] for r in mr), max(r["dE00_max"] for r in mr))
    return out


def least_worst(worst: dict[str, tuple[float, float]]) -> str:
    """The model whose worst max is least (then its worst mean): the one to trust on an
    unseen draw, the benchmark's "best" (the oracle, chosen with the truth)."""
    return min(worst, key=lambda m: (worst[m][1], worst[m][0]))


def meets_target(worst: tuple[float, float]) -> bool:
    """Whether a ``(worst mean, worst max)`` meets the issue's target."""
    return worst[0] <= TARGET_MEAN and worst[1] <= TARGET_MAX
