"""How sure a colour-table fit (Eq. CT.1) is: the sandwich covariance of Eq. CT.2.

Eq. CT.2 is penalised least squares: per channel ``c`` the data rows ``W_c (M_c(theta) x_c -
y_c)`` (the M2 metric linearised at the data) and the penalty rows ``P_c x_c``. Linearised at
the optimum in all unknowns ``u = (x_R, x_G, x_B, z)`` (``z``: the lobe shape in search
coordinates, ``log10`` where the parameter is log-scaled), the estimator's covariance is::

    Cov(u) = H^-1 S H^-1,   H = sum_c (J_c^T J_c + P~_c^T P~_c),
                            S = sum_c J_c^T diag(e_c^2) J_c                              (CT.5)

with ``J_c = [0 .. W_c M_c .. 0 | dr_c/dz]`` the data Jacobian (``dr_c/dz = W_c (B s_c)
dL_c/dz``, central differences of the lobe), ``P~_c`` the penalty rows in ``x_c``'s block (the
``x_c`` block of ``H`` is Eq. CT.3's ``G_c``) and ``e_n^2 = r_n^2 / (1 - h_nn)`` the squared
residuals with their leverage (HC2, MacKinnon & White 1985). The residuals are taken per
sample because the noise is not homoscedastic in M2's units (relative noise: a dim cell has
much smaller residuals than the peak's), and a table's cell sees only its own samples. Cells on
a bound at the optimum are held fixed (zero variance), as in
:func:`gonio.fit.uncertainty.parameter_covariance`; ``H`` is Jacobi-scaled with the
projection's ridge, so a cell only the penalty holds is regular (its variance is what its
neighbours pass on through the penalty).

It is the repeatability of the fit under the data's noise, like the delta method of the other
models; it does not hold the bias of a model that cannot follow the material, nor of the
penalty's linear extrapolation beyond the data (``benchmarks/bench_goniochromatic.py --noise-seed
0-4`` reports how often the ΔE00 radius holds the truth of measured materials).
Tests: ``tests/fit/test_table_uncertainty.py`` (the fixed-shape block against the stacked
system's pseudo-inverse; coverage of refits of an unbiased table; the record in the provenance).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix, hstack

from ..errors import GonioError
from ..models.base import CHANNELS
from .bounds import Bounds, make_bounds
from .diagnostics import CELL_DATA_WEIGHT
from .table_projection import _RIDGE, TableProjection
from .uncertainty import ParameterUncertainty, reduced_chi2, stated_errors

__all__ = ["color_cells", "table_covariance"]

Array = NDArray[np.float64]


def table_covariance(
    proj: TableProjection, shape: dict[str, float], coef: Array, shape_names: list[str]
) -> ParameterUncertainty:
    """Eq. CT.5 at the optimum ``(coef (3, 2K), shape)`` of :class:`TableProjection` ``proj``:
    the covariance of the model's flat vector (search coordinates; zero for the shape
    parameters not in ``shape_names``, which are then held fixed)."""
    model, k2 = proj.model, 2 * proj.k
    bounds = make_bounds(model)
    log = {p.name: p.log_scale for p in model.parameters}
    z = np.array([np.log10(shape[n]) if log[n] else shape[n] for n in shape_names])
    lobes = proj.lobes([shape])[0]  # (3, N)
    par = {p.name: p for p in model.parameters}
    lo = np.array([np.log10(par[n].lower) if log[n] else par[n].lower for n in shape_names])
    hi = np.array([np.log10(par[n].upper) if log[n] else par[n].upper for n in shape_names])

    def to_shape(v: Array) -> dict[str, float]:
        return {n: float(10.0**x if log[n] else x) for n, x in zip(shape_names, v, strict=True)}

    dlobe = proj.lobe_derivatives(to_shape, z, lo, hi)  # (n_shape, 3, N); none: shape fixed
    G, _ = proj.normal_equations(lobes[None])
    G = G[0]  # (3, 2K, 2K): data + penalty, Eq. CT.3
    ns = len(shape_names)
    H = np.zeros((3 * k2 + ns, 3 * k2 + ns))
    M = np.zeros_like(H)  # the sandwich's middle: data rows weighted by their squared residual
    res = np.empty((proj.n, 3))
    basis = csr_matrix(proj.basis)  # a sample touches at most 4 cells
    for c in range(3):
        w = proj.w[:, c]
        a = hstack([basis / np.pi, basis.multiply(lobes[c][:, None])]).multiply(w[:, None]).tocsr()
        r = res[:, c] = a @ coef[c] - w * proj.y[:, c]
        lev = _leverage(a.toarray(), G[c], proj.basis > 0)
        e2 = r * r / np.clip(1.0 - lev, 0.05, 1.0)  # HC2 (MacKinnon & White 1985)
        d = (w * (proj.basis @ coef[c, proj.k :]))[None] * dlobe[:, c]  # (ns, N)
        ae = a.multiply(e2[:, None]).tocsr()  # diag(e^2) a
        blk, sh = slice(c * k2, (c + 1) * k2), slice(3 * k2, None)
        H[blk, blk] += G[c]
        H[blk, sh] += a.T @ d.T
        H[sh, sh] += d @ d.T
        M[blk, blk] += (a.T @ ae).toarray()
        M[blk, sh] += ae.T @ d.T
        M[sh, sh] += (d * e2) @ d.T
    for X in (H, M):
        X[3 * k2 :, : 3 * k2] = X[: 3 * k2, 3 * k2 :].T
    flat = _flat_index(proj, model, shape_names)  # position of each unknown in the flat vector
    x = np.asarray(model.pack(_params(proj, model, coef, shape)), dtype=np.float64)
    u = bounds.to_unit(bounds.clip(x))
    at_bound = (u <= 1e-7) | (u >= 1.0 - 1e-7)
    # the cells are solved, and their covariance given, in model units even where the search
    # is in log10 (ABC's A); the shape keeps its search coordinates
    in_cells = np.ones(x.size, dtype=bool)
    in_cells[flat[3 * k2 :]] = False
    linear = Bounds(bounds.names, bounds.lower, bounds.upper, bounds.log_mask & ~in_cells)
    free = ~at_bound[flat]
    cov_u = np.zeros_like(H)
    if not np.all(np.isfinite(H)):
        raise GonioError(f"model {model.name}: non-finite covariance (Eq. CT.5)")
    owner = np.repeat(np.arange(4), [k2, k2, k2, ns])[free]  # channel 0-2, or 3: the shape
    cov_u[np.ix_(free, free)] = block_sandwich(H[np.ix_(free, free)], M[np.ix_(free, free)], owner)
    cov = np.zeros((x.size, x.size))
    cov[np.ix_(flat, flat)] = cov_u
    se = stated_errors(proj.table)
    has_data = proj.basis.sum(axis=0) >= CELL_DATA_WEIGHT  # knot_coverage's rule
    data = np.concatenate([np.tile(has_data, 6), np.ones(ns, bool)])
    n_free = int((free & data).sum())  # the unknowns the data determine (not the penalty)
    return ParameterUncertainty(
        names=tuple(bounds.names),
        x=x,
        bounds=linear,
        cov_z=cov,
        method="sandwich (Eq. CT.5)",
        noise="per-sample residuals (HC2 sandwich)",
        at_bound=at_bound,
        chi2_red=None if se is None else reduced_chi2(res, proj.w * se, n_free),
        info={"rms_residual_channels": [float(v) for v in np.sqrt(np.mean(res**2, axis=0))]},
        residuals=res,
        stated_noise=se is not None,
    )


def _leverage(a: Array, G: Array, occupied: NDArray[np.bool_]) -> Array:
    """``h_nn = a_n G^-1 a_n^T`` of each sample; ``a_n`` is non-zero only on the cells the
    sample touches (``occupied``, twice: diffuse and specular), so one ``G^-1`` and a gather."""
    Ginv = np.linalg.inv(G)
    cells = np.argsort(~occupied, axis=1, kind="stable")[:, : occupied.sum(1).max()]
    k = G.shape[0] // 2
    idx = np.concatenate([cells, cells + k], axis=1)  # (N, 2 m)
    an = np.take_along_axis(a, idx, axis=1)  # zeros where a row touches fewer cells
    return np.einsum("ni,nij,nj->n", an, Ginv[idx[:, :, None], idx[:, None, :]], an)


def scaled(H: Array) -> tuple[Array, Array]:
    """``(D H D + ridge I, d)``, ``D = diag(d) = diag(H)^-1/2``: the projection's scaling."""
    d = 1.0 / np.sqrt(np.maximum(np.diag(H), 1e-300))
    Hs = H * d[:, None] * d[None, :]
    Hs[np.diag_indices_from(Hs)] += _RIDGE
    return Hs, d


