"""The heat equation on a decomposed particle set: :class:`DistributedModel`.

Each rank owns the rows of its particles (a part of :func:`~fossph.parallel.partition.rcb_partition`)
and assembles them from its owned and halo particles with the core's neighbour search
(:func:`fossph.neighbors.find_pairs`) and pair vectors (:func:`fossph.operators.pair_vectors`),
keeping the owned rows only: the FO-SSPH moment matrix of an owned particle sums over all its
neighbours, which the halo provides. The state vector seen by the integrators is the owned
temperatures (n_own,), so every explicit integrator of :mod:`fossph.stepping` runs unchanged.

A rate evaluation (the paper's eq. 19) is::

    T halo exchange      (interior rows of grad T computed meanwhile)
    q = -k(T) grad T on owned rows, wall fluxes imposed
    q halo exchange      (interior rows of div q computed meanwhile)
    dT/dt = (G - div q) / (rho c_p) on owned rows

Rows and their sums are those of the serial :class:`fossph.HeatModel` generic rate, so for a
problem that the serial model evaluates by that path (nonlinear k, time-dependent Robin or
convection coefficients, sources depending on T) the parallel rate equals the serial one bit
for bit; for linear problems the serial model pre-composes one matrix and the two agree to
rounding (~1e-15 relative).

The constructor takes the global particle set (built on every rank: ~50 bytes a particle);
:meth:`DistributedModel.from_lattice` generates lattice particles distributed instead (each rank
only its owned index block and halo), so nothing of the global size is held on any rank.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet, Condition
from ..errors import FossphError, InputError, ParticleError
from ..geometry import lattice_jitter
from ..kernels import Kernel, get_kernel
from ..material import Material
from ..materials import MaterialMap, Materials
from ..model import ARPACK_MAX, LinearRate, checked_source
from ..neighbors import Pairs, find_pairs
from ..operators import MIN_NEIGHBOURS, assembly, check_moments, pair_vectors
from ..operators.auto import chosen_scheme
from ..operators.corners import reentrant_flux_corners
from ..operators.registry import check_options, get_scheme, scheme_names
from ..particles import Particles, Wall
from ..sources.heat import MovingFluxWall
from ..stepping import compiled as fast
from .comm import agree, collective, mpi, share_cores
from .eigen import dominant_eigenvalue, largest_eigenvalue
from .halo import HaloExchange, connect, local_layout, radius_layout
from .lattice import LatticePartition
from .operator import RATE_ROWS, LocalOperator, _two_supports, global_lattice, rate_rows, stencil_rtol
from .output import ParallelProbes
from .partition import rcb_partition
from .sources import RankSource, flux_on_ranks

if TYPE_CHECKING:
    from .efg import DistributedShapes
    from .operator import LocalOperator



def parallel_schemes() -> tuple[str, ...]:
    """The schemes a DistributedModel assembles: those whose capabilities declare ``mpi`` (the
    others need the self terms of all local particles)."""
    return tuple(name for name in scheme_names() if get_scheme(name).capabilities.mpi)


TAG_T, TAG_Q = 21, 22
#: largest problem whose stability eigenvalue is computed from the dense operator (as in serial)
DENSE_LIMIT = 400


def _one_material(material) -> None:
    """Refuse anything but one :class:`Material`: several materials (:class:`fossph.Materials`) run serially."""
    if isinstance(material, (Materials, MaterialMap)):
        raise InputError("material: DistributedModel supports one fossph.Material; several materials "
                         "(fossph.Materials) run serially (fossph.HeatModel)")
    if not isinstance(material, Material):
        raise InputError("material must be a fossph Material")
    if material.phase_change:
        raise InputError("material: a cp table or expression, latent heat or k_liquid needs the enthalpy model "
                         "(fossph.parallel.DistributedPhaseModel); DistributedModel takes a constant rho c_p")


def _subset(particles: Particles, gid: np.ndarray) -> Particles:
    """The particles ``gid`` (increasing) with every wall kept (possibly empty), in wall order."""
    walls = {}
    for name, wall in particles.walls.items():
        pos = np.searchsorted(gid, wall.index)
        inside = (pos < gid.size) & (gid[np.minimum(pos, gid.size - 1)] == wall.index)
        walls[name] = Wall(pos[inside], wall.normal[inside] if inside.any()
                           else np.zeros((0, particles.dim)))
    return Particles(particles.x[gid], particles.volume[gid], particles.spacing[gid], particles.h[gid], walls)


class DistributedModel:
    """A :class:`fossph.HeatModel` whose rows are spread over the ranks of ``comm``.

    Parameters are those of :class:`fossph.HeatModel`, given identically on every rank:
    ``particles`` is the global particle set, per-particle ``material.rho``/``cp`` and an array
    ``source`` have the global shape (n,). ``owner`` (n,) may give the partition (default
    :func:`rcb_partition`). ``overlap`` computes interior rows while halo messages travel.

    Attributes: ``n`` (owned particles: the length of the state vector), ``n_global``,
    ``gid`` (n,) global indices of the owned particles, ``particles`` (the owned particles),
    ``local_particles`` (owned + halo), ``domain`` (:class:`~fossph.parallel.halo.LocalDomain`),
    ``halo`` (the exchange), ``owner`` (n_global,) the partition (None from :meth:`from_lattice`,
    whose ``lattice`` attribute holds the :class:`~fossph.parallel.lattice.LatticePartition`).
    """

    def __init__(self, comm, particles: Particles, material: Material, boundaries: dict[str, Condition],
                 source=None, scheme: str = "fo-ssph", kernel: str | Kernel = "cubic",
                 owner: np.ndarray | None = None, overlap: bool = True, compiled: bool = True,
                 options: dict | None = None):
        self.comm = comm
        self.options = dict(options or {})
        self.rank, self.size = comm.rank, comm.size
        self.threads = share_cores(comm)
        self.failure: tuple[int, BaseException] | None = None
        self._calls = 0
        self.overlap = overlap
        # local work and communication alternate, each local phase agreed before the next exchange
        with collective(comm):
            self._partition(particles, material, scheme, kernel, owner)
            self._check_corners(particles, boundaries)
        self.domain = connect(comm, self._layout)
        with collective(comm):
            self._setup(particles, self.material, boundaries, source)

        def wide(radius):
            layout = radius_layout(particles, self.owner, self.rank, radius)
            return layout, _subset(particles, layout.gid)

        self._build_operator(compiled, wide, float(particles.h.max()), float(particles.spacing.max()))

    # -- set-up --------------------------------------------------------------------------------
    def _partition(self, particles, material, scheme, kernel, owner):
        if not isinstance(particles, Particles):
            raise InputError("particles must be a fossph Particles object")
        self.material = material = self.model_material(material)
        self._check_scheme(scheme)
        self._counts = None
        self.lattice = None  # the global particles are given (replicated on every rank)
        self.n_global, self.dim = particles.n, particles.dim
        self.kernel = get_kernel(kernel, self.dim)
        self.owner = rcb_partition(particles.x, self.size) if owner is None else np.asarray(owner, dtype=np.int64)
        if self.owner.shape != (self.n_global,) or self.owner.min() < 0 or self.owner.max() >= self.size:
            raise InputError(f"owner must give a rank in 0..{self.size - 1} for each of the {self.n_global} particles")
        self._layout = local_layout(particles, self.owner, self.rank, self.kernel.support)

    @classmethod
    def from_lattice(cls, comm, coords, material, boundaries: dict[str, Condition], source=None, *,
                     smoothing: float = 1.0, jitter: float = 0.0, seed: int | None = 0,
                     scheme: str = "fo-ssph", kernel: str | Kernel = "cubic", overlap: bool = True,
                     properties: Callable | None = None, compiled: bool = True,
                     options: dict | None = None) -> "DistributedModel":
        """A model on the lattice of ``coords`` (one coordinate array per axis, as
        :func:`fossph.geometry.lattice`) whose particles are generated distributed: each rank builds
        only its owned index block and its halo (:class:`~fossph.parallel.lattice.LatticePartition`),
        never the global particle set. Particles, global ids and hence results are those of the
        serial ``lattice(coords, smoothing, jitter, seed)``.

        ``material`` is a :class:`Material` (per-particle ``rho``/``cp`` arrays of the global
        shape are indexed by the owned ids) and ``source`` as in the constructor; or
        ``properties(owned_particles) -> (material, source)`` gives both on the owned particles
        (per-particle arrays then have the owned shape).
        """
        self = cls.__new__(cls)
        self.comm = comm
        self.options = dict(options or {})
        self.rank, self.size = comm.rank, comm.size
        self.threads = share_cores(comm)
        self.failure = None
        self._calls = 0
        self.overlap = overlap
        if seed is None:
            seed = comm.bcast(int(np.random.default_rng().integers(2**63)) if comm.rank == 0 else None, root=0)
        with collective(comm):
            self._check_scheme(scheme)
            coords = [np.asarray(c, dtype=float) for c in coords]
            self.dim = len(coords)
            self.kernel = get_kernel(kernel, self.dim)
            self.lattice = part = LatticePartition(coords, self.size, self.rank, self.kernel.support,
                                                   smoothing=smoothing, jitter=jitter, seed=seed)
            self.n_global = part.n_global
            self.owner = None  # no global array: the owned blocks are part.blocks
            self._counts = part.counts
            self._layout = part.domain
        self.domain = connect(comm, self._layout)
        with collective(comm):
            local = part.particles
            owned = _subset(local, self.domain.owned)
            owned_arrays = False
            if properties is not None:
                material, source = properties(owned)
                owned_arrays = True
            self.material = material = self.model_material(material)
            self._setup_local(local, owned, material, boundaries, source, owned_arrays)

        def wide(radius):
            wp = LatticePartition(coords, self.size, self.rank, self.kernel.support, smoothing=smoothing,
                                  jitter=jitter, seed=seed, radius=radius)
            return wp.domain, wp.particles

        self._build_operator(compiled, wide, part.hmax, part.dmax)
        return self

    def _check_scheme(self, scheme):
        #: the scheme asked for and, for "auto" (fossph.operators.auto), why ``scheme`` was chosen
        self.scheme_requested = scheme
        scheme, self.scheme_reason = chosen_scheme(scheme, None, None, None, parallel=True,
                                                   options=bool(self.options))
        spec = get_scheme(scheme)
        if not spec.capabilities.mpi:
            raise InputError(f"scheme: parallel runs support the schemes {', '.join(parallel_schemes())}; "
                             f"{scheme!r} runs serially")
        self.options = check_options(spec, self.options)
        #: the scheme's registry entry (:class:`fossph.operators.protocol.SchemeSpec`)
        self.spec = spec
        self.scheme = scheme
        #: the scheme's stencils reach beyond the kernel support (positive stencils): the rate is one
        #: exchange of T on a wide halo and the direct stencils, not the two-pass gradient form
        self.direct = not spec.capabilities.kernel_support
        #: the scheme has a mass operator (``M C dT/dt = F``: fourth-order), built on ranks for linear problems
        self.mass_scheme = bool(spec.capabilities.mass)
        #: the gradient rows every rank assembles (heat-flux output, probes, the two-pass rate):
        #: the scheme's own, FO-SSPH for the positive stencils
        self.gscheme = spec.capabilities.gradient

    def model_material(self, material) -> Material:
        """The material the rows are built with: ``material`` itself, one :class:`fossph.Material`
        of constant rho c_p (a subclass may take another, :class:`~fossph.parallel.phase.DistributedPhaseModel`)."""
        _one_material(material)
        return material

    def _check_corners(self, particles: Particles, boundaries: dict[str, Condition]) -> None:
        """Refuse a two-pass scheme on a geometry with re-entrant flux-type corners: serial runs replace
        the rows there by direct stencils (docs/method.md, "Flux walls at re-entrant corners"), which
        parallel runs do not, so the answers would differ."""
        if self.direct:
            return
        plain = {n: c.plain() if isinstance(c, MovingFluxWall) else c for n, c in boundaries.items()}
        marked = reentrant_flux_corners(particles, BoundarySet(particles, plain))
        if marked.size:
            pos = ", ".join(f"{c:.6g}" for c in particles.x[marked[0]])
            raise InputError(f"scheme: parallel runs of {self.scheme!r} do not apply the re-entrant flux-corner rows of "
                             f"serial runs ({marked.size} corner particles, e.g. at ({pos})); use scheme "
                             "'positive' in parallel, or run serially")

    def counts(self) -> list[int]:
        """Owned particles per rank (collective)."""
        return list(self._counts) if getattr(self, "_counts", None) is not None else self.comm.allgather(self.n)

    def _setup(self, particles, material, boundaries, source):
        d = self.domain
        self._setup_local(_subset(particles, d.gid), _subset(particles, d.owned_gid), material, boundaries, source)

    def _setup_local(self, local, owned, material, boundaries, source, owned_arrays: bool = False):
        d = self.domain
        self.gid = d.owned_gid
        self.n = self.gid.size
        if self.n < 2:
            raise InputError(f"rank {self.rank} owns {self.n} particles; use fewer ranks")
        self.local_particles = local
        self.particles = owned
        self._owned_arrays = owned_arrays
        self.halo = HaloExchange(self.comm, d)
        self.k = material.k.for_dim(self.dim)
        self.capacity = np.ascontiguousarray(material.heat_capacity(self.n) if owned_arrays
                                             else material.heat_capacity(self.n_global)[self.gid])
        self.inv_capacity = 1.0 / self.capacity
        # a moving flux (fossph.sources.MovingFluxWall) on this rank's part of its wall (collective)
        boundaries = {n: flux_on_ranks(c, owned, self.comm) if isinstance(c, MovingFluxWall) else c
                      for n, c in boundaries.items()}
        self.conditions = boundaries
        self.boundaries = BoundarySet(self.particles, boundaries)
        # weakly imposed Dirichlet walls (EFG's Nitsche walls) hold no particle, as serially
        weak = self.spec.capabilities.weak_dirichlet
        self.free = np.ones(self.n, dtype=bool) if weak else ~self.boundaries.dirichlet_mask
        self._dirichlet = np.zeros(0, dtype=np.int64) if weak else self.boundaries.dirichlet
        self.source = self._check_source(source)
        self.conduction = None
        self.linear = None  # no serial fast paths (the serial spectrum checks would read it)
        self.linear_rate: LinearRate | None = None  # the per-rank operator (self.operator) plays its part
        #: the compiled per-rank operator of a linear problem (_build_operator)
        self.operator: LocalOperator | None = None
        # the gradient rows (the two-pass rate; the heat flux and probes of the direct schemes, built on
        # first use as the serial output's: they were the set-up's memory peak of a positive run)
        self._assembled = False
        if not self.direct:
            self._ensure_gradient()
        self._Tl = np.zeros(d.gid.size)
        self._ql = np.zeros((d.gid.size, self.dim))

    def operator_reason(self, compiled: bool = True) -> str | None:
        """None when this model's rate runs as a compiled per-rank operator, else why not (the
        same answer on every rank: it depends on the problem data only)."""
        if not compiled:
            return "disabled (compiled=False)"
        if self.scheme not in RATE_ROWS:
            return f"no per-rank operator is registered for the scheme {self.scheme!r}"
        if not (assembly.HAVE_NUMBA and fast.HAVE_NUMBA):
            return "numba is not installed (pip install 'fossph[fast]')"
        if not self.k.is_constant:
            return "the conductivity depends on T"
        if self.boundaries.time_dependent()[1]:
            return "Robin/convection coefficients depend on time"
        if self.boundaries.nonlinear:
            return "a wall condition is nonlinear in T"
        if callable(self.source):
            return "the source is a function (it may depend on T)"
        return None

    def _build_operator(self, compiled: bool, wide: Callable, hmax: float, dmax: float) -> None:
        """For a linear problem, each rank's owned rows of the pre-composed rate ``L`` on the wide
        halo (``wide(radius) -> (layout, local particles)``) and the constant part (collective)."""
        self.dmax = dmax  # the largest spacing (the reach of the wide halo is in its units)
        self._wide_factory = (wide, hmax)  # a later wide halo (Newton's on the two-pass schemes)
        self._newton: tuple | None = None
        self.operator = None
        self.local_conduction = None  # the positive stencils on the wide local particles
        self.wide: LocalOperator | None = None
        #: a mass operator's owned rows ``M C`` (n, n_wide) over the wide halo (scheme "fourth-order"), else None
        self.mass_rows: sp.csr_matrix | None = None
        self.mass_conduction = None  # the fourth-order (EFG) operator on the wide local particles
        self._mass = None
        #: the map from the scheme's state to particle temperatures where they differ (EFG's MLS
        #: coefficients: :class:`fossph.parallel.efg.DistributedShapes`), else None
        self.shapes: DistributedShapes | None = None
        self._g_moves = False  # (a mass scheme) the Dirichlet data depend on time on some rank
        self.operator_why = self.operator_reason(compiled)
        if self.mass_scheme:
            #: the uniform tensor lattice of all particles, (shape, h, lo), or None (fourth-order's compact rows)
            self.global_lattice = (global_lattice(self) if self.options.get("stencil", "auto") != "rbf-fd"
                                   else None)
            if self.options.get("stencil") == "mehrstellen" and self.global_lattice is None:
                raise InputError("fourth-order stencil 'mehrstellen' needs a uniform tensor lattice of particles; "
                                 "use stencil 'auto' or 'rbf-fd'")
        # the positive stencils reach beyond the kernel support: their generic (k(T)) rate runs
        # on the wide halo too, one exchange a rate
        if self.operator_why is not None and not self.direct:
            return
        spec = rate_rows(self)
        assert spec.reach is not None  # rate_rows gives the positive stencils theirs
        with collective(self.comm):
            #: how far the rows reach (the wide halo holds every particle within it of an owned one)
            self.wide_reach = spec.reach(self.kernel.support, hmax, dmax)
            layout, particles = wide(self.wide_reach)
            if not np.array_equal(layout.gid[layout.owned], self.gid):
                raise FossphError("the wide halo layout does not own this rank's particles")  # a bug
            self.wide_gid = layout.gid
        layout = connect(self.comm, layout)
        with collective(self.comm):
            L, c = spec.build(self, particles, layout.owned)
            op = LocalOperator(self.comm, layout, L, self.free, self.overlap, rtol=stencil_rtol(particles))
            del L
            op.particles_n = particles.n
        self.wide = op
        if self.mass_scheme:
            self._mass_setup(op)
        if self.operator_why is not None:  # positive stencils or fourth-order, nonlinear: the exchange only
            return
        # weak Dirichlet walls: their data g(t) enter the constant part (Nitsche's load), not the field
        moving = self.spec.capabilities.weak_dirichlet and self.allreduce(
            int(self.boundaries.time_dependent_dirichlet), "max")
        if c is None and not self.boundaries.time_dependent()[0] and not moving:
            # the serial model's constant part, to rounding
            c = self.mass_rate(0.0, np.zeros(self.n)) if self.mass_scheme else self.generic_rate(0.0, np.zeros(self.n))
            self.raise_failures()
        op.set_constant(c)
        self.operator = op

    def newton_halo(self) -> LocalOperator:
        """The wide halo of Newton's Jacobian (collective; built once, by implicit runs only): the
        positive stencils' own; for the two-pass schemes (fo-ssph, sph) a halo of two kernel supports
        (an exchange only) with the scheme's conduction operator on it (:attr:`jacobian_conduction`):
        an owned row of ``D dq/dT`` reaches the gradient rows of the owned particles' neighbours,
        whose moment matrices need every neighbour of theirs, which this halo holds, so its owned
        Jacobian rows are the serial ones."""
        if self.wide is not None:
            return self.wide
        if self._newton is None:
            wide, hmax = self._wide_factory
            with collective(self.comm):
                layout, particles = wide(_two_supports(self.kernel.support, hmax, self.dmax))
                if not np.array_equal(layout.gid[layout.owned], self.gid):
                    raise FossphError("the wide halo layout does not own this rank's particles")  # a bug
                gid = layout.gid
            layout = connect(self.comm, layout)
            with collective(self.comm):
                free = np.zeros(particles.n, dtype=bool)
                free[layout.owned] = self.free
                try:
                    cond = self.spec.factory(particles, BoundarySet(particles, self.conditions), self.k, free,
                                             self.kernel, self.options)
                except ParticleError as err:
                    raise self.global_particle(err, gid) from None
                op = LocalOperator(self.comm, layout, None, self.free)
            self._newton = (op, cond)
        return self._newton[0]

    @property
    def jacobian_conduction(self):
        """The conduction operator on the wide halo of :meth:`newton_halo` (its owned rows are
        the Jacobian's), or None before it is built."""
        for cond in (self.local_conduction, self.mass_conduction):
            if cond is not None:
                return cond
        return None if self._newton is None else self._newton[1]

    def _mass_setup(self, op: LocalOperator) -> None:
        """The owned rows of ``M C`` over the wide halo (the heat capacities of the halo exchanged)."""
        C = np.zeros(op.n_loc)
        C[op.own] = self.capacity
        op.exchange(C)
        cond = self.mass_conduction
        assert cond is not None  # set by the fourth-order rows (fossph.parallel.operator)
        self.mass_rows = sp.csr_matrix(sp.csr_matrix(cond.mass)[op.own] @ sp.diags(C))
        # agreed over the ranks: the rate's d g/dt term is collective (no held particle: none)
        self._g_moves = bool(self.allreduce(int(self.boundaries.time_dependent_dirichlet and
                                                self._dirichlet.size > 0), "max"))
        if callable(getattr(cond, "probe_matrix", None)):  # the state is not the temperatures (EFG)
            from .efg import DistributedShapes

            self.shapes = DistributedShapes(self, op, cond)

    def distributed_mass(self):
        """The mass operator on ranks (:class:`fossph.parallel.implicit.DistributedMass`), built once (collective)."""
        if self._mass is None:
            from .implicit import DistributedMass

            self._mass = DistributedMass(self)
        return self._mass

    def mass_rate(self, t: float, T: np.ndarray) -> np.ndarray:
        """``F(t, T)`` (n,) of ``M C dT/dt = F`` on the owned rows (zero on Dirichlet rows): the
        fourth-order rows on the exchanged wide field, wall fluxes and the source through ``M``
        (collective), as :meth:`fossph.HeatModel.mass_rate`."""
        op, cond = self.wide, self.mass_conduction
        assert op is not None and cond is not None  # a mass scheme always builds both
        self._calls += 1
        x = np.zeros(op.n_loc)
        x[op.own] = T
        op.exchange(x)
        self.prepare_source(t)
        s = self.source_values(t, T)
        sl = None
        if np.ndim(s):
            sl = np.zeros(op.n_loc)
            sl[op.own] = s
            op.exchange(sl)

        def local():
            F = cond.apply(x, self.k.constant if self.k.is_constant else self.k.values(x), t)[op.own]
            F += float(s) if sl is None else (cond.mass @ sl)[op.own]  # the rows of M sum to one
            F[self._dirichlet] = 0.0
            return F

        return self._safe(local, self.n)

    def _mass_solve(self, t: float, F: np.ndarray) -> np.ndarray:
        """``dT/dt`` (n,) from ``M C dT/dt = F``: ``(M C)_ff^-1 (F_f - (M C)_fd dg/dt)`` (collective;
        the rate of time-dependent Dirichlet values by a central difference, as serially)."""
        mass = self.distributed_mass()
        rhs = F[self.free]
        if self._g_moves:
            dt = 1e-6 * max(1.0, abs(t))
            lo = max(t - dt, 0.0) if t >= 0.0 else t - dt
            G = np.zeros(self.n)
            if self._dirichlet.size:
                G[self._dirichlet] = ((self.boundaries.dirichlet_values(t + dt) - self.boundaries.dirichlet_values(lo))
                                      / (t + dt - lo))
            rhs = rhs - mass.apply(G)[self.free]
        out = np.zeros(self.n)
        out[self.free] = mass.solve(rhs)
        return out

    def _consistent_start(self, before: np.ndarray, T: np.ndarray) -> None:
        """The free values of T (in place) after the Dirichlet values jumped from ``before``:
        ``(M C)_ff dT_f = -(M C)_fd dT_d`` (collective; :meth:`fossph.HeatModel.consistent_start`)."""
        jump = np.where(self.free, 0.0, T - before)
        if not self.allreduce(int(np.any(jump)), "max"):
            return
        mass = self.distributed_mass()
        T[self.free] -= mass.solve(mass.apply(jump)[self.free])

    def _check_source(self, source):
        if hasattr(source, "bind"):  # a moving source: its power normalised over every rank's particles
            return RankSource(source, self.particles, self.comm)
        if self._owned_arrays:
            return checked_source(source, self.n, "the owned shape")
        if source is not None and not callable(source) and np.ndim(source) > 0:
            source = np.asarray(source, dtype=float)
            if source.shape != (self.n_global,):
                raise InputError(f"source array must have shape ({self.n_global},), got {source.shape}")
            source = source[self.gid]
        return checked_source(source, self.n)

    def _pairs(self) -> Pairs:
        """Local pairs with an owned first particle; ``i`` numbers the owned rows, ``j`` the local particles."""
        d = self.domain
        pairs = find_pairs(self.local_particles, self.kernel.support)
        is_owned = np.zeros(d.gid.size, dtype=bool)
        is_owned[d.owned] = True
        keep = is_owned[pairs.i]
        row = np.searchsorted(d.owned, pairs.i[keep])
        return Pairs(i=row, j=pairs.j[keep], dx=pairs.dx[keep], r=pairs.r[keep], h=pairs.h[keep])

    def _ensure_gradient(self) -> None:
        """Assemble the gradient rows of the owned particles once (collective: every rank at the same
        call, as the exchanges that use them)."""
        if self._assembled:
            return
        with collective(self.comm):
            self._assemble()
        self._assembled = True

    def _assemble(self) -> None:
        n, dim = self.n, self.dim

        if assembly.HAVE_NUMBA and assembly.compiles(self.gscheme):
            G, touches = self._assemble_compiled()
            comps = _axis_blocks(G, dim)
            del G  # comps are views of its rows
        else:
            comps, touches = self._assemble_pairs()
        # rows that need no halo value are computed while the halo messages travel
        self.interior = np.flatnonzero(~touches) if self.overlap else np.zeros(0, dtype=np.int64)
        self.border = np.flatnonzero(touches) if self.overlap else np.arange(n)
        # one stored copy of the operator: the stacked gradient rows of each part (axis-major); the
        # divergence uses the same rows through per-axis views (see _axis_blocks)
        self._G_parts = [sp.vstack([c[rows_] for c in comps], format="csr") for rows_ in (self.interior, self.border)]
        del comps  # the parts hold the rows now
        self._blocks = [_axis_blocks(G, dim) for G in self._G_parts]
        part_of = np.zeros(n, dtype=np.int8)
        part_of[self.border] = 1
        pos = np.empty(n, dtype=np.int64)
        pos[self.interior] = np.arange(self.interior.size)
        pos[self.border] = np.arange(self.border.size)
        self._row_part, self._row_pos = part_of, pos

    def _check_counts(self, counts: np.ndarray) -> None:
        need = MIN_NEIGHBOURS[self.gscheme](self.dim)
        if counts.min() < need:
            w = int(np.argmin(counts))
            pos = ", ".join(f"{c:.6g}" for c in self.particles.x[w])
            raise ParticleError(f"particle {self.gid[w]} at ({pos}) has {int(counts[w])} neighbours within the "
                                f"kernel support (needs at least {need}); increase the smoothing factor h/d")

    def _global_particle(self, err: ParticleError) -> ParticleError:
        """The error with its (owned-row) particle number replaced by the global index."""
        return self.global_particle(err, self.gid)

    @staticmethod
    def global_particle(err: ParticleError, gid: np.ndarray) -> ParticleError:
        """The error with its first particle number ``i`` replaced by ``gid[i]``."""
        msg = re.sub(r"particle (\d+)", lambda m: f"particle {gid[int(m.group(1))]}", str(err), count=1)
        return ParticleError(msg)

    def _halo_touch(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(n,) whether each owned row has a halo column among the pairs ``(rows, cols)``."""
        is_halo = np.ones(self.domain.gid.size, dtype=bool)
        is_halo[self.domain.owned] = False
        return np.bincount(rows, weights=is_halo[cols], minlength=self.n) > 0

    def _assemble_compiled(self):
        """The stacked gradient rows ``(dim n, n_local)`` of the owned particles through
        :mod:`fossph.operators.assembly` (no pair arrays), and which rows touch the halo."""
        local, owned = self.local_particles, np.asarray(self.domain.owned, dtype=np.int64)
        indptr, indices = assembly.neighbour_csr(local, self.kernel.support)
        indptr, indices = assembly.restrict_rows(indptr, indices, owned)
        counts = np.diff(indptr)
        self._check_counts(counts)
        if assembly.SCHEMES[self.gscheme]:  # SPH: the kernel's derivative
            w = assembly.pair_kernel_values(local, self.kernel, indptr, indices, derivative=True, rows=owned)
            G = assembly.gradient_matrix(local, indptr, indices, w, None, rows=owned)
        else:
            w = assembly.pair_kernel_values(local, self.kernel, indptr, indices, rows=owned)
            A = assembly.moment_matrices(local, indptr, indices, w, rows=owned)
            try:
                check_moments(self.particles, counts, A)
            except ParticleError as err:
                raise self._global_particle(err) from None
            G = assembly.gradient_matrix(local, indptr, indices, w, np.linalg.inv(A), rows=owned)
        return G, self._halo_touch(np.repeat(np.arange(self.n), counts), indices)

    def _assemble_pairs(self):
        """The per-axis gradient rows ``(n, n_local)`` from pair arrays (the reference path; the
        comparison schemes), and which rows touch the halo."""
        d, n, dim = self.domain, self.n, self.dim
        pairs = self._pairs()
        self._check_counts(pairs.count(n))
        # the rows' view of the particles: n = owned rows, volumes indexed by the local j
        rows = SimpleNamespace(n=n, dim=dim, x=self.particles.x, h=self.particles.h,
                               spacing=self.particles.spacing, volume=self.local_particles.volume)
        try:
            g = pair_vectors(rows, pairs, self.kernel, self.gscheme)
        except ParticleError as err:  # name the particle by its global index
            raise self._global_particle(err) from None
        vg = self.local_particles.volume[pairs.j][:, None] * g
        n_loc = d.gid.size
        comps = []
        for a in range(dim):
            diag = -np.bincount(pairs.i, weights=vg[:, a], minlength=n)
            G = sp.csr_matrix((np.concatenate([vg[:, a], diag]),
                               (np.concatenate([pairs.i, np.arange(n)]), np.concatenate([pairs.j, d.owned]))),
                              shape=(n, n_loc))
            G.eliminate_zeros()
            comps.append(G)
        return comps, self._halo_touch(pairs.i, pairs.j)

    def gradient_rows(self, idx: np.ndarray) -> sp.csr_matrix:
        """The stacked gradient rows ``(dim m, n_local)`` (axis-major) of the owned particles ``idx`` (collective)."""
        self._ensure_gradient()
        idx = np.asarray(idx, dtype=np.int64)
        out = []
        for a in range(self.dim):
            rows = sp.vstack([self._blocks[int(p)][a][[int(q)]] for p, q in
                              zip(self._row_part[idx], self._row_pos[idx])], format="csr") if idx.size else \
                sp.csr_matrix((0, self.domain.gid.size))
            out.append(rows)
        return sp.vstack(out, format="csr")

    # -- collective helpers ----------------------------------------------------------------------
    def allreduce(self, value, op: str = "sum"):
        MPI = mpi()
        return self.comm.allreduce(value, op={"sum": MPI.SUM, "max": MPI.MAX, "min": MPI.MIN}[op])

    def gather(self, values: np.ndarray, root: int | None = 0) -> np.ndarray | None:
        """Owned values (n, ...) -> the global array (n_global, ...) in global order on ``root``
        (every rank with ``root=None``); None on the other ranks."""
        values = np.ascontiguousarray(values)
        parts = self.comm.allgather((self.gid, values)) if root is None else self.comm.gather((self.gid, values), root)
        if parts is None:
            return None
        out = np.empty((self.n_global, *values.shape[1:]), dtype=values.dtype)
        for gid, v in parts:
            out[gid] = v
        return out

    def raise_failures(self) -> None:
        """Sync point: raise the first deferred failure of any rank on every rank."""
        order, exc = self.failure if self.failure is not None else (0, None)
        agree(self.comm, exc, order)

    def linear_stepper(self, backend: str = "auto"):
        """The compiled per-rank operator (:class:`~fossph.parallel.operator.LocalOperator`) as the
        stepper of explicit steps on a linear autonomous problem, else None (collective: agreed over
        the ranks). ``backend`` is the serial model's choice, unused: the operator is built with the
        model (``compiled``)."""
        op = self.operator
        ok = (op is not None and op.c is not None and self.mass_rows is None
              and not any(c.held and c.time_dependent()[0] for c in self.conditions.values()))
        return op if self.allreduce(int(ok), "min") else None

    def _safe(self, fn, shape):
        """Run local work; on failure record it (deferred) and return NaN so the exchanges go on."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - agreed at the next sync point
            if self.failure is None:
                self.failure = (self._calls, self._global_names(exc))
            return np.full(shape, np.nan)

    def _global_names(self, exc: Exception) -> Exception:
        """The same error with an owned-particle number in its message replaced by the global index."""
        text = str(exc)
        m = re.search(r"at particle (\d+)", text)
        if m is None or not isinstance(exc, FossphError) or int(m.group(1)) >= self.n:
            return exc
        text = text[:m.start(1)] + str(self.gid[int(m.group(1))]) + text[m.end(1):]
        try:
            return type(exc)(text)
        except Exception:  # noqa: BLE001 - keep the original when its class takes other arguments
            return exc

    def temperatures(self, state: np.ndarray) -> np.ndarray:
        """The owned particle temperatures (n,) of a state: the state itself, or where the scheme's
        unknowns are not the temperatures (EFG) its field at the owned particles (collective then)."""
        return state if self.shapes is None else self.shapes.temperatures(state)

    def local_field(self, T: np.ndarray, tag: int = 31) -> np.ndarray:
        """Owned values ``T`` (n,) with the halo's from their owners: the local field over
        ``domain.gid`` (collective; the model's own buffer, valid until the next exchange)."""
        Tl = self._Tl
        Tl[self.domain.owned] = T
        self.halo.exchange(T, Tl, tag)
        return Tl

    # -- the rate ------------------------------------------------------------------------------
    def _gradient(self, T: np.ndarray) -> np.ndarray:
        """grad T (dim, n) on owned rows, exchanging the halo temperatures."""
        self._ensure_gradient()
        Tl = self._Tl
        Tl[self.domain.owned] = T
        handle = self.halo.start(T, Tl, TAG_T)
        grad = np.empty((self.dim, self.n))
        for part, rows in enumerate((self.interior, self.border)):
            if part == 1:
                self.halo.finish(handle)
            if rows.size:
                grad[:, rows] = self._safe(lambda: (self._G_parts[part] @ Tl).reshape(self.dim, rows.size),
                                           (self.dim, rows.size))
        return grad

    def _divergence(self, q: np.ndarray) -> np.ndarray:
        """div q (n,) on owned rows from owned q (n, dim), exchanging the halo fluxes."""
        self._ensure_gradient()
        ql = self._ql
        ql[self.domain.owned] = q
        handle = self.halo.start(q, ql, TAG_Q)
        div = np.empty(self.n)
        for part, rows in enumerate((self.interior, self.border)):
            if part == 1:
                self.halo.finish(handle)
            if rows.size:
                div[rows] = self._safe(lambda: _divergence_rows(self._blocks[part], ql), rows.size)
        return div

    def _flux_from(self, t, T, grad, k=None, homogeneous=False):
        q = -(self.k.values(T) if k is None else k) * grad.T
        if self.boundaries.has_flux:
            self.boundaries.apply_flux(t, T, q, homogeneous)
        return q

    def flux(self, t: float, T: np.ndarray, k: np.ndarray | None = None, homogeneous: bool = False) -> np.ndarray:
        """Heat flux (n, dim) on owned particles, wall conditions imposed (collective); EFG: that of its
        field, ``-K grad T_h`` from the state's shape functions."""
        self._calls += 1
        if self.shapes is not None:
            return self.shapes.flux(T, self.k.values)
        grad = self._gradient(T)
        return self._safe(lambda: self._flux_from(t, T, grad, k, homogeneous), (self.n, self.dim))

    def rate(self, t: float, T: np.ndarray) -> np.ndarray:
        """``dT/dt`` (n,) on owned particles; zero on Dirichlet particles (collective).

        A linear problem with time-independent flux data applies its compiled operator (one
        halo exchange); otherwise the two passes of :meth:`generic_rate`."""
        op = self.operator
        if self.mass_rows is not None:
            F = op.rate(T) if op is not None and op.c is not None else self.mass_rate(t, T)
            return self._mass_solve(t, F)
        if op is not None and op.c is not None:
            self._calls += 1
            return op.rate(T)
        return self.generic_rate(t, T)

    def generic_rate(self, t: float, T: np.ndarray) -> np.ndarray:
        """The paper's eq. (19) in two passes: T exchange, gradient, flux, q exchange, divergence (collective);
        for the positive stencils one exchange of T on the wide halo and the direct stencils; with a
        mass operator (fourth-order) :meth:`rate`."""
        if self.mass_rows is not None:
            return self.rate(t, T)
        if self.local_conduction is not None:
            return self._positive_rate(t, T)
        q = self.flux(t, T)
        div = self._divergence(q)
        self.prepare_source(t)

        def finish():
            dT = self.source_values(t, T) - div
            dT *= self.inv_capacity
            dT[self._dirichlet] = 0.0
            return dT

        return self._safe(finish, self.n)

    def _positive_rate(self, t: float, T: np.ndarray, k=None, homogeneous: bool = False,
                       source: bool = True) -> np.ndarray:
        """The positive-stencil rate on the owned rows from the exchanged wide local field: ``k``
        None for ``k(T)`` of the local temperatures, else frozen values (dim,)."""
        op, cond = self.wide, self.local_conduction
        assert op is not None  # the positive scheme always builds its wide operator
        self._calls += 1
        x = np.zeros(op.n_loc)
        x[op.own] = T
        op.exchange(x)
        if k is None:
            self.agree_ratio_box(x)
        if source:
            self.prepare_source(t)

        def local():
            kl = self.k.values(x) if k is None else np.broadcast_to(np.asarray(k, dtype=float), (op.n_loc, self.dim))
            dT = cond.apply(x, kl, t, homogeneous)[op.own]
            if source:
                dT = dT + self.source_values(t, T)
            dT *= self.inv_capacity
            dT[self._dirichlet if source else ~self.free] = 0.0
            return dT

        return self._safe(local, self.n)

    def agree_ratio_box(self, x: np.ndarray) -> None:
        """Positive stencils whose anisotropy ratio moves with T: widen every rank's ratio box by the
        range of the ratios over all ranks at the exchanged wide field ``x`` (collective), so that the
        weights blend the serial model's corner tables (each rank's own range would give each its own)."""
        cond = self.local_conduction
        if cond is None or not cond.moving_ratio:
            return
        dim1 = self.dim - 1

        def signed_range():  # (-lo, hi): one elementwise maximum over the ranks gives both
            lo, hi = cond.ratio_range(self.k.values(x))
            return np.concatenate([-lo, hi])

        rng = np.ascontiguousarray(self._safe(signed_range, 2 * dim1), dtype=float)
        out = np.empty_like(rng)
        self.comm.Allreduce(rng, out, op=mpi().MAX)
        if np.all(np.isfinite(out)):
            cond.widen_ratio_box(-out[:dim1], out[dim1:])

    def wall_value_range(self) -> tuple[float, float] | None:
        """The temperatures the walls impose at t = 0 over all ranks (the serial model's
        :meth:`fossph.boundary.BoundarySet.value_range`; collective)."""
        rng = self.boundaries.value_range(0.0)
        lo = self.allreduce(rng[0] if rng is not None else np.inf, "min")
        hi = self.allreduce(rng[1] if rng is not None else -np.inf, "max")
        return (lo, hi) if lo <= hi else None

    @property
    def linear_in_state(self) -> bool:
        """The rate is affine in the state: a compiled per-rank operator (not for an enthalpy state)."""
        return self.operator is not None

    def state_temperatures(self, state: np.ndarray) -> np.ndarray:
        """The temperatures of a state vector (owned or over a halo): the state itself (an enthalpy
        state, :class:`~fossph.parallel.phase.DistributedPhaseModel`, maps it)."""
        return state

    def state_slope(self, state: np.ndarray) -> np.ndarray | None:
        """``dT/d(state)`` of a state vector, None for temperatures (Newton's Jacobian columns)."""
        return None

    def prepare_source(self, t: float) -> None:
        """A moving source's values at ``t`` (:class:`~fossph.parallel.sources.RankSource`; collective):
        called where every rank is, before the local work that evaluates the source."""
        prepare = getattr(self.source, "prepare", None)
        if prepare is not None:
            prepare(t)

    def source_values(self, t: float, T: np.ndarray):
        if self.source is None:
            return 0.0
        if callable(self.source):  # G(x, t, T) sees the particle temperatures of the state (collective for EFG)
            return np.broadcast_to(np.asarray(self.source(self.particles.x, t, self.temperatures(T)), dtype=float),
                                   (self.n,))
        return self.source

    def constrain(self, t: float, T: np.ndarray) -> None:
        """Set the owned Dirichlet particles of ``T`` to their values at time t (local)."""
        if self._dirichlet.size:
            def set_values():
                T[self._dirichlet] = self.boundaries.dirichlet_values(t)
                return None
            self._safe(set_values, 0)

    def initial(self, value) -> np.ndarray:
        """Owned initial field from a number, a global (n_global,) array or a callable ``T0(x)`` (collective)."""
        with collective(self.comm):
            if callable(value):
                T = np.asarray(value(self.particles.x), dtype=float)
                T = np.broadcast_to(T, (self.n,)).copy() if T.ndim <= 1 and T.size in (1, self.n) else T
            else:
                T = np.asarray(value, dtype=float)
                if T.ndim == 0:
                    T = np.full(self.n, float(T))
                elif T.shape == (self.n_global,):
                    T = T[self.gid].copy()
                else:
                    raise InputError(f"initial temperature must have shape ({self.n_global},), got {T.shape}")
            if T.shape != (self.n,):
                raise InputError(f"initial temperature must have shape ({self.n_global},), got {T.shape}")
            if not np.all(np.isfinite(T)):
                bad = int(np.flatnonzero(~np.isfinite(T))[0])
                raise InputError(f"initial temperature contains NaN or inf (particle {self.gid[bad]})")
            before = T.copy()
            self.constrain(0.0, T)
        self.raise_failures()
        if self.mass_rows is not None:
            self._consistent_start(before, T)
        if self.shapes is not None:  # the scheme's unknowns: S a = T (EFG)
            T = self.shapes.project(T)
        return T

    def temperature_range(self, T: np.ndarray, t: float = 0.0) -> tuple[float, float]:
        """Global (min, max) over the field and the temperatures the conditions impose (collective)."""
        lo, hi = float(np.min(T)), float(np.max(T))
        rng = self.boundaries.value_range(t)
        if rng is not None:
            lo, hi = min(lo, rng[0]), max(hi, rng[1])
        return self.allreduce(lo, "min"), self.allreduce(hi, "max")

    # -- stability -----------------------------------------------------------------------------
    def _frozen_matvec(self, kk: np.ndarray, t: float) -> Callable[[np.ndarray], np.ndarray]:
        """The linear rate with conductivity frozen at ``kk`` (n, dim), homogeneous wall data."""
        if self.local_conduction is not None:
            return lambda v: self._positive_rate(t, np.ravel(v).astype(float), k=kk[0], homogeneous=True,
                                                 source=False)

        def matvec(v):
            v = np.ravel(v).astype(float)
            q = self.flux(t, v, k=kk, homogeneous=True)
            out = -self._divergence(q) * self.inv_capacity
            out[~self.free] = 0.0
            return out
        return matvec

    def _mass_matvec(self, kk: np.ndarray, t: float) -> Callable[[np.ndarray], np.ndarray]:
        """``(M C)_ff^-1 F_f`` of the homogeneous rate (the serial model's ``generic`` product with a
        mass operator): the compiled operator for the problem's own constant k, else the fourth-order
        rows on the exchanged wide field (collective)."""
        op, cond, mass = self.wide, self.mass_conduction, self.distributed_mass()
        assert op is not None and cond is not None  # a mass scheme always builds both
        own_k = self.operator is not None and np.allclose(kk[0], self.k.constant)

        def matvec(v):
            v = np.ravel(v).astype(float)
            if own_k:
                F = self.operator.matvec(v)
            else:
                x = np.zeros(op.n_loc)
                x[op.own] = v
                op.exchange(x)
                F = self._safe(lambda: cond.apply(x, np.broadcast_to(kk[0], (op.n_loc, self.dim)), t,
                                                  homogeneous=True)[op.own], self.n)
            out = np.zeros(self.n)
            out[self.free] = mass.solve(F[self.free])
            return out
        return matvec

    def jacobian_radius(self, k: np.ndarray, t: float = 0.0, matvec=None) -> complex:
        """Eigenvalue of largest modulus of the linear rate with k frozen (collective, same on all ranks).

        Up to :data:`DENSE_LIMIT` particles the dense operator is gathered on rank 0 and its
        eigenvalues computed as the serial model does (the same number); up to
        :data:`fossph.model.ARPACK_MAX` a distributed restarted Arnoldi iteration
        (:func:`fossph.parallel.eigen.largest_eigenvalue`) replaces ARPACK; above, the serial
        power + short Arnoldi estimate on distributed vectors
        (:func:`fossph.parallel.eigen.dominant_eigenvalue`: the serial number to rounding). The
        products are the compiled operator's when the model has one and ``k`` is its own
        conductivity. ``matvec`` (a serial fast path) is ignored.
        """
        kk = np.broadcast_to(np.asarray(k, dtype=float), (self.n, self.dim))
        if self.local_conduction is not None:
            # positive stencils: the Gershgorin enclosure, as the serial model (no eigenvalue solve);
            # nonlinear walls (radiation) on the wide halo linearised over the span the model's are
            if self.boundaries.nonlinear:
                self.local_conduction.boundaries.linearise_over(*self.boundaries.span)
            a = self.local_conduction.diagonal_bound(kk[0], t)[self.wide.own] * self.inv_capacity
            top = self.allreduce(float(np.max(a[self.free])) if np.any(self.free) else 0.0, "max")
            return complex(-2.0 * top, 0.0)
        op = self._frozen_matvec(kk, t)
        if self.mass_rows is not None:  # M C dT/dt = F: the products solve with the mass operator
            op = self._mass_matvec(kk, t)
        elif self.operator is not None and np.allclose(kk[0], self.k.constant):
            op = self.operator.matvec  # the same operator, compiled, one exchange a product
        if self.n_global <= DENSE_LIMIT:
            lam = self._dense_eigenvalue(op)
        elif self.n_global > ARPACK_MAX:  # the serial estimator, on distributed vectors
            lam = dominant_eigenvalue(self.comm, op, self.gid, self.n_global)
        else:
            v0 = lattice_jitter(0, self.gid, 1)[:, 0]  # depends on the global ids only, no global array
            lam = largest_eigenvalue(self.comm, op, v0)
        self.raise_failures()
        return lam

    def _dense_eigenvalue(self, op) -> complex:
        cols = np.empty((self.n, self.n_global))
        e = np.zeros(self.n)
        where = np.full(self.n_global, -1, dtype=np.int64)
        where[self.gid] = np.arange(self.n)
        for j in range(self.n_global):
            mine = where[j]
            if mine >= 0:
                e[mine] = 1.0
            cols[:, j] = op(e)
            if mine >= 0:
                e[mine] = 0.0
        dense = self.gather(cols)
        lam = None
        if self.rank == 0:
            assert dense is not None  # gathered on rank 0
            ev = np.linalg.eigvals(dense)
            lam = complex(ev[np.argmax(np.abs(ev))])
        return self.comm.bcast(lam, root=0)

    # -- probes ----------------------------------------------------------------------------------
    def interpolate(self, T: np.ndarray, points) -> np.ndarray:
        """Values at points (m, dim) on every rank (collective; see :class:`ProbeInterpolator`)."""
        values = ParallelProbes(self, points)(T, root=None)
        assert values is not None  # root=None: on every rank
        return values


def _axis_blocks(G: sp.csr_matrix, dim: int) -> list[sp.csr_matrix]:
    """The ``dim`` row blocks of a stacked (axis-major) CSR matrix as views sharing its data."""
    m = G.shape[0] // dim
    out = []
    for a in range(dim):
        s, e = int(G.indptr[a * m]), int(G.indptr[(a + 1) * m])
        blk = sp.csr_matrix((m, G.shape[1]))
        blk.data, blk.indices = G.data[s:e], G.indices[s:e]
        blk.indptr = G.indptr[a * m:(a + 1) * m + 1] - G.indptr[a * m]
        out.append(blk)
    return out


def _divergence_rows(blocks: list[sp.csr_matrix], ql: np.ndarray) -> np.ndarray:
    """``sum_a G_a q_a`` over the per-axis row blocks of one part, for local fluxes ``ql`` (n_local, dim)."""
    out = blocks[0] @ ql[:, 0]
    for a in range(1, len(blocks)):
        out += blocks[a] @ ql[:, a]
    return out
