"""Numba kernels of the compiled assembly path (:mod:`fossph.operators.assembly`): cell-list neighbour
search straight to CSR, gradient rows written straight into the stacked gradient matrix, and
the two-pass operator product ``L = C sum_a G_a B_a``, all without per-pair Python arrays.

At module level so numba's on-disk cache works. Imported only when numba is installed.
"""

import hashlib
from pathlib import Path

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import overload

from .. import kernels
from ..kernels import CubicSpline, QuinticSpline, WendlandC2


@nb.njit(cache=True)
def cell_keys(x, lo, cs, ncell):
    """Linear cell index (int64) of each particle in a grid of cubes of side ``cs`` from ``lo``."""
    n, dim = x.shape
    key = np.empty(n, np.int64)
    for i in range(n):
        k = 0
        for a in range(dim):
            c = int((x[i, a] - lo[a]) / cs)
            if c < 0:
                c = 0
            if c >= ncell[a]:
                c = ncell[a] - 1
            k = k * ncell[a] + c
        key[i] = k
    return key


@nb.njit(cache=True)
def _search(a, v, right):
    """Binary search in sorted ``a``: first index with a[k] >= v (or > v when ``right``)."""
    lo = 0
    hi = a.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < v or (right and a[mid] == v):
            lo = mid + 1
        else:
            hi = mid
    return lo


@nb.njit(cache=True)
def _cell_start(skeys, k):
    """The first sorted position at or after ``k`` that starts a cell."""
    while 0 < k < skeys.size and skeys[k] == skeys[k - 1]:
        k += 1
    return k