def dense_sandwich(H: Array, M: Array) -> Array:
    """``H^-1 M H^-1`` on the scaled ``H`` (the reference of :func:`block_sandwich`)."""
    Hs, d = scaled(H)
    Hinv = np.linalg.inv(Hs)
    return (Hinv @ (M * d[:, None] * d[None, :]) @ Hinv) * d[:, None] * d[None, :]


def block_sandwich(H: Array, M: Array, owner: NDArray[np.intp]) -> Array:
    """:func:`dense_sandwich` for ``H``, ``M`` that couple the channels only through the shape
    (``owner``: 0-2 a channel's cell, 3 the shape). With ``A = blockdiag(A_c)`` the channel
    blocks, ``Y = A^-1 H_xs``, the Schur complement ``S = H_ss - H_sx Y`` and ``Z = [Y; -I]``,
    ``H^-1 = A^-1 + Z S^-1 Z^T`` (``A^-1`` zero on the shape), so ``H^-1 M H^-1`` is
    ``blockdiag(A_c^-1 M_cc A_c^-1)`` plus terms of rank ``<= 2 n_shape``: ``~3 k^3``
    instead of ``~3 n^3`` operations."""
    Hs, d = scaled(H)
    Ms = M * d[:, None] * d[None, :]
    n = Hs.shape[0]
    sh = np.flatnonzero(owner == 3)
    blocks = [np.flatnonzero(owner == c) for c in range(3)]
    Ainv = [np.linalg.inv(Hs[np.ix_(b, b)]) for b in blocks]
    Z = np.zeros((n, sh.size))
    Z[sh, np.arange(sh.size)] = -1.0
    for b, ai in zip(blocks, Ainv, strict=True):
        Z[b] = ai @ Hs[np.ix_(b, sh)]
    xs = np.flatnonzero(owner != 3)
    Sinv = np.linalg.inv(Hs[np.ix_(sh, sh)] - Hs[np.ix_(sh, xs)] @ Z[xs])  # Schur complement
    P = np.zeros((n, n))  # A^-1 M: row block c has columns c and the shape
    for b, ai in zip(blocks, Ainv, strict=True):
        cols = np.concatenate([b, sh])
        P[np.ix_(b, cols)] = ai @ Ms[np.ix_(b, cols)]
    W = Sinv @ (Z.T @ Ms)  # (n_shape, n)
    WA = np.zeros_like(W)  # W A^-1
    out = np.zeros((n, n))
    for b, ai in zip(blocks, Ainv, strict=True):
        out[np.ix_(b, b)] = P[np.ix_(b, b)] @ ai
        WA[:, b] = W[:, b] @ ai
    TZ = P @ Z + Z @ (W @ Z)
    out += Z @ WA + (TZ @ Sinv) @ Z.T
    return out * d[:, None] * d[None, :]


