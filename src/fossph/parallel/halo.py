"""Local domains and halo exchange.

A rank's *local* particles are its owned particles plus its *halo*: every particle owned by
another rank that lies within the kernel support (``|x_i - x_j| < support * h_ij``) of an owned
one. Local particles are numbered in increasing global index, so the operator rows a rank
assembles list their neighbours in the serial order (the sums are the serial sums, bit for bit).

The exchange pattern is set up once: each rank tells every owner which of its particles it
needs (``alltoall`` of counts, then point-to-point lists), the owners check that they own them.
Each exchange then posts ``Irecv`` for every neighbouring rank, packs and ``Isend``s the owned
values the neighbours need, and (``finish``) waits and unpacks into the halo slots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..particles import Particles

TAG_SETUP = 11


@dataclass
class LocalDomain:
    """One rank's part of the decomposition.

    ``gid`` (n_loc,) global indices of the local particles, increasing; ``owned`` (n_own,) and
    ``halo`` (n_halo,) positions in ``gid`` of the owned and halo particles; ``halo_owner``
    (n_halo,) the rank owning each halo particle; ``send[r]`` positions *in the owned vector*
    of the values rank r needs, ``recv[r]`` positions *in the local vector* of the values
    received from r (both in increasing global index).
    """

    rank: int
    size: int
    gid: np.ndarray
    owned: np.ndarray
    halo: np.ndarray
    halo_owner: np.ndarray
    send: dict[int, np.ndarray] = field(default_factory=dict)
    recv: dict[int, np.ndarray] = field(default_factory=dict)

    @property
    def owned_gid(self) -> np.ndarray:
        return self.gid[self.owned]

    @property
    def neighbours(self) -> list[int]:
        return sorted(set(self.send) | set(self.recv))


def halo_candidates(particles: Particles, owned_gid: np.ndarray, support: float) -> np.ndarray:
    """Global indices of the particles not in ``owned_gid`` within the support of an owned one.

    A nearest-owned-particle query (within ``support * max h``) over the other particles picks
    the candidates; with uniform h that is exact, otherwise each candidate is checked against
    the owned particles near it with the pairwise ``h_ij``.
    """
    x, h = particles.x, particles.h
    radius = support * float(h.max()) * (1 + 1e-12)
    others = np.setdiff1d(np.arange(particles.n), owned_gid, assume_unique=True)
    if others.size == 0:
        return others
    own_tree = cKDTree(x[owned_gid])
    dist, _ = own_tree.query(x[others], k=1, distance_upper_bound=radius)
    cand = others[np.isfinite(dist)]
    if h.min() == h.max():
        return cand[dist[np.isfinite(dist)] < support * h[0]]
    m = cKDTree(x[cand]).sparse_distance_matrix(own_tree, radius, output_type="ndarray")
    a, b = cand[m["i"]], owned_gid[m["j"]]
    keep = m["v"] < support * 0.5 * (h[a] + h[b])
    return np.unique(a[keep])


def local_layout(particles: Particles, owner: np.ndarray, rank: int, support: float) -> LocalDomain:
    """This rank's owned and halo particles (local work; the exchange lists are still empty)."""
    owned_gid = np.flatnonzero(owner == rank)
    halo_gid = halo_candidates(particles, owned_gid, support)
    gid = np.union1d(owned_gid, halo_gid)
    owned = np.searchsorted(gid, owned_gid)
    halo = np.searchsorted(gid, halo_gid)
    halo_owner = owner[halo_gid]
    recv = {int(r): halo[halo_owner == r] for r in np.unique(halo_owner)}
    return LocalDomain(rank, int(owner.max()) + 1, gid, owned, halo, halo_owner, {}, recv)


def radius_layout(particles: Particles, owner: np.ndarray, rank: int, radius: float) -> LocalDomain:
    """This rank's owned particles and every other particle within ``radius`` of an owned one
    (the halo of an operator whose rows reach that far, e.g. a pre-composed two-pass rate;
    local work, the exchange lists still empty)."""
    owned_gid = np.flatnonzero(owner == rank)
    others = np.setdiff1d(np.arange(particles.n), owned_gid, assume_unique=True)
    halo_gid = others[:0]
    if others.size:
        dist, _ = cKDTree(particles.x[owned_gid]).query(particles.x[others], k=1, distance_upper_bound=radius)
        halo_gid = others[dist < radius]
    gid = np.union1d(owned_gid, halo_gid)
    owned = np.searchsorted(gid, owned_gid)
    halo = np.searchsorted(gid, halo_gid)
    halo_owner = owner[halo_gid]
    recv = {int(r): halo[halo_owner == r] for r in np.unique(halo_owner)}
    return LocalDomain(rank, int(owner.max()) + 1, gid, owned, halo, halo_owner, {}, recv)


