"""What output needs on MPI ranks: probe values over the ranks, per-rank checkpoint files.

The observers themselves are the serial ones of :mod:`fossph.app.observers`, given the ranks
(:class:`fossph.parallel.ranks.MPIRanks`): they are called on every rank at the same step (the
time loop is in lockstep), take any decision that could differ between ranks on rank 0 or
reduced, and write files inside :func:`~fossph.parallel.comm.collective`, so a failed write on
one rank stops all of them. Here: :class:`ParallelProbes` (values at points, collective) and
the batched :class:`ParallelProbeSampler` of a probe recorder, and the names and checks of the
per-rank checkpoints.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io import vtk
from ..particles import TIE_RTOL, nearest_particles
from .comm import mpi

__all__ = ["ParallelProbes", "ParallelProbeSampler", "checkpoint_path", "checkpoint_ranks", "partition_digest",
           "read_pvtu"]


# --------------------------------------------------------------------------- probes
class ParallelProbes:
    """First-order values at points (m, dim): ``T_i + (grad T)_i . (p - x_i)``, i the nearest particle.

    The serial :class:`fossph.app.observers.ProbeInterpolator`, with the nearest particle chosen
    over all ranks (smallest distance, then smallest global index) and evaluated by its owner.
    Calling is collective; the values arrive on ``root`` (every rank with ``root=None``). A scheme whose
    state is not the temperatures (EFG, ``model.shapes``) gives its own linear map from the state, as
    serially (:class:`fossph.app.observers.ProbeInterpolator`): the owner of the nearest particle
    evaluates ``sum_J phi_J(p) a_J`` over its wide halo.
    """

    def __init__(self, model, points: Any):
        self.model = model
        self.points = np.asarray(points, dtype=float).reshape(-1, model.dim)
        m = self.points.shape[0]
        dist, idx = nearest_particles(model.particles.x, self.points, key=model.gid)
        cand = model.comm.allgather((np.asarray(dist, dtype=float), model.gid[idx]))
        dists = np.array([c[0] for c in cand])
        gids = np.array([c[1] for c in cand])
        # the serial choice: the smallest distance, of ties (TIE_RTOL) the lowest global index
        tied = dists <= dists.min(axis=0) * (1.0 + TIE_RTOL) if m else np.zeros((len(cand), 0), dtype=bool)
        best = np.argmin(np.where(tied, gids, np.iinfo(np.int64).max), axis=0) if m else np.zeros(0, dtype=np.int64)
        self.mine = np.flatnonzero(best == model.rank)
        self._idx = idx[self.mine]
        self.offset = self.points[self.mine] - model.particles.x[self._idx]
        self._m = m
        shapes = getattr(model, "shapes", None)
        #: the probe rows' own map from the state (EFG's shape functions), else first order
        self.own = shapes is not None
        if shapes is not None:
            self.domain = model.wide.domain  # the rows' columns: the wide local nodes
            self._rows = shapes.probe_rows(self.points[self.mine], self._idx)
        else:
            self.domain = model.domain
            self._rows = model.gradient_rows(self._idx)

    def combine(self, base: np.ndarray, values: np.ndarray) -> np.ndarray:
        """This rank's probe values from the rows' product ``values`` with the local field and the nearest
        owned values ``base``."""
        if self.own:
            return values
        grad = values.reshape(self.model.dim, self.mine.size).T
        return base + np.einsum("md,md->m", grad, self.offset)

    def __call__(self, T: np.ndarray, root: int | None = 0) -> np.ndarray | None:
        model = self.model
        Tl = model.shapes.local(T) if self.own else model.local_field(T)
        local = np.zeros(self._m)
        if self.mine.size:
            local[self.mine] = self.combine(T[self._idx], self._rows @ Tl)
        MPI = mpi()
        out = np.zeros(self._m)
        if root is None:
            model.comm.Allreduce(local, out, op=MPI.SUM)
            return out
        model.comm.Reduce(local, out, op=MPI.SUM, root=root)
        return out if model.rank == root else None


class ParallelProbeSampler:
    """The probe rows of a :class:`fossph.app.observers.ProbeRecorder` on MPI ranks.

    A row keeps, on each rank, the few owned temperatures that some rank's probe interpolation
    reads (no communication); :meth:`values` exchanges a batch of kept rows once and reduces their
    values to rank 0 -- two collectives per :attr:`BATCH` rows instead of a halo exchange and a
    reduction per row, which on a loaded machine cost more than the steps between them. The values
    equal :class:`ParallelProbes` (and the serial :class:`~fossph.app.observers.ProbeInterpolator`).
    """

    #: rows kept before a flush
    BATCH = 256
    batch = BATCH

    def __init__(self, model, points: Any):
        self.model = model
        self.interpolate = ip = ParallelProbes(model, points)
        rows = ip._rows.tocsr()
        self._cols = np.unique(rows.indices).astype(np.int64)  # local columns of my probe rows
        self._R = rows[:, self._cols].toarray() if self._cols.size else np.zeros((rows.shape[0], 0))
        self._gid = ip.domain.gid
        wanted = np.unique(np.concatenate(model.comm.allgather(self._gid[self._cols])))
        mine = np.isin(wanted, model.gid, assume_unique=True)
        self._keep_gid = wanted[mine]
        self._keep_pos = np.searchsorted(model.gid, self._keep_gid)

    def keep(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The owned temperatures some probe reads, and those of this rank's nearest particles."""
        return T[self._keep_pos], T[self.interpolate._idx]

    def values(self, kept: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray | None:
        """The probe values of the kept rows (collective; on rank 0, None elsewhere)."""
        model, ip = self.model, self.interpolate
        count = len(kept)
        snaps = np.array([k[0] for k in kept]).reshape(count, self._keep_gid.size)
        parts = model.comm.allgather((self._keep_gid, snaps))
        gid = np.concatenate([g for g, _ in parts])
        vals = np.concatenate([v for _, v in parts], axis=1) if gid.size else np.zeros((count, 0))
        order = np.argsort(gid)
        pos = order[np.searchsorted(gid[order], self._gid[self._cols])]
        Tcols = vals[:, pos]  # (rows, my probe columns)
        local = np.zeros((count, ip._m))
        if ip.mine.size:
            for r in range(count):  # one row at a time: the same arithmetic whatever the batch
                local[r, ip.mine] = ip.combine(kept[r][1], self._R @ Tcols[r])
        out = np.zeros_like(local)
        model.comm.Reduce(local, out, op=mpi().SUM, root=0)
        return out if model.rank == 0 else None


class ParallelPhaseSampler(ParallelProbeSampler):
    """The probe rows of an enthalpy state on MPI ranks (:class:`~fossph.parallel.phase.DistributedPhaseModel`):
    at each probe the temperature and the liquid fraction, as the serial
    :class:`~fossph.app.observers.ProbeSampler` (the enthalpy interpolated at the probe, then its
    curve), and in 1D the front position (:func:`fossph.phase.front_of` of the gathered fractions)."""

    phase = True

    def __init__(self, model, points: Any):
        super().__init__(model, points)
        self.front = model.dim == 1
        self._x = model.gather(model.particles.x[:, 0], 0) if self.front else None

    def keep(self, state: np.ndarray):
        f = self.model.liquid_fraction(state) if self.front else None
        return super().keep(self.model.temperatures(state)), super().keep(state), f

    def values(self, kept) -> np.ndarray | None:
        T = super().values([k[0] for k in kept])
        H = super().values([k[1] for k in kept])
        fronts = None
        if self.front:
            from ..phase import front_of

            rows = [self.model.gather(k[2], 0) for k in kept]
            fronts = None if self._x is None else np.array([front_of(self._x, f) for f in rows])
        if T is None or H is None:
            return None
        out = np.stack([T, self.model.curve.liquid_fraction(H)], axis=2).reshape(len(kept), -1)
        return out if fronts is None else np.column_stack([out, fronts])


# --------------------------------------------------------------------------- VTK
def read_pvtu(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points (n, 3) and point data of a ``.pvtu`` of a parallel run, in global particle order
    (:func:`fossph.io.vtk.read_pvtu`)."""
    mesh = vtk.read_pvtu(path)
    return np.asarray(mesh.points), {k: np.asarray(v) for k, v in mesh.point_data.items()}


# --------------------------------------------------------------------------- checkpoints
def checkpoint_path(directory: str | Path, rank: int) -> Path:
    """``DIR/checkpoint.rRRRR.npz``: the state of one rank."""
    return Path(directory) / f"checkpoint.r{rank:04d}.npz"


def partition_digest(model) -> str:
    """Digest of this rank's owned global indices (a restart must find the same partition)."""
    return hashlib.sha256(np.ascontiguousarray(model.gid, dtype=np.int64).tobytes()).hexdigest()[:16]


def checkpoint_ranks(directory: str | Path) -> int:
    """How many per-rank checkpoints ``directory`` holds."""
    return len([p for p in Path(directory).glob("checkpoint.r*.npz") if re.fullmatch(r"checkpoint\.r\d{4}\.npz", p.name)])
