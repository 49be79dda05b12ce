"""Polygonal domains with mixed walls against a scikit-fem reference (P2, fine mesh, Crank-Nicolson).

Both problems: k = rho c_p = 1, T(x, 0) = 0; the wall values are switched on smoothly,
``g(t) = 1 - exp(-t / 0.01)``, so the data are continuous at t = 0 (a jump excites the
two-pass Laplacian's near-null odd-even modes, a property of the method and not of
the geometry). The FEM meshes were checked against a twice finer one (changes below
3e-4 at the compared points).
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

import fossph as fs

pytest.importorskip("shapely")
skfem = pytest.importorskip("skfem")
from fossph import shapes  # noqa: E402

TAU = 0.01
TIMES = (0.05, 0.1)


def ramp(t):
    return 1.0 - np.exp(-t / TAU)


# ------------------------------------------------------------------ scikit-fem reference
def plate_mesh(ns=48, nr=24, radius=0.4):
    """[-1, 1]^2 minus the disc of ``radius``: four blended patches, ``4 ns`` edges on the hole."""
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    pts, tris, off = [], [], 0
    for k in range(4):
        S, R = np.meshgrid(np.linspace(0, 1, ns + 1), np.linspace(0, 1, nr + 1), indexing="ij")
        th = -3 * np.pi / 4 + ((k + S) % 4) * (np.pi / 2)       # same floats on shared seams
        inner = radius * np.stack([np.cos(th), np.sin(th)], -1)
        outer = (1 - S[..., None]) * corners[k] + S[..., None] * corners[(k + 1) % 4]
        P = (1 - R[..., None]) * inner + R[..., None] * outer
        idx = off + np.arange(P.shape[0] * P.shape[1]).reshape(P.shape[:2])
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
        tris += [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
        pts.append(P.reshape(-1, 2))
        off += idx.size
    p, t = np.vstack(pts), np.vstack(tris)
    e1, e2 = p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]
    flip = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    t[flip] = t[flip][:, ::-1]
    mesh = skfem.MeshTri(np.ascontiguousarray(p.T), np.ascontiguousarray(t.T))
    return mesh.remove_duplicate_nodes()


def lshape_mesh(n=64):
    mesh = skfem.MeshTri.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    c = mesh.p[:, mesh.t].mean(axis=1)
    return mesh.remove_elements(np.flatnonzero((c[0] > 0.5) & (c[1] > 0.5)))


def fem_reference(mesh, facets, dirichlet, robin, flux, times, dt=2.5e-4):
    """P2 solution of u_t = lap u at ``times``.

    ``facets``: name -> predicate on facet midpoints; ``dirichlet``: name -> g(t);
    ``robin``: name -> (h, t_inf) for ``-du/dn = h (u - t_inf)``; ``flux``: name -> q(t) for ``du/dn = q``.
    """
    from skfem import Basis, BilinearForm, ElementTriP2, FacetBasis, LinearForm, asm
    from skfem.helpers import dot, grad

    elem = ElementTriP2()
    basis = Basis(mesh, elem)
    mass = BilinearForm(lambda u, v, w: u * v)
    K = asm(BilinearForm(lambda u, v, w: dot(grad(u), grad(v))), basis)
    M = asm(mass, basis)
    fac = {name: mesh.facets_satisfying(f, boundaries_only=True) for name, f in facets.items()}
    assert all(f.size for f in fac.values())
    A = K.copy()
    const = np.zeros(basis.N)
    loads = []
    unit = LinearForm(lambda v, w: v)
    for name, (h, t_inf) in robin.items():
        fb = FacetBasis(mesh, elem, facets=fac[name])
        A = A + h * asm(mass, fb)
        const += h * t_inf * asm(unit, fb)
    for name, q in flux.items():
        loads.append((q, asm(unit, FacetBasis(mesh, elem, facets=fac[name]))))
    dof_sets = {name: basis.get_dofs(fac[name]).all() for name in dirichlet}
    D = np.unique(np.concatenate(list(dof_sets.values())))
    free = np.setdiff1d(np.arange(basis.N), D)

    def boundary(t):
        out = np.zeros(basis.N)
        for name, g in dirichlet.items():
            out[dof_sets[name]] = g(t)
        return out

    def load(t):
        return const + sum(q(t) * vec for q, vec in loads)

    lhs = (M + 0.5 * dt * A).tocsr()
    rhs = (M - 0.5 * dt * A).tocsr()
    lu = spla.splu(sp.csc_matrix(lhs[free][:, free]))
    u, t, out = boundary(0.0), 0.0, {}
    for target in times:
        for _ in range(int(round((target - t) / dt))):
            new = boundary(t + dt)
            b = rhs @ u + 0.5 * dt * (load(t) + load(t + dt)) - lhs @ new
            new[free] = lu.solve(b[free])
            u, t = new, t + dt
        out[target] = u.copy()
    return basis, out


def probe(basis, u, x):
    """FEM values at points ``x`` (m, 2); points on element edges are found with a tolerance."""
    P = basis.mesh.p[:, basis.mesh.t]
    _, cand = cKDTree(P.mean(axis=1).T).query(x, k=12)
    best = np.zeros(x.shape[0], dtype=np.int64)
    score = np.full(x.shape[0], -np.inf)
    for c in range(cand.shape[1]):
        e = cand[:, c]
        a, b, q = P[:, 0, e].T, P[:, 1, e].T, P[:, 2, e].T
        v0, v1, v2 = b - a, q - a, x - a
        den = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
        l1 = (v2[:, 0] * v1[:, 1] - v2[:, 1] * v1[:, 0]) / den
        l2 = (v0[:, 0] * v2[:, 1] - v0[:, 1] * v2[:, 0]) / den
        m = np.minimum(np.minimum(l1, l2), 1 - l1 - l2)
        better = m > score
        best[better], score[better] = e[better], m[better]
    assert score.min() > -1e-6
    X = x.T
    ref = basis.mapping.invF(X[:, :, None], tind=best)
    phi = np.array([basis.elem.gbasis(basis.mapping, ref, j, tind=best)[0] for j in range(basis.Nbfun)]).ravel()
    rows = np.tile(np.arange(X.shape[1]), basis.Nbfun)
    return sp.coo_matrix((phi, (rows, basis.element_dofs[:, best].ravel())), shape=(X.shape[1], basis.N)) @ u


# ------------------------------------------------------------------ the two problems
def test_square_with_a_hole_against_scikit_fem():
    # left T = g(t); right convective (h = 2, T_inf = 0); top/bottom insulated; hole heated, k dT/dn = 2 g(t)
    facets = {"xmin": lambda x: np.isclose(x[0], -1), "xmax": lambda x: np.isclose(x[0], 1),
              "hole": lambda x: np.hypot(x[0], x[1]) < 0.41}
    basis, ref = fem_reference(plate_mesh(), facets, {"xmin": ramp}, {"xmax": (2.0, 0.0)},
                               {"hole": lambda t: 2.0 * ramp(t)}, TIMES)
    # the same 192-gon hole as the FEM mesh
    dom = shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4, 192)],
                         names={"ymin": [0], "xmax": [1], "ymax": [2], "xmin": [3]}, hole_names=["hole"])
    walls = {"xmin": fs.Dirichlet(lambda x, t: ramp(t)), "xmax": fs.Convection(2.0, 0.0),
             "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0), "hole": fs.Flux(lambda x, t: 2.0 * ramp(t))}
    errors = {}
    for d in (0.04, 0.02):
        p = shapes.generate(dom, d)
        res = fs.Simulation(fs.HeatModel(p, fs.Material(k=1.0), walls, scheme="fo-ssph"), 0.0, dt=2.5e-4).run(TIMES)
        at = p.x - 1e-7 * p.normals() + np.array([3.7e-9, 6.1e-9])   # wall and seam points: just inside one element
        errors[d] = [np.abs(res.at(t) - probe(basis, ref[t], at)).max() for t in TIMES]
    # measured max |T - T_fem|: d = 0.04: 0.0098 / 0.0117, d = 0.02: 0.0017 / 0.0022 (t = 0.05 / 0.1)
    assert max(errors[0.02]) < 5e-3, errors
    assert min(e4 / e2 for e4, e2 in zip(errors[0.04], errors[0.02])) > 2.5, errors


def test_l_shaped_domain_against_scikit_fem():
    # bottom T = g(t); right h = 5, top h = 1 convective (T_inf = 0); left and the notch insulated
    facets = {"bottom": lambda x: np.isclose(x[1], 0), "right": lambda x: np.isclose(x[0], 1),
              "top": lambda x: np.isclose(x[1], 1)}
    basis, ref = fem_reference(lshape_mesh(), facets, {"bottom": ramp}, {"top": (1.0, 0.0), "right": (5.0, 0.0)},
                               {}, TIMES)
    dom = shapes.Polygon([(0, 0), (1, 0), (1, 0.5), (0.5, 0.5), (0.5, 1), (0, 1)],
                         names={"bottom": [0], "right": [1], "notch": [2, 3], "top": [4], "left": [5]})
    walls = {"bottom": fs.Dirichlet(lambda x, t: ramp(t)), "right": fs.Convection(5.0, 0.0),
             "top": fs.Convection(1.0, 0.0), "notch": fs.Flux(0.0), "left": fs.Flux(0.0)}
    p = shapes.generate(dom, 0.0125)
    # the direct rows at the re-entrant flux corner (fossph.operators.corners) lower the explicit
    # limit from 2.5e-4 to 5.2e-5 here (|lambda| 8016 -> 38316)
    res = fs.Simulation(fs.HeatModel(p, fs.Material(k=1.0), walls, scheme="fo-ssph"), 0.0, dt=5e-5).run(TIMES)
    far = np.hypot(p.x[:, 0] - 0.5, p.x[:, 1] - 0.5) > 0.1       # away from the re-entrant corner
    err = [np.abs(res.at(t) - probe(basis, ref[t], p.x)) for t in TIMES]
    # measured: max 0.0108 / 0.0109 (0.0126 / 0.027 next to the corner, where T ~ r^(2/3), before
    # the corner rows); 0.011 at t = 0.1 elsewhere
    assert err[0].max() < 0.015 and err[1].max() < 0.015, [e.max() for e in err]
    assert err[1][far].max() < 0.015, err[1][far].max()
