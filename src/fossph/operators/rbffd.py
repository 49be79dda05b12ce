r"""Fourth-order meshless stencils for ``div(Khat grad Phi)`` on scattered particles (issue 16).

Every free particle ``i`` gets a stencil of its ``m`` nearest particles (a KD-tree;
ties of the m-th distance are kept, so that lattice stencils stay symmetric) and, where it lies on
flux-type walls (:class:`fossph.Flux`, :class:`fossph.Robin`, :class:`fossph.Convection`), one
Hermite datum per wall: the conormal derivative ``(Khat n_s . grad Phi)(x_i)`` at the particle
itself, ``n_s`` the outward normal of wall s. The weights make

.. math::

    (\nabla\cdot\hat K\nabla\Phi)(x_i) \approx \sum_j w_{ij}\,\Phi_j - r_i\,\Phi_i
        + \sum_s w_{is}\,(\hat K n_s\cdot\nabla\Phi)(x_i),
    \qquad r_i = \sum_{j\ne i} w_{ij},

exact for every polynomial of total degree ``degree`` (default 4: 15 terms in 2D, 35 in 3D),
so the flux condition sits inside the stencil on flux walls; the known flux goes to the
right-hand side, a Robin / convection coefficient to the diagonal (exactly as for
:class:`fossph.operators.positive.PositiveConduction`: the wall column ``wall_w``).

Two constructions (``method``):

* ``"gfd"`` (default): the weighted least-norm polynomial (generalised finite difference)
  stencil, ``w = Omega P (P^T Omega P)^{-1} L p`` with ``Omega_j = (1 + r_j^2)^{-decay/2}``
  (``r_j`` in local spacings; positive.py's moment conditions taken to degree 4, without the sign
  constraint), compiled (:mod:`fossph.operators._rbffd_kernels`, a Cholesky solve of the
  npoly x npoly Gram matrix per row).
* ``"phs"``: polyharmonic-spline RBF-FD, ``phi = r^3`` augmented with the same polynomials
  (Flyer, Fornberg, Bayona, Barnett, J. Comput. Phys. 321 (2016) 21-38; Bayona, Flyer, Fornberg,
  Barnett, J. Comput. Phys. 332 (2017) 257-273), with the Hermite (conormal) datum in the
  interpolant as in Wright and Fornberg, J. Comput. Phys. 212 (2006) 99-123; the saddle-point
  system ``[[A, P], [P^T, 0]] [w; lam] = [L phi; L p]`` of each row is solved in numpy batches
  (rows of equal neighbourhoods, e.g. on lattices, once per class).

Why the default (measured, steady manufactured solutions, 2D, 17^2 / 33^2 / 65^2): both reach
order 4 (slopes 3.8-4.9) on lattices and +-0.2 d jitter; the least-norm errors are 1.5-3x smaller,
its spectral radius is 3-4x smaller (``|lambda| h^2 ~ 10`` against 29-41 for PHS on 21^2-41^2 sets,
i.e. a better-conditioned implicit matrix and a 3-4x larger explicit step), its 1D results on
jittered particles are regular where PHS's are not (flux walls: slopes 6.7 then 2.1), and it
costs an npoly x npoly solve per row instead of (m + npoly)^2 (1e5 particles in 2D: ~1.7-2.6 s
on one loaded core against > 4 s). Neither showed an eigenvalue with positive real part.

Where a neighbourhood does not determine the fit (a Cholesky pivot below :data:`PIVOT` of its
diagonal, e.g. lattice particles next to a 3D wall whose stencil sees only four planes) the
stencil is widened (:data:`WIDEN`; counted in ``stats["widened"]``) and refused with a
:class:`fossph.errors.ParticleError` if it never is.

Stability: the weights are not positive, so eigenvalues with positive real part are possible on
irregular sets. None was found by dense eigen-solves (largest real part of ``L h^2`` negative,
equal to the physical slowest mode) on 2D lattices and +-0.2 d / +-0.3 d jittered sets (21^2,
three seeds; 41^2 and anisotropic 31^2) with Dirichlet, insulated, flux and Robin walls, nor on
3D 9^3 / 11^3 sets, so no remedy is applied by default. ``hyperviscosity = gamma`` adds
``gamma (-1)^(k+1) s_i^(2k) Delta^k`` (k = ``hyper_order``, default 2; ``Delta^k`` built on the
same stencils by the least-norm construction, exact for polynomials of degree 2k), the scaling of
Fornberg and Lehto (J. Comput. Phys. 230 (2011) 2270-2285) and Flyer et al. (2016), which keeps
the order (the added term is O(h^(2k)) on smooth fields); it is reported in ``stats``. (The
diffusion-scaled alternative ``s^(2k-2)`` damps grid modes at the 1/h^2 scale but measured
order 2: gamma = 0.02 gave slopes 1.9-2.0.) :func:`growing_modes` is the dense check.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..boundary import BoundarySet
from ..errors import InputError, ParticleError
from ..particles import Particles
from . import _rbffd_kernels as _rk
from .positive import _wall_normals

#: stencil size in multiples of the number of polynomial terms (before the lattice-tie extension),
#: per dimension: in 3D the one-sided wall stencils need ~3x (measured: 2x gives an erratic max error
#: on jittered boxes with flux walls, 3.8e-4 / 1.0e-3 / 3.5e-4 at 13^3 / 17^3 / 21^3; 100 points give
#: 3.6e-4 / 9.9e-5 / 4.2e-5)
STENCIL_FACTOR = {1: 2.0, 2: 2.0, 3: 2.9}
#: polyharmonic power (odd)
PHS_POWER = 3
#: least-norm preference of near points (``"gfd"`` and the hyperviscosity rows)
DECAY = 8.0
#: stencil sizes tried (multiples of ``stencil``) where a neighbourhood does not determine the fit
WIDEN = (1.0, 1.5, 2.0, 3.0)
#: a Cholesky pivot below this fraction of its diagonal marks the fit as undetermined (scaled monomials)
PIVOT = 1e-9
#: rows solved per batch (bounds the memory of the dense systems)
CHUNK = 4096
#: offsets (in local spacings) are rounded to this quantum to find rows with equal neighbourhoods
CLASS_QUANTUM = 1e-7
#: relative tolerance of the distance ties kept at the stencil's edge
TIE = 1e-6
METHODS = ("phs", "gfd")


def exponents(dim: int, degree: int) -> np.ndarray:
    """Monomial exponents (npoly, dim) of total degree <= ``degree``, ordered by degree."""
    out = []
    for deg in range(degree + 1):
        def rec(prefix, left, axes):
            if axes == 1:
                out.append(prefix + [left])
                return
            for e in range(left, -1, -1):
                rec(prefix + [e], left - e, axes - 1)
        rec([], deg, dim)
    return np.array(out, dtype=np.int64).reshape(-1, dim)


def _monomials(z: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """Monomials at the points ``z`` (..., dim): (..., npoly)."""
    out = np.ones(z.shape[:-1] + (exps.shape[0],))
    for a in range(exps.shape[1]):
        top = int(exps[:, a].max())
        powers = [np.ones(z.shape[:-1])]
        for _ in range(top):
            powers.append(powers[-1] * z[..., a])
        P = np.stack(powers, axis=-1)  # (..., top+1)
        out *= P[..., exps[:, a]]
    return out


def _laplacian_power_at_zero(exps: np.ndarray, khat_diag: np.ndarray, k: int) -> np.ndarray:
    """``(div Khat grad)^k`` of every monomial at the origin (npoly,)."""
    out = np.zeros(exps.shape[0])
    for l, e in enumerate(exps):
        if e.sum() != 2 * k or np.any(e % 2):
            continue
        half = e // 2
        coef = math.factorial(k) / np.prod([math.factorial(int(h)) for h in half])
        out[l] = coef * np.prod([math.factorial(int(v)) * khat_diag[a] ** half[a] for a, v in enumerate(e)])
    return out


def _conormal_at_zero(exps: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``c . grad`` of every monomial at the origin, for conormals ``c`` (..., dim): (..., npoly)."""
    out = np.zeros(c.shape[:-1] + (exps.shape[0],))
    for l, e in enumerate(exps):
        if e.sum() == 1:
            out[..., l] = c[..., int(np.argmax(e))]
    return out


