"""Integration triangles of a 2D particle set on any domain: a Delaunay triangulation clipped to it.

EFG needs integration cells that cover the domain, not a mesh of the unknowns (the MLS shape
functions do not see it). For a polygon with holes (:class:`fossph.shapes.Polygon`) the
particles already carry the boundary: its particles and outward normals are the walls. The
cells are the Delaunay triangles of all particles (:class:`scipy.spatial.Delaunay`) that lie
in the domain:

* a triangle with an interior vertex (a particle on no wall) is inside;
* a triangle of three wall particles (a chord triangle along a curved wall, a corner, or one
  spanning a hole or a concave notch) is inside when its centroid ``c`` is behind the nearest
  wall particle ``x_b``: ``(c - x_b) . n_b < 0`` for every outward normal ``n_b`` it carries
  (a corner particle carries one per edge).

The boundary of the kept triangles -- edges in exactly one of them -- is then the chain of
wall particles; each such edge is a wall segment, named by the wall that holds both of its
particles (the one whose normals there agree best with the edge's outward normal where two do).
An edge on no wall means the rule failed (a wall particle missing, a hole narrower than the
spacing) and is refused. The discrete domain is the polygon through the wall particles, so a
curved wall is replaced by its chords (an ``O(d^2)`` change, below the method's error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from ..errors import InputError
from ..particles import Particles


@dataclass(frozen=True)
class Triangulation:
    """Integration triangles ``triangles`` (T, 3) (particle indices, counter-clockwise) and the wall
    segments ``edges`` (B, 2) with their wall names ``names`` (B,), outward unit normals ``normal``
    (B, 2) and local spacings ``spacing`` (B,) (the mean of the particles' spacings)."""

    triangles: np.ndarray
    edges: np.ndarray
    names: np.ndarray
    normal: np.ndarray
    spacing: np.ndarray


def _wall_entries(particles: Particles):
    """Every (particle, wall name, normal) entry of the walls, as parallel arrays."""
    names = list(particles.walls)
    index = [w.index for w in particles.walls.values()]
    if not index:
        raise InputError("EFG on a 2D domain without walls: the triangulation needs the boundary particles")
    which = np.concatenate([np.full(i.size, k) for k, i in enumerate(index)])
    return np.concatenate(index), which, np.vstack([w.normal for w in particles.walls.values()]), names


def _inside(particles: Particles, tri: np.ndarray, on_wall: np.ndarray, entry_p, entry_n) -> np.ndarray:
    """(T,) True for the triangles in the domain (module docstring)."""
    keep = ~on_wall[tri].all(axis=1)
    test = np.flatnonzero(~keep)
    if test.size:
        x = particles.x
        centroid = x[tri[test]].mean(axis=1)
        wall_p = np.unique(entry_p)
        _, near = cKDTree(x[wall_p]).query(centroid)
        nearest = wall_p[near]  # (t,) the nearest wall particle of each centroid
        # the largest (c - x_b) . n_b over the entries of that particle (all must say "behind")
        order = np.argsort(entry_p, kind="stable")
        ep, en = entry_p[order], entry_n[order]
        start = np.searchsorted(ep, nearest, side="left")
        stop = np.searchsorted(ep, nearest, side="right")
        worst = np.full(test.size, -np.inf)
        for k in range(int((stop - start).max())):
            has = start + k < stop
            j = np.where(has, start + k, 0)
            s = np.einsum("td,td->t", centroid - x[nearest], en[j])
            worst = np.where(has, np.maximum(worst, s), worst)
        keep[test] = worst < 0.0
    return keep


def _boundary_edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges (B, 2) used by exactly one triangle, and that triangle's third vertex (B,)."""
    local = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
    e = tri[:, local[:, :2]].reshape(-1, 2)
    opposite = tri[:, local[:, 2]].reshape(-1)
    key = np.sort(e, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = counts[inverse.reshape(-1)] == 1
    return e[once], opposite[once]


def triangulate(particles: Particles) -> Triangulation:
    """The integration triangles and wall segments of a 2D particle set (module docstring)."""
    if particles.dim != 2:
        raise InputError(f"EFG triangulates 2D domains only; this particle set is {particles.dim}D "
                         "(3D domains: boxes, walls xmin ... zmax)")
    x = particles.x
    entry_p, entry_w, entry_n, names = _wall_entries(particles)
    on_wall = np.zeros(particles.n, dtype=bool)
    on_wall[entry_p] = True
    try:
        tri = Delaunay(x).simplices.astype(np.int64)
    except QhullError as err:
        raise InputError(f"EFG: no triangulation of the particles ({str(err).splitlines()[0]})") from None
    tri = tri[_inside(particles, tri, on_wall, entry_p, entry_n)]
    a, b, c = (x[tri[:, k]] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    tri = np.where((cross < 0)[:, None], tri[:, [0, 2, 1]], tri)  # counter-clockwise
    edges, opposite = _boundary_edges(tri)
    tangent = x[edges[:, 1]] - x[edges[:, 0]]
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    flip = np.einsum("bd,bd->b", x[opposite] - x[edges[:, 0]], normal) > 0
    normal[flip] *= -1.0
    # per particle: its wall entries (wall number, normal)
    by_particle: dict[int, list[tuple[int, np.ndarray]]] = {}
    for p, w, n in zip(entry_p.tolist(), entry_w.tolist(), entry_n):
        by_particle.setdefault(p, []).append((w, n))
    wall_of = np.empty(edges.shape[0], dtype=np.int64)
    for k, (i, j) in enumerate(edges.tolist()):
        best, score = -1, -np.inf
        for w, ni in by_particle.get(i, []):
            for v, nj in by_particle.get(j, []):
                if v == w and float(normal[k] @ (ni + nj)) > score:
                    best, score = w, float(normal[k] @ (ni + nj))
        if best < 0:
            raise InputError(f"EFG: the triangulated domain has a boundary edge between particles {i} and {j} "
                             f"at {x[i].tolist()} - {x[j].tolist()} that lies on no wall (walls need their "
                             "particles every spacing; holes wider than a few spacings)")
        wall_of[k] = best
    spacing = 0.5 * (particles.spacing[edges[:, 0]] + particles.spacing[edges[:, 1]])
    return Triangulation(tri, edges, np.array(names, dtype=object)[wall_of], normal, spacing)
