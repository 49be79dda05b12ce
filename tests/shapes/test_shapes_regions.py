"""Domains of several regions (fossph.shapes.Assembly): interface particles, regions, materials."""

import numpy as np
import pytest

import fossph as fs

pytest.importorskip("shapely")
from fossph import shapes  # noqa: E402
from fossph.app.case import CaseFile  # noqa: E402
from fossph.errors import InputError  # noqa: E402
from fossph.materials import Materials, split_interface  # noqa: E402


def wire():
    return shapes.Assembly({"core": shapes.Polygon(shapes.circle((0, 0), 2)),
                            "insulation": shapes.Polygon(shapes.circle((0, 0), 3), holes=[shapes.circle((0, 0), 2)],
                                                         names="outer")})


def halves():
    return shapes.Assembly({"left": shapes.rectangle_polygon((0, 0), (1, 1)),
                            "right": shapes.rectangle_polygon((1, 0), (2, 1))})


def rows(x):
    """Row set of positions rounded to 1e-9 (to compare sets of particles)."""
    return {tuple(r) for r in np.round(x, 9)}


@pytest.mark.parametrize("lattice", ["square", "hexagonal"])
def test_wire_regions_interface_and_wall(lattice):
    d = 0.2
    dom = wire()
    assert dom.wall_names == ["outer"] and dom.sides == {"core|insulation": ("core", "insulation")}
    p = shapes.generate(dom, d, lattice=lattice)
    r = np.linalg.norm(p.x, axis=1)
    core, ins = p.regions["core"], p.regions["insulation"]
    covered = np.zeros(p.n, dtype=bool)
    covered[core] = covered[ins] = True
    assert covered.all()
    face = p.interfaces["core|insulation"]
    assert face.sides == ("core", "insulation") and face.twin is None
    assert np.abs(r[face.index] - 2.0).max() < 1e-4           # on the circle (512-gon chord 4e-5)
    radial = p.x[face.index] / r[face.index, None]
    assert np.abs(np.sum(face.normal * radial, axis=1) - 1.0).max() < 1e-9   # outward from the core
    assert abs(face.index.size - 2 * np.pi * 2 / d) <= 1
    assert np.array_equal(np.intersect1d(core, ins), np.sort(face.index))  # shared: in both, only they
    assert list(p.walls) == ["outer"]
    wall = p.walls["outer"]
    assert np.abs(r[wall.index] - 3.0).max() < 1e-4 and not np.isin(wall.index, face.index).any()
    # interiors keep the clearance from their own boundary, interface included
    inner = np.setdiff1d(core, face.index)
    assert r[inner].max() <= 2.0 - 0.5 * d * (1 - 1e-6)
    outer = np.setdiff1d(ins, np.concatenate([face.index, wall.index]))
    assert r[outer].min() >= 2.0 + 0.5 * d * (1 - 1e-6) - 1e-4 and r[outer].max() <= 3.0 - 0.5 * d * (1 - 1e-6)
    assert abs(dom.interface_length - 4 * np.pi) < 1e-3
    for h in (d, d / 2):
        n = p.n if h == d else shapes.generate(dom, h, lattice=lattice).n
        est = shapes.expected_size(dom, h, lattice).particles
        assert abs(n - est) < 0.03 * est
    q = shapes.quality_report(p)
    assert q.regions == {"core": core.size, "insulation": ins.size} and q.interfaces == {"core|insulation": face.index.size}
    assert "core|insulation" in str(q) and q.ok


def test_wire_materials_resolve_with_and_without_contact():
    p = shapes.generate(wire(), 0.25, jitter=0.4)
    on = p.interfaces["core|insulation"].index
    assert np.abs(np.linalg.norm(p.x[on], axis=1) - 2.0).max() < 1e-4   # jitter leaves the interface on its curve
    mats = {"copper": fs.Material(k=101.0), "pvc": fs.Material(k=11.0, rho=2.0)}
    m = Materials(mats, regions={"copper": "core", "pvc": "insulation"}).resolve(p)
    assert len(m.interfaces) == 1
    face = m.interfaces[0]
    assert (face.name, face.a, face.b, face.h_c) == ("core|insulation", 0, 1, None)
    r = np.linalg.norm(p.x, axis=1)
    assert np.all(m.material_id[r < 1.99] == 0) and np.all(m.material_id[r > 2.01] == 1)
    twinned = split_interface(p, "core|insulation")
    m2 = Materials(mats, regions={"copper": "core", "pvc": "insulation"}, contact={"core|insulation": 50.0}).resolve(twinned)
    assert m2.interfaces[0].h_c == 50.0 and twinned.n == p.n + face.face.index.size


