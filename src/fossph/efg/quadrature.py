"""Background cells and Gauss points for the EFG integrals (domain and walls).

The domain is the axis-aligned box spanned by the particles (intervals, rectangles, boxes:
the domains of :func:`fossph.geometry.lattice`, jittered or graded). Its background grid has
one cell per lattice interval by default (the distinct particle coordinates of each axis as
cell edges when the particles form a tensor lattice, else ``cells`` equal cells), and each cell
carries ``order^dim`` Gauss-Legendre points. A wall ``xmin`` ... ``zmax`` is a face of the box;
its segments are the faces of the cells on it, each with ``order^(dim-1)`` Gauss points (a
point with weight 1 in 1D).

**Too few points.** MLS shape functions are rational, not polynomial, and their supports do
not align with the cells, so no Gauss rule integrates the weak form exactly: the linear patch
test is passed only up to an integration error, which vanishes as the rule is refined (more
points per axis, or more cells). Measured (``benchmarks/bench_efg.py``, jittered 7 x 7 nodes,
linear field): max error 0.86 / 2.5e-3 / 8.5e-4 / 4.5e-5 with 1 / 2 / 3 / 6 points per axis per
lattice cell, 5e-8 with 8 points on 36 x 36 cells. One point per axis leaves spurious zero-energy
modes (the 41 x 41 plate diverges); in 1D three points lower the L2 order to ~1.8 at 81 nodes.
Defaults: 3 points per axis in 2D/3D, 6 in 1D (4 and 8 for the quadratic basis).

**Other 2D domains** (polygons with holes, :mod:`fossph.shapes`): where a wall is not a face of
the bounding box, the cells are the triangles of :func:`fossph.efg.triangulation.triangulate`,
each with a symmetric Gauss rule exact to degree ``2 order`` (Dunavant, Int. J. Numer. Meth. Eng.
21 (1985) 1129-1148, up to degree 6: 12 points for the default order 3; a collapsed Gauss-Legendre
product rule above), and the walls are the triangulation's boundary edges with ``order``
Gauss-Legendre points each. Measured (``benchmarks/bench_efg_shapes.py``, disc with a hole,
spacings 0.1 / 0.05 / 0.025): the degree-5 rule (7 points) leaves an L2 order of 1.93 and an H1
order of 0.5 (the quadrature error of the stiffness stalls the gradient), degree 6 gives 2.00 and
0.92, degree 8 no better. 3D domains are boxes.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..particles import Particles
from .triangulation import triangulate

AXES = "xyz"


@dataclass
class PointGroups:
    """Gauss points in groups sharing one bounding box: ``lo``/``hi`` (G, dim), ``points`` (G, q, dim),
    ``weights`` (G, q); wall groups also carry ``normal`` (G, dim), ``wall`` (G,) names and ``width``
    (G,), the cell size across the wall that scales the Nitsche penalty."""

    lo: np.ndarray
    hi: np.ndarray
    points: np.ndarray
    weights: np.ndarray
    normal: np.ndarray | None = None
    wall: np.ndarray | None = None
    width: np.ndarray | None = None

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    def select(self, mask: np.ndarray) -> "PointGroups":
        def pick(a):
            return None if a is None else a[mask]

        return PointGroups(self.lo[mask], self.hi[mask], self.points[mask], self.weights[mask],
                           pick(self.normal), pick(self.wall), pick(self.width))


def is_box(particles: Particles) -> bool:
    """Whether every wall is named as a face of the bounding box (``xmin`` ... ``zmax``)."""
    return all(len(name) == 4 and name[0] in AXES[:particles.dim] and name[1:] in ("min", "max")
               for name in particles.walls)


def box_of(particles: Particles, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """The particles' bounding box; checks that every wall is one of its faces."""
    x = particles.x
    lo, hi = x.min(axis=0), x.max(axis=0)
    span = hi - lo
    for name, wall in particles.walls.items():
        if len(name) != 4 or name[0] not in AXES[:particles.dim] or name[1:] not in ("min", "max"):
            raise InputError(f"EFG integrates over box domains (walls xmin ... {AXES[particles.dim - 1]}max); "
                             f"wall {name!r} is not a face of a box")
        a = AXES.index(name[0])
        edge = lo[a] if name.endswith("min") else hi[a]
        if wall.index.size and np.max(np.abs(x[wall.index, a] - edge)) > tol * max(span[a], 1.0):
            raise InputError(f"EFG: wall {name!r} particles do not lie on the face {name[0]} = {edge:g} of the box")
    return lo, hi


