"""2D domains: polygons with holes, named edges, read from vertex lists, WKT or GeoJSON.

A :class:`Polygon` is one exterior ring and any number of hole rings. Every edge
carries a wall name (edge ``k`` of a ring runs from vertex ``k`` to vertex
``k + 1``); edges given the same name form one wall, so boundary conditions
attach to groups of edges, whole holes or single edges.

Validity, containment and distances use shapely (imported only when a polygon is
built). An invalid input (self-intersection, zero area, hole outside the
exterior, a repeated vertex) raises a one-line :class:`~fossph.errors.InputError`.

Boundary particles (:meth:`Polygon.boundary_points`)
----------------------------------------------------
Each ring is cut at its *break vertices*: the sharp ones (the direction turns by
more than ``corner_angle`` degrees, convex or re-entrant alike) and the ones where
the wall name changes. Between breaks, a run of edges is a polyline on which
particles are spread by arc length at the local spacing ``d`` (so a circle given
as a 512-gon gets about ``2 pi r / d`` particles, not 512). Along a run the
normal is interpolated between vertex normals (the bisector at smooth vertices),
which gives the normal of the underlying curve when a curve is given as many
short edges. At break vertices:

* a **convex corner** is one particle that belongs to the walls of both edges,
  carrying in each the normal of that edge (as the corners of
  :func:`fossph.rectangle`). If both edges have the same name, the particle
  appears twice in that wall, once with each normal. So at a corner Dirichlet
  wins, and two flux-type edges impose both normal components (``q = 0`` at an
  insulated corner, which is exact there);
* a **re-entrant corner** between edges of the *same* wall is one particle in that
  wall with the bisector normal (pointing out of the domain, into the notch), so a
  flux condition fixes one component only. Fixing both there forces ``q = 0`` where
  the true flux is singular (``r^(-1/3)`` at a 270-degree corner): on an L-shaped
  domain this doubled the error next to the corner (measured against scikit-fem; on a square
  hole too, issue 15: the largest error 0.022 -> 0.049 at d = 1/80). That the two-pass schemes
  lose order at re-entrant flux corners is not this rule's doing (docs/method.md).
  A re-entrant corner between *different* walls is treated as a convex corner, so
  that Dirichlet still wins there;
* a **smooth vertex where the name changes** belongs to the wall of the edge
  that *leaves* it (ring order), with the bisector normal.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

SizeFunction = Callable[[np.ndarray], np.ndarray]

#: default wall name of the exterior ring's unnamed edges
OUTER = "outer"


def _shapely():
    try:
        import shapely
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("polygon domains need shapely: pip install 'fossph[geometry]'") from None
    return shapely


def circle(center=(0.0, 0.0), radius: float = 1.0, segments: int = 512) -> np.ndarray:
    """Vertices ``(segments, 2)`` of a regular polygon inscribed in a circle, counter-clockwise.

    Use it as an exterior ring or a hole; with the default 512 segments the chord
    error is ``radius * 1.9e-5``.
    """
    if not (np.isfinite(radius) and radius > 0):
        raise InputError(f"circle radius must be positive and finite, got {radius!r}")
    if int(segments) != segments or segments < 3:
        raise InputError(f"circle needs an integer number of segments >= 3, got {segments!r}")
    a = 2.0 * np.pi * np.arange(int(segments)) / int(segments)
    c = np.asarray(center, dtype=float).reshape(2)
    return c + radius * np.column_stack([np.cos(a), np.sin(a)])


def _check_name(name, what: str) -> str:
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in "\n\r\t"):
        raise InputError(f"{what}: wall name {name!r} must be a non-empty single-line string")
    return name


def _ring_array(vertices, what: str) -> np.ndarray:
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: vertices must be a list of (x, y) pairs") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise InputError(f"{what}: vertices must have shape (k, 2), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what}: vertices contain NaN or inf")
    if v.shape[0] >= 2 and np.array_equal(v[0], v[-1]):
        v = v[:-1]  # a closed ring as written in WKT/GeoJSON
    if v.shape[0] < 3:
        raise InputError(f"{what}: a ring needs at least 3 distinct vertices, got {v.shape[0]}")
    length = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
    scale = float(np.ptp(v, axis=0).max())
    sv = np.linalg.svd(v - v.mean(axis=0), compute_uv=False)
    if not sv[1] > 1e-12 * sv[0]:
        raise InputError(f"{what}: the ring has zero area (its vertices are collinear)")
    if np.any(length <= 1e-12 * max(scale, 1e-300)):
        k = int(np.argmin(length))
        raise InputError(f"{what}: edge {k} has zero length (vertex {k} is repeated)")
    return v


def _edge_names(spec, k: int, default: str, what: str) -> list[str]:
    """Per-edge wall names of a ring from a str, a mapping name -> edge indices, or None."""
    if spec is None:
        return [default] * k
    if isinstance(spec, str):
        return [_check_name(spec, what)] * k
    if not isinstance(spec, Mapping):
        raise InputError(f"{what}: edge names must be a string or a mapping name -> edge indices")
    names: list[str | None] = [None] * k
    for name, edges in spec.items():
        _check_name(name, what)
        if isinstance(edges, (int, np.integer)) and not isinstance(edges, bool):
            edges = [edges]
        if isinstance(edges, (str, bytes)) or not isinstance(edges, (Sequence, np.ndarray)):
            raise InputError(f"{what}: wall {name!r} needs a list of edge indices, got {edges!r}")
        for e in edges:
            if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or not 0 <= e < k:
                raise InputError(f"{what}: wall {name!r} names edge {e!r}; edges are numbered 0..{k - 1}")
            if names[e] is not None:
                raise InputError(f"{what}: edge {e} is named twice ({names[e]!r} and {name!r})")
            names[e] = name
    return [default if n is None else n for n in names]


@dataclass(frozen=True)
class Ring:
    """One closed ring: vertices ``(k, 2)``, per-edge wall names, outward normals ``(k, 2)``.

    Edge ``e`` runs from ``vertices[e]`` to ``vertices[(e + 1) % k]``; ``normal[e]``
    points out of the domain (into a hole for a hole ring).
    """

    vertices: np.ndarray
    names: tuple[str, ...]
    normal: np.ndarray
    hole: bool


class Polygon:
    """A polygon with holes and named edges (2D domain).

    Parameters
    ----------
    exterior : ``(k, 2)`` vertices of the outer ring, either orientation (a
        repeated closing vertex is dropped).
    holes : hole rings, each ``(k_i, 2)``.
    names : wall names of the exterior edges: one string for all of them, or a
        mapping ``{name: [edge indices]}``; edges not listed are named ``"outer"``.
    hole_names : one entry per hole, a string (the whole hole) or a mapping as
        for ``names``; unlisted hole edges are named ``"hole0"``, ``"hole1"`` ...
    corner_angle : a vertex where the boundary turns by more than this many
        degrees is a corner (see the module docstring).
    """

    dim = 2

    def __init__(self, exterior, holes: Sequence = (), names=None, hole_names=None,
                 corner_angle: float = 25.0):
        shapely = _shapely()
        if not (np.isfinite(corner_angle) and 0.0 < corner_angle < 180.0):
            raise InputError(f"polygon: corner_angle must be in (0, 180) degrees, got {corner_angle!r}")
        self.corner_angle = float(corner_angle)
        ext = _ring_array(exterior, "polygon exterior")
        if holes is None:
            holes = ()
        if isinstance(holes, np.ndarray) and holes.ndim == 2:
            raise InputError("polygon: holes must be a list of rings, e.g. holes=[ring]")
        hole_arrays = [_ring_array(h, f"polygon hole {i}") for i, h in enumerate(holes)]
        if hole_names is None:
            hole_names = [None] * len(hole_arrays)
        if isinstance(hole_names, (str, Mapping)) or len(hole_names) != len(hole_arrays):
            raise InputError(f"polygon: hole_names needs one entry per hole ({len(hole_arrays)})")
        geom = shapely.Polygon(ext, [h for h in hole_arrays])
        if not shapely.is_valid(geom):
            reason = shapely.is_valid_reason(geom)
            raise InputError(f"polygon is invalid: {reason}")
        if not geom.area > 0:
            raise InputError("polygon has zero area")
        self.geometry = geom
        self.rings: list[Ring] = [self._ring(ext, _edge_names(names, len(ext), OUTER, "polygon exterior"), False)]
        for i, (h, hn) in enumerate(zip(hole_arrays, hole_names)):
            edge_names = _edge_names(hn, len(h), f"hole{i}", f"polygon hole {i}")
            self.rings.append(self._ring(h, edge_names, True))
        self._boundary = shapely.boundary(geom)
        shapely.prepare(geom)
        shapely.prepare(self._boundary)

    @staticmethod
    def _ring(v: np.ndarray, names: list[str], hole: bool) -> Ring:
        e = np.roll(v, -1, axis=0) - v
        x, y = v[:, 0], v[:, 1]
        ccw = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
        # the domain lies left of a counter-clockwise exterior and right of a counter-clockwise hole
        sign = (1.0 if ccw else -1.0) * (-1.0 if hole else 1.0)
        n = sign * np.column_stack([e[:, 1], -e[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return Ring(v, tuple(names), n, hole)

    # -- alternative constructors -------------------------------------------------------
    @classmethod
    def from_shapely(cls, geometry, names=None, hole_names=None, corner_angle: float = 25.0) -> "Polygon":
        """From a shapely ``Polygon`` (a ``MultiPolygon`` of one part is accepted)."""
        shapely = _shapely()
        if isinstance(geometry, shapely.MultiPolygon):
            if len(geometry.geoms) != 1:
                raise InputError(f"polygon: a domain must be one polygon, got a MultiPolygon of {len(geometry.geoms)}")
            geometry = geometry.geoms[0]
        if not isinstance(geometry, shapely.Polygon):
            raise InputError(f"polygon: expected a Polygon geometry, got {geometry.geom_type}")
        if geometry.is_empty:
            raise InputError("polygon: the geometry is empty")
        return cls(np.asarray(geometry.exterior.coords)[:, :2],
                   [np.asarray(r.coords)[:, :2] for r in geometry.interiors],
                   names=names, hole_names=hole_names, corner_angle=corner_angle)

    # -- geometry queries ---------------------------------------------------------------
    @property
    def wall_names(self) -> list[str]:
        """Wall names in first-appearance order."""
        return list(dict.fromkeys(n for r in self.rings for n in r.names))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower (2,), upper (2,))`` of the bounding box."""
        b = self.geometry.bounds
        return np.array(b[:2]), np.array(b[2:])

    @property
    def area(self) -> float:
        return float(self.geometry.area)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: strictly inside (points on the boundary are outside)."""
        shapely = _shapely()
        p = np.asarray(points, dtype=float)
        return shapely.contains_xy(self.geometry, p[:, 0], p[:, 1])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(m,) unsigned distance to the boundary (all rings)."""
        shapely = _shapely()
        p = np.asarray(points, dtype=float)
        return shapely.distance(self._boundary, shapely.points(p[:, :2]))

    # -- boundary particles -------------------------------------------------------------
    def boundary_points(self, size: SizeFunction):
        """Boundary particles at the local spacing ``size(x)`` (see the module docstring).

        Returns ``(x (m, 2), length (m,), entries)`` with ``length`` the boundary
        length each particle represents and ``entries`` a list of
        ``(particle, wall name, normal (2,))``.
        """
        xs: list[np.ndarray] = []
        lengths: list[np.ndarray] = []
        entries: list[tuple[int, str, np.ndarray]] = []
        offset = 0
        for ring in self.rings:
            x, ln, ent, _ = _ring_points(ring, size, math.radians(self.corner_angle))
            xs.append(x)
            lengths.append(ln)
            entries.extend((p + offset, name, nrm) for p, name, nrm in ent)
            offset += x.shape[0]
        return np.vstack(xs), np.concatenate(lengths), entries