def test_straight_interface_keeps_its_particles_on_the_line_under_jitter():
    d = 0.1
    plain = shapes.generate(halves(), d)
    block = fs.rectangle((21, 11), (0, 0), (2, 1))
    assert rows(plain.x) == rows(block.x)                       # the block's lattice, interface on x = 1
    assert np.isclose(plain.volume.sum(), block.volume.sum())
    for name, wall in block.walls.items():
        assert rows(plain.x[plain.walls[name].index]) == rows(block.x[wall.index])
    p = shapes.generate(halves(), d, jitter=0.4, seed=3)
    face = p.interfaces["left|right"]
    assert np.all(p.x[face.index, 0] == 1.0) and np.allclose(face.normal, [1.0, 0.0])
    assert rows(p.x[face.index]) == {(1.0, round(0.1 * k, 9)) for k in range(11)}   # corners kept
    moved = ~np.isin(np.arange(p.n), face.index) & ~p.boundary_mask()
    assert np.abs(p.x[moved] - plain.x[moved]).max() > 0.01    # the interior did move
    left, right = np.setdiff1d(p.regions["left"], face.index), np.setdiff1d(p.regions["right"], face.index)
    assert p.x[left, 0].max() <= 1.0 - 0.05 * (1 - 1e-9) and p.x[right, 0].min() >= 1.0 + 0.05 * (1 - 1e-9)
    # the corners where the interface meets the walls are on both: wall particles and interface particles
    for y, wall, normal in ((0.0, "ymin", [0.0, -1.0]), (1.0, "ymax", [0.0, 1.0])):
        i = int(p.nearest([[1.0, y]])[0])
        assert np.array_equal(p.x[i], [1.0, y]) and i in face.index
        assert np.allclose(p.walls[wall].normal[p.walls[wall].index == i], [normal])
    m = Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=1000.0)}, regions={"a": "left", "b": "right"}).resolve(p)
    assert np.all(m.material_id[right] == 1) and np.all(m.material_id[face.index] == 0)


def test_chip_on_board_t_junction_and_named_interface():
    dom = shapes.Assembly({"board": shapes.rectangle_polygon((0, 0), (2, 1)),
                           "chip": shapes.rectangle_polygon((0.5, 1), (1.5, 1.5))},
                          interfaces={"solder": ["chip", "board"]})
    assert dom.sides == {"solder": ("chip", "board")} and "solder" not in dom.wall_names
    p = shapes.generate(dom, 0.1)
    face = p.interfaces["solder"]
    assert np.allclose(p.x[face.index, 1], 1.0) and np.allclose(face.normal, [0.0, -1.0])   # chip into board
    assert rows(p.x[face.index]) == {(round(0.5 + 0.1 * k, 9), 1.0) for k in range(11)}
    i = int(p.nearest([[0.5, 1.0]])[0])
    assert {w for w, wall in p.walls.items() if i in wall.index} == {"ymax", "xmin"}  # board top, chip side
    assert np.allclose(p.walls["xmin"].normal[p.walls["xmin"].index == i], [[-1.0, 0.0]])
    # no wall particle on the solder line between its ends
    top = p.walls["ymax"].index
    assert not np.any((np.abs(p.x[top, 1] - 1.0) < 1e-12) & (p.x[top, 0] > 0.55) & (p.x[top, 0] < 1.45))


