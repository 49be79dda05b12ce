"""Particles for a domain: boundary layer with wall tags and normals, clipped interior lattice.

:func:`generate` builds a :class:`fossph.Particles` set for a
:class:`~fossph.shapes.polygon.Polygon`, :class:`~fossph.shapes.solid.Extrusion`
(and :class:`~fossph.shapes.solid.Box`) or :class:`~fossph.shapes.solid.Surface`:

1. **Boundary particles** on every wall at about the local spacing ``d``, each with
   its wall name and outward unit normal (polygon corners: see
   :mod:`fossph.shapes.polygon`; surfaces: maximal Poisson-disk sample with
   crease-aware normals).
2. **Interior particles** on a lattice (``"square"`` in 2D / ``"cubic"`` in 3D, or
   ``"hexagonal"``: triangular in 2D, hexagonal close-packed in 3D) with nearest
   spacing ``d``, centred in the bounding box and clipped to the domain. An
   extrusion stacks its cap's 2D set at z spacing ``d`` (so ``"hexagonal"`` gives
   triangular prisms there), and a graded extrusion evaluates ``d`` on the mid-plane.
3. **Clearance rule**: an interior particle closer to the boundary than
   ``clearance * d`` is dropped (default 0.5), so none sits on top of the boundary layer.
   A rectangle or box whose sides are multiples of ``d`` gives exactly the lattice of
   :func:`fossph.rectangle` / :func:`fossph.box`.
4. **Graded spacing**: ``spacing`` may be a size function ``d(x)`` (x of shape
   ``(m, dim)``). Boundary particles follow it exactly along the boundary; interior
   particles are drawn with density ``1 / d^dim`` and relaxed by short-range
   repulsion (seeded, reproducible), so the set is amorphous, not a lattice.
   Each particle gets ``spacing_i = d(x_i)`` and ``h_i = smoothing * d(x_i)``
   (pairs use ``h_ij = (h_i + h_j) / 2``).
5. **Jitter** (optional, seeded): interior particles move by up to ``jitter * d / 2``
   per axis; a move that would leave the domain or break the clearance is not made.

Volumes: interior lattice particles get the lattice cell volume (``d^2``,
``sqrt(3)/2 d^2``, ``d^3``, ``d^3/sqrt(2)``); boundary particles the boundary
length (area) they stand for times ``d``; graded interior particles ``d^dim``
scaled so the interior total matches the domain measure.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ..errors import InputError
from ..particles import Interface, Particles, Wall
from .assembly import Assembly
from .count import CELL, domain_measure, expected_size
from .polygon import Polygon
from .solid import Extrusion, Surface

SizeFunction = Callable[[np.ndarray], np.ndarray]
LATTICES = {2: ("square", "hexagonal"), 3: ("cubic", "hexagonal")}
#: largest number of candidate points drawn for graded interiors
MAX_CANDIDATES = 30_000_000
#: repulsion range of the relaxation, in units of the pair spacing (d_i + d_j) / 2; 1.0 left
#: disordered sets on which the FO-SSPH operator had growing modes, 1.3 (80 sweeps) did not
REPULSION_RANGE = 1.3


def _size_function(spacing, dim: int) -> tuple[SizeFunction, float | None]:
    if callable(spacing):
        def size(x):
            x = np.asarray(x, dtype=float).reshape(-1, dim)
            d = np.asarray(spacing(x), dtype=float)
            d = np.broadcast_to(d, (x.shape[0],)) if d.ndim == 0 or d.shape == (1,) else d
            if d.shape != (x.shape[0],):
                raise InputError(f"spacing function must return shape ({x.shape[0]},), got {d.shape}")
            if not np.all(np.isfinite(d) & (d > 0)):
                bad = int(np.flatnonzero(~(np.isfinite(d) & (d > 0)))[0])
                pos = ", ".join(f"{c:.6g}" for c in x[bad])
                raise InputError(f"spacing function gives {float(d[bad]):g} at ({pos}); it must be positive and finite")
            return np.array(d, dtype=float)
        return size, None
    try:
        d0 = float(spacing)
    except (TypeError, ValueError):
        raise InputError(f"spacing must be a positive number or a function d(x), got {spacing!r}") from None
    if not (math.isfinite(d0) and d0 > 0):
        raise InputError(f"spacing must be positive and finite, got {spacing!r}")
    return (lambda x: np.full(np.asarray(x).reshape(-1, dim).shape[0], d0)), d0


def _check_options(domain, lattice, smoothing, clearance, jitter):
    if not isinstance(domain, (Polygon, Extrusion, Surface, Assembly)):
        raise InputError(f"domain must be a fossph.shapes Polygon, Extrusion, Box, Surface or Assembly, "
                         f"got {type(domain).__name__}")
    dim = domain.dim
    lattice = LATTICES[dim][0] if lattice is None else lattice
    if lattice not in LATTICES[dim]:
        raise InputError(f"lattice {lattice!r} is not available in {dim}D; choose one of {', '.join(LATTICES[dim])}")
    if not (np.isfinite(smoothing) and smoothing > 0):
        raise InputError(f"smoothing factor must be positive, got {smoothing!r}")
    if not (np.isfinite(clearance) and 0.0 <= clearance < 1.0):
        raise InputError(f"clearance must be in [0, 1) (a fraction of the spacing), got {clearance!r}")
    if not (np.isfinite(jitter) and 0.0 <= jitter < 1.0):
        raise InputError(f"jitter must be in [0, 1), got {jitter!r}")
    return lattice


def generate(domain, spacing, *, lattice: str | None = None, smoothing: float = 1.0, clearance: float = 0.5,
             jitter: float = 0.0, seed: int | None = 0, relax: int = 80,
             max_particles: int = 20_000_000) -> Particles:
    """Particles filling ``domain`` at spacing ``spacing`` (a number or a size function ``d(x)``).

    Parameters
    ----------
    domain : :class:`Polygon`, :class:`Extrusion`, :class:`Box`, :class:`Surface` or
        :class:`~fossph.shapes.assembly.Assembly` (several regions: the particles carry
        ``regions`` and ``interfaces``, see :func:`_assembly`).
    spacing : particle spacing ``d`` [m], or a function ``d(x)`` of positions ``(m, dim)``.
    lattice : ``"square"`` (2D) / ``"cubic"`` (3D) (the default), or ``"hexagonal"``.
    smoothing : ``h_i = smoothing * d_i``.
    clearance : interior particles keep at least ``clearance * d`` from the boundary.
    jitter : random interior displacement, up to ``jitter * d / 2`` per axis.
    seed : seed of the random parts (jitter, graded interiors, surface sampling).
    relax : relaxation sweeps for graded interiors (fewer leave a more disordered set, on
        which the FO-SSPH operator can have growing modes).
    max_particles : refuse (InputError) to build more particles than this.

    Wall names are those of the domain (``domain.wall_names``); see the module
    docstring for corners, clearance and grading.
    """
    lattice = _check_options(domain, lattice, smoothing, clearance, jitter)
    if int(relax) != relax or relax < 0:
        raise InputError(f"relax must be a non-negative integer, got {relax!r}")
    dim = domain.dim
    size, d0 = _size_function(spacing, dim)
    rng = np.random.default_rng(seed)
    lo, hi = domain.bounds
    if d0 is not None:
        estimate = expected_size(domain, d0, lattice).particles
        if estimate > max_particles:
            raise InputError(f"spacing {d0:g} gives about {estimate:.3g} particles, more than "
                             f"max_particles = {max_particles}")
        if d0 > 0.5 * float(np.min(hi - lo)):
            raise InputError(f"spacing {d0:g} is too coarse for a domain of extent {np.min(hi - lo):g}")

    if isinstance(domain, Assembly):
        return _assembly(domain, size, d0, lattice, smoothing, clearance, jitter, rng, relax, max_particles)
    if isinstance(domain, Extrusion):
        x, vol, entries = _extrusion(domain, size, d0, lattice, clearance, rng, relax)
        near = None
        interior = np.ones(x.shape[0], dtype=bool)
        for idx, _, _ in entries:
            interior[idx] = False
    else:
        xb, measure, entries = (domain.boundary_points(size) if isinstance(domain, Polygon)
                                else domain.boundary_points(size, rng))
        db = size(xb)
        # how far a boundary point can be from the nearest boundary particle
        reach = float(measure.max()) if isinstance(domain, Polygon) else 1.5 * 0.85 * float(db.max())
        near = _Near(xb, reach)
        if d0 is not None:
            xi = _lattice(lo, hi, d0, lattice)
            xi = xi[_admissible(domain, xi, np.full(xi.shape[0], d0), clearance, near)]
            vi = np.full(xi.shape[0], CELL[(dim, lattice)] * d0**dim)
        else:
            xi = _graded_interior(domain, xb, size, clearance, rng, relax, max_particles, near)
            di = size(xi)
            vi = di**dim
            if vi.size:
                vi *= max(domain_measure(domain) - float(np.sum(measure * db)), 0.5 * vi.sum()) / vi.sum()
        x = np.vstack([xb, xi])
        vol = np.concatenate([measure * db, vi])
        interior = np.concatenate([np.zeros(xb.shape[0], dtype=bool), np.ones(xi.shape[0], dtype=bool)])
    if x.shape[0] > max_particles:
        raise InputError(f"{x.shape[0]} particles exceed max_particles = {max_particles}")
    d = size(x)
    if jitter > 0:
        x = _jitter(domain, x, d, interior, jitter, clearance, rng, near)
    return Particles(x=x, volume=vol, spacing=d, h=smoothing * d, walls=_walls(entries, dim))


def _assembly(dom: Assembly, size: SizeFunction, d0, lattice, smoothing, clearance, jitter, rng, relax,
              max_particles) -> Particles:
    """Particles of an assembly: its wall and interface particles (:meth:`Assembly.boundary_points`),
    then each region's interior as a polygon's, clear of the region's own boundary (interfaces
    included): one lattice over the whole assembly clipped to each region, or each region's graded
    set relaxed against every boundary particle. Jitter moves interior particles only, each within
    its region; wall and interface particles stay on their curves."""
    if dom.dim == 3:
        return _assembly3(dom, size, d0, lattice, smoothing, clearance, jitter, rng, relax)
    dim = dom.dim
    xb, measure, wall_entries, face_entries, member = dom.boundary_points(size)
    db = size(xb)
    near = _Near(xb, float(measure.max()))
    vb = measure * db
    share = vb / np.maximum(member.sum(axis=1), 1)
    lat = _lattice(*dom.bounds, d0, lattice) if d0 is not None else None
    taken = np.zeros(0 if lat is None else lat.shape[0], dtype=bool)
    xs, vols, owner = [xb], [vb], [np.full(xb.shape[0], -1)]
    for r, name in enumerate(dom.names):
        poly = dom.regions[name]
        if lat is not None:
            keep = ~taken
            keep[keep] = _admissible(poly, lat[keep], np.full(int(keep.sum()), d0), clearance, near)
            taken |= keep
            xi = lat[keep]
            vi = np.full(xi.shape[0], CELL[(dim, lattice)] * d0**dim)
        else:
            xi = _graded_interior(poly, xb, size, clearance, rng, relax, max_particles, near)
            vi = size(xi) ** dim
            if vi.size:
                vi *= max(poly.area - float(share[member[:, r]].sum()), 0.5 * vi.sum()) / vi.sum()
        if jitter > 0 and xi.shape[0]:
            xi = _jitter(poly, xi, size(xi), np.ones(xi.shape[0], dtype=bool), jitter, clearance, rng, near)
        xs.append(xi)
        vols.append(vi)
        owner.append(np.full(xi.shape[0], r))
    x = np.vstack(xs)
    if x.shape[0] > max_particles:
        raise InputError(f"{x.shape[0]} particles exceed max_particles = {max_particles}")
    region_of = np.concatenate(owner)
    regions = {name: np.concatenate([np.flatnonzero(member[:, r]), np.flatnonzero(region_of == r)])
               for r, name in enumerate(dom.names)}
    interfaces = {}
    for iname, sides in dom.sides.items():
        idx = np.array([p for p, nm, _ in face_entries if nm == iname], dtype=np.int64)
        if idx.size == 0:
            continue
        nrm = np.array([n for _, nm, n in face_entries if nm == iname], dtype=float).reshape(-1, dim)
        interfaces[iname] = Interface(sides, idx, nrm / np.linalg.norm(nrm, axis=1, keepdims=True))
    d = size(x)
    return Particles(x=x, volume=np.concatenate(vols), spacing=d, h=smoothing * d, walls=_walls(wall_entries, dim),
                     regions=regions, interfaces=interfaces)


def _assembly3(dom: Assembly, size: SizeFunction, d0, lattice, smoothing, clearance, jitter, rng, relax) -> Particles:
    """A 3D assembly: the 2D set of its cross-section (an assembly of the caps, or one polygon)
    stacked at z levels, as an extrusion's. Side by side, the levels are the extrusion's and the
    cap interfaces become vertical ones; stacked, each layer has its own levels at about the spacing
    and the level where two layers meet is their interface (normal +-z from side a into side b);
    the side walls are those of the first region's cross-section."""
    zmid = 0.5 * float(dom.bounds[0][2] + dom.bounds[1][2])

    def size2(x2):
        return size(np.column_stack([x2, np.full(x2.shape[0], zmid)]))

    lat2 = "square" if lattice == "cubic" else "hexagonal"
    cap = generate(dom.section, d0 if d0 is not None else size2, lattice=lat2, clearance=clearance,
                   seed=int(rng.integers(2**31)), relax=relax)
    dz_target = d0 if d0 is not None else float(np.median(cap.spacing))
    n2 = cap.n
    exts = dom.regions
    # z levels, their region(s) and the z extent each stands for
    levels: list[float] = []
    owners: list[list[str]] = []
    widths: list[float] = []
    spans = dom.layers if dom.layers is not None else [(dom.names[0], dom.z[0], dom.z[1])]
    for k, (name, z0, z1) in enumerate(spans):
        nz = max(2, int(round((z1 - z0) / dz_target)))
        z = np.linspace(z0, z1, nz + 1)
        dz = (z1 - z0) / nz
        if k:
            owners[-1].append(name)
            widths[-1] = 0.5 * (widths[-1] + dz)
            z = z[1:]
        levels.extend(z.tolist())
        owners.extend([[name] for _ in z])
        widths.extend([dz] * z.size)
    nl = len(levels)
    x = np.column_stack([np.tile(cap.x, (nl, 1)), np.repeat(levels, n2)])
    vol = np.concatenate([cap.volume * w for w in widths])
    entries: list[tuple[np.ndarray, str, npt.ArrayLike]] = []
    regions: dict[str, list[np.ndarray]] = {name: [] for name in dom.names}
    faces: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    bottom_of = {n: e.bottom for n, e in exts.items()}
    top_of = {n: e.top for n, e in exts.items()}
    for k in range(nl):
        base = k * n2
        if dom.layers is None:  # side by side: the cap's regions and interfaces at every level
            for name, idx in cap.regions.items():
                regions[name].append(base + idx)
            for iname, face in cap.interfaces.items():
                lists = faces.setdefault(iname, ([], []))
                lists[0].append(base + face.index)
                lists[1].append(np.column_stack([face.normal, np.zeros(face.index.size)]))
            for name, wall in cap.walls.items():
                entries.append((base + wall.index, name, np.column_stack([wall.normal, np.zeros(wall.index.size)])))
            if k in (0, nl - 1):
                seen: set[tuple[int, str]] = set()
                for name, idx in cap.regions.items():
                    cap_name = bottom_of[name] if k == 0 else top_of[name]
                    fresh = np.array([i for i in idx if (int(i), cap_name) not in seen], dtype=np.int64)
                    seen.update((int(i), cap_name) for i in fresh)
                    entries.append((base + fresh, cap_name, (0.0, 0.0, -1.0 if k == 0 else 1.0)))
            continue
        every = base + np.arange(n2)
        for name in owners[k]:
            regions[name].append(every)
        for name, wall in cap.walls.items():
            entries.append((base + wall.index, name, np.column_stack([wall.normal, np.zeros(wall.index.size)])))
        if len(owners[k]) == 2:
            lower, upper = owners[k]
            for iname, (a, b) in dom.sides.items():
                if {a, b} == {lower, upper}:
                    lists = faces.setdefault(iname, ([], []))
                    lists[0].append(every)
                    lists[1].append(np.tile([0.0, 0.0, 1.0 if a == lower else -1.0], (n2, 1)))
        if k == 0:
            entries.append((every, bottom_of[owners[k][0]], (0.0, 0.0, -1.0)))
        if k == nl - 1:
            entries.append((every, top_of[owners[k][-1]], (0.0, 0.0, 1.0)))
    interfaces = {iname: Interface(dom.sides[iname], np.concatenate(ix), np.vstack(nx)) for iname, (ix, nx) in faces.items()}
    region_idx = {name: np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64) for name, parts in regions.items()}
    d = size(x)
    if jitter > 0:
        fixed = np.zeros(x.shape[0], dtype=bool)
        for idx, _, _ in entries:
            fixed[np.atleast_1d(np.asarray(idx, dtype=np.int64))] = True
        for face in interfaces.values():
            fixed[face.index] = True
        for name, idx in region_idx.items():
            free = np.zeros(x.shape[0], dtype=bool)
            free[idx] = True
            free &= ~fixed
            x = _jitter(exts[name], x, d, free, jitter, clearance, rng)
    return Particles(x=x, volume=vol, spacing=d, h=smoothing * d, walls=_walls(entries, 3),
                     regions=region_idx, interfaces=interfaces)


