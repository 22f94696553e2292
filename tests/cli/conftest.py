"""Helpers shared by the `gonio color` CLI tests (tests/cli/test_color*_cli.py)."""

from __future__ import annotations

import json
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "instrument"


def _json(res, code: int = 0) -> dict:
    """The JSON of a run that exited with ``code`` (1: a comparison that is not a PASS)."""
    assert res.exit_code == code, res.output
    return json.loads(res.stdout)
