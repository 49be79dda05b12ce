"""3D domains: boxes, polygons extruded along z, and closed triangle surfaces (STL/OBJ).

* :class:`Extrusion` -- a :class:`~fossph.shapes.polygon.Polygon` swept from
  ``z0`` to ``z1``; the side walls keep the polygon's edge names, the caps are
  named ``bottom`` / ``top`` (default ``"zmin"`` / ``"zmax"``).
* :class:`Box` -- an extruded rectangle with walls ``xmin ... zmax``, the names of
  :func:`fossph.box`.
* :class:`Surface` -- the solid enclosed by a closed (watertight, consistently
  oriented) triangle surface, from vertices and faces, a trimesh object or an
  STL/OBJ file (:func:`read_surface`). Faces are grouped into named regions: the
  part names of a multi-solid STL or a multi-object OBJ, and/or selectors given
  by the caller. An open or non-manifold surface is a one-line
  :class:`~fossph.errors.InputError`.

Containment in a :class:`Surface` casts one ray per lattice column along +z and
counts crossings (parity); a column through an edge or a vertex is resolved by a
fixed symbolic perturbation, so every crossing is counted exactly once.
Self-intersecting surfaces are not detected.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .polygon import Polygon

SizeFunction = Callable[[np.ndarray], np.ndarray]

#: default region name of faces no selector claims
SURFACE = "surface"


class Extrusion:
    """A polygon extruded along z from ``z0`` to ``z1`` (3D domain).

    Side walls carry the polygon's wall names (normals ``(n_x, n_y, 0)``); the caps
    are the walls ``bottom`` (normal ``-z``) and ``top`` (``+z``). Rim particles,
    where a side wall meets a cap, belong to both, as at a box edge.
    """

    dim = 3

    def __init__(self, polygon: Polygon, z0: float, z1: float, bottom: str = "zmin", top: str = "zmax"):
        if not isinstance(polygon, Polygon):
            raise InputError("extrusion: polygon must be a fossph.shapes.Polygon")
        if not (np.isfinite(z0) and np.isfinite(z1) and z1 > z0):
            raise InputError(f"extrusion: need finite z0 < z1, got [{z0!r}, {z1!r}]")
        for name in (bottom, top):
            if not isinstance(name, str) or not name.strip():
                raise InputError(f"extrusion: cap name {name!r} must be a non-empty string")
        if bottom == top:
            raise InputError(f"extrusion: bottom and top caps need different names, both are {bottom!r}")
        clash = {bottom, top} & set(polygon.wall_names)
        if clash:
            raise InputError(f"extrusion: cap name {sorted(clash)[0]!r} is also a side-wall name")
        self.polygon = polygon
        self.z0, self.z1 = float(z0), float(z1)
        self.bottom, self.top = bottom, top

    @property
    def wall_names(self) -> list[str]:
        return self.polygon.wall_names + [self.bottom, self.top]

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.polygon.bounds
        return np.append(lo, self.z0), np.append(hi, self.z1)

    @property
    def volume(self) -> float:
        return self.polygon.area * (self.z1 - self.z0)

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        return self.polygon.contains(p[:, :2]) & (p[:, 2] > self.z0) & (p[:, 2] < self.z1)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the boundary for points inside (a lower bound outside)."""
        p = np.asarray(points, dtype=float)
        return np.minimum(self.polygon.distance(p[:, :2]), np.minimum(np.abs(p[:, 2] - self.z0), np.abs(self.z1 - p[:, 2])))


class Box(Extrusion):
    """The axis-aligned box ``[lower, upper]`` with walls ``xmin, xmax, ymin, ymax, zmin, zmax``."""

    def __init__(self, lower=(0.0, 0.0, 0.0), upper=(1.0, 1.0, 1.0)):
        lo = np.asarray(lower, dtype=float).reshape(-1)
        hi = np.asarray(upper, dtype=float).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & np.isfinite(hi)) or np.any(hi <= lo):
            raise InputError(f"box: need finite 3D corners with lower < upper, got {lower!r}, {upper!r}")
        rect = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
        poly = Polygon(rect, names={"ymin": [0], "xmax": [1], "ymax": [2], "xmin": [3]})
        super().__init__(poly, lo[2], hi[2], bottom="zmin", top="zmax")


