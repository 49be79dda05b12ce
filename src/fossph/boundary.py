"""Boundary conditions on tagged walls, compiled once onto particle subsets.

The conditions themselves live in :mod:`fossph.conditions` (the protocol
:class:`Condition`, the table of condition types kept by :func:`register_condition`, and the
built-in walls :class:`Dirichlet`, :class:`Flux`, :class:`Robin`, :class:`Convection`,
:class:`VariableConvection`, :class:`Radiation`, :class:`ConvectionRadiation`); they are
re-exported here.

Held walls (Dirichlet) fix the particle's value. Flux-type walls fix the outward normal heat
flux ``q.n = g(x, t, T)``; the particles then evolve by the heat equation (Jiang, Ouyang et al.,
Acta Physica Sinica 60, 090206, 2011, section 4): after the particle gradient gives ``q``, its
normal component is replaced. The schemes see ``g`` through its linearisation at the field,
``q.n = alpha + beta T`` with ``beta = dg/dT`` (exact, and independent of T, for affine
conditions). At a particle on several walls (a corner), **Dirichlet wins** over any flux-type
condition; several Dirichlet walls meeting at a particle give it the mean of their values;
several flux-type walls impose all their normal components at once (least-change projection
of ``q``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp

from .conditions import (
    AffineCondition,
    CaseReader,
    Condition,
    Convection,
    ConvectionRadiation,
    Dirichlet,
    Flux,
    Radiation,
    Robin,
    VariableConvection,
    WallTemperatureError,
    condition_types,
    register_condition,
)
from .errors import InputError
from .particles import Particles

__all__ = ["BoundarySet", "Condition", "AffineCondition", "CaseReader", "register_condition", "condition_types",
           "Dirichlet", "Flux", "Robin", "Convection", "VariableConvection", "Radiation", "ConvectionRadiation",
           "registered"]


def registered(cond) -> bool:
    """Whether ``cond`` is an instance of a class in the table of wall conditions."""
    return isinstance(cond, tuple(condition_types().values()))


class BoundarySet:
    """Conditions compiled onto particles: Dirichlet indices and flux-constraint projections.

    Flux-type constraints are grouped by how many walls a particle carries (1 to dim);
    for a particle with normals ``N`` (m, dim) the flux is corrected as
    ``q <- q + P (v - N q)`` with ``P = N^T (N N^T)^-1``, which imposes ``N q = v``.
    """

    def __init__(self, particles: Particles, conditions: Mapping[str, Condition]):
        self.particles = particles
        unknown = sorted(set(conditions) - set(particles.walls))
        if unknown:
            raise InputError(
                f"boundary condition for unknown wall {unknown[0]!r}; walls are {', '.join(particles.walls)}"
            )
        for name in particles.walls:
            if name not in conditions:
                raise InputError(f"wall {name!r} has no boundary condition (walls: {', '.join(particles.walls)})")
            if not registered(conditions[name]):
                hint = (" (its class is not registered: fossph.boundary.register_condition)"
                        if isinstance(conditions[name], Condition) else "")
                raise InputError(f"wall {name!r}: {conditions[name]!r} is not a boundary condition{hint}")
        self.conditions = dict(conditions)
        #: whether a flux-type condition is nonlinear in T (then no linear rate is pre-composed)
        self.nonlinear = any(not c.linear and not c.held for c in self.conditions.values())
        n = particles.n
        self.dirichlet_mask = np.zeros(n, dtype=bool)
        for name, wall in particles.walls.items():
            if conditions[name].held:
                self.dirichlet_mask[wall.index] = True
        self.dirichlet = np.flatnonzero(self.dirichlet_mask)
        self._dirichlet_walls: list[tuple[np.ndarray, np.ndarray, Condition]] = []
        for name, w in particles.walls.items():
            cond = conditions[name]
            if cond.held:
                self._dirichlet_walls.append((np.searchsorted(self.dirichlet, w.index), w.index, cond))
        self._dirichlet_count = np.zeros(self.dirichlet.size)
        for pos, _, _ in self._dirichlet_walls:
            np.add.at(self._dirichlet_count, pos, 1.0)
        self._dirichlet_constant = None
        if not any(c.time_dependent()[0] for _, _, c in self._dirichlet_walls):
            self._dirichlet_constant = self._dirichlet_evaluate(0.0)
            self._dirichlet_constant.setflags(write=False)
        #: the temperatures over which a nonlinear wall is linearised where no field is given (the
        #: stable-step estimate's frozen operator; :meth:`linearise_over`)
        self.span = self.value_range(0.0) or (0.0, 0.0)

        # flux-type constraints on particles not held by Dirichlet
        rows: list[tuple[int, np.ndarray, str]] = []  # (particle, normal, wall name)
        for name, wall in particles.walls.items():
            cond = conditions[name]
            if cond.held:
                continue
            free = ~self.dirichlet_mask[wall.index]
            for p, nrm in zip(wall.index[free], wall.normal[free]):
                rows.append((p, nrm, name))
        self._build_projections(rows)

    def _build_projections(self, rows: list[tuple[int, np.ndarray, str]]) -> None:
        dim = self.particles.dim
        by_particle: dict[int, list] = {}
        for p, nrm, name in rows:
            by_particle.setdefault(int(p), []).append((nrm, name))
        self.groups = []
        for m in range(1, dim + 1):
            plist = sorted(p for p, c in by_particle.items() if len(c) == m)
            if not plist:
                continue
            idx = np.array(plist, dtype=np.int64)
            N = np.array([[c[0] for c in by_particle[p]] for p in plist])  # (g, m, dim)
            names = [[c[1] for c in by_particle[p]] for p in plist]
            gram = np.einsum("gmd,gkd->gmk", N, N)
            if np.any(np.abs(np.linalg.det(gram)) < 1e-10):
                bad = plist[int(np.argmin(np.abs(np.linalg.det(gram))))]
                raise InputError(f"particle {bad} carries flux conditions on walls with parallel normals")
            P = np.einsum("gmd,gmk->gdk", N, np.linalg.inv(gram))
            # slot-by-slot wall lists for evaluating alpha, beta
            slots = []
            for s in range(m):
                wall_of = np.array([nm[s] for nm in names])
                slots.append({w: np.flatnonzero(wall_of == w) for w in np.unique(wall_of)})
            self.groups.append((idx, N, P, slots))
        if len(by_particle) > 0 and any(len(c) > dim for c in by_particle.values()):
            raise InputError("a particle carries more flux conditions than the space has dimensions")

    @property
    def has_flux(self) -> bool:
        return bool(self.groups)

    @property
    def flux_particles(self) -> np.ndarray:
        """Sorted indices of the particles that carry a flux-type condition (not held by Dirichlet):
        the rows for :func:`fossph.gradient_operator`'s ``fitted`` option."""
        if not self.groups:
            return np.zeros(0, dtype=np.int64)
        return np.sort(np.concatenate([g[0] for g in self.groups]))

    @property
    def time_dependent_dirichlet(self) -> bool:
        """Whether any Dirichlet value depends on time (or position and time: a callable)."""
        return self._dirichlet_constant is None and bool(self.dirichlet.size)

    def dirichlet_values(self, t: float) -> np.ndarray:
        """Values at ``self.dirichlet`` particles at time t (mean where walls meet)."""
        if self._dirichlet_constant is not None:
            return self._dirichlet_constant
        return self._dirichlet_evaluate(t)

    def _dirichlet_evaluate(self, t: float) -> np.ndarray:
        x = self.particles.x
        out = np.zeros(self.dirichlet.size)
        for pos, index, cond in self._dirichlet_walls:
            np.add.at(out, pos, cond.values(x[index], t))
        return out / np.where(self._dirichlet_count > 0, self._dirichlet_count, 1.0)

    def linearise_over(self, lo: float, hi: float) -> None:
        """Linearise nonlinear walls over temperatures in ``[lo, hi]`` where no field is given
        (:attr:`span`): their slope ``beta`` is then the largest ``dg/dT`` there, as the stable step
        takes k(T) at its largest over the range (:class:`fossph.stability.step.StableStep`)."""
        self.span = (float(lo), float(hi))

    def wall_coefficients(self, cond: Condition, x: np.ndarray, t: float, T: np.ndarray | None = None):
        """``(alpha, beta)`` of the flux-type condition ``cond`` at the points ``x`` (m, dim): its
        linearisation at the temperatures ``T`` (m,), or, without them, over :attr:`span`."""
        if T is None:  # exact for affine conditions; the stable-step linearisation of the others
            return cond.frozen(x, t, *self.span)
        return cond.coefficients(x, t, np.asarray(T, dtype=float))

    def coefficients(self, t: float, T: np.ndarray | None = None):
        """Per group, the outward normal flux ``q.n = alpha + beta T`` as arrays ``alpha, beta`` (g, m):
        the linearisation at the field ``T`` (n,) (``beta = dg/dT``, ``alpha = g - beta T``; exact for
        affine conditions, which ignore T); without T, nonlinear walls are taken over :attr:`span`."""
        x = self.particles.x
        out = []
        for idx, N, _, slots in self.groups:
            alpha = np.zeros((idx.size, N.shape[1]))
            beta = np.zeros_like(alpha)
            for s, walls in enumerate(slots):
                for name, members in walls.items():
                    cond = self.conditions[name]  # the groups hold flux-type walls only
                    at = idx[members]
                    try:
                        a, b = self.wall_coefficients(cond, x[at], t, None if T is None else T[at])
                    except WallTemperatureError as err:  # name the wall and the particle
                        raise err.at_wall(name, int(at[err.index])) from None
                    alpha[members, s] = a
                    beta[members, s] = b
            out.append((alpha, beta))
        return out

    def entry_coefficients(self, t: float, T: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha, beta)`` of every flux-type wall entry at the field ``T`` (see :meth:`coefficients`),
        flattened in group-major order (the order of the direct schemes' wall columns)."""
        coefs = self.coefficients(t, T)
        if not coefs:
            return np.zeros(0), np.zeros(0)
        return (np.concatenate([a.ravel() for a, _ in coefs]), np.concatenate([b.ravel() for _, b in coefs]))

    def apply_flux(self, t: float, T: np.ndarray, q: np.ndarray, homogeneous: bool = False) -> None:
        """Impose the outward normal flux ``q.n = alpha + beta T`` in place on ``q`` (n, dim), the
        linearisation taken at ``T`` itself (so ``q.n = g(x, t, T)`` exactly).

        With ``homogeneous`` the constant part ``alpha`` is dropped (linearised operator; ``T`` is
        then a direction, and nonlinear walls are linearised over :attr:`span`).
        """
        for (idx, N, P, _), (alpha, beta) in zip(self.groups, self.coefficients(t, None if homogeneous else T)):
            v = beta * T[idx][:, None] if homogeneous else alpha + beta * T[idx][:, None]
            qg = q[idx]
            q[idx] = qg + np.einsum("gdk,gk->gd", P, v - np.einsum("gmd,gd->gm", N, qg))

    def flux_matrices(self, t: float, T: np.ndarray | None = None):
        """The flux correction as matrices on the axis-major stacked flux ``Q = q.T.ravel()``:
        ``Q' = Mq Q + Mt T + a`` with ``Mq`` (dim n, dim n), ``Mt`` (dim n, n), ``a`` (dim n,), the
        wall conditions linearised at the field ``T`` (see :meth:`coefficients`): ``Mt`` holds
        ``dg/dT``, the derivative of the corrected flux."""
        n, dim = self.particles.n, self.particles.dim
        keep = np.ones(n, dtype=bool)
        rows, cols, vals = [], [], []
        trow, tcol, tval = [], [], []
        a_vec = np.zeros(dim * n)
        for (idx, N, P, _), (alpha, beta) in zip(self.groups, self.coefficients(t, T)):
            keep[idx] = False
            block = np.eye(dim)[None] - np.einsum("gdk,gke->gde", P, N)  # (g, dim, dim)
            pb = np.einsum("gdk,gk->gd", P, beta)
            pa = np.einsum("gdk,gk->gd", P, alpha)
            for a in range(dim):
                for b in range(dim):
                    rows.append(a * n + idx)
                    cols.append(b * n + idx)
                    vals.append(block[:, a, b])
                trow.append(a * n + idx)
                tcol.append(idx)
                tval.append(pb[:, a])
                a_vec[a * n + idx] = pa[:, a]
        plain = np.flatnonzero(keep)
        for a in range(dim):
            rows.append(a * n + plain)
            cols.append(a * n + plain)
            vals.append(np.ones(plain.size))
        def cat(parts):
            return np.concatenate(parts) if parts else np.zeros(0)

        Mq = sp.csr_matrix((cat(vals), (cat(rows).astype(np.int64), cat(cols).astype(np.int64))),
                           shape=(dim * n, dim * n))
        Mt = sp.csr_matrix((cat(tval), (cat(trow).astype(np.int64), cat(tcol).astype(np.int64))),
                           shape=(dim * n, n))
        return Mq, Mt, a_vec

    def notes(self) -> list[str]:
        """What the walls say of themselves (:meth:`Condition.notes`), one line each, as ``fossph
        check`` prints them: ``radiation wall top: temperatures in C, converted to K (T + 273.15)``."""
        return [f"{cond.type_name} wall {name}: {note}" for name, cond in self.conditions.items()
                for note in cond.notes()]

    def time_dependent(self) -> tuple[bool, bool]:
        """Whether ``(alpha, beta)`` of the flux-type conditions depend on time."""
        alpha = beta = False
        for cond in self.conditions.values():
            if not cond.held:
                a, b = cond.time_dependent()
                alpha, beta = alpha or a, beta or b
        return alpha, beta

    def value_range(self, t: float = 0.0) -> tuple[float, float] | None:
        """(min, max) of the temperatures the conditions impose at time t (Dirichlet values, T_inf)."""
        vals = []
        if self.dirichlet.size:
            vals.append(self.dirichlet_values(t))
        for name, cond in self.conditions.items():
            if not cond.held:
                vals.append(np.asarray(cond.imposed(self.particles.x[self.particles.walls[name].index], t),
                                       dtype=float).ravel())
        vals = [v for v in vals if v.size]
        if not vals:
            return None
        v = np.concatenate(vals)
        return float(v.min()), float(v.max())

    def adds_heat(self, t: float = 0.0) -> bool:
        """Whether a wall adds heat of its own (a prescribed non-zero flux): then no maximum principle
        bounds the solution by its data (:class:`fossph.stability.step.DataRange`)."""
        return any(cond.ambient(t) is None for cond in self.conditions.values())

    def ambient_range(self, t: float = 0.0) -> tuple[float, float] | None:
        """(min, max) of the temperatures the walls draw the field towards at time t (Robin's 0,
        a convective T_inf), or None where none do; see :meth:`adds_heat`."""
        vals = [np.asarray(a, dtype=float).ravel() for a in (c.ambient(t) for c in self.conditions.values())
                if a is not None]
        v = np.concatenate(vals) if vals else np.zeros(0)
        return (float(v.min()), float(v.max())) if v.size else None
