"""The element-free Galerkin scheme on MPI ranks: each rank's rows of M, K and the load, and its state map.

EFG (:mod:`fossph.efg`) integrates its weak form over the cells of a background grid (box domains) and
its unknowns are the MLS coefficients ``a``, not the particle temperatures. On ranks:

* **the grid** is that of the serial run, built from all ranks' particles (:func:`background_grid`:
  the distinct coordinates of every axis gathered, so the lattice cells, or the equal cells of a
  jittered set, are the serial ones); every wall must be a face of the box (triangulated domains,
  polygons with holes, run serially);
* **the rows**: each rank keeps the cells and wall segments whose box meets the support of one of
  its owned nodes (:func:`fossph.efg.quadrature.touching`: exactly the cells that add to an owned
  row) and builds :class:`~fossph.efg.scheme.EFGConduction` on them over its wide local nodes. The
  MLS functions at a kept cell's Gauss points need every node whose support meets the cell: within
  ``R_I + diag + R_J`` of an owned node I, so the wide halo reaches :func:`efg_reach` = ``2 R_max +
  the largest cell diagonal`` (checked per cell, :func:`check_reach`). The owned rows of the
  consistent mass, of the stiffness (with the Nitsche and flux-wall terms) and of the load are then
  the serial rows (the same cells, the same candidate nodes in the same order);
* **the state** is the owned coefficients; temperatures at the particles ``T = S a`` (one exchange of
  the coefficients over the wide halo and the owned rows of the shape functions), the initial
  coefficients from ``S a = T0`` (PETSc GMRES + block Jacobi), probes ``sum_J phi_J(p) a_J`` and the
  heat flux from the shape functions' gradients: :class:`DistributedShapes`.

The time integrators are those of a scheme with a mass operator (:mod:`fossph.parallel.implicit`,
:class:`~fossph.parallel.implicit.DistributedMassProblem`): no particle is held (Nitsche walls), so
every row is free.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..efg.problem import DEFAULT_ORDER, DEFAULT_SUPPORT
from ..efg.quadrature import AXES, PointGroups, box_groups, is_box, lattice_axes, lattice_edges, touching
from ..efg.scheme import EFGConduction
from ..errors import InputError

#: relative residual of the projection ``S a = T0`` of the initial field: every later value starts from it,
#: and ``S`` (the shape functions at the nodes) is well conditioned (condition numbers of 10-100 measured
#: on the test problems), so GMRES reaches it in a few more iterations than at the steps' 1e-12
PROJECT_RTOL = 1e-14

__all__ = ["background_grid", "efg_reach", "grid_reach", "serial_reach", "efg_rate_rows", "check_reach", "DistributedShapes"]


def _support(model) -> float:
    opts = model.options
    basis = opts.get("basis") or "linear"
    return float(opts.get("support") or DEFAULT_SUPPORT.get(basis, DEFAULT_SUPPORT["linear"]))


def _order(model) -> int:
    opts = model.options
    basis = opts.get("basis") or "linear"
    return int(opts.get("quadrature") or DEFAULT_ORDER.get(basis, DEFAULT_ORDER["linear"])[model.dim])


def background_grid(model) -> list[np.ndarray]:
    """The serial background grid's cell edges per axis, from the owned particles of all ranks
    (collective; kept on the model as ``model.background_grid``). A wall that is not a face of the
    box is refused in one line."""
    p = model.particles
    if not is_box(p):
        other = next(name for name in p.walls if not (len(name) == 4 and name[0] in AXES[:p.dim]
                                                          and name[1:] in ("min", "max")))
        raise InputError(f"scheme: efg on ranks needs a box domain (walls xmin ... {AXES[p.dim - 1]}max); wall "
                         f"{other!r} is not a face of a box (its integration triangles are built serially): run "
                         "it serially")
    x = p.x
    parts = model.comm.allgather((x.min(axis=0) if p.n else np.full(p.dim, np.inf),
                                  x.max(axis=0) if p.n else np.full(p.dim, -np.inf), lattice_axes(x)))
    lo = np.min([q[0] for q in parts], axis=0)
    hi = np.max([q[1] for q in parts], axis=0)
    axes = [np.unique(np.concatenate([q[2][a] for q in parts])) for a in range(p.dim)]
    span = hi - lo
    for name, wall in p.walls.items():  # the serial box_of test, on the owned wall particles
        a = AXES.index(name[0])
        edge = lo[a] if name.endswith("min") else hi[a]
        if wall.index.size and np.max(np.abs(x[wall.index, a] - edge)) > 1e-9 * max(span[a], 1.0):
            raise InputError(f"EFG: wall {name!r} particles do not lie on the face {name[0]} = {edge:g} of the box")
    edges = lattice_edges(axes, model.n_global, lo, hi)
    model.background_grid = edges
    return edges


def efg_reach(model) -> float:
    """The wide halo's reach of the EFG rows: ``2 support d_max`` (a node's support and a candidate
    node's) plus the largest cell diagonal of the background grid (:func:`background_grid`, built
    here; collective)."""
    return grid_reach(background_grid(model), _support(model), model.dmax)


def grid_reach(edges: list[np.ndarray], support: float, dmax: float) -> float:
    """``(2 support dmax + the largest cell diagonal of the grid ``edges``) (1 + 1e-9)``."""
    diag = float(np.sqrt(sum(float(np.max(np.diff(e))) ** 2 for e in edges)))
    return (2.0 * support * dmax + diag) * (1 + 1e-9)


def serial_reach(model) -> float:
    """:func:`grid_reach` in units of the largest spacing for a serial :class:`fossph.HeatModel` of scheme
    efg (what ``fossph check --ranks`` reports): its own background cells and support."""
    P = model.conduction.problem
    g = P.domain.groups
    diag = float(np.max(np.linalg.norm(g.hi - g.lo, axis=1))) if g.lo.shape[0] else 0.0
    dmax = float(model.particles.spacing.max())
    return (2.0 * P.support * dmax + diag) / dmax


def check_reach(groups: list[PointGroups], nodes: np.ndarray, radius: np.ndarray, r_max: float, reach: float,
                rank: int, dmax: float) -> None:
    """Refuse (one line) a kept cell whose candidate nodes may lie beyond the wide halo: each one's
    support-meeting nodes lie within ``half diagonal + r_max`` of its centre, which the halo holds
    when that ball lies within ``reach`` of the nearest owned node touching the cell (``nodes``,
    their support radii ``radius``)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(nodes) if nodes.shape[0] else None
    worst = 0.0
    for g in groups:
        if g.lo.shape[0] == 0 or tree is None:
            continue
        half = 0.5 * np.linalg.norm(g.hi - g.lo, axis=1)
        dist, _ = tree.query(g.centre)
        worst = max(worst, float(np.max(dist + half + r_max)))
    if worst >= reach:
        raise InputError(f"scheme: an EFG integration cell on rank {rank} needs nodes {worst / dmax:.3g} spacings "
                         f"from its owned nodes, beyond the halo of parallel runs ({reach / dmax:.3g}); run it "
                         "serially")


