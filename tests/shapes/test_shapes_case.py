"""Geometry domains in case files: polygon, extrusion and surface; invalid geometry exits with 2."""

import numpy as np
import pytest

import fossph as fs

pytest.importorskip("shapely")
trimesh = pytest.importorskip("trimesh")
from fossph import shapes  # noqa: E402
from fossph.app.case import CaseFile  # noqa: E402
from fossph.cli import main  # noqa: E402

REST = """
[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0

[initial]
T = 0.0

[time]
end = 0.01
dt = 1e-3
"""


def case_text(domain: str, walls: dict[str, str]) -> str:
    bcs = "".join(f"\n[boundary.{w}]\n{spec}\n" for w, spec in walls.items())
    return f"[domain]\n{domain}\n{REST}{bcs}"


PLATE = """type = "polygon"
vertices = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
holes = [{center = [0, 0], radius = 0.4}]
names = {left = [3]}
hole_names = ["hole"]
spacing = 0.1"""


def test_polygon_case_builds_the_same_particles_as_the_api():
    case = CaseFile.from_text(case_text(PLATE, {"outer": 'type = "flux"', "left": 'type = "dirichlet"\nvalue = 1.0',
                                                "hole": 'type = "convection"\nh = 2.0\nt_inf = 0.0'}))
    assert case.walls == ("outer", "left", "hole") and case.dim == 2
    p = case.particles()
    q = shapes.generate(shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4)],
                                       names={"left": [3]}, hole_names=["hole"]), 0.1)
    assert np.array_equal(p.x, q.x)
    sim = case.simulation(case.build())
    res = sim.run(case.times)
    # maximum principle: start 0, the left wall at 1, the hole cooled towards 0, the rest insulated
    assert res.temperatures.min() >= -1e-12 and res.temperatures.max() <= 1.0 + 1e-12
    assert res.at(case.times[-1])[~p.boundary_mask()].max() > 1e-3  # heat has entered from the left wall


def test_extrusion_and_surface_cases(tmp_path):
    ext = case_text('type = "extrusion"\nvertices = [[0, 0], [1, 0], [1, 0.5], [0.5, 0.5], [0.5, 1], [0, 1]]\n'
                    'z = [0, 0.2]\nspacing = "0.1"\nlattice = "hexagonal"',
                    {"outer": 'type = "flux"', "zmin": 'type = "dirichlet"\nvalue = 0.0',
                     "zmax": 'type = "dirichlet"\nvalue = 1.0'}).replace("[initial]\nT = 0.0", '[initial]\nT = "5 * z"')
    case = CaseFile.from_text(ext)
    p = case.particles()
    assert p.dim == 3 and set(p.walls) == {"outer", "zmin", "zmax"}
    # the linear profile between the end faces, insulated side walls, is an exact steady solution:
    # a first-order consistent scheme keeps it (to rounding) through the run
    res = case.simulation(case.build()).run(case.times)
    np.testing.assert_allclose(res.at(case.times[-1]), 5 * p.x[:, 2], rtol=0, atol=1e-12)
    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "ball.stl")
    (tmp_path / "ball.toml").write_text(case_text('type = "surface"\nfile = "ball.stl"\nspacing = 0.25',
                                                  {"surface": 'type = "dirichlet"\nvalue = 0.0'}))
    case = CaseFile.load(tmp_path / "ball.toml")            # the STL path is relative to the case file
    assert case.walls == ("surface",)
    q = shapes.generate(shapes.read_surface(tmp_path / "ball.stl"), 0.25)
    assert np.array_equal(case.particles().x, q.x)           # the same particles as the API gives


@pytest.mark.parametrize("domain, words", [
    ('type = "polygon"\nvertices = [[0, 0], [1, 1], [1, 0], [0, 1]]\nspacing = 0.1', "Self-intersection"),
    ('type = "polygon"\nvertices = [[0, 0], [1, 0], [2, 0]]\nspacing = 0.1', "zero area"),
    ('type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1]]\nholes = [[[5, 5], [6, 5], [6, 6]]]\nspacing = 0.1',
     "outside shell"),
    ('type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1]]\nnames = {a = [9]}\nspacing = 0.1', "numbered 0..2"),
    ('type = "polygon"\nfile = "nope.wkt"\nspacing = 0.1', "does not exist"),
    ('type = "surface"\nfile = "open.stl"\nspacing = 0.1', "not watertight"),
    ('type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1]]\nspacing = 0.1\nspacng = 1', "unknown key"),
    ('type = "polygon"\nvertices = [[0, 0], [1, 0], [1, 1]]\nspacing = 0.1\nlattice = "cubic"', "domain.lattice"),
])
def test_invalid_geometry_in_a_case_exits_with_2_and_one_line(tmp_path, capsys, domain, words):
    box = trimesh.creation.box()
    trimesh.Trimesh(box.vertices, box.faces[:-1]).export(tmp_path / "open.stl")
    path = tmp_path / "bad.toml"
    path.write_text(case_text(domain, {"outer": 'type = "flux"'}))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1, err


def test_spacing_expression_in_a_case_grades_the_particles():
    text = case_text(PLATE.replace("spacing = 0.1", 'spacing = "0.06 + 0.04 * abs(x)"'),
                     {"outer": 'type = "flux"', "left": 'type = "dirichlet"\nvalue = 1.0', "hole": 'type = "flux"'})
    p = CaseFile.from_text(text).particles()
    assert np.allclose(p.spacing, 0.06 + 0.04 * np.abs(p.x[:, 0]))
    with pytest.raises(fs.InputError, match="particles.grading"):
        CaseFile.from_text(text + '\n[particles]\ngrading = {type = "sine"}\n')
