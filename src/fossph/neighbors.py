"""Neighbour pairs within the kernel support, found once (particles never move)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .particles import Particles


@dataclass(frozen=True)
class Pairs:
    """Directed neighbour pairs ``(i, j)``, ``i != j``, each unordered pair stored both ways.

    ``dx = x_j - x_i`` has shape ``(m, dim)``; ``r = |dx|``; ``h = (h_i + h_j) / 2``.
    Pairs are sorted by ``i`` then ``j`` (CSR order).
    """

    i: np.ndarray
    j: np.ndarray
    dx: np.ndarray
    r: np.ndarray
    h: np.ndarray

    def count(self, n: int) -> np.ndarray:
        """(n,) number of neighbours of each particle."""
        return np.bincount(self.i, minlength=n)


#: pairs closer to the edge of the support than this (relative) are not neighbours. Every kernel
#: and its derivative vanish at the edge, so such a pair's entries are zero in exact arithmetic
#: (~1e-40 in floating point, at h = 1.0 d on a lattice the pairs at exactly 2 d) and keeping them
#: or not by rounding would scatter the sparsity patterns of otherwise identical rows.
EDGE_RTOL = 1e-8


def find_pairs(particles: Particles, support: float, edge_rtol: float = EDGE_RTOL) -> Pairs:
    """All pairs with ``|x_i - x_j| < support * h_ij * (1 - edge_rtol)`` (KD-tree query, then exact filter)."""
    x, h = particles.x, particles.h
    tree = cKDTree(x)
    half = tree.query_pairs(r=support * h.max() * (1 + 1e-12), output_type="ndarray")
    a, b = half[:, 0], half[:, 1]
    hij = 0.5 * (h[a] + h[b])
    r = np.linalg.norm(x[b] - x[a], axis=1)
    keep = r < support * hij * (1.0 - edge_rtol)
    a, b, hij, r = a[keep], b[keep], hij[keep], r[keep]
    i = np.concatenate([a, b])
    j = np.concatenate([b, a])
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    return Pairs(i=i, j=j, dx=x[j] - x[i], r=np.concatenate([r, r])[order], h=np.concatenate([hij, hij])[order])