# -- neighbourhoods ---------------------------------------------------------------------------
def _neighbourhoods(x: np.ndarray, s: np.ndarray, rows: np.ndarray, m: int, cap: int, tree: cKDTree,
                    members: np.ndarray | None = None):
    """Nearest neighbours of ``rows``: (idx (r, cap) with the particle itself first, size (r,)).

    The first ``m`` (the particle included) are kept, and those further ones tied with the m-th
    distance (up to ``cap``), so that stencils on lattices are symmetric. ``members``: the tree holds
    only these particles (the candidates of one material), its indices are mapped back through them."""
    total = x.shape[0] if members is None else members.size
    k = min(cap, total)
    if k < m:
        raise ParticleError(f"fourth-order stencil: {total} particles, fewer than the {m} a stencil needs")
    dist, idx = tree.query(x[rows], k=k)
    dist = dist.reshape(rows.size, k)
    idx = idx.reshape(rows.size, k).astype(np.int64)
    if members is not None:
        idx = members[idx]
    # the particle itself first (coincident particles would make a stencil singular)
    if np.any(dist[:, 1] <= 1e-12 * s[rows]):
        bad = rows[int(np.argmax(dist[:, 1] <= 1e-12 * s[rows]))]
        raise ParticleError(f"fourth-order stencil: particle {bad} coincides with another particle")
    self_pos = np.argmax(idx == rows[:, None], axis=1)
    swap = self_pos != 0
    if np.any(swap):
        r = np.flatnonzero(swap)
        idx[r, self_pos[r]] = idx[r, 0]
        idx[r, 0] = rows[r]
    edge = dist[:, m - 1:m] * (1.0 + TIE) + 1e-14 * s[rows][:, None]
    size = np.maximum(np.count_nonzero(dist <= edge, axis=1), m)
    return idx, size


