"""Orders of accuracy on Gmsh-mesh domains against shapes-built ones (issue 25 item 1; never run as a test).

    python benchmarks/bench_gmsh.py                   # every row (needs meshio; the annulus rows gmsh)
    python benchmarks/bench_gmsh.py --scheme positive # one scheme

A steady harmonic temperature with its values on every wall (``fs.steady_state``): T = e^x cos y in
2D, T = e^(sqrt2 x) cos y cos z in 3D, the max nodal error at three or four resolutions and its
log-log slope (:func:`fossph.reference.norms.observed_order`), for

* ``generate``: particles generated at spacing d inside the mesh's boundary
  (:meth:`~fossph.shapes.meshfile.GmshMesh.domain`) against the same spacing in the shapes-built
  domain: the annulus 0.4 < r < 1 (a ``.geo`` meshed by gmsh at h = 0.04; shapes' 512-gons) and the
  unit cube (a ``.msh`` of 4^3 cubes of 6 tetrahedra, its boundary a closed surface; the surface of an
  STL cube, ``shapes.read_surface``: ``shapes.Box`` lays a different lattice, errors 2-10x smaller);
* ``nodes``: the mesh nodes as particles (:meth:`~fossph.shapes.meshfile.GmshMesh.nodes`, lumped
  volumes) against particles generated at the mesh's spacing in the shapes-built domain: the unit
  square (a structured triangle ``.msh`` written with meshio, n x n cells, against the square lattice
  at d = 1/n), the unit cube (n^3 cubes of 6 tetrahedra against the cubic lattice at d = 1/n) and
  the annulus (a ``.geo`` meshed at h; against the hexagonal lattice at d = h).

The mesh's d is the median node spacing. Each row prints the errors and the order. Steady rows do not
see the particle volumes; the last rows (``transient``) do: the Dirichlet square's slowest mode
T = sin(pi x) sin(pi y) exp(-2 pi^2 t) to t = 0.05 on the square's nodes (lumped volumes, summing to 1)
and on the square lattice (volumes d^2, summing to (1 + d)^2), also with ``fo-ssph``, whose sums weigh
the volumes (a set it refuses for a growing mode is left out of the fit).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import fossph as fs
from fossph import shapes
from fossph.reference.norms import observed_order
from fossph.shapes.meshfile import read_gmsh


def exact(x: np.ndarray) -> np.ndarray:
    if x.shape[1] == 2:
        return np.exp(x[:, 0]) * np.cos(x[:, 1])
    return np.exp(np.sqrt(2.0) * x[:, 0]) * np.cos(x[:, 1]) * np.cos(x[:, 2])


def error(p, scheme: str) -> float:
    bcs = {w: fs.Dirichlet(lambda x, t: exact(x)) for w in p.walls}
    kw = {} if scheme == "auto" else {"scheme": scheme}
    T = fs.steady_state(fs.HeatModel(p, fs.Material(k=1.0), bcs, **kw))
    return float(np.abs(T - exact(p.x)).max())


def mode(x: np.ndarray, t: float) -> np.ndarray:
    return np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) * np.exp(-2.0 * np.pi**2 * t)


def transient_error(p, scheme: str, t_end: float = 0.05) -> float:
    """Max error of the square's slowest Dirichlet mode at ``t_end`` (nan: refused, a growing mode)."""
    kw = {} if scheme == "auto" else {"scheme": scheme}
    model = fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, **kw)
    try:
        res = fs.Simulation(model, lambda x: mode(x, 0.0)).run([t_end])
    except fs.errors.NumericalError:
        return float("nan")
    return float(np.abs(res.at(t_end) - mode(p.x, t_end)).max())


