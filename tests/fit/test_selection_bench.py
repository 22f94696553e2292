"""``bench_goniochromatic.py --select`` (``benchmarks/selection_report.py``): each draw's pick
is the model :func:`gonio.fit.selection.rank` puts first, judged by the truth's ΔE00 only
afterwards, against the model the truth itself would choose."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("selection_report", BENCH / "selection_report.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.selection_report


def _row(model: str, seed: int, held_out: list[float], mean: float, worst: float) -> dict:
    caps = [{"theta_l": k, "n": 9, "dE00_mean": v, "dE00_max": v} for k, v in enumerate(held_out)]
    cv = {"model": model, "captures": caps, "error": None, "time_s": 1.0}
    return {
        "truth": "reciprocal",
        "material": "m",
        "model": model,
        "noise_seed": seed,
        "cv": cv,
        "dE00_mean": mean,
        "dE00_max": worst,
    }


def test_the_pick_is_ranked_by_the_held_out_data_not_by_the_truth(report, capsys) -> None:
    rows = [
        # draw 0: "b" has the least worst held-out capture (2.0 < 3.0), though "a" is truer
        _row("a", 0, [1.0, 3.0], 0.5, 1.5),
        _row("b", 0, [2.0, 2.0], 0.9, 2.5),
        # draw 1: equal worst captures; "a" has the lower mean over the captures
        _row("a", 1, [1.0, 3.0], 0.6, 1.4),
        _row("b", 1, [3.0, 3.0], 0.8, 1.9),
    ]
    out = report(rows)["reciprocal"]["m"]
    assert out["picks"] == ["b", "a"]
    assert out["selected_worst"] == (0.9, 2.5)  # the picks' worst over the draws
    assert out["oracle"] == "a" and out["oracle_worst"] == (0.6, 1.5)
    text = capsys.readouterr().out
    assert "selected on 0 of 1, oracle on 1 of 1" in text and "a,b (1/2)" in text
