"""Gmsh meshes as domains (fossph.shapes.meshfile, [domain] type = "gmsh"): walls and regions named by
physical groups, generated particles and mesh nodes, orders of accuracy, bad meshes."""

import numpy as np
import pytest

import fossph as fs
from fossph.errors import InputError
from fossph.reference.norms import observed_order

pytest.importorskip("shapely")
pytest.importorskip("trimesh")
meshio = pytest.importorskip("meshio")
from fossph import shapes  # noqa: E402
from fossph.app.case import CaseFile  # noqa: E402
from fossph.app.examples import examples_dir  # noqa: E402
from fossph.app.shapes import particles_from_spec  # noqa: E402
from fossph.shapes.meshfile import check_spacing, gmsh_loads, read_gmsh  # noqa: E402


# ------------------------------------------------------------------------------ meshes
def write_msh(path, points, cells, groups, fmt="gmsh22"):
    """A .msh of ``cells`` [(type, connectivity, physical tags)] with ``groups`` {name: (tag, dim)}."""
    pts = np.asarray(points, dtype=float)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(pts.shape[0])])
    tags = [np.asarray(t) for _, _, t in cells]
    mesh = meshio.Mesh(pts, [(k, np.asarray(c)) for k, c, _ in cells],
                       cell_data={"gmsh:physical": tags, "gmsh:geometrical": tags},
                       field_data={n: np.array(v) for n, v in groups.items()})
    meshio.write(str(path), mesh, file_format=fmt, binary=False)
    return path