def _flat_index(proj: TableProjection, model: Any, shape_names: list[str]) -> NDArray[np.intp]:
    """Flat-vector index of each unknown of CT.5, in ``(x_R, x_G, x_B, z)`` order."""
    names = model.flat_names()
    pos = {n: i for i, n in enumerate(names)}
    out = []
    for ch in CHANNELS:
        for lin in model.table_names:
            out += [pos[f"{lin}{lab}_{ch}"] for lab in model.table_labels]
    out += [pos[n] for n in shape_names]
    return np.array(out, dtype=np.intp)


def _params(proj: TableProjection, model: Any, coef: Array, shape: dict[str, float]) -> dict:
    params: dict[str, Any] = dict(shape)
    for j, lin in enumerate(model.table_names):
        for k, lab in enumerate(model.table_labels):
            params[f"{lin}{lab}"] = [float(coef[c, j * proj.k + k]) for c in range(3)]
    return params


def color_cells(model: Any, geometries: Any) -> NDArray[np.intp]:
    """Flat-vector entries that can move the colour at ``geometries`` (the cells whose basis is
    non-zero there, every channel, and the shape): the columns of the colour Jacobian."""
    from ..color.geometry import geometry_vectors, parse_geometries
    from ..models import Geometry

    wi, wo = geometry_vectors(parse_geometries(geometries))
    basis = model.table_basis(Geometry.from_vectors(wi, wo))  # (G, K)
    labels = model.table_labels
    cells = {f"{lin}{labels[k]}" for lin in model.table_names for k in range(len(labels))}
    used = {f"{lin}{labels[k]}" for lin in model.table_names for k in np.flatnonzero(basis.any(0))}
    keep = [
        i for i, p in enumerate(model.flat_parameters()) if p.name not in cells or p.name in used
    ]
    return np.array(keep, dtype=np.intp)
