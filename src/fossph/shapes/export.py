"""ParaView output of particles (tags, normals) and of the domain geometry, as ``.vtu`` via meshio.

* :func:`write_particles` -- one vertex cell per particle; point data ``normal``
  (3 components, the bisector on corners), ``wall_tags`` (bit ``k`` set when the
  particle lies on the ``k``-th wall), one 0/1 array ``wall_<name>`` per wall,
  ``boundary``, ``spacing``, ``volume``, ``h`` and any extra fields. The wall order
  (bit / index ``k`` and its name) goes to the companion text file
  ``<file>.walls.txt``, one ``k name`` per line.
* :func:`write_domain` -- a polygon's rings as line cells, an extrusion's side
  walls as quads plus triangulated caps, a surface's triangles; cell data
  ``wall`` holds the index of the wall name (same order as the companion file).

Use the Glyph filter on ``normal`` in ParaView to see the normals.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FossphError, InputError
from ..io.atomic import atomic_save, atomic_write
from ..particles import Particles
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
    for name, arr in (fields or {}).items():
        a = np.asarray(arr)
        if a.shape[0] != n or a.ndim not in (1, 2):
            raise InputError(f"field {name!r} must have shape ({n},) or ({n}, k), got {a.shape}")
        data[str(name)] = _pad3(a) if a.ndim == 2 and a.shape[1] < 3 else a
    mesh = meshio.Mesh(_pad3(particles.x), [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))], point_data=data)
    atomic_save(p, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
    _write_names(p, list(particles.walls))
    return p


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