def square(path, n=8, two_regions=False, lines=True, quads=False):
    """The unit square meshed n x n (triangles or quads), sides xmin ... ymax; with ``two_regions``
    its halves x < 1/2 "left" and x > 1/2 "right"."""
    g = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])

    def at(i, j):
        return i * (n + 1) + j

    elems, reg = [], []
    for i in range(n):
        for j in range(n):
            a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
            new = [[a, b, c, d]] if quads else [[a, b, c], [a, c, d]]
            elems += new
            reg += [2 if two_regions and i >= n // 2 else 1] * len(new)
    sides = {"ymin": [(at(i, 0), at(i + 1, 0)) for i in range(n)],
             "xmax": [(at(n, j), at(n, j + 1)) for j in range(n)],
             "ymax": [(at(i + 1, n), at(i, n)) for i in range(n)],
             "xmin": [(at(0, j + 1), at(0, j)) for j in range(n)]}
    groups = {"left" if two_regions else "square": (1, 2)}
    if two_regions:
        groups["right"] = (2, 2)
    cells = [("quad" if quads else "triangle", elems, reg)]
    if lines:
        segs, tags = [], []
        for t, (name, s) in enumerate(sides.items(), start=10):
            segs += s
            tags += [t] * len(s)
            groups[name] = (t, 1)
        cells.insert(0, ("line", segs, tags))
    return write_msh(path, pts, cells, groups)


def cube(path, n=4, two_regions=False):
    """The unit cube in n^3 hexahedra split into 6 tetrahedra each, faces "outer"; with
    ``two_regions`` its halves z < 1/2 "bottom" and z > 1/2 "top"."""
    g = np.linspace(0.0, 1.0, n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])

    def at(i, j, k):
        return (i * (n + 1) + j) * (n + 1) + k

    tets, reg = [], []
    split = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
    for i in range(n):
        for j in range(n):
            for k in range(n):
                v = [at(i, j, k), at(i + 1, j, k), at(i + 1, j + 1, k), at(i, j + 1, k),
                     at(i, j, k + 1), at(i + 1, j, k + 1), at(i + 1, j + 1, k + 1), at(i, j + 1, k + 1)]
                tets += [[v[a] for a in s] for s in split]
                reg += [2 if two_regions and k >= n // 2 else 1] * 6
    groups = {"bottom": (1, 3), "top": (2, 3)} if two_regions else {"cube": (1, 3)}
    return write_msh(path, pts, [("tetra", tets, reg)], groups)


#: tests that mesh a .geo file need the gmsh package and its system libraries
needs_gmsh = pytest.mark.skipif(not gmsh_loads(), reason="the gmsh package does not load")
GEO_PLATE = (examples_dir() / "gmsh-plate-hole.geo")
MSH_BLOCK = (examples_dir() / "gmsh-block-3d.msh")


def annulus_geo(path, h):
    """A .geo of the annulus 0.4 < r < 1 at mesh size h, walls "rim" and "hole"."""
    path.write_text(f"""h = {h};
Point(1) = {{0, 0, 0, h}};
Point(2) = {{1, 0, 0, h}}; Point(3) = {{0, 1, 0, h}}; Point(4) = {{-1, 0, 0, h}}; Point(5) = {{0, -1, 0, h}};
Point(6) = {{0.4, 0, 0, h}}; Point(7) = {{0, 0.4, 0, h}}; Point(8) = {{-0.4, 0, 0, h}}; Point(9) = {{0, -0.4, 0, h}};
Circle(1) = {{2, 1, 3}}; Circle(2) = {{3, 1, 4}}; Circle(3) = {{4, 1, 5}}; Circle(4) = {{5, 1, 2}};
Circle(5) = {{6, 1, 7}}; Circle(6) = {{7, 1, 8}}; Circle(7) = {{8, 1, 9}}; Circle(8) = {{9, 1, 6}};
Curve Loop(1) = {{1, 2, 3, 4}}; Curve Loop(2) = {{5, 6, 7, 8}};
Plane Surface(1) = {{1, 2}};
Physical Curve("rim") = {{1, 2, 3, 4}};
Physical Curve("hole") = {{5, 6, 7, 8}};
Physical Surface("ring") = {{1}};
""")
    return path


# ------------------------------------------------------------------------------ walls and volumes
@needs_gmsh
def test_walls_are_the_physical_groups_of_a_geo_file():
    mesh = read_gmsh(GEO_PLATE)
    assert mesh.dim == 2 and sorted(mesh.wall_names) == ["hole", "left", "right", "sides"]
    for p in (shapes.generate(mesh.domain(), 0.05), mesh.nodes()):
        x = p.x
        assert set(p.walls) == {"hole", "left", "right", "sides"}
        np.testing.assert_allclose(x[p.walls["left"].index, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(x[p.walls["right"].index, 0], 2.0, atol=1e-12)
        side = x[p.walls["sides"].index, 1]
        assert np.all(np.isclose(side, 0.0) | np.isclose(side, 1.0))
        r = np.linalg.norm(x[p.walls["hole"].index] - [1.0, 0.5], axis=1)
        np.testing.assert_allclose(r, 0.25, atol=0.25 * (1 - np.cos(np.pi / 16)) + 1e-12)
        # the hole's normals point out of the domain, into the hole
        n = p.walls["hole"].normal
        radial = (x[p.walls["hole"].index] - [1.0, 0.5]) / r[:, None]
        assert np.all(np.einsum("md,md->m", n, radial) < -0.95)
        left = p.walls["left"].normal
        mid = left[np.abs(x[p.walls["left"].index, 1] - 0.5) < 0.4]
        np.testing.assert_allclose(mid, np.tile([-1.0, 0.0], (len(mid), 1)), atol=1e-12)


def test_walls_of_a_3d_msh_and_its_surface():
    mesh = read_gmsh(MSH_BLOCK)
    assert mesh.dim == 3 and sorted(mesh.wall_names) == ["cold", "hole", "hot", "insulated"]
    nodes = mesh.nodes()
    gen = shapes.generate(mesh.domain(), 0.08)
    for p in (nodes, gen):
        np.testing.assert_allclose(p.x[p.walls["cold"].index, 0], 0.0, atol=1e-9)
        np.testing.assert_allclose(p.x[p.walls["hot"].index, 0], 1.0, atol=1e-9)
        r = np.linalg.norm(p.x[p.walls["hole"].index, :2] - 0.5, axis=1)
        assert np.all((r > 0.19) & (r < 0.2 + 1e-9))
    cold = nodes.walls["cold"]
    inner = np.all((nodes.x[cold.index, 1:] > 0.01) & (nodes.x[cold.index, 1:] < [0.99, 0.49]), axis=1)
    np.testing.assert_allclose(cold.normal[inner], np.tile([-1.0, 0.0, 0.0], (int(inner.sum()), 1)), atol=1e-9)


def test_node_volumes_sum_to_the_mesh_measure(tmp_path):
    for path, measure in ((square(tmp_path / "tri.msh"), 1.0), (square(tmp_path / "quad.msh", quads=True), 1.0),
                          (cube(tmp_path / "cube.msh"), 1.0)):
        mesh = read_gmsh(path)
        p = mesh.nodes()
        assert mesh.measure == pytest.approx(measure, rel=1e-12)
        assert p.volume.sum() == pytest.approx(measure, rel=1e-12)
        assert p.n == mesh.points.shape[0]
    block = read_gmsh(MSH_BLOCK)
    assert block.nodes().volume.sum() == pytest.approx(block.measure, rel=1e-12)
    # the block with a hole of radius 0.2 (the polygonal hole is a little smaller)
    assert block.measure == pytest.approx(0.5 - 0.5 * np.pi * 0.04, rel=1e-2)
    # a structured triangle mesh: interior nodes hold h^2, spacings are the mean edge length
    p = read_gmsh(tmp_path / "tri.msh").nodes()
    inner = np.all((p.x > 0.01) & (p.x < 0.99), axis=1)
    np.testing.assert_allclose(p.volume[inner], 1 / 64)
    np.testing.assert_allclose(p.spacing[inner], (4 * 0.125 + 2 * 0.125 * np.sqrt(2)) / 6)


def test_generated_particles_match_the_shapes_built_domain(tmp_path):
    mesh = read_gmsh(square(tmp_path / "sq.msh"))
    for d, lattice in ((0.1, "square"), (0.05, "hexagonal")):
        a = shapes.generate(mesh.domain(), d, lattice=lattice)
        b = shapes.generate(shapes.rectangle_polygon(), d, lattice=lattice)
        assert a.n == b.n
        order_a, order_b = np.lexsort(a.x.T), np.lexsort(b.x.T)
        np.testing.assert_allclose(a.x[order_a], b.x[order_b], atol=1e-12)
        np.testing.assert_allclose(a.volume[order_a], b.volume[order_b], rtol=1e-12)
        for w in ("xmin", "xmax", "ymin", "ymax"):
            assert a.walls[w].index.size == b.walls[w].index.size
            pa = a.x[a.walls[w].index]
            pb = b.x[b.walls[w].index]
            np.testing.assert_allclose(pa[np.lexsort(pa.T)], pb[np.lexsort(pb.T)], atol=1e-12)


def test_two_regions_in_2d_become_an_assembly_and_node_regions(tmp_path):
    mesh = read_gmsh(square(tmp_path / "two.msh", two_regions=True))
    assert mesh.regions == ["left", "right"]
    dom = mesh.domain()
    assert isinstance(dom, shapes.Assembly) and list(dom.sides) == ["left|right"]
    ref = shapes.Assembly({"left": shapes.Polygon([(0, 0), (0.5, 0), (0.5, 1), (0, 1)]),
                           "right": shapes.Polygon([(0.5, 0), (1, 0), (1, 1), (0.5, 1)])})
    a, b = shapes.generate(dom, 0.1), shapes.generate(ref, 0.1)
    assert a.n == b.n and set(a.regions) == {"left", "right"}
    face = a.interfaces["left|right"]
    np.testing.assert_allclose(a.x[face.index, 0], 0.5)
    np.testing.assert_allclose(face.normal, [[1.0, 0.0]] * face.index.size)
    assert face.index.size == b.interfaces["left|right"].index.size
    p = mesh.nodes()
    assert set(p.regions) == {"left", "right"}
    face = p.interfaces["left|right"]
    assert face.sides == ("left", "right") and face.index.size == 9
    np.testing.assert_allclose(p.x[face.index, 0], 0.5)
    np.testing.assert_allclose(face.normal, [[1.0, 0.0]] * 9)
    assert np.all(p.x[p.regions["left"], 0] <= 0.5) and np.all(p.x[p.regions["right"], 0] >= 0.5)


def test_two_volume_groups_give_node_regions_in_3d(tmp_path):
    mesh = read_gmsh(cube(tmp_path / "two.msh", two_regions=True))
    p = mesh.nodes()
    face = p.interfaces["bottom|top"]
    np.testing.assert_allclose(p.x[face.index, 2], 0.5)
    np.testing.assert_allclose(face.normal, np.tile([0.0, 0.0, 1.0], (face.index.size, 1)), atol=1e-12)
    assert face.index.size == 25 and p.volume.sum() == pytest.approx(1.0)
    assert list(p.walls) == ["boundary"]  # no physical surfaces: one wall
    with pytest.raises(InputError, match="2 volume groups .*particles = \"nodes\""):
        mesh.domain()


# ------------------------------------------------------------------------------ orders of accuracy
def harmonic(x):
    return np.exp(x[:, 0]) * np.cos(x[:, 1])


def steady_error(p):
    bcs = {w: fs.Dirichlet(lambda x, t: harmonic(x)) for w in p.walls}
    T = fs.steady_state(fs.HeatModel(p, fs.Material(k=1.0), bcs, scheme="positive"))
    return float(np.abs(T - harmonic(p.x)).max())


@needs_gmsh
def test_orders_on_a_harmonic_solution_match_the_shapes_built_annulus(tmp_path):
    """Steady T = e^x cos y in the annulus 0.4 < r < 1, Dirichlet on both circles, positive stencils:
    generated in the mesh's boundary (a .geo meshed at h = 0.04) and in shapes' 512-gons."""
    mesh = read_gmsh(annulus_geo(tmp_path / "ring.geo", 0.04))
    ref = shapes.Polygon(shapes.circle((0, 0), 1.0), holes=[shapes.circle((0, 0), 0.4)], names="rim",
                         hole_names=["hole"])
    spacings = (0.2, 0.1, 0.05)
    e_mesh = [steady_error(shapes.generate(mesh.domain(), d)) for d in spacings]
    e_ref = [steady_error(shapes.generate(ref, d)) for d in spacings]
    o_mesh, o_ref = observed_order(spacings, e_mesh), observed_order(spacings, e_ref)
    # measured: mesh 7.5e-4, 2.0e-4, 2.8e-5 (order 2.37); shapes 6.8e-4, 1.6e-4, 2.4e-5 (order 2.41)
    assert o_ref > 2.0 and abs(o_mesh - o_ref) < 0.25, (e_mesh, e_ref)
    assert np.all(np.array(e_mesh) < 1.3 * np.array(e_ref)), (e_mesh, e_ref)


@needs_gmsh
def test_mesh_nodes_converge_on_the_harmonic_solution(tmp_path):
    """The same problem on the nodes of the annulus meshed at h = 0.2, 0.1, 0.05."""
    errors, sizes = [], []
    for h in (0.2, 0.1, 0.05):
        p = read_gmsh(annulus_geo(tmp_path / f"ring{h}.geo", h)).nodes()
        errors.append(steady_error(p))
        sizes.append(float(np.median(p.spacing)))
    order = observed_order(sizes, errors)
    assert order > 1.8, (sizes, errors)
    assert errors[-1] < 1e-4, errors


# ------------------------------------------------------------------------------ case files
REST = """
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


def case(domain, walls, tmp_path):
    bcs = "".join(f'\n[boundary.{w}]\ntype = "dirichlet"\nvalue = 0.0\n' for w in walls)
    path = tmp_path / "case.toml"
    path.write_text(f"[domain]\n{domain}\n{REST}{bcs}")
    return CaseFile.load(path)


def test_case_file_gmsh_domains(tmp_path):
    square(tmp_path / "sq.msh")
    walls = ("xmin", "xmax", "ymin", "ymax")
    c = case('type = "gmsh"\nfile = "sq.msh"\nspacing = 0.1', walls, tmp_path)
    p = c.particles()
    assert c.dim == 2 and set(c.walls) == set(walls) and p.n == 121
    c = case('type = "gmsh"\nfile = "sq.msh"\nparticles = "nodes"', walls, tmp_path)
    p = c.particles()
    assert p.n == 81 and p.volume.sum() == pytest.approx(1.0)
    with pytest.raises(InputError, match="domain.spacing: the mesh nodes are the particles"):
        case('type = "gmsh"\nfile = "sq.msh"\nparticles = "nodes"\nspacing = 0.1', walls, tmp_path)
    with pytest.raises(InputError, match="domain.particles: expected one of generate, nodes"):
        case('type = "gmsh"\nfile = "sq.msh"\nparticles = "mesh"\nspacing = 0.1', walls, tmp_path)
    with pytest.raises(InputError, match="boundary.left"):
        case('type = "gmsh"\nfile = "sq.msh"\nspacing = 0.1', (*walls, "left"), tmp_path)
    # materials on the regions of a two-region mesh
    square(tmp_path / "two.msh", two_regions=True)
    text = ('[domain]\ntype = "gmsh"\nfile = "two.msh"\nparticles = "nodes"\n'
            + REST.replace("[material]\n", "[materials.a]\nregion = \"left\"\n")
            + '[materials.b]\nregion = "right"\nk = 2.0\nrho = 1.0\ncp = 1.0\n'
            + "".join(f'\n[boundary.{w}]\ntype = "dirichlet"\nvalue = 0.0\n' for w in walls))
    (tmp_path / "two.toml").write_text(text)
    c = CaseFile.load(tmp_path / "two.toml")
    p = c.particles()
    material, _ = c.material_and_source(p)
    assert set(p.regions) == {"left", "right"} and "left|right" in p.interfaces
    assert isinstance(material, fs.Materials)


def test_gmsh_examples_load():
    for name, kind in (("gmsh-block-3d", "nodes"), ("gmsh-plate-hole", "generate")):
        if name == "gmsh-plate-hole" and not gmsh_loads():
            continue
        c = CaseFile.load(name)
        p = c.particles()
        assert c.domain_type == "gmsh" and set(c.walls) == set(p.walls) and p.n > 500, (name, kind)
        assert c.data["domain"].get("particles", "generate") == kind


# ------------------------------------------------------------------------------ bad meshes
def test_bad_meshes_are_one_line_input_errors(tmp_path):
    def fails(path, match):
        with pytest.raises(InputError, match=match) as err:
            read_gmsh(path)
        assert "\n" not in str(err.value) and str(path) in str(err.value)

    fails(tmp_path / "none.msh", "does not exist")
    (tmp_path / "part.stl").write_text("solid x\nendsolid x\n")
    fails(tmp_path / "part.stl", "unknown format '.stl'")
    (tmp_path / "junk.msh").write_text("this is not a mesh\n")
    fails(tmp_path / "junk.msh", "cannot read mesh file")
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    write_msh(tmp_path / "nogroups.msh", pts, [("triangle", [[0, 1, 2], [0, 2, 3]], [0, 0])], {})
    fails(tmp_path / "nogroups.msh", "no physical groups")
    p6 = np.vstack([pts, [[0.5, 0], [0.5, 0.5], [0, 0.5]]])
    write_msh(tmp_path / "second.msh", p6, [("triangle6", [[0, 1, 3, 4, 5, 6][:3] + [4, 5, 6]], [1])],
              {"a": (1, 2)})
    fails(tmp_path / "second.msh", "element type 'triangle6' is not supported")
    # boundary lines only, one missing: the boundary is open
    write_msh(tmp_path / "open.msh", pts, [("line", [[0, 1], [1, 2], [2, 3]], [1, 1, 1])], {"wall": (1, 1)})
    mesh = read_gmsh(tmp_path / "open.msh")
    with pytest.raises(InputError, match="the boundary is not closed: the node at \\(0, 0\\) ends 1 boundary edge"):
        mesh.domain()
    with pytest.raises(InputError, match="no surface elements"):
        mesh.nodes()
    # the closed loop of lines alone is a domain
    write_msh(tmp_path / "loop.msh", pts, [("line", [[0, 1], [1, 2], [2, 3], [3, 0]], [1, 1, 2, 2])],
              {"low": (1, 1), "high": (2, 1)})
    dom = read_gmsh(tmp_path / "loop.msh").domain()
    assert dom.area == pytest.approx(1.0) and set(dom.wall_names) == {"low", "high"}
    # a 3D surface with a missing face is not closed
    octa = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    faces = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5]]  # one of 8 missing
    write_msh(tmp_path / "shell.msh", octa, [("triangle", faces, [1] * 7)], {"skin": (1, 2)})
    with pytest.raises(InputError, match="shell.msh: surface is not watertight"):
        read_gmsh(tmp_path / "shell.msh").domain()


def test_spacing_absurd_for_the_mesh_is_refused(tmp_path):
    mesh = read_gmsh(square(tmp_path / "sq.msh"))
    with pytest.raises(InputError, match="spacing 2 is larger than the mesh .*same units"):
        check_spacing(mesh, 2.0, "sq.msh")
    with pytest.raises(InputError, match=r"implies about 1e\+08 particles .*same units"):
        check_spacing(mesh.domain(), 1e-4, "sq.msh")
    check_spacing(mesh, 0.01, "sq.msh")
    spec = {"type": "gmsh", "file": "sq.msh", "spacing": 1000.0}
    with pytest.raises(InputError, match="domain.spacing: mesh file sq.msh: spacing 1000 is larger"):
        particles_from_spec(spec, tmp_path)
    assert particles_from_spec({**spec, "spacing": 0.1}, tmp_path).n == 121
    assert particles_from_spec({"type": "gmsh", "file": "sq.msh", "particles": "nodes"}, tmp_path).n == 81
    with pytest.raises(InputError, match="domain.spacing: mesh file sq.msh: spacing 0.0001 implies"):
        case('type = "gmsh"\nfile = "sq.msh"\nspacing = 1e-4', ("xmin", "xmax", "ymin", "ymax"), tmp_path)
    with pytest.raises(InputError, match="domain: mesh file .*nothere.msh does not exist"):
        case('type = "gmsh"\nfile = "nothere.msh"\nspacing = 0.1', ("xmin",), tmp_path)


@needs_gmsh
def test_geo_that_gmsh_cannot_read(tmp_path):
    (tmp_path / "bad.geo").write_text("Point(1) = {0, 0, 0\n")
    with pytest.raises(InputError, match="gmsh cannot mesh .*bad.geo") as err:
        read_gmsh(tmp_path / "bad.geo")
    assert "\n" not in str(err.value)


def test_orders_on_mesh_nodes_match_the_shapes_built_square(tmp_path):
    """Meshio only: the same harmonic problem on the nodes of the unit square meshed in n x n cells of two
    triangles (lumped volumes) and on shapes' square lattice at d = 1/n."""
    spacings = (1 / 8, 1 / 16, 1 / 32)
    e_mesh = [steady_error(read_gmsh(square(tmp_path / f"sq{n}.msh", n=round(1 / d))).nodes()) for n, d in
              zip((8, 16, 32), spacings)]
    e_ref = [steady_error(shapes.generate(shapes.rectangle_polygon(), d, lattice="square")) for d in spacings]
    o_mesh, o_ref = observed_order(spacings, e_mesh), observed_order(spacings, e_ref)
    # measured: mesh 1.1e-4, 3.0e-5, 7.8e-6 (order 1.92); shapes 1.4e-4, 3.8e-5, 9.8e-6 (order 1.92)
    assert o_ref > 1.8 and abs(o_mesh - o_ref) < 0.1, (e_mesh, e_ref)
    assert np.all(np.array(e_mesh) < 1.3 * np.array(e_ref)), (e_mesh, e_ref)


# ------------------------------------------------------------------------------ the command line
def test_examples_copy_their_mesh_and_runs_keep_it(tmp_path, capsys):
    """``fossph examples NAME DIR`` copies the mesh file too; a run copies it into its directory, so that
    ``fossph plot`` and ``--restart`` read the run directory alone."""
    from fossph import cli

    assert cli.main(["examples", "gmsh-block-3d", str(tmp_path / "mine")]) == 0
    assert (tmp_path / "mine" / "gmsh-block-3d.msh").read_bytes() == MSH_BLOCK.read_bytes()
    out = tmp_path / "out"
    assert cli.main(["run", str(tmp_path / "mine" / "gmsh-block-3d.toml"), "-q", "-o", str(out),
                     "--set", "time.end=0.02", "--set", "time.output=[0.02]", "--set", "output.plots=false"]) == 0
    assert (out / "gmsh-block-3d.msh").read_bytes() == MSH_BLOCK.read_bytes()
    capsys.readouterr()
    assert cli.main(["check", str(out / "case.toml")]) == 0
    assert "case OK" in capsys.readouterr().out


def test_a_geo_without_gmsh_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "gmsh", None)  # import gmsh raises ImportError
    assert not gmsh_loads()
    with pytest.raises(InputError, match=r"needs the gmsh package: pip install 'fossph\[mesh\]'") as err:
        read_gmsh(GEO_PLATE)
    assert "\n" not in str(err.value)
    square(tmp_path / "sq.msh")
    assert read_gmsh(tmp_path / "sq.msh").n_nodes == 81  # a .msh needs meshio only