def test_reentrant_junction_of_one_wall_takes_the_bisector_as_a_polygon_does():
    dom = shapes.Assembly({"board": shapes.Polygon([(0, 0), (2, 0), (2, 1), (0, 1)]),
                           "chip": shapes.Polygon([(0.5, 1), (1.5, 1), (1.5, 1.5), (0.5, 1.5)])})
    p = shapes.generate(dom, 0.1)
    wall = p.walls["outer"]
    for corner, normal in (((0.5, 1.0), [-1.0, 1.0]), ((1.5, 1.0), [1.0, 1.0])):   # re-entrant: one bisector
        i = int(p.nearest([corner])[0])
        assert np.allclose(wall.normal[wall.index == i], [np.array(normal) / np.sqrt(2.0)])
        assert i in p.interfaces["board|chip"].index
    i = int(p.nearest([(0.5, 1.5)])[0])                                              # convex: both normals
    assert {tuple(n) for n in np.round(wall.normal[wall.index == i], 12)} == {(0.0, 1.0), (-1.0, 0.0)}


def test_three_regions_meeting_at_a_point_resolve():
    dom = shapes.Assembly({"a": shapes.rectangle_polygon((0, 0), (1, 1)), "b": shapes.rectangle_polygon((1, 0), (2, 1)),
                           "c": shapes.rectangle_polygon((0, 1), (2, 2))})
    assert list(dom.sides) == ["a|b", "a|c", "b|c"]
    p = shapes.generate(dom, 0.1)
    assert rows(p.x) == rows(fs.rectangle((21, 21), (0, 0), (2, 2)).x)
    i = int(p.nearest([[1.0, 1.0]])[0])
    assert [n for n, idx in p.regions.items() if i in idx] == ["a", "b"]
    assert [n for n, f in p.interfaces.items() if i in f.index] == ["a|b"]
    m = Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=2.0), "c": fs.Material(k=3.0)}).resolve(p)
    assert [f.name for f in m.interfaces] == ["a|b", "a|c", "b|c"]


def test_a_larger_tolerance_joins_circles_of_other_segment_counts():
    dom = shapes.Assembly({"core": shapes.Polygon(shapes.circle((0, 0), 2, 256)),
                           "ins": shapes.Polygon(shapes.circle((0, 0), 3), holes=[shapes.circle((0, 0), 2)])},
                          tolerance=1e-3)
    p = shapes.generate(dom, 0.2, jitter=0.4)
    face = p.interfaces["core|ins"]
    assert abs(face.index.size - 2 * np.pi * 2 / 0.2) <= 1
    assert np.abs(np.linalg.norm(p.x[face.index], axis=1) - 2.0).max() < 2e-4


def test_graded_spacing_keeps_interface_particles_on_the_circle():
    p = shapes.generate(wire(), lambda x: 0.15 + 0.05 * np.linalg.norm(x, axis=1), jitter=0.3, relax=20)
    face = p.interfaces["core|insulation"]
    assert np.abs(np.linalg.norm(p.x[face.index], axis=1) - 2.0).max() < 1e-4
    covered = np.zeros(p.n, dtype=bool)
    for idx in p.regions.values():
        covered[idx] = True
    assert covered.all()
    assert abs(p.volume.sum() - wire().area) < 0.1 * wire().area


@pytest.mark.parametrize("build, match", [
    (lambda: shapes.Assembly({"a": shapes.rectangle_polygon((0, 0), (1, 1)),
                              "b": shapes.rectangle_polygon((0.5, 0), (2, 1))}), "regions 'a' and 'b' overlap"),
    (lambda: shapes.Assembly({"a": shapes.rectangle_polygon((0, 0), (1, 1)), "b": shapes.rectangle_polygon((2, 0), (3, 1))},
                             interfaces={"glue": ["a", "b"]}), "interfaces.glue: regions 'a' and 'b' share no boundary"),
    (lambda: shapes.Assembly({"a": shapes.rectangle_polygon((0, 0), (1, 1)), "b": shapes.rectangle_polygon((1, 0), (2, 1))},
                             interfaces={"glue": ["a", "c"]}), "interfaces.glue: 'c' is not a region"),
    (lambda: shapes.Assembly({"a": shapes.rectangle_polygon((0, 0), (1, 1)), "b": shapes.rectangle_polygon((1, 0), (2, 1))},
                             interfaces={"xmin": ["a", "b"]}), "interfaces.xmin: also the name of a wall"),
    (lambda: shapes.Assembly({"a": shapes.rectangle_polygon(), "b": shapes.Box()}),
     "regions.b: expected a fossph.shapes Polygon"),
    (lambda: shapes.Assembly({"a": shapes.circle()}), "regions.a: expected a fossph.shapes Polygon"),
    (lambda: shapes.Assembly({"a|b": shapes.rectangle_polygon()}), "without '|'"),
    (lambda: shapes.Assembly({}), "at least one region"),
    (lambda: shapes.Assembly({"core": shapes.Polygon(shapes.circle((0, 0), 2, 256)),
                              "ins": shapes.Polygon(shapes.circle((0, 0), 3), holes=[shapes.circle((0, 0), 2)])}),
     "regions 'core' and 'ins' run within .* but share no boundary within tolerance"),
])
def test_bad_assemblies_are_one_line_errors(build, match):
    with pytest.raises(InputError, match=match) as err:
        build()
    assert "\n" not in str(err.value)


