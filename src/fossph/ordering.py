"""Particle orderings for memory locality: Morton (Z) and Hilbert space-filling curves.

Neighbour pairs of particles that are close in space should be close in memory, so
that the sparse operators read the temperature field from cache. The lattice
generators of :mod:`fossph.geometry` already give lexicographic order, which is local
(and keeps rows of equal stencil consecutive, which :mod:`fossph.stepping.compiled` exploits);
particles from elsewhere (meshers, point clouds, shuffled input) can be sorted with::

    perm = fossph.ordering.hilbert_order(p.x)
    p_sorted = fossph.ordering.reorder(p, perm)      # T_sorted = T[perm]

:func:`locality` measures the mean index distance of neighbour pairs.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .particles import Particles, Wall

CURVES = ("hilbert", "morton")


def _quantise(x: np.ndarray, bits: int) -> np.ndarray:
    """Coordinates (n, dim) to integers in [0, 2^bits) per axis (common scale, aspect kept)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] not in (1, 2, 3):
        raise InputError(f"positions must have shape (n, dim) with dim 1-3, got {x.shape}")
    lo = x.min(axis=0)
    span = float((x.max(axis=0) - lo).max())
    span = span if span > 0 else 1.0
    q = np.floor((x - lo) / span * (2 ** bits - 1) + 0.5)
    return q.astype(np.uint64)


def _bits_for(dim: int) -> int:
    return {1: 62, 2: 31, 3: 21}[dim]


def morton_key(x: np.ndarray) -> np.ndarray:
    """(n,) uint64 Morton (Z-order) keys: the bits of the quantised coordinates interleaved."""
    dim = np.asarray(x).shape[1]
    bits = _bits_for(dim)
    q = _quantise(x, bits)
    key = np.zeros(q.shape[0], dtype=np.uint64)
    for b in range(bits):
        for a in range(dim):
            bit = (q[:, a] >> np.uint64(b)) & np.uint64(1)
            key |= bit << np.uint64(b * dim + a)
    return key


def hilbert_key(x: np.ndarray) -> np.ndarray:
    """(n,) uint64 Hilbert keys (Skilling's transpose algorithm, AIP Conf. Proc. 707, 2004)."""
    dim = np.asarray(x).shape[1]
    if dim == 1:
        return _quantise(x, 62)[:, 0]
    bits = _bits_for(dim)
    X = [c.copy() for c in _quantise(x, bits).T]
    one = np.uint64(1)
    M = one << np.uint64(bits - 1)
    # inverse undo excess work
    Q = M
    while Q > one:
        P = Q - one
        for i in range(dim):
            hit = (X[i] & Q) != 0
            X[0] = np.where(hit, X[0] ^ P, X[0])
            t = np.where(hit, np.uint64(0), (X[0] ^ X[i]) & P)
            X[0] ^= t
            X[i] ^= t
        Q >>= one
    # Gray encode
    for i in range(1, dim):
        X[i] ^= X[i - 1]
    t = np.zeros_like(X[0])
    Q = M
    while Q > one:
        t = np.where((X[dim - 1] & Q) != 0, t ^ (Q - one), t)
        Q >>= one
    for i in range(dim):
        X[i] ^= t
    # interleave the transposed bits: most significant first
    key = np.zeros_like(X[0])
    for b in range(bits - 1, -1, -1):
        for i in range(dim):
            key = (key << one) | ((X[i] >> np.uint64(b)) & one)
    return key


def hilbert_order(x: np.ndarray) -> np.ndarray:
    """Permutation (n,) sorting positions (n, dim) along a Hilbert curve (stable for ties)."""
    return np.argsort(hilbert_key(x), kind="stable")


def morton_order(x: np.ndarray) -> np.ndarray:
    """Permutation (n,) sorting positions (n, dim) along a Morton (Z-order) curve."""
    return np.argsort(morton_key(x), kind="stable")


def space_filling_order(x: np.ndarray, curve: str = "hilbert") -> np.ndarray:
    """The permutation of :func:`hilbert_order` or :func:`morton_order`."""
    if curve not in CURVES:
        raise InputError(f"curve: unknown curve {curve!r}; choose one of {', '.join(CURVES)}")
    return hilbert_order(x) if curve == "hilbert" else morton_order(x)


def reorder(particles: Particles, perm: np.ndarray) -> Particles:
    """Particles renumbered so that new particle ``k`` is old particle ``perm[k]``.

    Walls, regions and interfaces keep their members (renumbered). A field ``T`` of the old set becomes ``T[perm]``;
    back with ``T_old = T_new[inverse]``, ``inverse = np.argsort(perm)``.
    """
    perm = np.asarray(perm, dtype=np.int64)
    n = particles.n
    if perm.shape != (n,) or not np.array_equal(np.sort(perm), np.arange(n)):
        raise InputError(f"perm must be a permutation of 0..{n - 1}")
    inverse = np.empty(n, dtype=np.int64)
    inverse[perm] = np.arange(n)
    walls = {}
    for name, w in particles.walls.items():
        new = inverse[w.index]
        order = np.argsort(new, kind="stable")
        walls[name] = Wall(new[order], w.normal[order])
    regions = {name: inverse[idx] for name, idx in particles.regions.items()}
    interfaces = {name: face.permuted(inverse) for name, face in particles.interfaces.items()}
    return Particles(particles.x[perm], particles.volume[perm], particles.spacing[perm], particles.h[perm], walls,
                     regions, interfaces)


def locality(i: np.ndarray, j: np.ndarray) -> float:
    """Mean index distance ``|i - j|`` over neighbour pairs (e.g. ``model.gradient.pairs``)."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    return float(np.mean(np.abs(i - j))) if i.size else 0.0
