"""Moving least-squares (MLS) shape functions with the cubic spline weight (Belytschko, Lu & Gu 1994).

For nodes ``x_I`` with support radii ``R_I`` and a complete polynomial basis ``p`` (linear:
``[1, x, y, z]``, quadratic: all monomials of degree <= 2), the MLS approximation is

    u_h(x) = sum_I phi_I(x) u_I,        phi_I(x) = p(x)^T A(x)^-1 w_I(x) p(x_I),
    A(x) = sum_I w_I(x) p(x_I) p(x_I)^T,

with the cubic spline weight ``w_I(x) = w(|x - x_I| / R_I)``,
``w(q) = 2/3 - 4 q^2 + 4 q^3`` (q <= 1/2), ``4/3 - 4 q + 4 q^2 - 4/3 q^3`` (1/2 < q <= 1), 0 beyond.
The gradient is ``phi_I,i = gamma,i^T w_I p_I + gamma^T w_I,i p_I`` with ``gamma = A^-1 p(x)``
and ``gamma,i = A^-1 (p,i - A,i gamma)``, ``A,i = sum_I w_I,i p_I p_I^T``.

The basis is written in the scaled local coordinates ``(x - c) / s`` of a fixed centre ``c``
per group of points (the centre of a background cell) and a length scale ``s`` (the mean
particle spacing): the MLS functions do not depend on ``c`` (the basis is complete), and the
scaled moment matrix stays well conditioned. Points are evaluated in *groups* that share one
list of candidate nodes (all nodes whose support meets the group's box), padded to a common
length, so every step is a batched numpy operation.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError

#: basis names -> polynomial degree
BASES = {"linear": 1, "quadratic": 2}


def basis_size(dim: int, degree: int) -> int:
    """Number of monomials of degree <= ``degree`` in ``dim`` variables."""
    return {1: degree + 1, 2: (degree + 1) * (degree + 2) // 2, 3: (degree + 1) * (degree + 2) * (degree + 3) // 6}[dim]


def _exponents(dim: int, degree: int) -> np.ndarray:
    out = []
    for total in range(degree + 1):
        for e in np.ndindex(*(total + 1,) * dim):
            if sum(e) == total:
                out.append(e)
    return np.array(sorted(out, key=lambda e: (sum(e), [-v for v in e])), dtype=np.int64)


def polynomial_basis(y: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Monomials of the local coordinates ``y`` (..., dim) -> values (..., m) and derivatives (..., dim, m)."""
    dim = y.shape[-1]
    E = _exponents(dim, degree)
    val = np.ones(y.shape[:-1] + (E.shape[0],))
    der = np.zeros(y.shape[:-1] + (dim, E.shape[0]))
    for j, e in enumerate(E):
        for a in range(dim):
            if e[a]:
                val[..., j] *= y[..., a] ** e[a]
        for d in range(dim):
            if e[d] == 0:
                continue
            term = e[d] * y[..., d] ** (e[d] - 1)
            for a in range(dim):
                if a != d and e[a]:
                    term = term * y[..., a] ** e[a]
            der[..., d, j] = term
    return val, der


