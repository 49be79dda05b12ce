"""The EFG discretisation: shape functions at the Gauss points, mass, stiffness, walls, sources.

Weak form of ``c dT/dt = div(K(T) grad T) + G`` (``K = diag(k_a)``) on the domain Omega, for
all test functions v (the MLS shape functions phi_I)::

    int c T_t v + int grad v . K grad T                            (domain)
      + int_{Gamma_q} (alpha + beta T) v                           (flux walls: q.n = alpha + beta T)
      - int_{Gamma_D} [(n.K grad T) v + (n.K grad v)(T - g)]       (Nitsche: consistency, symmetry)
      + int_{Gamma_D} (a_N k_ref / h) (T - g) v                    (Nitsche: stabilisation)
      = int G v

With ``T = sum_J phi_J a_J`` this is ``M da/dt + R(t, a) = 0`` and, for constant k, Robin and
convection coefficients constant in time and a source independent of T,
``R(t, a) = K a - f(t)`` with the consistent mass ``M_IJ = int c phi_I phi_J`` and stiffness
``K`` assembled once. ``R`` and ``dR/da`` are otherwise evaluated at the Gauss points
(``k'(T)``, ``dG/dT`` by central differences) for Newton's method.

Several materials (a :class:`fossph.materials.MaterialMap`): each integration cell holds one
material (:mod:`fossph.efg.cells`; interfaces along the cells' edges) and its Gauss points take that
material's ``k(T)`` and ``rho c_p``; wall segments those of the cell they bound.

Matrices are assembled cell by cell: all Gauss points of a cell share the padded list of nodes
whose supports meet it, so each cell contributes one dense ``nb x nb`` block, computed for
all cells at once (numpy) and summed into a CSR matrix.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..errors import InputError
from ..material import Material
from ..materials import MaterialMap
from ..particles import Particles
from . import mls
from .cells import cell_materials, shared_interface_mask, wall_materials
from .quadrature import PointGroups, integration_points

#: default support radius R_I / d_I per basis
DEFAULT_SUPPORT = {"linear": 2.5, "quadratic": 3.0}
#: default Gauss points per axis per background cell, per basis and dimension (1D points are cheap;
#: with 3 in 1D the quadrature error already lowers the L2 order to ~1.8 at 81 nodes)
DEFAULT_ORDER = {"linear": {1: 6, 2: 3, 3: 3}, "quadratic": {1: 8, 2: 4, 3: 4}}
#: default Nitsche stabilisation factor a_N (beta = a_N k_ref / h)
DEFAULT_NITSCHE = 20.0


def _one_blas_thread():
    """Limit BLAS to one thread (threadpoolctl) while assembling: the blocks are many small matrix
    products, for which BLAS threads only contend (measured 2-3x slower on this 2-core machine)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def _single_threaded(method):
    import functools

    @functools.wraps(method)
    def wrapper(*args, **kw):
        with _one_blas_thread():
            return method(*args, **kw)

    return wrapper


class _Field:
    """Shape functions of one set of point groups: ``index`` (G, nb), ``phi`` (G, q, nb), ``dphi`` (G, q, dim, nb)."""

    def __init__(self, problem: "EFGProblem", groups: PointGroups, gradient: bool = True):
        self.groups = groups
        self.index = mls.group_neighbours(problem.nodes, problem.radius, groups.lo, groups.hi)
        self.valid = self.index >= 0
        self.idx = np.where(self.valid, self.index, 0)
        self.phi, self.dphi = mls.shape_functions(problem.nodes, problem.radius, self.index, groups.centre,
                                                  groups.points, problem.degree, problem.scale, gradient)
        self.weights = groups.weights

    def values(self, a: np.ndarray) -> np.ndarray:
        """(G, q) field at the points."""
        return np.einsum("gqn,gn->gq", self.phi, a[self.idx])

    def gradients(self, a: np.ndarray) -> np.ndarray:
        """(G, q, dim) gradient at the points."""
        return np.einsum("gqdn,gn->gqd", self.dphi, a[self.idx])

    def matrix(self, blocks: np.ndarray, n: int) -> sp.csr_matrix:
        """Sum the per-group blocks (G, nb, nb) into an (n, n) CSR matrix."""
        keep = self.valid[:, :, None] & self.valid[:, None, :]
        rows = np.broadcast_to(self.idx[:, :, None], blocks.shape)[keep]
        cols = np.broadcast_to(self.idx[:, None, :], blocks.shape)[keep]
        return sp.csr_matrix((blocks[keep], (rows, cols)), shape=(n, n))

    def vector(self, parts: np.ndarray, n: int) -> np.ndarray:
        """Sum per-group node contributions (G, nb) into an (n,) vector."""
        return np.bincount(self.idx[self.valid], weights=parts[self.valid], minlength=n)


