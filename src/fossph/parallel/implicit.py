"""Implicit steps on MPI ranks: the serial integrators with PETSc solving the distributed systems.

The integrators of :mod:`fossph.stepping.implicit` and :mod:`fossph.stepping.sdirk` (backward
Euler, Crank-Nicolson, BDF2, SDIRK4) are written against a restricted problem: ``free`` particles,
``rate_free``, ``action`` / ``unmass``, ``full`` and ``solve_step(t, gamma, rhs, guess)`` for
``x - gamma F_f(t, x) = rhs``. :class:`DistributedImplicitProblem` is that problem on a
:class:`~fossph.parallel.model.DistributedModel`: every vector is a rank's owned free values, the
rate is the per-rank compiled operator (:class:`~fossph.parallel.operator.LocalOperator`: one halo
exchange), and the solve is a PETSc Krylov method on the distributed matrix ``I - gamma L_ff``,
so one implementation of each integrator runs serially and on ranks.

**The distributed matrix.** The free particles are numbered rank after rank (rank r's owned free
particles ``start_r .. start_r + n_r - 1``, in owned order): PETSc's contiguous ownership ranges.
Each rank sends the numbers of its owned particles over the wide halo of its operator (``-1`` on
Dirichlet particles), so the owned rows of ``L`` (columns over owned and halo particles) become
rows of ``L_ff`` in that numbering; Dirichlet columns are known values and enter the right-hand
side through the forcing ``F_f(t, [0; g(t)]) = L_fd g(t) + c_f`` as in serial. ``I - gamma L_ff``
is an ``MPIAIJ`` matrix on the pattern of ``L_ff`` plus the diagonal, assembled once per gamma
(gamma is the integrators', rounded as serially by ``round_gamma``) and kept with its
preconditioner for the steps that use the same gamma (:data:`CACHE` of them): GMRES with PETSc's
algebraic multigrid (``PCGAMG``) by default, to the relative residual :data:`KSP_RTOL`.

A solve that does not converge is a :class:`~fossph.errors.NumericalError` on every rank at once:
PETSc's convergence test is a global reduction, so all ranks see the same reason.

**Adaptive steps.** :class:`ParallelAdaptiveSteps` is the serial controller
(:class:`fossph.stepping.adaptive.AdaptiveSteps`) whose error norms are global (the sums of the
ranks in rank order, the same number on every rank), so every rank accepts, rejects and sizes
the same steps; steps come from the ladder ``h0 * 2^j`` as for a serial linear problem.

**Nonlinear problems** (k(T), time-dependent Robin coefficients, walls nonlinear in T, sources
depending on T) take the serial full Newton iteration, each linear solve
a PETSc one on ``I - gamma J_ff`` with the scheme's analytic Jacobian on a wide halo
(:meth:`DistributedImplicitProblem.jacobian`): the positive stencils' own, for the two-pass schemes
(fo-ssph, sph) one of two kernel supports built by implicit runs only
(:meth:`fossph.parallel.model.DistributedModel.newton_halo`).

**A mass operator** (scheme ``fourth-order``): :class:`DistributedMassProblem` is the
serial :class:`fossph.stepping.implicit.MassImplicitProblem` on ranks: the integrators step
``y = (M C)_ff x + (M C)_fd g(t)``, the systems are ``(M C)_ff - gamma L_ff`` (one matrix on the union
of both patterns per gamma), and :class:`DistributedMass` solves with ``(M C)_ff`` (GMRES + block
Jacobi) for the error estimates, the consistent start and the rate (the explicit integrators' too:
:meth:`fossph.parallel.model.DistributedModel.rate`).

:func:`steady_state` solves ``L_ff x = -(L_fd g + c_f)`` the same way (one Krylov solve; linear
problems).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, NumericalError
from ..material import constant_values
from ..petsc import KrylovSolver
from ..stepping.adaptive import AdaptiveSteps, StepController, error_order
from ..stepping.solvers import CHEBYSHEV_KAPPA, SPECTRUM_MARGIN, simplified_newton

#: relative residual of the Krylov solves (serial iterative solves use 1e-11)
KSP_RTOL = 1e-12
#: largest number of Krylov iterations of one solve
KSP_MAXIT = 1000
#: distinct gammas whose matrix and preconditioner are kept
CACHE = 6
#: the solvers a parallel implicit run accepts (``time.solver``) and PETSc's preconditioner for each
PARALLEL_SOLVERS = {"auto": "gamg", "chebyshev": "gamg", "amg": "gamg", "petsc": "gamg", "ilu": "bjacobi"}


def parallel_solver(solver: str) -> str:
    """The PETSc preconditioner of ``time.solver`` on ranks, or a one-line :class:`~fossph.errors.InputError`."""
    if solver not in PARALLEL_SOLVERS:
        raise InputError(f"solver: {solver!r} runs serially; parallel implicit runs solve with PETSc "
                         f"(solver = {', '.join(repr(s) for s in PARALLEL_SOLVERS)})")
    return PARALLEL_SOLVERS[solver]


#: PETSc options prefix of the solvers on ranks (``PETSC_OPTIONS="-fossph_mpi_ksp_type bcgs"``)
OPTIONS_PREFIX = "fossph_mpi_"
#: their defaults (where the options database has none): multigrid levels smoothed by SOR sweeps
#: (PETSc's default Chebyshev smoothing assumes a symmetric spectrum; the FO-SSPH and SPH rows are not
#: symmetric, and the steady systems ``L_ff`` stalled with it at 1e-12)
DEFAULT_OPTIONS = {"mg_levels_ksp_type": "richardson", "mg_levels_pc_type": "sor"}


def _krylov(rows, *, comm, row_start, n_global, rtol, pc, maxit) -> KrylovSolver:
    """A PETSc Krylov solver (:class:`fossph.petsc.KrylovSolver`, GMRES) on the distributed matrix of
    this rank's owned ``rows`` (global columns), with the options of :data:`OPTIONS_PREFIX` (the
    multigrid defaults only with multigrid: an option left unused is reported by PETSc at exit)."""
    return KrylovSolver(rows, comm=comm, row_start=row_start, n_global=n_global, rtol=rtol, atol=0.0, pc=pc,
                        maxit=maxit, prefix=OPTIONS_PREFIX, defaults=DEFAULT_OPTIONS if pc == "gamg" else None)


def _shifted_pattern(L: sp.csr_matrix, start: int,
                     mass: sp.csr_matrix | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(indptr, indices, e, l)``: the sorted CSR pattern of ``L`` (m, N) and of the shifted identity
    (its diagonal at column ``start + i``) or of the owned rows of a ``mass`` operator (m, N), with
    each one's values on it."""
    L = sp.coo_matrix(L)
    m, N = L.shape
    kl = L.row.astype(np.int64) * N + L.col
    if mass is None:
        ke = np.arange(m, dtype=np.int64) * N + start + np.arange(m)
        edata = np.ones(m)
    else:
        E = sp.coo_matrix(mass)
        ke, edata = E.row.astype(np.int64) * N + E.col, E.data
    keys = np.union1d(kl, ke)
    lv = np.zeros(keys.size)
    np.add.at(lv, np.searchsorted(keys, kl), L.data)
    ev = np.zeros(keys.size)
    np.add.at(ev, np.searchsorted(keys, ke), edata)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys // N, minlength=m), out=indptr[1:])
    return indptr, keys % N, ev, lv