def cubic_weight(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cubic spline weight ``w(q)`` and ``dw/dq`` (0 for q >= 1)."""
    q = np.asarray(q, dtype=float)
    inner = q <= 0.5
    outer = (q > 0.5) & (q < 1.0)
    w = np.where(inner, 2.0 / 3.0 - 4.0 * q * q + 4.0 * q ** 3,
                 np.where(outer, 4.0 / 3.0 - 4.0 * q + 4.0 * q * q - 4.0 / 3.0 * q ** 3, 0.0))
    dw = np.where(inner, -8.0 * q + 12.0 * q * q, np.where(outer, -4.0 + 8.0 * q - 4.0 * q * q, 0.0))
    return w, dw


def group_neighbours(nodes: np.ndarray, radius: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Padded candidate-node lists (G, nb) for the boxes ``[lo_g, hi_g]`` (G, dim); -1 pads.

    A node is a candidate when its support ball meets the box.
    """
    centre = 0.5 * (lo + hi)
    half = 0.5 * np.linalg.norm(hi - lo, axis=1)
    tree = cKDTree(nodes)
    lists = tree.query_ball_point(centre, half + radius.max())
    counts = np.fromiter((len(v) for v in lists), dtype=np.int64, count=len(lists))
    g = np.repeat(np.arange(len(lists)), counts)
    i = np.fromiter((j for v in lists for j in v), dtype=np.int64, count=int(counts.sum()))
    gap = np.maximum(lo[g] - nodes[i], 0.0) + np.maximum(nodes[i] - hi[g], 0.0)
    keep = np.einsum("pd,pd->p", gap, gap) < radius[i] ** 2
    g, i = g[keep], i[keep]
    order = np.lexsort((i, g))
    g, i = g[order], i[order]
    counts = np.bincount(g, minlength=len(lists))
    width = int(counts.max()) if counts.size else 0
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(g.size) - start[g]
    out = np.full((len(lists), width), -1, dtype=np.int64)
    out[g, rank] = i
    return out


def shape_functions(nodes: np.ndarray, radius: np.ndarray, index: np.ndarray, centre: np.ndarray,
                    points: np.ndarray, degree: int = 1, scale: float = 1.0, gradient: bool = True):
    """MLS shape functions at grouped points.

    Parameters
    ----------
    nodes : (n, dim) node positions; radius : (n,) support radii R_I.
    index : (G, nb) candidate nodes per group (-1 pads), from :func:`group_neighbours`.
    centre : (G, dim) basis centre per group; points : (G, q, dim) evaluation points.
    degree : 1 (linear basis) or 2 (quadratic).

    Returns ``phi`` (G, q, nb) and, with ``gradient``, ``dphi`` (G, q, dim, nb); pads are 0.
    Raises :class:`InputError` when a moment matrix is singular (too few nodes in a support).
    """
    G, q, dim = points.shape
    valid = index >= 0
    idx = np.where(valid, index, 0)
    xi = nodes[idx]  # (G, nb, dim)
    Pn, _ = polynomial_basis((xi - centre[:, None, :]) / scale, degree)  # (G, nb, m)
    Pn = Pn * valid[..., None]
    Px, dPx = polynomial_basis((points - centre[:, None, :]) / scale, degree)  # (G,q,m), (G,q,dim,m)
    dPx = dPx / scale
    diff = points[:, :, None, :] - xi[:, None, :, :]  # (G, q, nb, dim)
    r = np.sqrt(np.einsum("gqnd,gqnd->gqn", diff, diff))
    R = radius[idx][:, None, :]
    w, dwdq = cubic_weight(r / R)
    w = w * valid[:, None, :]
    PnT = np.swapaxes(Pn, 1, 2)[:, None]  # (G, 1, m, nb)
    A = PnT @ (w[..., None] * Pn[:, None])  # (G, q, m, m)
    m = A.shape[-1]
    cond_ok = _check_moments(A)
    if not cond_ok.all():
        g_bad, q_bad = np.argwhere(~cond_ok)[0]
        raise InputError(
            f"EFG: the MLS moment matrix is singular at x = {points[g_bad, q_bad].tolist()} (fewer than {m} "
            f"well-placed nodes in its supports); increase the support radius (support = R / d)")
    if not gradient:
        gam = np.linalg.solve(A, Px[..., None])[..., 0]  # (G, q, m)
        return (gam @ np.swapaxes(Pn, 1, 2)) * w, None
    with np.errstate(invalid="ignore", divide="ignore"):
        dw = np.where(r[..., None] > 0, (dwdq / (R * np.where(r > 0, r, 1.0)))[..., None] * diff, 0.0)
    dw = dw * valid[:, None, :, None]  # (G, q, nb, dim)
    dA = PnT[:, :, None] @ (np.moveaxis(dw, 3, 2)[..., None] * Pn[:, None, None])  # (G, q, dim, m, m)
    Ainv = np.linalg.inv(A)
    gam = np.einsum("gqmk,gqk->gqm", Ainv, Px)
    rhs = dPx - np.einsum("gqdmk,gqk->gqdm", dA, gam)
    dgam = np.einsum("gqmk,gqdk->gqdm", Ainv, rhs)
    gP = gam @ np.swapaxes(Pn, 1, 2)  # gamma^T p_I, (G, q, nb)
    phi = gP * w
    dphi = (dgam @ PnT) * w[:, :, None, :] + gP[:, :, None, :] * np.moveaxis(dw, 3, 2)
    return phi, dphi


def _check_moments(A: np.ndarray) -> np.ndarray:
    """(G, q) True where the moment matrix is safely invertible (reciprocal condition > 1e-13)."""
    s = np.linalg.svd(A, compute_uv=False)
    return s[..., -1] > 1e-13 * s[..., 0]
