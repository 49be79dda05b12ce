r"""Positive (M-matrix) meshless stencils for the conduction term: ``scheme="positive"``.

The conduction term is written directly, with one weight per neighbour,

.. math::

    \nabla\cdot(K\nabla T)_i \approx \sum_j w_{ij}\, \bar k_{ij}\, (T_j - T_i)
        \;-\; \sum_s w_{is} \left(\alpha_s + \beta_s T_i\right),
    \qquad w_{ij} \ge 0,\; w_{is} \ge 0,

where ``K = k_ref(T) Khat`` is the conductivity tensor (per-axis values, ``k_ref`` the first
axis'), ``bar k_ij = (k_ref(T_i) + k_ref(T_j)) / 2`` the pair conductivity and the second sum
runs over the flux-type walls of particle i (outward normal ``n_s``, outward heat flux
``q.n = alpha_s + beta_s T``: :class:`fossph.Flux`, :class:`fossph.Robin`,
:class:`fossph.Convection`). The weights of particle i solve, in coordinates scaled by its
spacing ``d_i``, the moment conditions

.. math::

    \sum_j w_{ij} (x_j - x_i) + \sum_s w_{is}\, \hat K n_s = 0, \qquad
    \sum_j w_{ij} (x_j - x_i)(x_j - x_i)^T = 2 \hat K,

so the stencil is exact for every quadratic field (the normal-derivative column of a wall
particle takes the place of the missing neighbours outside; the known flux moves to the
constant part, a Robin or convection coefficient to the diagonal). Among the non-negative
solutions over the candidates within ``radius * d_i`` the one of least weighted norm
``sum_j w_ij^2 |x_j - x_i|^decay / d_i^decay`` is taken (a small quadratic programme per
particle, solved through its dual by a semismooth Newton method; on lattices once per class of
equal neighbourhoods). Where no candidate set admits a positive stencil the radius is widened
step by step; rows still without one fall back to the weighted least-squares weights (signs
free) and are reported (:attr:`PositiveConduction.stats`), never silently.

Why: off-diagonal entries ``>= 0`` and row sums ``<= 0`` make ``-L`` an M-matrix (weakly
diagonally dominant with non-positive off-diagonal part). By Gershgorin every eigenvalue lies
in a disc centred at ``L_ii <= 0`` with radius ``|L_ii|``: no eigenvalue has a positive real
part, on any particle set; the semi-discrete maximum principle holds; forward Euler, the
predictor-corrector and RK4 are stable for ``dt <= c / max_i(-L_ii)`` with ``c = 1, 1, 1.39``
(each method's stability region contains the disc ``|z + c| <= c``), computed without an
eigenvalue solve; ``C - dt L`` is an M-matrix for every implicit step. See docs/method.md.

References
----------
- B. Seibold, "Minimal positive stencils in meshfree finite difference methods for the Poisson
  equation", Comput. Methods Appl. Mech. Eng. 198 (2008) 592-601.
- J. Kuhnert, "General smoothed particle hydrodynamics", PhD thesis, Kaiserslautern (1999); the
  generalised finite differences of the Finite Pointset Method (Fraunhofer MESHFREE).
- L. Collatz, "The numerical treatment of differential equations", Springer (1960), for the
  discrete maximum principle of positive difference stencils.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import _positive_kernels as _pk
from .boundary import BoundarySet
from .errors import InputError, ParticleError
from .material import Conductivity
from .particles import Particles

#: candidate radius in local spacings (2.2 d: the support of the paper's h = 1.1 d cubic kernel)
RADIUS = 2.2
#: radii tried, in local spacings, where a neighbourhood admits no positive stencil
WIDER = (3.3, 4.4)
#: preference of near candidates: weights are penalised by ``(r / d)^decay``
DECAY = 8.0
#: quantum of the scaled offsets that decide which rows share one stencil (lattice classes)
CLASS_QUANTUM = 1e-7
#: explicit stability constants ``c`` (``dt <= c / max(-L_ii)``) per integrator: the disc
#: ``|z + c| <= c`` lies in each method's stability region
DISC_LIMIT = {"euler": 1.0, "pc": 1.0, "rk4": 1.3926}


def _candidates(particles: Particles, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """CSR ``(indptr, indices)`` of the particles within ``radius (d_i + d_j) / 2`` of each."""
    from . import assembly

    wide = particles.with_smoothing(radius / 2.0)
    if assembly.HAVE_NUMBA:
        return assembly.neighbour_csr(wide, 2.0)  # int32 column indices below 2^31 particles
    from .neighbors import find_pairs

    pairs = find_pairs(wide, 2.0)
    indptr = np.zeros(particles.n + 1, dtype=np.int64)
    np.cumsum(pairs.count(particles.n), out=indptr[1:])
    return indptr, np.ascontiguousarray(pairs.j, dtype=np.int64)


def _wall_normals(particles: Particles, boundaries: BoundarySet):
    """Flux-type wall normals by particle: ``nptr`` (n+1,), ``nrm`` (q, dim), and ``order``
    (q,), the position of each entry in the group-major order of ``boundaries.coefficients``."""
    n, dim = particles.n, particles.dim
    owner, normals = [], []
    for idx, N, _, _ in boundaries.groups:
        owner.append(np.repeat(idx, N.shape[1]))
        normals.append(N.reshape(-1, dim))
    if not owner:
        return np.zeros(n + 1, dtype=np.int64), np.zeros((0, dim)), np.zeros(0, dtype=np.int64)
    owner = np.concatenate(owner)
    order = np.argsort(owner, kind="stable")
    nptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=nptr[1:])
    return nptr, np.ascontiguousarray(np.concatenate(normals)[order]), order


def conductivity_shape(k: Conductivity, dim: int) -> np.ndarray | None:
    """``Khat = diag(k_a / k_0)`` when the per-axis ratios do not depend on T, else None."""
    if k.is_constant:
        c = np.broadcast_to(np.asarray(k.constant, dtype=float), (dim,))
        return np.diag(c / c[0])
    funcs = k.funcs
    if all(f is funcs[0] for f in funcs):
        return np.eye(dim)
    coef = getattr(k, "coefficients", None)
    if coef is not None:
        th, be, ga = (np.broadcast_to(np.asarray(c, dtype=float), (dim,)) for c in coef)
        ratio = th / th[0]
        if np.allclose(be, ratio * be[0], rtol=1e-13, atol=0) and np.allclose(ga, ratio * ga[0], rtol=1e-13, atol=0):
            return np.diag(ratio)
    return None


class PositiveConduction:
    """The positive-stencil conduction operator on a particle set (see the module docstring).

    Parameters
    ----------
    particles, boundaries : the particles and their compiled wall conditions.
    conductivity : the material's :class:`fossph.material.Conductivity` (for ``dim`` axes).
    free : (n,) bool, the particles whose rate is computed (non-Dirichlet).
    radius : candidate radius in local spacings; ``decay``: preference of near candidates.
    rows : optional (r,) particle indices: build only these rows (others are zero), e.g. the
        particles a process owns in a parallel run.

    ``matrix(k)``, ``apply(T, k, t)`` and ``jacobian(T, k, kp, t)`` give the operator, its
    value and its derivative; ``diagonal_bound(k, t)`` the Gershgorin centres ``-L_ii``;
    ``stats`` the stencil statistics.
    """

    name = "positive"
    #: the operator has non-negative off-diagonal weights and non-positive row sums on every row
    #: that found a positive stencil (see ``stats["fallback"]`` for those that did not)
    m_matrix = True

    def __init__(self, particles: Particles, boundaries: BoundarySet, conductivity: Conductivity,
                 free: np.ndarray | None = None, radius: float = RADIUS, decay: float = DECAY,
                 rows: np.ndarray | None = None):
        if not (np.isfinite(radius) and radius > 1.0):
            raise InputError(f"positive stencil radius must be > 1 local spacing, got {radius!r}")
        if not (np.isfinite(decay) and decay >= 0.0):
            raise InputError(f"positive stencil decay must be >= 0, got {decay!r}")
        self.particles = particles
        self.boundaries = boundaries
        self.n, self.dim = particles.n, particles.dim
        self.free = np.ones(self.n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
        self.radius, self.decay = float(radius), float(decay)
        khat = conductivity_shape(conductivity, self.dim)
        if khat is None:
            raise InputError(
                "scheme 'positive' needs per-axis conductivities whose ratios do not depend on T "
                "(k_a(T) = c_a k(T)); use one temperature dependence for every axis")
        self.khat = np.ascontiguousarray(khat)
        want = self.free.copy()
        if rows is not None:
            sel = np.zeros(self.n, dtype=bool)
            sel[np.asarray(rows, dtype=np.int64)] = True
            want &= sel
        self.rows = np.flatnonzero(want).astype(np.int64)
        self._build()

    # -- stencils ---------------------------------------------------------------------------
    def _build(self) -> None:
        p = self.particles
        x = np.ascontiguousarray(p.x, dtype=float)
        s = np.ascontiguousarray(p.spacing, dtype=float)
        indptr, indices = _candidates(p, self.radius)
        nptr, nrm, order = _wall_normals(p, self.boundaries)
        self._wall_order = order
        data = np.zeros(indices.size)
        wn = np.zeros(nrm.shape[0])
        status = np.full(self.n, _pk.SKIPPED, dtype=np.int64)
        rows = self.rows
        classes = 0
        if rows.size:
            keys = _pk.row_keys(x, s, indptr, indices, rows, nptr, nrm, CLASS_QUANTUM)
            _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
            reps = rows[first]
            classes = reps.size
            _pk.solve_rows(x, s, indptr, indices, reps, nptr, nrm, self.khat, self.decay, data, wn, status)
            if reps.size < rows.size:
                _pk.copy_classes(x, s, indptr, indices, rows, reps[inverse.ravel()], nptr, nrm, data, wn,
                                 status, 1e3 * CLASS_QUANTUM)
                lone = rows[status[rows] == _pk.SKIPPED]
                if lone.size:
                    classes += lone.size
                    _pk.solve_rows(x, s, indptr, indices, lone, nptr, nrm, self.khat, self.decay, data, wn, status)
        failed = rows[status[rows] != _pk.OK]
        extra = self._widen(failed, x, s, nptr, nrm, wn, status)
        # final pattern: base candidates of the rows that succeeded there, wider sets elsewhere
        keep_row = np.zeros(self.n, dtype=bool)
        keep_row[rows] = True
        keep_row[failed] = False
        counts = np.diff(indptr)
        rowp = np.repeat(np.arange(self.n, dtype=indices.dtype), counts)
        mask = keep_row[rowp] & (data > 0.0)
        if not extra:  # the candidates' CSR pattern, zeros dropped (already sorted by column)
            kept = np.zeros(self.n + 1, dtype=np.int64)
            np.cumsum(np.bincount(rowp[mask], minlength=self.n), out=kept[1:])
            W = sp.csr_matrix((data[mask] / s[rowp[mask]] ** 2, indices[mask], kept), shape=(self.n, self.n))
        else:
            r_all, c_all, v_all = [rowp[mask]], [indices[mask]], [data[mask]]
            for i, (cand, w) in extra.items():
                nz = w != 0.0
                r_all.append(np.full(np.count_nonzero(nz), i, dtype=np.int64))
                c_all.append(cand[nz])
                v_all.append(w[nz])
            r = np.concatenate(r_all)
            v = np.concatenate(v_all) / s[r] ** 2
            W = sp.csr_matrix((v, (r, np.concatenate(c_all))), shape=(self.n, self.n))
            W.sum_duplicates()
        W.sort_indices()
        del rowp, mask, data
        self.W = W
        self._rowp_cache: np.ndarray | None = None
        self._rowsum = np.asarray(W.sum(axis=1)).ravel()
        # wall weights in the group-major order of BoundarySet.coefficients
        owner = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(nptr))
        wn_group = np.empty_like(wn)
        wn_group[order] = wn / s[owner]
        self._wall_rows = np.empty(owner.size, dtype=np.int64)
        self._wall_rows[order] = owner
        keep_wall = np.isin(self._wall_rows, rows)
        self._wall_w = np.where(keep_wall, wn_group, 0.0)
        hopeless = rows[status[rows] == _pk.INFEASIBLE]
        if hopeless.size:  # fewer candidates than conditions even at the widest radius
            raise positive_error(p, int(hopeless[0]), hopeless.size)
        fallback = np.flatnonzero(status == _pk.FALLBACK)
        nnz = np.diff(W.indptr)[rows] + 1 if rows.size else np.zeros(0)
        self.stats = {
            "rows": int(rows.size),
            "classes": int(classes),
            "nnz_per_row": float(nnz.mean()) if nnz.size else 0.0,
            "nnz_max": int(nnz.max()) if nnz.size else 0,
            "radius": self.radius,
            "widened": int(failed.size - fallback.size),
            "fallback": fallback,
            "negative_weights": int(np.count_nonzero(W.data < 0.0) + np.count_nonzero(self._wall_w < 0.0)),
        }
        _, beta = self._wall_coefficients(0.0)
        self.m_matrix = (fallback.size == 0 and self.stats["negative_weights"] == 0
                         and not np.any((self._wall_w > 0.0) & (beta < 0.0))
                         and not self.boundaries.time_dependent()[1])

    def _widen(self, failed, x, s, nptr, nrm, wn, status):
        """Stencils of the rows ``failed`` over wider candidate sets (then least squares, reported)."""
        extra: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if failed.size == 0:
            return extra
        from scipy.spatial import cKDTree

        tree = cKDTree(x)
        for k, rad in enumerate(WIDER):
            last = k == len(WIDER) - 1
            still = []
            for i in failed:
                cand = np.asarray(tree.query_ball_point(x[i], rad * s[i]), dtype=np.int64)
                cand = np.sort(cand[cand != i])
                nr = nrm[nptr[i]:nptr[i + 1]]
                w = np.empty(cand.size + nr.shape[0])
                st = _pk.stencil(x, s, int(i), cand, np.ascontiguousarray(nr), self.khat, self.decay, w, last)
                if st == _pk.INFEASIBLE and not last:
                    still.append(i)
                    continue
                status[i] = st
                extra[int(i)] = (cand, w[:cand.size].copy())
                wn[nptr[i]:nptr[i + 1]] = w[cand.size:]
            failed = np.asarray(still, dtype=np.int64)
            if failed.size == 0:
                break
        return extra

    def fallback_text(self, limit: int = 3) -> str:
        """A line naming the rows without a positive stencil ('' when there are none)."""
        fb = self.stats["fallback"]
        if fb.size == 0:
            return ""
        where = "; ".join(f"particle {i} at (" + ", ".join(f"{c:.4g}" for c in self.particles.x[i]) + ")"
                          for i in fb[:limit])
        more = f" and {fb.size - limit} more" if fb.size > limit else ""
        return (f"{fb.size} row(s) found no positive stencil within {WIDER[-1]:g} spacings and use "
                f"least-squares weights (not an M-matrix there): {where}{more}")

    @property
    def _rowp(self) -> np.ndarray:
        """The row of every stored weight (built on first use: only a varying conductivity needs it)."""
        if self._rowp_cache is None:
            self._rowp_cache = np.repeat(np.arange(self.n, dtype=self.W.indices.dtype), np.diff(self.W.indptr))
        return self._rowp_cache

    # -- the operator -----------------------------------------------------------------------
    def _wall_coefficients(self, t: float):
        """(alpha, beta) of every wall entry, in group-major order."""
        coefs = self.boundaries.coefficients(t)
        if not coefs:
            return np.zeros(0), np.zeros(0)
        return (np.concatenate([a.ravel() for a, _ in coefs]), np.concatenate([b.ravel() for _, b in coefs]))

    @staticmethod
    def _kref(k, n: int) -> np.ndarray:
        """The reference (first-axis) conductivity per particle (n,) from a number, (dim,) or (n, dim)."""
        k = np.asarray(k, dtype=float)
        if k.ndim == 2:
            return k[:, 0]
        if k.ndim == 1 and k.size != n:
            return np.full(n, float(k[0]))
        return np.broadcast_to(k, (n,)) if k.ndim == 0 else k

    def _is_uniform(self, kref: np.ndarray) -> bool:
        return kref.strides == (0,) or bool(np.all(kref == kref[0]))

    def matrix(self, k, t: float = 0.0) -> sp.csr_matrix:
        """The (n, n) operator for a constant conductivity ``k`` ((dim,) per axis; the Robin /
        convection coefficients at time t on the diagonal, the known fluxes left out)."""
        kref = float(np.atleast_1d(np.asarray(k, dtype=float))[0])
        diag = -kref * self._rowsum
        if self._wall_w.size:
            _, beta = self._wall_coefficients(t)
            diag -= np.bincount(self._wall_rows, weights=self._wall_w * beta, minlength=self.n)
        L = sp.csr_matrix(kref * self.W + sp.diags(diag))
        L.sort_indices()
        return L

    def apply(self, T: np.ndarray, k, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``div(K grad T)`` (n,) with per-particle conductivity ``k`` ((n, dim), or constant); zero
        on rows not built. ``homogeneous`` drops the known fluxes (the linearised operator)."""
        kref = self._kref(k, self.n)
        W = self.W
        if self._is_uniform(kref):
            out = float(kref[0]) * (W @ T - self._rowsum * T)
        else:
            cols = W.indices
            pair = W.data * (0.5 * (kref[self._rowp] + kref[cols])) * (T[cols] - T[self._rowp])
            out = np.bincount(self._rowp, weights=pair, minlength=self.n)
        if self._wall_w.size:
            alpha, beta = self._wall_coefficients(t)
            v = beta * T[self._wall_rows]
            if not homogeneous:
                v = v + alpha
            out -= np.bincount(self._wall_rows, weights=self._wall_w * v, minlength=self.n)
        return out

    def jacobian(self, T: np.ndarray, k, kp, t: float = 0.0) -> sp.csr_matrix:
        """``d apply(T) / dT`` (n, n) for conductivity values ``k`` and derivatives ``kp`` (n, dim)."""
        kref, dref = self._kref(k, self.n), self._kref(kp, self.n)
        W = self.W
        i, j = self._rowp, W.indices
        dT = T[j] - T[i]
        off = W.data * (0.5 * (kref[i] + kref[j]) + 0.5 * dref[j] * dT)
        diag = np.bincount(i, weights=W.data * (-0.5 * (kref[i] + kref[j]) + 0.5 * dref[i] * dT), minlength=self.n)
        if self._wall_w.size:
            _, beta = self._wall_coefficients(t)
            diag -= np.bincount(self._wall_rows, weights=self._wall_w * beta, minlength=self.n)
        J = sp.csr_matrix((off, j, W.indptr), shape=(self.n, self.n)) + sp.diags(diag)
        return sp.csr_matrix(J)

    def diagonal_bound(self, k, t: float = 0.0) -> np.ndarray:
        """``-L_ii >= 0`` (n,) for conductivity ``k``: every eigenvalue of the operator lies in a
        disc of this radius centred at ``L_ii`` (Gershgorin)."""
        kref = np.broadcast_to(self._kref(k, self.n), (self.n,))
        out = np.asarray(self.W @ kref, dtype=float) * 0.5 + 0.5 * kref * self._rowsum
        if self._is_uniform(kref):
            out = float(kref[0]) * self._rowsum
        if self._wall_w.size:
            _, beta = self._wall_coefficients(t)
            out = out + np.bincount(self._wall_rows, weights=self._wall_w * np.maximum(beta, 0.0), minlength=self.n)
        return out


def positive_error(particles: Particles, i: int, count: int = 1) -> ParticleError:
    """The one-line refusal for a particle whose neighbourhood cannot give any second-order stencil."""
    pos = ", ".join(f"{c:.6g}" for c in particles.x[i])
    more = f" (and {count - 1} other particle(s))" if count > 1 else ""
    return ParticleError(f"positive stencil: particle {i} at ({pos}){more} has too few neighbours within "
                         f"{WIDER[-1]:g} local spacings for a second-order stencil; is it isolated, or on an "
                         f"untagged wall?")