def rectangle_polygon(lower=(0.0, 0.0), upper=(1.0, 1.0)) -> Polygon:
    """The rectangle ``[lower, upper]`` as a polygon with walls ``xmin, xmax, ymin, ymax``."""
    lo = np.asarray(lower, dtype=float).reshape(-1)
    hi = np.asarray(upper, dtype=float).reshape(-1)
    if lo.shape != (2,) or hi.shape != (2,) or np.any(hi <= lo):
        raise InputError(f"rectangle: need 2D corners with lower < upper, got {lower!r}, {upper!r}")
    rect = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return Polygon(rect, names={"ymin": [0], "xmax": [1], "ymax": [2], "xmin": [3]})


# ------------------------------------------------------------------------------ surfaces
def _trimesh():
    try:
        import trimesh
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("surface domains need trimesh: pip install 'fossph[geometry]'") from None
    return trimesh


Selector = Callable[[np.ndarray, np.ndarray], np.ndarray] | Mapping


def _select(selector, name: str, centroid: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Faces claimed by a region selector: a callable ``(centroids, normals) -> mask``, or a
    mapping with ``normal`` (+ ``angle`` in degrees, default 10) and/or ``lower``/``upper``
    (a box the face centroid must lie in)."""
    m = centroid.shape[0]
    if callable(selector):
        mask = np.asarray(selector(centroid, normal))
        if mask.shape != (m,):
            raise InputError(f"surface region {name!r}: the selector must return a ({m},) mask")
        return mask.astype(bool)
    if not isinstance(selector, Mapping):
        raise InputError(f"surface region {name!r}: a selector is a callable or a mapping, got {selector!r}")
    unknown = set(selector) - {"normal", "angle", "lower", "upper"}
    if unknown or not selector:
        raise InputError(f"surface region {name!r}: selector keys are normal, angle, lower, upper "
                         f"(got {sorted(map(str, selector))})")
    mask = np.ones(m, dtype=bool)
    if "normal" in selector:
        nrm = np.asarray(selector["normal"], dtype=float).reshape(-1)
        if nrm.shape != (3,) or not np.linalg.norm(nrm) > 0:
            raise InputError(f"surface region {name!r}: normal must be a nonzero 3-vector")
        angle = float(selector.get("angle", 10.0))
        mask &= normal @ (nrm / np.linalg.norm(nrm)) >= math.cos(math.radians(angle))
    if "lower" in selector or "upper" in selector:
        lo = np.asarray(selector.get("lower", [-np.inf] * 3), dtype=float).reshape(-1)
        hi = np.asarray(selector.get("upper", [np.inf] * 3), dtype=float).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,):
            raise InputError(f"surface region {name!r}: lower/upper must be 3-vectors")
        mask &= np.all((centroid >= lo) & (centroid <= hi), axis=1)
    return mask


class Surface:
    """The solid enclosed by a closed triangle surface (3D domain).

    Parameters
    ----------
    vertices : ``(nv, 3)`` coordinates; faces : ``(nf, 3)`` vertex indices.
    face_names : optional ``(nf,)`` region name per face (default ``"surface"``).
    regions : optional mapping ``{name: selector}`` applied in order after
        ``face_names``; a selector claims faces (see :func:`_select`), a later one
        overrides an earlier one.
    crease_angle : faces meeting at more than this many degrees form a crease; normals are
        interpolated smoothly between faces only within creases.
    """

    dim = 3

    def __init__(self, vertices, faces, face_names=None, regions: Mapping | None = None,
                 crease_angle: float = 30.0):
        trimesh = _trimesh()
        try:
            v = np.asarray(vertices, dtype=float)
            f = np.asarray(faces)
        except (TypeError, ValueError):
            raise InputError("surface: vertices must be (nv, 3) numbers and faces (nf, 3) integers") from None
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 4:
            raise InputError(f"surface: need vertices (nv, 3) and at least 4 faces (nf, 3), got {v.shape}, {f.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError("surface: vertices contain NaN or inf")
        if f.dtype.kind not in "iu" or f.min() < 0 or f.max() >= v.shape[0]:
            raise InputError(f"surface: face indices must be integers in 0..{v.shape[0] - 1}")
        names = np.full(f.shape[0], SURFACE, dtype=object) if face_names is None else np.asarray(face_names, dtype=object)
        if names.shape != (f.shape[0],):
            raise InputError(f"surface: face_names needs one name per face ({f.shape[0]})")
        mesh = trimesh.Trimesh(v, f, process=True, validate=False)
        keep = mesh.nondegenerate_faces(height=1e-12 * max(float(np.ptp(v, axis=0).max()), 1e-300))
        if not np.all(keep):
            # degenerate (zero-area) faces carry no surface; dropping them keeps the rest closed
            names = names[keep]
            mesh.update_faces(keep)
        if not mesh.is_watertight:
            edges = mesh.edges_sorted
            _, counts = np.unique(edges, axis=0, return_counts=True)
            bad = int(np.sum(counts != 2))
            raise InputError(f"surface is not watertight: {bad} open or non-manifold edges; close the surface")
        if not mesh.is_winding_consistent:
            raise InputError("surface faces are not consistently oriented (some normals point in, some out)")
        if mesh.volume < 0:
            mesh.invert()
        if not mesh.volume > 0:
            raise InputError("surface encloses zero volume")
        self.mesh = mesh
        self.vertices = np.asarray(mesh.vertices, dtype=float)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)
        self.areas = np.asarray(mesh.area_faces, dtype=float)
        tri = self.vertices[self.faces]
        self.centroids = tri.mean(axis=1)
        names = names.copy()
        for rname, selector in (regions or {}).items():
            if not isinstance(rname, str) or not rname.strip():
                raise InputError(f"surface: region name {rname!r} must be a non-empty string")
            names[_select(selector, rname, self.centroids, self.face_normals)] = rname
        self.face_names = names
        self._corner_normals = self._crease_normals(math.radians(crease_angle))
        self._centroid_tree = cKDTree(self.centroids)

    @classmethod
    def from_trimesh(cls, mesh, face_names=None, regions=None, crease_angle: float = 30.0) -> "Surface":
        return cls(mesh.vertices, mesh.faces, face_names, regions, crease_angle)

    @property
    def wall_names(self) -> list[str]:
        return list(dict.fromkeys(self.face_names.tolist()))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def volume(self) -> float:
        return float(self.mesh.volume)

    def _crease_normals(self, crease: float) -> np.ndarray:
        """(nf, 3, 3) normal at each face corner: area-weighted mean of the normals of the faces
        round that vertex that lie within the crease angle of this face."""
        nf = self.faces.shape[0]
        vf = np.asarray(self.mesh.vertex_faces)  # (nv, maxdeg), -1 padded
        cos_c = math.cos(crease)
        out = np.zeros((nf, 3, 3))
        for c in range(3):
            adj = vf[self.faces[:, c]]                        # (nf, maxdeg)
            valid = adj >= 0
            adj_safe = np.where(valid, adj, 0)
            nrm = self.face_normals[adj_safe]                 # (nf, maxdeg, 3)
            dots = np.einsum("fkd,fd->fk", nrm, self.face_normals)
            w = np.where(valid & (dots >= cos_c), self.areas[adj_safe], 0.0)
            s = np.einsum("fk,fkd->fd", w, nrm)
            length = np.linalg.norm(s, axis=1, keepdims=True)
            out[:, c] = np.where(length > 0, s / np.where(length > 0, length, 1.0), self.face_normals)
        return out

    # -- queries -------------------------------------------------------------------------
    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: inside the closed surface (ray parity along +z, one ray per distinct (x, y))."""
        p = np.asarray(points, dtype=float)
        if p.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        xy, col = np.unique(p[:, :2], axis=0, return_inverse=True)
        col = col.ravel()
        ccol, cz = _column_crossings(self.vertices, self.faces, xy)
        lo, hi = self.bounds
        span = (hi[2] - lo[2]) * 1.001 + 1e-300
        key_c = ccol + np.clip((cz - lo[2] + 1e-3 * span) / (1.002 * span), 0.0, 0.999999)
        key_c.sort()
        key_p = col + np.clip((p[:, 2] - lo[2] + 1e-3 * span) / (1.002 * span), 0.0, 0.999999)
        below = np.searchsorted(key_c, key_p) - np.searchsorted(key_c, col.astype(float))
        return (below % 2) == 1

    def distance(self, points: np.ndarray, near: int = 12) -> np.ndarray:
        """(m,) distance to the surface: exact to the ``near`` faces whose centroids are nearest,
        a close upper bound where a closer face has a far centroid (large faces)."""
        p = np.asarray(points, dtype=float)
        k = min(near, self.faces.shape[0])
        _, idx = self._centroid_tree.query(p, k=k)
        idx = idx.reshape(p.shape[0], k)
        return self._face_distance(p, idx)

    def _face_distance(self, p: np.ndarray, idx: np.ndarray) -> np.ndarray:
        best = np.full(p.shape[0], np.inf)
        tri = self.vertices[self.faces]
        for c in range(idx.shape[1]):
            t = tri[idx[:, c]]
            q = closest_point_on_triangle(p, t[:, 0], t[:, 1], t[:, 2])
            best = np.minimum(best, np.linalg.norm(p - q, axis=1))
        return best

    def boundary_points(self, size: SizeFunction, rng: np.random.Generator | None = None):
        """Particles on the surface at the local spacing ``size(x)`` (maximal Poisson-disk sample).

        Returns ``(x (m, 3), area (m,), entries)``: the area each particle stands for and
        ``(particle, region name, normal)`` entries with the crease-aware interpolated normal.
        """
        rng = np.random.default_rng(0) if rng is None else rng
        total = float(self.areas.sum())
        d_face = np.asarray(size(self.centroids), dtype=float)
        # dense candidates, ~6 per (0.85 d)^2, then a maximal set with pairwise distance >= 0.85 d
        density = 6.0 / (0.85 * d_face) ** 2
        expected = self.areas * density
        count = np.floor(expected + rng.random(expected.size)).astype(np.int64)
        face = np.repeat(np.arange(self.faces.shape[0]), count)
        if face.size < 4:
            raise InputError("surface: spacing is too coarse for this surface (fewer than 4 surface particles)")
        r1 = np.sqrt(rng.random(face.size))
        r2 = rng.random(face.size)
        bary = np.column_stack([1 - r1, r1 * (1 - r2), r1 * r2])
        tri = self.vertices[self.faces[face]]
        x = np.einsum("mc,mcd->md", bary, tri)
        d = np.asarray(size(x), dtype=float)
        keep = poisson_disk_thin(x, 0.85 * d, rng)
        x, face, bary, d = x[keep], face[keep], bary[keep], d[keep]
        nrm = np.einsum("mc,mcd->md", bary, self._corner_normals[face])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        w = d**2
        area = total * w / w.sum()
        names = self.face_names[face]
        entries = [(np.flatnonzero(names == n), n, nrm[names == n]) for n in dict.fromkeys(names.tolist())]
        return x, area, entries


def closest_point_on_triangle(p, a, b, c):
    """Closest points on triangles ``abc`` to points ``p``; all arrays ``(m, 3)`` (Ericson 2005, 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("md,md->m", ab, ap)
    d2 = np.einsum("md,md->m", ac, ap)
    bp = p - b
    d3 = np.einsum("md,md->m", ab, bp)
    d4 = np.einsum("md,md->m", ac, bp)
    cp = p - c
    d5 = np.einsum("md,md->m", ab, cp)
    d6 = np.einsum("md,md->m", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        out = a + v[:, None] * ab + w[:, None] * ac                     # inside the face
        # edge regions
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t_bc = np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0.0)
        e_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    out = np.where(e_bc[:, None], b + t_bc[:, None] * (c - b), out)
    out = np.where(e_ac[:, None], a + t_ac[:, None] * ac, out)
    out = np.where(e_ab[:, None], a + t_ab[:, None] * ab, out)
    # vertex regions take precedence
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    return out


def _column_crossings(vertices: np.ndarray, faces: np.ndarray, xy: np.ndarray):
    """Crossings of vertical lines through ``xy`` (nc, 2) with the triangles: ``(column, z)`` arrays.

    Edge and vertex hits follow the perturbation ``(x, y) + (eps, eps^2)``: a point on an
    edge counts for the triangle the perturbed point falls in, so shared edges and vertices
    are counted once (closed surfaces give an even number of crossings per column).
    """
    tri = vertices[faces]                                   # (nf, 3, 3)
    lo_t = tri[:, :, :2].min(axis=1)
    hi_t = tri[:, :, :2].max(axis=1)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    nc = xy.shape[0]
    ext = np.median(hi_t - lo_t, axis=0).max()
    span = max(float((hi - lo).max()), 1e-300)
    cell = max(ext, span / max(math.sqrt(nc) / 2.0, 1.0), span * 1e-6)
    ncell = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64) + 1, 1)
    cxy = np.floor((xy - lo) / cell).astype(np.int64)
    cid = cxy[:, 0] * ncell[1] + cxy[:, 1]
    order = np.argsort(cid, kind="stable")
    start = np.searchsorted(cid[order], np.arange(ncell[0] * ncell[1] + 1))
    # triangle -> overlapping cells
    t0 = np.clip(np.floor((lo_t - lo) / cell).astype(np.int64), 0, ncell - 1)
    t1 = np.clip(np.floor((hi_t - lo) / cell).astype(np.int64), 0, ncell - 1)
    inside = np.all(hi_t >= lo, axis=1) & np.all(lo_t <= hi, axis=1)
    nx = np.where(inside, t1[:, 0] - t0[:, 0] + 1, 0)
    ny = np.where(inside, t1[:, 1] - t0[:, 1] + 1, 0)
    per = nx * ny
    tri_id = np.repeat(np.arange(faces.shape[0]), per)
    local = np.arange(tri_id.size) - np.repeat(np.cumsum(per) - per, per)
    cx = t0[tri_id, 0] + local // ny[tri_id]
    cy = t0[tri_id, 1] + local % ny[tri_id]
    cells = cx * ncell[1] + cy
    cnt = start[cells + 1] - start[cells]
    pt = np.repeat(tri_id, cnt)
    pc = order[np.repeat(start[cells], cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))]
    # edge tests with the symbolic perturbation
    P = xy[pc]
    T = tri[pt]
    area2 = ((T[:, 1, 0] - T[:, 0, 0]) * (T[:, 2, 1] - T[:, 0, 1])
             - (T[:, 1, 1] - T[:, 0, 1]) * (T[:, 2, 0] - T[:, 0, 0]))
    orient = np.sign(area2)
    ok = orient != 0
    ws = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        A, B = T[:, a, :2], T[:, b, :2]
        # canonical order (lexicographic) so both triangles of an edge evaluate the same expression
        swap = (A[:, 0] > B[:, 0]) | ((A[:, 0] == B[:, 0]) & (A[:, 1] > B[:, 1]))
        C0 = np.where(swap[:, None], B, A)
        C1 = np.where(swap[:, None], A, B)
        val = (C1[:, 0] - C0[:, 0]) * (P[:, 1] - C0[:, 1]) - (C1[:, 1] - C0[:, 1]) * (P[:, 0] - C0[:, 0])
        dy = C1[:, 1] - C0[:, 1]
        pert = np.where(dy != 0, -np.sign(dy), 1.0)        # side of the perturbed point where val == 0
        s = np.where(val != 0, np.sign(val), pert)
        s = np.where(swap, -s, s)                          # orientation of the edge as in the triangle
        ok &= s == orient
        ws.append(np.abs(val))
    # barycentric z of the crossing: weight of vertex c is |edge ab| value over the total
    wa, wb, wc = ws[1], ws[2], ws[0]   # opposite edges: bc -> a, ca -> b, ab -> c
    tot = wa + wb + wc
    tot = np.where(tot > 0, tot, 1.0)
    z = (wa * T[:, 0, 2] + wb * T[:, 1, 2] + wc * T[:, 2, 2]) / tot
    return pc[ok], z[ok]


def poisson_disk_thin(x: np.ndarray, radius: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices of a maximal subset of ``x`` (m, dim) with ``|x_i - x_j| >= (r_i + r_j) / 2``.

    Parallel greedy (Luby) rounds with random priorities: a candidate is taken when it
    outranks every live candidate in conflict with it; its conflicts are then removed.
    """
    m = x.shape[0]
    tree = cKDTree(x)
    pairs = tree.query_pairs(r=float(radius.max()), output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    r = np.linalg.norm(x[a] - x[b], axis=1)
    conflict = r < 0.5 * (radius[a] + radius[b])
    a, b = a[conflict], b[conflict]
    pri = rng.permutation(m).astype(np.int64)
    live = np.ones(m, dtype=bool)
    taken = np.zeros(m, dtype=bool)
    while live.any():
        both = live[a] & live[b]
        a, b = a[both], b[both]
        best = np.full(m, -1, dtype=np.int64)
        np.maximum.at(best, a, pri[b])
        np.maximum.at(best, b, pri[a])
        win = live & (pri > best)
        taken |= win
        live &= ~win
        lose = np.zeros(m, dtype=bool)
        lose[b[win[a]]] = True
        lose[a[win[b]]] = True
        live &= ~lose
    return np.flatnonzero(taken)


def _surface_source(p: Path, suffix: str):
    """What to hand trimesh: a binary STL with its free-text header blanked, else the path.

    A file that is neither a binary STL nor UTF-8 text is refused here: trimesh would guess its
    encoding with an optional package (charset_normalizer) instead of reporting a bad file.
    """
    try:
        data = p.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read surface file {p}: {err.strerror or err}") from None
    if suffix == ".stl" and len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
        import io

        return io.BytesIO(b" " * 80 + data[80:]), "stl"  # the 80-byte header is free text, unused
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"cannot read surface file {p}: not a binary STL and not UTF-8 text "
                         f"(byte {err.start} is 0x{data[err.start]:02x})") from None
    return p, None


def read_surface(path, regions: Mapping | None = None, crease_angle: float = 30.0) -> Surface:
    """A :class:`Surface` from an STL (ASCII or binary) or OBJ file via trimesh.

    The parts of a multi-solid STL or a multi-object OBJ become regions named after
    the parts; ``regions`` selectors are applied afterwards.
    """
    trimesh = _trimesh()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"surface file {p} does not exist")
    suffix = p.suffix.lower()
    if suffix not in (".stl", ".obj"):
        raise InputError(f"surface file {p}: unknown format {suffix!r} (use .stl or .obj)")
    source, kind = _surface_source(p, suffix)
    try:
        loaded = trimesh.load(source, file_type=kind, force=None, process=False,
                              **({"group_material": False, "split_object": True} if suffix == ".obj" else {}))
    except Exception as err:  # trimesh raises assorted errors on bad files
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InputError(f"cannot read surface file {p}: {msg}") from None
    if isinstance(loaded, trimesh.Scene):
        parts = [(name, g) for name, g in loaded.geometry.items() if isinstance(g, trimesh.Trimesh)]
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [(None, loaded)]
    else:
        parts = []
    parts = [(n, g) for n, g in parts if len(g.faces)]
    if not parts:
        raise InputError(f"surface file {p} holds no triangles")
    if suffix == ".obj" and len(parts) == 1:
        groups = _obj_groups(p)
        if groups is not None and len(groups) == len(parts[0][1].faces) and len(set(groups)) > 1:
            g = parts[0][1]
            try:
                return Surface(g.vertices, g.faces, groups, regions, crease_angle)
            except InputError as err:
                raise InputError(f"{p}: {err}") from None
    verts, faces, names, off = [], [], [], 0
    for name, g in parts:
        verts.append(np.asarray(g.vertices, dtype=float))
        faces.append(np.asarray(g.faces, dtype=np.int64) + off)
        label = SURFACE if name is None or len(parts) == 1 else str(name)
        names.extend([label] * len(g.faces))
        off += len(g.vertices)
    try:
        return Surface(np.vstack(verts), np.vstack(faces), names, regions, crease_angle)
    except InputError as err:
        raise InputError(f"{p}: {err}") from None


def _obj_groups(path: Path) -> list[str] | None:
    """Region name of every triangle of an OBJ file from its ``o`` / ``g`` lines (polygons
    fan-triangulated as trimesh does), or None when the file cannot be read that way."""
    names: list[str] = []
    current = SURFACE
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                parts = line.split()
                if not parts:
                    continue
                if parts[0] in ("o", "g") and len(parts) > 1:
                    current = " ".join(parts[1:])
                elif parts[0] == "f":
                    names.extend([current] * max(len(parts) - 3, 0))
    except OSError:
        return None
    return names