WIRE_CASE = """
[domain]
type = "assembly"
spacing = 0.25
[domain.regions.core]
vertices = {center = [0, 0], radius = 2}
[domain.regions.insulation]
type = "polygon"
vertices = {center = [0, 0], radius = 3}
holes = [{center = [0, 0], radius = 2}]
names = "outer"
[domain.interfaces]
wire = ["core", "insulation"]

[scheme]
name = "fo-ssph"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = 0.0
[time]
end = 0.002
dt = 1e-3
[boundary.outer]
type = "dirichlet"
value = 1.0
"""


def test_assembly_case_file_builds_the_same_particles_as_the_api(tmp_path):
    case = CaseFile.from_text(WIRE_CASE)
    assert case.walls == ("outer",) and case.dim == 2
    p = case.particles()
    q = shapes.generate(shapes.Assembly(wire().regions, interfaces={"wire": ("core", "insulation")}), 0.25)
    assert np.array_equal(p.x, q.x) and list(p.interfaces) == ["wire"] and list(p.regions) == ["core", "insulation"]
    assert abs(case.size_estimate.particles - p.n) < 0.05 * p.n
    res = case.simulation(case.build()).run(case.times)
    assert np.isfinite(res.temperatures).all()
    meshio = pytest.importorskip("meshio")
    path = shapes.write_particles(tmp_path / "wire.vtu", p)
    data = meshio.read(path).point_data
    m = p.interfaces["wire"].index.size
    assert set(np.unique(data["region"])) == {0, 1} and np.count_nonzero(data["region_tags"] == 3) == m
    assert np.count_nonzero(data["interface"] == 0) == m
    assert (tmp_path / "wire.vtu.regions.txt").read_text() == "region 0 core\nregion 1 insulation\ninterface 0 wire\n"
    mesh = meshio.read(shapes.write_domain(tmp_path / "dom.vtu", wire()))
    assert mesh.cells[0].data.shape[0] == 2 * 512  # the wall and the interface, once each
    assert (tmp_path / "dom.vtu.walls.txt").read_text() == "0 outer\n1 core|insulation\n"


@pytest.mark.parametrize("edit, match", [
    (("[domain.regions.core]", "[domain.regions.core]\nspacing = 0.1"), "domain.regions.core: 'spacing' belongs to"),
    (("[domain.regions.core]", "[domain.regions.core]\ntype = \"surface\""), "domain.regions.core.type: expected one of"),
    (("[domain.regions.core]", "[domain.regions.core]\nholz = []"), "domain.regions.core: unknown key 'holz'"),
    (('wire = ["core", "insulation"]', 'wire = ["core", "jacket"]'), "domain.interfaces.wire: 'jacket' is not a region"),
    (("[domain.interfaces]", "[domain.regions.extra]\nvertices = {center = [0, 0], radius = 1}\n[domain.interfaces]"),
     "domain.regions 'core' and 'extra' overlap"),
])
def test_bad_assembly_case_files(edit, match):
    with pytest.raises(InputError, match=match) as err:
        CaseFile.from_text(WIRE_CASE.replace(*edit, 1))
    assert "\n" not in str(err.value)


