"""Each rank's compiled linear operator and stepper: one halo exchange per rate evaluation.

A linear problem (constant k, time-independent Robin/convection coefficients, no source
depending on T) has the rate ``F(T) = L T + c``. Serially :class:`fossph.HeatModel` pre-composes
``L`` and :class:`fossph.stepping.compiled.LinearStepper` steps it in compiled kernels. Here every rank holds
the **owned rows of L**, with columns over its owned particles and a *wide* halo: every particle
within the reach of the rows (:class:`RateRows.reach`). One rate evaluation is then::

    post the halo receives, pack and send the owned values neighbours need    (one message per
    interior rows (no halo column) by the compiled stencil/CSR kernel            neighbouring rank
    wait, unpack the halo values                                                  and direction)
    border rows

against two exchanges (T, then q) and two uncompiled sparse products in the two-pass rate of
:class:`~fossph.parallel.model.DistributedModel`. The kernels are those of :mod:`fossph.stepping.compiled`
(:class:`fossph.stepping.compiled.StencilSplit`, ``apply``): on lattices the owned rows fall into a few
stencil classes swept as shifted contiguous vectors; other rows are CSR.

**Schemes.** :data:`RATE_ROWS` maps a scheme name to a :class:`RateRows`: how far its rows
reach (for the halo) and a function building the owned rows of L from the rank's wide local
particles. Any scheme whose linear rate is a sparse matrix of local rows works by adding an
entry; the two-pass gradient schemes (``fo-ssph``, ``sph``) compose ``L = C D B`` from gradient
rows of the owned particles and of their neighbours (:func:`gradient_rate_rows`, the compiled
assembly of :mod:`fossph.operators.assembly`), so their rows reach two kernel supports. A direct scheme
(one stencil per particle, such as a positive / M-matrix Laplacian whose stencil for particle
i lies within about 2.2-3.5 local spacings d_i) returns its owned rows directly and reaches
``max stencil radius``; see :func:`register`. The fourth-order scheme (:func:`fourth_rate_rows`)
is direct too: its rows reach :data:`FOURTH_REACH` spacings (checked), its compact rows follow the
lattice that all ranks' particles make together (:func:`global_lattice`), and it keeps the owned rows
of its mass operator on the model.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..errors import InputError, ParticleError
from ..operators import assembly
from ..operators.fourth import FourthOrderConduction
from ..operators.mehrstellen import axis_index, axis_spacing
from ..operators.positive import RADIUS, WIDER, PositiveConduction
from ..stepping import compiled as fast
from ..stepping.compiled import EXPLICIT_METHODS, sparse_steps
from . import efg

TAG_WIDE = 23
#: a halo wait polls this long, then sleeps SLEEP_SECONDS between polls
SPIN_SECONDS = 2e-4
SLEEP_SECONDS = 5e-5


@dataclass
class RateRows:
    """How a scheme's linear rate is built on a rank.

    ``reach(support, hmax, dmax) -> float``: a distance such that every column of a row lies
    within it of the row's particle, and every particle the row's construction looks at (its
    neighbour search) too; ``support`` the kernel support in units of h, ``hmax`` / ``dmax`` the
    global largest smoothing length and spacing.
    ``build(model, particles, owned) -> (L, c)``: ``particles`` the rank's wide local particles
    (owned + halo, increasing global index), ``owned`` (n_own,) their owned positions; ``L`` a
    CSR ``(n_loc, n_loc)`` whose rows at ``owned`` are the serial operator's rows of those
    particles (zero on Dirichlet rows, other rows empty), columns in local numbering; ``c`` the
    constant part on the owned rows (n_own,), or None to take it from the model's generic rate
    at ``T = 0``.
    """

    reach: Callable[[float, float, float], float] | None  # None: ``model_reach`` (rate_rows)
    build: Callable
    #: ``model_reach(model) -> float``: the reach from the model itself where ``reach`` is None (the
    #: positive stencils' options, EFG's background grid: collective, called by every rank together)
    model_reach: Callable | None = None
    #: ``check_reach(serial_model) -> float``: the reach in the largest spacing that ``fossph check --ranks``
    #: reports for a serial model of the scheme (None: the kernel's two supports or the fixed reach)
    check_reach: Callable | None = None


def gradient_rate_rows(model, particles, owned):
    """``L = diag(cfree) D diag(k) B`` on the owned rows, for the two-pass gradient schemes.

    The gradient rows of the owned particles *and of their neighbours* are assembled with the
    compiled assembly (their moment matrices need every neighbour: the wide halo holds them),
    placed into a local stacked ``(dim n_loc, n_loc)`` matrix, the flux operator ``B`` built
    from the wall conditions of the local particles (``B = Mq K G - Mt`` with flux walls, as
    :class:`fossph.HeatModel` does) and the divergence product taken over the owned rows only
    (:func:`fossph.operators.assembly.divergence_product`, zero ``rowscale`` elsewhere). Local particles
    are numbered in increasing global index, so every sum runs in the serial order.
    """

    n_loc, dim = particles.n, particles.dim
    owned = np.asarray(owned, dtype=np.int64)
    kernel = model.kernel
    indptr, indices = assembly.neighbour_csr(particles, kernel.support)
    _, own_cols = assembly.restrict_rows(indptr, indices, owned)
    rows = np.union1d(owned, own_cols).astype(np.int64)  # owned particles and their neighbours
    del own_cols
    ip, ind = assembly.restrict_rows(indptr, indices, rows)
    del indptr, indices
    if assembly.SCHEMES[model.gscheme]:  # SPH: the kernel's derivative
        w = assembly.pair_kernel_values(particles, kernel, ip, ind, derivative=True, rows=rows)
        Gr = assembly.gradient_matrix(particles, ip, ind, w, None, rows=rows)
    else:
        w = assembly.pair_kernel_values(particles, kernel, ip, ind, rows=rows)
        A = assembly.moment_matrices(particles, ip, ind, w, rows=rows)
        Gr = assembly.gradient_matrix(particles, ip, ind, w, np.linalg.inv(A), rows=rows)
        del A
    del ip, ind, w
    # the stacked rows (dim m, n_loc) placed at their particles: (dim n_loc, n_loc), same data
    m = rows.size
    counts = np.zeros(dim * n_loc, dtype=np.int64)
    per_row = np.diff(Gr.indptr)
    for a in range(dim):
        counts[a * n_loc + rows] = per_row[a * m:(a + 1) * m]
    gptr = np.zeros(dim * n_loc + 1, dtype=Gr.indptr.dtype)
    np.cumsum(counts, out=gptr[1:])
    G = sp.csr_matrix((Gr.data, Gr.indices, gptr), shape=(dim * n_loc, n_loc))
    G.has_sorted_indices = True
    del Gr, counts, per_row
    kaxis = np.broadcast_to(np.asarray(model.k.constant, dtype=float), (dim,))
    cfree = np.zeros(n_loc)
    cfree[owned] = np.where(model.free, model.inv_capacity, 0.0)
    bounds = BoundarySet(particles, model.conditions)
    if bounds.has_flux:
        Mq, Mt, _ = bounds.flux_matrices(0.0)
        B = sp.csr_matrix(Mq @ sp.diags(np.repeat(kaxis, n_loc)) @ G - Mt)
        B.sort_indices()
        bscale = np.ones(dim)
    else:
        B, bscale = G, kaxis
    L = assembly.divergence_product(G, B, bscale, cfree)
    return L, None


def positive_rate_rows(model, particles, owned):
    """The positive (M-matrix) stencils of :mod:`fossph.operators.positive` on the owned rows.

    Built from the wide local particles (which hold every candidate within the widest stencil
    radius of an owned particle, so each owned row finds the serial stencil), with the wall
    conditions of the local particles; ``L = diag(cfree) W(k)`` as :class:`fossph.HeatModel`
    composes it. The local :class:`~fossph.operators.positive.PositiveConduction` is kept on the model
    (``model.local_conduction``) for the generic rate (``k(T)``: pair conductivities from the
    exchanged temperatures). Returns ``(None, None)`` for a nonlinear problem.
    """

    n_loc = particles.n
    owned = np.asarray(owned, dtype=np.int64)
    free = np.zeros(n_loc, dtype=bool)
    free[owned] = model.free
    bounds = BoundarySet(particles, model.conditions)
    try:
        cond = PositiveConduction(particles, bounds, model.k, free, rows=owned,
                                  value_range=model.wall_value_range(), **model.options)
    except ParticleError as err:  # name the particle by its global index
        raise model.global_particle(err, model.wide_gid) from None
    model.local_conduction = cond
    if model.operator_why is not None:
        return None, None
    cfree = np.zeros(n_loc)
    cfree[owned] = np.where(model.free, model.inv_capacity, 0.0)
    L = sp.csr_matrix(sp.diags(cfree) @ cond.matrix(model.k.constant))
    L.sum_duplicates()
    L.eliminate_zeros()
    return L, None


#: how far the fourth-order rows may reach, in the largest spacing: a Mehrstellen block one spacing,
#: an RBF-FD stencil (the 2-3 npoly nearest particles, widened where they do not determine the fit)
#: some 3-6 at walls and corners; checked on every rank when the rows are built
FOURTH_REACH = 8.0


def global_lattice(model) -> tuple[tuple[int, ...], np.ndarray, np.ndarray] | None:
    """``(shape, h, lo)`` of the complete uniform tensor lattice that the ranks' owned particles make
    together, else None: the test of :func:`fossph.operators.mehrstellen.lattice_index` on the
    union of the ranks' particles (the same answer on every rank; collective)."""
    x = model.particles.x
    dim = x.shape[1]
    parts = model.comm.allgather((x.min(axis=0), [np.unique(x[:, a]) for a in range(dim)]))
    lo = np.min([p[0] for p in parts], axis=0)
    shape, h, index = [], [], np.empty((x.shape[0], dim), dtype=np.int64)
    ok = True
    for a in range(dim):
        axis = axis_spacing(np.unique(np.concatenate([p[1][a] for p in parts])))
        if axis is None:
            return None
        m, ha = axis
        k = axis_index(x[:, a], float(lo[a]), ha)
        ok = ok and k is not None
        shape.append(m)
        h.append(ha)
        if k is not None:
            index[:, a] = k
    if not model.allreduce(int(ok), "min") or model.n_global != int(np.prod(shape)):
        return None
    # every lattice position once: the positions' sums and sums of squares (exact integers) are those of 0..N-1
    flat = np.ravel_multi_index(index.T, shape)
    big = flat.astype(object)  # Python integers: the sums are exact
    sums = model.comm.allgather((bool(np.unique(flat).size == flat.size), int(flat.sum()), int(np.dot(big, big))))
    N = model.n_global
    if not all(p[0] for p in sums) or sum(p[1] for p in sums) != N * (N - 1) // 2 \
            or sum(p[2] for p in sums) != (N - 1) * N * (2 * N - 1) // 6:
        return None
    return tuple(shape), np.array(h), lo