def cell_edges(particles: Particles, cells=None) -> list[np.ndarray]:
    """Per-axis cell edges: the lattice coordinates (default) or ``cells`` equal cells per axis."""
    lo, hi = box_of(particles)
    dim = particles.dim
    if cells is not None:
        counts = np.broadcast_to(np.asarray(cells, dtype=np.int64), (dim,))
        if np.any(counts < 1):
            raise InputError(f"EFG background cells per axis must be >= 1, got {cells!r}")
        return [np.linspace(lo[a], hi[a], counts[a] + 1) for a in range(dim)]
    return lattice_edges(lattice_axes(particles.x), particles.n, lo, hi)


def lattice_axes(x: np.ndarray) -> list[np.ndarray]:
    """The distinct coordinates (rounded to 12 decimals) of the points ``x`` (n, dim) per axis: what
    :func:`lattice_edges` reads (the union of several sets' axes is that of their union)."""
    return [np.unique(np.round(x[:, a], 12)) for a in range(x.shape[1])]


def lattice_edges(axes: list[np.ndarray], n: int, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The default cell edges of ``n`` particles in the box ``[lo, hi]`` whose distinct coordinates per
    axis are ``axes`` (:func:`lattice_axes`): those coordinates on a tensor lattice, else equal cells at
    the mean spacing (a jittered interior)."""
    dim = len(axes)
    if int(np.prod([c.size for c in axes])) == n:
        return [np.asarray(c, dtype=float) for c in axes]
    per = max(1, int(round(n ** (1.0 / dim))) - 1)
    return [np.linspace(lo[a], hi[a], per + 1) for a in range(dim)]


def box_groups(edges: list[np.ndarray], order: int, walls) -> tuple[PointGroups, PointGroups]:
    """The domain and wall Gauss points of the box cells with ``edges`` (walls named in ``walls``)."""
    return domain_points(edges, order), wall_points(edges, order, list(walls))


def touching(groups: PointGroups, nodes: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(G,) bool: the groups whose box meets the support (radius ``radius``, (m,)) of one of ``nodes``
    (m, dim), the test by which :func:`fossph.efg.mls.group_neighbours` lists a node for a group."""
    G = groups.lo.shape[0]
    if G == 0 or nodes.shape[0] == 0:
        return np.zeros(G, dtype=bool)
    from scipy.spatial import cKDTree

    half = 0.5 * np.linalg.norm(groups.hi - groups.lo, axis=1)
    lists = cKDTree(nodes).query_ball_point(groups.centre, half + radius.max())
    counts = np.fromiter((len(c) for c in lists), dtype=np.int64, count=G)
    g = np.repeat(np.arange(G), counts)
    i = np.fromiter((j for c in lists for j in c), dtype=np.int64, count=int(counts.sum()))
    gap = np.maximum(groups.lo[g] - nodes[i], 0.0) + np.maximum(nodes[i] - groups.hi[g], 0.0)
    hit = np.einsum("pd,pd->p", gap, gap) < radius[i] ** 2
    return np.bincount(g[hit], minlength=G) > 0


def _tensor_rule(order: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points on [0, 1]^k (q, k) and weights (q,)."""
    if k == 0:
        return np.zeros((1, 0)), np.ones(1)
    t, w = np.polynomial.legendre.leggauss(order)
    t, w = 0.5 * (t + 1.0), 0.5 * w
    grids = np.meshgrid(*([t] * k), indexing="ij")
    wgrid = np.meshgrid(*([w] * k), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1), np.prod([g.ravel() for g in wgrid], axis=0)


def domain_points(edges: list[np.ndarray], order: int) -> PointGroups:
    """Gauss points of every background cell."""
    if int(order) != order or order < 1:
        raise InputError(f"EFG quadrature order must be a positive integer, got {order!r}")
    dim = len(edges)
    lows = np.meshgrid(*[e[:-1] for e in edges], indexing="ij")
    highs = np.meshgrid(*[e[1:] for e in edges], indexing="ij")
    lo = np.stack([v.ravel() for v in lows], axis=1)
    hi = np.stack([v.ravel() for v in highs], axis=1)
    ref, w = _tensor_rule(int(order), dim)
    size = hi - lo
    points = lo[:, None, :] + ref[None] * size[:, None, :]
    weights = w[None, :] * np.prod(size, axis=1)[:, None]
    return PointGroups(lo, hi, points, weights)


def wall_points(edges: list[np.ndarray], order: int, walls) -> PointGroups:
    """Gauss points on the faces named in ``walls`` (each segment one group)."""
    dim = len(edges)
    parts = []
    for name in walls:
        a = AXES.index(name[0])
        value = edges[a][0] if name.endswith("min") else edges[a][-1]
        others = [b for b in range(dim) if b != a]
        ref, w = _tensor_rule(int(order), dim - 1)
        if others:
            lows = np.meshgrid(*[edges[b][:-1] for b in others], indexing="ij")
            highs = np.meshgrid(*[edges[b][1:] for b in others], indexing="ij")
            olo = np.stack([v.ravel() for v in lows], axis=1)
            ohi = np.stack([v.ravel() for v in highs], axis=1)
        else:
            olo = ohi = np.zeros((1, 0))
        G = olo.shape[0]
        lo = np.empty((G, dim))
        hi = np.empty((G, dim))
        lo[:, a] = hi[:, a] = value
        lo[:, others] = olo
        hi[:, others] = ohi
        size = ohi - olo
        pts = np.empty((G, ref.shape[0], dim))
        pts[:, :, a] = value
        pts[:, :, others] = olo[:, None, :] + ref[None] * size[:, None, :]
        weights = w[None, :] * np.prod(size, axis=1)[:, None]
        normal = np.zeros((G, dim))
        normal[:, a] = -1.0 if name.endswith("min") else 1.0
        width = np.full(G, np.diff(edges[a])[0 if name.endswith("min") else -1])
        parts.append(PointGroups(lo, hi, pts, weights, normal, np.full(G, name, dtype=object), width))
    if not parts:
        return PointGroups(np.zeros((0, dim)), np.zeros((0, dim)), np.zeros((0, 1, dim)), np.zeros((0, 1)),
                           np.zeros((0, dim)), np.zeros(0, dtype=object), np.zeros(0))
    def cat(key):
        return np.concatenate([getattr(p, key) for p in parts])

    return PointGroups(cat("lo"), cat("hi"), cat("points"), cat("weights"), cat("normal"), cat("wall"),
                       cat("width"))


# symmetric triangle rules (Dunavant 1985): (barycentric orbit generators, weights summing to 1) per degree
_ORBITS = {
    1: [((1 / 3, 1 / 3, 1 / 3), 1.0)],
    2: [((2 / 3, 1 / 6, 1 / 6), 1 / 3)],
    4: [((0.108103018168070, 0.445948490915965, 0.445948490915965), 0.223381589678011),
        ((0.816847572980459, 0.091576213509771, 0.091576213509771), 0.109951743655322)],
    5: [((1 / 3, 1 / 3, 1 / 3), 0.225),
        ((0.059715871789770, 0.470142064105115, 0.470142064105115), 0.132394152788506),
        ((0.797426985353087, 0.101286507323456, 0.101286507323456), 0.125939180544827)],
    6: [((0.501426509658179, 0.249286745170910, 0.249286745170910), 0.116786275726379),
        ((0.873821971016996, 0.063089014491502, 0.063089014491502), 0.050844906370207),
        ((0.053145049844817, 0.310352451033784, 0.636502499121399), 0.082851075618374)],
}


def triangle_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric points (q, 3) and weights (q,) (summing to 1) exact for polynomials of ``degree``."""
    if int(degree) != degree or degree < 1:
        raise InputError(f"EFG triangle rule degree must be a positive integer, got {degree!r}")
    degree = int(degree)
    if degree <= 6:
        bary: list[tuple[float, ...]] = []
        weights: list[float] = []
        for point, weight in _ORBITS[min(d for d in _ORBITS if d >= degree)]:
            orbit = {tuple(point[i] for i in perm) for perm in itertools.permutations(range(3))}
            bary += sorted(orbit)
            weights += [weight] * len(orbit)  # the weight of each point of the orbit
        return np.array(bary), np.array(weights) / np.sum(weights)
    # collapsed product: x = u, y = (1 - u) v on the unit triangle, the Jacobian (1 - u) adds one degree
    m = (degree + 3) // 2
    t, w = np.polynomial.legendre.leggauss(m)
    t, w = 0.5 * (t + 1.0), 0.5 * w
    u, v = (g.ravel() for g in np.meshgrid(t, t, indexing="ij"))
    wt = np.outer(w, w).ravel() * (1.0 - u) * 2.0  # the unit triangle's area is 1/2
    y, x = (1.0 - u) * v, u
    return np.column_stack([1.0 - x - y, x, y]), wt


def triangle_points(x: np.ndarray, triangles: np.ndarray, order: int) -> PointGroups:
    """Gauss points of the triangles (T, 3) of nodes ``x`` (n, 2), exact to degree ``2 order``."""
    if int(order) != order or order < 1:
        raise InputError(f"EFG quadrature order must be a positive integer, got {order!r}")
    bary, w = triangle_rule(2 * int(order))
    corners = x[triangles]  # (T, 3, 2)
    points = np.einsum("qk,tkd->tqd", bary, corners)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    return PointGroups(corners.min(axis=1), corners.max(axis=1), points, w[None, :] * area[:, None])


def segment_points(x: np.ndarray, edges: np.ndarray, order: int, normal: np.ndarray, names: np.ndarray,
                   width: np.ndarray) -> PointGroups:
    """Gauss-Legendre points (``order`` per segment) of the wall segments ``edges`` (B, 2) of nodes ``x``."""
    t, w = _tensor_rule(int(order), 1)
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    points = a[:, None, :] + t[None, :, :] * (b - a)[:, None, :]
    length = np.linalg.norm(b - a, axis=1)
    return PointGroups(np.minimum(a, b), np.maximum(a, b), points, w[None, :] * length[:, None], normal, names,
                       width)


def integration_points(particles: Particles, order: int, cells=None) -> tuple[PointGroups, PointGroups]:
    """The domain and wall Gauss points of a particle set: tensor cells on boxes (``cells`` per axis or the
    lattice), the triangles of :func:`fossph.efg.triangulation.triangulate` on other 2D domains."""
    if is_box(particles):
        return box_groups(cell_edges(particles, cells), order, particles.walls)
    if cells is not None:
        raise InputError(f"EFG background cells (cells = {cells!r}) apply to box domains; this domain is "
                         "triangulated from its particles")
    mesh = triangulate(particles)
    return (triangle_points(particles.x, mesh.triangles, order),
            segment_points(particles.x, mesh.edges, order, mesh.normal, mesh.names, mesh.spacing))
