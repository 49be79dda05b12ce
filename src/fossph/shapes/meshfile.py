"""Gmsh meshes as domains: ``.msh`` files read with meshio, ``.geo`` files meshed with gmsh.

:func:`read_gmsh` reads a mesh into a :class:`GmshMesh`. Its **physical groups** carry the
names: the groups of boundary facets (lines in 2D, triangles / quads in 3D) name the walls, and
when the mesh has several groups of its top dimension (surfaces in 2D, volumes in 3D) they are
the material regions. A boundary facet in no physical group belongs to the wall ``"boundary"``;
an unnamed group (a ``.msh`` without ``$PhysicalNames``) is named ``"group<tag>"``.

Two ways to get particles from a mesh:

* :meth:`GmshMesh.domain` -- the mesh only gives the geometry: in 2D its boundary loops become a
  :class:`~fossph.shapes.polygon.Polygon` (one exterior ring, holes; each edge named by its
  facet's group), or, with several regions, an :class:`~fossph.shapes.assembly.Assembly` of one
  polygon per region (interfaces ``"<a>|<b>"`` where two regions meet); in 3D its boundary
  triangles (quads split in two) become a :class:`~fossph.shapes.solid.Surface` whose face
  regions are the groups. :func:`fossph.shapes.generate` then fills it at any spacing, and every
  boundary particle carries the group of the facet it lies on (the nearest one). Several volume
  groups in 3D are not supported this way (use the nodes).
* :meth:`GmshMesh.nodes` -- the mesh nodes are the particles. Volumes are lumped element
  measures (each element's area / volume split equally among its nodes, so they sum to the
  mesh's measure), spacings the mean length of the mesh edges at each node, boundary nodes sit on
  the walls of their facets' groups with the facet-area-weighted outward normal (a node on two
  groups is on both walls, each with its own group's normal), and several top-dimension groups
  give :attr:`fossph.Particles.regions` and interfaces (the nodes of the facets two regions share,
  normal from the region listed first into the other).

Element types: first-order triangles and quadrangles (2D); tetrahedra, hexahedra and prisms
(3D); lines (2D) and triangles / quadrangles (3D) as facets; points are ignored. A 2D mesh of
boundary lines only, or a 3D mesh of boundary triangles only, gives a domain (for generation) but
no nodes. A bad mesh is a one-line :class:`~fossph.errors.InputError` naming the file: missing,
unreadable, without physical groups, with an element type listed nowhere here (second order...),
a boundary that is not closed, or a non-manifold one.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..particles import Interface, Particles, Wall

__all__ = ["GmshMesh", "MAX_PARTICLES", "read_gmsh", "check_spacing", "gmsh_loads", "BOUNDARY"]

#: wall name of boundary facets in no physical group
BOUNDARY = "boundary"
#: a spacing that implies more particles than this in a mesh is taken for a units mistake
MAX_PARTICLES = 1_000_000

#: top-dimension element types and their dimension
CELLS = {"triangle": 2, "quad": 2, "tetra": 3, "hexahedron": 3, "wedge": 3}
#: facets (node index tuples, meshio / VTK node order) of each cell type
FACES = {
    "triangle": ((0, 1), (1, 2), (2, 0)),
    "quad": ((0, 1), (1, 2), (2, 3), (3, 0)),
    "tetra": ((0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)),
    "hexahedron": ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)),
    "wedge": ((0, 2, 1), (3, 4, 5), (0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)),
}
#: simplices each cell splits into (for its measure)
SIMPLICES = {
    "triangle": ((0, 1, 2),),
    "quad": ((0, 1, 2), (0, 2, 3)),
    "tetra": ((0, 1, 2, 3),),
    "hexahedron": ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)),
    "wedge": ((0, 1, 2, 3), (1, 2, 3, 4), (2, 3, 4, 5)),
}
#: facet element types (lower-dimension elements that name boundary facets)
FACET_TYPES = {"line": 1, "triangle": 2, "quad": 2}
IGNORED = {"vertex"}


def _meshio():
    try:
        import meshio
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("gmsh meshes need meshio: pip install 'fossph[mesh]'") from None
    return meshio


def _gmsh():
    try:
        import gmsh
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("meshing .geo files needs the gmsh package: pip install 'fossph[mesh]' "
                         "(or mesh it to a .msh elsewhere)") from None
    except OSError as err:  # pragma: no cover - the wheel's shared libraries are missing
        raise InputError(f"the gmsh package does not load ({err}); install its system libraries "
                         "or give a .msh file") from None
    return gmsh


def gmsh_loads() -> bool:
    """Whether the gmsh package imports here (``.geo`` files can be meshed): its wheel needs the
    system's OpenGL and X11 libraries (libGLU, libXcursor, libXft, libXinerama)."""
    try:
        _gmsh()
    except InputError:
        return False
    return True


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _mesh_geo(p: Path, order: int = 1):
    """Mesh a ``.geo`` file with gmsh (its own dimension) and read the result with meshio."""
    gmsh = _gmsh()
    try:
        gmsh.initialize(interruptible=False)
    except TypeError:  # pragma: no cover - gmsh < 4.11
        gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(p))
        entities = gmsh.model.getEntities()
        if not entities:
            raise InputError(f"gmsh file {p} defines no geometry")
        gmsh.model.mesh.generate(max(d for d, _ in entities))
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "mesh.msh"
            gmsh.write(str(out))
            return _meshio().gmsh.read(str(out))
    except InputError:
        raise
    except Exception as err:  # gmsh raises plain Exceptions carrying its last error
        raise InputError(f"gmsh cannot mesh {p}: {_first_line(err)}") from None
    finally:
        gmsh.finalize()