def fourth_rate_rows(model, particles, owned):
    """The fourth-order rows (:class:`fossph.operators.fourth.FourthOrderConduction`) on the owned rows.

    Built from the wide local particles with the wall conditions of the local particles; compact
    (Mehrstellen) rows where the particles are a uniform lattice as a whole (``model.global_lattice``:
    a particle's row is compact where its 3^dim block lies in the global lattice), RBF-FD rows
    elsewhere, each from its nearest particles, which the wide halo holds: every column of every
    owned row is checked to lie within the halo's reach, so the rows are the serial ones. ``L`` is
    the operator of ``F = L T + c`` in ``M C dT/dt = F`` (no division by the capacity); the local
    operator is kept on the model (``model.mass_conduction``) for its mass operator, its wall terms
    and, for a nonlinear problem (``(None, None)`` returned), its Kirchhoff rate and Jacobian.
    """
    n_loc = particles.n
    owned = np.asarray(owned, dtype=np.int64)
    free = np.zeros(n_loc, dtype=bool)
    free[owned] = model.free
    bounds = BoundarySet(particles, model.conditions)
    lattice = False  # or (shape, h, index): the particles in the global lattice
    if model.global_lattice is not None:
        shape, h, lo = model.global_lattice
        lattice = (shape, h, np.rint((particles.x - lo) / h).astype(np.int64))
    try:
        cond = FourthOrderConduction(particles, bounds, model.k, free, model.kernel, lattice=lattice, **model.options)
    except ParticleError as err:  # name the particle by its global index
        raise model.global_particle(err, model.wide_gid) from None
    # the columns of every row: its off-diagonal weights and its mass operator
    reach = FOURTH_REACH * model.dmax
    far = _farthest_column(particles.x, sp.csr_matrix(abs(cond.W) + abs(cond.mass)), owned)
    if far >= reach:
        raise InputError(f"scheme: a fourth-order stencil on rank {model.rank} reaches {far / model.dmax:.3g} "
                         f"spacings, beyond the halo of parallel runs ({FOURTH_REACH:g}); run it serially")
    model.mass_conduction = cond
    if model.operator_why is not None:  # nonlinear (k(T), walls nonlinear in T, ...): Newton's rows only
        return None, None
    L = cond.matrix(model.k.constant, 0.0, free.astype(float))
    L.eliminate_zeros()
    return L, None


