"""Flux-type hole walls of real geometry against scikit-fem (issue 15).

Two domains, each with a hole whose wall is convective (``-k dT/dn = 4 T``), insulated or
heated (``k dT/dn = 2 g(t)``):

* the unit square with the square hole ``[0.35, 0.65]^2``: four re-entrant corners, where the
  exact field goes like ``r^(2/3)``, so about order 4/3 is the best any method can show;
* ``[-1, 1]^2`` with the disc ``r < 0.4`` (the 128-gon of the FEM mesh): a smooth boundary.

The left outer wall is held at ``g(t) = 1 - exp(-t / 0.01)`` (continuous data at t = 0), the
other outer walls are insulated, k = rho c_p = 1, T0 = 0; particles from
``fossph.shapes.generate`` (square and hexagonal lattices, h = 1.1 d), Crank-Nicolson with the
FEM's step. The references (P2, Crank-Nicolson, computed once per module) are converged to
about 1e-5 RMS (square hole: 40 vs 160 elements per side, 4e-5 / 6e-5 at t = 0.05 / 0.2; disc:
the 32 x 16 patches vs 48 x 24, 1.1e-5 / 3.7e-6), far below the particle errors compared.

Bounds (not loosened to pass): RMS order between the two spacings >= 1.2 with re-entrant
corners and >= 1.8 for the disc, at t = 0.05 and 0.2, and the largest error within 0.1 of a
hole corner shrinking with d. The two-pass schemes (FO-SSPH, CSPM, FPM, SPH) excite their
odd-even modes at re-entrant flux corners, which flux walls do not absorb; the model therefore
takes direct (positive-stencil) rows within ``REACH`` spacings of such a corner
(:mod:`fossph.operators.corners`; docs/method.md, "Flux walls at re-entrant corners"). Cases that
still miss a bound are strict xfails carrying the measured numbers.
``"fo-ssph+fitted"`` is FO-SSPH with the opt-in intercept-fitted gradient rows on the flux-wall
particles (``gradient_operator(..., fitted=BoundarySet.flux_particles)``), patched into the model.
"""

import functools

import numpy as np
import pytest

import fossph as fs
import fossph.operators.twopass
from fossph.boundary import BoundarySet
from fossph.reference.norms import observed_order

pytest.importorskip("shapely")
skfem = pytest.importorskip("skfem")
from test_shapes_fem import fem_reference, plate_mesh, probe, ramp  # noqa: E402

from fossph import shapes  # noqa: E402

TIMES = (0.05, 0.2)
DT = 5e-4
A, B = 0.35, 0.65                                   # the square hole [A, B]^2
CORNERS = np.array([[A, A], [B, A], [B, B], [A, B]])
SQUARE_SPACINGS = (1 / 20, 1 / 40)
DISC_SPACINGS = (0.1, 0.05)                         # 20 and 40 per side of [-1, 1]^2
CONDITIONS = {"convective": ("robin", 4.0), "insulated": ("flux", 0.0), "heated": ("flux", 2.0),
              "dirichlet": ("dirichlet", 0.0)}


# ------------------------------------------------------------------ domains and references
def square_hole_domain():
    return shapes.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)], holes=[CORNERS],
                          names={"bottom": [0], "right": [1], "top": [2], "left": [3]}, hole_names=["hole"])


def disc_hole_domain():
    return shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4, 128)],
                          names={"bottom": [0], "right": [1], "top": [2], "left": [3]}, hole_names=["hole"])


def square_hole_mesh(n=40):
    mesh = skfem.MeshTri.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    c = mesh.p[:, mesh.t].mean(axis=1)
    return mesh.remove_elements(np.flatnonzero((c[0] > A) & (c[0] < B) & (c[1] > A) & (c[1] < B)))


def _fem(domain, condition):
    kind, value = CONDITIONS[condition]
    if domain == "square":
        mesh = square_hole_mesh()
        facets = {"left": lambda x: np.isclose(x[0], 0.0),
                  "hole": lambda x: (x[0] > A - 1e-9) & (x[0] < B + 1e-9) & (x[1] > A - 1e-9) & (x[1] < B + 1e-9)}
    else:
        mesh = plate_mesh(32, 16)
        facets = {"left": lambda x: np.isclose(x[0], -1.0), "hole": lambda x: np.hypot(x[0], x[1]) < 0.41}
    dirichlet, robin, flux = {"left": ramp}, {}, {}
    if kind == "robin":
        robin["hole"] = (value, 0.0)
    elif kind == "flux" and value:
        flux["hole"] = lambda t: value * ramp(t)
    elif kind == "dirichlet":
        dirichlet["hole"] = lambda t: 0.0 * t
    facets = {name: facets[name] for name in ("left", "hole") if name in dirichlet or name in robin or name in flux}
    return fem_reference(mesh, facets, dirichlet, robin, flux, TIMES, dt=DT)


