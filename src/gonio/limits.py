"""Work-size limits: estimate a job's size before starting it and refuse it beyond the budget.

Two documented limits (see ``docs/limits.md``), each overridable by an environment variable:

* ``GONIO_MAX_SAMPLES`` (default 5,000,000): rows of a table that gonio generates
  (``gonio sample``, ``gonio merl --in-plane``).
* ``GONIO_MEMORY_MB`` (default 4096): the estimated memory of one command's main arrays
  (``gonio simulate`` images, ``gonio fit`` population x samples, generated tables).
* ``GONIO_MAX_RENDER_SAMPLES`` (default 2^32): pixels x samples per pixel of one rendered
  tile (``gonio render``, report and study renders; 2048^2 px at 1024 spp, about half an hour
  on 2 cores).

The estimates are simple (bytes per element times elements, before any array is made); a
refusal is one :class:`~gonio.errors.GonioError` naming the option, the value and the limit.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

from .errors import GonioError, SampleTableError

__all__ = [
    "DEFAULT_MAX_RENDER_SAMPLES",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_MEMORY_MB",
    "THETA_L_MAX",
    "check_capture",
    "check_memory",
    "check_render",
    "check_samples",
    "max_samples",
    "memory_budget_mb",
    "sweep_rows",
]

DEFAULT_MAX_SAMPLES = 5_000_000
DEFAULT_MEMORY_MB = 4096
DEFAULT_MAX_RENDER_SAMPLES = 2**32
#: |theta_l| bound of a capture (deg): past 90 the lamp is behind the axis plane, lighting the
#: limb the camera sees (the 105 deg lamp-camera angle of 45as-15); the rig file's too
THETA_L_MAX = 135.0
TABLE_BYTES_PER_ROW = 400  # geometry + angles + RGB + evaluation temporaries (float64)
CAPTURE_BYTES_PER_POINT = 800  # the same, plus the cylinder points before the horizon cut


def _env_number(name: str, default: float) -> float:
    text = os.environ.get(name)
    if text is None or text.strip() == "":
        return default
    try:
        value = float(text)
    except ValueError:
        raise GonioError(f"environment {name}={text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise GonioError(f"environment {name}={text!r} must be a positive number")
    return value


def max_samples() -> int:
    """The sample limit (``GONIO_MAX_SAMPLES`` or :data:`DEFAULT_MAX_SAMPLES`)."""
    return int(_env_number("GONIO_MAX_SAMPLES", DEFAULT_MAX_SAMPLES))


def memory_budget_mb() -> float:
    """The memory budget in MB (``GONIO_MEMORY_MB`` or :data:`DEFAULT_MEMORY_MB`)."""
    return _env_number("GONIO_MEMORY_MB", DEFAULT_MEMORY_MB)


def check_samples(what: str, n: float) -> None:
    """Refuse ``n`` samples (rows, or rows x population) beyond :func:`max_samples`."""
    limit = max_samples()
    if not math.isfinite(n) or n > limit:
        raise GonioError(
            f"{what}: {n:.3g} samples exceed the limit of {limit:,} "
            "(set GONIO_MAX_SAMPLES to raise it; see docs/limits.md)"
        )


def check_memory(what: str, n_bytes: float) -> None:
    """Refuse a job whose estimated memory ``n_bytes`` exceeds :func:`memory_budget_mb`."""
    budget = memory_budget_mb()
    if not math.isfinite(n_bytes) or n_bytes > budget * 2**20:
        raise GonioError(
            f"{what}: needs about {n_bytes / 2**30:.3g} GB, over the memory budget of "
            f"{budget:g} MB (set GONIO_MEMORY_MB to raise it; see docs/limits.md)"
        )


def check_render(size: int, spp: int) -> None:
    """Refuse a ``size`` x ``size`` tile at ``spp`` samples per pixel beyond
    ``GONIO_MAX_RENDER_SAMPLES`` (default :data:`DEFAULT_MAX_RENDER_SAMPLES`)."""
    limit = _env_number("GONIO_MAX_RENDER_SAMPLES", DEFAULT_MAX_RENDER_SAMPLES)
    n = float(size) * size * spp
    if n > limit:
        raise GonioError(
            f"--size {size} --spp {spp}: {n:.3g} samples per tile exceed the limit of "
            f"{limit:.3g} (lower --size or --spp, or set GONIO_MAX_RENDER_SAMPLES; "
            "see docs/limits.md)"
        )


# ---------------------------------------------------------------------- generated tables
def sweep_rows(
    theta_i: Sequence[float], *, retro: bool = True, step: float = 0.5, max_angle: float = 89.0
) -> int:
    """Validate the options of :func:`gonio.samples.in_plane_sweeps` and return its row
    count; refuse a count beyond the sample limit or the memory budget before any array is
    made."""
    if not math.isfinite(step) or step <= 0:
        raise SampleTableError(f"step must be a finite number > 0 degrees, got {step}")
    for t in theta_i:
        if not 0.0 <= t < 90.0:
            raise SampleTableError(f"theta_i {t} is outside [0, 90) degrees")
    # the lengths np.arange gives below: ceil((stop - start) / step)
    per_sweep = max(0, math.ceil(((max_angle + 1e-9) - (-max_angle)) / step))
    per_retro = max(0, math.ceil(((max_angle + 1e-9) - 0.0) / step))
    rows = len(theta_i) * per_sweep + (per_retro if retro else 0)
    check_samples(f"in-plane sweeps with step {step:g} deg", rows)
    check_memory(f"in-plane sweeps with step {step:g} deg", rows * TABLE_BYTES_PER_ROW)
    return rows


def check_capture(theta_l: Sequence[float], points: int) -> None:
    """Validate the options of :func:`gonio.samples.capture_geometry` (at most
    ``len(theta_l) * points`` rows) against the limits before any array is made."""
    if isinstance(points, bool) or int(points) != points or points < 1:
        raise SampleTableError(f"points must be a positive integer, got {points}")
    for t in theta_l:
        if not -THETA_L_MAX < t < THETA_L_MAX:
            raise SampleTableError(
                f"theta_l {t} is outside (-{THETA_L_MAX:g}, {THETA_L_MAX:g}) degrees"
            )
    what = f"{len(theta_l)} capture(s) x {points} points"
    check_samples(what, len(theta_l) * points)
    check_memory(what, len(theta_l) * points * CAPTURE_BYTES_PER_POINT)