@nb.njit(cache=True, parallel=True)
def neighbours(x, h, support, order, skeys, ncell, indptr, indices, fill, chunks):
    """Neighbours ``j != i`` with ``|x_j - x_i| < support (h_i + h_j) / 2``, cell by cell.

    ``order``/``skeys``: particles sorted by cell key. With ``fill`` False, writes the counts to
    ``indptr[1:]``; with ``fill`` True, writes ``indices`` (rows sorted by j) from the prefix sums
    in ``indptr``. ``chunks`` blocks of whole cells run in parallel.
    """
    n = x.shape[0]
    for c in nb.prange(chunks):
        s0 = _cell_start(skeys, c * n // chunks)
        s1 = _cell_start(skeys, (c + 1) * n // chunks)
        _neighbour_cells(x, h, support, order, skeys, ncell, indptr, indices, fill, s0, s1)


@nb.njit(cache=True)
def _neighbour_cells(x, h, support, order, skeys, ncell, indptr, indices, fill, s0, s1):
    """:func:`neighbours` for the cells at sorted positions ``s0:s1``."""
    n, dim = x.shape
    nb_rows = 1
    for a in range(dim - 1):
        nb_rows *= 3
    rlo = np.empty(nb_rows, np.int64)
    rhi = np.empty(nb_rows, np.int64)
    c = np.empty(dim, np.int64)
    s = s0
    while s < s1:
        e = s + 1
        while e < n and skeys[e] == skeys[s]:
            e += 1
        # cell coordinates from the key
        k = skeys[s]
        for a in range(dim - 1, -1, -1):
            c[a] = k % ncell[a]
            k //= ncell[a]
        # ranges of the 3^(dim-1) rows of neighbouring cells (contiguous along the last axis)
        m = 0
        for r in range(nb_rows):
            rr = r
            base = 0
            ok = True
            for a in range(dim - 1):
                d = rr % 3 - 1
                rr //= 3
                ca = c[a] + d
                if ca < 0 or ca >= ncell[a]:
                    ok = False
                base = base * ncell[a] + ca
            if not ok:
                continue
            last = ncell[dim - 1]
            k0 = c[dim - 1] - 1
            k1 = c[dim - 1] + 1
            if k0 < 0:
                k0 = 0
            if k1 > last - 1:
                k1 = last - 1
            rlo[m] = _search(skeys, base * last + k0, False)
            rhi[m] = _search(skeys, base * last + k1, True)
            m += 1
        for p in range(s, e):
            i = order[p]
            pos = indptr[i] if fill else 0
            start = pos
            for r in range(m):
                for q in range(rlo[r], rhi[r]):
                    j = order[q]
                    if j == i:
                        continue
                    d2 = 0.0
                    for a in range(dim):
                        dd = x[j, a] - x[i, a]
                        d2 += dd * dd
                    if np.sqrt(d2) < support * (0.5 * (h[i] + h[j])):
                        if fill:
                            # insertion into the sorted row
                            t = pos
                            while t > start and indices[t - 1] > j:
                                indices[t] = indices[t - 1]
                                t -= 1
                            indices[t] = j
                        pos += 1
            if not fill:
                indptr[i + 1] = pos
        s = e


@nb.njit(cache=True, inline="always")
def _distance(x, i, j):
    """|x_j - x_i| (the sum of squares in axis order, as numpy's norm)."""
    d2 = 0.0
    for a in range(x.shape[1]):
        dd = x[j, a] - x[i, a]
        d2 += dd * dd
    return np.sqrt(d2)


@nb.njit(cache=True, parallel=True)
def pair_r_h(x, h, indptr, indices, rowmap, r, hij):
    """Distance and mean smoothing length of every CSR pair (row ``k`` is particle ``rowmap[k]``)."""
    for k in nb.prange(rowmap.size):
        i = rowmap[k]
        for p in range(indptr[k], indptr[k + 1]):
            j = indices[p]
            r[p] = _distance(x, i, j)
            hij[p] = 0.5 * (h[i] + h[j])


@nb.njit(cache=True, parallel=True)
def moments(x, vol, indptr, indices, rowmap, w, A, chunks):
    """FO-SSPH moment matrices ``A_i = sum_j V_j W_ij (x_j - x_i)(x_j - x_i)^T`` (the paper's eq. 16) of
    the rows (row ``k`` is particle ``rowmap[k]``)."""
    n = rowmap.size
    for c in nb.prange(chunks):
        _moment_rows(x, vol, indptr, indices, rowmap, w, A, c * n // chunks, (c + 1) * n // chunks)


@nb.njit(cache=True)
def _moment_rows(x, vol, indptr, indices, rowmap, w, A, lo, hi):
    dim = x.shape[1]
    dx = np.empty(dim)
    for k in range(lo, hi):
        i = rowmap[k]
        for a in range(dim):
            for b in range(dim):
                A[k, a, b] = 0.0
        for p in range(indptr[k], indptr[k + 1]):
            j = indices[p]
            for a in range(dim):
                dx[a] = x[j, a] - x[i, a]
            vw = vol[j] * w[p]
            for a in range(dim):
                for b in range(a, dim):
                    A[k, a, b] += vw * dx[a] * dx[b]
        for a in range(dim):
            for b in range(a):
                A[k, a, b] = A[k, b, a]


@nb.njit(cache=True, parallel=True)
def gradient_rows(x, vol, indptr, indices, rowmap, w, M, use_m, gptr, gind, gdat, fill, chunks):
    """:func:`_gradient_block` over ``chunks`` row blocks in parallel."""
    n = rowmap.size
    deg = 0
    for k in range(n):
        deg = max(deg, indptr[k + 1] - indptr[k])
    for c in nb.prange(chunks):
        _gradient_block(x, vol, indptr, indices, rowmap, w, M, use_m, gptr, gind, gdat, fill, deg,
                        c * n // chunks, (c + 1) * n // chunks)


@nb.njit(cache=True)
def _gradient_block(x, vol, indptr, indices, rowmap, w, M, use_m, gptr, gind, gdat, fill, deg, lo, hi):
    """Rows ``a n + k`` (``n`` rows, row ``k`` the particle ``i = rowmap[k]``) of the stacked
    gradient ``sum_j V_j (f_j - f_i) g_ij^a``.

    ``g_ij = w_ij M_k (x_j - x_i)`` (FO-SSPH: w = W, M = A^-1) or ``w_ij (x_j - x_i)``
    (``use_m`` False; SPH: w = -W'/r). Columns sorted, the diagonal ``-sum_j V_j g_ij^a`` in
    place (column i), exact zeros left out. ``fill`` False: counts to ``gptr[1:]``; True: fills
    from the prefix sums in ``gptr``.
    """
    n = rowmap.size
    dim = x.shape[1]
    dx = np.empty(dim)
    v = np.empty((deg, dim))
    diag = np.empty(dim)
    for k in range(lo, hi):
        i = rowmap[k]
        p0 = indptr[k]
        m = indptr[k + 1] - p0
        for a in range(dim):
            diag[a] = 0.0
        for t in range(m):
            j = indices[p0 + t]
            for b in range(dim):
                dx[b] = x[j, b] - x[i, b]
            for a in range(dim):
                if use_m:
                    s = 0.0
                    for b in range(dim):
                        s += M[k, a, b] * dx[b]
                    ga = s * w[p0 + t]
                else:
                    ga = w[p0 + t] * dx[a]
                diag[a] -= vol[j] * ga
                v[t, a] = vol[j] * ga
        # the diagonal goes before the first column > i
        split = 0
        while split < m and indices[p0 + split] < i:
            split += 1
        for a in range(dim):
            row = a * n + k
            q = gptr[row] if fill else 0
            for t in range(m + 1):
                if t == split:
                    if diag[a] != 0.0:
                        if fill:
                            gind[q] = i
                            gdat[q] = diag[a]
                        q += 1
                if t == m:
                    break
                if v[t, a] != 0.0:
                    if fill:
                        gind[q] = indices[p0 + t]
                        gdat[q] = v[t, a]
                    q += 1
            if not fill:
                gptr[row + 1] = q


@nb.njit(cache=True)
def _compose_rows(lo, hi, n, dim, gptr, gind, gdat, bptr, bind, bdat, bscale, rowscale, lptr, lind, ldat, fill):
    """Rows ``lo:hi`` of :func:`compose`, with scratch over the columns those rows can reach."""
    per_row = bscale.shape[1] > 1
    cmin = n
    cmax = -1
    width = 1
    for i in range(lo, hi):
        if rowscale[i] == 0.0:
            continue
        w = 0
        for a in range(dim):
            row = a * n + i
            for p in range(gptr[row], gptr[row + 1]):
                jr = a * n + gind[p]
                if bptr[jr + 1] > bptr[jr]:
                    cmin = min(cmin, bind[bptr[jr]])  # B rows are sorted
                    cmax = max(cmax, bind[bptr[jr + 1] - 1])
                    w += bptr[jr + 1] - bptr[jr]
        width = max(width, w)
    span = max(cmax - cmin + 1, 1)
    acc = np.zeros(span)
    mark = np.full(span, -1, np.int64)
    cols = np.empty(width, np.int64)
    for i in range(lo, hi):
        pos = lptr[i] if fill else 0
        c = rowscale[i]
        if c != 0.0:
            m = 0
            for a in range(dim):
                row = a * n + i
                for p in range(gptr[row], gptr[row + 1]):
                    jr = a * n + gind[p]
                    gv = gdat[p]
                    bs = bscale[a, gind[p]] if per_row else bscale[a, 0]
                    for q in range(bptr[jr], bptr[jr + 1]):
                        col = bind[q] - cmin
                        if mark[col] != i:
                            mark[col] = i
                            cols[m] = col
                            m += 1
                            if fill:
                                acc[col] = 0.0
                        if fill:
                            acc[col] += gv * (bs * bdat[q])
            if fill:
                for t in range(1, m):  # insertion sort: rows are short
                    v = cols[t]
                    u = t
                    while u > 0 and cols[u - 1] > v:
                        cols[u] = cols[u - 1]
                        u -= 1
                    cols[u] = v
                for t in range(m):
                    lind[pos + t] = cols[t] + cmin
                    ldat[pos + t] = c * acc[cols[t]]
            pos += m
        if not fill:
            lptr[i + 1] = pos


@nb.njit(cache=True, parallel=True)
def compose(n, dim, gptr, gind, gdat, bptr, bind, bdat, bscale, rowscale, lptr, lind, ldat, fill, chunks):
    """``L[i, :] = rowscale_i sum_a sum_j G_a[i, j] bscale[a, j] B[a n + j, :]`` (CSR, sorted,
    rows with ``rowscale_i == 0`` empty): the divergence of a stacked flux operator ``B`` with the
    side-by-side form of the stacked gradient ``G``, never formed. ``bscale`` is (dim, n), or
    (dim, 1) for one value per axis. ``fill`` False: the symbolic pass, counts to ``lptr[1:]``;
    True: values from the prefix sums in ``lptr`` (entries that cancel are stored as zeros: the
    caller drops them). ``chunks`` row blocks run in parallel, each with scratch over the
    columns it reaches (about n / chunks on a lattice in lexicographic order).
    """
    for c in nb.prange(chunks):
        lo = c * n // chunks
        hi = (c + 1) * n // chunks
        _compose_rows(lo, hi, n, dim, gptr, gind, gdat, bptr, bind, bdat, bscale, rowscale, lptr, lind, ldat, fill)


# -- kernel values: the shape functions of fossph.kernels, compiled for scalars ------------------
@overload(kernels.select)
def _select(cond, a, b):
    if isinstance(cond, types.Boolean):
        return lambda cond, a, b: a if cond else b
    return None


@overload(kernels.ramp)
def _ramp(x):
    if isinstance(x, types.Float):
        return lambda x: x if x > 0.0 else 0.0
    return None


@overload(kernels.clamp)
def _clamp(x, lo, hi):
    if isinstance(x, types.Float):
        return lambda x, lo, hi: min(max(x, lo), hi)
    return None


_cubic_f, _cubic_df = nb.njit(CubicSpline.f), nb.njit(CubicSpline.df)
_quintic_f, _quintic_df = nb.njit(QuinticSpline.f), nb.njit(QuinticSpline.df)
_wendland_f, _wendland_df = nb.njit(WendlandC2.f), nb.njit(WendlandC2.df)


@nb.njit(inline="always")
def _shape(kind, dim, q):
    """``f(q)`` and ``f'(q)`` of the built-in kernels (fossph.operators.assembly._BUILTIN): 0 cubic,
    1 quintic, 2 Wendland C2."""
    if kind == 0:
        return _cubic_f(q, dim), _cubic_df(q, dim)
    if kind == 1:
        return _quintic_f(q, dim), _quintic_df(q, dim)
    return _wendland_f(q, dim), _wendland_df(q, dim)


def _compiled_against(stamp):
    """:func:`pair_weights` with ``stamp`` (a digest of the file fossph.kernels) among its closure
    variables, which numba's cache key includes: the cached machine code, which has the kernel
    formulas compiled in, is not reused once they change (numba checks only this file's date)."""

    @nb.njit(cache=True, parallel=True)
    def pair_weights(x, h, indptr, indices, rowmap, kind, norm, support, derivative, out):
        """``W(r_ij, h_ij)`` (or ``-W'(r_ij, h_ij) / r_ij`` with ``derivative``) of every CSR pair
        for a built-in kernel (row ``k`` is particle ``rowmap[k]``): the shape functions of
        fossph.kernels, without the distance arrays."""
        stamp  # a closure variable: part of the cache key
        dim = x.shape[1]
        for k in nb.prange(rowmap.size):
            i = rowmap[k]
            for p in range(indptr[k], indptr[k + 1]):
                j = indices[p]
                r = _distance(x, i, j)
                hh = 0.5 * (h[i] + h[j])
                q = r / hh
                if q < support:
                    f, df = _shape(kind, dim, q)
                else:
                    f, df = 0.0, 0.0
                if derivative:
                    out[p] = -(norm / hh ** (dim + 1) * df) / r
                else:
                    out[p] = norm / hh ** dim * f

    return pair_weights


pair_weights = _compiled_against(hashlib.sha256(Path(kernels.__file__).read_bytes()).hexdigest())