def _ring_points(ring: Ring, size: SizeFunction, corner: float, skip: frozenset[str] = frozenset(),
                 inner: frozenset[str] = frozenset()):
    """Particles of one ring: ``(x, length, entries, n_vertices)``, the break vertices last.

    Runs whose name is in ``skip`` get no particles and add no length to their end vertices
    (an interface an assembly places from its other side, :mod:`fossph.shapes.assembly`); runs
    named in ``inner`` (interfaces) add none to a vertex that ends a wall run too (the wall
    particle's strip covers the interface's end there).
    """
    v, n_e, names = ring.vertices, ring.normal, ring.names
    k = v.shape[0]
    e = np.roll(v, -1, axis=0) - v
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    t_in = np.roll(t, 1, axis=0)          # edge arriving at vertex i is i-1
    turn = np.arctan2(t_in[:, 0] * t[:, 1] - t_in[:, 1] * t[:, 0], np.sum(t_in * t, axis=1))
    sharp = np.abs(turn) > corner
    name_in = [names[(i - 1) % k] for i in range(k)]
    breaks = [i for i in range(k) if sharp[i] or name_in[i] != names[i]]
    bis = n_e + np.roll(n_e, 1, axis=0)
    bis /= np.maximum(np.linalg.norm(bis, axis=1, keepdims=True), 1e-300)

    pts: list[np.ndarray] = []
    lens: list[float] = []
    entries: list[tuple[int, str, np.ndarray]] = []

    def add(x, length, ent):
        idx = len(pts)
        pts.append(x)
        lens.append(length)
        for name, nrm in ent:
            entries.append((idx, name, nrm))

    if not breaks:  # one closed smooth run (a circle)
        runs = [(0, k, False)]
    else:
        runs = []
        for a, b in zip(breaks, breaks[1:] + [breaks[0] + k]):
            runs.append((a, b, True))
    vertex_parts: dict[int, list[tuple[bool, float]]] = {}
    for start, stop, open_run in runs:
        edges = [i % k for i in range(start, stop)]
        # vertex normals along this run: bisector at its smooth inner vertices, edge normal at a sharp end
        vn_start = [bis[i] for i in edges]
        vn_end = [bis[(i + 1) % k] for i in edges]
        if open_run:
            if sharp[start % k]:
                vn_start[0] = n_e[edges[0]]
            if sharp[stop % k]:
                vn_end[-1] = n_e[edges[-1]]
        name = names[edges[0]]
        if name in skip:
            continue
        s_pts, s_edge, s_u, seg = _spread(v, e, edges, size, closed=not open_run)
        for x, ei, u in zip(s_pts, s_edge, s_u):
            nrm = (1 - u) * vn_start[ei] + u * vn_end[ei]
            nrm = nrm / np.linalg.norm(nrm)
            add(x, seg, [(name, nrm)])
        if open_run:
            for end in (start % k, stop % k):
                vertex_parts.setdefault(end, []).append((name not in inner, seg / 2))
    vertex_length = {i: sum(h for wall, h in parts if wall or not any(w for w, _ in parts))
                     for i, parts in vertex_parts.items()}
    # the domain lies left of the ring direction when the outward normal is the right-hand normal
    left = float(np.dot(n_e[0], [t[0, 1], -t[0, 0]])) > 0
    reentrant = sharp & ((turn < 0) if left else (turn > 0))
    n_runs = len(pts)
    for i in breaks:
        if name_in[i] in skip and names[i] in skip:
            continue
        if sharp[i] and not (reentrant[i] and name_in[i] == names[i]):
            ent = [(name_in[i], n_e[(i - 1) % k]), (names[i], n_e[i])]
        else:
            ent = [(names[i], bis[i])]
        add(v[i], vertex_length.get(i, 0.0), ent)
    return np.array(pts).reshape(-1, 2), np.array(lens), entries, len(pts) - n_runs


