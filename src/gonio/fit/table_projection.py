"""The colour-table projection (Eq. CT.2) by normal equations: every table colour solved at once.

For a lobe shape ``theta`` the colours ``x_c = (d_c, s_c)`` (``2 K`` per channel ``c``) of
Eq. CT.1 minimise ``|| W_c (M_c x - y_c) ||^2 + || P_c x ||^2`` within their bounds, with
``M_c = [B / pi, B L_c]`` (``B``: the ``N x K`` cell basis, ``L_c``: the lobe; Eq. CT.2).
Instead of a bounded least-squares solve on the ``(N + rows of P) x 2K`` system, the normal
equations are formed,

    G_c = M_c^T W_c^2 M_c + P_c^T P_c,     h_c = M_c^T W_c^2 y_c                   (CT.3)

whose blocks are ``sum_n u_n B_nk B_nj`` with ``u = w^2, w^2 L, w^2 L^2``: the basis has at most
two (theta_d table) or four (tensor table) non-zero cells per sample, so only the cell pairs
that share a sample are summed (one ``(P, N) x (N, pairs)`` product for a batch of ``P``
shapes), and the shape-free blocks (``u = w^2``) and the penalty are formed once.

Each ``2K x 2K`` problem ``min x^T G x / 2 - h^T x, lo <= x <= hi`` (convex; ``G`` positive
definite, so one minimiser) is solved by:

1. the unconstrained solution (batched ``numpy.linalg.solve`` on the Jacobi-scaled system):
   kept when it is inside the bounds, as it then *is* the bounded minimiser;
2. otherwise a primal active-set iteration (free cells solved with the others on their bound,
   violators fixed, bounds whose multiplier ``(G x - h)_i`` has the wrong sign released),
   warm-started from the last active set of that channel; it stops when the sets no longer
   change, which is the KKT condition of the problem, so the answer is exact;
3. if that cycles (it does at degenerate bounds: on the fine tables of
   ``benchmarks/bench_goniochromatic.py``, cc-ibiza-sunset and pearl-paint with ``abc_table2f``),
   the classical primal active-set method, one bound added or released at a time
   (:func:`_primal_active_set`), from where it stopped; BVLS on the equivalent ``2K x 2K``
   system ``|| R x - R^-T h ||`` (``G = R^T R``) only if that does not end (never seen: scipy's
   BVLS took 1.6-5.5 s on one such 384-cell problem, the primal method milliseconds).

``tests/fit/test_table_projection.py`` checks the solution against scipy's BVLS on the stacked
system of Eq. CT.2 (the earlier implementation) and that the bounds hold.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve, solveh_banded
from scipy.optimize import lsq_linear
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from ..backend import NUMPY
from ..models import Geometry
from ..models.base import channel_lobes
from ..samples import SampleTable

__all__ = ["TableProjection", "grid_penalty", "solve_box_qp", "stacked_bvls"]

Array = NDArray[np.float64]
LOBE_STEP = 6e-6  #: central differences of the lobe: ~eps^(1/3) of the shape (search units)
_RIDGE = 1e-12  # added to the unit diagonal of the scaled G: keeps a penalty-only cell regular


def _second_differences(k: int) -> Array:
    d = np.zeros((max(k - 2, 0), k))
    for i in range(k - 2):
        d[i, i : i + 3] = (1.0, -2.0, 1.0)
    return d


def grid_penalty(kd: int, kh: int) -> Array:
    """Second differences along each axis of the ``kd x kh`` cell grid (row-major cells)."""
    if kh == 1:
        return _second_differences(kd)
    return np.vstack(
        [np.kron(_second_differences(kd), np.eye(kh)), np.kron(np.eye(kd), _second_differences(kh))]
    )


def solve_box_qp(
    G: Array,
    h: Array,
    lo: Array,
    hi: Array,
    status: NDArray[np.int8] | None = None,
    max_iter: int | None = None,
    band: int | _Band | None = None,
) -> tuple[Array, NDArray[np.int8]]:
    """``argmin x^T G x / 2 - h^T x`` over ``lo <= x <= hi`` (``G`` positive definite).

    ``status`` (``-1`` at the lower bound, ``+1`` at the upper, ``0`` free) is the warm start;
    returns ``(x, status)``. ``band``: ``G`` is zero beyond this many diagonals (the solves are
    then banded Cholesky). Exact at convergence (KKT). When the all-at-once active-set
    iteration cycles or ``max_iter`` (default ``4 n + 10``) passes do not settle it, the
    one-change-at-a-time primal method (:func:`_primal_active_set`) finishes from its last
    state; BVLS on the Cholesky form only if that fails too (never seen).
    """
    n = h.size
    if status is None:
        status = np.zeros(n, dtype=np.int8)
    status = status.copy()
    banded = band if isinstance(band, _Band) or band is None else _Band.of(G, band)
    seen: set[bytes] = set()
    for _ in range(4 * n + 10 if max_iter is None else max_iter):
        x = _fixed_solve(G, h, lo, hi, status, banded)
        grad = G @ x - h  # the multipliers of the cells on a bound
        free = status == 0
        new = status.copy()
        new[free & (x < lo)] = -1
        new[free & (x > hi)] = 1
        new[(status < 0) & (grad < 0)] = 0
        new[(status > 0) & (grad > 0)] = 0
        if np.array_equal(new, status):
            return np.clip(x, lo, hi), status
        key = new.tobytes()
        if key in seen:  # cycling: change one bound at a time
            break
        seen.add(key)
        status = new
    out = _primal_active_set(G, h, lo, hi, status, banded)
    if out is not None:
        return out
    r = np.linalg.cholesky(G).T  # G = R^T R
    z = np.linalg.solve(r.T, h)
    x = np.clip(lsq_linear(r, z, bounds=(lo, hi), method="bvls").x, lo, hi)
    grad = G @ x - h
    status = np.where((x <= lo) & (grad >= 0), -1, np.where((x >= hi) & (grad <= 0), 1, 0))
    return x, status.astype(np.int8)


def _fixed_solve(
    G: Array, h: Array, lo: Array, hi: Array, status: NDArray[np.int8], band: _Band | None = None
) -> Array:
    """The minimiser with the cells of ``status != 0`` held on their bound (Cholesky)."""
    x = np.where(status < 0, lo, np.where(status > 0, hi, 0.0))
    free = status == 0
    if free.any():
        rhs = (h - G @ x)[free]  # x is 0 on the free cells
        x[free] = _free_solve(G, free, rhs, band)
    return x


class _Band:
    """A symmetric ``G`` with ``width`` non-zero diagonals on each side, in LAPACK's upper band
    form (``ab[width - d, j] = G[j - d, j]``), built once for all the solves of one problem."""

    @classmethod
    def of(cls, G: Array, width: int) -> _Band | None:
        """The band form of ``G``, or ``None`` where the band is too wide to pay (the solves
        are then dense)."""
        return cls(G, width) if width < G.shape[0] // 2 else None

    def __init__(self, G: Array, width: int) -> None:
        n = G.shape[0]
        self.width = width
        self.ab = np.zeros((width + 1, n))
        for d in range(width + 1):
            self.ab[width - d, d:] = np.diagonal(G, d)
        j = np.arange(n)[None, :]
        d = width - np.arange(width + 1)[:, None]
        self._partner = np.maximum(j - d, 0)  # the row of entry ab[., j]
        self._inside = j >= d

    def solve_free(self, free: NDArray[np.bool_], b: Array) -> Array:
        """``G_FF y = b`` on the free cells ``F``: the full band system with the other cells'
        rows and columns replaced by the identity (so ``y`` is exact on ``F``), one ``pbsv``."""
        keep = self._inside & free[None, :] & free[self._partner]
        ab = np.where(keep, self.ab, 0.0)
        ab[self.width, ~free] = 1.0
        rhs = np.zeros((free.size, *b.shape[1:]))
        rhs[free] = b
        return solveh_banded(ab, rhs, check_finite=False)[free]


def _free_solve(G: Array, free: NDArray[np.bool_], b: Array, band: _Band | None) -> Array:
    """``G_FF y = b`` on the free cells ``F``; banded Cholesky (LAPACK pbsv) when ``G`` has
    ``band`` diagonals (a principal submatrix of a band matrix is one, no wider)."""
    if band is None or band.width >= int(free.sum()) // 2:
        return _spd_solve(G[np.ix_(free, free)], b)
    try:
        return band.solve_free(free, b)
    except np.linalg.LinAlgError:
        return _spd_solve(G[np.ix_(free, free)], b)


def _spd_solve(a: Array, b: Array) -> Array:
    """``a x = b`` for a symmetric positive definite ``a`` (Cholesky; LU if it is not)."""
    try:
        return cho_solve(cho_factor(a, check_finite=False), b, check_finite=False)
    except np.linalg.LinAlgError:
        return np.linalg.solve(a, b)


def _primal_active_set(
    G: Array, h: Array, lo: Array, hi: Array, status: NDArray[np.int8], band: _Band | None = None
) -> tuple[Array, NDArray[np.int8]] | None:
    """The classical primal active-set method (Nocedal & Wright 2006, Alg. 16.3) for the box
    QP, from the feasible point ``clip`` of ``status``'s minimiser: step towards the minimiser
    with the working set held, stopping at the first bound met (added to the set), or, at the
    minimiser, release the bound whose multiplier has the most wrong sign. One change at a
    time lowers the objective at every step, so it cannot cycle as the all-at-once iteration
    can (degenerate bounds). ``None`` when ``10 n + 10`` steps do not end it."""
    n = h.size
    x = np.clip(_fixed_solve(G, h, lo, hi, status, band), lo, hi)
    work = np.where(x <= lo, -1, np.where(x >= hi, 1, 0)).astype(np.int8)
    tol = 1e-12 * max(float(np.abs(h).max()), float(np.abs(np.diag(G)).max()), 1e-300)
    for _ in range(10 * n + 10):
        target = _fixed_solve(G, h, lo, hi, work, band)
        step = target - x
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step < 0, (lo - x) / step, np.where(step > 0, (hi - x) / step, np.inf))
        room = np.where(work == 0, room, np.inf)
        k = int(np.argmin(room))
        if room[k] < 1.0:  # a bound blocks the step: hold it
            x = np.clip(x + room[k] * step, lo, hi)
            x[k] = lo[k] if step[k] < 0 else hi[k]
            work[k] = -1 if step[k] < 0 else 1
            continue
        x = np.clip(target, lo, hi)
        grad = G @ x - h
        wrong = np.where(work < 0, -grad, np.where(work > 0, grad, 0.0))
        k = int(np.argmax(wrong))
        if wrong[k] <= tol:
            return x, work
        work[k] = 0
    return None


def _band_order(fixed_g: Array, pairs: NDArray[np.bool_]) -> tuple[NDArray[np.intp], int]:
    """An order of the ``2K`` unknowns in which ``G`` is a band matrix (reverse Cuthill-McKee
    on its pattern: the penalty's and the cell pairs' in every block) and its half-width."""
    k = pairs.shape[0]
    pattern = np.abs(fixed_g).sum(axis=0) > 0
    pattern[:k, k:] |= pairs
    pattern[k:, :k] |= pairs
    pattern[k:, k:] |= pairs
    order = reverse_cuthill_mckee(csr_matrix(pattern), symmetric_mode=True).astype(np.intp)
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    i, j = np.nonzero(pattern)
    return order, int(np.abs(where[i] - where[j]).max())


def _times(a: Array, sparse_t: Any) -> Array:
    """``a @ S`` for ``a`` ``(..., N)`` and a sparse ``S^T`` ``(M, N)`` -> ``(..., M)``."""
    flat = a.reshape(-1, a.shape[-1])
    return np.asarray(sparse_t @ flat.T).T.reshape(*a.shape[:-1], sparse_t.shape[0])


def _solve_batch(G: Array, h: Array) -> Array:
    """``G x = h`` for stacks ``(..., n, n)``, ``(..., n)``; least norm if one is singular."""
    try:
        return np.linalg.solve(G, h[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a cell with no data and no penalty
        flat = zip(G.reshape(-1, *G.shape[-2:]), h.reshape(-1, h.shape[-1]), strict=True)
        return np.stack([np.linalg.lstsq(a, b, rcond=None)[0] for a, b in flat]).reshape(h.shape)


class TableProjection:
    """Eq. CT.2 / CT.3 for one table and model: projected residuals of batches of shapes."""

    def __init__(self, table: SampleTable, model: Any, scale: Array, lam: float) -> None:
        t = table.valid_only()
        self.table = t  # the rows of every per-sample array below
        self.model, self.base = model, model.base_model
        self.g = Geometry.from_vectors(t.wi[None], t.wo[None])  # (1, N) arrays: P shapes broadcast
        cos_i = np.asarray(t.cos_i, dtype=np.float64)
        w = np.sqrt(t.weight) if t.weight is not None else np.ones(len(t))
        y = t.rgb * np.maximum(cos_i, 0.0)[:, None]
        self.w = w[:, None] * np.maximum(cos_i, 0.0)[:, None] / (1.0 + y)  # linearised M2 (N, 3)
        self.y = y / np.maximum(cos_i, 1e-12)[:, None]  # the measured fr where w > 0
        self.basis = model.table_basis(Geometry.from_vectors(t.wi, t.wo))
        n, k = self.basis.shape
        self.k, self.n = k, n
        occupied = (self.basis > 0).astype(np.float64)
        ki, kj = np.nonzero(np.triu(occupied.T @ occupied) > 0)  # cell pairs sharing a sample
        self._pairs = (ki, kj)
        self._pair_basis = self.basis[:, ki] * self.basis[:, kj]  # (N, pairs)
        # their transposes as sparse rows: a sample touches <= 4 cells, <= 10 pairs
        self._pb_t, self._basis_t = csr_matrix(self._pair_basis.T), csr_matrix(self.basis.T)
        u = self.w**2  # (N, 3)
        self._u = u
        d2 = grid_penalty(*model.table_dims)
        self.penalty = []
        self._fixed_g = np.empty((3, 2 * k, 2 * k))
        self._fixed_h = np.empty((3, 2 * k))
        dd = self._sym(_times(u.T, self._pb_t)) / np.pi**2  # (3, K, K)
        for c in range(3):
            z = np.zeros_like(d2)
            p = np.sqrt(lam * n) * np.block([[d2 / scale[0, c], z], [z, d2 / scale[1, c]]])
            self.penalty.append(p)
            self._fixed_g[c] = p.T @ p
            self._fixed_g[c, :k, :k] += dd[c]
            self._fixed_h[c, :k] = self._basis_t @ (u[:, c] * self.y[:, c]) / np.pi
        names = [f"{nm}{lab}" for nm in model.table_names for lab in model.table_labels]
        by_name = {p.name: p for p in model.parameters}
        self.lo = np.array([by_name[nm].lower for nm in names])
        self.hi = np.array([by_name[nm].upper for nm in names])
        self._status: list[NDArray[np.int8] | None] = [None, None, None]  # in band order
        self._perm, self.band = _band_order(self._fixed_g, self._sym(np.ones(ki.size)) > 0)
        self.n_active_set = 0  # channel problems solved by the active-set iteration

    def _sym(self, flat: Array) -> Array:
        """Pair sums ``(..., pairs)`` -> symmetric ``(..., K, K)``."""
        ki, kj = self._pairs
        out = np.zeros((*flat.shape[:-1], self.k, self.k))
        out[..., ki, kj] = flat
        out[..., kj, ki] = flat
        return out

    def lobes(self, shapes: list[dict[str, float]]) -> Array:
        """The base lobe of each shape, per channel: ``(P, 3, N)``."""
        q = {name: np.array([[s[name]] for s in shapes]) for name in shapes[0]}
        lobes = channel_lobes(self.base.lobe(self.model, NUMPY, self.g, q))
        return np.stack([np.broadcast_to(lb, (len(shapes), self.n)) for lb in lobes], axis=1)

    def lobe_derivatives(self, to_shape: Any, z: Array, lo: Array, hi: Array) -> Array:
        """``dL_c/dz_j`` ``(n, 3, N)`` at the shape ``to_shape(z)`` by central differences in
        the search coordinates ``z`` (one-sided at a bound ``lo``/``hi``)."""
        if not z.size:
            return np.zeros((0, 3, self.n))
        step = LOBE_STEP * np.maximum(1.0, np.abs(z))
        eye = np.eye(z.size, dtype=bool)
        up = np.where(eye & (z + step <= hi)[None], (z + step)[None], z[None])
        dn = np.where(eye & (z - step >= lo)[None], (z - step)[None], z[None])
        lobes = self.lobes([to_shape(v) for v in np.vstack([up, dn])])
        span = (np.diagonal(up) - np.diagonal(dn))[:, None, None]  # the representable steps
        return (lobes[: z.size] - lobes[z.size :]) / span

    def normal_equations(self, lobes: Array) -> tuple[Array, Array]:
        """``(G, h)`` of Eq. CT.3 for lobes ``(P, 3, N)``: ``(P, 3, 2K, 2K)``, ``(P, 3, 2K)``."""
        k = self.k
        u = self._u.T[None]  # (1, 3, N)
        ul = u * lobes
        G = np.broadcast_to(self._fixed_g, (len(lobes), 3, 2 * k, 2 * k)).copy()
        ds = self._sym(_times(ul, self._pb_t)) / np.pi
        G[..., :k, k:] += ds
        G[..., k:, :k] += ds
        G[..., k:, k:] += self._sym(_times(ul * lobes, self._pb_t))
        h = np.broadcast_to(self._fixed_h, (len(lobes), 3, 2 * k)).copy()
        h[..., k:] = _times(ul * self.y.T[None], self._basis_t)
        return G, h

    def solve(self, shapes: list[dict[str, float]]) -> tuple[Array, Array]:
        """``(residual vectors (P, R), colours (P, 3, 2K))`` of a batch of shapes (Eq. CT.2).

        A channel whose last active set was empty is solved unconstrained first (kept when
        inside the bounds); the others go straight to :func:`solve_box_qp`, warm-started from
        their last active set (an unconstrained solve there is wasted: on the fine tables the
        bounds are active in nearly every solve). The state of the last shape solved is kept
        for :meth:`jacobian`."""
        lobes = self.lobes(shapes)
        G, h = self.normal_equations(lobes)
        d = 1.0 / np.sqrt(np.maximum(np.diagonal(G, axis1=-2, axis2=-1), 1e-300))  # Jacobi
        o = self._perm
        Gs = G * d[..., :, None] * d[..., None, :]
        Gs[..., np.arange(2 * self.k), np.arange(2 * self.k)] += _RIDGE
        Gs_o = Gs[..., o[:, None], o[None, :]]  # the band order of the active-set solves
        hs = h * d
        x = np.zeros_like(hs)
        status = np.zeros(hs.shape, dtype=np.int8)
        plain = np.array([st is None or not st.any() for st in self._status])
        if plain.any():
            x[:, plain] = _solve_batch(Gs[:, plain], hs[:, plain]) * d[:, plain]
        lo, hi = self.lo, self.hi
        bands: list[_Band | None] = [None, None, None]  # the last shape's, for jacobian
        for p in range(len(shapes)):
            bands = [None, None, None]
            for c in range(3):
                if plain[c] and (x[p, c] >= lo).all() and (x[p, c] <= hi).all():
                    continue
                self.n_active_set += 1
                do = d[p, c, o]
                bands[c] = _Band.of(Gs_o[p, c], self.band)
                xs, self._status[c] = solve_box_qp(
                    Gs_o[p, c], hs[p, c, o], lo[o] / do, hi[o] / do, self._status[c], band=bands[c]
                )
                status[p, c, o] = self._status[c]
                x[p, c, o] = np.clip(xs * do, lo[o], hi[o])
        self._last = (lobes[-1], d[-1], Gs_o[-1], x[-1], status[-1], bands)
        return self.residuals(lobes, x), x

    def jacobian(self, dlobes: Array) -> Array:
        """``d r / d theta`` of the projected residual (Eq. CT.4) at the last shape solved,
        ``(R, m)`` for lobe derivatives ``dlobes`` ``(m, 3, N)`` (Golub & Pereyra 1973):

            dr = W (B dx_d / pi + (B dx_s) L + (B x_s) dL),   dx_F = G_FF^-1 (dh - dG x)_F

        with the active set of the solve held (``dx = 0`` on the bounds; ``dG``, ``dh``: Eq. CT.3
        with ``L -> dL``, ``L^2 -> 2 L dL``), one Cholesky factor per channel for all ``m``.
        ``dG x`` is summed over the samples, ``B^T (u dL (B x))``, no ``K x K`` block is formed."""
        lobe, d, Gs_o, x, status, bands = self._last
        k, bt = self.k, self._basis_t
        udl = self._u.T[None] * dlobes  # (m, 3, N)
        bd0, bs0 = _times(x[:, :k], bt.T) / np.pi, _times(x[:, k:], bt.T)  # (3, N): B x / pi, B x
        rhs = np.empty((len(dlobes), 3, 2 * k))
        rhs[..., :k] = -_times(udl * bs0[None], bt) / np.pi
        rhs[..., k:] = _times(udl * (self.y.T - bd0 - 2.0 * lobe * bs0)[None], bt)
        dx = np.zeros_like(rhs)
        o = self._perm
        for c in range(3):
            free = status[c, o] == 0  # in band order
            if free.any():
                f = o[free]
                b = (d[c, f] * rhs[:, c, f]).T  # (F, m), the Jacobi-scaled system
                band = bands[c] or _Band.of(Gs_o[c], self.band)  # built by solve, if it ran
                dx[:, c, f] = (d[c, f][:, None] * _free_solve(Gs_o[c], free, b, band)).T
        bd = _times(dx[..., :k], self._basis_t.T) / np.pi
        bs = _times(dx[..., k:], self._basis_t.T)
        data = self.w.T[None] * (bd + bs * lobe[None] + bs0[None] * dlobes)  # (m, 3, N)
        pen = np.stack([np.einsum("rj,mj->mr", self.penalty[c], dx[:, c]) for c in range(3)], 1)
        return np.concatenate([data, pen], axis=-1).reshape(len(dlobes), -1).T

    def residuals(self, lobes: Array, x: Array) -> Array:
        """The stacked residuals of Eq. CT.2 (samples, then penalty rows, per channel)."""
        k = self.k
        bd = _times(x[..., :k], self._basis_t.T) / np.pi
        bs = _times(x[..., k:], self._basis_t.T)
        data = self.w.T[None] * (bd + bs * lobes - self.y.T[None])  # (P, 3, N)
        pen = np.stack([np.einsum("rj,pj->pr", self.penalty[c], x[:, c]) for c in range(3)], 1)
        return np.concatenate([data, pen], axis=-1).reshape(len(x), -1)


def stacked_bvls(proj: TableProjection, shape: dict[str, float]) -> tuple[Array, Array]:
    """The reference: Eq. CT.2 as scipy BVLS on the stacked ``(N + penalty) x 2K`` system of
    each channel (the implementation before CT.3; tests and ``benchmarks/bench_table_fit.py``)."""
    lobes = proj.lobes([shape])[0]
    coef = np.empty((3, 2 * proj.k))
    for c in range(3):
        m = np.hstack([proj.basis / np.pi, proj.basis * lobes[c][:, None]])
        a = np.vstack([m * proj.w[:, c : c + 1], proj.penalty[c]])
        b = np.concatenate([proj.y[:, c] * proj.w[:, c], np.zeros(proj.penalty[c].shape[0])])
        sol = lsq_linear(a, b, bounds=(proj.lo, proj.hi), method="bvls")
        coef[c] = np.clip(sol.x, proj.lo, proj.hi)
    return proj.residuals(lobes[None], coef[None])[0], coef