def _farthest_column(x: np.ndarray, A: sp.csr_matrix, rows: np.ndarray) -> float:
    """The largest distance between a row's particle and a column's over ``rows`` of ``A``."""
    sub = sp.coo_matrix(A[rows])
    if sub.nnz == 0:
        return 0.0
    return float(np.max(np.linalg.norm(x[sub.col] - x[rows[sub.row]], axis=1)))


def _positive_reach(options: dict) -> Callable[[float, float, float], float]:
    def reach(support: float, hmax: float, dmax: float) -> float:

        # candidates within radius (d_i + d_j) / 2, widened rows within WIDER[-1] d_i
        return max(float(options.get("radius", RADIUS)), *WIDER) * dmax * (1 + 1e-9)
    return reach


def _two_supports(support: float, hmax: float, dmax: float) -> float:
    # a column j of row i: a neighbour k of i with j a neighbour of k, so
    # |x_i - x_j| < support (h_ik + h_kj) <= 2 support hmax; the moment matrix of k looks no further
    return 2.0 * support * hmax * (1 + 1e-9)


#: the schemes whose linear rate a rank builds as a compiled operator (see :func:`register`)
RATE_ROWS: dict[str, RateRows] = {
    "fo-ssph": RateRows(_two_supports, gradient_rate_rows),
    "sph": RateRows(_two_supports, gradient_rate_rows),
    # reach from the model's stencil options: see rate_rows()
    "positive": RateRows(None, positive_rate_rows, lambda model: _positive_reach(model.options)(0.0, 0.0, model.dmax)),
    "fourth-order": RateRows(lambda support, hmax, dmax: FOURTH_REACH * dmax * (1 + 1e-9), fourth_rate_rows),
    # the background grid of all ranks (fossph.parallel.efg): two supports and a cell
    "efg": RateRows(None, efg.efg_rate_rows, efg.efg_reach, efg.serial_reach),
}


