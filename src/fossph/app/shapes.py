"""A case file's ``[domain]`` table of a :mod:`fossph.shapes` domain: the domain and its particles
from a plain mapping.

Schema of ``spec`` (keys not listed are an error)::

    type        "polygon" | "extrusion" | "box" | "surface" | "assembly" | "gmsh"

    # polygon and extrusion: the 2D outline, either inline or from a file
    vertices    [[x, y], ...]                 exterior ring (or ``file``); a ring may be a circle:
    holes       [ring, ...]; a ring is [[x, y], ...] or {center = [x, y], radius = r, segments = 512}
    file        "plate.wkt" | "plate.geojson" (relative to ``base``)
    names       "name" | {name = [edge indices]}  exterior edge names (default "outer")
    hole_names  ["name" | {name = [edge indices]}, ...]  (default "hole0", "hole1", ...)
    corner_angle  degrees (default 25)

    # extrusion
    z           [z0, z1]; bottom / top: cap wall names (default "zmin" / "zmax")

    # box: lower = [x, y, z], upper = [x, y, z]; walls xmin ... zmax

    # surface
    file        "part.stl" | "part.obj"
    regions     {name = {normal = [nx, ny, nz], angle = 10, lower = [..], upper = [..]}}
    crease_angle  degrees (default 30)

    # assembly: several regions sharing boundaries (fossph.shapes.Assembly)
    regions     {name = {type = "polygon", vertices = ..., holes = ..., names = ...}, ...}
                (a polygon spec per region, in order; ``type`` may be left out; in 3D
                "extrusion" or "box" specs, side by side over one z range or stacked along z)
    interfaces  {name = [a, b]}  optional names and side order of shared boundaries
                (unnamed ones are "<a>|<b>"; the normal points from a into b)
    tolerance   shared-boundary distance [m] (default 1e-6 x the largest extent)

    # gmsh: a mesh whose physical groups name the walls (and, several of top dimension, the regions)
    file        "part.msh" (read with meshio) | "part.geo" (meshed with the gmsh package)
    particles   "generate" (default: particles at ``spacing`` inside the mesh's boundary; a 2D mesh
                becomes a polygon, or an assembly of one polygon per region, a 3D one a surface) |
                "nodes" (the mesh nodes, lumped volumes; no spacing, lattice, clearance, jitter)
    corner_angle (2D) / crease_angle (3D) as for polygon / surface

    # particles (all types; with gmsh particles = "nodes" only smoothing)
    spacing     d (number) or an expression of x, y (, z) for graded spacing
    lattice     "square" (2D) | "cubic" (3D) | "hexagonal"
    smoothing   h / d (default 1.0); clearance (0.5); jitter (0); seed (0); relax (40)

Every error is a one-line :class:`~fossph.errors.InputError` naming the key
(prefixed with ``field``, default ``"domain"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..particles import Particles
from .expressions import Expression, suggest

GEOMETRY_KEYS = {
    "polygon": {"vertices", "holes", "file", "names", "hole_names", "corner_angle"},
    "extrusion": {"vertices", "holes", "file", "names", "hole_names", "corner_angle", "z", "bottom", "top"},
    "box": {"lower", "upper"},
    "surface": {"file", "regions", "crease_angle"},
    "assembly": {"regions", "interfaces", "tolerance"},
    "gmsh": {"file", "particles", "corner_angle", "crease_angle"},
}
#: how a gmsh domain gets its particles
GMSH_PARTICLES = ("generate", "nodes")
#: the region types of an assembly
REGION_TYPES = ("polygon", "extrusion", "box")
PARTICLE_KEYS = {"spacing", "lattice", "smoothing", "clearance", "jitter", "seed", "relax"}


def _suggest(name, options) -> str:
    return suggest(name, sorted(options))


def _path(value, base, field: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InputError(f"{field}: expected a file path string, got {value!r}")
    p = Path(value)
    return p if p.is_absolute() or base is None else Path(base) / p


def _ring(value, field: str):
    from ..shapes.polygon import circle

    if isinstance(value, Mapping):
        extra = set(value) - {"center", "radius", "segments"}
        if extra or "radius" not in value:
            raise InputError(f"{field}: a circle ring needs center, radius (and optionally segments)"
                             f"{'; unknown ' + repr(sorted(extra)[0]) if extra else ''}")
        return circle(value.get("center", (0.0, 0.0)), value["radius"], value.get("segments", 512))
    return value


def _assembly(spec: Mapping, base, field: str):
    from ..shapes.assembly import Assembly

    regions = spec.get("regions")
    if not isinstance(regions, Mapping) or not regions:
        raise InputError(f"{field}.regions: give the regions as tables [{field}.regions.NAME] "
                         "(a polygon, extrusion or box spec each)")
    built = {}
    for name, sub in regions.items():
        where = f"{field}.regions.{name}"
        if not isinstance(sub, Mapping):
            raise InputError(f"{where}: expected a table, got {type(sub).__name__}")
        kind = sub.get("type", "polygon")
        if kind not in REGION_TYPES:
            raise InputError(f"{where}.type: expected one of {', '.join(REGION_TYPES)}, got {kind!r}")
        extra = sorted(set(sub) & PARTICLE_KEYS)
        if extra:
            raise InputError(f"{where}: {extra[0]!r} belongs to [{field}], not to a region")
        built[name] = domain_from_spec({**sub, "type": kind}, base, where)
    faces = spec.get("interfaces", {})
    if not isinstance(faces, Mapping):
        raise InputError(f"{field}.interfaces: expected a table {{name = [a, b]}}, got {faces!r}")
    tolerance = spec.get("tolerance")
    if tolerance is not None and (isinstance(tolerance, bool) or not isinstance(tolerance, (int, float))):
        raise InputError(f"{field}.tolerance: expected a number, got {tolerance!r}")
    try:
        return Assembly(built, faces, tolerance)
    except InputError as err:
        msg = str(err)
        raise InputError(msg if msg.startswith(field) else f"{field}.{msg}") from None


def _gmsh(spec: Mapping, base, field: str):
    """A gmsh domain: the shapes domain of the mesh's geometry (``particles = "generate"``) or the
    :class:`~fossph.shapes.meshfile.GmshMesh` itself, whose nodes are the particles (``"nodes"``)."""
    from ..shapes.meshfile import read_gmsh

    mode = spec.get("particles", "generate")
    if mode not in GMSH_PARTICLES:
        raise InputError(f"{field}.particles: expected one of {', '.join(GMSH_PARTICLES)}, got {mode!r}")
    if "file" not in spec:
        raise InputError(f"{field}.file: missing (a gmsh domain needs file = \"part.msh\" or \"part.geo\")")
    for key in ("corner_angle", "crease_angle"):
        value = spec.get(key, 25.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{field}.{key}: expected a number of degrees, got {value!r}")
    if mode == "nodes":
        extra = sorted(set(spec) & (PARTICLE_KEYS - {"smoothing"} | {"corner_angle", "crease_angle"}))
        if extra:
            raise InputError(f"{field}.{extra[0]}: the mesh nodes are the particles (particles = \"nodes\"); "
                             "leave it out")
    try:
        mesh = read_gmsh(_path(spec["file"], base, f"{field}.file"))
        if mode == "nodes":
            return mesh
        return mesh.domain(spec.get("corner_angle", 25.0), spec.get("crease_angle", 30.0))
    except InputError as err:
        msg = str(err)
        raise InputError(msg if msg.startswith(field) else f"{field}: {msg}") from None


def domain_from_spec(spec: Mapping, base=None, field: str = "domain"):
    """The domain object described by ``spec`` (see the module docstring)."""
    from ..shapes.polygon import Polygon, read_polygon
    from ..shapes.solid import Box, Extrusion, read_surface

    if not isinstance(spec, Mapping):
        raise InputError(f"{field}: expected a table, got {type(spec).__name__}")
    kind = spec.get("type")
    if kind not in GEOMETRY_KEYS:
        raise InputError(f"{field}.type: expected one of {', '.join(GEOMETRY_KEYS)}, got {kind!r}"
                         f"{_suggest(kind, GEOMETRY_KEYS) if isinstance(kind, str) else ''}")
    allowed = GEOMETRY_KEYS[kind] | PARTICLE_KEYS | {"type"}
    for key in spec:
        if key not in allowed:
            raise InputError(f"{field}: unknown key {key!r} for a {kind} domain{_suggest(key, allowed)}")
    if kind == "assembly":
        return _assembly(spec, base, field)
    if kind == "gmsh":
        return _gmsh(spec, base, field)
    try:
        if kind in ("polygon", "extrusion"):
            angle = spec.get("corner_angle", 25.0)
            if ("file" in spec) == ("vertices" in spec):
                raise InputError("give exactly one of vertices and file")
            if "file" in spec:
                if "holes" in spec:
                    raise InputError("holes come from the file; do not give them too")
                poly = read_polygon(_path(spec["file"], base, f"{field}.file"), spec.get("names"),
                                    spec.get("hole_names"), angle)
            else:
                holes = [_ring(h, f"{field}.holes[{i}]") for i, h in enumerate(spec.get("holes", []) or [])]
                poly = Polygon(_ring(spec["vertices"], f"{field}.vertices"), holes, spec.get("names"),
                               spec.get("hole_names"), angle)
            if kind == "polygon":
                return poly
            z = spec.get("z")
            if not isinstance(z, (list, tuple)) or len(z) != 2:
                raise InputError(f"z must be [z0, z1], got {z!r}")
            return Extrusion(poly, float(z[0]), float(z[1]), spec.get("bottom", "zmin"), spec.get("top", "zmax"))
        if kind == "box":
            return Box(spec.get("lower", (0.0, 0.0, 0.0)), spec.get("upper", (1.0, 1.0, 1.0)))
        if "file" not in spec:
            raise InputError("a surface domain needs file = \"part.stl\"")
        return read_surface(_path(spec["file"], base, f"{field}.file"), spec.get("regions"),
                            spec.get("crease_angle", 30.0))
    except InputError as err:
        msg = str(err)
        raise InputError(msg if msg.startswith(field) else f"{field}: {msg}") from None
    except (TypeError, ValueError) as err:
        raise InputError(f"{field}: {err}") from None


def particles_from_spec(spec: Mapping, base=None, field: str = "domain") -> Particles:
    """Particles for the domain described by ``spec`` (see the module docstring).

    ``base`` is the directory relative file paths are resolved against (the case
    file's directory).
    """
    from ..shapes.generate import generate
    from ..shapes.meshfile import GmshMesh, check_spacing

    domain = domain_from_spec(spec, base, field)
    if isinstance(domain, GmshMesh):
        try:
            return domain.nodes(spec.get("smoothing", 1.0))
        except InputError as err:
            raise InputError(f"{field}: {err}") from None
    if "spacing" not in spec:
        raise InputError(f"{field}.spacing: missing (a number, or an expression of x, y, z)")
    spacing = spec["spacing"]
    if isinstance(spacing, str):
        names = ("x", "y") if domain.dim == 2 else ("x", "y", "z")
        expr = Expression(spacing, variables=names, field=f"{field}.spacing")

        def spacing(x, expr=expr, names=names):
            return np.broadcast_to(expr(**{n: x[:, a] for a, n in enumerate(names)}), (x.shape[0],))
    elif isinstance(spacing, bool) or not isinstance(spacing, (int, float)):
        raise InputError(f"{field}.spacing: expected a number or an expression string, got {spacing!r}")
    if spec.get("type") == "gmsh" and not callable(spacing):
        try:
            check_spacing(domain, spacing, str(spec.get("file")))
        except InputError as err:
            raise InputError(f"{field}.spacing: {err}") from None
    opts = {k: spec[k] for k in ("lattice", "smoothing", "clearance", "jitter", "seed", "relax") if k in spec}
    try:
        return generate(domain, spacing, **opts)
    except InputError as err:
        raise InputError(f"{field}: {err}") from None
    except (TypeError, ValueError) as err:
        raise InputError(f"{field}: {err}") from None
