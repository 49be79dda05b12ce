"""Parallel output: gathered probes, VTK pieces with a ``.pvtu`` per time and one ``.pvd``,
per-rank checkpoints, and observers whose decisions are collective.

Every observer here is called on every rank at the same step (the time loop is in lockstep),
and any decision that could differ between ranks (wall-clock checkpoint intervals, signals) is
taken on rank 0 or reduced, so the ranks never part ways. File writing runs inside
:func:`~fossph.parallel.comm.collective`: a failed write on one rank stops all of them.
"""

from __future__ import annotations

import hashlib
import re
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..app.observers import StopRequested
from ..errors import InputError
from ..io.atomic import atomic_save, atomic_write
from ..io.checkpoint import load_checkpoint, save_checkpoint
from ..io.tables import ProbeTable, same_time
from ..io.vtk import pvd_text, pvtu_text, read_pvd
from ..runner import Observer
from .comm import collective, mpi

__all__ = ["ParallelProbes", "ParallelVTKWriter", "ParallelProbeRecorder", "ParallelCheckpointer",
           "ParallelInterruptGuard", "checkpoint_path", "load_rank_checkpoint", "partition_digest",
           "read_pvtu"]


# --------------------------------------------------------------------------- probes
class ParallelProbes:
    """First-order values at points (m, dim): ``T_i + (grad T)_i . (p - x_i)``, i the nearest particle.

    The serial :class:`fossph.io.observers.ProbeInterpolator`, with the nearest particle chosen
    over all ranks (smallest distance, then smallest global index) and evaluated by its owner.
    Calling is collective; the values arrive on ``root`` (every rank with ``root=None``).
    """

    def __init__(self, model, points: Any):
        self.model = model
        self.points = np.asarray(points, dtype=float).reshape(-1, model.dim)
        m = self.points.shape[0]
        dist, idx = cKDTree(model.particles.x).query(self.points)
        cand = model.comm.allgather((np.asarray(dist, dtype=float), model.gid[idx]))
        dists = np.array([c[0] for c in cand])
        gids = np.array([c[1] for c in cand])
        best = np.lexsort((gids, dists), axis=0)[0] if m else np.zeros(0, dtype=np.int64)
        self.mine = np.flatnonzero(best == model.rank)
        self._idx = idx[self.mine]
        self.offset = self.points[self.mine] - model.particles.x[self._idx]
        self._rows = model.gradient_rows(self._idx)
        self._m = m

    def __call__(self, T: np.ndarray, root: int | None = 0) -> np.ndarray | None:
        model = self.model
        Tl = model._Tl
        Tl[model.domain.owned] = T
        model.halo.exchange(T, Tl, 31)
        local = np.zeros(self._m)
        if self.mine.size:
            grad = (self._rows @ Tl).reshape(model.dim, self.mine.size).T
            local[self.mine] = T[self._idx] + np.einsum("md,md->m", grad, self.offset)
        MPI = mpi()
        out = np.zeros(self._m)
        if root is None:
            model.comm.Allreduce(local, out, op=MPI.SUM)
            return out
        model.comm.Reduce(local, out, op=MPI.SUM, root=root)
        return out if model.rank == root else None


