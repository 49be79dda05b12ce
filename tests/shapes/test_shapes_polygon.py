"""2D domains: polygons with holes and named edges, boundary particles, lattices, clearance, grading."""

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

import fossph as fs

pytest.importorskip("shapely")
from fossph import shapes  # noqa: E402

SQUARE = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
SIDES = {"ymin": [0], "xmax": [1], "ymax": [2], "xmin": [3]}
L_SHAPE = [(0, 0), (1, 0), (1, 0.5), (0.5, 0.5), (0.5, 1), (0, 1)]


def plate_with_hole(segments=512):
    return shapes.Polygon(SQUARE, holes=[shapes.circle((0, 0), 0.4, segments)], names=SIDES, hole_names=["hole"])


def test_rectangle_reproduces_the_core_lattice():
    p = shapes.generate(shapes.rectangle_polygon(), 0.05)
    q = fs.rectangle(21)
    assert p.n == q.n == 441
    dist, idx = cKDTree(q.x).query(p.x)
    assert dist.max() < 1e-12
    for name in ("xmin", "xmax", "ymin", "ymax"):
        assert set(idx[p.walls[name].index]) == set(q.walls[name].index.tolist())


def test_walls_tags_and_outward_normals_on_a_plate_with_a_hole():
    dom = plate_with_hole()
    p = shapes.generate(dom, 0.05)
    assert list(p.walls) == ["ymin", "xmax", "ymax", "xmin", "hole"]
    combined = p.normals()                    # the bisector where walls meet
    for name, wall in p.walls.items():
        assert np.allclose(np.linalg.norm(wall.normal, axis=1), 1.0)
        # a small step along the normal leaves the domain, a step against it enters
        out = p.x[wall.index] + 1e-3 * wall.normal
        inn = p.x[wall.index] - 1e-3 * combined[wall.index]
        assert not dom.contains(out).any(), name
        assert dom.contains(inn).all(), name
    hole = p.walls["hole"]
    r = np.linalg.norm(p.x[hole.index], axis=1)
    assert np.allclose(r, 0.4, atol=1e-5)
    assert np.allclose(hole.normal, -p.x[hole.index] / r[:, None], atol=1e-5)   # into the hole
    # about 2 pi r / d particles on the hole, not one per polygon vertex
    assert hole.index.size == round(2 * np.pi * 0.4 / 0.05)
    # each convex corner is one particle on both of its walls, with each wall's normal
    corner = np.flatnonzero(np.all(np.isclose(p.x, [1, 1]), axis=1))
    assert corner.size == 1
    for name, n in (("xmax", [1, 0]), ("ymax", [0, 1])):
        w = p.walls[name]
        assert np.allclose(w.normal[w.index == corner[0]], n)


def test_reentrant_corner_has_one_particle_with_the_bisector_normal():
    dom = shapes.Polygon(L_SHAPE, names={"bottom": [0], "right": [1], "notch": [2, 3], "top": [4], "left": [5]})
    p = shapes.generate(dom, 0.05)
    notch = p.walls["notch"]
    at = np.all(np.isclose(p.x[notch.index], 0.5), axis=1)
    assert at.sum() == 1
    assert np.allclose(notch.normal[at], [np.sqrt(0.5), np.sqrt(0.5)])
    # re-entrant corner between different walls: on both, each with its edge normal
    dom2 = shapes.Polygon(L_SHAPE, names={"a": [2], "b": [3]})
    p2 = shapes.generate(dom2, 0.05)
    c = int(np.flatnonzero(np.all(np.isclose(p2.x, 0.5), axis=1))[0])
    assert np.allclose(p2.walls["a"].normal[p2.walls["a"].index == c], [0, 1])
    assert np.allclose(p2.walls["b"].normal[p2.walls["b"].index == c], [1, 0])


def test_clearance_rule_keeps_interior_particles_off_the_boundary():
    dom = plate_with_hole()
    for clearance in (0.3, 0.5):
        p = shapes.generate(dom, 0.04, clearance=clearance, lattice="hexagonal")
        inner = ~p.boundary_mask()
        assert dom.distance(p.x[inner]).min() >= clearance * 0.04 * (1 - 1e-9)
        assert dom.contains(p.x[inner]).all()
    # particle count close to area / cell area
    p = shapes.generate(dom, 0.02)
    assert abs(p.n * 0.02**2 / dom.area - 1) < 0.05


def test_hexagonal_lattice_spacing_and_volumes():
    dom = shapes.Polygon(shapes.circle((0, 0), 1.0), names="rim")
    p = shapes.generate(dom, 0.05, lattice="hexagonal", smoothing=1.2)
    inner = ~p.boundary_mask()
    dist, _ = cKDTree(p.x[inner]).query(p.x[inner], k=7)
    deep = np.linalg.norm(p.x[inner], axis=1) < 0.8
    assert np.allclose(dist[deep, 1:], 0.05)          # six neighbours at d in the bulk
    assert np.allclose(p.volume[inner], np.sqrt(3) / 2 * 0.05**2)
    assert np.allclose(p.h, 1.2 * p.spacing)
    assert abs(p.volume.sum() / dom.area - 1) < 0.1     # wall particles count a full d, as in fossph.rectangle