def _spread(v, e, edges, size: SizeFunction, closed: bool):
    """Points strictly inside a run (open) or all round it (closed) at spacing ``size``.

    Returns positions, the run-local edge index of each point, its parameter on
    that edge, and the mean segment length.
    """
    lengths = np.linalg.norm(e[edges], axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    total = cum[-1]
    # integrate 1/d along the run on a fine sampling (exact for a constant size)
    m_sub = 8
    s = np.concatenate([np.linspace(cum[j], cum[j + 1], m_sub, endpoint=False) for j in range(len(edges))] + [[total]])
    x = _at(v, e, edges, cum, s)
    d = np.asarray(size(x), dtype=float)
    inv = 1.0 / d
    count = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))])
    nseg = max(1 if not closed else 3, int(round(count[-1])))
    targets = np.arange(1, nseg) if not closed else np.arange(nseg)
    s_t = np.interp(targets * count[-1] / nseg, count, s)
    j = np.clip(np.searchsorted(cum, s_t, side="right") - 1, 0, len(edges) - 1)
    u = (s_t - cum[j]) / lengths[j]
    pts = _at(v, e, edges, cum, s_t)
    return pts, j, u, total / nseg


def _at(v, e, edges, cum, s):
    j = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(edges) - 1)
    ej = np.asarray(edges)[j]
    u = (s - cum[j]) / (cum[j + 1] - cum[j])
    return v[ej] + u[:, None] * e[ej]