def _shifted_matrix(J: sp.csr_matrix, start: int, gamma: float) -> sp.csr_matrix:
    """``I - gamma J`` for owned rows ``J`` (m, N) whose diagonal lies at column ``start + i``."""
    indptr, indices, e, lv = _shifted_pattern(J, start)
    return sp.csr_matrix((e - gamma * lv, indices, indptr), shape=J.shape)


class DistributedShiftedSolver:
    """``(I - gamma L_ff) x = b`` (or ``(M_ff - gamma L_ff) x = b`` with the owned rows ``mass`` of a
    mass operator) on owned free values by PETSc, one matrix and preconditioner per gamma (the
    interface of :class:`fossph.stepping.solvers.ShiftedSolver`: ``solve``, ``method``,
    ``factorisations``, ``iterations``). ``L_ff`` and ``mass`` may be callables giving them: the
    matrices' pattern is built at the first solve (runs whose steps all take the Chebyshev
    iteration never build it)."""

    def __init__(self, comm, L_ff, start: int, n_global: int, pc: str = "gamg",
                 rtol: float = KSP_RTOL, maxit: int = KSP_MAXIT, cache: int = CACHE, mass=None):
        self.comm, self.start, self.n_global = comm, int(start), int(n_global)
        self.pc, self.rtol, self.maxit = pc, float(rtol), int(maxit)
        self._sources = (L_ff, mass)
        self.method = f"petsc-gmres+{pc}"
        self._pattern_data: tuple | None = None
        self._cache: OrderedDict = OrderedDict()
        self._size = cache
        self.factorisations = 0  # matrices assembled (one per distinct gamma)
        self.iterations = 0  # Krylov iterations, all solves
        self.solves = 0
        self.last_iterations = 0

    @property
    def _pattern(self) -> tuple:
        if self._pattern_data is None:
            L, mass = (m() if callable(m) else m for m in self._sources)
            self._pattern_data = _shifted_pattern(L, self.start, mass)
        return self._pattern_data

    def matrix(self, gamma: float, identity: float = 1.0) -> sp.csr_matrix:
        """``identity I - gamma L_ff`` (``identity M_ff - gamma L_ff``): the owned rows, global columns."""
        indptr, indices, e, lv = self._pattern
        return sp.csr_matrix((identity * e - gamma * lv, indices, indptr), shape=(indptr.size - 1, self.n_global))

    def _solver(self, gamma: float, identity: float = 1.0):
        key = (gamma, identity)
        s = self._cache.get(key)
        if s is not None:
            self._cache.move_to_end(key)
            return s
        s = _krylov(self.matrix(gamma, identity), comm=self.comm, row_start=self.start, n_global=self.n_global,
                    rtol=self.rtol, pc=self.pc, maxit=self.maxit)
        self.factorisations += 1
        self._cache[key] = s
        if len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return s

    def solve(self, gamma: float, b: np.ndarray, x0: np.ndarray | None = None, identity: float = 1.0) -> np.ndarray:
        s = self._solver(gamma, identity)
        x = s.solve(b, x0)
        self.last_iterations = int(s.last_iterations)
        self.iterations += self.last_iterations
        self.solves += 1
        return x