def structured_msh(path: Path, n: int, dim: int) -> Path:
    """The unit square (triangles) or cube (tetrahedra) in n cells a side, walls "xmin" ... "zmax"."""
    import meshio

    g = np.linspace(0.0, 1.0, n + 1)
    grid = np.meshgrid(*([g] * dim), indexing="ij")
    pts = np.column_stack([a.ravel() for a in grid])
    at = np.arange(pts.shape[0]).reshape((n + 1,) * dim)
    if dim == 2:
        a, b, c, d = at[:-1, :-1], at[1:, :-1], at[1:, 1:], at[:-1, 1:]
        cells = np.vstack([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
        kind, facet = "triangle", "line"
    else:
        v = [at[i:n + i, j:n + j, k:n + k] for i, j, k in ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                                                              (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))]
        split = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
        cells = np.vstack([np.stack([v[s] for s in tet], -1).reshape(-1, 4) for tet in split])
        kind, facet = "tetra", "triangle"
    # boundary facets of the cells, named by the side they lie on
    faces = ((0, 1), (1, 2), (2, 0)) if dim == 2 else ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
    f = np.vstack([cells[:, list(q)] for q in faces])
    _, inv, cnt = np.unique(np.sort(f, axis=1), axis=0, return_inverse=True, return_counts=True)
    f = f[cnt[inv.ravel()] == 1]
    centre = pts[f].mean(axis=1)
    side = np.argmin(np.column_stack([np.abs(centre), np.abs(1.0 - centre)]), axis=1)  # 0..dim-1 min, dim.. max
    names = [f"{a}min" for a in "xyz"[:dim]] + [f"{a}max" for a in "xyz"[:dim]]
    groups = {name: np.array([10 + i, dim - 1]) for i, name in enumerate(names)}
    groups["body"] = np.array([1, dim])
    if dim == 2:
        pts = np.column_stack([pts, np.zeros(pts.shape[0])])
    tags = [10 + side, np.ones(cells.shape[0], dtype=int)]
    mesh = meshio.Mesh(pts, [(facet, f), (kind, cells)], cell_data={"gmsh:physical": tags, "gmsh:geometrical": tags},
                       field_data=groups)
    meshio.write(str(path), mesh, file_format="gmsh22", binary=False)
    return path


def cube_stl(path: Path) -> Path:
    """The unit cube as an STL file (12 triangles, trimesh)."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.apply_translation((0.5, 0.5, 0.5))
    box.export(str(path))
    return path


def annulus_geo(path: Path, h: float) -> Path:
    """The annulus 0.4 < r < 1 at mesh size h, walls "rim" and "hole"."""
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


def annulus():
    return shapes.Polygon(shapes.circle((0, 0), 1.0, 512), holes=[shapes.circle((0, 0), 0.4, 512)], names="rim",
                          hole_names=["hole"])


def _order(ds, es) -> str:
    ok = [(d, e) for d, e in zip(ds, es) if np.isfinite(e)]
    return f"{observed_order(*zip(*ok)):.2f}" if len(ok) >= 2 else "-"


def row(label: str, mesh_sets, ref_sets, scheme: str, measure=error) -> None:
    """Errors and orders of the mesh's particle sets and the shapes-built ones (lists of (d, particles))."""
    t0 = time.perf_counter()
    em = [measure(p, scheme) for _, p in mesh_sets]
    er = [measure(p, scheme) for _, p in ref_sets]
    dm, dr = [d for d, _ in mesh_sets], [d for d, _ in ref_sets]

    def text(es):
        return ", ".join("refused" if not np.isfinite(e) else f"{e:.2e}" for e in es)

    print(f"{label:<34} {scheme:<9} mesh  n {[p.n for _, p in mesh_sets]}  err {text(em)}  order {_order(dm, em)}")
    print(f"{'':<34} {'':<9} shape n {[p.n for _, p in ref_sets]}  err {text(er)}  order {_order(dr, er)}"
          f"   ({time.perf_counter() - t0:.1f} s)")


def median_spacing(p) -> float:
    return float(np.median(p.spacing))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", choices=("positive", "auto"), action="append",
                    help="scheme (repeat; default: positive and auto)")
    args = ap.parse_args(argv)
    schemes = args.scheme or ["positive", "auto"]
    try:
        import gmsh  # noqa: F401
        have_gmsh = True
    except (ImportError, OSError):
        have_gmsh = False
        print("gmsh does not import: the annulus (.geo) rows are left out")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for scheme in schemes:
            if have_gmsh:
                ring = read_gmsh(annulus_geo(folder / "ring.geo", 0.04)).domain()
                ds = (0.2, 0.1, 0.05, 0.025)
                row("generate: annulus .geo (h 0.04)", [(d, shapes.generate(ring, d)) for d in ds],
                    [(d, shapes.generate(annulus(), d)) for d in ds], scheme)
            cube = read_gmsh(structured_msh(folder / "cube.msh", 4, 3)).domain()
            stl = shapes.read_surface(cube_stl(folder / "cube.stl"))
            ds = (1 / 6, 1 / 9, 1 / 12)
            row("generate: unit cube .msh (4^3)", [(d, shapes.generate(cube, d)) for d in ds],
                [(d, shapes.generate(stl, d)) for d in ds], scheme)
            sets = []
            for n in (8, 16, 32):
                sets.append((1.0 / n, read_gmsh(structured_msh(folder / f"sq{n}.msh", n, 2)).nodes()))
            row("nodes: unit square .msh (tri)", sets,
                [(d, shapes.generate(shapes.rectangle_polygon(), d, lattice="square")) for d, _ in sets], scheme)
            sets = []
            for n in (4, 6, 8):
                sets.append((1.0 / n, read_gmsh(structured_msh(folder / f"cube{n}.msh", n, 3)).nodes()))
            box = shapes.Box((0, 0, 0), (1, 1, 1))
            row("nodes: unit cube .msh (tet)", sets, [(d, shapes.generate(box, d, lattice="cubic")) for d, _ in sets],
                scheme)
            if have_gmsh:
                hs = (0.2, 0.1, 0.05, 0.025)
                sets = [(h, read_gmsh(annulus_geo(folder / f"ring{h}.geo", h)).nodes()) for h in hs]
                row("nodes: annulus .geo (h)", [(median_spacing(p), p) for _, p in sets],
                    [(h, shapes.generate(annulus(), h)) for h in hs], scheme)
        square_nodes = [(1.0 / n, read_gmsh(structured_msh(folder / f"sq{n}.msh", n, 2)).nodes()) for n in (8, 16, 32)]
        lattice = [(d, shapes.generate(shapes.rectangle_polygon(), d, lattice="square")) for d, _ in square_nodes]
        for scheme in ("fo-ssph", *schemes):
            row("transient: unit square .msh nodes", square_nodes, lattice, scheme, transient_error)


if __name__ == "__main__":
    main()