@pytest.fixture(scope="module")
def reference():
    cache = {}

    def get(domain, condition):
        if (domain, condition) not in cache:
            cache[domain, condition] = _fem(domain, condition)
        return cache[domain, condition]

    return get


def walls(condition):
    kind, value = CONDITIONS[condition]
    hole = {"robin": fs.Convection(value, 0.0), "dirichlet": fs.Dirichlet(value),
            "flux": fs.Flux(0.0) if not value else fs.Flux(lambda x, t: value * ramp(t))}[kind]
    return {"left": fs.Dirichlet(lambda x, t: ramp(t)), "bottom": fs.Flux(0.0), "right": fs.Flux(0.0),
            "top": fs.Flux(0.0), "hole": hole}


def model_of(p, condition, scheme):
    """The model; ``"fo-ssph+fitted"``: FO-SSPH with intercept-fitted gradient rows on the flux-wall
    particles (``gradient_operator(..., fitted=BoundarySet.flux_particles)``)."""
    if scheme != "fo-ssph+fitted":
        return fs.HeatModel(p, fs.Material(k=1.0), walls(condition), scheme=scheme)
    fitted = BoundarySet(p, walls(condition)).flux_particles
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fossph.operators.twopass, "gradient_operator", functools.partial(fs.gradient_operator, fitted=fitted))
        return fs.HeatModel(p, fs.Material(k=1.0), walls(condition), scheme="fo-ssph")


def errors(domain, condition, lattice, scheme, reference):
    """Per spacing: (RMS error at each time, max error within 0.1 of a hole corner at each time)."""
    basis, ref = reference(domain, condition)
    dom = square_hole_domain() if domain == "square" else disc_hole_domain()
    out = []
    for d in (SQUARE_SPACINGS if domain == "square" else DISC_SPACINGS):
        p = shapes.generate(dom, d, lattice=lattice, smoothing=1.1)
        model = model_of(p, condition, scheme)
        res = fs.Simulation(model, 0.0, dt=DT, integrator="crank-nicolson").run(TIMES)
        at = p.x - 1e-7 * p.normals() + np.array([3.7e-9, 6.1e-9])   # wall points just inside one element
        near = np.min(np.linalg.norm(p.x[:, None, :] - CORNERS[None], axis=2), axis=1) < 0.1
        e = [res.at(t) - probe(basis, ref[t], at) for t in TIMES]
        out.append(([float(np.sqrt(np.mean(x**2))) for x in e], [float(np.abs(x[near]).max()) for x in e]))
    return out


def orders(errs, spacings):
    rms = np.array([e[0] for e in errs])
    return [observed_order(spacings, rms[:, k]) for k in range(len(TIMES))], rms


