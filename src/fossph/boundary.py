"""Boundary conditions on tagged walls, compiled once onto particle subsets.

Conditions (per wall):

* :class:`Dirichlet` ``T = g(x, t)`` -- the particle holds the value;
* :class:`Flux` ``k dT/dn = q_in(x, t)`` -- prescribed heat flux *into* the body
  [W/m^2] (``Flux(0)`` is an insulated wall);
* :class:`Robin` the paper's form (eq. 4) ``k dT/dn + b T = 0``;
* :class:`Convection` ``-k dT/dn = h (T - T_inf)`` with ``h``, ``T_inf`` constants or functions of t.

``n`` is the outward normal. All flux-type conditions fix the outward normal
heat flux ``q.n = alpha + beta T`` on the wall particles, which then evolve by
the heat equation (the paper's section 4): after the particle gradient gives ``q``, its
normal component is replaced. At a particle on several walls (a corner),
**Dirichlet wins** over any flux-type condition; several Dirichlet walls meeting
at a particle give it the mean of their values; several flux-type walls impose
all their normal components at once (least-change projection of ``q``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .errors import InputError
from .particles import Particles

Value = float | Callable


def _evaluate(value, x: np.ndarray, t: float) -> np.ndarray:
    """A constant, or ``value(x, t)`` with x of shape (m, dim), broadcast to (m,)."""
    if callable(value):
        out = np.asarray(value(x, t), dtype=float)
    else:
        out = np.asarray(value, dtype=float)
    return np.broadcast_to(out, (x.shape[0],))


def _of_time(value, t: float) -> float:
    return float(value(t)) if callable(value) else float(value)


def _check_number(name: str, value, positive: bool = False) -> None:
    if callable(value):
        return
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number or a callable, got {value!r}") from None
    if not np.isfinite(v) or (positive and v < 0):
        raise InputError(f"{name} must be {'non-negative and ' if positive else ''}finite, got {value!r}")


@dataclass(frozen=True)
class Dirichlet:
    """Prescribed temperature ``T = value`` (a number or ``f(x, t)`` with x of shape (m, dim))."""

    value: Value

    def __post_init__(self):
        _check_number("Dirichlet value", self.value)


@dataclass(frozen=True)
class Flux:
    """Prescribed heat flux into the body ``k dT/dn = value`` [W/m^2]; ``Flux(0.0)`` is insulated."""

    value: Value = 0.0

    def __post_init__(self):
        _check_number("Flux value", self.value)

    def coefficients(self, x, t):
        return -_evaluate(self.value, x, t), 0.0


@dataclass(frozen=True)
class Robin:
    """The paper's Robin condition ``k dT/dn + b T = 0`` (b a number or a function of t)."""

    b: Value

    def __post_init__(self):
        _check_number("Robin b", self.b)

    def coefficients(self, x, t):
        return 0.0, _of_time(self.b, t)


@dataclass(frozen=True)
class Convection:
    """Convective wall ``-k dT/dn = h (T - t_inf)``; ``h`` [W/(m^2 K)] >= 0, both numbers or functions of t."""

    h: Value
    t_inf: Value

    def __post_init__(self):
        _check_number("Convection h", self.h, positive=True)
        _check_number("Convection t_inf", self.t_inf)

    def coefficients(self, x, t):
        h = _of_time(self.h, t)
        return -h * _of_time(self.t_inf, t), h