def _walls(entries, dim: int) -> dict[str, Wall]:
    """Walls from entries ``(index, name, normal)``; index an int or an (m,) array, normal (dim,) or (m, dim)."""
    by_name: dict[str, tuple[list, list]] = {}
    for p, name, nrm in entries:
        idx = np.atleast_1d(np.asarray(p, dtype=np.int64))
        n = np.broadcast_to(np.asarray(nrm, dtype=float).reshape(-1, dim), (idx.size, dim))
        lists = by_name.setdefault(name, ([], []))
        lists[0].append(idx)
        lists[1].append(n)
    walls = {}
    for name, (parts, nr) in by_name.items():
        n = np.vstack(nr)
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        walls[name] = Wall(np.concatenate(parts), n)
    return walls


def _axis(lo: float, hi: float, step: float) -> np.ndarray:
    """Points ``lo + off + k step`` centred in ``[lo, hi]`` (ends on the walls when the length is a multiple)."""
    n = int(math.floor((hi - lo) / step + 1e-9))
    off = 0.5 * ((hi - lo) - n * step)
    return lo + off + step * np.arange(n + 1)


def _lattice(lo: np.ndarray, hi: np.ndarray, d: float, kind: str) -> np.ndarray:
    """Lattice points with nearest spacing ``d`` covering the box ``[lo, hi]``."""
    dim = lo.size
    if kind in ("square", "cubic"):
        axes = [_axis(lo[a], hi[a], d) for a in range(dim)]
        grids = np.meshgrid(*axes, indexing="ij")
        return np.column_stack([g.ravel() for g in grids])
    # hexagonal: rows (2D) or close-packed layers (3D) of a triangular lattice
    xs = _axis(lo[0] - d, hi[0] + d, d)
    ys = _axis(lo[1] - d, hi[1] + d, d * math.sqrt(3.0) / 2.0)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    row = np.broadcast_to(np.arange(ys.size), X.shape)
    X = X + 0.5 * d * (row % 2)
    plane = np.column_stack([X.ravel(), Y.ravel()])
    if dim == 2:
        keep = np.all((plane >= lo - 1e-12) & (plane <= hi + 1e-12), axis=1)
        return plane[keep]
    zs = _axis(lo[2], hi[2], d * math.sqrt(2.0 / 3.0))
    layers = []
    for k, z in enumerate(zs):
        shift = np.array([0.5 * d, d / (2.0 * math.sqrt(3.0))]) * (k % 2)  # A B A B stacking (hcp)
        pts = plane + shift
        layers.append(np.column_stack([pts, np.full(pts.shape[0], z)]))
    pts = np.vstack(layers)
    keep = np.all((pts >= lo - 1e-12) & (pts <= hi + 1e-12), axis=1)
    return pts[keep]


