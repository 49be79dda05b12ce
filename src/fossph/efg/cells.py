"""The material of each EFG integration cell, for several materials (:class:`fossph.Materials`).

The Galerkin weak form of ``div(K grad T)`` takes ``K`` at the Gauss points, and with several
materials ``K`` jumps across their interfaces. EFG resolves an interface where it runs along the
edges of the integration cells (box cells on a lattice whose lines the interfaces follow, as
:func:`fossph.materials.regions_from_boxes` makes them; triangles whose edges join interface
particles): each cell holds one material and every Gauss point of it takes that material's
``k(T)``. A cell's material is the majority material of the particles on it (its closed box: the
cell's corners on a lattice, a triangle's vertices) that lie on no interface, ties and empty cells
going to the particle nearest the cell centre; a wall segment takes the material of the cell it
bounds. The MLS shape functions are smooth across the interface, so the field cannot follow the
kink of T there and the order drops below two (measured in docs/method.md, materials and
interfaces).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .quadrature import PointGroups

__all__ = ["cell_materials", "wall_materials", "shared_interface_mask"]


def shared_interface_mask(materials) -> np.ndarray:
    """(n,) bool: the particles on an interface of a :class:`fossph.materials.MaterialMap` (shared or twinned)."""
    mask = np.zeros(materials.material_id.size, dtype=bool)
    for face in materials.interfaces:
        mask[face.face.particles()] = True
    return mask


def cell_materials(x: np.ndarray, material_id: np.ndarray, on_interface: np.ndarray,
                   groups: PointGroups) -> tuple[np.ndarray, np.ndarray]:
    """(G,) the material of each cell (group of Gauss points) and a particle of that material on or
    nearest the cell (whose per-particle conductivity stands for the cell's), see the module docstring."""
    own = np.flatnonzero(~on_interface)
    if own.size == 0:
        own = np.arange(material_id.size)
    tree = cKDTree(x[own])
    centre, lo, hi = groups.centre, groups.lo, groups.hi
    G = centre.shape[0]
    span = np.linalg.norm(hi - lo, axis=1)
    tol = 1e-9 * np.maximum(span, 1e-300)
    dist0, near = tree.query(centre)
    near = own[np.atleast_1d(near)]
    material = material_id[near].copy()
    rep = near.copy()
    lists = tree.query_ball_point(centre, 0.5 * span * (1 + 1e-9) + tol)
    counts = np.fromiter((len(c) for c in lists), dtype=np.int64, count=G)
    if counts.sum() == 0:
        return material, rep
    g = np.repeat(np.arange(G), counts)
    p = own[np.concatenate([np.asarray(c, dtype=np.int64) for c in lists if len(c)])]
    inside = np.all((x[p] >= lo[g] - tol[g, None]) & (x[p] <= hi[g] + tol[g, None]), axis=1)
    g, p = g[inside], p[inside]
    m = material_id[p]
    M = int(material_id.max()) + 1
    votes = np.zeros((G, M), dtype=np.int64)
    np.add.at(votes, (g, m), 1)
    best = votes.max(axis=1)
    winner = np.argmax(votes, axis=1)
    clear = (best > 0) & (np.count_nonzero(votes == best[:, None], axis=1) == 1)
    material[clear] = winner[clear]
    # the representative: the winner's particle nearest the cell centre
    pick = clear[g] & (m == winner[g])
    g, p = g[pick], p[pick]
    d = np.linalg.norm(x[p] - centre[g], axis=1)
    order = np.lexsort((d, g))
    g, p = g[order], p[order]
    first = np.ones(g.size, dtype=bool)
    first[1:] = g[1:] != g[:-1]
    rep[g[first]] = p[first]
    return material, rep


def wall_materials(domain: PointGroups, cell_material: np.ndarray, cell_rep: np.ndarray,
                   wall: PointGroups) -> tuple[np.ndarray, np.ndarray]:
    """(Gb,) the material (and representative particle) of each wall segment: those of the cell it
    bounds (the cell whose centre is nearest to the segment's centre moved half a cell inwards)."""
    if wall.weights.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    assert wall.normal is not None and wall.width is not None  # wall groups carry them
    probe = wall.centre - 0.5 * wall.width[:, None] * wall.normal
    _, cell = cKDTree(domain.centre).query(probe)
    return cell_material[cell], cell_rep[cell]