def efg_rate_rows(model, particles, owned):
    """The EFG rows (:class:`~fossph.efg.scheme.EFGConduction`) of the owned nodes on the wide local
    particles: the cells of the global grid that touch the owned supports, the global wall-value
    range (the Nitsche ``k_ref``) and MLS scale. ``L = -diag(1/m) K`` of ``M da/dt = L a + c``; the
    operator is kept on the model (``model.mass_conduction``) for its mass operator, its load, its
    state map and, for a nonlinear problem (``(None, None)`` returned), its residual and Jacobian."""

    owned = np.asarray(owned, dtype=np.int64)
    support = _support(model)
    radius = support * particles.spacing
    xo, ro = particles.x[owned], radius[owned]
    domain, wall = box_groups(model.background_grid, _order(model), particles.walls)
    kept = [g.select(touching(g, xo, ro)) for g in (domain, wall)]
    check_reach(kept, xo, ro, support * model.dmax, model.wide_reach, model.rank, model.dmax)
    total = model.allreduce(float(np.sum(model.particles.spacing)))
    free = np.zeros(particles.n, dtype=bool)
    free[owned] = True
    cond = EFGConduction(particles, BoundarySet(particles, model.conditions), model.k, free, model.kernel,
                         model.options, points=(kept[0], kept[1]), rows=owned,
                         value_range=model.wall_value_range(), scale=total / model.n_global)
    model.mass_conduction = cond
    if model.operator_why is not None:
        return None, None
    L = cond.matrix(model.k.constant, 0.0, free.astype(float))
    L.eliminate_zeros()
    return L, None


