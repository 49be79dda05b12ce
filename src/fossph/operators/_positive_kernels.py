"""Compiled kernels of the positive-stencil scheme (:mod:`fossph.operators.positive`).

One stencil is the solution of a small strictly convex quadratic programme

    minimise  1/2 sum_j w_j^2 / phi_j   subject to   A w = b,  w >= 0,

``A`` (K, m) the moment conditions of the m candidates (K = dim + dim (dim + 1) / 2), ``b`` the
target moments, ``phi_j > 0`` the preference of candidate j. It is solved through its dual,
``max_y  b.y - 1/2 sum_j phi_j max(0, a_j.y)^2`` (concave, piecewise quadratic, K unknowns),
by a semismooth Newton method with a backtracking line search; the primal solution is
``w_j = phi_j max(0, a_j.y)``, non-negative by construction. An infeasible programme (no
positive stencil among the candidates) shows as a dual that does not converge.

Written as plain loops over small arrays so that the same functions run compiled (numba, the
``fast`` extra) or as ordinary Python (slow, but correct) when numba is not installed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._numba import HAVE_NUMBA

prange: Any  # numba's parallel range, or range
if HAVE_NUMBA:
    import numba as nb

    njit = nb.njit(cache=True)
    njit_parallel = nb.njit(cache=True, parallel=True)
    prange = nb.prange
else:  # pragma: no cover - exercised only without numba
    def njit(f):
        return f

    njit_parallel = njit
    prange = range

#: Newton iterations of one stencil solve before it is declared infeasible
MAX_ITERATIONS = 80
#: converged when every moment condition holds to this (scaled units: targets are O(1))
TOLERANCE = 1e-12
#: scaled offsets are rounded to multiples of 1 / OFFSET_GRID before a stencil is solved
OFFSET_GRID = 2.0**40
#: status codes per row
OK, INFEASIBLE, FALLBACK, SKIPPED = 0, 1, 2, 3


@njit
def n_conditions(dim):
    return dim + dim * (dim + 1) // 2


@njit
def fill_moments(d, normals, khat, A, b):
    """Moment matrix ``A`` (K, m + q) and target ``b`` (K,) of one stencil.

    ``d`` (m, dim): candidate offsets scaled by the particle's spacing; ``normals`` (q, dim):
    outward normals of the particle's flux-type walls, whose normal-derivative columns carry
    the conormal ``khat n`` in the first-moment rows. Conditions: ``sum_j w_j d_j + sum_s
    w_s khat n_s = 0`` and ``sum_j w_j d_j d_j^T = 2 khat`` (upper triangle).
    """
    m, dim = d.shape
    q = normals.shape[0]
    for c in range(m + q):
        for r in range(A.shape[0]):
            A[r, c] = 0.0
    for c in range(m):
        for a in range(dim):
            A[a, c] = d[c, a]
        r = dim
        for a in range(dim):
            for e in range(a, dim):
                A[r, c] = d[c, a] * d[c, e]
                r += 1
    for s in range(q):
        for a in range(dim):
            v = 0.0
            for e in range(dim):
                v += khat[a, e] * normals[s, e]
            A[a, m + s] = v
    for a in range(dim):
        b[a] = 0.0
    r = dim
    for a in range(dim):
        for e in range(a, dim):
            b[r] = 2.0 * khat[a, e]
            r += 1


@njit
def _gram(A, phi, active, H, ridge):
    """``H = A_S diag(phi_S) A_S^T`` over the active columns S, plus ``ridge`` times its trace on
    the diagonal (and a floor); returns the trace."""
    K, m = A.shape
    for p in range(K):
        for q in range(K):
            v = 0.0
            for c in range(m):
                if active[c]:
                    v += A[p, c] * phi[c] * A[q, c]
            H[p, q] = v
    tr = 0.0
    for p in range(K):
        tr += H[p, p]
    for p in range(K):
        H[p, p] += ridge * tr + 1e-300
    return tr


@njit
def _dual_value(A, b, phi, y):
    K, m = A.shape
    g = 0.0
    for r in range(K):
        g += b[r] * y[r]
    for c in range(m):
        s = 0.0
        for r in range(K):
            s += A[r, c] * y[r]
        if s > 0.0:
            g -= 0.5 * phi[c] * s * s
    return g


@njit
def solve_qp(A, b, phi, w):
    """Non-negative minimal-norm weights ``w`` (m,) with ``A w = b``; returns the status."""
    K, m = A.shape
    H = np.empty((K, K))
    r = np.empty(K)
    y = np.empty(K)
    s = np.empty(m)
    # start from the unconstrained weighted minimal-norm solution
    everyone = np.ones(m, dtype=np.bool_)
    tr = _gram(A, phi, everyone, H, 1e-13)
    y[:] = np.linalg.solve(H, b)
    scale = 1.0
    for p in range(K):
        scale = max(scale, abs(b[p]))
    for it in range(MAX_ITERATIONS):
        for c in range(m):
            v = 0.0
            for p in range(K):
                v += A[p, c] * y[p]
            s[c] = v
            w[c] = phi[c] * v if v > 0.0 else 0.0
        worst = 0.0
        for p in range(K):
            v = b[p]
            for c in range(m):
                v -= A[p, c] * w[c]
            r[p] = v
            worst = max(worst, abs(v))
        if worst <= TOLERANCE * scale:
            return OK
        _gram(A, phi, s > 0.0, H, 0.0)
        for p in range(K):
            H[p, p] += 1e-11 * tr + 1e-300
        dy = np.linalg.solve(H, r)
        slope = 0.0
        for p in range(K):
            slope += r[p] * dy[p]
        g0 = _dual_value(A, b, phi, y)
        t = 1.0
        ynew = y + dy
        while _dual_value(A, b, phi, ynew) < g0 + 1e-4 * t * slope and t > 1e-12:
            t *= 0.5
            ynew = y + t * dy
        if t <= 1e-12:
            break
        y[:] = ynew
    return INFEASIBLE


@njit
def _most_correlated(M, v, taken, floor):
    """The column ``c`` not ``taken`` with the largest ``M[:, c] . v`` above ``floor`` (-1 if none):
    the candidate NNLS adds, or the zero weight whose KKT multiplier has the wrong sign."""
    K, m = M.shape
    best, jbest = floor, -1
    for c in range(m):
        if not taken[c]:
            s = 0.0
            for p in range(K):
                s += M[p, c] * v[p]
            if s > best:
                best, jbest = s, c
    return jbest


@njit
def nnls(M, f, x):
    """Lawson-Hanson non-negative least squares ``min |M x - f|, x >= 0`` (x (m,) out); returns
    the residual norm. Finite and exact: zero residual whenever a non-negative solution exists."""
    K, m = M.shape
    P = np.zeros(m, dtype=np.bool_)
    for c in range(m):
        x[c] = 0.0
    r = f.copy()
    tol = 1e-14 * max(1.0, np.abs(f).max())
    for outer in range(3 * m + 10):
        jbest = _most_correlated(M, r, P, tol)
        if jbest < 0:
            break
        P[jbest] = True
        for inner in range(m + 1):
            cols = np.flatnonzero(P)
            z_p = np.linalg.lstsq(np.ascontiguousarray(M[:, cols]), f)[0]
            if z_p.min() > 0.0:
                for c in range(m):
                    x[c] = 0.0
                for c in range(cols.size):
                    x[cols[c]] = z_p[c]
                break
            alpha = 2.0
            for c in range(cols.size):
                if z_p[c] <= 0.0:
                    xc = x[cols[c]]
                    alpha = min(alpha, xc / (xc - z_p[c]))
            for c in range(cols.size):
                x[cols[c]] += alpha * (z_p[c] - x[cols[c]])
            for c in range(cols.size):
                if x[cols[c]] <= 1e-15:
                    x[cols[c]] = 0.0
                    P[cols[c]] = False
        for p in range(K):
            v = f[p]
            for c in range(m):
                v -= M[p, c] * x[c]
            r[p] = v
        if np.abs(r).max() <= tol:
            break
    return np.sqrt(np.sum(r * r))


@njit
def sparse_stencil(A, b, phi, w):
    """A positive stencil of few entries where the minimal-norm solve did not converge: NNLS on the
    preference-scaled columns (near candidates first), then the minimal-norm weights on its
    support when those stay positive. Returns the status."""
    K, m = A.shape
    sq = np.sqrt(phi)
    M = np.empty((K, m))
    for p in range(K):
        for c in range(m):
            M[p, c] = A[p, c] * sq[c]
    u = np.empty(m)
    res = nnls(M, b, u)
    scale = max(1.0, np.abs(b).max())
    if res > 1e-10 * scale:
        return INFEASIBLE
    for c in range(m):
        w[c] = sq[c] * u[c]
    refine_qp(A, b, phi, w)
    return OK


@njit
def refine_qp(A, b, phi, w):
    """Primal active-set iterations from a feasible ``w`` (``A w = b``, ``w >= 0``) to the minimiser
    of ``sum w_j^2 / phi_j`` on that set: the stencil the dual Newton method finds when it converges,
    so the result does not depend on which method got there. Keeps ``w`` if they do not settle."""
    K, m = A.shape
    scale = max(1.0, np.abs(b).max())
    free = w > 0.0
    H = np.empty((K, K))
    trial = w.copy()
    for it in range(3 * m + 10):
        _gram(A, phi, free, H, 1e-14)
        y = np.linalg.lstsq(H, b)[0]
        worst = 0.0
        for c in range(m):
            if free[c]:
                v = 0.0
                for p in range(K):
                    v += A[p, c] * y[p]
                trial[c] = phi[c] * v
            else:
                trial[c] = 0.0
        for p in range(K):
            v = b[p]
            for c in range(m):
                v -= A[p, c] * trial[c]
            worst = max(worst, abs(v))
        if worst > 1e-10 * scale:
            return  # the free columns lost rank: keep the feasible stencil
        if trial.min() >= 0.0:
            for c in range(m):
                w[c] = trial[c]
            jbest = _most_correlated(A, y, free, 1e-12 * scale)
            if jbest < 0:
                return  # KKT: optimal
            free[jbest] = True
            continue
        alpha = 1.0
        for c in range(m):
            if free[c] and trial[c] < 0.0:
                alpha = min(alpha, w[c] / (w[c] - trial[c]))
        for c in range(m):
            if free[c]:
                w[c] += alpha * (trial[c] - w[c])
                if w[c] <= 1e-15:
                    w[c] = 0.0
                    free[c] = False


@njit
def least_squares(A, b, phi, w):
    """The weighted minimal-norm solution of ``A w = b`` without the sign constraint."""
    K, m = A.shape
    H = np.empty((K, K))
    _gram(A, phi, np.ones(m, dtype=np.bool_), H, 1e-12)
    y = np.linalg.solve(H, b)
    for c in range(m):
        v = 0.0
        for p in range(K):
            v += A[p, c] * y[p]
        w[c] = phi[c] * v


@njit
def stencil(x, spacing, i, cand, normals, khat, decay, w, fallback):
    """Weights of particle ``i`` over candidates ``cand`` (and its wall normals) into ``w``
    (len(cand) + len(normals)); returns the status (``fallback``: least squares if infeasible)."""
    m = cand.size
    dim = x.shape[1]
    q = normals.shape[0]
    K = n_conditions(dim)
    s_i = spacing[i]
    d = np.empty((m, dim))
    phi = np.empty(m + q)
    for c in range(m):
        rr = 0.0
        for a in range(dim):
            # scaled offsets rounded to 2^-40: equal neighbourhoods give bitwise-equal problems (and
            # stencils) wherever they sit, whichever particle solves a class (serial or parallel)
            v = np.floor((x[cand[c], a] - x[i, a]) / s_i * OFFSET_GRID + 0.5) / OFFSET_GRID
            d[c, a] = v
            rr += v * v
        phi[c] = rr ** (-0.5 * decay)
    for c in range(q):
        phi[m + c] = 1.0
    A = np.empty((K, m + q))
    b = np.empty(K)
    fill_moments(d, normals, khat, A, b)
    if m + q < K:
        for c in range(m + q):
            w[c] = 0.0
        return INFEASIBLE
    status = solve_qp(A, b, phi, w)
    if status != OK:
        status = sparse_stencil(A, b, phi, w)
    if status != OK and fallback:
        least_squares(A, b, phi, w)
        return FALLBACK
    return status


@njit_parallel
def solve_rows(x, spacing, indptr, indices, rows, nptr, nrm, khat, decay, data, wn, status):
    """Stencils of the particles ``rows`` over their CSR candidates: weights into ``data``
    (aligned with ``indices``), normal-derivative weights into ``wn`` (aligned with ``nrm``),
    one status per row."""
    for k in prange(rows.size):
        i = rows[k]
        a0, a1 = indptr[i], indptr[i + 1]
        n0, n1 = nptr[i], nptr[i + 1]
        w = np.empty(a1 - a0 + n1 - n0)
        st = stencil(x, spacing, i, indices[a0:a1], nrm[n0:n1], khat, decay, w, False)
        status[i] = st
        for c in range(a1 - a0):
            data[a0 + c] = w[c]
        for c in range(n1 - n0):
            wn[n0 + c] = w[a1 - a0 + c]


@njit_parallel
def row_keys(x, spacing, indptr, indices, rows, nptr, nrm, quantum):
    """A 64-bit key per row from its candidate offsets and wall normals (scaled, quantised):
    rows with equal keys have the same stencil (checked again when weights are copied)."""
    keys = np.empty(rows.size, dtype=np.int64)
    dim = x.shape[1]
    for k in prange(rows.size):
        i = rows[k]
        h = np.int64(1469598103934665603)
        s_i = spacing[i]
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            for a in range(dim):
                v = np.int64(np.round((x[j, a] - x[i, a]) / s_i / quantum))
                h = (h ^ v) * np.int64(1099511628211)
        h = (h ^ np.int64(7777)) * np.int64(1099511628211)
        for p in range(nptr[i], nptr[i + 1]):
            for a in range(dim):
                v = np.int64(np.round(nrm[p, a] / quantum))
                h = (h ^ v) * np.int64(1099511628211)
        h = (h ^ np.int64(indptr[i + 1] - indptr[i])) * np.int64(1099511628211)
        keys[k] = h
    return keys


@njit_parallel
def copy_classes(x, spacing, indptr, indices, rows, rep, nptr, nrm, data, wn, status, tol):
    """Give row ``rows[k]`` the weights of its representative ``rep[k]`` where their scaled
    offsets and normals agree within ``tol``; rows that do not agree get status SKIPPED (to be
    solved on their own)."""
    dim = x.shape[1]
    for k in prange(rows.size):
        i, r = rows[k], rep[k]
        if i == r:
            continue
        same = (indptr[i + 1] - indptr[i] == indptr[r + 1] - indptr[r]) and (
            nptr[i + 1] - nptr[i] == nptr[r + 1] - nptr[r])
        if same:
            for c in range(indptr[i + 1] - indptr[i]):
                ji, jr = indices[indptr[i] + c], indices[indptr[r] + c]
                for a in range(dim):
                    if abs((x[ji, a] - x[i, a]) / spacing[i] - (x[jr, a] - x[r, a]) / spacing[r]) > tol:
                        same = False
            for c in range(nptr[i + 1] - nptr[i]):
                for a in range(dim):
                    if abs(nrm[nptr[i] + c, a] - nrm[nptr[r] + c, a]) > tol:
                        same = False
        if not same:
            status[i] = SKIPPED
            continue
        for c in range(indptr[i + 1] - indptr[i]):
            data[indptr[i] + c] = data[indptr[r] + c]
        for c in range(nptr[i + 1] - nptr[i]):
            wn[nptr[i] + c] = wn[nptr[r] + c]
        status[i] = status[r]
