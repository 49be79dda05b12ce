"""Real geometry: polygons with holes, extrusions, boxes and closed surfaces, and their particles.

Needs the ``geometry`` extra (``pip install 'fossph[geometry]'``: shapely, trimesh);
``import fossph`` does not import this package.

Typical use::

    import fossph as fs
    from fossph import shapes

    plate = shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)],
                           holes=[shapes.circle((0, 0), 0.4)],
                           names={"ymin": [0], "xmax": [1], "ymax": [2], "xmin": [3]},
                           hole_names=["hole"])
    p = shapes.generate(plate, spacing=0.02, smoothing=1.1)
    print(shapes.quality_report(p))
    shapes.write_particles("plate.vtu", p)

Several regions sharing boundaries (an insulated wire), with an interface ``"core|insulation"``::

    wire = shapes.Assembly({"core": shapes.Polygon(shapes.circle((0, 0), 2)),
                            "insulation": shapes.Polygon(shapes.circle((0, 0), 3),
                                                         holes=[shapes.circle((0, 0), 2)], names="outer")})
    p = shapes.generate(wire, spacing=0.2)   # p.regions, p.interfaces

A Gmsh mesh (``.msh`` read with meshio, ``.geo`` meshed with gmsh: the ``mesh`` extra), its physical
groups naming the walls and regions: particles generated in its geometry, or its nodes::

    part = shapes.read_gmsh("part.msh")
    p = shapes.generate(part.domain(), spacing=0.02)   # or: p = part.nodes()
"""

from .assembly import Assembly
from .count import domain_measure, expected_size
from .export import write_domain, write_particles
from .generate import LATTICES, generate, relax_points
from .meshfile import GmshMesh, read_gmsh
from .polygon import Polygon, circle, read_polygon
from .quality import QualityReport, quality_report
from .solid import Box, Extrusion, Surface, closest_point_on_triangle, read_surface, rectangle_polygon

__all__ = [
    "Assembly", "Box", "Extrusion", "GmshMesh", "LATTICES", "Polygon", "QualityReport", "Surface", "circle",
    "closest_point_on_triangle", "domain_measure", "expected_size", "generate", "quality_report", "read_gmsh",
    "read_polygon", "read_surface", "rectangle_polygon", "relax_points", "write_domain", "write_particles",
]