def _with_faces(nptr: np.ndarray, nrm: np.ndarray, index: np.ndarray, normal: np.ndarray):
    """The wall normals by particle (``nptr``, ``nrm``) with the further data ``index`` / ``normal``
    merged in, each particle's wall entries first: ``(nptr, nrm, from_wall, from_face)``, the last two
    the positions of the wall entries (in their order) and of the further ones (in theirs)."""
    n = nptr.size - 1
    if index.size == 0:
        return nptr, nrm, np.arange(nrm.shape[0]), np.zeros(0, dtype=np.int64)
    owner = np.concatenate([np.repeat(np.arange(n), np.diff(nptr)), index])
    order = np.argsort(owner, kind="stable")
    where = np.empty(order.size, dtype=np.int64)
    where[order] = np.arange(order.size)
    out = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=out[1:])
    q = nrm.shape[0]
    return out, np.ascontiguousarray(np.concatenate([nrm, normal])[order]), where[:q], where[q:]


def _canonical(z: np.ndarray, idx: np.ndarray):
    """Sort neighbours 1.. of every row by their (coarsely quantized) offset: rows with equal
    neighbourhoods then list them in the same order."""
    q = np.clip(np.rint(z[:, 1:] * 2.0**14), -(2**20) + 1, 2**20 - 1).astype(np.int64) + 2**20
    key = np.zeros(q.shape[:2], dtype=np.int64)
    for a in range(z.shape[2]):
        key = (key << 21) | q[..., a]
    order = np.argsort(key, axis=1, kind="stable") + 1
    order = np.concatenate([np.zeros((z.shape[0], 1), dtype=np.int64), order], axis=1)
    return np.take_along_axis(z, order[..., None], axis=1), np.take_along_axis(idx, order, axis=1)