def test_graded_spacing_follows_the_size_function():
    dom = shapes.Polygon(shapes.circle((0, 0), 1.0), names="rim")

    def size(x):
        return 0.03 + 0.04 * np.linalg.norm(x, axis=1)

    p = shapes.generate(dom, size, smoothing=1.2, seed=1)
    assert np.allclose(p.spacing, size(p.x))
    assert np.allclose(p.h, 1.2 * size(p.x))
    dist, _ = cKDTree(p.x).query(p.x, k=2)
    ratio = dist[:, 1] / p.spacing
    assert 0.5 < ratio.min() and np.median(ratio) > 0.8 and ratio.max() < 1.3
    rim = p.walls["rim"]
    assert abs(rim.index.size - 2 * np.pi / 0.07) < 3
    assert shapes.generate(dom, size, smoothing=1.2, seed=1).x.tobytes() == p.x.tobytes()


def test_jitter_is_seeded_and_keeps_clearance():
    dom = plate_with_hole()
    a = shapes.generate(dom, 0.05, jitter=0.3, seed=3)
    b = shapes.generate(dom, 0.05, jitter=0.3, seed=3)
    c = shapes.generate(dom, 0.05, jitter=0.3, seed=4)
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, c.x)
    plain = shapes.generate(dom, 0.05)
    wall = a.boundary_mask()
    assert np.array_equal(a.x[wall], plain.x[wall])                      # walls stay
    assert np.abs(a.x - plain.x).max() <= 0.3 * 0.05 / 2 + 1e-12
    assert dom.distance(a.x[~wall]).min() >= 0.5 * 0.05 * (1 - 1e-9)


def test_wkt_and_geojson_files_with_names(tmp_path):
    shp = pytest.importorskip("shapely")
    geom = shp.Polygon(SQUARE, [shapes.circle((0, 0), 0.4, 64)])
    (tmp_path / "plate.wkt").write_text(geom.wkt)
    a = shapes.read_polygon(tmp_path / "plate.wkt", names=SIDES, hole_names=["hole"])
    feature = {"type": "Feature", "geometry": shp.geometry.mapping(geom),
               "properties": {"names": SIDES, "hole_names": ["hole"]}}
    (tmp_path / "plate.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    b = shapes.read_polygon(tmp_path / "plate.geojson")
    assert a.wall_names == b.wall_names == ["ymin", "xmax", "ymax", "xmin", "hole"]
    assert abs(a.area - b.area) < 1e-12 and abs(a.area - geom.area) < 1e-12
    pa, pb = shapes.generate(a, 0.1), shapes.generate(b, 0.1)
    assert pa.n == pb.n and np.allclose(pa.x, pb.x, atol=1e-12)


@pytest.mark.parametrize("make, words", [
    (lambda: shapes.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)]), "Self-intersection"),
    (lambda: shapes.Polygon([(0, 0), (1, 0), (2, 0)]), "zero area"),
    (lambda: shapes.Polygon([(0, 0), (1, 0)]), "at least 3"),
    (lambda: shapes.Polygon([(0, 0), (1, 0), (1, 0), (1, 1)]), "zero length"),
    (lambda: shapes.Polygon([(0, 0), (np.nan, 0), (1, 1)]), "NaN"),
    (lambda: shapes.Polygon(SQUARE, holes=[shapes.circle((3, 3), 0.2)]), "outside shell"),
    (lambda: shapes.Polygon(SQUARE, holes=[shapes.circle((1, 0), 0.2)]), "invalid"),
    (lambda: shapes.Polygon(SQUARE, names={"a": [7]}), "numbered 0..3"),
    (lambda: shapes.Polygon(SQUARE, names={"a": [0], "b": [0]}), "named twice"),
    (lambda: shapes.Polygon(SQUARE, holes=[shapes.circle((0, 0), 0.2)], hole_names=["a", "b"]), "one entry per hole"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 0.0), "positive"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 1.5), "too coarse"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), lambda x: -x[:, 0]), "positive and finite"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 0.1, lattice="cubic"), "not available in 2D"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 0.1, clearance=1.5), "clearance"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 0.1, jitter=1.0), "jitter"),
    (lambda: shapes.generate(shapes.Polygon(SQUARE), 1e-5), "max_particles"),
])
def test_invalid_polygon_inputs_give_one_line_input_errors(make, words):
    with pytest.raises(fs.InputError) as err:
        make()
    assert words in str(err.value) and "\n" not in str(err.value)


def test_invalid_polygon_files(tmp_path):
    (tmp_path / "bad.wkt").write_text("POLYGON ((0 0, 1 0, 1 1")
    (tmp_path / "multi.wkt").write_text("MULTIPOLYGON (((0 0, 1 0, 1 1, 0 0)), ((2 2, 3 2, 3 3, 2 2)))")
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "a.dxf").write_text("")
    for name, words in (("bad.wkt", "not valid WKT"), ("multi.wkt", "MultiPolygon of 2"), ("bad.json", "not valid JSON"),
                        ("a.dxf", "unknown format"), ("missing.wkt", "does not exist")):
        with pytest.raises(fs.InputError) as err:
            shapes.read_polygon(tmp_path / name)
        assert words in str(err.value) and "\n" not in str(err.value), name
