"""Comparison schemes (fossph.operators.corrected, .laplacian): each reproduces exactly the fields it claims to."""

import numpy as np
import pytest

import fossph as fs
from fossph.boundary import BoundarySet
from fossph.errors import InputError, ParticleError
from fossph.kernels import get_kernel
from fossph.neighbors import find_pairs
from fossph.operators import laplacian as schemes

GRADIENT_SCHEMES = ("fo-ssph", "cspm", "fpm", "msph")


def particle_sets():
    """Uniform, graded and jittered sets in 1-3 dimensions (h large enough for MSPH's system)."""
    return {
        "1d-graded": fs.interval(17, smoothing=1.6, grading=fs.sine_grading(0.5)),
        "2d-uniform": fs.rectangle(9, smoothing=1.6),
        "2d-jittered": fs.rectangle(9, smoothing=1.6, jitter=0.4, seed=3),
        "2d-graded": fs.rectangle((9, 7), upper=(1.0, 0.6), smoothing=1.6, grading=fs.sine_grading(0.4)),
        "3d-jittered": fs.box(5, smoothing=1.6, jitter=0.3, seed=1),
    }


def linear(x):
    c = np.array([2.0, -3.0, 0.5])[: x.shape[1]]
    return 1.0 + x @ c, np.broadcast_to(c, x.shape)


def quadratic(x):
    """f = 1 + c.x + x^T Q x / 2 with gradient c + Q x and Hessian Q."""
    d = x.shape[1]
    c = np.array([2.0, -3.0, 0.5])[:d]
    Q = np.array([[2.0, -1.0, 0.3], [-1.0, 1.0, 0.7], [0.3, 0.7, -2.0]])[:d, :d]
    f = 1.0 + x @ c + 0.5 * np.einsum("ia,ab,ib->i", x, Q, x)
    return f, c + x @ Q, Q


@pytest.mark.parametrize("name", list(particle_sets()))
@pytest.mark.parametrize("scheme", GRADIENT_SCHEMES)
def test_gradients_reproduce_linear_fields_at_every_particle(name, scheme):
    p = particle_sets()[name]
    f, g = linear(p.x)
    G = fs.gradient_operator(p, scheme)
    assert np.abs(G.apply(f) - g).max() <= 1e-11 * np.abs(g).max()
    assert np.abs(G.apply(np.full(p.n, 7.0))).max() <= 1e-11  # constants: rows sum to zero


@pytest.mark.parametrize("name", list(particle_sets()))
def test_msph_reproduces_quadratic_fields_gradient_and_laplacian(name):
    p = particle_sets()[name]
    f, g, Q = quadratic(p.x)
    G = fs.gradient_operator(p, "msph")
    assert np.abs(G.apply(f) - g).max() <= 1e-9 * np.abs(g).max()
    k = get_kernel("cubic", p.dim)
    lap = schemes.MSPHConduction(p, held(p), None, None, k, pairs=find_pairs(p, k.support))
    kk = np.array([1.0, 2.0, 0.5])[: p.dim]  # anisotropic: sum_a k_a f_,aa
    expected = float(np.sum(kk * np.diag(Q)))
    assert np.abs(lap.matrix(kk) @ f - expected).max() <= 1e-8 * abs(expected)


@pytest.mark.parametrize("scheme", ("fo-ssph", "cspm", "fpm"))
def test_first_order_schemes_are_not_exact_for_quadratics_at_walls(scheme):
    p = particle_sets()["2d-jittered"]
    f, g, _ = quadratic(p.x)
    err = np.abs(fs.gradient_operator(p, scheme).apply(f) - g).max(axis=1)
    assert err[p.boundary_mask()].max() > 1e-3  # exactness is claimed for linear fields only