def rate_rows(model) -> RateRows:
    """The :class:`RateRows` of ``model.scheme``; a reach from the model (the positive stencils'
    options, EFG's background grid) is taken when the returned ``reach`` is called (collective)."""
    spec = RATE_ROWS[model.scheme]
    if spec.reach is None:
        model_reach = spec.model_reach
        assert model_reach is not None  # a scheme without a fixed reach gives one from the model
        return RateRows(lambda support, hmax, dmax: model_reach(model), spec.build)
    return spec


def register(scheme: str, reach: Callable[[float, float, float], float], build: Callable) -> None:
    """Let the parallel path run ``scheme``'s linear problems with a compiled per-rank operator.

    For a direct scheme whose row i is a stencil over the particles within ``r_max d_i`` (a
    positive / M-matrix Laplacian: ``r_max`` about 2.2, up to 3.5 where the stencil widens), use
    ``reach = lambda support, hmax, dmax: r_max * dmax * (1 + 1e-9)`` and a ``build`` returning
    its owned rows (assembled from the wide local particles, which hold every particle within
    ``reach`` of an owned one, so the stencil search sees what the serial one sees) and None.
    """
    RATE_ROWS[scheme] = RateRows(reach, build)


def stencil_rtol(particles) -> float:
    """The tolerance under which lattice rows count as one stencil class: the serial
    :data:`fossph.stepping.compiled.STENCIL_RTOL`, or the rounding of the pair offsets ``x_j - x_i`` relative
    to the spacing where coordinates are large against it (``4 eps max|x| / min d``: a rank whose
    particles lie at x in [1, 2] with d = 1/640 has values equal to 3e-13 only, and its rows
    would all fall to CSR)."""

    if particles.n == 0:
        return fast.STENCIL_RTOL
    scale = float(np.max(np.abs(particles.x))) / max(float(np.min(particles.spacing)), 1e-300)
    return max(fast.STENCIL_RTOL, 4.0 * np.finfo(float).eps * scale)


