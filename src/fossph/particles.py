"""Particle sets: positions, volumes, local spacings, smoothing lengths and tagged walls.

Particles never move in fossph, so a :class:`Particles` object is immutable
after construction; generators live in :mod:`fossph.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Wall:
    """A named boundary: the particles on it and the outward unit normal at each.

    ``index`` has shape ``(m,)``, ``normal`` shape ``(m, dim)``.
    """

    index: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        index = np.asarray(self.index, dtype=np.int64)
        normal = np.atleast_2d(np.asarray(self.normal, dtype=float))
        if normal.shape[0] != index.shape[0]:
            raise InputError(f"wall has {index.shape[0]} particles but {normal.shape[0]} normals")
        norms = np.linalg.norm(normal, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-8):
            raise InputError("wall normals must be unit vectors")
        object.__setattr__(self, "index", index)
        object.__setattr__(self, "normal", normal)


@dataclass(frozen=True)
class Interface:
    """A named interface between two regions of a particle set (:attr:`Particles.regions`).

    ``sides`` are the names of the regions on either side, ``(a, b)``; ``index`` (m,) the particles on
    the interface and ``normal`` (m, dim) the unit normal there, pointing from side ``a`` into side
    ``b``. In perfect contact the interface particles are shared: they belong to both regions and
    carry one temperature. For an imperfect contact (a contact conductance, T discontinuous) each
    interface point holds two particles at one position: ``index`` the copy of side ``a``, ``twin``
    (m,) the copy of side ``b`` (each belongs to its own side's region only). See docs/method.md
    (materials and interfaces).
    """

    sides: tuple[str, str]
    index: np.ndarray
    normal: np.ndarray
    twin: np.ndarray | None = None

    def __post_init__(self):
        sides = tuple(self.sides)
        if len(sides) != 2 or not all(isinstance(s, str) and s for s in sides) or sides[0] == sides[1]:
            raise InputError(f"interface sides must be two different region names, got {self.sides!r}")
        index = np.asarray(self.index, dtype=np.int64).ravel()
        normal = np.atleast_2d(np.asarray(self.normal, dtype=float))
        if normal.shape[0] != index.shape[0]:
            raise InputError(f"interface has {index.shape[0]} particles but {normal.shape[0]} normals")
        if np.any(np.abs(np.linalg.norm(normal, axis=1) - 1.0) > 1e-8):
            raise InputError("interface normals must be unit vectors")
        twin = None
        if self.twin is not None:
            twin = np.asarray(self.twin, dtype=np.int64).ravel()
            if twin.shape != index.shape:
                raise InputError(f"interface twin has {twin.size} particles, its index {index.size}")
            if np.any(twin == index):
                raise InputError("interface twin particles must differ from the index particles")
        object.__setattr__(self, "sides", sides)
        object.__setattr__(self, "index", index)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "twin", twin)

    @property
    def twinned(self) -> bool:
        """Whether each interface point has a particle per side (imperfect contact)."""
        return self.twin is not None

    def particles(self) -> np.ndarray:
        """Every particle of the interface (both copies where twinned)."""
        return self.index if self.twin is None else np.concatenate([self.index, self.twin])

    def permuted(self, inverse: np.ndarray) -> "Interface":
        """This interface with particle ``i`` renamed ``inverse[i]``."""
        return Interface(self.sides, inverse[self.index], self.normal,
                         None if self.twin is None else inverse[self.twin])


@dataclass(frozen=True)
class Particles:
    """A fixed particle set.

    Attributes
    ----------
    x : (n, dim) positions [m].
    volume : (n,) particle volumes V_i [m^dim].
    spacing : (n,) local particle spacing d_i [m].
    h : (n,) smoothing lengths h_i [m]; pairs use ``h_ij = (h_i + h_j) / 2``.
    walls : mapping from wall name to :class:`Wall`. A particle may lie on
        several walls (corners); interior particles lie on none.
    regions : mapping from region name to the (sorted) indices of its particles: the parts of a
        domain made of several regions (materials are assigned to them, :class:`fossph.Materials`);
        empty for a single-region set. Shared interface particles belong to both regions.
    interfaces : mapping from interface name to :class:`Interface` (between two ``regions``).
    """

    x: np.ndarray
    volume: np.ndarray
    spacing: np.ndarray
    h: np.ndarray
    walls: dict[str, Wall] = field(default_factory=dict)
    regions: dict[str, np.ndarray] = field(default_factory=dict)
    interfaces: dict[str, Interface] = field(default_factory=dict)

    def __post_init__(self):
        x = np.asarray(self.x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] not in (1, 2, 3):
            raise InputError(f"particle positions must have shape (n, dim) with dim 1-3, got {x.shape}")
        n = x.shape[0]
        if n < 2:
            raise InputError(f"need at least 2 particles, got {n}")
        if not np.all(np.isfinite(x)):
            raise InputError("particle positions contain NaN or inf")
        arrays = {}
        for name in ("volume", "spacing", "h"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim == 0:
                a = np.full(n, float(a))
            if a.shape != (n,):
                raise InputError(f"particles.{name} must have shape ({n},), got {a.shape}")
            if not np.all(np.isfinite(a) & (a > 0)):
                bad = int(np.flatnonzero(~(np.isfinite(a) & (a > 0)))[0])
                raise InputError(f"particles.{name} must be positive and finite; particle {bad} has {a[bad]!r}")
            arrays[name] = a
        for wname, wall in self.walls.items():
            if wall.index.size and (wall.index.min() < 0 or wall.index.max() >= n):
                raise InputError(f"wall {wname!r} refers to particles outside 0..{n - 1}")
            if wall.normal.shape[1] != x.shape[1]:
                raise InputError(f"wall {wname!r} normals have dim {wall.normal.shape[1]}, particles {x.shape[1]}")
        regions = {}
        for rname, idx in self.regions.items():
            idx = np.unique(np.asarray(idx, dtype=np.int64).ravel())
            if idx.size and (idx[0] < 0 or idx[-1] >= n):
                raise InputError(f"region {rname!r} refers to particles outside 0..{n - 1}")
            regions[str(rname)] = idx
        for iname, face in self.interfaces.items():
            if not isinstance(face, Interface):
                raise InputError(f"interface {iname!r} must be a fossph Interface, got {type(face).__name__}")
            every = face.particles()
            if every.size and (every.min() < 0 or every.max() >= n):
                raise InputError(f"interface {iname!r} refers to particles outside 0..{n - 1}")
            if face.normal.shape[1] != x.shape[1]:
                raise InputError(f"interface {iname!r} normals have dim {face.normal.shape[1]}, particles {x.shape[1]}")
            for side in face.sides:
                if side not in regions:
                    known = ", ".join(regions) or "none"
                    raise InputError(f"interface {iname!r}: side {side!r} is not a region (regions: {known})")
        object.__setattr__(self, "x", x)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "walls", dict(self.walls))
        object.__setattr__(self, "regions", regions)
        object.__setattr__(self, "interfaces", dict(self.interfaces))

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.x.shape[0]

    @property
    def dim(self) -> int:
        """Spatial dimension (1, 2 or 3)."""
        return self.x.shape[1]

    def with_smoothing(self, factor: float) -> "Particles":
        """A copy with ``h_i = factor * d_i``."""
        if not factor > 0:
            raise InputError(f"smoothing factor must be positive, got {factor!r}")
        return Particles(self.x, self.volume, self.spacing, factor * self.spacing, self.walls, self.regions,
                         self.interfaces)

    def with_volume(self, volume) -> "Particles":
        """A copy with other particle volumes (e.g. from :func:`number_density_volume`)."""
        return Particles(self.x, volume, self.spacing, self.h, self.walls, self.regions, self.interfaces)

    def with_regions(self, regions, interfaces=None) -> "Particles":
        """A copy with other regions (and interfaces, kept when not given)."""
        return Particles(self.x, self.volume, self.spacing, self.h, self.walls, regions,
                         self.interfaces if interfaces is None else interfaces)

    def interface_mask(self) -> np.ndarray:
        """(n,) bool, True on particles that lie on an interface (either copy where twinned)."""
        mask = np.zeros(self.n, dtype=bool)
        for face in self.interfaces.values():
            mask[face.particles()] = True
        return mask

    def boundary_mask(self) -> np.ndarray:
        """(n,) bool, True on particles that lie on at least one wall."""
        mask = np.zeros(self.n, dtype=bool)
        for wall in self.walls.values():
            mask[wall.index] = True
        return mask

    def wall_tags(self) -> np.ndarray:
        """(n,) int bit mask: bit k set when the particle lies on the k-th wall (in ``walls`` order)."""
        tags = np.zeros(self.n, dtype=np.int64)
        for k, wall in enumerate(self.walls.values()):
            tags[wall.index] |= 1 << k
        return tags

    def normals(self) -> np.ndarray:
        """(n, dim) outward unit normal per particle (normalised sum over its walls; 0 inside)."""
        nrm = np.zeros_like(self.x)
        for wall in self.walls.values():
            np.add.at(nrm, wall.index, wall.normal)
        length = np.linalg.norm(nrm, axis=1)
        ok = length > 0
        nrm[ok] /= length[ok, None]
        return nrm

    def nearest(self, points) -> np.ndarray:
        """Index of the particle nearest to each of ``points`` (m, dim); of equidistant ones (a probe
        midway between lattice particles) the lowest index (:func:`nearest_particles`)."""
        return nearest_particles(self.x, points)[1]


#: distances within this relative margin of the smallest count as a tie (:func:`nearest_particles`)
TIE_RTOL = 1e-12


def nearest_particles(x: np.ndarray, points, key: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(distance, index)`` (m,) of the point of ``x`` (n, dim) nearest to each of ``points``: of the
    points within :data:`TIE_RTOL` of the smallest distance the one of lowest ``key`` (n,) (default: the
    index), so that a probe midway between particles reads the same particle whatever the order of a
    tree search (a parallel run breaks ties over its ranks the same way, by the global index)."""
    from scipy.spatial import cKDTree

    x = np.asarray(x, dtype=float)
    pts = np.asarray(points, dtype=float).reshape(-1, x.shape[1])
    k = min(2 ** x.shape[1] + 1, x.shape[0])  # up to 2^dim lattice particles are equidistant
    dist, idx = cKDTree(x).query(pts, k=k)
    dist, idx = dist.reshape(pts.shape[0], k), idx.reshape(pts.shape[0], k)
    tied = dist <= dist[:, :1] * (1.0 + TIE_RTOL)
    rank = idx if key is None else np.asarray(key, dtype=np.int64)[idx]
    pick = np.argmin(np.where(tied, rank, np.iinfo(np.int64).max), axis=1)
    rows = np.arange(pts.shape[0])
    return dist[rows, pick], idx[rows, pick]

