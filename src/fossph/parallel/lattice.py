"""Distributed generation of lattice particles: each rank builds only its owned block and halo.

The tensor lattice of :func:`fossph.geometry.lattice` is described by one coordinate array per
axis (small). Its *index box* is split by recursive bisection of the counts
(:func:`index_partition`: plane cuts, the last one exact to a particle), so every rank owns an
index block (the last cut may leave it a partial plane). Its halo is found inside the block
grown on each axis by the kernel reach
``support * max h + jitter * max spacing`` (in coordinates, so graded axes widen the block by as
many index layers as their spacing needs), then cut down to the particles within
``support * h_ij`` of an owned one, exactly as :func:`fossph.parallel.halo.local_layout` does.
Global ids are the serial lattice's (C order of the index tuple), and the jitter of a particle
depends only on the random seed and its global id (:func:`fossph.geometry.lattice_jitter`), so the
particles, and the results, do not depend on the number of ranks. No rank holds an array of
the global particle count.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..geometry import AXES, lattice_block, local_spacing
from ..particles import Particles, Wall
from .halo import LocalDomain


class Part:
    """One rank's owned index set: the box ``[lo, hi)``, or (``cut`` set) the first ``cut`` (``side``
    0) or the remaining (``side`` 1) particles of the box in C order of the axes ``order``."""

    def __init__(self, lo, hi, order=None, cut=None, side=0):
        self.lo, self.hi = tuple(int(v) for v in lo), tuple(int(v) for v in hi)
        self.order, self.cut, self.side = (tuple(order) if order is not None else None), cut, side

    @property
    def box_count(self) -> int:
        return int(np.prod([h - l for l, h in zip(self.lo, self.hi)]))

    @property
    def count(self) -> int:
        if self.cut is None:
            return self.box_count
        return self.cut if self.side == 0 else self.box_count - self.cut

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """A box ``[lo, hi)`` holding the part."""
        lo, hi = np.array(self.lo), np.array(self.hi)
        if self.cut is not None:
            a = self.order[0]
            plane = self.box_count // (hi[a] - lo[a])
            if self.side == 0:
                hi[a] = lo[a] + -(-self.cut // plane)
            else:
                lo[a] = lo[a] + self.cut // plane
        return lo, hi

    def contains(self, index: np.ndarray) -> np.ndarray:
        """(m,) bool for index tuples (m, dim)."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        inside = np.all((index >= lo) & (index < hi), axis=1)
        if self.cut is None:
            return inside
        ext = hi - lo
        pos = np.zeros(index.shape[0], dtype=np.int64)
        for a in self.order:
            pos = pos * ext[a] + (index[:, a] - lo[a])
        return inside & ((pos < self.cut) if self.side == 0 else (pos >= self.cut))

    def __eq__(self, other) -> bool:
        return isinstance(other, Part) and vars(self) == vars(other)

    def __repr__(self) -> str:
        return f"Part({self.lo}, {self.hi}, {self.order}, {self.cut}, {self.side})"


