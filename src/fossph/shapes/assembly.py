"""Domains of several named regions sharing boundaries: :class:`Assembly` (2D polygons; 3D
extrusions and boxes side by side or stacked along z).

An insulated wire is a core disc inside an annulus of insulation; a window frame is a dozen
polygons of aluminium, glass and polyamide. An :class:`Assembly` takes the regions as named
:class:`~fossph.shapes.polygon.Polygon` objects, finds the pieces of boundary two regions share
(within ``tolerance``) and makes each pair's shared boundary one **interface**, named
``"<a>|<b>"`` (``a`` the region listed first) unless the caller names it. Regions may touch but
not overlap (one-line :class:`~fossph.errors.InputError`). The edges not shared with another
region are the walls of the domain, named as in their polygon (walls of one name from several
regions form one wall); interface edges are not walls.

Boundary and interface particles (:meth:`Assembly.boundary_points`)
--------------------------------------------------------------------
Each region's rings are refined at the vertices of the other regions that lie on their edges,
each piece labelled with its wall name or its interface, and placed as a polygon's boundary
(:mod:`fossph.shapes.polygon`: runs between break vertices spread by arc length at the local
spacing, break vertices kept as particles). A run of interface ``a|b`` is placed once, from side
``a``, with side ``a``'s outward normal: the interface normal points from ``a`` into ``b``, as
:class:`fossph.Interface` wants. Break vertices of several rings at one place are one particle:

* its walls are those of every ring through it (a re-entrant corner of the whole domain where two
  regions' edges of one wall meet carries their bisector normal once, as a polygon's re-entrant
  corner of one wall does);
* it is on an interface when an edge of that interface ends there (a junction where an interface
  meets a wall is on both), with the normal of side ``a``'s edges there;
* it belongs to both regions of its interface. A point where three regions meet belongs to the
  two of its first interface (assembly order) and to that interface only, so that no particle
  has more than two materials; a point where two regions touch without an interface belongs to
  the first.

Interface particles belong to both regions (perfect contact: one temperature;
:func:`fossph.materials.split_interface` makes the contact imperfect). Their volume is the
length they stand for times the spacing, as for wall particles (a junction on a wall: the wall's
length only, so that two rectangles sharing a side give :func:`fossph.rectangle`'s volumes).

3D
--
An assembly of :class:`~fossph.shapes.solid.Extrusion` (or :class:`~fossph.shapes.solid.Box`)
regions is one of two arrangements (others are a one-line error):

* **side by side** over one z range: the 2D assembly of their cross-sections, extruded (its
  interfaces become vertical ones, normals ``(n_x, n_y, 0)``; the caps of each region keep its
  ``bottom`` / ``top`` names);
* **stacked** along z with one cross-section: each layer gets z levels at about the spacing, and
  the level where two layers touch is their interface, normal ``+z`` or ``-z`` from side ``a``
  into side ``b`` (the side walls are those of the first region's cross-section, the caps the
  bottom of the lowest layer and the top of the highest).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .polygon import Polygon, Ring, SizeFunction, _ring_points, _shapely
from .solid import Extrusion

__all__ = ["Assembly"]

#: default shared-boundary tolerance, relative to the largest extent of the assembly
TOLERANCE = 1e-6
#: boundaries closer than this many tolerances but not shared are an error (a geometry mismatch)
NEAR = 100.0


def _check_region_name(name) -> str:
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in "\n\r\t|"):
        raise InputError(f"regions: name {name!r} must be a non-empty single-line string without '|'")
    return name


def _refine(v: np.ndarray, names: Sequence[str], points: np.ndarray, tol: float):
    """Ring ``v`` with every point of ``points`` lying on one of its edges (within ``tol``, not on
    a vertex) inserted as a vertex; each piece keeps its edge's name."""
    k = v.shape[0]
    e = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(e, axis=1)
    found: dict[int, list[float]] = {}
    if points.shape[0]:
        near = cKDTree(points).query_ball_point(v + 0.5 * e, r=0.5 * length + tol)
        edge = np.repeat(np.arange(k), [len(c) for c in near])
        if edge.size:
            cand = np.concatenate([np.asarray(c, dtype=np.int64) for c in near])
            rel = points[cand] - v[edge]
            t = np.einsum("md,md->m", rel, e[edge]) / length[edge] ** 2
            dist = np.linalg.norm(rel - t[:, None] * e[edge], axis=1)
            ok = (t * length[edge] > tol) & ((1.0 - t) * length[edge] > tol) & (dist <= tol)
            for i, u in zip(edge[ok], t[ok]):
                found.setdefault(int(i), []).append(float(u))
    out_v: list[np.ndarray] = []
    out_n: list[str] = []
    for i in range(k):
        out_v.append(v[i])
        out_n.append(names[i])
        for u in sorted(set(found.get(i, ()))):
            if np.linalg.norm(v[i] + u * e[i] - out_v[-1]) <= tol:
                continue
            out_v.append(v[i] + u * e[i])
            out_n.append(names[i])
    return np.array(out_v), out_n


