"""Compiled assembly of the particle operators (numba, the ``fast`` extra).

The reference path (:func:`fossph.neighbors.find_pairs`, :func:`fossph.operators.pair_vectors`)
keeps every directed pair as arrays ``i, j, dx, r, h`` (48 bytes a pair, ~12-40 pairs a
particle) and builds the sparse matrices from COO triplets. This path computes the same
matrices with no per-pair Python arrays beyond the CSR column indices and one kernel value a
pair:

1. :func:`neighbour_csr` -- a cell list (cubes of side ``support * max h``, particles sorted
   by cell) searched cell by cell; the rows come out sorted by column, in CSR form;
2. :func:`gradient_matrix` -- FO-SSPH moment matrices, their inverses (numpy, batched) and the
   gradient rows, written straight into the stacked ``(dim n, n)`` CSR matrix (diagonal in
   place, exact zeros left out, as :func:`fossph.operators.gradient_operator` does);
3. :func:`divergence_product` -- ``C sum_a G_a B_a``: the divergence (side-by-side form of
   the gradient, never formed) of a stacked flux operator ``B``, row by row with a dense
   accumulator, a symbolic pass then a numeric one, row blocks on numba's threads; the
   pre-composed rate ``L`` of :class:`fossph.HeatModel`.

Kernel values of the built-in kernels are evaluated in the compiled loop (the shape functions of
:mod:`fossph.kernels`, compiled by numba); any other :class:`fossph.kernels.Kernel` goes through its own numpy
methods, in chunks. Results agree with the reference path to rounding (tests/operators/test_assembly.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .._numba import HAVE_NUMBA as HAVE_NUMBA  # read (and patched in tests) as assembly.HAVE_NUMBA
from ..kernels import CubicSpline, Kernel, QuinticSpline, WendlandC2
from ..neighbors import EDGE_RTOL
from ..particles import Particles

#: numba (the ``fast`` extra) present: :func:`fossph.operators.gradient_operator` uses this path
#: schemes whose gradient this module assembles, and whether their pair vectors are the kernel's
#: derivative (SPH, the paper's eq. 10) rather than its moment-corrected values (FO-SSPH, eqs. 16-17)
SCHEMES = {"fo-ssph": False, "sph": True}


def compiles(name: str) -> bool:
    """Whether this module assembles the gradient scheme ``name``."""
    return name in SCHEMES
#: pairs per chunk when evaluating kernel values (bounds the numpy temporaries)
CHUNK_PAIRS = 1 << 20
#: kernels whose shape functions the compiled path compiles (codes of _numba_assembly._shape; others go through numpy)
_BUILTIN = {CubicSpline: 0, QuinticSpline: 1, WendlandC2: 2}


def _k():
    from . import _numba_assembly

    return _numba_assembly


def _index_dtype(nnz: int):
    return np.int32 if nnz < np.iinfo(np.int32).max else np.int64


def _prefix(ptr: np.ndarray) -> np.ndarray:
    np.cumsum(ptr, out=ptr)
    return ptr


def neighbour_csr(particles: Particles, support: float) -> tuple[np.ndarray, np.ndarray]:
    """``(indptr int64 (n+1,), indices int32)``: the neighbours ``j != i`` with
    ``|x_j - x_i| < support (h_i + h_j) / 2 (1 - EDGE_RTOL)`` of each particle, sorted by j
    (:data:`fossph.neighbors.EDGE_RTOL`: pairs on the support's edge carry zero entries)."""
    K = _k()
    x = np.ascontiguousarray(particles.x, dtype=float)
    h = np.ascontiguousarray(particles.h, dtype=float)
    n, dim = x.shape
    cs = support * float(h.max())
    lo = x.min(axis=0)
    span = x.max(axis=0) - lo
    # cells per axis; a box too large for int64 keys gets coarser cells (correct, only slower)
    while True:
        ncell = np.maximum(1, np.floor(span / cs).astype(np.int64) + 1)
        if float(np.prod(ncell.astype(float))) < 2.0**62:
            break
        cs *= 2.0
    key = K.cell_keys(x, lo, cs, ncell)
    order = np.argsort(key, kind="stable")
    skeys = key[order]
    del key
    indptr = np.zeros(n + 1, dtype=np.int64)
    chunks = _threads()
    member = float(support) * (1.0 - EDGE_RTOL)  # as fossph.neighbors.find_pairs: robust at the edge
    K.neighbours(x, h, member, order, skeys, ncell, indptr, np.empty(0, np.int32), False, chunks)
    _prefix(indptr)
    indices = np.empty(int(indptr[-1]), dtype=np.int32 if n < np.iinfo(np.int32).max else np.int64)
    K.neighbours(x, h, member, order, skeys, ncell, indptr, indices, True, chunks)
    return indptr, indices


def _rowmap(rows, indptr) -> np.ndarray:
    """The particle of each CSR row: ``rows`` (int64), or all particles in order."""
    return np.arange(indptr.size - 1, dtype=np.int64) if rows is None else np.ascontiguousarray(rows, dtype=np.int64)


def pair_kernel_values(particles: Particles, kernel: Kernel, indptr, indices, derivative: bool = False,
                       rows: np.ndarray | None = None) -> np.ndarray:
    """``W(r_ij, h_ij)`` (or ``-W'(r_ij, h_ij) / r_ij`` with ``derivative``) of every CSR pair.

    ``rows`` (optional): the particle of each CSR row when the rows are a subset (default: row i is
    particle i); the columns always index ``particles``.
    """
    x = np.ascontiguousarray(particles.x, dtype=float)
    h = np.ascontiguousarray(particles.h, dtype=float)
    m = indices.size
    rowmap = _rowmap(rows, indptr)
    kind = _BUILTIN.get(type(kernel))
    if kind is not None:  # fused in numba: no distance arrays
        w = np.empty(m)
        _k().pair_weights(x, h, indptr, indices, rowmap, kind, float(kernel.norm), float(kernel.support),
                          derivative, w)
        return w
    r = np.empty(m)
    hij = np.empty(m)
    _k().pair_r_h(x, h, indptr, indices, rowmap, r, hij)
    w = r  # overwritten chunk by chunk
    for s in range(0, m, CHUNK_PAIRS):
        e = min(m, s + CHUNK_PAIRS)
        if derivative:
            w[s:e] = -kernel.dW(r[s:e], hij[s:e]) / r[s:e]
        else:
            w[s:e] = kernel.W(r[s:e], hij[s:e])
    return w


def moment_matrices(particles: Particles, indptr, indices, w, rows: np.ndarray | None = None) -> np.ndarray:
    """(rows, dim, dim) FO-SSPH moment matrices ``A_i`` (see :func:`fossph.operators.pair_vectors`);
    ``rows`` as in :func:`pair_kernel_values`."""
    x = np.ascontiguousarray(particles.x, dtype=float)
    rowmap = _rowmap(rows, indptr)
    A = np.empty((rowmap.size, particles.dim, particles.dim))
    _k().moments(x, np.ascontiguousarray(particles.volume, dtype=float), indptr, indices, rowmap, w, A, _threads())
    return A


def gradient_matrix(particles: Particles, indptr, indices, w, Minv: np.ndarray | None,
                    rows: np.ndarray | None = None) -> sp.csr_matrix:
    """The stacked gradient ``(dim m, n)`` CSR of the ``m`` CSR rows (``rows`` as in
    :func:`pair_kernel_values`) from pair weights ``w`` and, for FO-SSPH, the inverse moment
    matrices ``Minv`` (None for SPH, whose ``w`` is ``-W'/r``); columns index ``particles``."""
    K = _k()
    x = np.ascontiguousarray(particles.x, dtype=float)
    vol = np.ascontiguousarray(particles.volume, dtype=float)
    rowmap = _rowmap(rows, indptr)
    ncol, dim = x.shape
    n = rowmap.size
    M = np.zeros((1, 1, 1)) if Minv is None else np.ascontiguousarray(Minv)
    gptr = np.zeros(dim * n + 1, dtype=np.int64)
    chunks = _threads()
    K.gradient_rows(x, vol, indptr, indices, rowmap, w, M, Minv is not None, gptr, np.empty(0, np.int32),
                    np.empty(0), False, chunks)
    _prefix(gptr)
    nnz = int(gptr[-1])
    idt = _index_dtype(max(nnz, ncol, dim * n))
    gptr = gptr.astype(idt)
    gind = np.empty(nnz, dtype=idt)
    gdat = np.empty(nnz)
    K.gradient_rows(x, vol, indptr, indices, rowmap, w, M, Minv is not None, gptr, gind, gdat, True, chunks)
    return sp.csr_matrix((gdat, gind, gptr), shape=(dim * n, ncol))


def restrict_rows(indptr: np.ndarray, indices: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR rows ``rows`` of ``(indptr, indices)``, in that order."""
    rows = np.asarray(rows, dtype=np.int64)
    counts = np.diff(indptr)[rows]
    out_ptr = np.zeros(rows.size + 1, dtype=np.int64)
    np.cumsum(counts, out=out_ptr[1:])
    src = np.arange(int(out_ptr[-1]), dtype=np.int64)
    src += np.repeat(indptr[rows] - out_ptr[:-1], counts)
    return out_ptr, indices[src]


def divergence_product(G: sp.csr_matrix, B: sp.csr_matrix, bscale: np.ndarray, rowscale: np.ndarray) -> sp.csr_matrix:
    """``L = diag(rowscale) sum_a G_a diag(bscale_a) B_a`` for stacked ``(dim n, n)`` CSR ``G``
    (the gradient) and ``B`` (a flux operator): with ``B = G``, ``bscale = k``, the conduction
    operator ``div(k grad)`` of a Dirichlet-walled model. ``bscale``: (dim n,) axis-major, or
    (dim,) for one value per axis. Canonical CSR (sorted, no zeros)."""
    K = _k()
    n = G.shape[1]
    dim = G.shape[0] // n
    G = G if G.has_sorted_indices else G.sorted_indices()
    args = (n, dim, G.indptr, G.indices, G.data, B.indptr, B.indices, B.data,
            np.ascontiguousarray(np.asarray(bscale, dtype=float).reshape(dim, -1)),
            np.ascontiguousarray(rowscale, dtype=float))
    chunks = _threads()
    lptr = np.zeros(n + 1, dtype=np.int64)
    K.compose(*args, lptr, np.empty(0, np.int32), np.empty(0), False, chunks)
    _prefix(lptr)
    nnz = int(lptr[-1])
    idt = _index_dtype(max(nnz, n))
    lptr = lptr.astype(idt)  # before the fill: the int64 counts are not held beside L
    lind = np.empty(nnz, dtype=idt)
    ldat = np.empty(nnz)
    K.compose(*args, lptr, lind, ldat, True, chunks)
    L = sp.csr_matrix((ldat, lind, lptr), shape=(n, n))
    L.has_sorted_indices = True
    L.eliminate_zeros()  # in place: entries that cancelled exactly
    L.has_canonical_format = True
    return L


def _threads() -> int:
    """numba's thread count (the row blocks of the parallel kernels)."""
    import numba

    return max(1, int(numba.get_num_threads()))
