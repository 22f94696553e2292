"""Seed lists on the command line, as the benchmarks take them (`--seeds 3-8`, `0,2,3`)."""

from __future__ import annotations


def parse_seeds(text: str) -> list[int]:
    """``"3"``, ``"0-4"`` or ``"0,2,3"`` -> the seeds."""
    if "-" in text.strip("-"):
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(v) for v in text.split(",")]
