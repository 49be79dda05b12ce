"""Moving heat sources on MPI ranks (:mod:`fossph.sources`): each rank evaluates a source on its own
particles, its power normalised over every rank's.

A volume source (:class:`RankSource`) is rescaled at each time so that ``sum_i w_i G_i = eta P(t)``
over all particles, ``w`` the quadrature weights (:func:`fossph.sources.heat.quadrature_weights`) as
serially: one ``allreduce`` of the local sum per new time, taken by :meth:`RankSource.prepare`
where every rank is (a :class:`~fossph.parallel.model.DistributedModel` prepares it before its local
work, outside the regions whose failures are deferred). A surface flux (:func:`flux_on_ranks`)
gathers its wall's particle positions and areas once, so that every rank normalises the flux over
the whole wall by itself (a wall has far fewer particles than the body). The checks of
:meth:`fossph.sources.heat.MovingSource.check_on` (the path inside the domain, the source resolved)
run over every rank's particles (:func:`check_on_ranks`): the same one-line errors as serially.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..boundary import Flux
from ..errors import InputError
from ..particles import Particles
from ..sources.heat import MovingFluxWall, MovingSource, WallFlux, quadrature_weights, wall_areas

__all__ = ["RankSource", "check_on_ranks", "flux_on_ranks"]


def check_on_ranks(source: MovingSource, particles: Particles, comm) -> None:
    """:meth:`MovingSource.check_on` over the particles of every rank (collective; ``particles`` a
    rank's own): each path point's nearest particle over all ranks (the lowest rank on a tie)."""
    if particles.dim != source.path.dim:
        raise InputError(f"{source.field}.path has {source.path.dim} coordinates, the domain {particles.dim}")
    pts = source.path_points()
    near = particles.nearest(pts)
    dist = np.linalg.norm(particles.x[near] - pts, axis=1)
    parts = comm.allgather((dist, particles.spacing[near]))
    dists = np.array([p[0] for p in parts])
    best = np.argmin(dists, axis=0)
    cols = np.arange(pts.shape[0])
    source.check_nearest(dists[best, cols], np.array([p[1] for p in parts])[best, cols])


class RankSource:
    """A moving volume source (:class:`fossph.sources.GaussianSource`, :class:`~fossph.sources.GoldakSource`)
    on one rank's particles: ``G(x, t, T)`` on them with ``sum_i w_i G_i = eta P(t)`` over every rank's
    particles, and :attr:`max_dt`, the step hint. The values at a new time need :meth:`prepare` on
    every rank (collective); a call at a prepared time is local."""

    #: G does not depend on T (the implicit Jacobians take no dG/dT of it)
    depends_on_temperature = False

    def __init__(self, source: MovingSource, particles: Particles, comm):
        check_on_ranks(source, particles, comm)
        self.source, self.comm = source, comm
        self.x = particles.x
        self.weights = quadrature_weights(particles)
        self.max_dt = source.max_dt()
        self._t: float | None = None
        self._values = np.zeros(particles.n)

    def prepare(self, t: float) -> None:
        """The values at ``t`` (collective at a new time): the local shape and one ``allreduce`` of its
        weighted sum. A shape that fails on a rank gives NaN everywhere (the next check reports it)."""
        t = float(t)
        if self._t == t:
            return
        P = self.source.rate(t)
        if P == 0:
            values = np.zeros(self.x.shape[0])
        else:
            try:
                s = np.asarray(self.source.shape(self.x, self.source.path.centre(t), self.source.direction(t)),
                               dtype=float)
                local = float(self.weights @ s)
            except Exception:  # noqa: BLE001 - agreed through the NaN it spreads
                s, local = np.full(self.x.shape[0], np.nan), np.nan
            total = float(self.comm.allreduce(local))
            values = s * (P / total) if total > 0 or np.isnan(total) else np.zeros(self.x.shape[0])
        self._t, self._values = t, values

    def __call__(self, x: Any, t: float, T: Any = None) -> np.ndarray:
        self.prepare(t)
        return self._values

    def power(self, t: float) -> float:
        """The power all ranks' particles receive at ``t`` [W]."""
        return self.source.rate(t)


def flux_on_ranks(spec: MovingFluxWall, particles: Particles, comm) -> Flux:
    """The :class:`fossph.Flux` of a moving flux on one rank's part ``particles`` of its wall, normalised
    over the whole wall (collective: the wall's positions and areas gathered once from every rank)."""
    src = spec.source
    if src.wall not in particles.walls:
        raise InputError(f"{src.field}.wall: no wall {src.wall!r}; walls are {', '.join(particles.walls)}")
    check_on_ranks(src, particles, comm)
    idx = particles.walls[src.wall].index
    parts = comm.allgather((particles.x[idx], wall_areas(particles, idx)))
    xw = np.concatenate([p[0] for p in parts]).reshape(-1, particles.dim)
    area = np.concatenate([p[1] for p in parts])
    return Flux(WallFlux(src, xw, area, spec.base))