def _interior_angle(v: np.ndarray, normal: np.ndarray, i: int) -> float:
    """Angle of the region at vertex ``i`` of a ring (radians, in (0, 2 pi))."""
    k = v.shape[0]
    a = v[(i - 1) % k] - v[i]
    b = v[(i + 1) % k] - v[i]
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    angle = math.acos(float(np.clip(np.dot(a, b), -1.0, 1.0)))
    inward = -(normal[(i - 1) % k] + normal[i])
    return angle if float(np.dot(a + b, inward)) > 0 else 2.0 * math.pi - angle


class Assembly:
    """A domain made of named regions that share boundaries (see the module docstring).

    Parameters
    ----------
    regions : ``{name: Polygon}`` (2D) or ``{name: Extrusion or Box}`` (3D), in order (the
        first-listed region is side ``a`` of an unnamed interface, and wins a particle where
        three regions meet).
    interfaces : optional ``{name: (a, b)}``: the name of the interface between regions ``a`` and
        ``b`` and its side order (the normal points from ``a`` into ``b``); pairs not listed that
        share boundary are named ``"<a>|<b>"``.
    tolerance : how far apart two regions' boundaries may be and still count as shared [m]
        (default ``1e-6`` times the largest extent of the assembly); also the overlap allowed.
    """

    dim = 2

    def __init__(self, regions: Mapping[str, Any], interfaces: Mapping[str, Sequence[str]] | None = None,
                 tolerance: float | None = None):
        shapely = _shapely()
        if not isinstance(regions, Mapping) or not regions:
            raise InputError("regions: give at least one region, as {name: fossph.shapes.Polygon}")
        first = next(iter(regions.values()))
        kind = Extrusion if isinstance(first, Extrusion) else Polygon
        for name, poly in regions.items():
            _check_region_name(name)
            if not isinstance(poly, kind):
                want = "Extrusion or Box (as the first region)" if kind is Extrusion else "Polygon"
                raise InputError(f"regions.{name}: expected a fossph.shapes {want}, got {type(poly).__name__}")
        self.layers: list[tuple[str, float, float]] | None = None
        self.section: Assembly | Polygon | None = None
        if kind is Extrusion:
            self._init3(dict(regions), interfaces, tolerance)
            return
        #: the regions: ``{name: Polygon}`` (2D) or ``{name: Extrusion}`` (3D)
        self.regions: dict[str, Any] = dict(regions)
        self.names = list(self.regions)
        polys = [p for p in self.regions.values() if isinstance(p, Polygon)]
        lo = np.min([p.bounds[0] for p in polys], axis=0)
        hi = np.max([p.bounds[1] for p in polys], axis=0)
        if tolerance is None:
            tol = TOLERANCE * float(np.max(hi - lo))
        else:
            try:
                tol = float(tolerance)
            except (TypeError, ValueError):
                raise InputError(f"tolerance must be a positive number, got {tolerance!r}") from None
            if not (math.isfinite(tol) and tol > 0):
                raise InputError(f"tolerance must be positive and finite, got {tolerance!r}")
        self.tolerance = tol
        self._bounds = (lo, hi)
        for i, a in enumerate(self.names):
            for b in self.names[i + 1:]:
                ga, gb = self.regions[a].geometry, self.regions[b].geometry
                overlap = float(shapely.intersection(ga, gb).area)
                if overlap > tol * min(ga.length, gb.length):
                    raise InputError(f"regions {a!r} and {b!r} overlap (area {overlap:.4g}); regions may "
                                     "share boundaries but not overlap")
        self.geometry = shapely.union_all([p.geometry for p in polys])
        shapely.prepare(self.geometry)
        self._outline = shapely.boundary(self.geometry)
        shapely.prepare(self._outline)

        # refine every ring at the other regions' vertices on it, then label each piece
        verts = [np.vstack([r.vertices for r in p.rings]) for p in polys]
        pieces: list[list[tuple[np.ndarray, list[str], list[int], bool]]] = []
        shared: dict[tuple[int, int], float] = {}
        for r, poly in enumerate(polys):
            others = np.vstack([verts[s] for s in range(len(polys)) if s != r]) if len(polys) > 1 else np.zeros((0, 2))
            rings = []
            for ring in poly.rings:
                v, names = _refine(ring.vertices, ring.names, others, tol)
                mid = 0.5 * (v + np.roll(v, -1, axis=0))
                length = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
                side = np.full(v.shape[0], -1)
                for s, other in enumerate(polys):
                    if s == r:
                        continue
                    near = (side < 0) & (other.distance(mid) <= tol)
                    side[near] = s
                    if near.any():
                        key = (min(r, s), max(r, s))
                        shared[key] = shared.get(key, 0.0) + float(length[near].sum())
                rings.append((v, names, [int(s) for s in side], ring.hole))
            pieces.append(rings)

        # boundaries that run side by side just beyond the tolerance: the user's geometry differs
        # (circles of other segment counts), not a domain with a gap
        for i, a in enumerate(self.names):
            for j in range(i + 1, len(self.names)):
                ga, gb = polys[i].geometry, polys[j].geometry
                if (i, j) in shared or float(shapely.distance(ga, gb)) > NEAR * tol:
                    continue
                close = float(shapely.intersection(shapely.boundary(ga), shapely.buffer(shapely.boundary(gb), NEAR * tol)).length)
                if close > 0.01 * min(ga.length, gb.length):
                    raise InputError(f"regions {a!r} and {self.names[j]!r} run within {NEAR * tol:.3g} of each other "
                                     f"along a length {close:.3g} but share no boundary within tolerance {tol:.3g}; "
                                     "give them matching vertices or a larger tolerance")

        # interface names and sides
        self.sides: dict[str, tuple[str, str]] = {}
        pair_name: dict[tuple[int, int], str] = {}
        for iname, sides in (interfaces or {}).items():
            if not isinstance(iname, str) or not iname.strip() or any(ch in iname for ch in "\n\r\t"):
                raise InputError(f"interfaces: name {iname!r} must be a non-empty single-line string")
            if isinstance(sides, str) or not isinstance(sides, Sequence) or len(sides) != 2:
                raise InputError(f"interfaces.{iname}: expected the two regions [a, b], got {sides!r}")
            for side_name in sides:
                if side_name not in self.regions:
                    raise InputError(f"interfaces.{iname}: {side_name!r} is not a region "
                                     f"(regions: {', '.join(self.names)})")
            ia, ib = self.names.index(sides[0]), self.names.index(sides[1])
            if ia == ib:
                raise InputError(f"interfaces.{iname}: the two sides must be different regions, got {sides[0]!r} twice")
            key = (min(ia, ib), max(ia, ib))
            if key not in shared:
                raise InputError(f"interfaces.{iname}: regions {sides[0]!r} and {sides[1]!r} share no boundary "
                                 f"(within tolerance {tol:.3g})")
            if key in pair_name:
                raise InputError(f"interfaces.{iname}: regions {sides[0]!r} and {sides[1]!r} already have the "
                                 f"interface {pair_name[key]!r}")
            pair_name[key] = iname
            self.sides[iname] = (sides[0], sides[1])
        for key in sorted(shared):
            if key not in pair_name:
                name = f"{self.names[key[0]]}|{self.names[key[1]]}"
                if name in self.sides:
                    raise InputError(f"interfaces.{name}: names the interface of other regions")
                pair_name[key] = name
                self.sides[name] = (self.names[key[0]], self.names[key[1]])
        walls = [n for rings in pieces for (_, names, side, _) in rings for n, s in zip(names, side) if s < 0]
        self.wall_names = list(dict.fromkeys(walls))
        clash = sorted(set(self.wall_names) & set(self.sides))
        if clash:
            raise InputError(f"interfaces.{clash[0]}: also the name of a wall")

        self._rings: list[list[Ring]] = []
        for r, rings in enumerate(pieces):
            labelled = []
            for v, names, sides_of, hole in rings:
                labels = [n if s < 0 else pair_name[(min(r, s), max(r, s))] for n, s in zip(names, sides_of)]
                labelled.append(Polygon._ring(v, labels, hole))
            self._rings.append(labelled)

    def _init3(self, regions: dict[str, Extrusion], interfaces, tolerance) -> None:
        """3D: extrusions side by side over one z range, or one cross-section stacked along z."""
        shapely = _shapely()
        self.dim = 3
        self.regions = regions
        self.names = list(regions)
        exts = list(regions.values())
        lo = np.min([e.bounds[0] for e in exts], axis=0)
        hi = np.max([e.bounds[1] for e in exts], axis=0)
        self._bounds = (lo, hi)
        scale = TOLERANCE * float(np.max(hi - lo))
        tol = scale if tolerance is None else float(tolerance)
        if not (math.isfinite(tol) and tol > 0):
            raise InputError(f"tolerance must be positive and finite, got {tolerance!r}")
        self.tolerance = tol
        same_z = all(abs(e.z0 - exts[0].z0) <= tol and abs(e.z1 - exts[0].z1) <= tol for e in exts)
        g0 = exts[0].polygon.geometry
        same_section = all(float(shapely.symmetric_difference(e.polygon.geometry, g0).area) <= tol * g0.length
                           for e in exts)
        caps = [n for e in exts for n in (e.bottom, e.top)]
        if same_z and len(exts) > 1 or len(exts) == 1:
            self.section = Assembly({n: e.polygon for n, e in regions.items()}, interfaces, tol)
            self.sides = dict(self.section.sides)
            self.wall_names = list(dict.fromkeys(self.section.wall_names + caps))
            self.z = (exts[0].z0, exts[0].z1)
        elif same_section:
            order = sorted(range(len(exts)), key=lambda i: exts[i].z0)
            for i, j in zip(order, order[1:]):
                a, b = self.names[i], self.names[j]
                if exts[j].z0 < exts[i].z1 - tol:
                    raise InputError(f"regions {a!r} and {b!r} overlap (z {exts[j].z0:g} < {exts[i].z1:g}); "
                                     "regions may share boundaries but not overlap")
                if exts[j].z0 > exts[i].z1 + tol:
                    raise InputError(f"regions {a!r} and {b!r} leave a gap in z ({exts[i].z1:g} to {exts[j].z0:g}); "
                                     "stacked regions must touch")
            self.layers = [(self.names[i], exts[i].z0, exts[i].z1) for i in order]
            self.section = exts[0].polygon
            touching = {frozenset((self.layers[k][0], self.layers[k + 1][0])) for k in range(len(order) - 1)}
            self.sides = {}
            named: set[frozenset] = set()
            for iname, pair in (interfaces or {}).items():
                if isinstance(pair, str) or not isinstance(pair, Sequence) or len(pair) != 2:
                    raise InputError(f"interfaces.{iname}: expected the two regions [a, b], got {pair!r}")
                for side_name in pair:
                    if side_name not in regions:
                        raise InputError(f"interfaces.{iname}: {side_name!r} is not a region "
                                         f"(regions: {', '.join(self.names)})")
                if frozenset(pair) not in touching:
                    raise InputError(f"interfaces.{iname}: regions {pair[0]!r} and {pair[1]!r} share no boundary "
                                     f"(within tolerance {tol:.3g})")
                named.add(frozenset(pair))
                self.sides[str(iname)] = (pair[0], pair[1])
            for k in range(len(order) - 1):
                pair = (self.layers[k][0], self.layers[k + 1][0])
                if frozenset(pair) not in named:
                    a, b = sorted(pair, key=self.names.index)
                    self.sides[f"{a}|{b}"] = (a, b)
            walls = [n for e in exts for n in e.polygon.wall_names]
            self.wall_names = list(dict.fromkeys(walls + [exts[order[0]].bottom, exts[order[-1]].top]))
        else:
            raise InputError("regions: a 3D assembly needs its extrusions side by side over one z range or "
                             "stacked along z with one cross-section (other arrangements are not supported)")
        clash = sorted(set(self.wall_names) & set(self.sides))
        if clash:
            raise InputError(f"interfaces.{clash[0]}: also the name of a wall")

    # -- geometry queries ---------------------------------------------------------------
    @property
    def interface_names(self) -> list[str]:
        return list(self.sides)

    @property
    def region_rings(self) -> dict[str, list[Ring]]:
        """Each region's rings refined where other regions touch them, every edge named by its wall
        or its interface."""
        return dict(zip(self.names, self._rings))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._bounds[0].copy(), self._bounds[1].copy()

    @property
    def interface_length(self) -> float:
        """Total length (2D) or area (3D) of the interfaces (each shared piece once)."""
        if self.dim == 3:
            if isinstance(self.section, Assembly):
                return self.section.interface_length * (self.z[1] - self.z[0])
            assert self.layers is not None and isinstance(self.section, Polygon)
            return self.section.area * (len(self.layers) - 1)
        total = 0.0
        for rname, rings in zip(self.names, self._rings):
            for ring in rings:
                e = np.linalg.norm(np.roll(ring.vertices, -1, axis=0) - ring.vertices, axis=1)
                total += sum(float(ln) for ln, nm in zip(e, ring.names)
                             if nm in self.sides and self.sides[nm][0] == rname)
        return total

    @property
    def area(self) -> float:
        """Area (2D) or volume (3D): the sum over the regions."""
        return float(sum(p.area if isinstance(p, Polygon) else p.volume for p in self.regions.values()))

    volume = area

    @property
    def outline_measure(self) -> float:
        """Length (2D) or area (3D) of the walls."""
        if self.dim == 2:
            return float(self.geometry.length)
        sec = self.section
        assert sec is not None
        lo, hi = self._bounds
        perimeter = float(sec.geometry.length)
        return 2.0 * sec.area + perimeter * float(hi[2] - lo[2])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: strictly inside the whole domain (interfaces are inside)."""
        p = np.asarray(points, dtype=float)
        if self.dim == 3:
            assert self.section is not None
            lo, hi = self._bounds
            return self.section.contains(p[:, :2]) & (p[:, 2] > lo[2]) & (p[:, 2] < hi[2])
        shapely = _shapely()
        return shapely.contains_xy(self.geometry, p[:, 0], p[:, 1])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(m,) distance to the domain's outer boundary (its walls)."""
        p = np.asarray(points, dtype=float)
        if self.dim == 3:
            assert self.section is not None
            lo, hi = self._bounds
            return np.minimum(self.section.distance(p[:, :2]), np.minimum(np.abs(p[:, 2] - lo[2]), np.abs(hi[2] - p[:, 2])))
        shapely = _shapely()
        return shapely.distance(self._outline, shapely.points(p[:, :2]))

    # -- boundary and interface particles ------------------------------------------------
    def boundary_points(self, size: SizeFunction):
        """Wall and interface particles (see the module docstring).

        Returns ``(x (m, 2), length (m,), walls, faces, member)``: ``walls`` and ``faces`` lists of
        ``(particle, name, normal (2,))`` for walls and interfaces, ``member`` (m, regions) bool.
        """
        tol = self.tolerance
        nreg = len(self.names)
        xs: list[np.ndarray] = []
        lens: list[float] = []
        walls: list[tuple[int, str, np.ndarray]] = []
        faces: list[tuple[int, str, np.ndarray]] = []
        member: list[np.ndarray] = []
        corners: list[tuple[np.ndarray, float, int, Ring, int, list]] = []
        for r, rings in enumerate(self._rings):
            skip = frozenset(n for n, (_, b) in self.sides.items() if b == self.names[r])
            corner = math.radians(self.regions[self.names[r]].corner_angle)
            for ring in rings:
                x, ln, ent, nv = _ring_points(ring, size, corner, skip, frozenset(self.sides))
                at = {tuple(p): i for i, p in enumerate(ring.vertices)}
                runs = x.shape[0] - nv
                by_point: dict[int, list] = {}
                for p, name, nrm in ent:
                    by_point.setdefault(p, []).append((name, nrm))
                for p in range(x.shape[0]):
                    if p >= runs:
                        corners.append((x[p], float(ln[p]), r, ring, at[tuple(x[p])], by_point.get(p, [])))
                        continue
                    idx = len(xs)
                    xs.append(x[p])
                    lens.append(float(ln[p]))
                    m = np.zeros(nreg, dtype=bool)
                    m[r] = True
                    for name, nrm in by_point[p]:
                        if name in self.sides:
                            faces.append((idx, name, nrm))
                            m[self.names.index(self.sides[name][1])] = True
                        else:
                            walls.append((idx, name, nrm))
                    member.append(m)
        if corners:
            pos = np.array([c[0] for c in corners])
            groups: dict[int, list[int]] = {}
            for i, near in enumerate(cKDTree(pos).query_ball_point(pos, r=tol)):
                groups.setdefault(min(near), []).append(i)
            for rep, members in groups.items():
                idx = len(xs)
                xs.append(pos[rep])
                lens.append(sum(corners[i][1] for i in members))
                self._corner(idx, [corners[i] for i in members], walls, faces, member)
        return np.array(xs).reshape(-1, 2), np.array(lens), walls, faces, np.array(member).reshape(-1, nreg)

    def _corner(self, idx: int, records, walls, faces, member) -> None:
        """One particle for break vertices of several rings at one place (module docstring)."""
        nreg = len(self.names)
        regions = sorted({rec[2] for rec in records})
        wall_by_name: dict[str, list[tuple[int, np.ndarray]]] = {}
        angle = 0.0
        on_face: dict[str, np.ndarray] = {}
        for _, _, r, ring, i, ent in records:
            k = ring.vertices.shape[0]
            angle += _interior_angle(ring.vertices, ring.normal, i)
            mine = [(name, np.asarray(nrm, dtype=float)) for name, nrm in ent if name not in self.sides]
            if not mine:  # a smooth vertex from a wall to an interface: the polygon rule tags the interface
                mine = [(ring.names[e], ring.normal[e].copy()) for e in ((i - 1) % k, i)
                        if ring.names[e] not in self.sides][:1]
            for name, nrm in mine:
                wall_by_name.setdefault(name, []).append((r, nrm))
            for e in ((i - 1) % k, i):
                name = ring.names[e]
                if name in self.sides and self.sides[name][0] == self.names[r]:
                    on_face[name] = on_face.get(name, np.zeros(2)) + ring.normal[e]
        # side b of an interface whose side a has no break here (cannot happen for a shared piece)
        for _, _, r, ring, i, _ in records:
            k = ring.vertices.shape[0]
            for e in ((i - 1) % k, i):
                name = ring.names[e]
                if name in self.sides and name not in on_face and self.sides[name][1] == self.names[r]:
                    on_face[name] = -ring.normal[e]
        reentrant = angle > math.pi * (1 + 1e-6)
        for name, items in wall_by_name.items():
            from_regions = {r for r, _ in items}
            if reentrant and len(from_regions) > 1:
                total = np.sum([n for _, n in items], axis=0)
                walls.append((idx, name, total / np.linalg.norm(total)))
                continue
            kept: list[np.ndarray] = []
            for _, nrm in items:
                if not any(np.allclose(nrm, q, atol=1e-9) for q in kept):
                    kept.append(nrm)
                    walls.append((idx, name, nrm))
        m = np.zeros(nreg, dtype=bool)
        order = [n for n in self.sides if n in on_face]
        if order:
            name = order[0]
            nrm = on_face[name]
            faces.append((idx, name, nrm / np.linalg.norm(nrm)))
            for side in self.sides[name]:
                m[self.names.index(side)] = True
        else:
            m[regions[0]] = True
        member.append(m)