def test_stacked_boxes_share_a_level_and_side_by_side_boxes_a_face():
    d = 0.1
    stack = shapes.Assembly({"top": shapes.Box((0, 0, 0.5), (1, 1, 1)), "bottom": shapes.Box((0, 0, 0), (1, 1, 0.5))})
    assert stack.sides == {"top|bottom": ("top", "bottom")} and "zmin" in stack.wall_names
    p = shapes.generate(stack, d)
    block = fs.box((11, 11, 11))
    assert rows(p.x) == rows(block.x) and np.isclose(p.volume.sum(), block.volume.sum())
    for name, wall in block.walls.items():
        assert rows(p.x[p.walls[name].index]) == rows(block.x[wall.index])
    q = shapes.generate(stack, d, jitter=0.4)
    face = q.interfaces["top|bottom"]
    assert face.index.size == 121 and np.all(q.x[face.index, 2] == 0.5) and np.allclose(face.normal, [0, 0, -1])
    assert np.all(q.x[np.setdiff1d(q.regions["top"], face.index), 2] > 0.5)
    assert np.all(q.x[np.setdiff1d(q.regions["bottom"], face.index), 2] < 0.5)
    side = shapes.Assembly({"l": shapes.Box((0, 0, 0), (1, 1, 1)), "r": shapes.Box((1, 0, 0), (2, 1, 1))})
    s = shapes.generate(side, d, jitter=0.4)
    face = s.interfaces["l|r"]
    assert face.index.size == 121 and np.all(s.x[face.index, 0] == 1.0) and np.allclose(face.normal, [1, 0, 0])
    assert s.x[np.setdiff1d(s.regions["l"], face.index), 0].max() < 1.0
    assert s.n == fs.box((21, 11, 11), (0, 0, 0), (2, 1, 1)).n
    for dom in (stack, side):
        est = shapes.expected_size(dom, d, "cubic").particles
        n = shapes.generate(dom, d).n
        assert abs(n - est) < 0.05 * est
    m = Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=1000.0)}, regions={"a": "l", "b": "r"}).resolve(s)
    assert [(f.name, f.a, f.b) for f in m.interfaces] == [("l|r", 0, 1)]
    q = shapes.quality_report(s)
    assert q.interfaces == {"l|r": 121} and q.ok


@pytest.mark.parametrize("regions, match", [
    ({"outer": shapes.Box((0, 0, 0), (3, 3, 3)), "inner": shapes.Box((1, 1, 1), (2, 2, 2))}, "side by side over one z"),
    ({"a": shapes.Box((0, 0, 0), (1, 1, 1)), "b": shapes.Box((0, 0, 0.5), (1, 1, 2))}, "regions 'a' and 'b' overlap"),
    ({"a": shapes.Box((0, 0, 0), (1, 1, 1)), "b": shapes.Box((0, 0, 1.5), (1, 1, 2))}, "leave a gap in z"),
    ({"a": shapes.Box(), "b": shapes.rectangle_polygon()}, "regions.b: expected a fossph.shapes Extrusion"),
])
def test_bad_3d_assemblies(regions, match):
    with pytest.raises(InputError, match=match):
        shapes.Assembly(regions)


def test_stacked_boxes_case_file():
    text = WIRE_CASE.split("[scheme]")[1]
    domain = """[domain]
type = "assembly"
spacing = 0.25
[domain.regions.slab]
type = "box"
lower = [0, 0, 0]
upper = [1, 1, 0.5]
[domain.regions.coat]
type = "box"
lower = [0, 0, 0.5]
upper = [1, 1, 1]
"""
    walls = "".join(f'\n[boundary.{w}]\ntype = "flux"\n' for w in ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax"))
    case = CaseFile.from_text(domain + "[scheme]" + text.split("[boundary.outer]")[0] + walls)
    assert case.dim == 3 and set(case.walls) == {"xmin", "xmax", "ymin", "ymax", "zmin", "zmax"}
    p = case.particles()
    assert list(p.interfaces) == ["slab|coat"] and p.n == 125