def test_msph_conduction_nonlinear_conductivity_is_exact_for_quadratics():
    # div((1 + T) grad T) = (1 + T) T'' + T'^2 with T quadratic: every factor is reproduced exactly
    p = fs.interval(21, smoothing=1.6, grading=fs.sine_grading(0.3))
    x = p.x[:, 0]
    T = 0.5 + x - 0.8 * x**2
    k = get_kernel("cubic", 1)
    lap = schemes.MSPHConduction(p, held(p), None, None, k, pairs=find_pairs(p, k.support))
    expected = (1 + T) * (-1.6) + (1 - 1.6 * x) ** 2
    assert np.abs(lap.apply(T, (1 + T)[:, None]) - expected).max() <= 1e-9


def held(p):
    """The walls of ``p`` held at T = 0 (compiled)."""
    return BoundarySet(p, {w: fs.Dirichlet(0.0) for w in p.walls})


def brookshaw(p, free=None):
    k = get_kernel("cubic", p.dim)
    return schemes.BrookshawConduction(p, held(p), None, free, k, pairs=find_pairs(p, k.support))


def test_brookshaw_constants_conservation_and_harmonic_mean():
    p = fs.rectangle(11, smoothing=1.1, jitter=0.3, seed=2)
    op = brookshaw(p)
    rng = np.random.default_rng(0)
    T = rng.standard_normal(p.n)
    kvar = rng.uniform(0.5, 3.0, p.n)
    assert np.abs(op.apply(np.full(p.n, 3.0), kvar[:, None])).max() <= 1e-10
    # the pair flux is antisymmetric: total heat sum_i V_i C_i is conserved exactly
    total = np.sum(p.volume * op.apply(T, kvar[:, None]))
    assert abs(total) <= 1e-10 * np.sum(p.volume * np.abs(op.apply(T, kvar[:, None])))
    # constant k: the matrix and the pairwise form agree; 4 k k / (k + k) = 2 k
    assert np.allclose(op.matrix(2.5) @ T, op.apply(T, np.full((p.n, 2), 2.5)), rtol=1e-12, atol=1e-9)
    # two particles: the pair conductivity is 4 k_i k_j / (k_i + k_j)
    two = fs.Particles(x=np.array([[0.0], [0.1]]), volume=0.1, spacing=0.1, h=0.1)
    op2 = brookshaw(two)
    c = op2.apply(np.array([1.0, 0.0]), np.array([[1.0], [3.0]]))
    c_ref = op2.apply(np.array([1.0, 0.0]), np.array([[1.5], [1.5]]))  # 2 * 1.5 = 4 * 1 * 3 / 4
    assert np.allclose(c, c_ref, rtol=1e-14)


def test_brookshaw_on_a_uniform_lattice_is_the_three_point_laplacian_divided_by_one_plus_eta_squared():
    d = 0.05
    p = fs.interval(21, smoothing=1.0)
    x = p.x[:, 0]
    lap = brookshaw(p).matrix(1.0) @ (x**2)
    # nearest neighbours only (r = h): 2 V_j r W'(r) / (r^2 + eta^2) = -1 / (d^2 (1 + eta^2 / d^2))
    assert np.allclose(lap[1:-1], 2.0 / (1.0 + schemes.ETA**2), rtol=1e-12)
    # on any field the interior rows are (T_{i-1} - 2 T_i + T_{i+1}) / (d^2 (1 + eta^2)), computed here directly
    T = np.random.default_rng(3).standard_normal(p.n)
    three_point = (T[:-2] - 2 * T[1:-1] + T[2:]) / (d**2 * (1.0 + schemes.ETA**2))
    np.testing.assert_allclose((brookshaw(p).matrix(1.0) @ T)[1:-1], three_point, rtol=1e-10, atol=1e-9)


