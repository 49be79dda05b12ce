"""Particle gradient operators, assembled once as sparse matrices.

Both schemes approximate ``(grad f)_i = sum_j V_j (f_j - f_i) g_ij`` with a
pair vector ``g_ij``:

* ``sph`` (conventional SPH, the paper's eq. 10): ``g_ij = grad_i W_ij = dW/dr (x_i - x_j) / r``;
* ``fo-ssph`` (the paper's eqs. 16-17): ``g_ij = (A_i)^-1 (x_j - x_i) W_ij`` with the symmetric
  moment matrix ``A_i = sum_j V_j (x_j - x_i)(x_j - x_i)^T W_ij``. It reproduces any linear
  field exactly at every particle and uses only W, not its derivative.

The divergence of a vector field uses the same pair vectors:
``(div q)_i = sum_a sum_j V_j (q_j^a - q_i^a) g_ij^a`` (the paper's eqs. 12 and 19).

The gradients of the comparison schemes ``cspm``, ``fpm`` and ``msph`` (pair vectors of the same
form, :mod:`fossph.operators.corrected`) are registered here too (:data:`PAIR_VECTORS`); the
schemes a :class:`fossph.HeatModel` takes are those of :mod:`fossph.operators.registry`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, ParticleError
from ..kernels import Kernel, get_kernel
from ..neighbors import Pairs, find_pairs
from ..particles import Particles
from . import assembly
from .corrected import cspm_pair_vectors, fpm_pair_vectors, msph_pair_vectors
from .moments import MIN_MOMENT_RATIO, check_moments, moment_error


def sph_pair_vectors(particles: Particles, pairs: Pairs, kernel: Kernel) -> np.ndarray:
    """Conventional SPH (the paper's eq. 10): ``g_ij = grad_i W_ij = dW/dr (x_i - x_j) / r``."""
    dw = kernel.dW(pairs.r, pairs.h)
    return -(dw / pairs.r)[:, None] * pairs.dx


#: gradient schemes: name -> pair-vector function ``(particles, pairs, kernel) -> g (m, dim)``
#: (None: FO-SSPH's moment-corrected vectors, built in :func:`pair_vectors`)
PAIR_VECTORS = {
    "fo-ssph": None,
    "sph": sph_pair_vectors,
    "cspm": cspm_pair_vectors,
    "fpm": fpm_pair_vectors,
    "msph": msph_pair_vectors,
}
#: the gradient scheme names
SCHEMES = tuple(PAIR_VECTORS)
#: fewest neighbours a particle needs, per gradient scheme, as a function of the dimension
MIN_NEIGHBOURS = {"fo-ssph": lambda d: d, "sph": lambda d: 1, "cspm": lambda d: d, "fpm": lambda d: d,
                  "msph": lambda d: d + d * (d + 1) // 2}


class GradientOperator:
    """A particle gradient as ``dim`` sparse ``(n, n)`` matrices ``G_a``, stored once, stacked.

    ``apply(f)`` returns ``(n, dim)``; ``divergence(q)`` returns ``(n,)``;
    ``matrix()`` returns the stacked ``(dim * n, n)`` CSR matrix (axis-major rows).
    ``pairs`` (the neighbour pairs) is kept when given, else found again on first use
    (the compiled assembly keeps only the neighbour counts).
    """

    def __init__(self, stacked: sp.csr_matrix, scheme: str, pairs: Pairs | None = None,
                 particles: Particles | None = None, support: float | None = None,
                 counts: np.ndarray | None = None):
        self.scheme = scheme
        self.n = stacked.shape[1]
        self.dim = stacked.shape[0] // self.n
        self._stacked = stacked
        self._pairs = pairs
        #: assembled by :mod:`fossph.assembly` (numba), which keeps no pairs
        self.compiled = pairs is None
        self._particles, self._support = particles, support
        self._kernel: Kernel | None = None  # set by the compiled assembly (to rebuild after release())
        #: particles whose rows are the intercept-fitted gradient (:func:`fitted_rows`), or None
        self.fitted: np.ndarray | None = None
        if counts is None:
            assert pairs is not None, "the neighbour counts come from the pairs when not given"
            counts = pairs.count(self.n)
        self.counts = counts
        self._blocks: list[sp.csr_matrix] | None = None
        self._side_cache: sp.csr_matrix | None = None

    @property
    def pairs(self) -> Pairs:
        """The neighbour pairs (found again on first use when the assembly did not keep them)."""
        if self._pairs is None:
            assert self._particles is not None and self._support is not None  # kept by the compiled assembly
            self._pairs = find_pairs(self._particles, self._support)
        return self._pairs

    @property
    def kept_pairs(self) -> Pairs | None:
        """The neighbour pairs if the assembly kept them (the reference path), else None (never builds them)."""
        return self._pairs

    @property
    def _views(self) -> list[sp.csr_matrix]:
        """The row blocks ``G_a`` of the stacked matrix as CSR views (no copy of its data)."""
        if self._blocks is None:
            G, n = self._matrix(), self.n
            out = []
            for a in range(self.dim):
                s, e = int(G.indptr[a * n]), int(G.indptr[(a + 1) * n])
                blk = sp.csr_matrix((n, n))
                blk.data, blk.indices = G.data[s:e], G.indices[s:e]
                blk.indptr = G.indptr[a * n:(a + 1) * n + 1] - G.indptr[a * n]
                out.append(blk)
            self._blocks = out
        return self._blocks

    @property
    def components(self) -> list[sp.csr_matrix]:
        """The per-axis ``(n, n)`` matrices ``G_a``: views of the row blocks of :meth:`matrix`
        (they share its data; copy before modifying)."""
        return list(self._views)

    @property
    def _side(self) -> sp.csr_matrix:
        if self._side_cache is None:
            self._side_cache = sp.hstack(self._views, format="csr")
        return self._side_cache

    def release(self) -> bool:
        """Drop the stored matrices to save memory (compiled assembly only: they are rebuilt,
        identical, on next use). Returns whether anything was released."""
        if not self.compiled or self._kernel is None:
            return False
        self._stacked = None
        self._blocks = self._side_cache = None
        return True

    def _matrix(self) -> sp.csr_matrix:
        if self._stacked is None:  # released: only a compiled gradient, which keeps these
            assert self._particles is not None and self._kernel is not None
            self._stacked = _compiled_gradient(self._particles, self.scheme, self._kernel, self.fitted)._stacked
        return self._stacked

    def release_divergence(self) -> None:
        """Drop the cached side-by-side matrix and row-block views (memory); rebuilt on use."""
        self._side_cache = None
        self._blocks = None

    def matrix(self) -> sp.csr_matrix:
        """Stacked gradient matrix: ``(matrix() @ f).reshape(dim, n).T == apply(f)``."""
        return self._matrix()

    def divergence_matrix(self) -> sp.csr_matrix:
        """``(n, dim * n)`` matrix acting on ``q.T.ravel()`` (axis-major), built on first use."""
        return self._side

    def apply(self, f: np.ndarray) -> np.ndarray:
        """Gradient of a particle field ``f`` (n,) -> (n, dim)."""
        f = np.asarray(f, dtype=float)
        if f.shape != (self.n,):
            raise InputError(f"field must have shape ({self.n},), got {f.shape}")
        return (self._matrix() @ f).reshape(self.dim, self.n).T

    def divergence_flat(self, qflat: np.ndarray) -> np.ndarray:
        """``divergence_matrix() @ qflat`` for axis-major ``qflat`` (dim n,), without forming it."""
        n = self.n
        out = self._views[0] @ qflat[:n]
        for a in range(1, self.dim):
            out += self._views[a] @ qflat[a * n:(a + 1) * n]
        return out

    def divergence(self, q: np.ndarray) -> np.ndarray:
        """Divergence of a particle vector field ``q`` (n, dim) -> (n,)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n, self.dim):
            raise InputError(f"vector field must have shape ({self.n}, {self.dim}), got {q.shape}")
        return self.divergence_flat(q.T.ravel())


def pair_vectors(particles: Particles, pairs: Pairs, kernel: Kernel, scheme: str) -> np.ndarray:
    """The pair vectors ``g_ij`` (m, dim) of a scheme (see module docstring)."""
    if scheme not in PAIR_VECTORS:
        raise InputError(f"scheme: unknown scheme {scheme!r}; choose one of {', '.join(SCHEMES)}")
    vectors = PAIR_VECTORS[scheme]
    if vectors is not None:
        return vectors(particles, pairs, kernel)
    n, dim = particles.n, particles.dim
    w = particles.volume[pairs.j] * kernel.W(pairs.r, pairs.h)
    A = np.empty((n, dim, dim))
    for a in range(dim):
        for b in range(a, dim):
            A[:, a, b] = A[:, b, a] = np.bincount(pairs.i, weights=w * pairs.dx[:, a] * pairs.dx[:, b], minlength=n)
    check_moments(particles, pairs.count(n), A)
    Ainv = np.linalg.inv(A)
    return np.einsum("mab,mb->ma", Ainv[pairs.i], pairs.dx) * kernel.W(pairs.r, pairs.h)[:, None]


def gradient_operator(particles: Particles, scheme: str = "fo-ssph", kernel: str | Kernel = "cubic",
                      pairs: Pairs | None = None, compiled: bool | None = None,
                      fitted: np.ndarray | None = None) -> GradientOperator:
    """Assemble the gradient operator of ``scheme`` (one of :data:`SCHEMES`) on ``particles``.

    ``compiled`` (default: when numba is installed, no ``pairs`` are given and the scheme is
    FO-SSPH or SPH) uses the compiled assembly of :mod:`fossph.assembly` (same matrix to
    rounding, a fraction of the time and memory); False forces the reference path.

    ``fitted`` (FO-SSPH only; particle indices, e.g. the flux-wall particles
    ``BoundarySet.flux_particles``): those rows use the intercept-fitted gradient of
    :func:`fitted_rows` instead of the plane pinned through the particle's own value (see
    docs/method.md, "Flux walls at re-entrant corners").
    """
    if scheme not in SCHEMES:
        raise InputError(f"scheme: unknown scheme {scheme!r}; choose one of {', '.join(SCHEMES)}")
    k = get_kernel(kernel, particles.dim)
    if compiled is None:
        compiled = assembly.HAVE_NUMBA and pairs is None and assembly.compiles(scheme)
    if compiled:
        if pairs is not None or not assembly.compiles(scheme):
            raise InputError(f"the compiled assembly builds {' and '.join(assembly.SCHEMES)} from the particles only")
        return _compiled_gradient(particles, scheme, k, fitted)
    if pairs is None:
        pairs = find_pairs(particles, k.support)
    counts = pairs.count(particles.n)
    _check_counts(particles, counts, scheme)
    g = pair_vectors(particles, pairs, k, scheme)
    vg = particles.volume[pairs.j][:, None] * g
    n = particles.n
    comps = []
    for a in range(particles.dim):
        diag = -np.bincount(pairs.i, weights=vg[:, a], minlength=n)
        rows = np.concatenate([pairs.i, np.arange(n)])
        cols = np.concatenate([pairs.j, np.arange(n)])
        vals = np.concatenate([vg[:, a], diag])
        G = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
        G.eliminate_zeros()  # pairs aligned with another axis contribute exact zeros
        comps.append(G)
    op = GradientOperator(_with_fitted(sp.vstack(comps, format="csr"), particles, k, scheme, fitted),
                          scheme, pairs, counts=counts)
    op.fitted = _fitted_index(fitted)
    return op


def _check_counts(particles: Particles, counts: np.ndarray, scheme: str) -> None:
    need = MIN_NEIGHBOURS[scheme](particles.dim)
    if counts.min() < need:
        worst = int(np.argmin(counts))
        pos = ", ".join(f"{c:.6g}" for c in particles.x[worst])
        raise ParticleError(
            f"particle {worst} at ({pos}) has {int(counts[worst])} neighbours within the kernel support "
            f"(needs at least {need}); increase the smoothing factor h/d"
        )


def _compiled_gradient(particles: Particles, scheme: str, k: Kernel, fitted=None) -> GradientOperator:
    """FO-SSPH or SPH through :mod:`fossph.assembly`; only the neighbour counts are kept."""
    indptr, indices = assembly.neighbour_csr(particles, k.support)
    counts = np.diff(indptr).astype(np.int32)
    _check_counts(particles, counts, scheme)
    if assembly.SCHEMES[scheme]:  # SPH: the kernel's derivative
        w = assembly.pair_kernel_values(particles, k, indptr, indices, derivative=True)
        G = assembly.gradient_matrix(particles, indptr, indices, w, None)
    else:
        w = assembly.pair_kernel_values(particles, k, indptr, indices)
        A = assembly.moment_matrices(particles, indptr, indices, w)
        check_moments(particles, counts, A)
        G = assembly.gradient_matrix(particles, indptr, indices, w, np.linalg.inv(A))
    G = _with_fitted(G, particles, k, scheme, fitted)
    op = GradientOperator(G, scheme, particles=particles, support=k.support, counts=counts)
    op._kernel = k
    op.fitted = _fitted_index(fitted)
    return op


def _fitted_index(fitted) -> np.ndarray | None:
    if fitted is None:
        return None
    idx = np.unique(np.asarray(fitted, dtype=np.int64).ravel())
    return idx if idx.size else None


def _with_fitted(G: sp.csr_matrix, particles: Particles, kernel: Kernel, scheme: str, fitted) -> sp.csr_matrix:
    """The stacked gradient ``G`` with the rows of the ``fitted`` particles replaced by :func:`fitted_rows`."""
    idx = _fitted_index(fitted)
    if idx is None:
        return G
    if scheme != "fo-ssph":
        raise InputError(f"fitted gradient rows are an FO-SSPH option (scheme {scheme!r})")
    if idx[0] < 0 or idx[-1] >= particles.n:
        raise InputError(f"fitted rows must index particles 0..{particles.n - 1}")
    n, dim = particles.n, particles.dim
    keep = np.ones(dim * n)
    keep[(np.arange(dim)[:, None] * n + idx[None, :]).ravel()] = 0.0
    out = sp.csr_matrix(sp.diags(keep) @ G + fitted_rows(particles, kernel, idx))
    out.eliminate_zeros()
    out.sort_indices()
    return out


def fitted_rows(particles: Particles, kernel: Kernel, idx: np.ndarray) -> sp.csr_matrix:
    """Intercept-fitted FO-SSPH gradient rows of particles ``idx`` as a stacked ``(dim n, n)`` CSR
    (zero elsewhere).

    FO-SSPH's gradient is the weighted least-squares plane through ``(x_i, T_i)`` (eqs. 16-17).
    Here the plane's value is fitted too, over the neighbours and particle i itself (weights
    ``V_j W_ij`` and ``V_i W(0, h_i)``, the FPM choice): with ``S = sum w``, the weighted mean
    offset ``m = sum_j w_j (x_j - x_i) / S`` and ``A_c = A - S m m^T``,
    ``(grad T)_i = A_c^-1 sum_j w_j (x_j - x_i - m) (T_j - T_i)``. It still reproduces every
    linear field; on a symmetric neighbourhood (``m = 0``) it is FO-SSPH's row.
    """
    from scipy.spatial import cKDTree

    idx = np.asarray(idx, dtype=np.int64)
    n, dim = particles.n, particles.dim
    x, h, vol = particles.x, particles.h, particles.volume
    reach = kernel.support * 0.5 * (h[idx] + h.max())
    near = cKDTree(x).query_ball_point(x[idx], reach)
    rows, cols, vals = [], [], []
    for i, cand in zip(idx, near):
        j = np.asarray(cand, dtype=np.int64)
        j = j[j != i]
        dx = x[j] - x[i]
        r = np.linalg.norm(dx, axis=1)
        hij = 0.5 * (h[i] + h[j])
        inside = r < kernel.support * hij
        j, dx, r, hij = j[inside], dx[inside], r[inside], hij[inside]
        w = vol[j] * kernel.W(r, hij)
        total = w.sum() + vol[i] * float(kernel.W(0.0, h[i]))
        m = (w[:, None] * dx).sum(axis=0) / total
        dc = dx - m
        Ac = np.einsum("m,ma,mb->ab", w, dc, dc) + (total - w.sum()) * np.outer(m, m)
        ev = np.linalg.eigvalsh(Ac)
        if not ev[-1] > 0 or ev[0] / ev[-1] < MIN_MOMENT_RATIO:
            counts = np.zeros(n, dtype=np.int64)
            counts[i] = j.size
            raise moment_error(particles, counts, int(i), "fitted FO-SSPH", f"eigenvalue ratio {max(ev[0] / ev[-1], 0.0):.3g}")
        c = np.linalg.solve(Ac, (w[:, None] * dc).T)  # (dim, m): coefficients on T_j
        for a in range(dim):
            rows.append(np.full(j.size + 1, a * n + i))
            cols.append(np.concatenate([j, [i]]))
            vals.append(np.concatenate([c[a], [-c[a].sum()]]))
    def cat(parts, dt):
        return np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt)

    out = sp.csr_matrix((cat(vals, float), (cat(rows, np.int64), cat(cols, np.int64))), shape=(dim * n, n))
    out.sum_duplicates()
    return out
