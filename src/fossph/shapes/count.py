"""How many particles :func:`fossph.shapes.generate` will make, found from the geometry alone.

A case can ask for more particles than the machine holds; the count must be known before any
is generated (a polygon at 1.6e7 particles takes ~20 s to fill, then the set-up runs out of
memory). :func:`expected_size` gives it from the domain's area or volume and the spacing:

* a uniform spacing ``d`` on a lattice of cell volume ``c d^dim`` (:data:`CELL`) gives
  ``measure / (c d^dim) + boundary / (2 d^(dim-1))`` particles (the boundary layer at spacing ``d``
  adds half a layer to the cells of the measure, as in Pick's theorem), and ``box / (c d^dim)``
  candidate points are drawn over the bounding box before clipping (generation's own peak; a thin
  domain draws many more than it keeps);
* a size function ``d(x)``, sampled over the domain, gives ``measure * mean(1 / (c d^dim))`` with
  the hexagonal cell (graded interiors are drawn at that density, then relaxed) and the boundary's
  half layer at the mean spacing, and the candidates of a fine lattice at half the smallest spacing;
* an assembly's interfaces of length ``L`` add ``(1 - 1 / c) L / d^(dim-1)``: their row of particles
  at spacing ``d`` replaces the interior points within ``d / 2`` either side (none on the square
  lattice, where ``c = 1``).

:func:`lattice_neighbours` counts the points of a lattice within a radius (the neighbours an
operator row holds): the hexagonal lattices hold more than the square ones at one spacing
(19 against 13 within 2 d in 2D). The memory those counts need is :mod:`fossph.app.budget`'s.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .assembly import Assembly
from .polygon import Polygon
from .solid import Extrusion

__all__ = ["CELL", "SizeEstimate", "boundary_measure", "domain_measure", "expected_size", "lattice_neighbours"]

#: cell volume of each lattice in units of d^dim
CELL = {(2, "square"): 1.0, (2, "hexagonal"): math.sqrt(3.0) / 2.0,
        (3, "cubic"): 1.0, (3, "hexagonal"): 1.0 / math.sqrt(2.0)}

#: primitive vectors (rows) and basis of each lattice at nearest spacing 1: the hexagonal ones are
#: the triangular lattice (2D) and hexagonal close packing (3D, two sites per cell)
_LATTICES = {
    (2, "square"): (np.eye(2), np.zeros((1, 2))),
    (3, "cubic"): (np.eye(3), np.zeros((1, 3))),
    (2, "hexagonal"): (np.array([[1.0, 0.0], [0.5, math.sqrt(3.0) / 2.0]]), np.zeros((1, 2))),
    (3, "hexagonal"): (np.array([[1.0, 0.0, 0.0], [0.5, math.sqrt(3.0) / 2.0, 0.0], [0.0, 0.0, 2.0 * math.sqrt(2.0 / 3.0)]]),
                       np.array([[0.0, 0.0, 0.0], [0.5, 0.5 / math.sqrt(3.0), math.sqrt(2.0 / 3.0)]])),
}

#: above this radius (in spacings) the neighbours are counted by the ball's volume over the cell
_EXACT_RADIUS = {2: 60.0, 3: 10.0}


def domain_measure(domain) -> float:
    """Area (2D) or volume (3D) of a domain (of an assembly: the sum over its regions)."""
    return float(domain.area if isinstance(domain, (Polygon, Assembly)) else domain.volume)


def boundary_measure(domain) -> float:
    """Length (2D) or area (3D) of a domain's boundary (of an assembly: its walls, the outline of the
    union; with the clearance rule an interface's particles replace the interior ones they displace,
    so interfaces add none)."""
    if isinstance(domain, Assembly):
        return domain.outline_measure
    if isinstance(domain, Polygon):
        return float(domain.geometry.length)
    if isinstance(domain, Extrusion):
        return 2.0 * domain.polygon.area + float(domain.polygon.geometry.length) * (domain.z1 - domain.z0)
    return float(np.sum(domain.areas))


def lattice_neighbours(radius: float, dim: int, lattice: str = "square") -> float:
    """Points of ``lattice`` (nearest spacing 1) within ``radius`` of one of its sites, itself included
    (of the site at the origin; in the hexagonal close packing every site sees the same)."""
    r = float(radius)
    if r >= _EXACT_RADIUS[dim]:
        return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1) * r**dim / CELL[(dim, lattice)]
    vectors, basis = _LATTICES[(dim, lattice)]
    # a point within r has coefficients |k_a| <= r / (the cell's height along a) <= 2 r
    reach = int(math.ceil(2.0 * r)) + 1
    k = np.array(list(itertools.product(range(-reach, reach + 1), repeat=dim)), dtype=float)
    points = (k @ vectors)[:, None, :] + basis[None, :, :]
    dist = np.linalg.norm(points.reshape(-1, dim), axis=1)
    return float(np.count_nonzero(dist <= r * (1 + 1e-12)))


@dataclass(frozen=True)
class SizeEstimate:
    """What generating particles in a domain will make: ``particles``; ``candidates``, the points
    drawn before clipping to the domain; ``lattice``, whose neighbour counts the set has; ``text``,
    the domain in words (for messages)."""

    particles: float
    candidates: float
    dim: int
    lattice: str
    text: str


def expected_size(domain, spacing: float | np.ndarray, lattice: str) -> SizeEstimate:
    """The size of ``generate(domain, spacing, lattice=lattice)`` before generating.

    ``spacing`` is the uniform spacing ``d``, or samples of a size function ``d(x)`` spread over
    the domain (an array: the set is graded).
    """
    dim = domain.dim
    if hasattr(domain, "n_nodes"):  # a mesh whose nodes are the particles (a GmshMesh of shapes.meshfile)
        n = float(domain.n_nodes)
        return SizeEstimate(n, n, dim, "hexagonal", f"mesh {domain.path.name} of {n:.0f} nodes")
    measure, boundary = domain_measure(domain), boundary_measure(domain)
    lo, hi = (np.asarray(b, dtype=float) for b in domain.bounds)
    kind = type(domain).__name__.lower()
    what = f"{kind} of {'area' if dim == 2 else 'volume'} {measure:.4g}"
    d = np.atleast_1d(np.asarray(spacing, dtype=float))
    shared = domain.interface_length if isinstance(domain, Assembly) else 0.0
    if isinstance(domain, Assembly) and domain.layers is not None:
        shared = 0.0  # stacked along z: the levels are z-spaced at d either way
    if d.size == 1:
        d0 = float(d[0])
        if isinstance(domain, Extrusion) or (isinstance(domain, Assembly) and dim == 3):
            # boxes too: the 2D cap's set, stacked at z spacing d
            cell2 = CELL[(2, "square" if lattice == "cubic" else "hexagonal")]
            particles = measure / (cell2 * d0**3) + (0.5 * boundary + (1.0 - 1.0 / cell2) * shared) / d0**2
            candidates = float(np.prod(hi[:2] - lo[:2])) / (cell2 * d0**2)
        else:
            cell = CELL[(dim, lattice)]
            particles = (measure / (cell * d0**dim) + 0.5 * boundary / d0 ** (dim - 1)
                         + (1.0 - 1.0 / cell) * shared / d0 ** (dim - 1))
            candidates = float(np.prod(hi - lo)) / (cell * d0**dim)
        return SizeEstimate(particles, candidates, dim, lattice, f"{what} at spacing {d0:.4g} ({lattice} lattice)")
    cell = CELL[(dim, "hexagonal")]
    fine = 0.5 * float(d.min())
    candidates = float(np.prod((hi - lo) / fine + 1))
    particles = (measure * float(np.mean(1.0 / (cell * d**dim)))
                 + (0.5 * boundary + (1.0 - 1.0 / cell) * shared) / float(np.mean(d)) ** (dim - 1))
    return SizeEstimate(particles, candidates, dim, "hexagonal",
                        f"{what} at spacings {float(d.min()):.4g} to {float(d.max()):.4g} (graded)")