class _Near:
    """Boundary particles as a distance bound: every boundary point lies within ``reach`` of one,
    so ``dist(x, boundary) >= dist(x, nearest boundary particle) - reach``."""

    def __init__(self, xb: np.ndarray, reach: float):
        self.tree = cKDTree(xb)
        self.reach = float(reach)

    def far(self, x: np.ndarray, need: np.ndarray) -> np.ndarray:
        """(m,) True where the distance to the boundary surely exceeds ``need``."""
        dist, _ = self.tree.query(x, distance_upper_bound=float(need.max()) + self.reach)
        return dist - self.reach >= need


def _admissible(domain, x: np.ndarray, d: np.ndarray, clearance: float, near: _Near | None = None) -> np.ndarray:
    """Inside the domain and at least ``clearance * d`` from its boundary."""
    ok = domain.contains(x)
    if clearance > 0 and ok.any():
        idx = np.flatnonzero(ok)
        need = clearance * d[idx] * (1 - 1e-9)
        if near is not None:
            close = ~near.far(x[idx], need)
            idx, need = idx[close], need[close]
        if idx.size:
            ok[idx] = domain.distance(x[idx]) >= need
    return ok


def _extrusion(dom: Extrusion, size: SizeFunction, d0, lattice, clearance, rng, relax):
    """Extruded particles: the cap's 2D set (boundary + interior) times z levels."""
    zmid = 0.5 * (dom.z0 + dom.z1)

    def size2(x2):
        return size(np.column_stack([x2, np.full(x2.shape[0], zmid)]))

    lat2 = "square" if lattice == "cubic" else "hexagonal"
    cap = generate(dom.polygon, d0 if d0 is not None else size2, lattice=lat2, clearance=clearance, seed=rng.integers(2**31),
                   relax=relax)
    dz_target = d0 if d0 is not None else float(np.median(cap.spacing))
    nz = max(2, int(round((dom.z1 - dom.z0) / dz_target)))
    z = np.linspace(dom.z0, dom.z1, nz + 1)
    dz = (dom.z1 - dom.z0) / nz
    n2 = cap.n
    x = np.column_stack([np.tile(cap.x, (z.size, 1)), np.repeat(z, n2)])
    vol = np.tile(cap.volume, z.size) * dz
    entries: list[tuple[np.ndarray, str, npt.ArrayLike]] = []  # (index, wall, normal)
    for name, wall in cap.walls.items():
        nrm = np.column_stack([wall.normal, np.zeros(wall.index.size)])
        for k in range(z.size):
            entries.append((k * n2 + wall.index, name, nrm))
    entries.append((np.arange(n2), dom.bottom, (0.0, 0.0, -1.0)))
    entries.append(((z.size - 1) * n2 + np.arange(n2), dom.top, (0.0, 0.0, 1.0)))
    return x, vol, entries


