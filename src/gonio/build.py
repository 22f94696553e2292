"""Which gonio made a cached result: a digest of the package's own source files.

``__version__`` stays the same between releases, so a study folder resumed after gonio's code
changed could reuse data and fits made by the older code without a word. The study records
:func:`build_digest` with every cached table and result and says when it reuses ones made by
another build (:mod:`gonio.study.data`, :mod:`gonio.study.batch`).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

__all__ = ["build_digest", "source_digest"]


@functools.cache
def build_digest() -> str:
    """:func:`source_digest` of the installed gonio package (computed once per process)."""
    return source_digest(Path(__file__).resolve().parent)


def source_digest(root: Path) -> str:
    """A 12-hex-digit SHA-256 over the relative paths and bytes of the ``.py`` files under
    ``root`` (sorted): equal for the same code wherever it lies, different after any edit."""
    h = hashlib.sha256()
    for path in sorted(Path(root).rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:12]