def test_direct_schemes_refuse_flux_walls_and_brookshaw_anisotropy():
    p = fs.rectangle(9, smoothing=1.1)
    bcs = {w: fs.Dirichlet(0.0) for w in ("xmin", "xmax", "ymin")} | {"ymax": fs.Flux(0.0)}
    for name in ("msph", "brookshaw"):
        with pytest.raises(InputError, match=f"scheme '{name}' .* Dirichlet walls only"):
            fs.HeatModel(p, fs.Material(k=1.0), bcs, scheme=name)
    walls = {w: fs.Dirichlet(0.0) for w in ("xmin", "xmax", "ymin", "ymax")}
    with pytest.raises(InputError, match="isotropic"):
        fs.HeatModel(p, fs.Material(k=[1.0, 2.0]), walls, scheme="brookshaw")


def test_msph_singular_system_is_reported_but_dirichlet_particles_are_not_needed():
    p = fs.interval(11, smoothing=1.0)  # h = d: a wall particle sees one neighbour, MSPH needs two
    with pytest.raises(ParticleError, match=r"particle 0 at \(0\) has 1 neighbours .*needs at least 2"):
        fs.gradient_operator(p, "msph")
    model = fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                         scheme="msph")
    x = p.x[:, 0]
    lap = model.conduction.matrix(1.0) @ (x**2)
    assert np.allclose(lap[1:-1], 2.0, rtol=1e-10) and lap[0] == lap[-1] == 0.0


@pytest.mark.parametrize("scheme", ("cspm", "fpm", "msph", "brookshaw"))
def test_model_rate_paths_agree(scheme):
    # the pre-composed linear operator and the generic (nonlinear-path) rate give the same dT/dt
    p = fs.rectangle(11, smoothing=1.3, jitter=0.2, seed=4)
    walls = {w: fs.Dirichlet(v) for w, v in zip(("xmin", "xmax", "ymin", "ymax"), (0.0, 1.0, 0.5, 2.0))}
    model = fs.HeatModel(p, fs.Material(k=2.0, rho=1.5, cp=2.0), walls, scheme=scheme)
    T = model.initial(lambda x: np.sin(3 * x[:, 0]) * np.cos(2 * x[:, 1]))
    assert model.linear is not None
    assert np.allclose(model.rate(0.0, T), model.generic_rate(0.0, T), rtol=1e-10, atol=1e-8)


@pytest.mark.parametrize("scheme", ("cspm", "fpm", "msph"))
def test_case1_second_order_for_corrected_schemes(scheme):
    from fossph.reference.norms import observed_order

    sizes = (21, 41, 81)
    errs = []
    for n in sizes:
        case = fs.cases.linear_1d(n, scheme=scheme, grading=fs.sine_grading(0.5), dt=None, times=(0.1,))
        res = case.run()
        errs.append(fs.exact.relative_l2(res.at(0.1), case.exact(case.model.particles.x, 0.1)))
    assert observed_order([1 / (n - 1) for n in sizes], errs) >= 1.8, errs


@pytest.mark.parametrize("scheme", ("msph", "brookshaw"))
def test_direct_schemes_nonlinear_conductivity_reach_the_kirchhoff_steady_state(scheme):
    case = fs.cases.nonlinear_1d(-2.0, 3.0, n=41, scheme=scheme, smoothing=1.0, times=(1.2,))
    res = case.run()
    x = case.model.particles.x[:, 0]
    steady = fs.exact.kirchhoff_steady_1d(x, 1.0, -2.0, 3.0)
    assert np.abs(res.at(1.2) - steady).max() <= 5e-4  # measured 1.1e-4 (msph), 2.1e-4 (brookshaw)


def test_scheme_registry_lists_every_scheme():
    from fossph.operators import SCHEMES, scheme_names

    assert set(SCHEMES) == {"fo-ssph", "sph", "cspm", "fpm", "msph"}
    assert set(scheme_names()) == set(SCHEMES) | {"brookshaw", "positive", "fourth-order", "efg"}
    with pytest.raises(InputError, match="unknown scheme 'kgc'"):
        fs.HeatModel(fs.interval(5), fs.Material(), {"xmin": fs.Dirichlet(0), "xmax": fs.Dirichlet(0)}, scheme="kgc")