def _k_slope(k, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``k(x)`` and ``k'(x)`` (n, dim), the slope by central differences as :meth:`fossph.HeatModel.jacobian`."""
    dT = 1e-6 * (1.0 + np.abs(x))
    return k.values(x), (k.values(x + dT) - k.values(x - dT)) / (2.0 * dT)[:, None]


def linear_reason(model) -> str | None:
    """None when implicit steps of ``model`` run on its ranks, else why not (the same on every rank):
    a linear problem (the compiled per-rank operator), or a nonlinear one whose Jacobian the ranks can
    assemble on a wide halo: the two-pass schemes' (:meth:`~fossph.parallel.model.DistributedModel.newton_halo`)
    and the direct schemes whose rate rows keep their operator on the model (the positive stencils,
    fourth-order); a scheme registered with rate rows that keep none
    (:func:`fossph.parallel.operator.register`) is refused."""
    if model.operator is None and model.direct and model.jacobian_conduction is None:
        return (f"parallel implicit runs of the scheme {model.scheme!r} need a linear problem (a compiled per-rank "
                f"operator); this one is not ({model.operator_why}) and its rate rows keep no operator for Newton's "
                f"Jacobian: run it serially or with an explicit integrator (pc, euler, rk4)")
    return None


def free_numbering(model, op) -> tuple[np.ndarray, int, int]:
    """``(col, start, n)``: the global numbers of the free particles over the wide halo of ``op``
    (-1 on Dirichlet particles), this rank's first one and their number over all ranks (collective).
    The free particles are numbered rank after rank, in owned order."""
    free = np.flatnonzero(model.free)
    counts = model.comm.allgather(int(free.size))
    start = int(sum(counts[:model.comm.rank]))
    num = np.full(op.n_loc, -1.0)
    own_num = np.full(model.n, -1.0)
    own_num[free] = start + np.arange(free.size)
    num[op.own] = own_num
    op.exchange(num)
    return num.astype(np.int64), start, int(sum(counts))


def free_columns(rows: sp.spmatrix, col: np.ndarray, n_free: int) -> sp.csr_matrix:
    """Owned rows over the wide local columns -> columns in the global free numbering ``col``
    (:func:`free_numbering`; Dirichlet columns dropped: known values)."""
    c = sp.coo_matrix(rows)
    keep = col[c.col] >= 0
    out = sp.csr_matrix((c.data[keep], (c.row[keep], col[c.col[keep]])), shape=(c.shape[0], n_free))
    out.sum_duplicates()
    return out


def mass_preconditioner(rows: sp.csr_matrix, diagonal: np.ndarray) -> str:
    """PETSc's preconditioner of the solves with a mass operator whose rows are ``rows`` (diagonal entries
    at the columns ``diagonal``): block Jacobi (ILU) where every row is strictly diagonally dominant
    (the fourth-order scheme's compact mass, a perturbation of the identity: a few iterations), else
    additive Schwarz with one level of overlap (EFG's consistent MLS mass, condition numbers of 1e5-1e6:
    block Jacobi stalled at 3 ranks, ASM converged in 15 iterations)."""
    A = sp.csr_matrix(rows)
    d = np.abs(np.asarray(A[np.arange(A.shape[0]), diagonal]).ravel()) if A.shape[0] else np.zeros(0)
    off = np.asarray(abs(A).sum(axis=1)).ravel() - d
    return "bjacobi" if bool(np.all(d > off)) else "asm"


class DistributedMass:
    """The mass operator ``M C`` of a scheme with one (``fourth-order``, ``efg``) on ranks (collective
    methods): its owned rows over the wide halo (``model.mass_rows``), their free block
    ``(M C)_ff`` in the global free numbering, and GMRES on it with the preconditioner of
    :func:`mass_preconditioner` (agreed over the ranks)."""

    def __init__(self, model, rtol: float = KSP_RTOL, maxit: int = KSP_MAXIT):
        op = model.wide
        self.model, self._op = model, op
        self.free = np.flatnonzero(model.free)
        self.col, self.start, self.n_free = free_numbering(model, op)
        self.rows = sp.csr_matrix(model.mass_rows)
        self.M_ff = free_columns(self.rows[self.free], self.col, self.n_free)
        self.rtol, self.maxit = float(rtol), int(maxit)
        self._solver: KrylovSolver | None = None
        pc = mass_preconditioner(self.M_ff, self.start + np.arange(self.free.size))
        #: the preconditioner of the mass solves: "bjacobi" on every rank where all rows are dominant
        self.pc = "bjacobi" if model.allreduce(int(pc == "bjacobi"), "min") else "asm"

    def apply(self, T: np.ndarray) -> np.ndarray:
        """``(M C) T`` on the owned rows (n,) from the owned field T, Dirichlet values included."""
        op = self._op
        x = np.zeros(op.n_loc)
        x[op.own] = T
        op.exchange(x)
        return self.rows @ x

    def solve(self, e: np.ndarray) -> np.ndarray:
        """``(M C)_ff^-1 e`` for owned free values e."""
        if self._solver is None:
            self._solver = _krylov(self.M_ff, comm=self.model.comm, row_start=self.start, n_global=self.n_free,
                                   rtol=self.rtol, pc=self.pc, maxit=self.maxit)
        return self._solver.solve(np.asarray(e, dtype=float))


class DistributedImplicitProblem:
    """A :class:`~fossph.parallel.model.DistributedModel` restricted to its free particles: the
    interface of :class:`fossph.stepping.implicit.ImplicitProblem` on owned values (collective
    methods). Linear problems solve ``(I - gamma L_ff) x = b`` (:class:`DistributedShiftedSolver`);
    nonlinear ones take full Newton steps as serially
    (:func:`fossph.stepping.solvers.newton`), each linear solve a PETSc one on the Jacobian
    ``I - gamma J_ff`` of the scheme (:meth:`jacobian`). ``solver`` is ``time.solver``
    (:data:`PARALLEL_SOLVERS`), ``rtol`` / ``maxit`` the Krylov solves'."""

    #: no mass operator: the integrators' ``y`` is the free field itself
    mass = False

    def __init__(self, model, solver: str = "auto", rtol: float = KSP_RTOL, maxit: int = KSP_MAXIT):
        why = linear_reason(model)
        if why is not None:
            raise InputError(f"time.integrator: {why}")
        pc = self._preconditioner(model, solver)
        self.model = model
        comm = model.comm
        self.linear = model.linear_in_state  # an enthalpy state is nonlinear whatever k: T(H)
        op = model.operator if self.linear else model.newton_halo()
        self._op = op
        self.free = np.flatnonzero(model.free)
        self.dirichlet = model.boundaries.dirichlet
        self.solver_method = solver
        self.fast = None
        self.chebyshev_iterations = 0
        self.chebyshev_solves = 0
        self.solver_used: str | None = None
        nf = int(self.free.size)
        # the global numbers of the free particles over the operator's wide halo (-1: Dirichlet)
        self._col, start, self.n_global_free = free_numbering(model, op)
        self.row_start = start
        self._rtol, self._maxit, self._pc = rtol, maxit, pc
        self._forcing = None
        self._const_c = False
        self.rtol = float(rtol)
        if not self.linear:
            self.shifted = DistributedShiftedSolver(comm, sp.csr_matrix((nf, self.n_global_free)), start,
                                                    self.n_global_free, pc, rtol, maxit, cache=1)
            #: the counters of Newton's linear solves (the serial problem's ``newton_solver``)
            self.newton_solver = self.shifted
            return
        self._L_ff: sp.csr_matrix | None = None
        #: the spectral radius of L_ff for the Chebyshev iteration of "auto" / "chebyshev" (None: not used)
        self.radius = None
        if solver in ("auto", "chebyshev") and not self.mass:
            self.radius = abs(model.jacobian_radius(constant_values(model.k, model.dim), 0.0))
        self.shifted = DistributedShiftedSolver(comm, lambda: self.L_ff, start, self.n_global_free, pc, rtol,
                                                maxit, mass=self._mass_ff)
        # the constant part of the rate and the Dirichlet values: agreed, so every rank takes the same branch
        self._const_c = bool(model.allreduce(int(op.c is not None), "min"))
        steady_g = not model.allreduce(int(model.boundaries.time_dependent_dirichlet), "max")
        if self._const_c and steady_g:
            self._forcing = self.forcing(0.0)

    def _preconditioner(self, model, solver: str) -> str:
        """PETSc's preconditioner of the systems for ``time.solver`` (:data:`PARALLEL_SOLVERS`)."""
        return parallel_solver(solver)

    @property
    def L_ff(self) -> sp.csr_matrix:
        """Linear problems: the owned free rows of ``L`` in the global free numbering (built on first use)."""
        if self._L_ff is None:
            op = self._op
            self._L_ff = self._free_rows(op.L[op.own[self.free]])
        return self._L_ff

    def _mass_ff(self) -> sp.csr_matrix | None:
        """The owned free rows of the mass operator (global free columns); None: the identity."""
        return None

    def _free_rows(self, rows: sp.spmatrix) -> sp.csr_matrix:
        """Owned free rows over the wide local columns -> columns in the global free numbering
        (Dirichlet columns dropped: known values)."""
        return free_columns(rows, self._col, self.n_global_free)

    def set_rtol(self, rtol: float) -> None:
        """Kept at the simulation's ``solver_rtol``: on ranks the Krylov tolerance is set explicitly."""

    @property
    def sparse_method(self) -> str:
        return self.shifted.method

    @property
    def autonomous(self) -> bool:
        return self._forcing is not None

    def action(self, t: float, x: np.ndarray) -> np.ndarray:
        return x

    def unmass(self, e: np.ndarray) -> np.ndarray:
        return e

    def full(self, t: float, x: np.ndarray) -> np.ndarray:
        """The owned field (n,) from owned free values x at time t (Dirichlet values at t)."""
        T = np.empty(self.model.n)
        T[self.free] = x
        self.model.constrain(t, T)
        return T

    def _rate(self, t: float, T: np.ndarray) -> np.ndarray:
        m = self.model
        if not self.linear:
            return m.rate(t, T)
        if self._const_c:
            return m.operator.rate(T)
        return m.operator.matvec(T) + m.generic_rate(t, np.zeros(m.n))

    def forcing(self, t: float) -> np.ndarray:
        """Linear problems: ``L_fd g(t) + c_f(t)`` on the owned free rows (collective); computed once
        when constant."""
        if self._forcing is not None:
            return self._forcing
        return self._rate(t, self.full(t, np.zeros(self.free.size)))[self.free]

    def rate_free(self, t: float, x: np.ndarray) -> np.ndarray:
        """``F_f(t, [x; g(t)])`` (collective)."""
        return self._rate(t, self.full(t, x))[self.free]

    def jacobian(self, t: float, T: np.ndarray, full: bool = False) -> sp.csr_matrix:
        """``dF_f / dT_f``: owned free rows, columns in the global free numbering (collective for a
        nonlinear problem: the halo temperatures are exchanged). Nonlinear: the scheme's
        Jacobian on the wide halo with ``k'`` and a source's ``dG/dT`` by central differences, as
        :meth:`fossph.HeatModel.jacobian`."""
        if full:
            raise InputError("the full Jacobian of a distributed model is not assembled")
        if self.linear:
            return self.L_ff
        m, op = self.model, self._op
        x = np.zeros(op.n_loc)
        x[op.own] = T
        op.exchange(x)
        # an enthalpy state: the Jacobian in T on the halo's temperatures, times dT/dH by columns
        slope = m.state_slope(x)
        x, T = m.state_temperatures(x), m.state_temperatures(T)
        m.agree_ratio_box(x)

        def rows():
            J = sp.csr_matrix(m.jacobian_conduction.jacobian(x, *_k_slope(m.k, x), t)[op.own])
            if callable(m.source) and getattr(m.source, "depends_on_temperature", True):
                d = 1e-6 * (1.0 + np.abs(T))  # the step of _k_slope at the owned particles
                g = (np.asarray(m.source(m.particles.x, t, T + d), dtype=float)
                     - np.asarray(m.source(m.particles.x, t, T - d), dtype=float)) / (2.0 * d)
                J = J + sp.csr_matrix((np.broadcast_to(g, (m.n,)), (np.arange(m.n), op.own)), shape=J.shape)
            J = sp.csr_matrix(sp.diags(np.where(m.free, m.inv_capacity, 0.0)) @ J)
            if slope is not None:
                J = sp.csr_matrix(J @ sp.diags(slope))
            return self._free_rows(J[self.free])

        J = m._safe(rows, 0)
        m.raise_failures()
        return J

    def solve_step(self, t_new: float, gamma: float, rhs: np.ndarray, guess: np.ndarray,
                   newton_tol: float = 1e-10, max_newton: int = 25) -> tuple[np.ndarray, int]:
        """Solve ``x - gamma F_f(t_new, x) = rhs`` (collective); returns (x, Newton iterations; 0 for
        linear problems)."""
        self.solver_used = self.shifted.method
        if self.linear:
            b = rhs + gamma * self.forcing(t_new)
            x = self._chebyshev(gamma, b, guess)
            return (x, 0) if x is not None else (self.shifted.solve(gamma, b, guess), 0)
        return self._newton(t_new, gamma, rhs, guess.copy(), newton_tol, max_newton)

    def _chebyshev(self, gamma: float, b: np.ndarray, guess: np.ndarray) -> np.ndarray | None:
        """``(I - gamma L_ff)^-1 b`` by the distributed Chebyshev iteration where the serial
        ``"auto"`` takes it (the condition bound ``1 + gamma |lambda|_max`` below
        :data:`~fossph.stepping.solvers.CHEBYSHEV_KAPPA`, or always with ``"chebyshev"``), else None
        (PETSc then). A solve that does not reach the tolerance (the spectrum left the interval)
        falls back to PETSc, as the serial one falls back to its sparse solver."""
        if self.radius is None:
            return None
        beta = 1.0 + gamma * SPECTRUM_MARGIN * self.radius
        if not (self.solver_method == "chebyshev" or beta <= CHEBYSHEV_KAPPA):
            return None
        m = self.model
        bo, xo = np.zeros(m.n), np.zeros(m.n)
        bo[self.free], xo[self.free] = b, guess
        maxit = int(20 + 2.0 * math.sqrt(beta) * math.log(2.0 / self.rtol))
        x, its, res = self._op.shifted_solve(gamma, bo, xo, beta, self.rtol, maxit)
        self.chebyshev_iterations += its
        self.chebyshev_solves += 1
        bmax = m.allreduce(float(np.max(np.abs(b))) if b.size else 0.0, "max")
        if res <= self.rtol * max(bmax, 1e-300) and m.allreduce(int(np.all(np.isfinite(x))), "min"):
            self.solver_used = "chebyshev"
            return x[self.free]
        return None

    def _newton(self, t: float, gamma: float, rhs: np.ndarray, x: np.ndarray, tol: float,
                maxit: int) -> tuple[np.ndarray, int]:
        """:func:`fossph.stepping.solvers.newton` on ranks: a PETSc solve of ``I - gamma J_ff`` per
        iteration, the stopping test on the global largest update."""
        m = self.model
        scale = max(1.0, m.allreduce(float(np.max(np.abs(x))) if x.size else 0.0, "max"))
        size = math.inf
        for it in range(1, maxit + 1):
            T = self.full(t, x)
            F = x - gamma * m.rate(t, T)[self.free] - rhs
            J = self.jacobian(t, T)
            A = _shifted_matrix(J, self.row_start, gamma)
            solver = _krylov(A, comm=m.comm, row_start=self.row_start, n_global=self.n_global_free,
                             rtol=self._rtol, pc=self._pc, maxit=self._maxit)
            dx = solver.solve(-F)
            self.shifted.factorisations += 1
            self.shifted.iterations += int(solver.last_iterations)
            self.shifted.solves += 1
            x += dx
            finite = m.allreduce(int(np.all(np.isfinite(x))), "min")
            if not finite:
                raise NumericalError(f"Newton iteration diverged at t = {t:.6g}")
            size = m.allreduce(float(np.max(np.abs(dx))) if dx.size else 0.0, "max")
            if size <= tol * scale:
                return x, it
        raise NumericalError(f"Newton did not converge in {maxit} iterations at t = {t:.6g} "
                             f"(last update {size:.3g}); use a smaller step")

    def info(self) -> dict[str, Any]:
        """The solver's counters (same on every rank)."""
        s = self.shifted
        return {"solver": self.solver_used or s.method, "factorisations": s.factorisations,
                "chebyshev_iterations": self.chebyshev_iterations, "chebyshev_solves": self.chebyshev_solves,
                "krylov_iterations": s.iterations, "krylov_solves": s.solves}


class DistributedMassProblem(DistributedImplicitProblem):
    """:class:`DistributedImplicitProblem` of a model with a mass operator (``M C dT/dt = F``,
    scheme ``fourth-order``): the serial :class:`fossph.stepping.implicit.MassImplicitProblem` on
    ranks. The integrators step ``y = (M C)_ff x + (M C)_fd g(t)`` (one exchange), solve
    ``(M C)_ff - gamma L_ff`` by PETSc (the matrix on the union of both patterns) and take
    ``(M C)_ff^-1`` of their error estimates from :class:`DistributedMass`. Nonlinear problems (k(T)
    on the Kirchhoff rows, walls nonlinear in T, sources depending on T) take the serial simplified
    Newton iteration on ``(M C)_ff - gamma J_ff``: one PETSc matrix and preconditioner kept while the
    iteration contracts, refreshed where it does not, with the same global tests on every rank."""

    mass = True

    def __init__(self, model, solver: str = "auto", rtol: float = KSP_RTOL, maxit: int = KSP_MAXIT):
        if solver == "chebyshev":
            raise InputError(f"solver 'chebyshev' does not apply to a model with a mass operator "
                             f"(scheme {model.scheme!r}); use 'auto', 'amg', 'petsc' or 'ilu'")
        super().__init__(model, solver, rtol, maxit)
        self._mass = model.distributed_mass()
        self.M_ff = self._mass.M_ff
        self._newton_solver: tuple[float, KrylovSolver] | None = None  # (gamma, the solver of M - gamma J)

    def _mass_ff(self) -> sp.csr_matrix:
        return self.model.distributed_mass().M_ff

    def _preconditioner(self, model, solver: str) -> str:
        """As :class:`DistributedImplicitProblem`; with ``"auto"`` and a mass operator that is not diagonally
        dominant (EFG's consistent mass, :func:`mass_preconditioner`) the mass solves' additive Schwarz: the
        systems ``(M C)_ff - gamma L_ff`` inherit the mass's conditioning (1e5-1e6), on which GAMG took
        60-600 iterations a solve and did not reach 1e-14 in 3D, ASM some 15."""
        pc = parallel_solver(solver)
        return "asm" if solver == "auto" and model.distributed_mass().pc == "asm" else pc

    def action(self, t: float, x: np.ndarray) -> np.ndarray:
        return self._mass.apply(self.full(t, x))[self.free]

    def unmass(self, e: np.ndarray) -> np.ndarray:
        return self._mass.solve(e)

    def _rate(self, t: float, T: np.ndarray) -> np.ndarray:
        """``F(t, T)`` (owned) of ``M C dT/dt = F``."""
        m = self.model
        if self.linear and self._const_c:
            return m.operator.rate(T)
        if self.linear:
            return m.operator.matvec(T) + m.mass_rate(t, np.zeros(m.n))
        return m.mass_rate(t, T)

    def jacobian(self, t: float, T: np.ndarray, full: bool = False) -> sp.csr_matrix:
        """``dF_f / dT_f`` of ``M C dT/dt = F``: owned free rows, global free columns (collective for a
        nonlinear problem): the fourth-order rows' Jacobian on the wide halo (exact in ``k_ref(T)``,
        the Kirchhoff variable's derivative), a source's ``dG/dT`` through ``M`` by central
        differences, as :meth:`fossph.HeatModel.mass_jacobian`."""
        if full:
            raise InputError("the full Jacobian of a distributed model is not assembled")
        if self.linear:
            return self.L_ff
        m, op = self.model, self._op
        cond = m.jacobian_conduction
        x = np.zeros(op.n_loc)
        x[op.own] = T
        op.exchange(x)
        gl = None
        if callable(m.source) and getattr(m.source, "depends_on_temperature", True):  # the same on every rank
            d = 1e-6 * (1.0 + np.abs(T))
            gl = np.zeros(op.n_loc)
            gl[op.own] = (np.asarray(m.source(m.particles.x, t, T + d), dtype=float)
                          - np.asarray(m.source(m.particles.x, t, T - d), dtype=float)) / (2.0 * d)
            op.exchange(gl)

        def rows():
            J = cond.jacobian(x, *_k_slope(m.k, x), t)
            if gl is not None:
                J = J + sp.csr_matrix(cond.mass) @ sp.diags(gl)
            J = sp.csr_matrix(sp.csr_matrix(J)[op.own[self.free]])
            return self._free_rows(J)

        J = m._safe(rows, 0)
        m.raise_failures()
        return J

    def solve_step(self, t_new: float, gamma: float, rhs: np.ndarray, guess: np.ndarray,
                   newton_tol: float = 1e-10, max_newton: int = 25) -> tuple[np.ndarray, int]:
        """Solve ``M_ff x + M_fd g(t_new) - gamma F_f(t_new, x) = rhs`` (collective)."""
        self.solver_used = self.shifted.method
        if self.linear:
            b = rhs - self.action(t_new, np.zeros(self.free.size)) + gamma * self.forcing(t_new)
            return self.shifted.solve(gamma, b, guess), 0
        m = self.model

        def refresh(x):
            A = sp.csr_matrix(self.M_ff - gamma * self.jacobian(t_new, self.full(t_new, x)))
            self._newton_solver = (gamma, _krylov(A, comm=m.comm, row_start=self.row_start,
                                                  n_global=self.n_global_free, rtol=self._rtol, pc=self._pc,
                                                  maxit=self._maxit))
            self.shifted.factorisations += 1

        def step(x):
            r = self.action(t_new, x) - gamma * m.mass_rate(t_new, self.full(t_new, x))[self.free] - rhs
            assert self._newton_solver is not None
            solver = self._newton_solver[1]
            dx = solver.solve(-r)
            self.shifted.iterations += int(solver.last_iterations)
            self.shifted.solves += 1
            return dx

        def largest(v):  # the same number on every rank (inf on all where any is not finite)
            if not m.allreduce(int(np.all(np.isfinite(v))), "min"):
                return math.inf
            return m.allreduce(float(np.max(np.abs(v))) if v.size else 0.0, "max")

        scale = max(1.0, m.allreduce(float(np.max(np.abs(guess))) if guess.size else 0.0, "max"))
        fresh = self._newton_solver is None or self._newton_solver[0] != gamma
        return simplified_newton(guess.copy(), step, refresh, largest, newton_tol, scale, max_newton, t_new, fresh)


def implicit_problem(model, solver: str = "auto", rtol: float = KSP_RTOL,
                     maxit: int = KSP_MAXIT) -> DistributedImplicitProblem:
    """The restricted problem of a distributed model: with its mass operator where it has one."""
    cls = DistributedMassProblem if getattr(model, "mass_rows", None) is not None else DistributedImplicitProblem
    return cls(model, solver, rtol, maxit)


# --------------------------------------------------------------------------- adaptive steps
def _global_squares(comm, v: np.ndarray) -> tuple[float, int]:
    """The sum of ``v^2`` over the ranks' vectors, added in rank order (the same number on every rank),
    and their total length."""
    parts = comm.allgather((float(np.dot(v, v)), int(v.size)))
    return math.fsum(s for s, _ in parts), sum(c for _, c in parts)


def _global_rms(comm, v: np.ndarray) -> float:
    """sqrt(mean(v^2)) over the ranks' vectors (the same number on every rank)."""
    total, n = _global_squares(comm, v)
    return math.sqrt(total / n) if n else 0.0


class GlobalController(StepController):
    """:class:`~fossph.stepping.adaptive.StepController` whose error norm is over all ranks."""

    def __init__(self, comm, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.comm = comm

    def norm(self, err: np.ndarray, x: np.ndarray, x0: np.ndarray) -> float:
        w = self.atol + self.rtol * np.maximum(np.abs(x), np.abs(x0))
        w = np.where(w > 0, w, 1.0)
        return _global_rms(self.comm, err / w)


def first_step(model, integrator, T: np.ndarray, t: float, rtol: float, atol: float) -> float:
    """:func:`fossph.stepping.adaptive.first_step` with global norms (collective)."""
    free = model.free
    w = atol + rtol * np.abs(T[free])
    d0 = _global_rms(model.comm, T[free] / w)
    d1 = _global_rms(model.comm, model.rate(t, T)[free] / w)
    if d1 <= 1e-12:
        return 1e-6
    if d0 < 1e-5:
        return float((0.01 / d1) ** (1.0 / (error_order(integrator) + 1)))
    return float(0.01 * d0 / d1)


class ParallelAdaptiveSteps(AdaptiveSteps):
    """:class:`~fossph.stepping.adaptive.AdaptiveSteps` on ranks: global error norms, the step ladder
    of a linear problem (as serially); every rank takes the identical step sequence."""

    def __init__(self, model, integrator, T: np.ndarray, t: float, dt: float | None, rtol: float,
                 atol: float | None, scale: float, h_max: float = np.inf):
        self.integrator = integrator
        self.h_max = float(h_max)
        if not (np.isfinite(rtol) and rtol > 0):
            raise InputError(f"rtol must be positive, got {rtol!r}")
        atol = rtol * scale if atol is None else atol
        h0 = float(dt) if dt is not None else first_step(model, integrator, T, t, rtol, atol)
        self.h0 = min(h0, self.h_max)
        linear = model.linear_in_state  # agreed over the ranks (a property of the problem)
        self.controller = GlobalController(model.comm, error_order(integrator), rtol, atol,
                                           ladder=self.h0 if linear else None)


# --------------------------------------------------------------------------- steady state
def _global_norm(model, v: np.ndarray) -> float:
    """The 2-norm of the ranks' vectors together (their squares summed in rank order; inf if not finite)."""
    total, _ = _global_squares(model.comm, v)
    return math.sqrt(total) if math.isfinite(total) else math.inf


def steady_state(model, t: float = 0.0, solver: str = "auto", rtol: float = KSP_RTOL,
                 maxit: int = KSP_MAXIT, tol: float = 1e-10, max_iter: int = 50) -> np.ndarray:
    """The owned steady field (n,) of a :class:`~fossph.parallel.model.DistributedModel`:
    ``F_f(t, T) = 0`` with wall data at ``t`` (collective; :func:`fossph.steady_state` on ranks).

    Linear problems: one PETSc Krylov solve of ``L_ff x = -(L_fd g + c_f)``. Nonlinear ones (k(T),
    T-dependent sources, walls nonlinear in T): Newton's
    method as serially, from the solution of the system linearised at the mean of the imposed
    temperatures, each step a PETSc solve with the scheme's Jacobian on the wide halo, damped by
    halving until the global residual norm falls; converged when the largest update is below
    ``tol`` times the largest temperature.

    Raises :class:`~fossph.errors.InputError` when no Dirichlet, convective or Robin wall fixes the temperature
    level (the same test as serially, over all ranks)."""
    fixed = model.boundaries.dirichlet.size > 0 or any(np.any(beta != 0) for _, beta in model.boundaries.coefficients(t))
    if not model.allreduce(int(fixed), "max"):
        raise InputError("steady state: the steady problem is singular (no Dirichlet or convective/Robin "
                         "wall fixes the temperature level)")
    P = implicit_problem(model, solver, rtol, maxit)
    if P.linear:
        # L_ff x = -f, i.e. (0 I - 1 L_ff) x = f
        x = P.shifted.solve(1.0, P.forcing(t), None, identity=0.0)
        return P.full(t, x)

    def solve(J: sp.csr_matrix, b: np.ndarray) -> np.ndarray:  # (-J) x = b, as the serial -L_ff
        k = _krylov(sp.csr_matrix(-J), comm=model.comm, row_start=P.row_start, n_global=P.n_global_free,
                    rtol=rtol, pc=P._pc, maxit=maxit)
        return k.solve(b)

    # the first guess: the system linearised at the mean of the imposed temperatures (as serially)
    lo, hi = model.temperature_range(P.full(t, np.zeros(P.free.size)), t)
    x = solve(P.jacobian(t, np.full(model.n, 0.5 * (lo + hi))), P.rate_free(t, np.zeros(P.free.size)))
    res = P.rate_free(t, x)
    rn = _global_norm(model, res)
    scale = max(1.0, model.allreduce(float(np.max(np.abs(P.full(t, x)))), "max"))
    for _ in range(max_iter):
        dx = solve(P.jacobian(t, P.full(t, x)), res)
        lam = 1.0
        while True:  # backtracking (fossph.stepping.solvers.backtrack) on the global norm
            xn = x + lam * dx
            rn_new = _global_norm(model, P.rate_free(t, xn))
            if rn_new < rn or lam < 1e-4:
                break
            lam *= 0.5
        x = xn
        res = P.rate_free(t, x)
        rn = _global_norm(model, res)
        size = model.allreduce(float(np.max(np.abs(lam * dx))) if dx.size else 0.0, "max")
        if size <= tol * scale:
            return P.full(t, x)
    raise NumericalError(f"steady state: Newton did not converge in {max_iter} iterations (residual {rn:.3g})")
