"""Where a benchmark's JSON goes: ``benchmarks/results/<name>.json`` (gitignored)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results"


def write_result(name: str, data: Any, default: Any = None) -> Path:
    """Write ``data`` as ``results/<name>.json`` (indented, one trailing newline) and say so;
    ``default``: ``json.dumps``'s, for values it cannot serialise (numpy scalars)."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=2, default=default) + "\n")
    print(f"wrote {path}")
    return path