# ------------------------------------------------------------------ the cases
def _xfail(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


# Measured with this file, RMS at t = 0.05 / 0.2, d = 1/20 -> 1/40 (orders in brackets); before the
# corner rows in brackets after "was". With them every two-pass scheme but SPH meets the bounds.
REENTRANT = [
    # 3.3e-3/7.3e-3 -> 9.2e-4/3.0e-3 (1.85/1.31); was 0.84/1.25, near-corner max 0.014 -> 0.022
    pytest.param("fo-ssph", "square", "convective"),
    # 5.5e-3/5.9e-3 -> 1.7e-3/2.3e-3 (1.74/1.39); was 0.79/0.70
    pytest.param("fo-ssph", "square", "insulated"),
    # 1.6e-2/3.4e-2 -> 5.6e-3/1.3e-2 (1.49/1.37); was 1.55/1.24 (1.17/1.06 between 1/40 and 1/80)
    pytest.param("fo-ssph", "square", "heated"),
    # 2.5e-3/7.3e-3 -> 8.9e-4/2.9e-3 (1.48/1.33); was 0.49/0.48
    pytest.param("fo-ssph", "hexagonal", "convective"),
    # 4.4e-3/5.9e-3 -> 1.7e-3/2.5e-3 (1.41/1.23); was 0.54/0.24
    pytest.param("fo-ssph", "hexagonal", "insulated"),
    # 1.88/1.30; was 0.81/1.22
    pytest.param("cspm", "square", "convective"),
    # 1.76/1.38
    pytest.param("cspm", "square", "insulated"),
    # 1.88/1.30, near-corner max 0.0086 -> 0.0065; was near-corner max 0.0090 -> 0.0116
    pytest.param("fpm", "square", "convective"),
    # 1.51/1.24
    pytest.param("fpm", "hexagonal", "insulated"),
    # SPH's gradient is not consistent at any wall (the kernel support is cut): first order there,
    # Dirichlet walls included (Dirichlet hole 1.01/1.10); the corner rows do not change that
    pytest.param("sph", "square", "convective",
                 marks=_xfail("5.0e-2/2.6e-2 -> 2.7e-2/1.5e-2 (0.90/0.79): SPH is first order at any wall")),
    # intercept-fitted rows on the flux-wall particles (opt-in): with the corner rows the same as
    # FO-SSPH's (1.85/1.31, 1.45/1.33)
    pytest.param("fo-ssph+fitted", "square", "convective"),
    pytest.param("fo-ssph+fitted", "hexagonal", "convective"),
    pytest.param("positive", "square", "convective"),
    pytest.param("positive", "square", "insulated"),
    pytest.param("positive", "square", "heated"),
    pytest.param("positive", "hexagonal", "convective"),
    pytest.param("positive", "hexagonal", "insulated"),
    # the fourth-order scheme (RBF-FD rows with the wall flux in the stencil): 1.34/1.35, 1.31/1.41,
    # 1.63/1.64; near-corner max 0.0057 -> 0.0039 (square, convective)
    pytest.param("fourth-order", "square", "convective"),
    pytest.param("fourth-order", "hexagonal", "convective"),
    pytest.param("fourth-order", "square", "insulated"),
]


@pytest.mark.parametrize("scheme, lattice, condition", REENTRANT)
def test_square_hole_flux_walls_converge(scheme, lattice, condition, reference):
    errs = errors("square", condition, lattice, scheme, reference)
    order, rms = orders(errs, SQUARE_SPACINGS)
    near = np.array([e[1] for e in errs])
    assert min(order) >= 1.2, (order, rms.tolist())
    assert np.all(near[1] < near[0]), near.tolist()


def test_square_hole_at_dirichlet_converges_at_the_corner_order(reference):
    # the geometry allows about 4/3: the same hole held at T = 0
    errs = errors("square", "dirichlet", "square", "fo-ssph", reference)
    order, rms = orders(errs, SQUARE_SPACINGS)
    assert min(order) >= 1.2, (order, rms.tolist())


DISC = [pytest.param("fo-ssph", "square", "convective"), pytest.param("fo-ssph", "square", "heated"),
        pytest.param("fo-ssph", "hexagonal", "insulated"), pytest.param("fo-ssph+fitted", "square", "heated"),
        pytest.param("fo-ssph+fitted", "hexagonal", "convective"), pytest.param("positive", "square", "convective"),
        pytest.param("positive", "hexagonal", "insulated"),
        # the fourth-order scheme keeps its order at a smooth flux wall: 4.34/4.49
        pytest.param("fourth-order", "square", "convective")]


@pytest.mark.parametrize("scheme, lattice, condition", DISC)
def test_disc_hole_flux_walls_converge_at_second_order(scheme, lattice, condition, reference):
    errs = errors("disc", condition, lattice, scheme, reference)
    order, rms = orders(errs, DISC_SPACINGS)
    assert min(order) >= 1.8, (order, rms.tolist())


def test_fitted_rows_reproduce_linear_fields_and_equal_fo_ssph_on_symmetric_neighbourhoods():
    p = shapes.generate(square_hole_domain(), 1 / 20, lattice="hexagonal", smoothing=1.1)
    bs = BoundarySet(p, walls("convective"))
    fitted = bs.flux_particles
    assert fitted.size and np.all(np.diff(fitted) > 0) and not np.any(bs.dirichlet_mask[fitted])
    plain = fs.gradient_operator(p, "fo-ssph")
    fit = fs.gradient_operator(p, "fo-ssph", fitted=fitted)
    ref = fs.gradient_operator(p, "fo-ssph", fitted=fitted, compiled=False)
    assert abs(fit.matrix() - ref.matrix()).max() < 1e-9
    f = 0.3 + 1.7 * p.x[:, 0] - 0.6 * p.x[:, 1]
    assert np.abs(fit.apply(f) - [1.7, -0.6]).max() < 1e-9
    other = np.setdiff1d(np.arange(p.n), fitted)
    assert abs(fit.matrix()[other] - plain.matrix()[other]).max() == 0.0
    assert abs(fit.matrix()[fitted] - plain.matrix()[fitted]).max() > 1.0   # walls: a different row
    # a full, symmetric neighbourhood (an interior particle) gives FO-SSPH's row
    i = int(np.argmin(np.linalg.norm(p.x - [0.15, 0.5], axis=1)))
    one = fs.gradient_operator(p, "fo-ssph", fitted=[i])
    assert abs(one.matrix()[[i, p.n + i]] - plain.matrix()[[i, p.n + i]]).max() < 1e-9
    with pytest.raises(fs.errors.InputError):
        fs.gradient_operator(p, "sph", fitted=fitted)


def test_corner_rows_only_at_re_entrant_flux_corners():
    from fossph.operators.corners import REACH, reentrant_flux_corners

    # flat walls and convex corners (the paper's plate, its insulated and convective walls), a
    # smooth hole, a hole held at T = 0, the box: no direct rows, the model is the scheme's own
    flat = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(2.0, 0.0), "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0)}
    assert fs.HeatModel(fs.rectangle(21), fs.Material(k=1.0), flat, scheme="fo-ssph").corner is None
    assert fs.HeatModel(fs.box(7), fs.Material(k=1.0), {w: fs.Flux(0.0) for w in fs.box(7).walls},
                        scheme="fo-ssph").corner is None
    for d, lattice in ((0.1, "square"), (0.05, "hexagonal")):
        p = shapes.generate(disc_hole_domain(), d, lattice=lattice, smoothing=1.1)
        assert fs.HeatModel(p, fs.Material(k=1.0), walls("convective"), scheme="fo-ssph").corner is None
    p = shapes.generate(square_hole_domain(), 1 / 20, smoothing=1.1)
    assert fs.HeatModel(p, fs.Material(k=1.0), walls("dirichlet"), scheme="fo-ssph").corner is None
    # the square hole: the corner particle and its two wall neighbours at each of the 4 corners
    bs = BoundarySet(p, walls("insulated"))
    marked = reentrant_flux_corners(p, bs)
    dist = np.min(np.linalg.norm(p.x[marked][:, None] - CORNERS[None], axis=2), axis=1)
    assert marked.size == 12 and np.all(dist < 1.01 / 20), p.x[marked]
    model = fs.HeatModel(p, fs.Material(k=1.0), walls("insulated"), scheme="fo-ssph")
    rows = model.corner.rows
    near = np.min(np.linalg.norm(p.x[:, None] - CORNERS[None], axis=2), axis=1)
    assert np.all(near[rows] <= (REACH + 1.01) / 20) and not np.isin(rows, bs.dirichlet).any()
    assert np.isin(np.flatnonzero(near <= (REACH - 0.01) / 20), rows).all()


def test_corner_rows_agree_in_the_rate_the_composed_matrix_and_the_jacobian():
    p = shapes.generate(square_hole_domain(), 1 / 20, lattice="hexagonal", smoothing=1.1)
    rng = np.random.default_rng(1)
    T = rng.standard_normal(p.n)
    model = fs.HeatModel(p, fs.Material(k=1.0), walls("heated"), scheme="fo-ssph")
    assert model.corner is not None
    assert np.abs(model.linear_rate(0.03, T) - model.generic_rate(0.03, T)).max() < 1e-10
    assert abs(model.jacobian(0.03, T) - model.linear).max() < 1e-10
    ins = fs.HeatModel(p, fs.Material(k=1.0), walls("insulated"), scheme="fo-ssph")   # k -> 2 k doubles the spectrum
    lam1, lam2 = ins.jacobian_radius(np.ones(2)), ins.jacobian_radius(2 * np.ones(2))
    assert abs(lam2 - 2 * lam1) < 1e-6 * abs(lam1)
    nonlinear = fs.HeatModel(p, fs.Material(k=lambda T: 1 + 0.5 * T), walls("convective"), scheme="fo-ssph")
    T = 0.5 + 0.2 * T
    J = nonlinear.jacobian(0.02, T).toarray()
    cols = nonlinear.corner.rows[::7]
    fd = np.column_stack([(nonlinear.generic_rate(0.02, T + 1e-6 * e) - nonlinear.generic_rate(0.02, T - 1e-6 * e))
                          / 2e-6 for e in np.eye(p.n)[cols]])
    assert np.abs(J[:, cols] - fd).max() < 1e-5 * np.abs(fd).max()
