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
hole corner shrinking with d. Cases that miss a bound are strict xfails carrying the measured
numbers; docs/method.md ("Flux walls at re-entrant corners") explains why: the two-pass
schemes' odd-even modes are excited by the corner and flux walls do not absorb them.
``"fo-ssph+fitted"`` is FO-SSPH with the opt-in intercept-fitted gradient rows on the flux-wall
particles (``gradient_operator(..., fitted=BoundarySet.flux_particles)``), patched into the model.
"""

import functools

import numpy as np
import pytest

import fossph as fs
import fossph.model
from fossph.analysis import observed_order
from fossph.boundary import BoundarySet

pytest.importorskip("shapely")
skfem = pytest.importorskip("skfem")
from fossph import shapes  # noqa: E402
from test_shapes_fem import fem_reference, plate_mesh, probe, ramp  # noqa: E402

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
        mp.setattr(fossph.model, "gradient_operator", functools.partial(fs.gradient_operator, fitted=fitted))
        return fs.HeatModel(p, fs.Material(k=1.0), walls(condition))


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


# Measured with this file (RMS at t = 0.05 / 0.2, d = 1/20 -> 1/40; orders in brackets). The
# two-pass schemes excite their odd-even modes at the re-entrant flux corners (docs/method.md).
REENTRANT = [
    pytest.param("fo-ssph", "square", "convective",
                 marks=_xfail("3.7e-3/1.1e-2 -> 2.1e-3/4.5e-3 (0.84/1.25); near-corner max 0.014 -> 0.022 at t = 0.05")),
    pytest.param("fo-ssph", "square", "insulated", marks=_xfail("7.7e-3/2.2e-2 -> 4.5e-3/1.4e-2 (0.79/0.70)")),
    # meets the bounds between these spacings (1.55/1.24), not between 1/40 and 1/80 (1.17/1.06)
    pytest.param("fo-ssph", "square", "heated"),
    pytest.param("fo-ssph", "hexagonal", "convective", marks=_xfail("3.8e-3/1.3e-2 -> 2.7e-3/9.0e-3 (0.49/0.48)")),
    pytest.param("fo-ssph", "hexagonal", "insulated", marks=_xfail("8.2e-3/3.4e-2 -> 5.6e-3/2.8e-2 (0.54/0.24)")),
    pytest.param("cspm", "square", "convective", marks=_xfail("3.9e-3/1.1e-2 -> 2.2e-3/4.8e-3 (0.81/1.22)")),
    # FPM (function and gradient from one system at the wall) meets the order (1.51/1.66) but
    # its largest error near a corner grows at t = 0.05 (0.0090 -> 0.0116)
    pytest.param("fpm", "square", "convective", marks=_xfail("near-corner max 0.0090 -> 0.0116 at t = 0.05")),
    pytest.param("sph", "square", "convective",
                 marks=_xfail("5.4e-2/3.6e-2 -> 2.8e-2/2.1e-2 (0.94/0.83): SPH is first order at any wall")),
    # intercept-fitted rows on the flux-wall particles (opt-in): 1/40 -> 1/80 in docs/method.md
    pytest.param("fo-ssph+fitted", "square", "convective",
                 marks=_xfail("order 1.48/1.65 but near-corner max 0.0098 -> 0.0118 at t = 0.05")),
    pytest.param("fo-ssph+fitted", "square", "insulated"),
    pytest.param("fo-ssph+fitted", "square", "heated"),
    pytest.param("fo-ssph+fitted", "hexagonal", "convective",
                 marks=_xfail("2.8e-3/1.6e-2 -> 1.3e-3/7.3e-3 (1.15/1.13); near-corner max 0.015 -> 0.016 at t = 0.05")),
    pytest.param("fo-ssph+fitted", "hexagonal", "insulated"),
    pytest.param("positive", "square", "convective"),
    pytest.param("positive", "square", "insulated"),
    pytest.param("positive", "square", "heated"),
    pytest.param("positive", "hexagonal", "convective"),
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
        pytest.param("positive", "hexagonal", "insulated")]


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
