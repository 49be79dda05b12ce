"""EFG on polygons with holes: triangle rules, the clipped Delaunay cells, the patch test and the orders
on the disc and the square with a hole (benchmarks/bench_efg_shapes.py measures finer spacings)."""

from math import factorial

import numpy as np
import pytest

import fossph as fs
from fossph.efg import EFGProblem
from fossph.efg.quadrature import triangle_rule
from fossph.efg.triangulation import triangulate
from fossph.errors import InputError
from fossph.reference.norms import observed_order

pytest.importorskip("shapely")
from fossph import shapes  # noqa: E402

A, B = 1.3, 0.9
RATE = A * A + B * B


def exact(x, t):
    return np.exp(-RATE * t) * np.sin(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1])


def hole_flux(x, t):
    """``k dT/dn`` on the hole r = 0.4, n = -x / r (out of the domain, into the hole)."""
    e = np.exp(-RATE * t)
    gx = e * A * np.cos(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1])
    gy = -e * B * np.sin(A * x[:, 0] + 0.4) * np.sin(B * x[:, 1])
    return -(gx * x[:, 0] + gy * x[:, 1]) / np.hypot(x[:, 0], x[:, 1])


def with_hole(outer: str) -> shapes.Polygon:
    ring = shapes.circle((0, 0), 1.0) if outer == "disc" else [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    return shapes.Polygon(ring, holes=[shapes.circle((0, 0), 0.4)], names="outer", hole_names=["hole"])


@pytest.mark.parametrize("degree", range(1, 10))
def test_triangle_rules_integrate_their_degree_exactly(degree):
    bary, w = triangle_rule(degree)
    assert np.allclose(bary.sum(axis=1), 1.0) and np.all(bary >= 0) and np.all(w > 0)
    x, y = bary[:, 1], bary[:, 2]
    for i in range(degree + 1):
        for j in range(degree + 1 - i):   # int over the unit triangle of x^i y^j = i! j! / (i + j + 2)!
            assert 0.5 * np.sum(w * x**i * y**j) == pytest.approx(factorial(i) * factorial(j) / factorial(i + j + 2),
                                                                  rel=1e-13, abs=1e-16)


@pytest.mark.parametrize("outer,lattice", [("square", "square"), ("disc", "hexagonal")])
def test_clipped_delaunay_covers_the_domain_and_names_its_walls(outer, lattice):
    dom = with_hole(outer)
    d = 0.1
    p = shapes.generate(dom, d, lattice=lattice)
    mesh = triangulate(p)
    x = p.x
    a, b, c = (x[mesh.triangles[:, k]] for k in range(3))
    area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    assert np.all(area >= 0)                                  # counter-clockwise
    # the polygon through the wall particles: the domain up to the chords of the circles (O(d^2))
    assert abs(area.sum() - dom.area) < 0.02 * d * d * 2 * np.pi * 1.4 / d, (area.sum(), dom.area)
    assert not np.any(np.hypot(*((a + b + c) / 3).T) < 0.4)   # no triangle in the hole
    assert set(mesh.names) == {"outer", "hole"}
    mid = 0.5 * (x[mesh.edges[:, 0]] + x[mesh.edges[:, 1]])
    r = np.hypot(mid[:, 0], mid[:, 1])
    hole = mesh.names == "hole"
    assert np.all(r[hole] < 0.41) and np.all(r[~hole] > 0.9)
    # outward normals: into the hole there, away from the centre on the outer wall
    radial = np.einsum("bd,bd->b", mesh.normal, mid) / r
    assert np.all(radial[hole] < -0.99) and np.all(radial[~hole] > (0.99 if outer == "disc" else 0.7))
    # the hole's segments are its chords: their total length is the circumference up to O(d^2)
    length = np.linalg.norm(x[mesh.edges[:, 1]] - x[mesh.edges[:, 0]], axis=1)
    assert abs(length[hole].sum() - 2 * np.pi * 0.4) < 0.01


def test_linear_field_on_a_polygon_with_a_hole_is_reproduced_up_to_the_quadrature_error():
    # patch test: T = 1 + 2x - 3y steady, Dirichlet outside, each straight hole edge its exact flux k g.n
    hole = np.array([(-0.4, -0.3), (0.4, -0.3), (0.3, 0.4), (-0.35, 0.35)])
    dom = shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[hole], names="outer",
                         hole_names=[{f"h{e}": [e] for e in range(4)}])
    grad = np.array([2.0, -3.0])
    conds = {"outer": fs.Dirichlet(lambda x, t: 1 + x @ grad)}
    conds.update({f"h{e}": fs.Flux(2.0 * float(n @ grad)) for e, n in enumerate(dom.rings[1].normal)})
    p = shapes.generate(dom, 0.1, jitter=0.4, seed=2)
    errors = []
    for order in (3, 5):
        P = EFGProblem(p, fs.Material(k=2.0), conds, order=order)
        errors.append(np.abs(P.steady_state() - (1 + p.x @ grad)).max())
    # measured 4.7e-4 and 1.3e-4: MLS functions are rational, the Gauss rules integrate them inexactly
    assert errors[0] < 1e-3 and errors[1] < 0.5 * errors[0], errors


def test_cells_and_3d_non_boxes_are_refused():
    p = shapes.generate(with_hole("square"), 0.2)
    with pytest.raises(InputError, match="cells"):
        EFGProblem(p, fs.Material(), {"outer": fs.Dirichlet(0.0), "hole": fs.Flux(0.0)}, cells=4)
    q = shapes.generate(shapes.Extrusion(with_hole("square"), 0.0, 0.5), 0.2)
    with pytest.raises(InputError, match="2D domains only"):
        EFGProblem(q, fs.Material(), {w: fs.Dirichlet(0.0) for w in q.walls})


def test_3d_box_from_shapes_uses_tensor_cells():
    p = shapes.generate(shapes.Box(), 0.25)
    P = EFGProblem(p, fs.Material(), {w: fs.Dirichlet(lambda x, t: x[:, 0] + 2 * x[:, 1] - x[:, 2]) for w in p.walls})
    f = (lambda x, t: x[:, 0] + 2 * x[:, 1] - x[:, 2])
    assert P.l2_error(P.steady_coefficients(), f) < 1e-3


@pytest.mark.parametrize("outer", ["disc", "square"])
def test_order_on_a_domain_with_a_hole(outer):
    # transient exact solution, Dirichlet (Nitsche) outside, the exact flux on the hole, linear basis
    spacings = (0.2, 2 / 14, 0.1)     # lattices aligned with the square's sides
    errors = []
    for d in spacings:
        p = shapes.generate(with_hole(outer), d)
        P = EFGProblem(p, fs.Material(k=1.0), {"outer": fs.Dirichlet(exact), "hole": fs.Flux(hole_flux)})
        res = P.run(lambda x: exact(x, 0.0), [0.2], dt=0.1 * d)
        errors.append(P.l2_error(res.coefficients[-1], exact, 0.2))
    # measured: disc 1.04e-3, 5.53e-4, 2.69e-4 (order 1.95); square 1.14e-3, 5.62e-4, 2.80e-4 (2.02);
    # finer (benchmarks/bench_efg_shapes.py, 0.1 / 0.05 / 0.025): 2.00 and 2.01
    assert observed_order(spacings, errors) >= 1.9, errors
    assert errors[-1] < 3.5e-4, errors