def _graded_interior(domain, xb, size, clearance, rng, relax, max_particles, near=None):
    """Interior particles with density ``1 / (c d^dim)``: thinned fine lattice, then relaxed."""
    dim = domain.dim
    lo, hi = domain.bounds
    probe = _lattice(lo, hi, float(np.min(hi - lo)) / 32.0, "square" if dim == 2 else "cubic")
    probe = probe[domain.contains(probe)] if probe.size else probe
    d_probe = size(np.vstack([probe, xb]))
    d_min = float(d_probe.min())
    fine = 0.5 * d_min
    n_fine = float(np.prod((hi - lo) / fine + 1))
    if n_fine > MAX_CANDIDATES:
        raise InputError(f"spacing function ranges down to {d_min:g}: too fine for graded generation in this domain "
                         f"({n_fine:.3g} candidates)")
    cand = _lattice(lo, hi, fine, "square" if dim == 2 else "cubic")
    cand = cand + rng.uniform(-0.5, 0.5, cand.shape) * fine
    dc = size(cand)
    cell = CELL[(dim, "hexagonal")]
    keep = rng.random(cand.shape[0]) < (fine / dc) ** dim / cell
    cand = cand[keep]
    cand = cand[_admissible(domain, cand, size(cand), clearance, near)]
    if cand.shape[0] > max_particles:
        raise InputError(f"graded interior needs {cand.shape[0]} particles, more than max_particles = {max_particles}")
    return relax_points(domain, cand, xb, size, clearance, relax, near)


