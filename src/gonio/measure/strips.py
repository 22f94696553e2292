"""Per-column sums over a strip of a photograph: steps 1-3 of :mod:`.extract` (Eq. 7's inputs).

:func:`_accumulate` passes over a strip's rows in chunks (threads; numpy releases the GIL)
and, for every image column on the cylinder, dark-subtracts, masks clipped pixels and
normalises each pixel by its own lamp distance (``x = (v - dark) (r / r0)^3``, the module doc
of :mod:`.extract`), summing values, squares and the geometry terms. The :class:`_Acc` it
returns gives the column means with their standard errors, the mean local ``wi`` / ``wo`` and
their out-of-plane footprint; :func:`gonio.measure.extract.measure_images` turns a sample's
and a white's into fr. Floor 4 (measure/), on :mod:`.cylinder`'s column geometry.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cylinder import ColumnGeometry
from .images import Image

CHUNK_ROWS = 96
THREADS = min(2, os.cpu_count() or 1)


@dataclass
class _Acc:
    """Per-column sums over a strip's rows of normalised values ``x = (v - dark) (r/r0)^3``."""

    rows: tuple[int, int]
    sum: np.ndarray  # (W, 3)
    sumsq: np.ndarray  # (W, 3)
    raw_g: np.ndarray  # (W,) dark-subtracted G, not normalised, over all unclipped pixels
    raw_count: np.ndarray  # (W,) (raw_* are for finding the cylinder)
    count: np.ndarray  # (W,)
    inv_r: np.ndarray  # (W,) sum of 1/r over used pixels
    dy_r: np.ndarray  # (W,) sum of (L_y - P_y)/r
    inv_d: np.ndarray  # (W,) sum of 1/|D|
    b_d: np.ndarray  # (W,) sum of b/|D|
    wiy2: np.ndarray  # (W,) sum of wi_y^2 = (dy/r)^2 (the row footprint, see footprint())
    woy2: np.ndarray  # (W,) sum of wo_y^2 = (b/|D|)^2
    mask: np.ndarray  # (rows, W) used pixels
    clip: np.ndarray  # (rows, W) clipped pixels
    clipped: int

    @property
    def raw_mean_g(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.raw_g / self.raw_count

    def mean_se(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.count[:, None].astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self.sum / n
            var = np.maximum(self.sumsq - self.sum * mean, 0.0) / np.maximum(n - 1, 1)
            return mean, np.sqrt(var / n)

    def footprint(self) -> tuple[np.ndarray, np.ndarray]:
        """Standard deviation over the column's used pixels of ``wi_y`` and ``wo_y`` (the
        out-of-plane components, which change from row to row), ``(W,)`` each."""
        n = np.maximum(self.count, 1).astype(np.float64)
        var_i = self.wiy2 / n - (self.dy_r / n) ** 2
        var_o = self.woy2 / n - (self.b_d / n) ** 2
        return np.sqrt(np.maximum(var_i, 0.0)), np.sqrt(np.maximum(var_o, 0.0))

    def mean_vectors(self, geom: ColumnGeometry) -> tuple[np.ndarray, np.ndarray]:
        """Mask-weighted mean local ``wi``, ``wo`` per column, renormalised, ``(W, 3)``."""
        e, c = geom.tangent_light, geom.normal_light
        wi = np.stack([e * self.inv_r, self.dy_r, c * self.inv_r], axis=-1)
        tx = -(geom.nz * geom.a + geom.nx)
        tz = -(geom.nx * geom.a - geom.nz)
        wo = np.stack([tx * self.inv_d, -self.b_d, tz * self.inv_d], axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            wi = wi / np.linalg.norm(wi, axis=1, keepdims=True)
            wo = wo / np.linalg.norm(wo, axis=1, keepdims=True)
        return np.nan_to_num(wi, nan=0.0), np.nan_to_num(wo, nan=0.0)


def _accumulate(
    img: Image,
    dark: Image | None,
    rows: tuple[int, int],
    geom: ColumnGeometry,
    r_ref: float,
    margin: float,
) -> _Acc:
    """Chunked pass over a strip: dark subtraction, clip mask, geometry normalisation, sums."""
    w = img.shape[1]
    z3 = np.zeros((w, 3))
    acc = _Acc(
        rows=rows,
        sum=z3.copy(),
        sumsq=z3.copy(),
        raw_g=np.zeros(w),
        raw_count=np.zeros(w, np.int64),
        count=np.zeros(w, np.int64),
        inv_r=np.zeros(w),
        dy_r=np.zeros(w),
        inv_d=np.zeros(w),
        b_d=np.zeros(w),
        wiy2=np.zeros(w),
        woy2=np.zeros(w),
        mask=np.zeros((rows[1] - rows[0], w), bool),
        clip=np.zeros((rows[1] - rows[0], w), bool),
        clipped=0,
    )
    level = None if img.saturation is None else img.saturation * (1.0 - margin)
    f32 = np.float32
    hit_idx = np.nonzero(geom.hit)[0]
    lo, hi = (int(hit_idx[0]), int(hit_idx[-1]) + 1) if hit_idx.size else (0, 0)
    cols = slice(lo, hi)  # the heavy work only where the cylinder is
    hsq = (geom.horizontal_light_sq[cols] / r_ref**2).astype(f32)
    s = (geom.s[cols] / r_ref).astype(f32)
    ly, cy = f32(geom.light[1] / r_ref), f32(geom.camera.position[1] / r_ref)
    a2 = (geom.a[cols] ** 2).astype(f32)

    def chunk(r0: int) -> dict[str, Any]:
        r1 = min(r0 + CHUNK_ROWS, rows[1])
        k0, k1 = r0 - rows[0], r1 - rows[0]
        g = img.data[r0:r1, :, 1].astype(f32)  # whole width, G only: finding the cylinder
        if dark is not None:
            g -= dark.data[r0:r1, :, 1]
        raw = img.data[r0:r1, cols]
        x = raw.astype(f32)
        if level is not None:
            clip = (raw[..., 0] >= level) | (raw[..., 1] >= level) | (raw[..., 2] >= level)
            g_ok = img.data[r0:r1, :, 1] < level
        else:
            clip = ~np.isfinite(x).all(axis=2)
            x[clip] = 0.0
            g_ok = np.isfinite(g)
        if dark is not None:
            np.subtract(x, dark.data[r0:r1, cols], out=x, casting="unsafe")
        m = ~clip
        acc.clip[k0:k1, cols] = clip
        acc.mask[k0:k1, cols] = m
        b = geom.b[r0:r1].astype(f32)[:, None]
        dy = ly - (cy + b * s[None, :])  # in units of r_ref
        r2 = hsq[None, :] + dy * dy
        r = np.sqrt(r2)
        mf = m.astype(f32)
        x *= (mf * r2 * r)[..., None]  # x (r / r_ref)^3 on the used pixels, 0 elsewhere
        out = {"sum": x.sum(axis=0)}
        np.multiply(x, x, out=x)
        inv_r = mf / r
        inv_d = mf / np.sqrt(a2[None, :] + b * b + 1.0)
        out.update(
            sumsq=x.sum(axis=0),
            count=m.sum(axis=0),
            inv_r=inv_r.sum(axis=0),
            dy_r=(inv_r * dy).sum(axis=0),
            inv_d=inv_d.sum(axis=0),
            b_d=(inv_d * b).sum(axis=0),
            wiy2=(inv_r * dy * (dy / r)).sum(axis=0),
            woy2=(inv_d * b * (inv_d * b)).sum(axis=0),
            raw_g=np.where(g_ok, g, f32(0)).sum(axis=0),
            raw_count=g_ok.sum(axis=0),
            clipped=int(clip.sum()),
        )
        return out

    starts = range(rows[0], rows[1], CHUNK_ROWS)
    with ThreadPoolExecutor(max_workers=THREADS) as pool:  # numpy releases the GIL
        parts = list(pool.map(chunk, starts))
    for part in parts:  # fixed order: bit-identical sums whatever the thread timing
        for key in ("sum", "sumsq", "count", "inv_r", "dy_r", "inv_d", "b_d", "wiy2", "woy2"):
            getattr(acc, key)[cols] += part[key]
        acc.raw_g += part["raw_g"]
        acc.raw_count += part["raw_count"]
        acc.clipped += part["clipped"]
    acc.inv_r /= r_ref  # sum of 1/r in 1/mm (dy_r is dimensionless: dy, r both in r_ref)
    return acc
