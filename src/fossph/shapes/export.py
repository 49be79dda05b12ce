"""ParaView output of particles (tags, normals) and of the domain geometry, as ``.vtu`` via meshio.

* :func:`write_particles` -- one vertex cell per particle; point data ``normal``
  (3 components, the bisector on corners), ``wall_tags`` (bit ``k`` set when the
  particle lies on the ``k``-th wall), one 0/1 array ``wall_<name>`` per wall,
  ``boundary``, ``spacing``, ``volume``, ``h`` and any extra fields. The wall order
  (bit / index ``k`` and its name) goes to the companion text file
  ``<file>.walls.txt``, one ``k name`` per line. A set of several regions
  (:class:`fossph.shapes.Assembly`) also gets ``region`` (the index of the particle's
  first region, -1 for none), ``region_tags`` (bit ``k`` set in region ``k``: a shared
  interface particle has two), ``interface`` (the index of its interface, -1 for none)
  and ``interface_normal``; their names go to ``<file>.regions.txt``, lines
  ``region k name`` and ``interface k name``.
* :func:`write_domain` -- a polygon's rings as line cells, an extrusion's side
  walls as quads plus triangulated caps, a surface's triangles; cell data
  ``wall`` holds the index of the wall name (same order as the companion file).
  An assembly's rings are line cells too, each interface edge once (from side ``a``):
  ``wall`` indexes its walls then its interfaces (in the companion file after the
  walls) and ``region`` the region the edge bounds.

Use the Glyph filter on ``normal`` in ParaView to see the normals.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FossphError, InputError
from ..io.atomic import atomic_save, atomic_write
from ..particles import Particles
from .assembly import Assembly
from .polygon import Polygon
from .solid import Extrusion, Surface


def _meshio() -> Any:
    try:
        import meshio
    except ImportError:  # pragma: no cover - depends on the environment
        raise FossphError("VTK output needs meshio: pip install 'fossph[vtk]'") from None
    return meshio


def _pad3(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))]) if a.shape[1] < 3 else a


def _target(path) -> Path:
    p = Path(path)
    if p.suffix.lower() != ".vtu":
        raise InputError(f"VTK output file {p} must end in .vtu")
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _write_names(path: Path, names: list[str]) -> None:
    with atomic_write(path.with_name(path.name + ".walls.txt"), "w") as fh:
        fh.write("".join(f"{k} {name}\n" for k, name in enumerate(names)))


def write_particles(path, particles: Particles, fields: dict[str, Any] | None = None) -> Path:
    """Write ``particles`` to the ``.vtu`` file ``path`` (plus ``<path>.walls.txt``); returns the path."""
    meshio = _meshio()
    if not isinstance(particles, Particles):
        raise InputError("write_particles needs a fossph Particles object")
    p = _target(path)
    n = particles.n
    data: dict[str, np.ndarray] = {
        "normal": _pad3(particles.normals()),
        "wall_tags": particles.wall_tags(),
        "boundary": particles.boundary_mask().astype(np.uint8),
        "spacing": particles.spacing, "volume": particles.volume, "h": particles.h,
    }
    for name, wall in particles.walls.items():
        on = np.zeros(n, dtype=np.uint8)
        on[wall.index] = 1
        data[f"wall_{name}"] = on
    if particles.regions or particles.interfaces:
        data.update(_region_fields(particles))
    for name, arr in (fields or {}).items():
        a = np.asarray(arr)
        if a.shape[0] != n or a.ndim not in (1, 2):
            raise InputError(f"field {name!r} must have shape ({n},) or ({n}, k), got {a.shape}")
        data[str(name)] = _pad3(a) if a.ndim == 2 and a.shape[1] < 3 else a
    mesh = meshio.Mesh(_pad3(particles.x), [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))], point_data=data)
    atomic_save(p, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
    _write_names(p, list(particles.walls))
    if particles.regions or particles.interfaces:
        with atomic_write(p.with_name(p.name + ".regions.txt"), "w") as fh:
            fh.write("".join(f"region {k} {name}\n" for k, name in enumerate(particles.regions)))
            fh.write("".join(f"interface {k} {name}\n" for k, name in enumerate(particles.interfaces)))
    return p


def _region_fields(particles: Particles) -> dict[str, np.ndarray]:
    """Point data of the regions and interfaces (module docstring)."""
    n = particles.n
    region = np.full(n, -1, dtype=np.int64)
    tags = np.zeros(n, dtype=np.int64)
    for k, idx in reversed(list(enumerate(particles.regions.values()))):
        region[idx] = k
        tags[idx] |= 1 << k
    face_id = np.full(n, -1, dtype=np.int64)
    normal = np.zeros((n, particles.dim))
    for k, face in enumerate(particles.interfaces.values()):
        face_id[face.particles()] = k
        normal[face.index] = face.normal
        if face.twin is not None:
            normal[face.twin] = face.normal
    return {"region": region, "region_tags": tags, "interface": face_id, "interface_normal": _pad3(normal)}


def write_domain(path, domain) -> Path:
    """Write the boundary of ``domain`` to the ``.vtu`` file ``path``; returns the path."""
    meshio = _meshio()
    p = _target(path)
    if isinstance(domain, Polygon):
        names = domain.wall_names
        pts: list[np.ndarray] = []
        lines: list[np.ndarray] = []
        tag: list[int] = []
        off = 0
        for ring in domain.rings:
            k = ring.vertices.shape[0]
            pts.append(ring.vertices)
            lines.append(np.column_stack([off + np.arange(k), off + (np.arange(k) + 1) % k]))
            tag.extend(names.index(nm) for nm in ring.names)
            off += k
        mesh = meshio.Mesh(_pad3(np.vstack(pts)), [("line", np.vstack(lines))],
                           cell_data={"wall": [np.asarray(tag, dtype=np.int64)]})
    elif isinstance(domain, Assembly):
        mesh, names = _assembly_mesh(meshio, domain)
    elif isinstance(domain, Extrusion):
        mesh, names = _extrusion_mesh(meshio, domain)
    elif isinstance(domain, Surface):
        names = domain.wall_names
        face_tag = np.array([names.index(nm) for nm in domain.face_names], dtype=np.int64)
        mesh = meshio.Mesh(domain.vertices, [("triangle", domain.faces)], cell_data={"wall": [face_tag]})
    else:
        raise InputError(f"write_domain: unknown domain type {type(domain).__name__}")
    atomic_save(p, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
    _write_names(p, names)
    return p


def _assembly_mesh(meshio, dom: Assembly):
    if dom.dim == 3:
        raise InputError("write_domain: a 3D assembly is not written (write_particles shows its regions and interfaces)")
    names = dom.wall_names + dom.interface_names
    pts: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    tag: list[int] = []
    region: list[int] = []
    off = 0
    for r, (rname, rings) in enumerate(dom.region_rings.items()):
        for ring in rings:
            k = ring.vertices.shape[0]
            keep = [e for e in range(k) if ring.names[e] not in dom.sides or dom.sides[ring.names[e]][0] == rname]
            pts.append(ring.vertices)
            lines.append(np.column_stack([off + np.asarray(keep, dtype=np.int64),
                                          off + (np.asarray(keep, dtype=np.int64) + 1) % k]).reshape(-1, 2))
            tag.extend(names.index(ring.names[e]) for e in keep)
            region.extend([r] * len(keep))
            off += k
    mesh = meshio.Mesh(_pad3(np.vstack(pts)), [("line", np.vstack(lines))],
                       cell_data={"wall": [np.asarray(tag, dtype=np.int64)], "region": [np.asarray(region, dtype=np.int64)]})
    return mesh, names


def _extrusion_mesh(meshio, dom: Extrusion):
    import shapely

    names = dom.wall_names
    pts: list[np.ndarray] = []
    quads: list[np.ndarray] = []
    qtag: list[int] = []
    off = 0
    for ring in dom.polygon.rings:
        k = ring.vertices.shape[0]
        bottom = np.column_stack([ring.vertices, np.full(k, dom.z0)])
        top = np.column_stack([ring.vertices, np.full(k, dom.z1)])
        pts += [bottom, top]
        i = np.arange(k)
        j = (i + 1) % k
        quads.append(np.column_stack([off + i, off + j, off + k + j, off + k + i]))
        qtag.extend(names.index(nm) for nm in ring.names)
        off += 2 * k
    tris = shapely.constrained_delaunay_triangles(dom.polygon.geometry)
    tri_pts, tri_cells, ttag = [], [], []
    for t in tris.geoms:
        c = np.asarray(t.exterior.coords)[:3, :2]
        for z, name in ((dom.z0, dom.bottom), (dom.z1, dom.top)):
            tri_pts.append(np.column_stack([c, np.full(3, z)]))
            tri_cells.append(off + np.arange(3))
            ttag.append(names.index(name))
            off += 3
    points = np.vstack(pts + tri_pts)
    cells = [("quad", np.vstack(quads))]
    tags = [np.asarray(qtag, dtype=np.int64)]
    if tri_cells:
        cells.append(("triangle", np.vstack(tri_cells)))
        tags.append(np.asarray(ttag, dtype=np.int64))
    return meshio.Mesh(points, cells, cell_data={"wall": tags}), names