def _stencil_args(split):
    s = split
    return (s.chunk_start, s.chunk_count, s.chunk_stride, s.class_ptr, s.offsets, s.coefs, s.sizes, s.exc_rows,
            s.exc_indptr, s.exc_indices, s.exc_data, s.fix_rows)


class LocalOperator:
    """The owned rows of ``L`` on one rank, applied with one halo exchange (collective methods).

    ``domain`` is the wide :class:`~fossph.parallel.halo.LocalDomain` (send lists filled),
    ``L`` (n_loc, n_loc) CSR with the owned rows set. Vectors of the owned particles (n_own,)
    go in and out; the local vectors (n_loc,) are internal. ``c`` (owned) is set by
    :meth:`set_constant` (None: the constant part depends on time, no stepper).
    """

    def __init__(self, comm, domain, L: sp.csr_matrix, free: np.ndarray, overlap: bool = True,
                 rtol: float | None = None):

        self.comm = comm
        self.domain = domain
        self.n_loc = int(domain.gid.size)
        self.own = np.ascontiguousarray(domain.owned, dtype=np.int64)
        self.n = self.own.size
        self._init_exchange(domain)
        self.c: np.ndarray | None = None
        #: the number of wide local particles it was built on (set by its model)
        self.particles_n: int | None = None
        self._parts: list[tuple[fast.StencilSplit, tuple]] = []
        if L is None:  # the exchange only (a nonlinear problem's generic rate on the wide halo)
            self.L, self.nnz, self.stencil_rows = None, 0, 0
            self.rows = self.interior = self.border = np.zeros(0, dtype=np.int64)
            return
        L = sp.csr_matrix(L)
        L.sort_indices()
        self.L = L
        self.nnz = int(L.nnz)
        self.rows = np.ascontiguousarray(self.own[np.asarray(free, dtype=bool)])
        is_halo = np.zeros(self.n_loc, dtype=bool)
        is_halo[domain.halo] = True
        touches = np.bincount(np.repeat(np.arange(self.n_loc), np.diff(L.indptr)), weights=is_halo[L.indices],
                              minlength=self.n_loc)[self.rows] > 0
        if overlap:
            self.interior, self.border = self.rows[~touches], self.rows[touches]
        else:
            self.interior, self.border = self.rows[:0], self.rows
        # interior rows: the split may sweep over other rows (they receive the base value and the
        # border pass overwrites its own); border rows: no merged gaps, so they write their rows only
        self._k = fast._kernels()
        for rows, gap in ((self.interior, fast.MERGE_GAP), (self.border, 0)):
            if rows.size:
                split = fast.StencilSplit(L, rows, merge_gap=gap, rtol=max(fast.STENCIL_RTOL, rtol or 0.0))
                self._parts.append((split, _stencil_args(split)))
        self.stencil_rows = sum(s.stencil_rows for s, _ in self._parts)
        self._c_loc = np.zeros(self.n_loc)
        self._zero = np.zeros(self.n_loc)

    def _init_exchange(self, domain) -> None:
        # the exchange: owned values (local positions) to each neighbour, halo slots from each
        self._send = {int(r): np.ascontiguousarray(self.own[p]) for r, p in domain.send.items()}
        self._recv = {int(r): np.ascontiguousarray(p, dtype=np.int64) for r, p in domain.recv.items()}
        self._sbuf = {r: np.empty(p.size) for r, p in self._send.items()}
        self._rbuf = {r: np.empty(p.size) for r, p in self._recv.items()}
        from .comm import mpi

        self._waitall = mpi().Request.Waitall
        self._testall = mpi().Request.Testall
        self.exchanges = 0
        self.messages = 0
        self.bytes_sent = 0
        self._buffers: list[np.ndarray] = []
        self._last_out: np.ndarray | None = None
        self._last_t: float | None = None
        self._last_method: str | None = None

    @property
    def halo_size(self) -> int:
        return int(self.domain.halo.size)

    def set_constant(self, c: np.ndarray | None) -> None:
        self.c = None if c is None else np.ascontiguousarray(c, dtype=float)
        self._c_loc[:] = 0.0
        if self.c is not None:
            self._c_loc[self.own] = self.c
        self._has_c = self.c is not None and bool(np.any(self.c[self.rows_owned()]))

    def rows_owned(self) -> np.ndarray:
        """Positions of the free rows in the owned vector."""
        pos = np.empty(self.n_loc, dtype=np.int64)
        pos[self.own] = np.arange(self.n)
        return pos[self.rows]

    def exchange(self, x: np.ndarray) -> None:
        """Fill the halo slots of the local vector ``x`` (n_loc,) from the owners (collective)."""
        self._finish(x, self._start(x))

    # -- one rate evaluation -------------------------------------------------------------------
    def _start(self, x):
        comm = self.comm
        reqs = [comm.Irecv(buf, source=r, tag=TAG_WIDE) for r, buf in self._rbuf.items()]
        for r, idx in self._send.items():
            buf = self._sbuf[r]
            np.take(x, idx, out=buf)
            reqs.append(comm.Isend(buf, dest=r, tag=TAG_WIDE))
            self.bytes_sent += buf.nbytes
        self.exchanges += 1
        self.messages += len(self._send)
        return reqs

    def _finish(self, x, reqs):
        # poll, then sleep between polls: a rank spinning in Waitall holds a core that, on a node
        # with more runnable processes than cores, the rank it waits for may need
        if not self._testall(reqs):
            t0 = time.perf_counter()
            while not self._testall(reqs):
                if time.perf_counter() - t0 > SPIN_SECONDS:
                    time.sleep(SLEEP_SECONDS)
        for r, idx in self._recv.items():
            x[idx] = self._rbuf[r]

    def _apply(self, x, base, y, a, homogeneous=False):
        """``y = base + a (L x + c)`` on the free owned rows (local vectors), halo of x exchanged."""
        c, has_c = (self._zero, False) if homogeneous else (self._c_loc, self._has_c)
        apply = self._k["apply"]
        reqs = self._start(x)
        parts = self._parts
        if len(parts) == 2 or (parts and self.interior.size):
            apply(x, base, y, a, c, has_c, *parts[0][1])
        self._finish(x, reqs)
        if self.border.size:
            apply(x, base, y, a, c, has_c, *parts[-1][1])

    def matvec(self, v: np.ndarray) -> np.ndarray:
        """``L v`` (n_own,) without the constant part; zero on Dirichlet rows (collective)."""
        x = np.zeros(self.n_loc)
        x[self.own] = np.ravel(v)
        y = np.zeros(self.n_loc)
        self._apply(x, self._zero, y, 1.0, homogeneous=True)
        return y[self.own]

    def rate(self, T: np.ndarray) -> np.ndarray:
        """``L T + c`` (n_own,), zero on Dirichlet rows (collective; needs :meth:`set_constant`)."""
        x = np.zeros(self.n_loc)
        x[self.own] = T
        y = np.zeros(self.n_loc)
        self._apply(x, self._zero, y, 1.0)
        return y[self.own]

    def shifted_solve(self, gamma: float, b: np.ndarray, x0: np.ndarray, beta: float, tol: float,
                      maxit: int) -> tuple[np.ndarray, int, float]:
        """Chebyshev iteration for ``(I - gamma L) x = b`` on the free owned rows (collective: one
        exchange and one global maximum an iteration), the spectrum of ``I - gamma L`` in ``[1, beta]``:
        the iteration of :meth:`fossph.stepping.compiled.LinearStepper.shifted_solve` (Saad, Iterative
        Methods, alg. 12.1) on distributed vectors. ``b``, ``x0`` owned (n_own,), zero on Dirichlet
        rows. Returns (x (n_own,), iterations, the global max ``|residual|``); converged when that is
        ``<= tol * max |b|``."""
        from .comm import mpi

        MAX = mpi().MAX
        comm, rows, own = self.comm, self.rows, self.own
        update, direction = self._k["chebyshev_update"], self._k["chebyshev_direction"]
        theta, delta = 0.5 * (beta + 1.0), 0.5 * (beta - 1.0)
        sigma = theta / delta
        rho = 1.0 / sigma
        x, w, r, d = (np.zeros(self.n_loc) for _ in range(4))
        x[own] = x0
        bl = np.zeros(self.n_loc)
        bl[own] = b
        self._apply(x, x, w, -gamma, homogeneous=True)
        r[rows] = bl[rows] - w[rows]
        d[rows] = r[rows] / theta
        target = tol * comm.allreduce(float(np.max(np.abs(bl[rows]))) if rows.size else 0.0, op=MAX)
        res = np.inf
        for it in range(1, maxit + 1):
            self._apply(d, d, w, -gamma, homogeneous=True)
            res = comm.allreduce(float(update(rows, x, d, r, w)), op=MAX)
            if res <= target:
                return x[own], it, res
            rho_new = 1.0 / (2.0 * sigma - rho)
            direction(rows, d, r, rho_new * rho, 2.0 * rho_new / delta)
            rho = rho_new
        return x[own], maxit, res

    # -- the stepper (the interface of fossph.stepping.compiled.LinearStepper.advance) -----------------------
    backend = "compiled-mpi"

    def advance(self, method: str, T: np.ndarray, t: float, segment, k1: int):
        """Steps ``k0..k1-1`` of the runner segment ``(a, b, m, k0)`` from the owned field ``T``
        at time ``t``; returns ``(T_new, t_new)`` (collective: every rank takes the same steps)."""
        if method not in EXPLICIT_METHODS:
            raise InputError(f"no fast path for integrator {method!r}")
        a, b, m, k0 = float(segment[0]), float(segment[1]), int(segment[2]), int(segment[3])
        while len(self._buffers) < (8 if method == "rk4" else 3):
            self._buffers.append(np.zeros(self.n_loc))
        cur, s, nxt = self._buffers[:3]
        if T is not self._last_out or t != self._last_t or method != self._last_method:
            for buf in (cur, s, nxt):  # Dirichlet entries (never written) hold the constrained values
                buf[self.own] = T
        # else: the buffers still hold the field this stepper returned last (runs of one step each,
        # when observers watch every step, skip three copies of the owned field a step)
        cur, t = sparse_steps(self._apply, self.rows, method, t, (a, b, m, k0), k1, self._buffers)
        out = cur[self.own]
        self._last_out, self._last_t, self._last_method = out, t, method
        return out, t