def _classes(z: np.ndarray, c: np.ndarray):
    """(first, inverse): one representative per class of equal scaled neighbourhoods."""
    g = z.shape[0]
    if g <= 1:
        return np.arange(g), np.zeros(g, dtype=np.int64)
    parts = [z.reshape(g, -1)]
    if c.size:
        parts.append(c.reshape(g, -1))
    key = np.ascontiguousarray(np.rint(np.concatenate(parts, axis=1) / CLASS_QUANTUM).astype(np.int64))
    view = key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).ravel()
    _, first, inverse = np.unique(view, return_index=True, return_inverse=True)
    return first, inverse.ravel()


# -- weights of one batch ------------------------------------------------------------------------
def phs_weights(z: np.ndarray, c: np.ndarray, exps: np.ndarray, khat_diag: np.ndarray,
                power: int = PHS_POWER):
    """PHS + polynomial RBF-FD weights of ``div(Khat grad)`` at the origin.

    ``z`` (g, m, dim): offsets (the centre first, at 0), scaled; ``c`` (g, q, dim): conormals
    ``Khat n_s`` of the Hermite data at the centre. Returns ``(w (g, m), ws (g, q))``."""
    g, m, dim = z.shape
    q = c.shape[1]
    npoly = exps.shape[0]
    p = power
    diff = z[:, :, None, :] - z[:, None, :, :]
    r = np.sqrt(np.einsum("gjkd,gjkd->gjk", diff, diff))
    M = m + q + npoly
    A = np.zeros((g, M, M))
    A[:, :m, :m] = r**p
    r0 = np.sqrt(np.einsum("gjd,gjd->gj", z, z))  # distance to the centre
    if q:
        # B_s^y phi(|z_j - y|) at y = 0: -p r^(p-2) z_j . c_s
        H = -p * r0[:, :, None] ** (p - 2) * np.einsum("gjd,gsd->gjs", z, c)
        A[:, :m, m:m + q] = H
        A[:, m:m + q, :m] = H.transpose(0, 2, 1)
        # B_s^x B_t^y phi(|x - y|) at x = y = 0 vanishes for p >= 3
    P = _monomials(z, exps)
    A[:, :m, m + q:] = P
    A[:, m + q:, :m] = P.transpose(0, 2, 1)
    if q:
        Pc = _conormal_at_zero(exps, c)
        A[:, m:m + q, m + q:] = Pc
        A[:, m + q:, m:m + q] = Pc.transpose(0, 2, 1)
    b = np.zeros((g, M))
    with np.errstate(divide="ignore", invalid="ignore"):
        zk = np.einsum("gjd,d,gjd->gj", z, khat_diag, z)
        bphi = p * r0 ** (p - 2) * khat_diag.sum() + p * (p - 2) * np.where(r0 > 0, r0 ** (p - 4) * zk, 0.0)
    b[:, :m] = bphi
    b[:, m + q:] = _laplacian_power_at_zero(exps, khat_diag, 1)
    sol = np.linalg.solve(A, b[..., None])[..., 0]
    return sol[:, :m], sol[:, m:m + q]


def gfd_weights(z: np.ndarray, c: np.ndarray, exps: np.ndarray, target: np.ndarray, decay: float = DECAY):
    """Least-norm polynomial weights: minimise ``sum_j w_j^2 / omega_j`` subject to exactness on
    the monomials ``exps`` (``target`` (npoly,) their operator at the origin). Returns (w, ws)."""
    g, m, dim = z.shape
    q = c.shape[1]
    P = _monomials(z, exps)
    if q:
        P = np.concatenate([P, _conormal_at_zero(exps, c)], axis=1)
    r2 = np.einsum("gjd,gjd->gj", z, z)
    om = (1.0 + r2) ** (-0.5 * decay)
    if q:
        om = np.concatenate([om, np.ones((g, q))], axis=1)
    OP = P * om[..., None]
    G = np.matmul(OP.transpose(0, 2, 1), P)
    lam = np.linalg.solve(G, np.broadcast_to(target, (g, target.size))[..., None])
    w = np.matmul(OP, lam)[..., 0]
    return w[:, :m], w[:, m:]


