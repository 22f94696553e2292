"""Pass/fail of a multi-angle comparison: ``--tolerance`` limits, the per-geometry pass and the
verdict (PASS / FAIL / INCOMPLETE) that ``gonio color --reference`` gives (docs/color.md)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import GonioError
from .geometry import parse_geometries

__all__ = ["judge", "parse_tolerance", "parse_weights", "tolerance_text", "verdict", "weights_text"]

#: the quantities a limit can be set on (|ΔE00|, |ΔL*|, |ΔC*ab|, |ΔH*ab|)
QUANTITIES = ("dE00", "dL", "dC", "dH")
DEFAULT = {"dE00": 1.0}
#: ΔE00's parametric factors kL:kC:kH at the reference conditions (CIE 142-2001)
REFERENCE_WEIGHTS = (1.0, 1.0, 1.0)


def parse_weights(text: str | None) -> tuple[float, float, float]:
    """``"2:1:1"`` -> ``(kL, kC, kH)`` for ΔE00 (:func:`gonio.color.delta_e00`); ``None`` ->
    1:1:1. Three finite numbers > 0, separated by ``:``."""
    if text is None:
        return REFERENCE_WEIGHTS
    parts = text.split(":")
    try:
        k = tuple(float(p) for p in parts)
    except ValueError:
        k = ()
    if len(k) != 3 or not all(math.isfinite(v) and v > 0.0 for v in k):
        raise GonioError(
            f"--de00-weights {text!r}: give kL:kC:kH, three numbers > 0 (1:1:1, the reference "
            "conditions; 2:1:1 for textiles and effect coatings)"
        )
    return k  # type: ignore[return-value]


def weights_text(weights: tuple[float, float, float]) -> str:
    """``(2, 1, 1)`` -> ``"2:1:1"`` (each number as its shortest exact text)."""
    return ":".join(_num(v) for v in weights)


def _num(v: float) -> str:
    text = repr(float(v))
    return text[:-2] if text.endswith(".0") else text


def parse_tolerance(text: str | None, geos: Sequence[Any] = ()) -> dict[str, Any]:
    """``"1.0"`` (ΔE00) or ``"dE00=1,dL=0.8,dC=0.6,dH=0.5"`` -> limits per quantity; with
    per-geometry limits after ``;``: ``"dE00=1; 45as15:dE00=2,dL=1.5"`` (key ``"by_geometry"``,
    each geometry's limits replacing the common ones it names). A per-geometry limit must name
    one of ``geos`` (the ``--geometry`` set), and no quantity or geometry may be given twice."""
    if text is None or not text.strip():
        return dict(DEFAULT)
    common, by_geo = text, []
    if ";" in text or ":" in text.split(",")[0]:
        parts = [p.strip() for p in text.split(";") if p.strip()]
        common = ",".join(p for p in parts if ":" not in p)
        by_geo = [p for p in parts if ":" in p]
    out: dict[str, Any] = _limits(common) if common else dict(DEFAULT)
    per: dict[str, dict[str, float]] = {}
    names = [g.name for g in geos]
    for part in by_geo:
        geo, _, lims = part.partition(":")
        try:
            (g,) = parse_geometries(geo.strip())
        except (GonioError, ValueError):
            raise GonioError(
                f"--tolerance: {geo.strip()!r} is not one geometry (e.g. 45as15)"
            ) from None
        if names and g.name not in names:
            raise GonioError(
                f"--tolerance: geometry {geo.strip()!r} is not in --geometry ({', '.join(names)})"
            )
        if g.name in per:
            raise GonioError(f"--tolerance: geometry {g.name} is given twice")
        per[g.name] = {**out, **_limits(lims, f" for {g.name}")}
    if per:
        out["by_geometry"] = per
    return out


def _limits(text: str, where: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for part in text.split(","):
        key, _, val = part.partition("=")
        if not val:
            key, val = "dE00", key
        key = key.strip()
        if key not in QUANTITIES:
            raise GonioError(f"--tolerance: unknown quantity {key!r} ({', '.join(QUANTITIES)})")
        if key in out:
            raise GonioError(f"--tolerance: {key} is given twice{where}")
        try:
            out[key] = float(val)
        except ValueError:
            raise GonioError(f"--tolerance: {val.strip()!r} is not a number") from None
        if not (out[key] > 0 and math.isfinite(out[key])):
            raise GonioError(f"--tolerance: {key} must be a finite number > 0 (not {val.strip()})")
    return out


def tolerance_text(limits: Mapping[str, Any]) -> str:
    """The limits as ``--tolerance`` reads them back: ``"dE00=1; 45as-15:dE00=2"`` (each
    number as its shortest exact text: ``1.2345678`` stays so)."""

    def one(lims: Mapping[str, Any]) -> str:
        return ",".join(f"{q}={_num(lims[q])}" for q in QUANTITIES if q in lims)

    per = limits.get("by_geometry", {})
    return "; ".join([one(limits), *(f"{g}:{one(v)}" for g, v in per.items())])


def judge(rows: list[dict[str, Any]], diff: Mapping[str, Any], limits: Mapping[str, Any]) -> None:
    """Each row gets ``dE00, dL, da, db, dC, dH`` (None where a side has no colour) and
    ``pass``: every limit of its geometry holds (None: not compared)."""
    for k, row in enumerate(rows):
        for key in ("dE00", "dL", "da", "db", "dC", "dH"):
            v = float(diff[key][k])
            row[key] = v if math.isfinite(v) else None
        if row["dE00"] is None:
            row["pass"] = None
        else:
            lims = limits.get("by_geometry", {}).get(row["name"], limits)
            row["pass"] = all(abs(row[q]) <= v for q, v in lims.items() if q != "by_geometry")


def verdict(
    summary: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], reference: Any, source: Any
) -> dict[str, Any]:
    """PASS when every geometry asked for was compared and is within tolerance; FAIL when one
    is outside; INCOMPLETE when none is outside but one side lacks a geometry (``missing``;
    ``missing_in_reference`` / ``missing_in_source``: the side without a colour there, from
    the :class:`MultiAngleColors` ``reference`` and ``source``)."""
    failed = any(r.get("pass") is False for r in rows)
    word = "FAIL" if failed else "INCOMPLETE" if summary["missing"] else "PASS"
    lacks = {
        side: [
            g.name
            for g, lab in zip(c.geometries, c.lab, strict=True)
            if not all(math.isfinite(float(v)) for v in lab)
        ]
        for side, c in (("missing_in_reference", reference), ("missing_in_source", source))
    }
    return {**summary, **lacks, "verdict": word, "pass": word == "PASS"}