def read_gmsh(path) -> "GmshMesh":
    """A :class:`GmshMesh` from a ``.msh`` file (any version meshio reads) or a ``.geo`` file
    (meshed by the gmsh package at the sizes it sets)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"mesh file {p} does not exist")
    suffix = p.suffix.lower()
    if suffix == ".geo":
        mesh = _mesh_geo(p)
    elif suffix == ".msh":
        meshio = _meshio()
        try:
            mesh = meshio.gmsh.read(str(p))  # raises (meshio.read would print and exit)
        except Exception as err:  # meshio raises ReadError, ValueError, ... on bad files
            raise InputError(f"cannot read mesh file {p}: {_first_line(err)}") from None
    else:
        raise InputError(f"mesh file {p}: unknown format {suffix!r} (use .msh or .geo)")
    return GmshMesh(mesh, p)


@dataclass(frozen=True)
class Facets:
    """Facets of one node count: ``nodes (m, k)``, outward ``normal (m, dim)``, ``measure (m,)``
    (length or area), ``name`` (m,) wall names (boundary) or interface names."""

    nodes: np.ndarray
    normal: np.ndarray
    measure: np.ndarray
    name: np.ndarray


def _simplex_measure(x: np.ndarray) -> np.ndarray:
    """Measures of simplices ``x (m, dim + 1, dim)``."""
    e = x[:, 1:] - x[:, :1]
    return np.abs(np.linalg.det(e)) / math.factorial(x.shape[2])


def _facet_geometry(x: np.ndarray, nodes: np.ndarray):
    """Unnormalised normal direction and measure of facets ``nodes (m, k)`` of points ``x``."""
    p = x[nodes]
    if x.shape[1] == 2:
        e = p[:, 1] - p[:, 0]
        return np.column_stack([e[:, 1], -e[:, 0]]), np.linalg.norm(e, axis=1)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if nodes.shape[1] == 4:
        n = n + np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])
    return n, 0.5 * np.linalg.norm(n, axis=1)


class GmshMesh:
    """A Gmsh mesh read by :func:`read_gmsh` (see the module docstring).

    Attributes: ``path``, ``dim``, ``points (n, dim)`` (the nodes of the top-dimension cells,
    renumbered), ``cells`` (list of ``(type, connectivity)``), ``cell_region (ncells,)`` (index into
    ``region_names``), ``region_names`` (the top-dimension physical groups; one unnamed region when
    there are none), ``boundary`` / ``interface`` (lists of :class:`Facets`), ``sides``
    (interface name -> (a, b)).
    """

    def __init__(self, mesh, path) -> None:
        self.path = Path(path)
        where = str(self.path)
        pts = np.asarray(mesh.points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] == 0 or not np.all(np.isfinite(pts)):
            raise InputError(f"mesh file {where} holds no finite nodes")
        names = {}
        for name, data in (mesh.field_data or {}).items():
            arr = np.asarray(data).ravel()
            if arr.size >= 2:
                names[(int(arr[0]), int(arr[1]))] = str(name)
        phys = mesh.cell_data.get("gmsh:physical") if mesh.cell_data else None
        blocks = []
        for i, block in enumerate(mesh.cells):
            kind = block.type
            if kind in IGNORED:
                continue
            if kind not in CELLS and kind not in FACET_TYPES:
                raise InputError(f"mesh file {where}: element type {kind!r} is not supported (use first-order "
                                 "triangles, quadrangles, tetrahedra, hexahedra or prisms: Mesh.ElementOrder = 1)")
            tags = (np.zeros(len(block.data), dtype=np.int64) if phys is None
                    else np.asarray(phys[i], dtype=np.int64).ravel())
            blocks.append((kind, np.asarray(block.data, dtype=np.int64), tags))
        if not any(np.any(t > 0) for _, _, t in blocks):
            raise InputError(f"mesh file {where} has no physical groups: name its walls (and regions) with "
                             "Physical Curve / Physical Surface / Physical Volume")
        scale = float(np.ptp(pts, axis=0).max()) if pts.shape[0] > 1 else 1.0
        planar = pts.shape[1] == 2 or bool(np.all(np.abs(pts[:, 2]) <= 1e-12 * max(scale, 1e-300)))
        has3 = any(CELLS.get(k) == 3 for k, _, _ in blocks)
        has2 = any(k in ("triangle", "quad") for k, _, _ in blocks)
        top: tuple[str, ...]
        if has3:
            dim, top = 3, ("tetra", "hexahedron", "wedge")
        elif has2 and planar:
            dim, top = 2, ("triangle", "quad")
        elif has2:
            dim, top = 3, ()          # a closed surface in 3D: the boundary only
        elif planar and any(k == "line" for k, _, _ in blocks):
            dim, top = 2, ()          # boundary lines in the plane
        else:
            raise InputError(f"mesh file {where} holds no elements of a 2D or 3D domain")
        self.dim = dim
        x = pts[:, :dim]

        def group(tag: int, d: int) -> str:
            return names.get((tag, d), f"group{tag}")

        cells = [(k, c, t) for k, c, t in blocks if k in top]
        facet_dim = dim - 1
        tagged: dict[tuple[int, ...], str] = {}
        for k, c, t in blocks:
            if FACET_TYPES.get(k) == facet_dim and k not in top:
                for row, tag in zip(c, t):
                    if tag > 0:
                        tagged.setdefault(tuple(sorted(row.tolist())), group(int(tag), facet_dim))
        # regions: top-dimension groups in tag order
        region_tags = sorted({int(v) for _, _, t in cells for v in t if v > 0})
        self.region_names = [group(tag, dim) for tag in region_tags] or [""]
        if len(set(self.region_names)) != len(self.region_names):
            raise InputError(f"mesh file {where}: two physical groups of dimension {dim} share a name")
        index_of = {tag: i for i, tag in enumerate(region_tags)}

        if cells:
            used = np.unique(np.concatenate([c.ravel() for _, c, _ in cells]))
            if used.min() < 0 or used.max() >= x.shape[0]:
                raise InputError(f"mesh file {where}: an element refers to a node that does not exist")
            renumber = np.full(x.shape[0], -1, dtype=np.int64)
            renumber[used] = np.arange(used.size)
            self.points = x[used]
            self.cells = [(k, renumber[c]) for k, c, _ in cells]
            self.cell_region = np.concatenate([np.array([index_of.get(int(v), 0) for v in t], dtype=np.int64)
                                               for _, _, t in cells])
            self.tagged = {tuple(sorted(int(renumber[i]) for i in key)): name for key, name in tagged.items()
                           if all(renumber[i] >= 0 for i in key)}
            self._topology()
        else:
            # a boundary-only mesh: its facet elements are the boundary
            self.points, self.cells, self.cell_region = x, [], np.zeros(0, dtype=np.int64)
            self.tagged = tagged
            self._boundary_only(blocks, facet_dim)

    # -- topology --------------------------------------------------------------------------
    def _cell_measures(self) -> np.ndarray:
        out = []
        for kind, conn in self.cells:
            m = np.zeros(conn.shape[0])
            for simplex in SIMPLICES[kind]:
                m += _simplex_measure(self.points[conn[:, list(simplex)]])
            out.append(m)
        return np.concatenate(out)

    def _topology(self) -> None:
        """Boundary facets (on one cell) and interface facets (on two cells of different regions)."""
        where = str(self.path)
        x = self.points
        by_size: dict[int, tuple[list, list, list]] = {}
        start = 0
        for kind, conn in self.cells:
            centroid = x[conn].mean(axis=1)
            ids = start + np.arange(conn.shape[0])
            for face in FACES[kind]:
                lists = by_size.setdefault(len(face), ([], [], []))
                lists[0].append(conn[:, list(face)])
                lists[1].append(ids)
                lists[2].append(centroid)
            start += conn.shape[0]
        self.measures = self._cell_measures()
        if not np.all(self.measures > 0):
            bad = int(np.flatnonzero(~(self.measures > 0))[0])
            raise InputError(f"mesh file {where}: element {bad} has zero {'area' if self.dim == 2 else 'volume'}")
        self.boundary: list[Facets] = []
        self.interface: list[Facets] = []
        self.sides: dict[str, tuple[str, str]] = {}
        for k, (faces, owners, centres) in by_size.items():
            nodes = np.vstack(faces)
            owner = np.concatenate(owners)
            centre = np.vstack(centres)
            key = np.sort(nodes, axis=1)
            _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
            inverse = inverse.ravel()
            if np.any(counts > 2):
                f = int(np.flatnonzero(counts[inverse] > 2)[0])
                at = ", ".join(f"{c:.6g}" for c in x[nodes[f]].mean(axis=0))
                raise InputError(f"mesh file {where}: the mesh is not manifold: {int(counts[inverse[f]])} "
                                 f"elements share the facet at ({at})")
            normal, measure = _facet_geometry(x, nodes)
            # orient outward from the owning cell
            flip = np.einsum("md,md->m", normal, x[nodes].mean(axis=1) - centre) < 0
            normal[flip] *= -1.0
            once = counts[inverse] == 1
            names = np.array([self.tagged.get(tuple(row), BOUNDARY) for row in key[once].tolist()], dtype=object)
            if once.any():
                self.boundary.append(Facets(nodes[once], normal[once], measure[once], names))
            # interfaces: a facet on two cells of different regions, kept from the side listed first
            twice = np.flatnonzero(counts[inverse] == 2)
            if twice.size and len(self.region_names) > 1:
                order = np.argsort(inverse[twice], kind="stable")
                pair = twice[order].reshape(-1, 2)
                ra, rb = self.cell_region[owner[pair[:, 0]]], self.cell_region[owner[pair[:, 1]]]
                cross = ra != rb
                pair, ra, rb = pair[cross], ra[cross], rb[cross]
                first = np.where(ra < rb, pair[:, 0], pair[:, 1])
                lo, hi = np.minimum(ra, rb), np.maximum(ra, rb)
                iname = []
                for a, b in zip(lo.tolist(), hi.tolist()):
                    name = f"{self.region_names[a]}|{self.region_names[b]}"
                    self.sides[name] = (self.region_names[a], self.region_names[b])
                    iname.append(name)
                if first.size:
                    self.interface.append(Facets(nodes[first], normal[first], measure[first],
                                                 np.array(iname, dtype=object)))
        if not self.boundary:
            raise InputError(f"mesh file {where}: the mesh has no boundary facets")

    def _boundary_only(self, blocks, facet_dim: int) -> None:
        """A mesh of facets alone: they are the boundary (normals oriented later by the domain)."""
        where = str(self.path)
        faces: dict[int, list] = {}
        for kind, conn, _ in blocks:
            if FACET_TYPES.get(kind) == facet_dim:
                faces.setdefault(conn.shape[1], []).append(conn)
        self.measures = np.zeros(0)
        self.boundary, self.interface, self.sides = [], [], {}
        for _, parts in faces.items():
            nodes = np.vstack(parts)
            normal, measure = _facet_geometry(self.points, nodes)
            if not np.all(measure > 0):
                raise InputError(f"mesh file {where}: a boundary facet has zero {'length' if self.dim == 2 else 'area'}")
            names = np.array([self.tagged.get(tuple(sorted(row)), BOUNDARY) for row in nodes.tolist()], dtype=object)
            self.boundary.append(Facets(nodes, normal, measure, names))

    # -- queries ---------------------------------------------------------------------------
    @property
    def wall_names(self) -> list[str]:
        return list(dict.fromkeys(n for f in self.boundary for n in f.name.tolist()))

    @property
    def regions(self) -> list[str]:
        """The region names (empty for a mesh of one region)."""
        return self.region_names if len(self.region_names) > 1 else []

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        used = np.concatenate([f.nodes.ravel() for f in self.boundary])
        return self.points[used].min(axis=0), self.points[used].max(axis=0)

    @property
    def measure(self) -> float:
        """Area (2D) or volume (3D) of the mesh (of its boundary's inside for a boundary-only mesh)."""
        if self.cells:
            return float(self.measures.sum())
        from .count import domain_measure

        return domain_measure(self.domain())

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[0]) if self.cells else 0

    # -- (a) a domain for generation ----------------------------------------------------------
    def domain(self, corner_angle: float = 25.0, crease_angle: float = 30.0):
        """The mesh's geometry as a shapes domain (module docstring): a
        :class:`~fossph.shapes.polygon.Polygon` or :class:`~fossph.shapes.assembly.Assembly` in 2D,
        a :class:`~fossph.shapes.solid.Surface` in 3D."""
        if self.dim == 2:
            return self._domain2(corner_angle)
        if len(self.region_names) > 1:
            raise InputError(f"mesh file {self.path}: {len(self.region_names)} volume groups "
                             f"({', '.join(self.region_names)}); generated particles fill one volume in 3D: "
                             "take the mesh nodes (particles = \"nodes\") for several regions")
        from .solid import Surface

        tris, names = [], []
        for f in self.boundary:
            if f.nodes.shape[1] == 3:
                tri = f.nodes
                fn = f.name
            else:
                tri = np.vstack([f.nodes[:, [0, 1, 2]], f.nodes[:, [0, 2, 3]]])
                fn = np.concatenate([f.name, f.name])
            if self.cells:  # orient every triangle along its facet's outward normal
                normal = np.vstack([f.normal, f.normal]) if f.nodes.shape[1] == 4 else f.normal
                p = self.points[tri]
                flip = np.einsum("md,md->m", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), normal) < 0
                tri = np.where(flip[:, None], tri[:, [0, 2, 1]], tri)
            tris.append(tri)
            names.append(fn)
        used, faces = np.unique(np.vstack(tris), return_inverse=True)
        try:
            return Surface(self.points[used], faces.reshape(-1, 3), np.concatenate(names), None, crease_angle)
        except InputError as err:
            raise InputError(f"mesh file {self.path}: {err}") from None

    def _loops(self, nodes: np.ndarray, names: np.ndarray) -> list[tuple[np.ndarray, list[str]]]:
        """Closed loops of boundary edges ``nodes (m, 2)``: ``(vertex indices, edge names)`` each,
        edge ``j`` running from vertex ``j`` to ``j + 1``."""
        where = str(self.path)
        adj: dict[int, list[int]] = {}
        for e, (a, b) in enumerate(nodes.tolist()):
            adj.setdefault(a, []).append(e)
            adj.setdefault(b, []).append(e)
        for v, edges in adj.items():
            if len(edges) != 2:
                at = ", ".join(f"{c:.6g}" for c in self.points[v])
                what = "ends" if len(edges) == 1 else "joins"
                raise InputError(f"mesh file {where}: the boundary is not closed: the node at ({at}) {what} "
                                 f"{len(edges)} boundary edge{'s' if len(edges) != 1 else ''}")
        seen = np.zeros(nodes.shape[0], dtype=bool)
        loops = []
        for e0 in range(nodes.shape[0]):
            if seen[e0]:
                continue
            verts, enames = [], []
            e, v = e0, int(nodes[e0, 0])
            while not seen[e]:
                seen[e] = True
                verts.append(v)
                enames.append(str(names[e]))
                a, b = nodes[e]
                v = int(b) if int(a) == v else int(a)
                e = adj[v][0] if adj[v][0] != e else adj[v][1]
            loops.append((np.array(verts), enames))
        return loops

    def _polygon(self, nodes: np.ndarray, names: np.ndarray, corner_angle: float, what: str):
        from .polygon import Polygon

        loops = self._loops(nodes, names)
        rings = [(self.points[v], n) for v, n in loops]

        def area(r):
            x, y = r[:, 0], r[:, 1]
            return abs(0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))

        rings.sort(key=lambda r: -area(r[0]))

        def edge_map(edge_names: list[str]) -> dict[str, list[int]]:
            out: dict[str, list[int]] = {}
            for i, n in enumerate(edge_names):
                out.setdefault(n, []).append(i)
            return out

        ext, ext_names = rings[0]
        try:
            return Polygon(ext, [r for r, _ in rings[1:]], edge_map(ext_names),
                           [edge_map(n) for _, n in rings[1:]], corner_angle)
        except InputError as err:
            msg = str(err)
            if "Hole lies outside shell" in msg or "Self-intersection" in msg:
                msg = f"{what} is in several pieces or overlaps itself ({msg})"
            raise InputError(f"mesh file {self.path}: {msg}") from None

    def _edges2(self, mask_cells: np.ndarray | None = None):
        """Boundary edges (nodes, names) of the whole mesh, or of the cells in ``mask_cells``."""
        if mask_cells is None:
            f = [b for b in self.boundary if b.nodes.shape[1] == 2]
            return np.vstack([b.nodes for b in f]), np.concatenate([b.name for b in f])
        edges = []
        start = 0
        for kind, conn in self.cells:
            keep = mask_cells[start:start + conn.shape[0]]
            for face in FACES[kind]:
                edges.append(conn[keep][:, list(face)])
            start += conn.shape[0]
        e = np.vstack(edges)
        key = np.sort(e, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        once = counts[inverse.ravel()] == 1
        e = e[once]
        names = np.array([self.tagged.get(tuple(row), "interface") for row in np.sort(e, axis=1).tolist()],
                         dtype=object)
        return e, names

    def _domain2(self, corner_angle: float):
        if len(self.region_names) == 1:
            nodes, names = self._edges2()
            return self._polygon(nodes, names, corner_angle, "the domain")
        from .assembly import Assembly

        polys = {}
        for r, name in enumerate(self.region_names):
            nodes, names = self._edges2(self.cell_region == r)
            polys[name] = self._polygon(nodes, names, corner_angle, f"physical group {name!r}")
        try:
            return Assembly(polys)
        except InputError as err:
            raise InputError(f"mesh file {self.path}: {err}") from None

    # -- (b) the nodes as particles -----------------------------------------------------------
    def nodes(self, smoothing: float = 1.0) -> Particles:
        """The mesh nodes as particles (module docstring): lumped volumes, mean edge lengths as
        spacings, walls and (several regions) regions and interfaces from the physical groups."""
        where = str(self.path)
        if not self.cells:
            raise InputError(f"mesh file {where} has no {'surface' if self.dim == 2 else 'volume'} elements: "
                             "its nodes cannot be particles (generate particles in it instead)")
        if not (np.isfinite(smoothing) and smoothing > 0):
            raise InputError(f"smoothing factor must be positive, got {smoothing!r}")
        n = self.points.shape[0]
        if n > MAX_PARTICLES:
            raise InputError(f"mesh file {where} has {n} nodes, more than {MAX_PARTICLES}")
        volume = np.zeros(n)
        edges = []
        start = 0
        for kind, conn in self.cells:
            share = self.measures[start:start + conn.shape[0]] / conn.shape[1]
            np.add.at(volume, conn.ravel(), np.repeat(share, conn.shape[1]))
            for face in FACES[kind]:  # cell edges: the facets' edges in 3D, the facets in 2D
                for j in range(len(face)):
                    if self.dim == 2 and j:
                        break
                    edges.append(conn[:, [face[j], face[(j + 1) % len(face)]]] if self.dim == 3
                                 else conn[:, list(face)])
            start += conn.shape[0]
        e = np.unique(np.sort(np.vstack(edges), axis=1), axis=0)
        length = np.linalg.norm(self.points[e[:, 1]] - self.points[e[:, 0]], axis=1)
        total = np.zeros(n)
        count = np.zeros(n)
        np.add.at(total, e.ravel(), np.repeat(length, 2))
        np.add.at(count, e.ravel(), 1.0)
        spacing = total / np.maximum(count, 1.0)
        walls = {name: Wall(*self._node_normals(self.boundary, name)) for name in self.wall_names}
        regions: dict[str, np.ndarray] = {}
        interfaces: dict[str, Interface] = {}
        if len(self.region_names) > 1:
            start = 0
            parts: dict[int, list[np.ndarray]] = {}
            for _, conn in self.cells:
                reg = self.cell_region[start:start + conn.shape[0]]
                for r in np.unique(reg):
                    parts.setdefault(int(r), []).append(conn[reg == r].ravel())
                start += conn.shape[0]
            regions = {self.region_names[r]: np.unique(np.concatenate(p)) for r, p in parts.items()}
            for iname, sides in self.sides.items():
                idx, nrm = self._node_normals(self.interface, iname)
                interfaces[iname] = Interface(sides, idx, nrm)
        return Particles(x=self.points.copy(), volume=volume, spacing=spacing, h=smoothing * spacing,
                         walls=walls, regions=regions, interfaces=interfaces)

    def _node_normals(self, facets: list[Facets], name: str) -> tuple[np.ndarray, np.ndarray]:
        """Nodes of the facets named ``name`` and their facet-measure-weighted unit normals."""
        n = self.points.shape[0]
        acc = np.zeros((n, self.dim))
        on = np.zeros(n, dtype=bool)
        for f in facets:
            sel = f.name == name
            if not sel.any():
                continue
            unit = f.normal[sel] / np.linalg.norm(f.normal[sel], axis=1, keepdims=True)
            w = (unit * f.measure[sel, None])
            k = f.nodes.shape[1]
            np.add.at(acc, f.nodes[sel].ravel(), np.repeat(w, k, axis=0))
            on[f.nodes[sel].ravel()] = True
        idx = np.flatnonzero(on)
        nrm = acc[idx]
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        if np.any(length <= 0):
            at = ", ".join(f"{c:.6g}" for c in self.points[idx[int(np.argmin(length))]])
            raise InputError(f"mesh file {self.path}: wall {name!r} has no normal at the node ({at}) "
                             "(its facets there face opposite ways)")
        return idx, nrm / length


def check_spacing(domain, spacing: float, where: str, max_particles: int = MAX_PARTICLES) -> None:
    """Refuse a spacing that cannot be meant for a mesh's domain (a units mistake): as large as the
    domain's smallest extent, or implying more than ``max_particles`` particles. ``domain`` is a
    :class:`GmshMesh` or the shapes domain of one (:meth:`GmshMesh.domain`); ``where`` names the file."""
    from .count import domain_measure

    d = float(spacing)
    lo, hi = domain.bounds
    extent = float(np.min(np.asarray(hi) - np.asarray(lo)))
    measure = domain.measure if isinstance(domain, GmshMesh) else domain_measure(domain)
    if d >= extent:
        raise InputError(f"mesh file {where}: spacing {d:g} is larger than the mesh (smallest extent "
                         f"{extent:.4g}): are the mesh and the spacing in the same units?")
    implied = measure / d**domain.dim
    if implied > max_particles:
        raise InputError(f"mesh file {where}: spacing {d:g} implies about {implied:.3g} particles in a mesh of "
                         f"{'area' if domain.dim == 2 else 'volume'} {measure:.4g} (more than {max_particles:g}): "
                         "are the mesh and the spacing in the same units?")