class EFGProblem:
    """Element-free Galerkin discretisation of a heat-conduction problem on a particle set.

    Parameters
    ----------
    particles : the nodes: a box domain (interval, rectangle or box lattice, graded or jittered; tensor
        cells) or any 2D domain with its walls, e.g. a polygon with holes from :func:`fossph.shapes.generate`
        (integration triangles, :mod:`fossph.efg.triangulation`).
    material : rho, cp (numbers or per-particle arrays) and k (constant, polynomial k(T), per axis); or
        several materials resolved on ``particles`` (:class:`fossph.materials.MaterialMap`: per cell).
    conditions : one :mod:`fossph.boundary` condition per wall.
    source : G [W/m^3]: None, a number, an (n,) array of particle values, or ``G(x, t, T)``.
    basis : ``"linear"`` (default) or ``"quadratic"``.
    support : support radius over the local particle spacing, ``R_I = support * d_I``.
    order : Gauss points per axis per background cell (triangles: a rule exact to degree ``2 order``);
        cells : cells per axis of a box (default: the lattice).
    nitsche : the stabilisation factor a_N of the Dirichlet walls.
    points : the (domain, wall) Gauss points (:class:`~fossph.efg.quadrature.PointGroups`) to integrate
        over instead of those of ``particles`` (an MPI rank: the cells of the global background grid
        that touch its owned nodes' supports, :mod:`fossph.parallel.efg`); ``value_range`` the
        temperatures the walls impose (for k_ref; default those of ``particles``' walls) and
        ``scale`` the MLS basis scale (default the particles' mean spacing), both the global ones there.
    """

    @_single_threaded
    def __init__(self, particles: Particles, material: Material | MaterialMap, conditions: dict, source=None,
                 basis: str = "linear", support: float | None = None, order: int | None = None, cells=None,
                 nitsche: float = DEFAULT_NITSCHE, points: tuple[PointGroups, PointGroups] | None = None,
                 value_range: tuple[float, float] | None = None, scale: float | None = None):
        if basis not in mls.BASES:
            raise InputError(f"EFG basis must be one of {', '.join(mls.BASES)}, got {basis!r}")
        self.particles, self.material = particles, material
        self.basis, self.degree = basis, mls.BASES[basis]
        self.support = float(DEFAULT_SUPPORT[basis] if support is None else support)
        self.order = int(DEFAULT_ORDER[basis][particles.dim] if order is None else order)
        if not self.support > 0:
            raise InputError(f"EFG support must be positive, got {support!r}")
        if not nitsche > 0:
            raise InputError(f"EFG Nitsche factor must be positive, got {nitsche!r}")
        self.nitsche = float(nitsche)
        self.n, self.dim = particles.n, particles.dim
        self.nodes = particles.x
        self.radius = self.support * particles.spacing
        self.scale = float(np.mean(particles.spacing) if scale is None else scale)
        self.boundaries = BoundarySet(particles, conditions)  # checks the wall names and conditions
        self.conditions = self.boundaries.conditions
        domain, wall = integration_points(particles, self.order, cells) if points is None else points
        #: several materials: the :class:`fossph.materials.MaterialMap`, else None
        self.materials = material if isinstance(material, MaterialMap) else None
        if isinstance(material, MaterialMap):
            self.k: Any = material.conductivity
            #: per cell (and wall segment): the material and the particle whose k stands for the cell's
            self.cell_material, self.cell_particle = cell_materials(
                particles.x, material.material_id, shared_interface_mask(material), domain)
            self.wall_material, self.wall_particle = wall_materials(domain, self.cell_material,
                                                                    self.cell_particle, wall)
        else:
            self.k = material.k.for_dim(self.dim)
        self.domain = _Field(self, domain)
        self.wall = _Field(self, wall)
        wall_normal, wall_names, width = wall.normal, wall.wall, wall.width
        assert wall_normal is not None and wall_names is not None and width is not None  # wall groups carry them
        #: the outward normal (Gb, dim) and the wall name (Gb,) of each wall point group
        self.wall_normal, self.wall_names = wall_normal, wall_names
        self._dirichlet_b = np.array([self.conditions[w].held for w in self.wall_names],
                                     dtype=bool)
        self.capacity = self._capacity(material)
        self.source = _checked_source(source, self.n)
        self._source_g = None if self.source is None or callable(self.source) else self.domain.values(self.source)
        self._source_T = callable(self.source) and self._source_depends_on_T()
        lo_hi = (self.boundaries.value_range(0.0) if value_range is None else value_range) or (0.0, 0.0)
        k_const = self.k.constant
        self.k_ref = (k_const if k_const is not None else self.k.maximum(*lo_hi)).max()
        # the cell size across the wall: the adjacent box cell's extent along the normal, or the spacing
        self.penalty = self.nitsche * self.k_ref / width if width.size else width  # (Gb,)
        beta_t = self.boundaries.time_dependent()[1]
        self.linear = self.k.is_constant and not beta_t and not self._source_T and not self.boundaries.nonlinear
        self.M = self.domain.matrix(_gram(self.domain.weights * self.capacity, self.domain.phi, self.domain.phi),
                                    self.n)
        self.K = self.stiffness(0.0) if self.linear else None

    # -- helpers ------------------------------------------------------------------------
    def _capacity(self, material: Material | MaterialMap) -> np.ndarray:
        """rho c_p at the domain Gauss points (G, q): the field of the particle values, per cell material."""
        parts = material.parts if isinstance(material, MaterialMap) else [material]
        out = np.empty(self.domain.weights.shape)
        for m, part in enumerate(parts):
            rc = np.broadcast_to(part.heat_capacity(self.n), (self.n,))
            values = (np.full(self.domain.weights.shape, rc[0]) if np.all(rc == rc[0])
                      else self.domain.values(rc))
            sel = slice(None) if self.materials is None else self.cell_material == m
            out[sel] = values[sel]
        return out

    def _source_depends_on_T(self) -> bool:
        pts = self.domain.groups.points.reshape(-1, self.dim)
        T = np.zeros(pts.shape[0])
        g0 = np.broadcast_to(np.asarray(self.source(pts, 0.0, T), dtype=float), T.shape)
        g1 = np.broadcast_to(np.asarray(self.source(pts, 0.0, T + 1.0), dtype=float), T.shape)
        return not np.array_equal(g0, g1)

    def wall_coefficients(self, t: float, T: np.ndarray | None = None):
        """(alpha, beta) per wall Gauss point (Gb, q) of the flux-type walls (0 on Dirichlet walls):
        the linearisation ``q.n ~ alpha + beta T`` at the wall-point temperatures ``T`` (Gb, q) (see
        :meth:`fossph.boundary.BoundarySet.coefficients`; exact for affine walls, which ignore T)."""
        gb = self.wall.groups
        alpha = np.zeros(gb.weights.shape)
        beta = np.zeros(gb.weights.shape)
        for name, cond in self.conditions.items():
            if cond.held:
                continue
            sel = self.wall_names == name
            if not sel.any():
                continue
            pts = gb.points[sel].reshape(-1, self.dim)
            a, b = self.boundaries.wall_coefficients(cond, pts, t, None if T is None else T[sel].ravel())
            alpha[sel] = np.broadcast_to(a, (pts.shape[0],)).reshape(-1, gb.weights.shape[1])
            beta[sel] = np.broadcast_to(b, (pts.shape[0],)).reshape(-1, gb.weights.shape[1])
        return alpha, beta

    def _wall_dirichlet(self, t: float) -> np.ndarray:
        """g at the Gauss points of the Dirichlet walls (Gb, q) (0 elsewhere)."""
        gb = self.wall.groups
        g = np.zeros(gb.weights.shape)
        for name, cond in self.conditions.items():
            if not cond.held:
                continue
            sel = self.wall_names == name
            if sel.any():
                pts = gb.points[sel].reshape(-1, self.dim)
                g[sel] = cond.values(pts, t).reshape(-1, gb.weights.shape[1])
        return g

    def _normal_flux_operator(self, k: np.ndarray) -> np.ndarray:
        """``n . K grad phi`` at the wall points (Gb, q, nb) for conductivities k (Gb, q, dim)."""
        return np.einsum("gd,gqd,gqdn->gqn", self.wall_normal, k, self.wall.dphi, optimize=True)

    def _k_values(self, T: np.ndarray, wall: bool) -> np.ndarray:
        """k (G, q, dim) at Gauss-point temperatures T (G, q) of the domain (or the walls); several
        materials: each group its cell's material."""
        if self.materials is None:
            return self.k.values(T.ravel()).reshape(T.shape + (self.dim,))
        which = self.wall_material if wall else self.cell_material
        out = np.empty(T.shape + (self.dim,))
        for m, part in enumerate(self.k.parts):
            sel = which == m
            if sel.any():
                out[sel] = part.values(T[sel].ravel()).reshape(T[sel].shape + (self.dim,))
        return out

    def _k_at(self, T: np.ndarray, wall: bool = False) -> np.ndarray:
        return self._k_values(T, wall)

    def _dk_at(self, T: np.ndarray, wall: bool = False) -> np.ndarray:
        d = 1e-6 * (1.0 + np.abs(T))
        kp = self._k_values(T + d, wall) - self._k_values(T - d, wall)
        return kp / (2.0 * d)[..., None]

    def _k_constant(self, shape: tuple, k=None, wall: bool = False) -> np.ndarray:
        """A constant conductivity at the Gauss points, (*shape, dim): ``k`` (dim,) (default the
        material's) everywhere; several materials: per particle (n, dim) (default the materials'), each
        group the value of its cell's particle."""
        if self.materials is None or (k is not None and np.ndim(k) < 2):
            kk = np.asarray(self.k.constant if k is None else k, dtype=float)
            return np.broadcast_to(np.broadcast_to(kk, (self.dim,)), shape + (self.dim,))
        kk = np.broadcast_to(np.asarray(self.k.constant if k is None else k, dtype=float), (self.n, self.dim))
        per_group = kk[self.wall_particle if wall else self.cell_particle]  # (G, dim)
        return np.broadcast_to(per_group[:, None, :], shape + (self.dim,))

    # -- linear operators -------------------------------------------------------------
    def stiffness(self, t: float, k=None) -> sp.csr_matrix:
        """The stiffness K (constant k, per axis; default the material's): domain, flux-wall beta terms
        and Nitsche terms."""
        D = self.domain
        if self.materials is None:
            k = np.broadcast_to(np.asarray(self.k.constant if k is None else k, dtype=float), (self.dim,))
            K = D.matrix(_gram_grad(D.weights[..., None] * k, D.dphi), self.n)
            return K + self._wall_matrix(t, np.broadcast_to(k, self.wall.weights.shape + (self.dim,)))
        K = D.matrix(_gram_grad(D.weights[..., None] * self._k_constant(D.weights.shape, k), D.dphi), self.n)
        return K + self._wall_matrix(t, self._k_constant(self.wall.weights.shape, k, wall=True))

    def _wall_matrix(self, t, k_b):
        B = self.wall
        if B.weights.size == 0:
            return sp.csr_matrix((self.n, self.n))
        _, beta = self.wall_coefficients(t)
        W = B.weights
        dmask = self._dirichlet_b[:, None]
        Fn = self._normal_flux_operator(k_b) * dmask[..., None]
        pen = np.where(dmask, self.penalty[:, None], 0.0) + beta
        blocks = (_gram(W * pen, B.phi, B.phi)
                  - _gram(W, B.phi, Fn))
        blocks -= np.swapaxes(_gram(W, B.phi, Fn), 1, 2)
        return B.matrix(blocks, self.n)

    def load(self, t: float, a: np.ndarray | None = None) -> np.ndarray:
        """The load f(t): sources (at field a when G depends on T), flux walls' alpha, Nitsche data."""
        f = np.zeros(self.n)
        D = self.domain
        if self.source is not None:
            if self._source_g is not None:
                G = self._source_g
            else:
                Tg = D.values(a) if a is not None else np.zeros(D.weights.shape)
                pts = D.groups.points.reshape(-1, self.dim)
                G = np.broadcast_to(np.asarray(self.source(pts, t, Tg.ravel()), dtype=float),
                                    (pts.shape[0],)).reshape(D.weights.shape)
            f += D.vector(np.einsum("gq,gqn->gn", D.weights * G, D.phi), self.n)
        B = self.wall
        if B.weights.size:
            alpha, _ = self.wall_coefficients(t)
            g = self._wall_dirichlet(t)
            dmask = self._dirichlet_b[:, None]
            if self.k.is_constant:
                k_b = self._k_constant(B.weights.shape, wall=True)
            else:
                Tb = B.values(a) if a is not None else g
                k_b = self._k_at(Tb, wall=True)
            Fn = self._normal_flux_operator(k_b) * dmask[..., None]
            pen = np.where(dmask, self.penalty[:, None], 0.0)
            part = np.einsum("gq,gqn->gn", B.weights * (pen * g - alpha), B.phi) - np.einsum(
                "gq,gqn->gn", B.weights * g, Fn)
            f += B.vector(part, self.n)
        return f

    # -- nonlinear residual ------------------------------------------------------------
    def residual(self, t: float, a: np.ndarray, jacobian: bool = True, homogeneous: bool = False):
        """``R(t, a)`` (n,) with ``M da/dt + R = 0`` and, with ``jacobian``, ``dR/da`` (CSR);
        ``homogeneous`` drops the known wall data (flux ``alpha``, Dirichlet ``g``) and the source."""
        if self.linear:
            return self.K @ a - (0.0 if homogeneous else self.load(t)), (self.K if jacobian else None)
        return self._residual(t, a, jacobian, homogeneous)

    @_single_threaded
    def _residual(self, t: float, a: np.ndarray, jacobian: bool, homogeneous: bool):
        if homogeneous:
            return self._homogeneous(t, a, jacobian)
        n, D, B = self.n, self.domain, self.wall
        T = D.values(a)
        gT = D.gradients(a)
        k = self._k_at(T)
        r = D.vector(np.einsum("gq,gqdn,gqd->gn", D.weights, D.dphi, k * gT, optimize=True), n)
        J = None
        if jacobian:
            kp = self._dk_at(T)
            blk = (_gram_grad(D.weights[..., None] * k, D.dphi)
                   + _gram(D.weights, np.einsum("gqdn,gqd->gqn", D.dphi, kp * gT), D.phi))
            J = D.matrix(blk, n)
        if callable(self.source):
            pts = D.groups.points.reshape(-1, self.dim)
            G = np.broadcast_to(np.asarray(self.source(pts, t, T.ravel()), dtype=float), (pts.shape[0],))
            r -= D.vector(np.einsum("gq,gqn->gn", D.weights * G.reshape(T.shape), D.phi), n)
            if jacobian and self._source_T:
                d = 1e-6 * (1.0 + np.abs(T.ravel()))
                dG = (np.asarray(self.source(pts, t, T.ravel() + d), dtype=float)
                      - np.asarray(self.source(pts, t, T.ravel() - d), dtype=float)) / (2 * d)
                J = J - D.matrix(_gram(D.weights * dG.reshape(T.shape), D.phi, D.phi), n)
        elif self._source_g is not None:
            r -= D.vector(np.einsum("gq,gqn->gn", D.weights * self._source_g, D.phi), n)
        if B.weights.size:
            rb, Jb = self._wall_residual(t, a, jacobian)
            r += rb
            if jacobian:
                J = J + Jb
        return r, J

    def _homogeneous(self, t, a, jacobian):
        """The residual without wall data and source: the domain and wall terms in ``a`` alone."""
        if self.k.is_constant:
            K = self.K if self.K is not None else self.stiffness(t)
            return K @ a, (K if jacobian else None)
        D = self.domain
        T, gT = D.values(a), D.gradients(a)
        k = self._k_at(T)
        r = D.vector(np.einsum("gq,gqdn,gqd->gn", D.weights, D.dphi, k * gT, optimize=True), self.n)
        J = None
        if jacobian:
            kp = self._dk_at(T)
            J = D.matrix(_gram_grad(D.weights[..., None] * k, D.dphi)
                         + _gram(D.weights, np.einsum("gqdn,gqd->gqn", D.dphi, kp * gT), D.phi), self.n)
        if self.wall.weights.size:
            rb, Jb = self._wall_residual(t, a, jacobian, homogeneous=True)
            r = r + rb
            J = J + Jb if jacobian else None
        return r, J

    def _wall_residual(self, t, a, jacobian, homogeneous=False):
        B, n, W = self.wall, self.n, self.wall.weights
        T = B.values(a)
        alpha, beta = self.wall_coefficients(t, T)
        g = self._wall_dirichlet(t)
        if homogeneous:
            alpha, g = np.zeros_like(alpha), np.zeros_like(g)
        dm = self._dirichlet_b[:, None]
        gT = B.gradients(a)
        k = self._k_at(T, wall=True)
        nrm = self.wall_normal
        flux = np.einsum("gd,gqd->gq", nrm, k * gT)  # n.K grad T
        Fv = self._normal_flux_operator(k)  # n.K grad phi
        e = np.where(dm, T - g, 0.0)
        pen = np.where(dm, self.penalty[:, None], 0.0)
        part = (np.einsum("gq,gqn->gn", W * (np.where(dm, pen * e - flux, 0.0) + alpha + beta * T), B.phi)
                - np.einsum("gq,gqn->gn", W * e, Fv))
        r = B.vector(part, n)
        if not jacobian:
            return r, None
        kp = self._dk_at(T, wall=True)
        dflux = Fv + np.einsum("gd,gqd->gq", nrm, kp * gT)[..., None] * B.phi  # d(n.K grad T)/da_k
        dFv = np.einsum("gd,gqd,gqdn->gqn", nrm, kp, B.dphi, optimize=True)  # d(n.K grad phi_n)/dT
        dmf = dm.astype(float)
        blk = (_gram(W * (pen + beta), B.phi, B.phi)
               - _gram(W * dmf, B.phi, dflux)
               - _gram(W * dmf, Fv, B.phi)
               - _gram(W * e, dFv, B.phi))
        return r, B.matrix(blk, n)

    # -- fields ------------------------------------------------------------------------
    @_single_threaded
    def shape_matrix(self, points) -> sp.csr_matrix:
        """(m, n) matrix of the shape functions at ``points`` (m, dim): ``T(points) = S @ a``."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        groups = PointGroups(pts, pts, pts[:, None, :], np.ones((pts.shape[0], 1)))
        F = _Field(self, groups, gradient=False)
        rows = np.broadcast_to(np.arange(pts.shape[0])[:, None], F.idx.shape)[F.valid]
        return sp.csr_matrix((F.phi[:, 0, :][F.valid], (rows, F.idx[F.valid])), shape=(pts.shape[0], self.n))

    @_single_threaded
    def gradient_matrices(self, points) -> list[sp.csr_matrix]:
        """Per axis, the (m, n) matrix of the shape-function derivatives at ``points``: ``dT/dx_a = G_a @ a``."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        groups = PointGroups(pts, pts, pts[:, None, :], np.ones((pts.shape[0], 1)))
        F = _Field(self, groups)
        rows = np.broadcast_to(np.arange(pts.shape[0])[:, None], F.idx.shape)[F.valid]
        return [sp.csr_matrix((F.dphi[:, 0, d, :][F.valid], (rows, F.idx[F.valid])), shape=(pts.shape[0], self.n))
                for d in range(self.dim)]

    def project(self, value) -> np.ndarray:
        """Nodal parameters of an initial field: a number (exact), ``T0(x)`` (L2 projection) or an (n,)
        array of values at the particles (interpolated: ``S a = T0`` with S the shape functions there)."""
        if callable(value):
            D = self.domain
            pts = D.groups.points.reshape(-1, self.dim)
            v = np.broadcast_to(np.asarray(value(pts), dtype=float), (pts.shape[0],)).reshape(D.weights.shape)
            M1 = D.matrix(_gram(D.weights, D.phi, D.phi), self.n)
            rhs = D.vector(np.einsum("gq,gqn->gn", D.weights * v, D.phi), self.n)
            return _solve(M1, rhs)
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(self.n, float(arr))
        if arr.shape != (self.n,):
            raise InputError(f"initial temperature must be a number, T0(x) or shape ({self.n},), got {arr.shape}")
        return _solve(self.shape_matrix(self.nodes), arr)

    def l2_error(self, coefficients: np.ndarray, exact, t: float = 0.0) -> float:
        """The L2 norm of ``T_h - exact(x, t)`` over the integration domain, by its Gauss points."""
        D = self.domain
        pts = D.groups.points.reshape(-1, self.dim)
        err = D.values(np.asarray(coefficients, dtype=float)) - np.asarray(exact(pts, t), dtype=float).reshape(
            D.weights.shape)
        return float(np.sqrt(np.sum(D.weights * err**2)))

    @property
    def quadrature_points(self) -> int:
        return int(self.domain.weights.size)

    # -- running -------------------------------------------------------------------------
    @classmethod
    def from_model(cls, model, **kw) -> "EFGProblem":
        """The EFG problem of a :class:`fossph.model.HeatModel`: its particles, material, walls and source."""
        material = model.material if model.materials is None else model.materials
        return cls(model.particles, material, model.boundaries.conditions, source=model.source, **kw)

    def run(self, initial, times, dt, method: str = "bdf2", dt_min: float | None = None, growth: float = 1.15,
            newton_tol: float = 1e-10):
        """Integrate from ``initial`` through ``times`` (:func:`fossph.efg.stepping.integrate`)."""
        from .stepping import integrate

        return integrate(self, initial, times, dt, method, dt_min, growth, newton_tol)

    def steady_coefficients(self, t: float = 0.0, guess=None) -> np.ndarray:
        """Nodal parameters of the steady field (:func:`fossph.efg.stepping.steady_state`)."""
        from .stepping import steady_state

        return steady_state(self, t, guess)

    def steady_state(self, t: float = 0.0, guess=None) -> np.ndarray:
        """The steady temperature at the particles."""
        return self.shape_matrix(self.nodes) @ self.steady_coefficients(t, guess)