# -- files --------------------------------------------------------------------------------
def read_polygon(path, names=None, hole_names=None, corner_angle: float = 25.0) -> Polygon:
    """A :class:`Polygon` from a WKT (``.wkt``, ``.txt``) or GeoJSON (``.geojson``, ``.json``) file.

    GeoJSON may be a geometry, a Feature or a FeatureCollection of one feature; a
    Feature's ``properties`` may carry ``"names"`` and ``"hole_names"`` (same form
    as the arguments), used where the arguments are None.
    """
    shapely = _shapely()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"polygon file {p} does not exist")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read polygon file {p}: {err}") from None
    suffix = p.suffix.lower()
    if suffix in (".wkt", ".txt"):
        try:
            geom = shapely.from_wkt(text.strip())
        except Exception as err:  # shapely raises GEOSException on bad text
            raise InputError(f"polygon file {p} is not valid WKT: {str(err).splitlines()[0]}") from None
    elif suffix in (".geojson", ".json"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise InputError(f"polygon file {p} is not valid JSON: {err}") from None
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            feats = data.get("features") or []
            if len(feats) != 1:
                raise InputError(f"polygon file {p}: a FeatureCollection must hold exactly one feature, got {len(feats)}")
            data = feats[0]
        if isinstance(data, dict) and data.get("type") == "Feature":
            props = data.get("properties") or {}
            names = props.get("names") if names is None else names
            hole_names = props.get("hole_names") if hole_names is None else hole_names
            data = data.get("geometry")
        try:
            geom = shapely.geometry.shape(data)
        except Exception as err:
            raise InputError(f"polygon file {p} holds no valid GeoJSON geometry: {err}") from None
    else:
        raise InputError(f"polygon file {p}: unknown format {suffix!r} (use .wkt or .geojson)")
    try:
        return Polygon.from_shapely(geom, names=names, hole_names=hole_names, corner_angle=corner_angle)
    except InputError as err:
        raise InputError(f"{p}: {err}") from None