Condition = Dirichlet | Flux | Robin | Convection
CONDITIONS = (Dirichlet, Flux, Robin, Convection)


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
            if not isinstance(conditions[name], CONDITIONS):
                raise InputError(f"wall {name!r}: {conditions[name]!r} is not a boundary condition")
        self.conditions = dict(conditions)
        n = particles.n
        self.dirichlet_mask = np.zeros(n, dtype=bool)
        for name, wall in particles.walls.items():
            if isinstance(conditions[name], Dirichlet):
                self.dirichlet_mask[wall.index] = True
        self.dirichlet = np.flatnonzero(self.dirichlet_mask)
        self._dirichlet_walls: list[tuple[np.ndarray, np.ndarray, Dirichlet]] = []
        for name, w in particles.walls.items():
            cond = conditions[name]
            if isinstance(cond, Dirichlet):
                self._dirichlet_walls.append((np.searchsorted(self.dirichlet, w.index), w.index, cond))
        self._dirichlet_count = np.zeros(self.dirichlet.size)
        for pos, _, _ in self._dirichlet_walls:
            np.add.at(self._dirichlet_count, pos, 1.0)
        self._dirichlet_constant = None
        if not any(callable(c.value) for _, _, c in self._dirichlet_walls):
            self._dirichlet_constant = self._dirichlet_evaluate(0.0)
            self._dirichlet_constant.setflags(write=False)

        # flux-type constraints on particles not held by Dirichlet
        rows: list[tuple[int, np.ndarray, str]] = []  # (particle, normal, wall name)
        for name, wall in particles.walls.items():
            cond = conditions[name]
            if isinstance(cond, Dirichlet):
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
            np.add.at(out, pos, _evaluate(cond.value, x[index], t))
        return out / np.where(self._dirichlet_count > 0, self._dirichlet_count, 1.0)

    def coefficients(self, t: float):
        """Per group, the outward normal flux ``q.n = alpha + beta T`` as arrays ``alpha, beta`` (g, m)."""
        x = self.particles.x
        out = []
        for idx, N, _, slots in self.groups:
            alpha = np.zeros((idx.size, N.shape[1]))
            beta = np.zeros_like(alpha)
            for s, walls in enumerate(slots):
                for name, members in walls.items():
                    cond = self.conditions[name]
                    assert not isinstance(cond, Dirichlet)  # the groups hold flux-type walls only
                    a, b = cond.coefficients(x[idx[members]], t)
                    alpha[members, s] = a
                    beta[members, s] = b
            out.append((alpha, beta))
        return out

    def entry_coefficients(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha, beta)`` of every flux-type wall entry, flattened in group-major order (the order of
        the direct schemes' wall columns)."""
        coefs = self.coefficients(t)
        if not coefs:
            return np.zeros(0), np.zeros(0)
        return (np.concatenate([a.ravel() for a, _ in coefs]), np.concatenate([b.ravel() for _, b in coefs]))

    def apply_flux(self, t: float, T: np.ndarray, q: np.ndarray, homogeneous: bool = False) -> None:
        """Impose the outward normal flux ``q.n = alpha + beta T`` in place on ``q`` (n, dim).

        With ``homogeneous`` the constant part ``alpha`` is dropped (linearised operator).
        """
        for (idx, N, P, _), (alpha, beta) in zip(self.groups, self.coefficients(t)):
            v = beta * T[idx][:, None] if homogeneous else alpha + beta * T[idx][:, None]
            qg = q[idx]
            q[idx] = qg + np.einsum("gdk,gk->gd", P, v - np.einsum("gmd,gd->gm", N, qg))

    def flux_matrices(self, t: float):
        """The flux correction as matrices on the axis-major stacked flux ``Q = q.T.ravel()``:
        ``Q' = Mq Q + Mt T + a`` with ``Mq`` (dim n, dim n), ``Mt`` (dim n, n), ``a`` (dim n,)."""
        n, dim = self.particles.n, self.particles.dim
        keep = np.ones(n, dtype=bool)
        rows, cols, vals = [], [], []
        trow, tcol, tval = [], [], []
        a_vec = np.zeros(dim * n)
        for (idx, N, P, _), (alpha, beta) in zip(self.groups, self.coefficients(t)):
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

    def time_dependent(self) -> tuple[bool, bool]:
        """Whether ``(alpha, beta)`` of the flux-type conditions depend on time."""
        alpha = beta = False
        for cond in self.conditions.values():
            if isinstance(cond, Flux):
                alpha |= callable(cond.value)
            elif isinstance(cond, Robin):
                beta |= callable(cond.b)
            elif isinstance(cond, Convection):
                alpha |= callable(cond.h) or callable(cond.t_inf)
                beta |= callable(cond.h)
        return alpha, beta

    def value_range(self, t: float = 0.0) -> tuple[float, float] | None:
        """(min, max) of the temperatures the conditions impose at time t (Dirichlet values, T_inf)."""
        vals = []
        if self.dirichlet.size:
            vals.append(self.dirichlet_values(t))
        for cond in self.conditions.values():
            if isinstance(cond, Convection):
                vals.append(np.atleast_1d(_of_time(cond.t_inf, t)))
        if not vals:
            return None
        v = np.concatenate(vals)
        return float(v.min()), float(v.max())
