"""Particle generators for intervals, rectangles and boxes (uniform, graded, jittered).

Particles sit on a tensor lattice whose outermost layers lie on the walls.
Walls are named ``xmin, xmax, ymin, ymax, zmin, zmax``; corner particles
belong to every wall they touch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .errors import InputError
from .kernels import get_kernel
from .neighbors import find_pairs
from .particles import Particles, Wall

AXES = "xyz"
Grading = Callable[[np.ndarray], np.ndarray]


def axis_coordinates(n: int, lower: float, upper: float, grading: Grading | None = None) -> np.ndarray:
    """``n`` coordinates from ``lower`` to ``upper``.

    ``grading`` maps the unit interval onto itself, strictly increasing, with
    ``g(0) = 0`` and ``g(1) = 1``; it is applied to ``linspace(0, 1, n)``.
    """
    if int(n) != n or n < 2:
        raise InputError(f"particles per axis must be an integer >= 2, got {n!r}")
    if not (np.isfinite(lower) and np.isfinite(upper) and upper > lower):
        raise InputError(f"axis bounds must be finite with upper > lower, got [{lower}, {upper}]")
    s = np.linspace(0.0, 1.0, int(n))
    if grading is not None:
        g = np.asarray(grading(s), dtype=float)
        if g.shape != s.shape or not np.all(np.isfinite(g)):
            raise InputError("grading must return finite values of the same shape as its input")
        if abs(g[0]) > 1e-12 or abs(g[-1] - 1.0) > 1e-12 or np.any(np.diff(g) <= 0):
            raise InputError("grading must map [0, 1] onto [0, 1] strictly increasingly (g(0)=0, g(1)=1)")
        s = g
    return lower + (upper - lower) * s


def local_spacing(c: np.ndarray) -> np.ndarray:
    """Per-point spacing of sorted 1D coordinates: centred inside, one-sided at the ends."""
    d = np.empty_like(c)
    d[1:-1] = 0.5 * (c[2:] - c[:-2])
    d[0] = c[1] - c[0]
    d[-1] = c[-1] - c[-2]
    return d


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix64(z: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser (uint64 in, uint64 out; wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def lattice_jitter(seed: int, gid: np.ndarray, dim: int) -> np.ndarray:
    """(m, dim) uniform numbers in [-0.5, 0.5) that depend only on ``seed`` and the global ids.

    A counter-based generator (splitmix64 of the random seed's stream at counter ``gid * dim + axis``):
    any subset of a lattice gets the values the whole lattice would, so a lattice generated in
    parts (one per MPI rank) equals the serial one whatever the number of parts.
    """
    gid = np.asarray(gid, dtype=np.uint64)
    with np.errstate(over="ignore"):
        key = _mix64(np.array([int(seed) % 2**64], dtype=np.uint64))[0]
        counter = gid[:, None] * np.uint64(dim) + np.arange(dim, dtype=np.uint64)[None, :]
        bits = _mix64(key + (counter + np.uint64(1)) * _GOLDEN)
    return (bits >> np.uint64(11)).astype(np.float64) * 2.0 ** -53 - 0.5


def _check_coords(coords) -> list[np.ndarray]:
    coords = [np.asarray(c, dtype=float) for c in coords]
    dim = len(coords)
    if dim not in (1, 2, 3):
        raise InputError(f"a lattice needs 1 to 3 axes, got {dim}")
    for a, c in enumerate(coords):
        if c.ndim != 1 or c.size < 2 or np.any(np.diff(c) <= 0):
            raise InputError(f"axis {AXES[a]}: coordinates must be a strictly increasing 1D array of >= 2 points")
    return coords


def lattice_block(coords: Sequence[np.ndarray], lo: Sequence[int], hi: Sequence[int], smoothing: float = 1.0,
                  jitter: float = 0.0, seed: int = 0) -> dict:
    """The particles of the index block ``[lo, hi)`` of the lattice of ``coords``, as arrays.

    Returns a dict with ``gid`` (m,) global ids (the numbering of :func:`lattice`, increasing),
    ``index`` (m, dim) index tuples, ``x``, ``volume``, ``spacing``, ``h`` and ``walls``
    (name -> (positions in the block, normals)). Only the block is built.
    """
    dim = len(coords)
    shape = tuple(c.size for c in coords)
    lo = [int(v) for v in lo]
    hi = [int(v) for v in hi]
    ranges = [np.arange(lo[a], hi[a]) for a in range(dim)]
    ids = np.meshgrid(*ranges, indexing="ij")
    index = np.stack([i.ravel() for i in ids], axis=1).astype(np.int64)
    del ids
    gid = np.ravel_multi_index(tuple(index.T), shape).astype(np.int64)
    x = np.stack([coords[a][index[:, a]] for a in range(dim)], axis=1)
    d_axis = np.stack([local_spacing(coords[a])[index[:, a]] for a in range(dim)], axis=1)
    walls: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    on_wall = np.zeros(x.shape[0], dtype=bool)
    for a, c in enumerate(coords):
        for side, k, sign in (("min", 0, -1.0), ("max", c.size - 1, 1.0)):
            members = np.flatnonzero(index[:, a] == k)
            normal = np.zeros((members.size, dim))
            normal[:, a] = sign
            walls[f"{AXES[a]}{side}"] = (members, normal)
            on_wall[members] = True
    if jitter > 0:
        shift = lattice_jitter(seed, gid, dim) * jitter * d_axis
        x = x + np.where(on_wall[:, None], 0.0, shift)
    spacing = d_axis.max(axis=1)
    return {"gid": gid, "index": index, "x": x, "volume": d_axis.prod(axis=1), "spacing": spacing,
            "h": smoothing * spacing, "walls": walls}


def lattice(
    coords: Sequence[np.ndarray],
    smoothing: float = 1.0,
    jitter: float = 0.0,
    seed: int | None = None,
) -> Particles:
    """Tensor-product particles from per-axis coordinate arrays.

    Parameters
    ----------
    coords : one increasing coordinate array per axis (1 to 3 axes).
    smoothing : ``h_i = smoothing * d_i`` with ``d_i`` the largest per-axis local spacing.
    jitter : interior particles are moved by up to ``jitter * d_i^a / 2`` along each
        axis (uniform random, reproducible with ``seed``: the shift of a particle depends only
        on the random seed and its index, see :func:`lattice_jitter`); walls stay in place.

    The volume of a particle is the product of its per-axis local spacings. Particles are
    numbered in C order of their index tuple (the last axis fastest).
    """
    coords = _check_coords(coords)
    if not 0.0 <= jitter < 1.0:
        raise InputError(f"jitter must be in [0, 1), got {jitter!r}")
    if seed is None:
        seed = int(np.random.default_rng().integers(2**63))
    b = lattice_block(coords, [0] * len(coords), [c.size for c in coords], smoothing, jitter, seed)
    walls = {name: Wall(members, normal) for name, (members, normal) in b["walls"].items()}
    return Particles(x=b["x"], volume=b["volume"], spacing=b["spacing"], h=b["h"], walls=walls)


def _per_axis(value, dim: int, name: str):
    if isinstance(value, (list, tuple)):
        if len(value) != dim:
            raise InputError(f"{name} needs {dim} entries, got {len(value)}")
        return list(value)
    return [value] * dim


def block(
    n: int | Sequence[int],
    lower: float | Sequence[float] = 0.0,
    upper: float | Sequence[float] = 1.0,
    dim: int | None = None,
    smoothing: float = 1.0,
    grading: Grading | Sequence[Grading | None] | None = None,
    jitter: float = 0.0,
    seed: int | None = None,
) -> Particles:
    """Particles on an axis-aligned block ``[lower, upper]`` in 1-3 dimensions.

    ``n`` is the number of particles per axis (a scalar with ``dim``, or one per
    axis); ``lower``/``upper``/``grading`` are scalars or one per axis.
    """
    if dim is None:
        dim = len(n) if isinstance(n, (list, tuple)) else 1
    ns = _per_axis(n, dim, "n")
    lo = _per_axis(lower, dim, "lower")
    hi = _per_axis(upper, dim, "upper")
    gr = _per_axis(grading, dim, "grading") if not callable(grading) else [grading] * dim
    coords = [axis_coordinates(ns[a], lo[a], hi[a], gr[a]) for a in range(dim)]
    return lattice(coords, smoothing=smoothing, jitter=jitter, seed=seed)


def interval(n: int, lower: float = 0.0, upper: float = 1.0, **kw) -> Particles:
    """Particles on ``[lower, upper]``; walls ``xmin`` and ``xmax``. See :func:`block`."""
    return block(n, lower, upper, dim=1, **kw)


def rectangle(n, lower=(0.0, 0.0), upper=(1.0, 1.0), **kw) -> Particles:
    """Particles on a rectangle; ``n`` an int (same on both axes) or a pair. See :func:`block`."""
    return block(n, lower, upper, dim=2, **kw)


def box(n, lower=(0.0, 0.0, 0.0), upper=(1.0, 1.0, 1.0), **kw) -> Particles:
    """Particles on a 3D box; ``n`` an int or a triple. See :func:`block`."""
    return block(n, lower, upper, dim=3, **kw)


def sine_grading(amplitude: float) -> Grading:
    """Smooth grading ``g(s) = s - amplitude * sin(2 pi s) / (2 pi)``.

    Spacing ratio between densest and sparsest region is ``(1+a)/(1-a)``;
    requires ``0 <= amplitude < 1``.
    """
    if not 0.0 <= amplitude < 1.0:
        raise InputError(f"grading amplitude must be in [0, 1), got {amplitude!r}")
    return lambda s: s - amplitude * np.sin(2.0 * np.pi * s) / (2.0 * np.pi)


def number_density_volume(particles: Particles, kernel="cubic") -> np.ndarray:
    """The paper's volumes ``V_i = 1 / sum_j W_ij`` (number density, eq. 9), self term included."""
    k = get_kernel(kernel, particles.dim)
    pairs = find_pairs(particles, k.support)
    nd = k.W(0.0, particles.h) + np.bincount(pairs.i, weights=k.W(pairs.r, pairs.h), minlength=particles.n)
    return 1.0 / nd


def spread_subset(x, m: int) -> np.ndarray:
    """Sorted indices of at most about ``m`` of the points ``x`` (n, dim), spread evenly: the first
    point (in index order) of each cell of a grid of about ``m`` cells over their bounding box.
    All indices when ``n <= m``. For pictures and spot checks of very large particle sets."""
    x = np.asarray(x, dtype=float)
    n, dim = x.shape
    if n <= m:
        return np.arange(n)
    lo, span = x.min(axis=0), np.ptp(x, axis=0)
    span = np.where(span > 0, span, 1.0)
    # cells per axis in proportion to the extents, about m in all
    scale = (m / np.prod(span)) ** (1.0 / dim)
    cells = np.maximum(1, np.floor(span * scale)).astype(np.int64)
    c = np.minimum(((x - lo) / span * cells).astype(np.int64), cells - 1)
    key = np.ravel_multi_index(c.T, cells)
    return np.sort(np.unique(key, return_index=True)[1])