class DistributedShapes:
    """The MLS shape functions of the owned nodes on a rank: the map from the owned coefficients to
    particle temperatures (collective methods: the coefficients of the wide halo are exchanged).

    ``op`` is the model's wide :class:`~fossph.parallel.operator.LocalOperator`, ``cond`` the rank's
    :class:`~fossph.efg.scheme.EFGConduction` on its wide local nodes."""

    def __init__(self, model, op, cond: EFGConduction):
        self.model, self.op, self.cond = model, op, cond
        P = cond.problem
        self.own_x = P.nodes[op.own]
        #: the shape functions at the owned nodes over the wide local nodes (n, n_loc): T = S a
        self.S = P.shape_matrix(self.own_x)
        self._gradient: list[sp.csr_matrix] | None = None
        self._solver: Any = None  # the KrylovSolver of S (built at the first projection)
        self.reach = model.wide_reach

    def local(self, a: np.ndarray) -> np.ndarray:
        """The wide local coefficients (n_loc,) from the owned ones (collective)."""
        x = np.zeros(self.op.n_loc)
        x[self.op.own] = a
        self.op.exchange(x)
        return x

    def temperatures(self, a: np.ndarray) -> np.ndarray:
        """``T_h`` at the owned particles (n,) (collective)."""
        return self.S @ self.local(np.asarray(a, dtype=float))

    def project(self, T0: np.ndarray) -> np.ndarray:
        """The owned coefficients whose field takes the values ``T0`` at the particles: ``S a = T0`` over
        all ranks (PETSc GMRES + block Jacobi from ``a = T0``; collective)."""
        from .implicit import KSP_MAXIT, _krylov, free_columns, free_numbering

        if self._solver is None:
            m = self.model
            col, start, n = free_numbering(m, self.op)  # every node is free (Nitsche walls)
            self._solver = _krylov(free_columns(self.S, col, n), comm=m.comm, row_start=start, n_global=n,
                                   rtol=PROJECT_RTOL, pc="bjacobi", maxit=KSP_MAXIT)
        T0 = np.ascontiguousarray(T0, dtype=float)
        return self._solver.solve(T0, T0.copy())

    def probe_rows(self, points: np.ndarray, nearest: np.ndarray) -> sp.csr_matrix:
        """The shape functions at ``points`` (m, dim) over the wide local nodes (m, n_loc); ``nearest``
        their nearest owned particles (positions in the owned vector), whose wide halo must hold every
        node whose support contains the point (refused in one line otherwise)."""
        P = self.cond.problem
        if points.shape[0]:
            far = float(np.max(np.linalg.norm(points - self.own_x[nearest], axis=1))) + float(P.radius.max())
            if far >= self.reach:
                raise InputError(f"probes: a point lies {far / self.model.dmax:.3g} spacings from the supports of "
                                 f"rank {self.model.rank}'s nodes, beyond the halo of parallel EFG runs; place "
                                 "probes inside the domain")
        return P.shape_matrix(points) if points.shape[0] else sp.csr_matrix((0, self.op.n_loc))

    def flux(self, a: np.ndarray, k_values) -> np.ndarray:
        """``q = -K grad T_h`` (n, dim) at the owned particles (:meth:`EFGConduction.flux` on ranks;
        collective)."""
        if self._gradient is None:
            self._gradient = self.cond.problem.gradient_matrices(self.own_x)
        x = self.local(np.asarray(a, dtype=float))
        grad = np.column_stack([G @ x for G in self._gradient])
        P = self.cond.problem
        n, dim = self.S.shape[0], P.dim
        kk = np.broadcast_to(P.k.constant, (n, dim)) if P.k.is_constant else k_values(self.S @ x)
        return -kk * grad
