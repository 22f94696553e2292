"""``bench_goniochromatic.py --select``: the model the data choose, against the best one.

The benchmark's "best model" is chosen with the truth in hand (an oracle no user has). Here
each table's model is chosen by leave-one-capture-out on the table alone
(:func:`gonio.fit.selection.cross_validate`, :func:`~gonio.fit.selection.rank`), and judged,
like every fit of the run, by its ΔE00 at the multi-angle geometries. Per material: the
selected model's worst mean / max over the noise draws (each draw selects again), the
oracle's (the model whose worst max is least) and ABC's, and how often selection picked the
oracle's model. Then Eq. SEL.2: at each geometry, the spread of the best-ranked models'
predictions (:func:`gonio.fit.selection.prediction_spread`) against the chosen model's error
there: does the spread flag the colours the data do not decide?

``python benchmarks/selection_report.py benchmarks/results/bench_goniochromatic.json`` prints
both again from a ``--select`` run's JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))  # run as a script, or loaded by a test

from draws import least_worst, meets_target, worst_by_model
from gonio.fit.selection import SPREAD_MODELS, ModelScore, cross_validate, prediction_spread, rank
from gonio.material import Material
from gonio.models import get_model


def score_models(
    table: Any, models: list[str], smoothness: float | str | None = None
) -> dict[str, dict[str, Any]]:
    """Every model's held-out score on ``table`` (the fits of the run: hybrid, M2, seed 1;
    the colour tables at ``smoothness``, as :func:`gonio.fit.selection.cross_validate`)."""
    return {m: cross_validate(table, m, seed=1, smoothness=smoothness).to_dict() for m in models}


def _ranked(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One draw's rows in the order :func:`gonio.fit.selection.rank` puts their models, those
    whose held-out fits failed left out."""
    by_model = {r["model"]: r for r in rows}
    ranked = rank([ModelScore.from_dict(r["cv"]) for r in rows])
    return [by_model[s.model] for s in ranked if not s.error]


def selection_report(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Print the comparison; return it (for the run's JSON)."""
    out: dict[str, Any] = {}
    for kind in dict.fromkeys(r["truth"] for r in rows):
        print(f"\nModel chosen by leave-one-capture-out, worst over the noise draws; truth: {kind}")
        print(
            f"{'material':20s}{'selected (picks)':>34s}{'mean':>7s}{'max':>7s}"
            f"{'oracle':>14s}{'mean':>7s}{'max':>7s}{'abc':>14s}"
        )
        met = {"selected": 0, "oracle": 0}
        materials = list(dict.fromkeys(r["material"] for r in rows if r["truth"] == kind))
        for mat in materials:
            rs = [r for r in rows if (r["truth"], r["material"]) == (kind, mat)]
            seeds = sorted({r["noise_seed"] for r in rs})
            picks = [_ranked([r for r in rs if r["noise_seed"] == s])[0] for s in seeds]
            sel = (max(p["dE00_mean"] for p in picks), max(p["dE00_max"] for p in picks))
            worst = worst_by_model(rs)
            oracle = least_worst(worst)
            spent = [sum(r["cv"]["time_s"] for r in rs if r["noise_seed"] == s) for s in seeds]
            names = sorted({p["model"] for p in picks})
            pick = f"{','.join(names)} ({sum(p['model'] == oracle for p in picks)}/{len(picks)})"
            abc = worst.get("abc")
            abc_cell = f"{abc[0]:6.2f}/{abc[1]:6.2f}" if abc else "-"
            print(
                f"{mat:20s}{pick:>34s}{sel[0]:7.2f}{sel[1]:7.2f}"
                f"{oracle:>14s}{worst[oracle][0]:7.2f}{worst[oracle][1]:7.2f}{abc_cell:>14s}"
            )
            met["selected"] += meets_target(sel)
            met["oracle"] += meets_target(worst[oracle])
            out.setdefault(kind, {})[mat] = {
                "picks": [p["model"] for p in picks],
                "selected_worst": sel,
                "oracle": oracle,
                "oracle_worst": worst[oracle],
                "cross_validation_s": spent,
            }
        spent_all = [t for v in out.get(kind, {}).values() for t in v["cross_validation_s"]]
        print(
            f"  held-out fits per table: {min(spent_all):.1f}-{max(spent_all):.1f} s "
            f"(all models, every capture held out once)"
        )
        print(
            f"  mean <= 1 and max <= 2 at every draw: selected on {met['selected']} of "
            f"{len(materials)}, oracle on {met['oracle']} of {len(materials)}; "
            "(picks): the oracle's model picked on k of the draws"
        )
    return out


def _material(row: dict[str, Any]) -> Material:
    params = {k: np.asarray(v) if isinstance(v, list) else v for k, v in row["params"].items()}
    return Material(get_model(row["model"]), params, channels=row.get("channels", "model_rgb"))


def spread_report(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per geometry of every table: Eq. SEL.2 over the :data:`SPREAD_MODELS` best-ranked
    models, and the chosen model's ΔE00 against the truth; printed binned by the spread."""
    spread, error = [], []
    for kind in dict.fromkeys(r["truth"] for r in rows):
        for mat in dict.fromkeys(r["material"] for r in rows if r["truth"] == kind):
            rs = [r for r in rows if (r["truth"], r["material"]) == (kind, mat)]
            for seed in sorted({r["noise_seed"] for r in rs}):
                top = _ranked([r for r in rs if r["noise_seed"] == seed])[:SPREAD_MODELS]
                sp = prediction_spread([_material(r) for r in top], top[0]["geometries"])
                spread += sp["dE00"]
                error += top[0]["dE00"]
    sp, er = np.asarray(spread), np.asarray(error)
    print(f"\nEq. SEL.2: spread of the {SPREAD_MODELS} best-ranked models' predictions against")
    print("the chosen model's ΔE00 (truth), per geometry of every table and draw")
    print(f"{'spread':>12s}{'n':>6s}{'error mean':>12s}{'max':>7s}{'error > 2':>11s}")
    out = {}
    for lo, hi in ((0.0, 1.0), (1.0, 2.0), (2.0, np.inf)):
        sel = (sp >= lo) & (sp < hi)
        if sel.any():
            key = f"{lo:g}-{hi:g}"
            out[key] = {
                "n": int(sel.sum()),
                "mean": float(er[sel].mean()),
                "max": float(er[sel].max()),
                "above_2": float(np.mean(er[sel] > 2.0)),
            }
            v = out[key]
            print(f"{key:>12s}{v['n']:6d}{v['mean']:12.2f}{v['max']:7.2f}{v['above_2']:11.0%}")
    return out


if __name__ == "__main__":
    doc = json.loads(Path(sys.argv[1]).read_text(encoding="utf-8"))
    selection_report(doc["rows"])
    spread_report(doc["rows"])