def _checked_source(source, n: int):
    """None (none or all zero), a callable ``G(x, t, T)``, or a finite (n,) array from a number or an array.

    (:func:`fossph.model.checked_source` for EFG, which the scheme registry imports before the model.)"""
    if source is None or callable(source):
        return source
    arr = np.asarray(source, dtype=float)
    arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (n,):
        raise InputError(f"source array must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("source contains NaN or inf")
    return np.ascontiguousarray(arr) if np.any(arr) else None


def _gram(w: np.ndarray, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``sum_q w[g, q] X[g, q, n] Y[g, q, k]`` -> (G, nb, nb), as one batched matrix product (BLAS)."""
    return np.swapaxes(X * w[..., None], 1, 2) @ Y


def _gram_grad(wk: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """``sum_{q, d} wk[g, q, d] dphi[g, q, d, n] dphi[g, q, d, k]`` (the stiffness blocks)."""
    G, q, d, nb = dphi.shape
    X = dphi.reshape(G, q * d, nb)
    return _gram(np.broadcast_to(wk, (G, q, d)).reshape(G, q * d), X, X)


def _solve(A: sp.spmatrix, b: np.ndarray) -> np.ndarray:
    import scipy.sparse.linalg as spla

    return spla.splu(sp.csc_matrix(A)).solve(b)
