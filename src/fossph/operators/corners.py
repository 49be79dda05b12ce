"""Direct rows at re-entrant flux corners for the two-pass schemes (issue 15; docs/method.md).

A two-pass operator (a gradient applied twice: FO-SSPH, CSPM, FPM, SPH) has near-null odd-even
modes. A re-entrant corner of a flux-type wall forces them at ``O(d^(2/3))`` (the field goes like
``r^(2/3)`` there) and a flux wall does not absorb them, so the field converged at less than first
order near such corners. The rows of the particles within :data:`REACH` local spacings of a
re-entrant flux corner are therefore replaced by the positive (direct-Laplacian) stencils of
:class:`fossph.operators.positive.PositiveConduction`, built for those rows only; elsewhere the
operator is the scheme's own. Without re-entrant flux corners (the paper's flat walls, convex
corners, smooth walls) nothing is built and the model is unchanged.

:func:`corner_conduction` is what :class:`fossph.HeatModel` calls.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..boundary import BoundarySet
from ..material import Conductivity
from ..particles import Particles
from .positive import PositiveConduction, conductivity_shape

#: rows within this many local spacings of a re-entrant flux corner particle take direct stencils
REACH = 4.0
#: a pair of neighbouring wall particles whose normals differ by more than this (degrees), on a
#: wall that turns towards its outward normal, marks a re-entrant corner
TURN = 30.0
#: wall neighbours compared, in local spacings
NEAR = 1.6


def reentrant_flux_corners(particles: Particles, boundaries: BoundarySet, turn: float = TURN) -> np.ndarray:
    """Sorted indices of the flux-type wall particles at a re-entrant corner.

    Particle i (carrying a flux-type condition) is marked when a wall entry ``(x_j, n_j)`` of any
    wall within :data:`NEAR` ``d_i`` has a normal more than ``turn`` degrees from one of i's own,
    and the wall is concave between them (``(x_j - x_i) . n_i`` or ``(x_i - x_j) . n_j`` above
    ``sin(turn / 2) |x_j - x_i|``: one lies outside the other's tangent plane). Convex corners and
    walls curved on the scale of a few spacings are not marked.
    """
    flux = boundaries.flux_particles
    if flux.size == 0:
        return np.zeros(0, dtype=np.int64)
    owner = np.concatenate([w.index for w in particles.walls.values()])
    normal = np.concatenate([w.normal for w in particles.walls.values()])
    x, d = particles.x, particles.spacing
    is_flux = np.zeros(particles.n, dtype=bool)
    is_flux[flux] = True
    # pairs of wall entries (a, b) within NEAR local spacings, a on a flux particle: vectorised
    tree = cKDTree(x[owner])
    pairs = tree.query_pairs(NEAR * float(d[owner].max()), output_type="ndarray")
    if pairs.size == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = np.concatenate([pairs, pairs[:, ::-1]])
    a, b = pairs[:, 0], pairs[:, 1]
    i, j = owner[a], owner[b]
    dx = x[j] - x[i]
    dist = np.linalg.norm(dx, axis=1)
    keep = is_flux[i] & (i != j) & (dist <= NEAR * d[i])
    a, b, dx, dist = a[keep], b[keep], dx[keep], dist[keep]
    na, nb = normal[a], normal[b]
    sin_half = np.sin(np.radians(turn) / 2.0)
    bent = np.einsum("md,md->m", na, nb) < np.cos(np.radians(turn))
    concave = (np.einsum("md,md->m", dx, na) > sin_half * dist) | (-np.einsum("md,md->m", dx, nb) > sin_half * dist)
    return np.unique(owner[a[bent & concave]]).astype(np.int64)


def corner_rows(particles: Particles, boundaries: BoundarySet, free: np.ndarray, reach: float = REACH) -> np.ndarray:
    """Sorted indices of the free particles within ``reach`` local spacings of a re-entrant flux corner."""
    corners = reentrant_flux_corners(particles, boundaries)
    if corners.size == 0:
        return corners
    from scipy.spatial import cKDTree

    dist, near = cKDTree(particles.x[corners]).query(particles.x)
    rows = np.flatnonzero((dist <= reach * particles.spacing[corners][near] * (1 + 1e-9)) & free)
    return rows.astype(np.int64)


class CornerRows:
    """The positive stencils on ``rows`` (see the module docstring), replacing a two-pass
    operator's rows: in a rate (:meth:`replace`), a composed matrix (:meth:`replace_matrix`) and a
    Jacobian (:meth:`replace_jacobian`)."""

    def __init__(self, particles: Particles, boundaries: BoundarySet, conductivity: Conductivity,
                 free: np.ndarray, rows: np.ndarray, **options):
        self.rows = np.asarray(rows, dtype=np.int64)
        self.operator = PositiveConduction(particles, boundaries, conductivity, free, rows=self.rows, **options)
        self.rows = self.operator.rows
        self._mask = np.zeros(particles.n, dtype=bool)
        self._mask[self.rows] = True

    def replace(self, out: np.ndarray, T: np.ndarray, k, t: float, scale=1.0, homogeneous: bool = False) -> None:
        """``out[rows] = scale * div(K grad T)[rows]`` in place (``scale`` a number or (n,))."""
        v = self.operator.apply(T, k, t, homogeneous)[self.rows]
        out[self.rows] = v * (np.asarray(scale)[self.rows] if np.ndim(scale) else scale)

    def _rows_replaced(self, A, B) -> sp.csr_matrix:
        keep = sp.diags((~self._mask).astype(float))
        out = sp.csr_matrix(keep @ sp.csr_matrix(A) + B)
        out.sum_duplicates()
        out.eliminate_zeros()
        out.sort_indices()
        return out

    def replace_matrix(self, L, k, rowscale: np.ndarray, t: float = 0.0) -> sp.csr_matrix:
        """``L`` (n, n) with its rows replaced by ``diag(rowscale) K_direct(k)`` there."""
        scale = np.where(self._mask, np.broadcast_to(rowscale, self._mask.shape), 0.0)
        return self._rows_replaced(L, sp.diags(scale) @ self.operator.matrix(k, t))

    def replace_jacobian(self, J, T: np.ndarray, k, kp, t: float) -> sp.csr_matrix:
        """``J`` (n, n) (of ``div(K grad T)``) with its rows replaced by the direct stencils' derivative."""
        return self._rows_replaced(J, sp.diags(self._mask.astype(float)) @ self.operator.jacobian(T, k, kp, t))


def corner_conduction(particles: Particles, boundaries: BoundarySet, conductivity: Conductivity,
                      free: np.ndarray, reach: float = REACH, **options) -> CornerRows | None:
    """The direct rows of a two-pass model at its re-entrant flux corners, or None where it has none
    (or where the per-axis conductivities have different temperature dependence: the positive
    stencils then take flux walls normal to an axis only, and corner normals are not)."""
    parts = getattr(conductivity, "parts", None)  # several materials: each material's own
    if any(conductivity_shape(c, particles.dim) is None for c in (parts if parts is not None else [conductivity])):
        return None
    rows = corner_rows(particles, boundaries, free, reach)
    return CornerRows(particles, boundaries, conductivity, free, rows, **options) if rows.size else None
