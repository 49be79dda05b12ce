"""Compiled kernel of the fourth-order least-norm stencils (:mod:`fossph.operators.rbffd`).

One row: the weights ``w`` (m values, the particle first) and ``ws`` (q conormal data at the
particle) of least weighted norm ``sum_j w_j^2 / omega_j`` that are exact on the monomials
``exps``: ``w = Omega P (P^T Omega P)^{-1} t`` (a Cholesky solve of the npoly x npoly Gram matrix).
Monomials are taken in offsets scaled by the stencil radius (the solution does not change, the
conditioning does). Plain loops, so the same code runs compiled (numba) or as Python.
"""

from __future__ import annotations

import numpy as np

from .._numba import HAVE_NUMBA

if HAVE_NUMBA:
    import numba as nb

    njit = nb.njit(cache=True)
else:  # pragma: no cover - exercised only without numba
    def njit(f):
        return f

OK, SINGULAR = 0, 1


@njit
def least_norm_rows(x, s, rows, idx, size, nptr, nrm, khat, exps, target, decay, pivot, w_out, ws_out, status):
    """Weights of ``rows`` (r,) over their neighbours ``idx`` (r, k) (the first ``size[t]`` used,
    the particle itself first; a pivot below ``pivot`` times its diagonal fails the row): ``w_out`` (r, k) and
    the conormal weights ``ws_out`` at
    ``nptr[i]:nptr[i+1]`` (normals ``nrm``, conormal ``khat * n``). Scaled units (offsets / s_i)."""
    npoly, dim = exps.shape
    k = idx.shape[1]
    deg = np.zeros(npoly, dtype=np.int64)
    lin = np.full(npoly, -1, dtype=np.int64)
    top = 0
    for l in range(npoly):
        for a in range(dim):
            deg[l] += exps[l, a]
        if deg[l] == 1:
            for a in range(dim):
                if exps[l, a] == 1:
                    lin[l] = a
        top = max(top, deg[l])
    qmax = 0
    for t in range(rows.size):
        i = rows[t]
        qmax = max(qmax, nptr[i + 1] - nptr[i])
    P = np.zeros((k + qmax, npoly))
    om = np.zeros(k + qmax)
    z = np.zeros((k, dim))
    pw = np.zeros((dim, top + 1))
    G = np.zeros((npoly, npoly))
    lam = np.zeros(npoly)
    for t in range(rows.size):
        i = rows[t]
        m = size[t]
        q = nptr[i + 1] - nptr[i]
        rho = 0.0
        for j in range(m):
            r2 = 0.0
            for a in range(dim):
                d = (x[idx[t, j], a] - x[i, a]) / s[i]
                z[j, a] = d
                r2 += d * d
            om[j] = (1.0 + r2) ** (-0.5 * decay)
            rho = max(rho, r2)
        rho = np.sqrt(rho)
        for j in range(m):
            for a in range(dim):
                pw[a, 0] = 1.0
                for e in range(1, top + 1):
                    pw[a, e] = pw[a, e - 1] * z[j, a] / rho
            for l in range(npoly):
                v = 1.0
                for a in range(dim):
                    v *= pw[a, exps[l, a]]
                P[j, l] = v
        for c in range(q):
            om[m + c] = 1.0
            for l in range(npoly):
                P[m + c, l] = khat[lin[l]] * nrm[nptr[i] + c, lin[l]] / rho if lin[l] >= 0 else 0.0
        # Gram matrix and its Cholesky factor (lower, in place)
        for l in range(npoly):
            for p in range(l + 1):
                acc = 0.0
                for j in range(m + q):
                    acc += P[j, l] * om[j] * P[j, p]
                G[l, p] = acc
        bad = False
        for l in range(npoly):
            acc = G[l, l]
            for p in range(l):
                acc -= G[l, p] * G[l, p]
            if not acc > pivot * max(G[l, l], 1e-300):
                bad = True
                break
            G[l, l] = np.sqrt(acc)
            for r in range(l + 1, npoly):
                acc2 = G[r, l]
                for p in range(l):
                    acc2 -= G[r, p] * G[l, p]
                G[r, l] = acc2 / G[l, l]
        if bad:
            status[t] = SINGULAR
            continue
        for l in range(npoly):
            acc = target[l] / rho ** deg[l]
            for p in range(l):
                acc -= G[l, p] * lam[p]
            lam[l] = acc / G[l, l]
        for l in range(npoly - 1, -1, -1):
            acc = lam[l]
            for p in range(l + 1, npoly):
                acc -= G[p, l] * lam[p]
            lam[l] = acc / G[l, l]
        for j in range(m + q):
            acc = 0.0
            for l in range(npoly):
                acc += P[j, l] * lam[l]
            if j < m:
                w_out[t, j] = om[j] * acc
            else:
                ws_out[nptr[i] + j - m] = acc
        for j in range(m, k):
            w_out[t, j] = 0.0
        status[t] = OK