def connect(comm, domain: LocalDomain) -> LocalDomain:
    """Fill ``domain.send``: every rank tells the owners which of their particles it needs
    (``alltoall`` of counts, then ``Isend``/``Irecv`` of the global indices; collective)."""
    from .comm import collective, mpi

    size, owned_gid = comm.size, domain.owned_gid
    counts = np.zeros(size, dtype=np.int64)
    for r, pos in domain.recv.items():
        counts[r] = pos.size
    incoming = np.array(comm.alltoall(counts.tolist()), dtype=np.int64)
    reqs, bufs = [], {}
    for r in np.flatnonzero(incoming).tolist():
        bufs[int(r)] = np.empty(int(incoming[r]), dtype=np.int64)
        reqs.append(comm.Irecv(bufs[int(r)], source=int(r), tag=TAG_SETUP))
    wanted = {r: np.ascontiguousarray(domain.gid[pos]) for r, pos in domain.recv.items()}
    for r, ids in wanted.items():
        reqs.append(comm.Isend(ids, dest=r, tag=TAG_SETUP))
    mpi().Request.Waitall(reqs)
    with collective(comm):
        for r, ids in bufs.items():
            pos = np.searchsorted(owned_gid, ids)
            if np.any(pos >= owned_gid.size) or np.any(owned_gid[np.minimum(pos, owned_gid.size - 1)] != ids):
                raise InputError(f"rank {r} asked rank {comm.rank} for halo particles it does not own")
            domain.send[r] = pos
    domain.size = size
    return domain


def build_local_domain(comm, particles: Particles, owner: np.ndarray, support: float) -> LocalDomain:
    """This rank's :class:`LocalDomain` (collective)."""
    from .comm import collective

    with collective(comm):
        domain = local_layout(particles, owner, comm.rank, support)
    return connect(comm, domain)


class HaloExchange:
    """Non-blocking halo exchange of owned values (n_own, ...) into a local array (n_loc, ...)."""

    def __init__(self, comm, domain: LocalDomain):
        from .comm import mpi

        self.comm = comm
        self._waitall = mpi().Request.Waitall
        self.send = {r: np.asarray(p) for r, p in domain.send.items()}
        self.recv = {r: np.asarray(p) for r, p in domain.recv.items()}
        self._buffers: dict[tuple, dict[int, np.ndarray]] = {}
        self.bytes_sent = 0
        self.exchanges = 0

    def _recv_buffers(self, tail: tuple) -> dict[int, np.ndarray]:
        bufs = self._buffers.get(tail)
        if bufs is None:
            bufs = {r: np.empty((p.size, *tail)) for r, p in self.recv.items()}
            self._buffers[tail] = bufs
        return bufs

    def start(self, owned: np.ndarray, local: np.ndarray, tag: int):
        """Post the receives and sends; returns a handle for :meth:`finish`."""
        tail = tuple(owned.shape[1:])
        bufs = self._recv_buffers(tail)
        reqs = [self.comm.Irecv(bufs[r], source=r, tag=tag) for r in self.recv]
        packed = []
        for r, pos in self.send.items():
            buf = np.ascontiguousarray(owned[pos], dtype=float)
            packed.append(buf)
            reqs.append(self.comm.Isend(buf, dest=r, tag=tag))
            self.bytes_sent += buf.nbytes
        self.exchanges += 1
        return reqs, packed, bufs, local

    def finish(self, handle) -> None:
        """Wait for the exchange and write the received values into the halo slots."""
        reqs, _packed, bufs, local = handle
        self._waitall(reqs)
        for r, pos in self.recv.items():
            local[pos] = bufs[r]

    def exchange(self, owned: np.ndarray, local: np.ndarray, tag: int) -> None:
        self.finish(self.start(owned, local, tag))