def relax_points(domain, free: np.ndarray, fixed: np.ndarray, size: SizeFunction, clearance: float,
                 sweeps: int, near: _Near | None = None) -> np.ndarray:
    """Short-range repulsion sweeps on ``free`` points (fixed points push, never move).

    Each pair closer than ``REPULSION_RANGE (d_i + d_j) / 2`` repels linearly; a move that
    would leave the domain or break the clearance is not made. Returns the moved points.
    """
    dim = free.shape[1]
    k = min(3 * dim + 4, free.shape[0] + fixed.shape[0] - 1)
    if free.shape[0] == 0 or sweeps == 0 or k < 1:
        return free
    x = free.copy()
    dfix = size(fixed) if fixed.shape[0] else np.zeros(0)
    for _ in range(sweeps):
        d = size(x)
        allx = np.vstack([fixed, x])
        alld = np.concatenate([dfix, d])
        dist, idx = cKDTree(allx).query(x, k=k + 1)
        dist, idx = dist[:, 1:], idx[:, 1:]
        r0 = REPULSION_RANGE * 0.5 * (d[:, None] + alld[idx])
        push = np.clip(1.0 - dist / r0, 0.0, None)
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = (x[:, None, :] - allx[idx]) / np.where(dist > 0, dist, 1.0)[..., None]
        disp = 0.3 * d[:, None] * np.einsum("mk,mkd->md", push, unit)
        step = np.linalg.norm(disp, axis=1)
        cap = 0.25 * d
        disp *= np.minimum(1.0, cap / np.where(step > 0, step, 1.0))[:, None]
        moving = step > 1e-6 * d
        if not moving.any():
            break
        trial = x[moving] + disp[moving]
        ok = _admissible(domain, trial, size(trial), clearance, near)
        x[np.flatnonzero(moving)[ok]] = trial[ok]
    return x


def _jitter(domain, x, d, interior, jitter, clearance, rng, near=None):
    shift = rng.uniform(-0.5, 0.5, size=x.shape) * jitter * d[:, None]
    idx = np.flatnonzero(interior)
    trial = x[idx] + shift[idx]
    ok = _admissible(domain, trial, d[idx], clearance, near)
    x = x.copy()
    x[idx[ok]] = trial[ok]
    return x
