"""3D domains (box, extrusion, closed surfaces), quality report, ParaView output and specs."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import fossph as fs

pytest.importorskip("shapely")
trimesh = pytest.importorskip("trimesh")
from fossph import shapes  # noqa: E402

L_SHAPE = [(0, 0), (1, 0), (1, 0.5), (0.5, 0.5), (0.5, 1), (0, 1)]


def test_box_reproduces_the_core_box():
    p = shapes.generate(shapes.Box(), 0.1)
    q = fs.box(11)
    dist, idx = cKDTree(q.x).query(p.x)
    assert p.n == q.n and dist.max() < 1e-12
    for name in ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax"):
        assert set(idx[p.walls[name].index]) == set(q.walls[name].index.tolist())


def test_extrusion_walls_and_rims():
    dom = shapes.Extrusion(shapes.Polygon(L_SHAPE, names={"notch": [2, 3]}), 0.0, 0.3, bottom="floor", top="lid")
    p = shapes.generate(dom, 0.05)
    assert set(p.walls) == {"outer", "notch", "floor", "lid"}
    z = p.x[:, 2]
    assert np.allclose(z[p.walls["floor"].index], 0.0) and np.allclose(z[p.walls["lid"].index], 0.3)
    assert np.allclose(p.walls["lid"].normal, [0, 0, 1])
    assert np.allclose(p.walls["notch"].normal[:, 2], 0.0)
    rim = np.intersect1d(p.walls["notch"].index, p.walls["floor"].index)
    assert rim.size == round(1.0 / 0.05) + 1              # the notch edges at z = 0, corner included
    assert dom.contains(p.x[~p.boundary_mask()]).all()
    assert np.unique(np.round(z / 0.05, 9)).size == 7     # z levels 0, 0.05, ..., 0.3


def test_surface_containment_is_exact_through_edges_and_vertices():
    surf = shapes.Surface.from_trimesh(trimesh.creation.box(extents=(1, 1, 1)))
    g = np.linspace(-0.45, 0.45, 10)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")       # columns through face diagonals
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    assert surf.contains(pts).all()
    edge_pts = np.array([[0.0, 0.0, 0.7], [0.5 + 1e-9, 0.0, 0.0], [0.2, 0.2, -0.6], [0.5, 0.5, 0.0]])
    assert not surf.contains(edge_pts).any()
    torus = shapes.Surface.from_trimesh(trimesh.creation.torus(1.0, 0.4, major_sections=64, minor_sections=24))
    lattice = np.random.default_rng(0).uniform(-1.5, 1.5, (60_000, 3))
    inside = torus.contains(lattice)
    assert abs(inside.mean() * 27 / torus.volume - 1) < 0.03


def test_distance_to_a_surface_matches_brute_force():
    surf = shapes.Surface.from_trimesh(trimesh.creation.icosphere(subdivisions=2))
    pts = np.random.default_rng(1).uniform(-0.9, 0.9, (300, 3))
    tri = surf.vertices[surf.faces]
    brute = np.full(pts.shape[0], np.inf)
    for f in range(tri.shape[0]):
        q = shapes.closest_point_on_triangle(pts, *(np.broadcast_to(tri[f, c], pts.shape) for c in range(3)))
        brute = np.minimum(brute, np.linalg.norm(pts - q, axis=1))
    assert np.allclose(surf.distance(pts), brute, atol=1e-12)


def test_sphere_surface_particles_normals_and_clearance():
    surf = shapes.Surface.from_trimesh(trimesh.creation.icosphere(subdivisions=4))
    p = shapes.generate(surf, 0.1, lattice="hexagonal")
    wall = p.walls["surface"]
    r = np.linalg.norm(p.x[wall.index], axis=1)
    assert np.all(np.abs(r - 1) < 2e-3)                                     # on the faceted sphere
    assert np.min(np.einsum("md,md->m", wall.normal, p.x[wall.index] / r[:, None])) > 0.999
    dist, _ = cKDTree(p.x[wall.index]).query(p.x[wall.index], k=2)
    assert dist[:, 1].min() >= 0.85 * 0.1 * (1 - 1e-9) and np.median(dist[:, 1]) < 0.12
    inner = ~p.boundary_mask()
    assert surf.distance(p.x[inner]).min() >= 0.05 * (1 - 1e-9)
    assert abs(p.n / (surf.volume * np.sqrt(2) / 0.1**3) - 1) < 0.2


def test_named_regions_from_files_and_selectors(tmp_path):
    box = trimesh.creation.box(extents=(1, 1, 1))
    up = box.face_normals[:, 2] > 0.9
    lid = trimesh.Trimesh(box.vertices, box.faces[up], process=False)
    body = trimesh.Trimesh(box.vertices, box.faces[~up], process=False)
    lid.metadata["name"], body.metadata["name"] = "lid", "body"
    (tmp_path / "two.stl").write_text(trimesh.exchange.stl.export_stl_ascii(lid) + "\n"
                                      + trimesh.exchange.stl.export_stl_ascii(body))
    lines = ["v %.17g %.17g %.17g" % tuple(v) for v in box.vertices] + ["o lid"]
    lines += ["f %d %d %d" % tuple(f + 1) for f in box.faces[up]] + ["o body"]
    lines += ["f %d %d %d" % tuple(f + 1) for f in box.faces[~up]]
    (tmp_path / "two.obj").write_text("\n".join(lines) + "\n")
    for name in ("two.stl", "two.obj"):
        surf = shapes.read_surface(tmp_path / name, regions={"floor": {"normal": [0, 0, -1], "angle": 5}})
        assert surf.wall_names == ["lid", "body", "floor"], name
        p = shapes.generate(surf, 0.1)
        assert np.allclose(p.walls["lid"].normal, [0, 0, 1])
        assert np.allclose(p.x[p.walls["floor"].index, 2], -0.5)
    sel = shapes.Surface.from_trimesh(box, regions={"east": lambda c, n: c[:, 0] > 0.49})
    assert set(sel.wall_names) == {"surface", "east"}


@pytest.mark.parametrize("make, words", [
    (lambda tmp: trimesh.Trimesh(trimesh.creation.box().vertices, trimesh.creation.box().faces[:-1]).export(tmp / "a.stl")
     and shapes.read_surface(tmp / "a.stl"), "not watertight"),
    (lambda tmp: shapes.Surface(trimesh.creation.box().vertices,
                                np.vstack([trimesh.creation.box().faces[:1, ::-1], trimesh.creation.box().faces[1:]])),
     "not consistently oriented"),
    (lambda tmp: (tmp / "j.stl").write_text("hello") and shapes.read_surface(tmp / "j.stl"), "no triangles"),
    (lambda tmp: shapes.read_surface(tmp / "missing.stl"), "does not exist"),
    (lambda tmp: (tmp / "a.ply").write_text("") is not None and shapes.read_surface(tmp / "a.ply"), "unknown format"),
    (lambda tmp: shapes.Surface([[0, 0, 0]], [[0, 0, 0]]), "at least 4 faces"),
    (lambda tmp: shapes.Extrusion(shapes.Polygon(L_SHAPE), 1.0, 0.0), "z0 < z1"),
    (lambda tmp: shapes.Extrusion(shapes.Polygon(L_SHAPE, names="zmin"), 0.0, 1.0), "also a side-wall name"),
    (lambda tmp: shapes.Box((0, 0, 0), (1, -1, 1)), "lower < upper"),
    (lambda tmp: shapes.Surface.from_trimesh(trimesh.creation.box(), regions={"a": {"nrml": [0, 0, 1]}}), "selector keys"),
    (lambda tmp: shapes.generate(shapes.Box(), 0.1, lattice="square"), "not available in 3D"),
])
def test_invalid_solid_inputs_give_one_line_input_errors(tmp_path, make, words):
    with pytest.raises(fs.InputError) as err:
        make(tmp_path)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_quality_report_finds_the_worst_particle():
    p = shapes.generate(shapes.Polygon(shapes.circle((0, 0), 1.0), names="rim"), 0.05)
    q = shapes.quality_report(p)
    assert q.n == p.n and q.ok and q.walls == {"rim": 126}
    assert abs(q.max_spacing - 0.05) < 1e-9 and 0 < q.min_spacing < 0.05
    assert 1 < q.worst_condition < 10 and "rim" in q.worst_walls
    assert q.neighbours_min >= 5 and q.neighbours_max <= 13
    text = str(q)
    assert "worst moment-matrix condition number" in text and str(q.worst_at) in text
    assert q.to_dict()["few_neighbours"]["count"] == 0
    # a lonely particle far away: too few neighbours, singular moment matrix
    x = np.vstack([p.x, [[5.0, 5.0]]])
    bad = fs.Particles(x, np.append(p.volume, p.volume[0]), np.append(p.spacing, 0.05), np.append(p.h, 0.05), p.walls)
    q2 = shapes.quality_report(bad)
    assert not q2.ok and q2.worst_at == p.n and q2.worst_condition == np.inf
    assert p.n in q2.few_neighbours and p.n in q2.ill_conditioned
    # the report agrees with the operator's own refusal
    with pytest.raises(fs.ParticleError):
        fs.gradient_operator(bad)


def test_paraview_output_carries_tags_and_normals(tmp_path):
    meshio = pytest.importorskip("meshio")
    dom = shapes.Polygon(L_SHAPE, names={"notch": [2, 3]})
    p = shapes.generate(dom, 0.1)
    path = shapes.write_particles(tmp_path / "p.vtu", p, fields={"T": np.arange(p.n, dtype=float)})
    m = meshio.read(path)
    assert np.allclose(m.points[:, :2], p.x)
    assert np.allclose(m.point_data["normal"][:, :2], p.normals())
    assert np.array_equal(m.point_data["wall_tags"], p.wall_tags())
    assert np.array_equal(np.flatnonzero(m.point_data["wall_notch"]), np.unique(p.walls["notch"].index))
    assert (tmp_path / "p.vtu.walls.txt").read_text() == "0 outer\n1 notch\n"
    g = meshio.read(shapes.write_domain(tmp_path / "dom.vtu", dom))
    assert g.cells[0].type == "line" and len(g.cells[0].data) == 6
    ext = meshio.read(shapes.write_domain(tmp_path / "ext.vtu", shapes.Extrusion(dom, 0, 0.2)))
    assert {c.type for c in ext.cells} == {"quad", "triangle"}
    surf = meshio.read(shapes.write_domain(tmp_path / "s.vtu", shapes.Surface.from_trimesh(trimesh.creation.box())))
    assert len(surf.cells[0].data) == 12


def test_particles_from_spec(tmp_path):
    """The case file's [domain] table of a shapes domain (fossph.app.shapes)."""
    from fossph.app.shapes import particles_from_spec

    plate = {"type": "polygon", "vertices": [[-1, -1], [1, -1], [1, 1], [-1, 1]],
             "holes": [{"center": [0, 0], "radius": 0.4}], "names": {"left": [3]}, "hole_names": ["hole"],
             "spacing": 0.1, "smoothing": 1.2}
    p = particles_from_spec(plate)
    q = shapes.generate(shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4)],
                                       names={"left": [3]}, hole_names=["hole"]), 0.1, smoothing=1.2)
    assert np.array_equal(p.x, q.x) and list(p.walls) == ["outer", "left", "hole"]
    graded = particles_from_spec({**plate, "spacing": "0.05 + 0.05 * abs(x)"})
    assert np.allclose(graded.spacing, 0.05 + 0.05 * np.abs(graded.x[:, 0]))
    ext = particles_from_spec({"type": "extrusion", "vertices": L_SHAPE, "z": [0, 0.2], "spacing": 0.1})
    assert ext.dim == 3 and {"zmin", "zmax", "outer"} == set(ext.walls)
    box = particles_from_spec({"type": "box", "upper": [1, 1, 1], "spacing": 0.25})
    assert box.n == 125
    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "ball.stl")
    ball = particles_from_spec({"type": "surface", "file": "ball.stl", "spacing": 0.25}, base=tmp_path)
    assert list(ball.walls) == ["surface"]
    for spec, words in (({"type": "polygn"}, "did you mean 'polygon'"),
                        ({**plate, "spacng": 1}, "unknown key 'spacng'"),
                        ({"type": "polygon", "vertices": L_SHAPE}, "domain.spacing: missing"),
                        ({**plate, "spacing": "0.1 + q"}, "domain.spacing"),
                        ({"type": "surface", "file": "nope.stl", "spacing": 0.1}, "does not exist"),
                        ({"type": "extrusion", "vertices": L_SHAPE, "spacing": 0.1}, "z must be [z0, z1]"),
                        ({"type": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1]], "spacing": 0.1}, "Self-intersection")):
        with pytest.raises(fs.InputError) as err:
            particles_from_spec(spec, base=tmp_path)
        assert words in str(err.value) and "\n" not in str(err.value), spec
