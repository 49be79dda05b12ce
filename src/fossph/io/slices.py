"""Planar slices through a 3D particle field, for pictures: :class:`Plane` and :class:`Slicer`.

A slice is a regular grid on an axis-aligned plane (``x = 0.5``) through the solid. Each grid
point takes the value at it of a weighted least-squares plane through the temperatures of its
:data:`NEIGHBOURS` nearest particles (:func:`linear_fit_weights`: linear in 3D, exact for a linear
field; the weights are found once per plane and reused for every time; the value is kept within
the neighbours' values, which a fit overshoots at corners), and is *masked* -- NaN --
where there is no material: a grid point farther from its nearest particle than that particle's own
spacing to its neighbours is outside the solid (a hole, a notch, the air around a curved body). A
particle lattice puts every point of the solid within about ``0.87 d`` (cubic) of a particle, so the
solid is kept whole while a hole shows, blurred by at most one spacing at its edge. (A Delaunay
tetrahedralisation of the particles near the plane, the obvious alternative, spent seconds locating
the grid points among the slivers of a regular lattice: 3 s for one 122^2 grid in a 41^3 cube.)

Only numpy and scipy: the drawing is :func:`fossph.io.plots.plot_slices_3d`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.spatial

from ..errors import InputError

__all__ = ["Plane", "Slicer", "particle_spacings", "parse_plane", "centre_planes", "linear_fit_weights", "NEIGHBOURS",
           "MAX_GRID"]

AXES = "xyz"
#: the value at a grid point is fitted to this many nearest particles
NEIGHBOURS = 16
#: most grid points along one side of a slice picture
MAX_GRID = 300
#: a grid point is inside the solid when within this factor of its nearest particle's spacing of it
INSIDE_FACTOR = 1.0

_PLANE_RE = re.compile(r"\s*([xyzXYZ])\s*=\s*(\S+)\s*")


@dataclass(frozen=True)
class Plane:
    """The plane ``x[axis] = value`` (axis 0, 1, 2 for x, y, z)."""

    axis: int
    value: float

    @property
    def in_plane(self) -> tuple[int, int]:
        """The two axes that span the plane, in order (x = c: y, z; y = c: x, z; z = c: x, y)."""
        a, b = (i for i in range(3) if i != self.axis)
        return a, b

    @property
    def text(self) -> str:
        return f"{AXES[self.axis]} = {self.value:.4g}"


def parse_plane(text: str, field: str = "--slice") -> Plane:
    """``"x=0.5"`` (or ``y=...``, ``z=...``) as a :class:`Plane`; a one-line error naming ``field``."""
    m = _PLANE_RE.fullmatch(str(text))
    value = None
    if m:
        try:
            value = float(m.group(2))
        except ValueError:
            value = None
    if m is None or value is None or not np.isfinite(value):
        raise InputError(f"{field} {text!r}: expected AXIS=VALUE with AXIS x, y or z, e.g. z=0.5")
    return Plane(AXES.index(m.group(1).lower()), value)


def centre_planes(lower: Sequence[float], upper: Sequence[float]) -> list[Plane]:
    """The three orthogonal planes through the centre of the box ``[lower, upper]``."""
    return [Plane(a, 0.5 * (float(lower[a]) + float(upper[a]))) for a in range(3)]


def particle_spacings(tree: scipy.spatial.cKDTree, x: np.ndarray) -> np.ndarray:
    """(n,) distance of each particle to its nearest *distinct* neighbour (twinned interface
    particles share a position: the zero distance is skipped)."""
    k = min(5, x.shape[0])
    d, _ = tree.query(x, k=k)
    d = np.asarray(d)[:, 1:]
    scale = float(np.ptp(x, axis=0).max()) or 1.0
    d = np.where(d > 1e-9 * scale, d, np.inf)
    s = d.min(axis=1)
    finite = np.isfinite(s)
    if not finite.any():
        raise InputError("slice: the particles are all at one point")
    return np.where(finite, s, float(np.median(s[finite])))


class Slicer:
    """Interpolate fields of the particles ``x`` (n, 3) onto a grid on ``plane``.

    The grid spans the particles' bounding box in the plane's two axes; ``resolution`` is the most grid
    points along its longer side (default: three per particle spacing, at least 60, at most :data:`MAX_GRID`); ``tree`` and ``spacing`` (:func:`particle_spacings`) of ``x``, where the
    caller has them. After construction: ``u``, ``v`` the grid coordinates along :attr:`Plane.in_plane`,
    ``inside`` (nv, nu) where there is material, ``points`` (nv*nu, 3).
    Calling the slicer with a field (n,) gives the (nv, nu) slice, NaN outside the solid.
    """

    def __init__(self, x: Any, plane: Plane, *, resolution: int | None = None,
                 tree: scipy.spatial.cKDTree | None = None, spacing: np.ndarray | None = None):
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] < 4:
            raise InputError(f"slices need (n, 3) particle positions with n >= 4, got shape {x.shape}")
        self.plane = plane
        self.n = x.shape[0]
        tree = scipy.spatial.cKDTree(x) if tree is None else tree
        spacing = particle_spacings(tree, x) if spacing is None else spacing
        a, b = plane.in_plane
        lo, hi = x.min(axis=0), x.max(axis=0)
        if not lo[plane.axis] <= plane.value <= hi[plane.axis]:
            raise InputError(f"slice {plane.text} is outside the particles ({AXES[plane.axis]} from "
                             f"{lo[plane.axis]:.4g} to {hi[plane.axis]:.4g})")
        d = float(np.median(spacing))
        if resolution is None:
            resolution = int(min(MAX_GRID, max(60, np.ceil(3 * max(hi[a] - lo[a], hi[b] - lo[b]) / d) + 1)))
        if resolution < 2:
            raise InputError(f"slice resolution must be >= 2, got {resolution}")
        long = max(hi[a] - lo[a], hi[b] - lo[b])
        nu = max(2, int(round(resolution * (hi[a] - lo[a]) / long)) if long > 0 else 2)
        nv = max(2, int(round(resolution * (hi[b] - lo[b]) / long)) if long > 0 else 2)
        self.u = np.linspace(lo[a], hi[a], nu)
        self.v = np.linspace(lo[b], hi[b], nv)
        U, V = np.meshgrid(self.u, self.v)  # (nv, nu)
        pts = np.empty((U.size, 3))
        pts[:, a], pts[:, b], pts[:, plane.axis] = U.ravel(), V.ravel(), plane.value
        self.points = pts
        dist, near = tree.query(pts)
        self._near = np.asarray(near)
        self.inside = (np.asarray(dist) <= INSIDE_FACTOR * spacing[self._near]).reshape(U.shape)
        # each grid point inside: its nearest particles and their weights in a linear fit, once
        self._rows = np.flatnonzero(self.inside.ravel())
        k = min(NEIGHBOURS, self.n)
        dist, idx = tree.query(pts[self._rows], k=k)
        self._idx = np.asarray(idx).reshape(self._rows.size, k)
        self._weights = linear_fit_weights(x, pts[self._rows], self._idx, np.asarray(dist).reshape(self._rows.size, k))

    def __call__(self, field: Any) -> np.ndarray:
        """The (nv, nu) slice of ``field`` (n,), NaN outside the solid."""
        f = np.asarray(field, dtype=float).reshape(-1)
        if f.size != self.n:
            raise InputError(f"slice: field has {f.size} values for {self.n} particles")
        out = np.full(self.inside.size, np.nan)
        near = f[self._idx]
        # within the neighbours' values: a fit overshoots at corners and edges, never a picture
        out[self._rows] = np.clip(np.einsum("mk,mk->m", near, self._weights), near.min(axis=1), near.max(axis=1))
        return out.reshape(self.inside.shape)


def linear_fit_weights(x: np.ndarray, q: np.ndarray, idx: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """(m, k) weights ``phi`` with ``sum_k phi[j, k] f[idx[j, k]]`` the value at ``q[j]`` of the weighted
    least-squares plane through the values ``f`` of the particles ``idx[j]`` (a moving least-squares
    fit of degree 1: exact for linear fields). The weights ``(1 - (r/R)^2)^2`` fall off with the
    distance ``r`` to ``q[j]``, ``R`` a little beyond the farthest of the ``k``; a neighbourhood
    flat in one direction (a one-particle-thick layer) is fitted in its own plane (pseudo-inverse)."""
    m, k = idx.shape
    R = 1.1 * np.maximum(dist.max(axis=1), 1e-300)[:, None]
    w = (1.0 - (dist / R) ** 2) ** 2
    P = np.concatenate([np.ones((m, k, 1)), (x[idx] - q[:, None, :]) / R[..., None]], axis=2)  # (m, k, 4)
    A = np.einsum("mk,mki,mkj->mij", w, P, P)
    c = np.linalg.pinv(A, rcond=1e-10, hermitian=True)[:, 0, :]  # e_1^T A^-1
    return w * np.einsum("mi,mki->mk", c, P)
