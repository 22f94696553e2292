"""The sample table: one type for BRDF samples from every source.

Columns (CSV interchange format; extra columns are allowed and kept)
--------------------------------------------------------------------
=================  ======  ===================================================================
column             unit    meaning
=================  ======  ===================================================================
wi_x, wi_y, wi_z   --      unit vector toward the light, local frame (z = normal)
wo_x, wo_y, wo_z   --      unit vector toward the viewer, local frame
theta_i            deg     in-plane incidence angle (>= 0)
theta_r            deg     signed in-plane reflection angle (mirror: theta_r = theta_i)
theta_l            deg     what a capture is keyed by (:meth:`SampleTable.theta_l_kind`): the
                           lamp angle thetaL of a rig capture, or the incidence theta_i of a
                           goniometer sweep (MERL, GCMS); empty when there is none
R, G, B            1/sr    fr per channel (see ``meta["channels"]`` for what R, G, B mean)
weight             --      optional per-sample weight (e.g. 1 / standard error^2)
valid              0/1     validity mask; invalid rows are kept but never fitted
=================  ======  ===================================================================

Metadata (source, units, the rig or file it came from, channel meaning) travels in a sidecar
``<file>.meta.json`` for CSV, in the schema metadata for Parquet, and in a ``__meta__`` entry
for NPZ. Reading validates: non-unit vectors, directions below the horizon and NaN/inf fr raise
:class:`~gonio.errors.SampleTableError` naming the file, the row and the column. Negative fr
(dark-subtracted noise, instrument exports) is kept, with one warning that counts it: M1, RMSE
and Err use it, M2 and cbrt leave those samples out (:class:`gonio.metrics.Target`).

The standard geometries (:func:`in_plane_sweeps`, :func:`capture_geometry`) live in
:mod:`gonio.geometry`, the file format (the columns, units and channel spaces, and
:func:`read_table`) in :mod:`gonio.table_format`; both are importable from here.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .atomic import atomic_write, json_default, transaction
from .directions import in_plane_angles, in_plane_vectors
from .errors import SampleTableError
from .geometry import PAPER_RETRO_PHI_L as PAPER_RETRO_PHI_L  # re-exported
from .geometry import PAPER_THETA_L, capture_geometry, in_plane_sweeps
from .limits import sweep_rows
from .table_csv import write_csv
from .table_format import (
    ANGLE_COLUMNS,
    CHANNEL_SPACES,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    RGB_COLUMNS,
    TABLE_SUFFIXES,
    _default_meta,
    _from_columns,
    meta_path,
    read_table,
)

__all__ = [
    "CHANNEL_SPACES",
    "PAPER_THETA_L",
    "REQUIRED_COLUMNS",
    "TABLE_SUFFIXES",
    "SampleTable",
    "capture_geometry",
    "in_plane_sweeps",
    "read_table",
    "sweep_rows",
    "table_digest",
]

UNIT_TOLERANCE = 1e-3
HORIZON_TOLERANCE = 1e-6
SWEEP_TOLERANCE = 0.5  # deg: theta_l this close to theta_i on every row keys a sweep

log = logging.getLogger("gonio")


@dataclass
class SampleTable:
    """In-plane or full BRDF samples with their geometry, values, weights, mask and metadata.

    Build one with :meth:`from_vectors` or :meth:`from_in_plane`; read one with
    :func:`read_table`. Arrays are float64 numpy arrays of length ``N`` (``(N, 3)`` for
    vectors and ``rgb``).
    """

    wi: NDArray[np.float64]
    wo: NDArray[np.float64]
    rgb: NDArray[np.float64]
    theta_i: NDArray[np.float64]
    theta_r: NDArray[np.float64]
    theta_l: NDArray[np.float64]
    weight: NDArray[np.float64] | None = None
    valid: NDArray[np.bool_] | None = None
    extra: dict[str, NDArray[Any]] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_vectors(
        cls,
        wi: ArrayLike,
        wo: ArrayLike,
        rgb: ArrayLike,
        *,
        theta_l: ArrayLike | float | None = None,
        weight: ArrayLike | None = None,
        valid: ArrayLike | None = None,
        extra: Mapping[str, ArrayLike] | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> SampleTable:
        """Table from direction vectors (``(N, 3)``, local frame) and fr values ``(N, 3)``."""
        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
        rgb = np.atleast_2d(np.asarray(rgb, dtype=np.float64))
        if not (wi.shape == wo.shape == rgb.shape and wi.ndim == 2 and wi.shape[1] == 3):
            raise SampleTableError(
                f"wi, wo and rgb must each be (N, 3) with the same N, got {wi.shape}, "
                f"{wo.shape} and {rgb.shape}"
            )
        n = wi.shape[0]
        theta_i, theta_r = in_plane_angles(wi, wo)
        return cls(
            wi=wi,
            wo=wo,
            rgb=rgb,
            theta_i=theta_i,
            theta_r=theta_r,
            theta_l=_column(theta_l, n, np.nan),
            weight=None if weight is None else _column(weight, n, 1.0),
            valid=None if valid is None else np.asarray(valid, dtype=bool).reshape(n),
            extra={k: np.asarray(v) for k, v in (extra or {}).items()},
            meta=_default_meta(meta),
        ).checked()

    @classmethod
    def from_in_plane(
        cls,
        theta_i_deg: ArrayLike,
        theta_r_deg: ArrayLike,
        rgb: ArrayLike,
        **kwargs: Any,
    ) -> SampleTable:
        """Table from in-plane angles in degrees (see :mod:`gonio.directions`)."""
        ti, tr = np.ravel(theta_i_deg), np.ravel(theta_r_deg)
        if ti.size != tr.size:
            raise SampleTableError(f"{ti.size} theta_i but {tr.size} theta_r: one pair per row")
        wi, wo = in_plane_vectors(ti, tr)
        return cls.from_vectors(wi, wo, rgb, **kwargs)

    @classmethod
    def from_function(
        cls,
        wi: ArrayLike,
        wo: ArrayLike,
        fr: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
        **kwargs: Any,
    ) -> SampleTable:
        """Table of a BRDF function ``fr(wi, wo) -> (N, 3)`` sampled at the given directions."""
        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
        return cls.from_vectors(wi, wo, fr(wi, wo), **kwargs)

    # ------------------------------------------------------------------ basic properties
    def __len__(self) -> int:
        return int(self.wi.shape[0])

    @property
    def mask(self) -> NDArray[np.bool_]:
        """Boolean mask of the rows that may be fitted (valid and, if given, weight > 0)."""
        m = np.ones(len(self), dtype=bool) if self.valid is None else self.valid.copy()
        if self.weight is not None:
            m &= self.weight > 0
        return m

    @property
    def cos_i(self) -> NDArray[np.float64]:
        """cos(theta_i) = wi_z."""
        return self.wi[:, 2]

    @property
    def channels(self) -> str:
        """What R, G, B mean: one of :data:`CHANNEL_SPACES`."""
        return str(self.meta.get("channels", "model_rgb"))

    def theta_l_values(self) -> list[float]:
        """The distinct capture illumination directions present (degrees, NaN excluded)."""
        vals = self.theta_l[np.isfinite(self.theta_l)]
        return sorted({float(v) for v in np.round(vals, 6)})

    def theta_l_kind(self) -> str:
        """What the ``theta_l`` column holds, told from the data.

        ``"sweep"``: every row's ``theta_l`` equals its ``theta_i`` (within
        :data:`SWEEP_TOLERANCE` degrees): a goniometer sweep keyed by its fixed incidence
        (MERL, GCMS, :func:`in_plane_sweeps`; ``0, 20, 30, 40``). ``"lamp"``: the lamp angle
        thetaL of a rig capture, seen from the camera (``0, -20, -30, -40``), while theta_i
        varies along the cylinder. ``"none"``: no row has a ``theta_l``.
        """
        has = np.isfinite(self.theta_l)
        if not has.any():
            return "none"
        same = np.abs(self.theta_l[has] - self.theta_i[has]) <= SWEEP_TOLERANCE
        return "sweep" if bool(same.all()) else "lamp"

    # ------------------------------------------------------------------ selection
    def select(self, rows: NDArray[np.bool_] | NDArray[np.intp]) -> SampleTable:
        """A new table with only the given rows (boolean mask or integer indices)."""
        rows = np.asarray(rows)
        if rows.dtype == bool and rows.shape != (len(self),):
            raise SampleTableError(f"select: a mask of {rows.shape} for {len(self)} rows")
        if (
            rows.dtype != bool
            and rows.size
            and not -len(self) <= rows.min() <= rows.max() < len(self)
        ):
            raise SampleTableError(f"select: row indices outside 0..{len(self) - 1}")
        return SampleTable(
            wi=self.wi[rows],
            wo=self.wo[rows],
            rgb=self.rgb[rows],
            theta_i=self.theta_i[rows],
            theta_r=self.theta_r[rows],
            theta_l=self.theta_l[rows],
            weight=None if self.weight is None else self.weight[rows],
            valid=None if self.valid is None else self.valid[rows],
            extra={k: v[rows] for k, v in self.extra.items()},
            meta=dict(self.meta),
        )

    def valid_only(self) -> SampleTable:
        """Only the rows of :attr:`mask`."""
        return self.select(self.mask)

    def subset_theta_l(self, theta_l: Iterable[float], tolerance: float = 0.5) -> SampleTable:
        """Rows whose capture direction ``theta_l`` is one of the given values (degrees).

        On rig tables ``theta_l`` is the lamp angle (``0, -20, -30, -40`` for the paper's
        captures); on MERL and goniospectrophotometer tables it is the incidence of a sweep
        (``0, 20, 30, 40``). Every wanted value must match rows (within ``tolerance``):
        :class:`SampleTableError` names the values the table has, rather than fitting part of
        the subset silently.
        """
        if isinstance(theta_l, str):
            raise SampleTableError(f"subset theta_l {theta_l!r}: give numbers, e.g. [0, -20]")
        wanted = [float(t) for t in theta_l]
        keep = np.zeros(len(self), dtype=bool)
        unmatched = []
        for t in wanted:
            hit = np.abs(self.theta_l - t) <= tolerance
            if not hit.any():
                unmatched.append(t)
            keep |= hit
        if unmatched:
            have = ", ".join(f"{v:g}" for v in self.theta_l_values()) or "none"
            raise SampleTableError(
                f"subset theta_l {', '.join(f'{t:g}' for t in wanted)}: no samples at theta_l "
                f"{', '.join(f'{t:g}' for t in unmatched)}; the table has theta_l {have}"
            )
        sub = self.select(keep)
        sub.meta["subset_theta_l"] = wanted
        return sub

    @staticmethod
    def concat(tables: Sequence[SampleTable]) -> SampleTable:
        """Stack tables row-wise (metadata from the first; extra columns kept where shared).
        Their channels must mean the same: same space, characterisation and white."""
        if not tables:
            raise SampleTableError("cannot concatenate an empty list of tables")
        first = _colour_key(tables[0])
        for k, t in enumerate(tables[1:], 2):
            if _colour_key(t) != first:
                raise SampleTableError(
                    f"concat: table {k}'s channels ({t.channels}, with its characterisation / "
                    f"white) do not mean table 1's ({tables[0].channels}); convert them first"
                )
        keys = set.intersection(*(set(t.extra) for t in tables)) if tables else set()

        def cat(get: Callable[[SampleTable], Any]) -> Any:
            return np.concatenate([get(t) for t in tables])

        any_w = any(t.weight is not None for t in tables)
        any_v = any(t.valid is not None for t in tables)
        return SampleTable(
            wi=cat(lambda t: t.wi),
            wo=cat(lambda t: t.wo),
            rgb=cat(lambda t: t.rgb),
            theta_i=cat(lambda t: t.theta_i),
            theta_r=cat(lambda t: t.theta_r),
            theta_l=cat(lambda t: t.theta_l),
            weight=cat(lambda t: t.weight if t.weight is not None else np.ones(len(t)))
            if any_w
            else None,
            valid=cat(lambda t: t.valid if t.valid is not None else np.ones(len(t), bool))
            if any_v
            else None,
            extra={k: cat(lambda t, k=k: t.extra[k]) for k in sorted(keys)},
            meta=dict(tables[0].meta),
        )

    def color_meta(self) -> dict[str, Any]:
        """What the channels mean in colour, for a fitted material's provenance: the camera's
        ``characterisation`` (camera RGB -> XYZ) and the ``white_xyz`` of XYZ channels, where
        present (:func:`gonio.color.colorimetry.color_space` reads them there)."""
        return {k: self.meta[k] for k in ("characterisation", "white_xyz") if k in self.meta}

    def with_rgb(self, rgb: ArrayLike, **meta: Any) -> SampleTable:
        """Same geometry and columns, new fr values (e.g. a model's prediction)."""
        out, rgb = self.select(np.arange(len(self))), np.asarray(rgb, dtype=np.float64)
        if rgb.size != 3 * len(self):
            raise SampleTableError(f"with_rgb: {rgb.shape} values for {len(self)} rows x 3")
        out.rgb = rgb.reshape(len(self), 3)
        out.meta.update(meta)
        return out

    # ------------------------------------------------------------------ validation
    def checked(self, origin: str = "table") -> SampleTable:
        """Validate shapes and values; return ``self`` or raise :class:`SampleTableError`."""
        n = len(self)
        for name, arr, shape in (("wo", self.wo, (n, 3)), ("rgb", self.rgb, (n, 3))):
            if arr.shape != shape:
                raise SampleTableError(f"{origin}: {name} has shape {arr.shape}, expected {shape}")
        if self.wi.ndim != 2 or self.wi.shape[1] != 3:
            raise SampleTableError(f"{origin}: wi has shape {self.wi.shape}, expected (N, 3)")
        for name, vec in (("wi", self.wi), ("wo", self.wo)):
            _first_bad(origin, f"{name}_x..{name}_z", ~np.isfinite(vec).all(axis=1), "is NaN/inf")
            length = np.linalg.norm(vec, axis=1)
            _first_bad(
                origin,
                f"{name}_x..{name}_z",
                np.abs(length - 1.0) > UNIT_TOLERANCE,
                "is not a unit vector",
                lambda i, length=length: f"(length {length[i]:.6g})",
            )
            _first_bad(
                origin,
                f"{name}_z",
                vec[:, 2] < -HORIZON_TOLERANCE,
                "is below the horizon",
                lambda i, name=name, vec=vec: f"({name}_z = {vec[i, 2]:.6g})",
            )
        rows = self.mask
        for c, col in enumerate(RGB_COLUMNS):
            v = self.rgb[:, c]
            _first_bad(origin, col, rows & ~np.isfinite(v), "is NaN/inf")
        warn_negative(origin, self.rgb[rows], "fr")
        if self.weight is not None:
            w = self.weight
            _first_bad(origin, "weight", ~np.isfinite(w) | (w < 0), "must be finite and >= 0")
        return self

    # ------------------------------------------------------------------ IO
    def columns(self) -> dict[str, NDArray[Any]]:
        """All columns by name, in interchange order (required, optional, extra)."""
        cols: dict[str, NDArray[Any]] = {}
        for k, name in enumerate(("wi_x", "wi_y", "wi_z")):
            cols[name] = self.wi[:, k]
        for k, name in enumerate(("wo_x", "wo_y", "wo_z")):
            cols[name] = self.wo[:, k]
        cols["theta_i"] = self.theta_i
        cols["theta_r"] = self.theta_r
        cols["theta_l"] = self.theta_l
        for k, name in enumerate(RGB_COLUMNS):
            cols[name] = self.rgb[:, k]
        if self.weight is not None:
            cols["weight"] = self.weight
        if self.valid is not None:
            cols["valid"] = self.valid.astype(np.int8)
        cols.update(self.extra)
        return cols

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write by suffix: ``.csv`` (+ ``.meta.json`` sidecar), ``.parquet`` or ``.npz``.

        Writing is atomic: a temporary file is renamed into place, so a failure leaves no
        half-written table.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix in (".csv", ".parquet", ".npz"):
            self._check_readable(path)
        if suffix == ".csv":
            with transaction():  # the table and its sidecar together, or neither
                with atomic_write(path, "w", newline="") as fh:
                    write_csv(fh, self.columns())
                with atomic_write(meta_path(path), "w") as fh:
                    json.dump(self.meta, fh, indent=2, default=json_default)
        elif suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            tbl = pa.table({k: np.asarray(v) for k, v in self.columns().items()})
            tbl = tbl.replace_schema_metadata(
                {b"gonio": json.dumps(self.meta, default=json_default).encode()}
            )
            with atomic_write(path, "wb") as fh:
                pq.write_table(tbl, fh)
        elif suffix == ".npz":
            arrays = {k: np.asarray(v) for k, v in self.columns().items()}
            arrays["__meta__"] = np.array(json.dumps(self.meta, default=json_default))
            with atomic_write(path, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        else:
            raise SampleTableError(f"{path}: unknown table format {suffix!r} (.csv .parquet .npz)")
        return path

    def _check_readable(self, path: Path) -> None:
        """Refuse to write what :func:`read_table` would refuse (checked on the columns)."""
        cols = self.columns()  # shapes and values: _from_columns below
        if path.suffix.lower() == ".csv":  # an empty cell is only allowed in the angles
            for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
                if name in cols and name not in ANGLE_COLUMNS:
                    _first_bad(str(path), name, np.isnan(cols[name]), "is NaN (cannot be written)")
        try:
            json.dumps(self.meta, default=json_default, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise SampleTableError(f"{path}: metadata cannot be written as JSON: {exc}") from None
        _from_columns(cols, dict(self.meta), str(path))


# ---------------------------------------------------------------------- helpers
def _column(value: ArrayLike | float | None, n: int, fill: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(n, fill)
    arr = np.asarray(value, dtype=np.float64)
    return np.full(n, float(arr)) if arr.ndim == 0 else arr.reshape(n)


def warn_negative(origin: str, values: NDArray[np.float64], what: str) -> int:
    """Log one warning counting the negative ``values``; returns the count."""
    negative = values < 0
    count = int(negative.sum())
    if count:
        log.warning(
            "%s: %d negative %s value(s) (min %.3g) kept: M1, RMSE and Err use them, "
            "M2 and cbrt leave those samples out",
            origin,
            count,
            what,
            float(values[negative].min()),
        )
    return count


def table_digest(table: SampleTable) -> str:
    """A digest of a sample table's numbers (geometry, values, mask, weights), not its file."""
    h = hashlib.sha256()
    for a in (table.wi, table.wo, table.rgb, table.theta_l, table.mask):
        h.update(np.ascontiguousarray(a).tobytes())
    if table.weight is not None:
        h.update(np.ascontiguousarray(table.weight).tobytes())
    return h.hexdigest()[:16]


def _colour_key(t: SampleTable) -> str:
    """What a table's channels mean (space, characterisation, white), comparable as text."""
    meta = [t.channels, t.color_meta()]
    return json.dumps(meta, sort_keys=True, default=lambda a: np.asarray(a).tolist())


def _first_bad(
    origin: str,
    column: str,
    bad: NDArray[np.bool_],
    what: str,
    detail: Callable[[int], str] | None = None,
) -> None:
    if bad.any():
        i = int(np.argmax(bad))
        extra = f" {detail(i)}" if detail else ""
        count = int(bad.sum())
        more = f"; {count - 1} more row(s) like it" if count > 1 else ""
        raise SampleTableError(f"{origin}: row {i + 1}, column {column} {what}{extra}{more}")