def index_partition(shape: Sequence[int], nparts: int) -> list[Part]:
    """The owned index set (:class:`Part`) of each of ``nparts`` ranks.

    Recursive bisection of the index box: a part of ``p`` ranks is cut by a plane into parts of
    ``p1`` and ``p - p1`` ranks, the axis, plane and ``p1`` chosen so that the particles per rank
    on both sides are closest to the mean (ties to ``p1`` nearest ``p / 2``, then the longest axis);
    a part of two ranks is cut exactly in half by count
    (a plane plus a partial plane: the first particles in C order with the cut axis first), so
    only the cuts above the last level round to whole planes.
    """
    shape = tuple(int(s) for s in shape)
    n = int(np.prod(shape))
    nparts = int(nparts)
    if nparts < 1:
        raise InputError(f"number of parts must be >= 1, got {nparts}")
    if n < 2 * nparts:
        raise InputError(f"{n} particles cannot be split over {nparts} ranks (at least 2 particles per rank)")
    parts: list = [None] * nparts
    stack = [((0,) * len(shape), shape, 0, nparts)]
    while stack:
        lo, hi, first, p = stack.pop()
        if p == 1:
            parts[first] = Part(lo, hi)
            continue
        ext = [h - l for l, h in zip(lo, hi)]
        count = int(np.prod(ext))
        if p == 2:  # exact halves: cut across the longest axis, the others in decreasing length
            order = sorted(range(len(shape)), key=lambda a: (-ext[a], a))
            parts[first] = Part(lo, hi, order, count // 2, 0)
            parts[first + 1] = Part(lo, hi, order, count // 2, 1)
            continue
        best = None
        for p1 in range(1, p):
            target = count * p1 / p
            for a in range(len(shape)):
                if ext[a] < 2:
                    continue
                plane = count // ext[a]
                k = min(max(int(round(target / plane)), 1), ext[a] - 1)
                # the share of particles per rank furthest from the mean, on either side
                err = max(abs(k * plane / p1 - count / p), abs((count - k * plane) / (p - p1) - count / p))
                key = (round(err, 9), abs(2 * p1 - p), -ext[a], a)
                if best is None or key < best[0]:
                    best = (key, a, k, p1)
        if best is None:
            raise InputError(f"a block of {count} particles cannot be split over {p} ranks")
        _, a, k, p1 = best
        mid = lo[a] + k
        stack.append((lo, hi[:a] + (mid,) + hi[a + 1:], first, p1))
        stack.append((lo[:a] + (mid,) + lo[a + 1:], hi, first + p1, p - p1))
    return parts


def block_counts(parts) -> list[int]:
    return [part.count for part in parts]


def _owner_of(index: np.ndarray, parts) -> np.ndarray:
    """Rank owning each index tuple (m, dim)."""
    owner = np.full(index.shape[0], -1, dtype=np.int64)
    for r, part in enumerate(parts):
        owner[part.contains(index)] = r
    return owner


class LatticePartition:
    """One rank's share of a lattice: owned index block, local (owned + halo) particles, layout.

    ``coords`` the per-axis coordinates, ``smoothing``/``jitter``/``seed`` as in
    :func:`fossph.geometry.lattice`; ``support`` the kernel support radius in units of h.
    Attributes: ``shape``, ``n_global``, ``blocks`` (every rank's owned :class:`Part`), ``lo``/``hi``
    (a box holding this rank's), ``particles`` (the local particles, increasing global id), ``domain`` (a
    :class:`LocalDomain` with empty send lists: :func:`fossph.parallel.halo.connect` fills them).
    """

    def __init__(self, coords: Sequence[np.ndarray], nparts: int, rank: int, support: float,
                 smoothing: float = 1.0, jitter: float = 0.0, seed: int = 0, radius: float | None = None):
        self.coords = [np.asarray(c, dtype=float) for c in coords]
        for a, c in enumerate(self.coords):
            if c.ndim != 1 or c.size < 2 or np.any(np.diff(c) <= 0):
                raise InputError(f"axis {AXES[a]}: coordinates must be a strictly increasing 1D array of >= 2 points")
        if not 0.0 <= jitter < 1.0:
            raise InputError(f"jitter must be in [0, 1), got {jitter!r}")
        self.dim = len(self.coords)
        self.shape = tuple(c.size for c in self.coords)
        self.n_global = int(np.prod(self.shape))
        self.blocks = index_partition(self.shape, nparts)
        self.rank, self.size = int(rank), int(nparts)
        self.part = self.blocks[self.rank]
        self.lo, self.hi = self.part.bounds()
        spacings = [local_spacing(c) for c in self.coords]
        hmax = smoothing * max(float(s.max()) for s in spacings)
        self.support = float(support)
        self.hmax = hmax
        self.dmax = max(float(s.max()) for s in spacings)
        #: ``radius`` set: the halo is every particle within that distance of an owned one (the
        #: reach of a pre-composed operator's rows) instead of the kernel-support rule
        self.radius = None if radius is None else float(radius)
        # a neighbour j of an owned i has |c_a[j] - c_a[i]| < support * h_ij + jitter * max d_a
        ext_lo, ext_hi = [], []
        for a, c in enumerate(self.coords):
            near = self.support * hmax if self.radius is None else self.radius
            reach = (near + jitter * float(spacings[a].max())) * (1 + 1e-9)
            ext_lo.append(int(np.searchsorted(c, c[self.lo[a]] - reach, side="left")))
            ext_hi.append(int(np.searchsorted(c, c[self.hi[a] - 1] + reach, side="right")))
        self.ext_lo, self.ext_hi = np.array(ext_lo), np.array(ext_hi)
        grown = lattice_block(self.coords, ext_lo, ext_hi, smoothing=smoothing, jitter=jitter, seed=seed)
        gid, index = grown["gid"], grown["index"]
        owned_mask = self.part.contains(index)
        in_halo = self._near_owned if radius is None else self._within_radius
        keep = owned_mask | in_halo(grown["x"], grown["h"], owned_mask)
        sel = np.flatnonzero(keep)
        walls = {}
        for name, (members, normal) in grown["walls"].items():
            pos = np.searchsorted(sel, members)
            inside = (pos < sel.size) & (sel[np.minimum(pos, sel.size - 1)] == members)
            walls[name] = _wall(pos[inside], normal[inside], self.dim)
        self.particles = Particles(grown["x"][sel], grown["volume"][sel], grown["spacing"][sel], grown["h"][sel],
                                   walls)
        self.gid = gid[sel]
        owned = np.flatnonzero(owned_mask[sel])
        halo = np.flatnonzero(~owned_mask[sel])
        halo_owner = _owner_of(index[sel][halo], self.blocks)
        recv = {int(r): halo[halo_owner == r] for r in np.unique(halo_owner)}
        self.domain = LocalDomain(self.rank, self.size, self.gid, owned, halo, halo_owner, {}, recv)

    def _near_owned(self, x: np.ndarray, h: np.ndarray, owned_mask: np.ndarray) -> np.ndarray:
        """(m,) bool: not owned and within ``support * h_ij`` of an owned particle (the serial rule)."""
        out = np.zeros(x.shape[0], dtype=bool)
        others = np.flatnonzero(~owned_mask)
        owned = np.flatnonzero(owned_mask)
        if others.size == 0:
            return out
        radius = self.support * float(h.max()) * (1 + 1e-12)
        own_tree = cKDTree(x[owned])
        dist, _ = own_tree.query(x[others], k=1, distance_upper_bound=radius)
        fin = np.isfinite(dist)
        cand = others[fin]
        if h.min() == h.max():
            out[cand[dist[fin] < self.support * h[0]]] = True
            return out
        m = cKDTree(x[cand]).sparse_distance_matrix(own_tree, radius, output_type="ndarray")
        a, b = cand[m["i"]], owned[m["j"]]
        ok = m["v"] < self.support * 0.5 * (h[a] + h[b])
        out[a[ok]] = True
        return out

    def _within_radius(self, x: np.ndarray, h: np.ndarray, owned_mask: np.ndarray) -> np.ndarray:
        """(m,) bool: not owned and within ``radius`` of an owned particle."""
        out = np.zeros(x.shape[0], dtype=bool)
        others = np.flatnonzero(~owned_mask)
        if others.size:
            dist, _ = cKDTree(x[owned_mask]).query(x[others], k=1, distance_upper_bound=self.radius)
            out[others[dist < self.radius]] = True
        return out

    @property
    def counts(self) -> list[int]:
        return block_counts(self.blocks)


def _wall(index, normal, dim):
    return Wall(index, normal if index.size else np.zeros((0, dim)))