class ParallelProbeRecorder(Observer):
    """``probes.csv`` (written by rank 0): a row at every output time and, between them, as the
    serial :class:`fossph.io.observers.ProbeRecorder`: ``every = None`` dense (about ``ROWS`` rows
    over the run to ``end``), ``every = N > 0`` every N steps, ``every = 0`` output times only.
    Every rank takes the same decisions (they depend on the time and step only).

    Rows between outputs are *batched*: a row stores, on each rank, the few owned temperatures
    that some rank's probe interpolation reads (no communication); :meth:`flush` (at outputs,
    every :attr:`BATCH` rows, before a checkpoint and at the end) exchanges them once and reduces
    the block of rows to rank 0 -- two collectives per batch instead of a halo exchange and a
    reduction per row, which on a loaded machine cost more than the steps between them."""

    ROWS = 2000
    #: rows kept before a flush
    BATCH = 256

    def __init__(self, path: str | Path, model, probes: Mapping[str, Sequence[float]], every: int | None = 0,
                 resume_time: float | None = None, end: float | None = None):
        names = list(probes)
        self.model = model
        self.interpolate = ParallelProbes(model, [probes[k] for k in names])
        self.every = None if every is None else int(every)
        self.end = end
        self._spacing = 0.0
        self._last = -np.inf
        self.table = None
        with collective(model.comm):
            if model.rank == 0:
                self.table = (ProbeTable(path, names) if resume_time is None
                              else ProbeTable.resume(path, resume_time, names))
        last = self.table.last_time if self.table is not None else None
        last = model.comm.bcast(last, root=0)
        if last is not None:
            self._last = float(last)
        self._setup_batches()

    def _setup_batches(self) -> None:
        """The owned temperatures each row must keep: those any rank's probe rows read."""
        model, ip = self.model, self.interpolate
        rows = ip._rows.tocsr()
        self._cols = np.unique(rows.indices).astype(np.int64)  # local (narrow-halo) columns of my probe rows
        self._R = rows[:, self._cols].toarray() if self._cols.size else np.zeros((rows.shape[0], 0))
        wanted = np.unique(np.concatenate(model.comm.allgather(model.domain.gid[self._cols])))
        mine = np.isin(wanted, model.gid, assume_unique=True)
        self._keep_gid = wanted[mine]
        self._keep_pos = np.searchsorted(model.gid, self._keep_gid)
        self._times: list[float] = []
        self._snaps: list[np.ndarray] = []
        self._selfT: list[np.ndarray] = []

    def record(self, sim) -> None:
        self._times.append(sim.t)
        self._snaps.append(sim.T[self._keep_pos])
        self._selfT.append(sim.T[self.interpolate._idx])
        self._last = sim.t
        if len(self._times) >= self.BATCH:
            self.flush()

    def flush(self) -> None:
        """Write the rows kept so far (collective)."""
        model, ip = self.model, self.interpolate
        count = len(self._times)
        if model.comm.allreduce(count, op=mpi().MAX) == 0:
            return
        snaps = np.array(self._snaps).reshape(count, self._keep_gid.size)
        parts = model.comm.allgather((self._keep_gid, snaps))
        gid = np.concatenate([g for g, _ in parts])
        vals = np.concatenate([v for _, v in parts], axis=1) if gid.size else np.zeros((count, 0))
        order = np.argsort(gid)
        pos = order[np.searchsorted(gid[order], model.domain.gid[self._cols])]
        Tcols = vals[:, pos]  # (rows, my probe columns)
        local = np.zeros((count, ip._m))
        if ip.mine.size:
            for r in range(count):  # one row at a time: the same arithmetic whatever the batch
                grad = (self._R @ Tcols[r]).reshape(model.dim, ip.mine.size).T  # axis-major rows
                local[r, ip.mine] = self._selfT[r] + np.einsum("md,md->m", grad, ip.offset)
        out = np.zeros_like(local)
        model.comm.Reduce(local, out, op=mpi().SUM, root=0)
        with collective(model.comm):
            if self.table is not None:
                for t, row in zip(self._times, out):
                    self.table.append(t, row)
        self._times, self._snaps, self._selfT = [], [], []

    def on_finish(self, sim, completed: bool) -> None:
        self.flush()

    def on_start(self, sim) -> None:
        if self.every is None:
            end = self.end if self.end is not None else sim.t
            self._spacing = max(end, sim.t) / self.ROWS

    def on_step(self, sim) -> None:
        if self.every is None:
            if self._spacing > 0 and sim.t - self._last >= self._spacing * (1 - 1e-9):
                self.record(sim)
        elif self.every and sim.steps % self.every == 0:
            self.record(sim)

    def on_output(self, sim) -> None:
        self.record(sim)
        self.flush()


