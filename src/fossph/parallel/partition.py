"""Spatial partition of particles by recursive coordinate bisection (RCB), balanced by count.

The particle set is cut along the longest extent of the current part at the position that
splits the count in the ratio of the ranks on each side, recursively, until every rank has a
part. Ties in the coordinate are broken by the global index, so the partition is a
deterministic function of the positions and the number of ranks (a restart on the same number
of ranks gets the same parts back). Every part has ``n / P`` particles to within
``ceil(log2 P)`` particles.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def rcb_partition(x: np.ndarray, nparts: int) -> np.ndarray:
    """Owner rank (n,) of each particle for positions ``x`` (n, dim) split into ``nparts`` parts."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n = x.shape[0]
    nparts = int(nparts)
    if nparts < 1:
        raise InputError(f"number of parts must be >= 1, got {nparts}")
    if n < 2 * nparts:
        raise InputError(f"{n} particles cannot be split over {nparts} ranks (at least 2 particles per rank)")
    owner = np.empty(n, dtype=np.int64)
    stack = [(np.arange(n), 0, nparts)]
    while stack:
        idx, first, p = stack.pop()
        if p == 1:
            owner[idx] = first
            continue
        p1 = p // 2
        sub = x[idx]
        axis = int(np.argmax(sub.max(axis=0) - sub.min(axis=0)))
        order = np.lexsort((idx, sub[:, axis]))  # by coordinate, ties by global index
        k = int(round(idx.size * p1 / p))
        stack.append((idx[order[:k]], first, p1))
        stack.append((idx[order[k:]], first + p1, p - p1))
    return owner


def balance(owner: np.ndarray | None, nparts: int, counts=None) -> dict:
    """Counts per part and the largest deviation from the mean count, relative to the mean
    (from the owner of each particle, or from the ``counts`` per part)."""
    if counts is None:
        assert owner is not None, "balance needs the owner of each particle or the counts"
        counts = np.bincount(owner, minlength=nparts)
    else:
        counts = np.asarray(counts)
    mean = counts.mean()
    return {"counts": counts.tolist(), "mean": float(mean),
            "max_deviation": float(np.max(np.abs(counts - mean)) / mean)}