class RBFFDLaplacian:
    """Fourth-order ``div(Khat grad)`` on a particle set (see the module docstring).

    Parameters
    ----------
    particles, boundaries : the particles and their compiled wall conditions.
    khat : per-axis conductivity ratios (dim,) (a diagonal ``Khat``; a scalar is isotropic).
    free : (n,) bool, the rows to build (non-Dirichlet particles); other rows are zero.
    degree : polynomial degree the stencils are exact for (4: fourth order).
    method : ``"gfd"`` (least-norm polynomial, default) or ``"phs"`` (polyharmonic spline + polynomials).
    stencil : stencil size (the particle included); default ``STENCIL_FACTOR[dim] * npoly - 1``
        (9 in 1D, 29 in 2D, 100 in 3D at degree 4), extended by the ties of its last distance.
    hyperviscosity : ``gamma`` of the added ``gamma (-1)^(k+1) s_i^(2k) Delta^k`` (0: none).
    hyper_order : ``k``.
    candidates : (n,) bool, the particles a stencil may use (None: every particle): the particles of
        one material and its interfaces (:mod:`fossph.operators.fourth_materials`); every row must be one.
    faces : ``(index (f,), normal (f, dim))``, further Hermite data, a conormal derivative
        ``(Khat n . grad Phi)(x_i)`` at particle ``index[e]`` with the outward normal ``normal[e]``
        (an interface seen from one side); their weights are ``face_w`` (f,) (zero on rows not built).

    Attributes ``W`` (off-diagonal weights, csr, zero diagonal, sorted indices), ``rowsum``,
    ``wall_rows`` / ``wall_w`` (the conormal column, group-major order of
    ``BoundarySet.coefficients``), ``stats``.
    """

    name = "rbffd"
    m_matrix = False

    def __init__(self, particles: Particles, boundaries: BoundarySet, khat=1.0, free: np.ndarray | None = None,
                 degree: int = 4, method: str = "gfd", stencil: int | None = None, power: int = PHS_POWER,
                 hyperviscosity: float = 0.0, hyper_order: int = 2, decay: float = DECAY,
                 candidates: np.ndarray | None = None, faces: tuple[np.ndarray, np.ndarray] | None = None):
        if method not in METHODS:
            raise InputError(f"stencil method must be one of {', '.join(METHODS)}, got {method!r}")
        if int(degree) != degree or degree < 2:
            raise InputError(f"stencil degree must be an integer >= 2, got {degree!r}")
        if power % 2 != 1 or power < 3:
            raise InputError(f"polyharmonic power must be odd and >= 3, got {power!r}")
        self.particles, self.boundaries = particles, boundaries
        self.n, self.dim = particles.n, particles.dim
        kd = np.broadcast_to(np.asarray(khat, dtype=float), (self.dim,)).copy()
        if kd.ndim != 1 or np.any(~np.isfinite(kd)) or np.any(kd <= 0):
            raise InputError(f"khat must be positive per-axis ratios, got {khat!r}")
        self.khat = kd
        self.free = np.ones(self.n, dtype=bool) if free is None else np.asarray(free, dtype=bool).copy()
        self.candidates = None if candidates is None else np.flatnonzero(np.asarray(candidates, dtype=bool))
        if faces is None:
            faces = (np.zeros(0, dtype=np.int64), np.zeros((0, self.dim)))
        self.faces = (np.asarray(faces[0], dtype=np.int64).ravel(),
                      np.asarray(faces[1], dtype=float).reshape(-1, self.dim))
        self.degree, self.method, self.power = int(degree), method, int(power)
        self.exps = exponents(self.dim, self.degree)
        npoly = self.exps.shape[0]
        self.stencil = int(stencil) if stencil is not None else max(int(round(STENCIL_FACTOR[self.dim] * npoly)) - 1, npoly + 1)
        if self.stencil < npoly:
            raise InputError(f"stencil of {self.stencil} particles is smaller than the {npoly} polynomial terms")
        self.hyperviscosity, self.hyper_order, self.decay = float(hyperviscosity), int(hyper_order), float(decay)
        if self.hyperviscosity and 2 * self.hyper_order > self.degree + 2 and self.stencil < exponents(
                self.dim, 2 * self.hyper_order).shape[0]:
            raise InputError(f"hyperviscosity of order {hyper_order} needs stencils of at least "
                             f"{exponents(self.dim, 2 * self.hyper_order).shape[0]} particles")
        t0 = time.perf_counter()
        self._build()
        self.stats["build_s"] = time.perf_counter() - t0

    # -- build ------------------------------------------------------------------------------------
    def _build(self) -> None:
        p = self.particles
        n, dim = self.n, self.dim
        x = np.ascontiguousarray(p.x, dtype=float)
        s = np.ascontiguousarray(p.spacing, dtype=float)
        rows = np.flatnonzero(self.free).astype(np.int64)
        nptr, nrm, order = _wall_normals(p, self.boundaries)
        nptr, nrm, from_wall, from_face = _with_faces(nptr, nrm, *self.faces)
        nwall = np.diff(nptr)
        members = self.candidates
        tree = cKDTree(x if members is None else x[members])
        m = self.stencil
        cap = m + 4 * dim
        idx, size = _neighbourhoods(x, s, rows, m, cap, tree, members) if rows.size else (
            np.zeros((0, m), dtype=np.int64), np.zeros(0, dtype=np.int64))
        ws_all = np.zeros(nrm.shape[0])
        r_parts, c_parts, w_parts, h_parts = [], [], [], []
        classes = 0
        hk = self.hyper_order
        hexps = exponents(dim, 2 * hk)
        htarget = _laplacian_power_at_zero(hexps, np.ones(dim), hk)
        hsign = self.hyperviscosity * (-1.0) ** (hk + 1)  # gamma s^(2k) Delta^k: the scaled weights as they are
        ltarget = _laplacian_power_at_zero(self.exps, self.khat, 1)
        qrow = nwall[rows] if rows.size else np.zeros(0, dtype=np.int64)
        compiled = self.method == "gfd" and _rk.HAVE_NUMBA and rows.size > 0
        widened = 0
        if compiled:  # one pass over the rows, no classes (each row costs a few microseconds)
            pending, idx_t, size_t = rows, idx, size
            for tier, grow in enumerate(WIDEN):
                last = tier == len(WIDEN) - 1 or int(round(m * grow)) >= (n if members is None else members.size)
                if tier:
                    mt = min(int(round(m * grow)), n)
                    idx_t, size_t = _neighbourhoods(x, s, pending, mt, mt + 4 * dim, tree, members)
                w = np.zeros(idx_t.shape)
                status = np.zeros(pending.size, dtype=np.int64)
                _rk.least_norm_rows(x, s, pending, idx_t, size_t, nptr, nrm, self.khat, self.exps, ltarget,
                                    self.decay, PIVOT, w, ws_all, status)
                if self.hyperviscosity:
                    hw = np.zeros(idx_t.shape)
                    hst = np.zeros(pending.size, dtype=np.int64)
                    _rk.least_norm_rows(x, s, pending, idx_t, size_t, np.zeros(n + 1, dtype=np.int64), nrm,
                                        self.khat, hexps, htarget, self.decay, PIVOT, hw, np.zeros(0), hst)
                    status = np.maximum(status, hst)
                ok = status == 0
                if last:
                    self._check(pending, status)
                use = (np.arange(idx_t.shape[1])[None, :] < size_t[:, None]) & ok[:, None]
                use[:, 0] = False
                r_parts.append(np.repeat(pending[ok], size_t[ok] - 1))
                c_parts.append(idx_t[use])
                inv2 = 1.0 / s[pending] ** 2
                w_parts.append((w * inv2[:, None])[use])
                if self.hyperviscosity:
                    h_parts.append((hw * hsign)[use])
                if tier:
                    widened += int(np.count_nonzero(ok))
                pending = pending[~ok]
                if pending.size == 0 or last:
                    break
            ws_all /= np.repeat(s, nwall)
            classes = rows.size
        for (sz, q) in ([] if compiled else sorted(set(zip(size.tolist(), qrow.tolist())))):
            sel = np.flatnonzero((size == sz) & (qrow == q))
            ri = rows[sel]
            ix = idx[sel, :sz]
            z = (x[ix] - x[ri][:, None, :]) / s[ri][:, None, None]
            z, ix = _canonical(z, ix)
            if q:
                wpos = nptr[ri][:, None] + np.arange(q)[None, :]
                c = nrm[wpos] * self.khat  # conormals Khat n_s
            else:
                wpos = np.zeros((ri.size, 0), dtype=np.int64)
                c = np.zeros((ri.size, 0, dim))
            first, inverse = _classes(z, c)
            classes += first.size
            w = np.empty((first.size, sz))
            wsw = np.empty((first.size, q))
            hw = np.empty((first.size, sz))
            try:
                for a in range(0, first.size, CHUNK):
                    f = first[a:a + CHUNK]
                    if self.method == "phs":
                        w[a:a + CHUNK], wsw[a:a + CHUNK] = phs_weights(z[f], c[f], self.exps, self.khat, self.power)
                    else:
                        w[a:a + CHUNK], wsw[a:a + CHUNK] = gfd_weights(z[f], c[f], self.exps, ltarget, self.decay)
                    if self.hyperviscosity:
                        hw[a:a + CHUNK] = gfd_weights(z[f], np.zeros((f.size, 0, dim)), hexps, htarget, self.decay)[0]
            except np.linalg.LinAlgError:
                self._check(ri, np.ones(ri.size, dtype=np.int64))
            w, wsw = w[inverse], wsw[inverse]
            r_parts.append(np.repeat(ri, sz - 1))
            c_parts.append(ix[:, 1:].ravel())
            w_parts.append((w[:, 1:] / s[ri][:, None] ** 2).ravel())
            if self.hyperviscosity:
                hw = hw[inverse]
                h_parts.append((hw[:, 1:] * hsign).ravel())
            if q:
                ws_all[wpos.ravel()] = (wsw / s[ri][:, None]).ravel()
        def cat(a, dt=float):
            return np.concatenate(a) if a else np.zeros(0, dtype=dt)

        R, C, V = cat(r_parts, np.int64), cat(c_parts, np.int64), cat(w_parts)
        W = sp.csr_matrix((V, (R, C)), shape=(n, n))
        W.sum_duplicates()
        W.sort_indices()
        self.W_conduction = W
        if self.hyperviscosity:
            Hm = sp.csr_matrix((cat(h_parts), (R, C)), shape=(n, n))
            Hm.sort_indices()
            self.W_hyper = Hm
            W = sp.csr_matrix(W + Hm)
            W.sort_indices()
        self.W = W
        rowp = np.repeat(np.arange(n), np.diff(W.indptr))
        self.rowsum = np.bincount(rowp, weights=W.data, minlength=n)
        owner_all = np.repeat(np.arange(n, dtype=np.int64), nwall)
        ws_all = np.where(self.free[owner_all], ws_all, 0.0)
        owner = owner_all[from_wall]
        self.wall_rows = np.empty(owner.size, dtype=np.int64)
        self.wall_rows[order] = owner
        self.wall_w = np.empty(owner.size)
        self.wall_w[order] = ws_all[from_wall]
        #: the weights of the further Hermite data ``faces`` (f,), in their order
        self.face_w = ws_all[from_face]
        nnz = np.diff(W.indptr)[rows] + 1 if rows.size else np.zeros(1)
        self.stats: dict = {
            "rows": int(rows.size),
            "method": self.method,
            "degree": self.degree,
            "power": self.power if self.method == "phs" else None,
            "stencil": self.stencil,
            "stencil_max": int(size.max()) if size.size else 0,
            "classes": int(classes),
            "nnz_per_row": float(nnz.mean()),
            "nnz_max": int(nnz.max()),
            "hermite_rows": int(np.count_nonzero(qrow)),
            "widened": widened,
            "hyperviscosity": self.hyperviscosity,
            "hyper_order": self.hyper_order if self.hyperviscosity else None,
        }

    def _check(self, rows: np.ndarray, status: np.ndarray) -> None:
        bad = rows[np.asarray(status) != 0]
        if bad.size:
            i = int(bad[0])
            pos = ", ".join(f"{c:.6g}" for c in self.particles.x[i])
            more = f" (and {bad.size - 1} other particle(s))" if bad.size > 1 else ""
            raise ParticleError(f"fourth-order stencil: the {self.stencil} nearest neighbours of particle {i} at "
                                f"({pos}){more} do not determine a degree-{self.degree} fit (degenerate, e.g. on "
                                f"a line); use more particles or a larger stencil")

    # -- the operator -----------------------------------------------------------------------------
    def matrix(self) -> sp.csr_matrix:
        """``L = W - diag(rowsum)`` (n, n), wall terms excluded."""
        L = sp.csr_matrix(self.W - sp.diags(self.rowsum))
        L.sort_indices()
        return L

    def wall_matrix(self) -> sp.csr_matrix:
        """(n, q) the wall column as a matrix: ``L Phi + wall_matrix() @ g`` with ``g`` the conormal
        derivatives ``Khat n_s . grad Phi`` per wall entry (group-major)."""
        q = self.wall_rows.size
        return sp.csr_matrix((self.wall_w, (self.wall_rows, np.arange(q))), shape=(self.n, q))

    def apply(self, Phi: np.ndarray, wall_flux: np.ndarray | None = None) -> np.ndarray:
        """``W Phi - rowsum Phi + sum_s w_s g_s``, ``wall_flux`` the conormal derivatives
        ``g_s = (Khat n_s . grad Phi)(x_i)`` (group-major order; None: zero)."""
        out = self.W @ Phi - self.rowsum * Phi
        if wall_flux is not None and self.wall_w.size:
            out += np.bincount(self.wall_rows, weights=self.wall_w * np.asarray(wall_flux, dtype=float),
                               minlength=self.n)
        return out

    def robin_matrix(self, beta: np.ndarray) -> sp.csr_matrix:
        """The operator with the outward flux ``-(Khat n . grad Phi) = alpha + beta Phi`` folded
        in (``beta`` per wall entry, group-major; the ``alpha`` part goes to a right-hand side)."""
        d = np.bincount(self.wall_rows, weights=self.wall_w * np.asarray(beta, dtype=float), minlength=self.n)
        L = sp.csr_matrix(self.matrix() - sp.diags(d))
        L.sort_indices()
        return L


def growing_modes(L, free: np.ndarray, scale: float = 1.0) -> float:
    """Largest real part of the eigenvalues of ``L`` restricted to the rows and columns ``free``
    (dense; for checks on small sets), times ``scale``."""
    A = L.toarray() if sp.issparse(L) else np.asarray(L)
    f = np.asarray(free, dtype=bool)
    ev = np.linalg.eigvals(A[np.ix_(f, f)])
    return float(ev.real.max() * scale)