# --------------------------------------------------------------------------- VTK
def read_pvtu(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points (n, 3) and point data of a ``.pvtu`` written here, pieces concatenated in rank order."""
    import xml.etree.ElementTree as ET

    import meshio

    p = Path(path)
    root = ET.parse(p).getroot()
    pts, data = [], {}
    for piece in root.iter("Piece"):
        mesh = meshio.read(p.parent / piece.get("Source"))
        pts.append(np.asarray(mesh.points))
        for k, v in mesh.point_data.items():
            data.setdefault(k, []).append(np.asarray(v))
    return np.concatenate(pts), {k: np.concatenate(v) for k, v in data.items()}


class ParallelVTKWriter(Observer):
    """At every output: one ``fields_NNNNNN_RRRR.vtu`` piece per rank, ``fields_NNNNNN.pvtu`` and the
    series ``fields.pvd`` (written by rank 0; open the ``.pvd`` in ParaView).

    Point data: ``temperature``, ``heat_flux`` (walls imposed), ``wall_tag``, ``normal``,
    ``rank`` and ``global_index``. ``resume_time`` continues the series of a restarted run.
    """

    def __init__(self, directory: str | Path, model, basename: str = "fields", resume_time: float | None = None):
        import meshio  # noqa: F401 - fail early (collectively) when meshio is missing

        self.model = model
        self.directory = Path(directory)
        self.basename = basename
        self.pvd = self.directory / f"{basename}.pvd"
        self.entries: list[tuple[float, str]] = []
        p = model.particles
        self._static = {"wall_tag": p.wall_tags(), "normal": p.normals(),
                        "rank": np.full(model.n, model.rank, dtype=np.int32), "global_index": model.gid.astype(np.int64)}
        if resume_time is not None and self.pvd.is_file():
            keep = [(t, f) for t, f in read_pvd(self.pvd) if t <= resume_time or same_time(t, resume_time)]
            self.entries = keep

    def on_output(self, sim) -> None:
        model = self.model
        q = model.flux(sim.t, sim.T)
        with collective(model.comm):
            import meshio

            if self.entries and same_time(self.entries[-1][0], sim.t):
                self.entries.pop()  # a restarted run rewrites its first output
            index = len(self.entries)
            stem = f"{self.basename}_{index:06d}"
            x = model.particles.x
            pts = np.hstack([x, np.zeros((model.n, 3 - model.dim))])
            def pad(a):
                return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])

            fields = {"temperature": np.ascontiguousarray(sim.T, dtype=float), "heat_flux": pad(q),
                      "wall_tag": self._static["wall_tag"], "normal": pad(self._static["normal"]),
                      "rank": self._static["rank"], "global_index": self._static["global_index"]}
            mesh = meshio.Mesh(pts, [("vertex", np.arange(model.n, dtype=np.int64).reshape(-1, 1))],
                               point_data=fields)
            atomic_save(self.directory / f"{stem}_{model.rank:04d}.vtu",
                        lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
            self.entries.append((sim.t, f"{stem}.pvtu"))
        with collective(model.comm):
            if model.rank == 0:
                pieces = [f"{stem}_{r:04d}.vtu" for r in range(model.size)]
                with atomic_write(self.directory / f"{stem}.pvtu", "w") as fh:
                    fh.write(pvtu_text(pieces, fields))
                with atomic_write(self.pvd, "w") as fh:
                    fh.write(pvd_text(self.entries))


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


def load_rank_checkpoint(directory: str | Path, model) -> tuple[dict, dict]:
    """(state, meta) of this rank, checked against the number of ranks and the partition (collective)."""
    with collective(model.comm):
        found = checkpoint_ranks(directory)
        if found != model.size:
            raise InputError(f"--restart {directory}: the checkpoint was written by {found} ranks; restart it "
                             f"on the same number of ranks (mpiexec -n {found})")
        state = load_checkpoint(checkpoint_path(directory, model.rank))
        meta = state.pop("meta")
        if meta.get("ranks") != model.size or meta.get("rank") != model.rank \
                or meta.get("partition") != partition_digest(model) or meta.get("n_global") != model.n_global:
            raise InputError(f"--restart {directory}: checkpoint of rank {model.rank} does not match this "
                             "decomposition (other particles or ranks)")
    return state, meta


class ParallelCheckpointer(Observer):
    """Per-rank ``checkpoint.rRRRR.npz``: ``sim.state()`` plus meta, every ``steps`` steps or every
    ``seconds`` of wall time (rank 0's clock, broadcast every ``poll`` steps)."""

    def __init__(self, directory: str | Path, model, meta: Callable[[], dict], seconds: float | None = None,
                 steps: int | None = None, last_output: float | None = None,
                 log: Callable[[str], None] | None = None, poll: int = 10):
        self.directory = Path(directory)
        self.model = model
        self.meta = meta
        self.seconds, self.steps, self.poll = seconds, steps, max(1, int(poll))
        self.last_output = last_output
        self.log = log
        self._last = time.monotonic()
        #: called (collectively) before every save, e.g. to flush batched probe rows
        self.before_save: list[Callable[[], None]] = []
        self._due = None  # a pending non-blocking broadcast of rank 0's "due" flag
        self._flag = np.zeros(1, dtype=np.int64)

    def on_step(self, sim) -> None:
        if self.steps:
            if sim.steps % self.steps == 0:
                self.save(sim)
        elif self.seconds and sim.steps % self.poll == 0:
            # rank 0's clock, broadcast without waiting: the flag posted at one poll is read at the
            # next, so no rank waits for another between outputs
            due = False
            if self._due is not None:
                self._due.Wait()
                due = bool(self._flag[0])
            if self.model.rank == 0:
                self._flag[0] = int(time.monotonic() - self._last >= self.seconds)
            self._due = self.model.comm.Ibcast(self._flag, root=0)
            if due:
                self.save(sim)

    def on_finish(self, sim, completed: bool) -> None:
        if self._due is not None:
            self._due.Wait()
            self._due = None

    def on_output(self, sim) -> None:
        self.last_output = sim.t

    def save(self, sim, status: str = "running") -> Path:
        model = self.model
        for hook in self.before_save:
            hook()
        path = checkpoint_path(self.directory, model.rank)
        with collective(model.comm):
            meta = dict(self.meta())
            meta.update(status=status, last_output=self.last_output, rank=model.rank, ranks=model.size,
                        n_global=model.n_global, partition=partition_digest(model))
            save_checkpoint(path, meta=meta, **sim.state())
        self._last = time.monotonic()
        if self.log is not None:
            self.log(f"checkpoint at t = {sim.t:.9g}, step {sim.steps} ({status}), {model.size} ranks")
        return path


class ParallelInterruptGuard(Observer):
    """Stops every rank at the same step after SIGINT / SIGTERM on any rank: the flag of a
    :class:`fossph.io.observers.InterruptGuard` is reduced every ``every`` steps and at outputs."""

    def __init__(self, guard, comm, every: int = 10):
        self.guard, self.comm, self.every = guard, comm, max(1, int(every))
        self._req = None  # a pending non-blocking reduction of the flags
        self._send = np.zeros(1, dtype=np.int64)
        self._recv = np.zeros(1, dtype=np.int64)

    def _complete(self) -> int:
        if self._req is None:
            return 0
        self._req.Wait()
        self._req = None
        return int(self._recv[0])

    def _poll(self) -> None:
        pending = self._complete()
        signum = self.comm.allreduce(int(self.guard.signum or 0), op=mpi().MAX)
        if signum or pending:
            raise StopRequested(signum or pending)

    def on_step(self, sim) -> None:
        # the flags reduced at one poll are read at the next: every rank stops at the same step,
        # and none waits for another between outputs
        if sim.steps % self.every == 0:
            signum = self._complete()
            if signum:
                raise StopRequested(signum)
            self._send[0] = int(self.guard.signum or 0)
            self._req = self.comm.Iallreduce(self._send, self._recv, op=mpi().MAX)

    def on_output(self, sim) -> None:
        self._poll()

    def on_finish(self, sim, completed: bool) -> None:
        self._complete()
