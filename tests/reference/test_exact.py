"""Independent checks of the exact/reference solutions in :mod:`fossph.reference.exact`.

Each solution is checked against what defines it (PDE residual by finite
differences, boundary and initial data, steady limits), never against itself.
"""

import numpy as np
import pytest
from scipy import integrate

from fossph import exact
from fossph.reference.exact import (
    convective_1d,
    cube_mode,
    kirchhoff_steady_1d,
    linear_1d,
    plate,
    plate_nterms,
    plate_steady,
    relative_l2,
    robin_eigenvalues,
    sine_mode,
)

PI = np.pi
H_X = 1e-3   # space step of the finite-difference checks
H_T = 1e-5   # time step of the finite-difference checks


def _interior_grid(k=9, lo=0.1, hi=0.9):
    g = np.linspace(lo, hi, k)
    xs, ys = np.meshgrid(g, g)
    return xs.ravel(), ys.ravel()


# ----------------------------------------------------------------------------- linear_1d
@pytest.mark.parametrize("t", [0.01, 0.05, 0.2])
def test_linear_1d_pde_residual(t):
    x = np.linspace(0.05, 0.95, 19)
    tt = (linear_1d(x, t + H_T) - linear_1d(x, t - H_T)) / (2 * H_T)
    txx = (linear_1d(x + H_X, t) - 2 * linear_1d(x, t) + linear_1d(x - H_X, t)) / H_X**2
    # FD truncation ~ H_X^2/12 |T_xxxx| <= 3e-4 here, while |T_t| is O(1..20)
    assert np.max(np.abs(tt - txx)) < 1e-3
    assert np.max(np.abs(tt)) > 0.5  # the check is not vacuous


def test_linear_1d_boundary_and_initial_values():
    t = np.array([1e-3, 0.01, 0.1, 1.0])
    np.testing.assert_allclose(linear_1d(np.zeros(4), t), 0.0, atol=1e-14)
    np.testing.assert_allclose(linear_1d(np.ones(4), t), 1.0, atol=1e-12)
    x = np.linspace(0, 1, 11)
    t0 = linear_1d(x, 0.0)
    np.testing.assert_array_equal(t0[:-1], 0.0)
    assert t0[-1] == 1.0
    # shortly after t = 0 the interior far from x = 1 is still ~0 (erfc tail)
    assert abs(linear_1d(np.array([0.5]), 1e-3, nterms=400)[0]) < 1e-12
    # continuity in t: an early time with enough terms is close to the data
    assert np.max(np.abs(linear_1d(np.linspace(0, 0.8, 9), 1e-4, nterms=2000))) < 1e-10


def test_linear_1d_steady_limit_and_broadcast():
    x = np.linspace(0, 1, 21)
    np.testing.assert_allclose(linear_1d(x, 5.0), x, atol=1e-14)
    out = linear_1d(x[:, None], np.array([0.01, 0.1])[None, :])
    assert out.shape == (21, 2)
    np.testing.assert_allclose(out[:, 1], linear_1d(x, 0.1))


def test_linear_1d_table1_magnitudes():
    # the paper's Table 1 is |FO-SSPH - exact| at x = 0.5; the exact value itself must be
    # the classical one, e.g. T(0.5, 0.1) via the sine series of x - T.
    val = linear_1d(np.array([0.5]), 0.1)[0]
    j = np.arange(1, 50)
    ref = 0.5 + np.sum(2 * (-1.0) ** j / (j * PI) * np.exp(-(j * PI) ** 2 * 0.1) * np.sin(j * PI / 2))
    assert abs(val - ref) < 1e-14
    assert 0.0 < val < 0.5


def test_linear_1d_rejects_bad_input():
    with pytest.raises(ValueError):
        linear_1d(np.array([0.5]), -1.0)
    with pytest.raises(ValueError):
        linear_1d(np.array([1.5]), 0.1)
    with pytest.raises(ValueError):
        linear_1d(np.array([0.5]), 0.1, nterms=0)


# ----------------------------------------------------------------------------- plate_steady
def test_plate_steady_centre_and_symmetry():
    assert abs(plate_steady(0.5, 0.5) - 200.0) < 1e-9
    # the centre value is (t_top + 3 t_side)/4 by superposition of the four rotations
    assert abs(plate_steady(0.5, 0.5, t_top=1.0, t_side=0.0) - 0.25) < 1e-12
    x, y = _interior_grid()
    np.testing.assert_allclose(plate_steady(x, y), plate_steady(1 - x, y), atol=1e-10)


def test_plate_steady_laplacian_vanishes():
    x, y = _interior_grid()
    s = plate_steady
    lap = (s(x + H_X, y) + s(x - H_X, y) + s(x, y + H_X) + s(x, y - H_X) - 4 * s(x, y)) / H_X**2
    # values are O(100), second derivatives O(1e3); FD error measured ~0.1
    assert np.max(np.abs(lap)) < 0.5


def test_plate_steady_boundary_values():
    s = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(plate_steady(s, 0.0), 100.0, atol=1e-12)
    np.testing.assert_allclose(plate_steady(0.0, s), 100.0, atol=1e-12)
    np.testing.assert_allclose(plate_steady(1.0, s), 100.0, atol=1e-10)
    np.testing.assert_allclose(plate_steady(s[1:-1], 1.0), 500.0)
    # approaching the top wall the series tends to the wall value
    assert abs(plate_steady(0.5, 0.999) - 500.0) < 2.0
    assert abs(plate_steady(0.5, 0.99) - 500.0) < 15.0


def test_plate_steady_no_overflow_many_terms():
    # would overflow with a naive sinh(n pi y)/sinh(n pi) (RuntimeWarning -> error)
    v = plate_steady(np.array([0.3, 0.5]), np.array([0.9999, 0.5]), nterms=200001)
    assert np.all(np.isfinite(v))


# ----------------------------------------------------------------------------- plate coefficients
@pytest.mark.parametrize("m,n", [(1, 1), (1, 2), (3, 1), (3, 4), (5, 7), (7, 2), (2, 3)])
def test_sinh_part_of_the_plate_coefficients_by_quadrature(m, n):
    # with T_side = T_init = 0, T_top = 1 only the sinh part of b_mn remains:
    # b_mn = 4 int int -(4 / (m pi)) sin(m pi x)^2 R_m(y) sin(n pi y) = -(8 / (m pi)) int R_m(y) sin(n pi y) dy
    # for odd m (x-modes of even m do not appear in the top wall's series), R_m = sinh(m pi y) / sinh(m pi)
    f = lambda y: np.sinh(m * PI * y) / np.sinh(m * PI) * np.sin(n * PI * y)
    num, _ = integrate.quad(f, 0.0, 1.0, epsabs=1e-14, epsrel=1e-13, limit=200)
    expected = -8.0 / (m * PI) * num if m % 2 else 0.0
    b = exact._plate_coefficients([m], [n], t_top=1.0, t_side=0.0, t_init=0.0)[0, 0]
    assert abs(b - expected) < 1e-12
    # and fossph's overflow-free sinh ratio is the ratio itself
    y = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(exact._sinh_ratio(np.float64(m), y), np.sinh(m * PI * y) / np.sinh(m * PI),
                               rtol=1e-13, atol=1e-300)


@pytest.mark.parametrize("m,n", [(1, 1), (3, 5), (2, 1)])
def test_constant_coefficient_by_quadrature(m, n):
    c = 7.0
    num, _ = integrate.dblquad(lambda y, x: 4 * c * np.sin(m * PI * x) * np.sin(n * PI * y),
                               0.0, 1.0, 0.0, 1.0, epsabs=1e-12)
    b = exact._plate_coefficients([m], [n], t_top=0.0, t_side=0.0, t_init=c)[0, 0]
    assert abs(num - b) < 1e-9


def test_plate_coefficients_project_the_steady_field():
    # 2D Gauss-Legendre projection of (t_init - S) onto sin(m pi x) sin(n pi y)
    g, w = np.polynomial.legendre.leggauss(160)
    g, w = (g + 1) / 2, w / 2
    X, Y = np.meshgrid(g, g, indexing="ij")
    W = np.outer(w, w)
    f = 30.0 - plate_steady(X, Y, nterms=4001)  # truncation near y = 1 costs ~5e-9 here
    for m, n in [(1, 1), (1, 2), (3, 1), (3, 4), (5, 5), (2, 3)]:
        num = 4 * np.sum(W * f * np.sin(m * PI * X) * np.sin(n * PI * Y))
        ana = exact._plate_coefficients([m], [n], 500.0, 100.0, 30.0)[0, 0]
        assert abs(num - ana) < 1e-7, (m, n, num, ana)


# ----------------------------------------------------------------------------- plate (transient)
@pytest.mark.parametrize("t,diff,t_init", [(0.01, 1.0, 0.0), (0.05, 1.0, 0.0), (0.2, 1.0, 0.0),
                                          (0.05, 0.5, 50.0)])
def test_plate_pde_residual(t, diff, t_init):
    x, y = _interior_grid()
    p = lambda x, y, t: plate(x, y, t, t_init=t_init, diffusivity=diff)
    tt = (p(x, y, t + H_T) - p(x, y, t - H_T)) / (2 * H_T)
    lap = (p(x + H_X, y, t) + p(x - H_X, y, t) + p(x, y + H_X, t) + p(x, y - H_X, t)
           - 4 * p(x, y, t)) / H_X**2
    scale = np.max(np.abs(tt))
    assert scale > 10.0
    # measured FD error ~0.1-0.2 against |T_t| up to ~1e4
    assert np.max(np.abs(tt - diff * lap)) < 1.0


def test_plate_initial_and_boundary_values():
    x, y = _interior_grid(k=5, lo=0.25, hi=0.75)
    # at t = 0 exactly: initial data inside, wall values on the walls
    np.testing.assert_array_equal(plate(x, y, 0.0, t_init=20.0), 20.0)
    assert plate(0.5, 1.0, 0.0) == 500.0 and plate(0.0, 0.5, 0.0) == 100.0
    # shortly after: the interior far from the walls has not yet felt them
    # (this checks all double-sine coefficients together: the series rebuilds t_init - S)
    np.testing.assert_allclose(plate(x, y, 1e-4, t_init=20.0), 20.0, atol=1e-8)
    # walls hold their values at all t > 0
    s = np.linspace(0.05, 0.95, 19)
    for t in (1e-3, 0.05, 0.5):
        np.testing.assert_allclose(plate(s, 0.0, t), 100.0, atol=1e-9)
        np.testing.assert_allclose(plate(0.0, s, t), 100.0, atol=1e-9)
        np.testing.assert_allclose(plate(1.0, s, t), 100.0, atol=1e-9)
        np.testing.assert_allclose(plate(s, 1.0, t), 500.0, atol=1e-9)


def test_plate_steady_limit():
    x, y = _interior_grid()
    np.testing.assert_allclose(plate(x, y, 5.0), plate_steady(x, y), atol=1e-10)
    np.testing.assert_allclose(plate(x, y, 50.0, diffusivity=0.1), plate_steady(x, y), atol=1e-10)


@pytest.mark.parametrize("t", [0.001, 0.01, 0.05, 0.1])
def test_plate_centre_converged_in_nterms(t):
    n = plate_nterms(t)
    a = plate(0.5, 0.5, t)
    b = plate(0.5, 0.5, t, nterms=2 * n)
    assert abs(a - b) < 1e-8


def test_plate_centre_against_paper_table2():
    # the paper's Table 2: FO-SSPH / EFG / FEM centre values; the exact solution must lie
    # within the spread of the numerical methods (plus their visible discretisation error)
    paper = {0.001: 0.00, 0.01: 0.358, 0.05: 80.69, 0.1: 154.93, 0.5: 199.96, 1.0: 199.98}
    tol = {0.001: 0.005, 0.01: 0.05, 0.05: 0.2, 0.1: 0.2, 0.5: 0.2, 1.0: 0.35}
    t = np.array(sorted(paper))
    vals = plate(np.full(t.size, 0.5), np.full(t.size, 0.5), t)
    for ti, v in zip(t, vals):
        assert abs(v - paper[ti]) < tol[ti], (ti, v)
    assert np.all(np.diff(vals) > 0)  # the centre heats up monotonically


def test_plate_broadcast_grid():
    g = np.linspace(0, 1, 11)
    X, Y = np.meshgrid(g, g)
    out = plate(X, Y, 0.05)
    assert out.shape == (11, 11)
    np.testing.assert_allclose(out[3], plate(g, g[3], 0.05))


# ----------------------------------------------------------------------------- kirchhoff
PAPER_PAIRS = [(-1.0, 0.3), (1.0, 1.0), (-2.0, 3.0)]


@pytest.mark.parametrize("beta,gamma", PAPER_PAIRS + [(0.0, 0.0), (0.5, 0.0)])
@pytest.mark.parametrize("tl,tr", [(0.0, 1.0), (1.0, 0.2)])
def test_kirchhoff_constant_flux(beta, gamma, tl, tr):
    theta = 1.0
    x = np.linspace(0.0, 1.0, 2001)
    T = kirchhoff_steady_1d(x, theta, beta, gamma, tl, tr)
    assert T[0] == tl and T[-1] == tr
    k = theta + beta * T + gamma * T**2
    flux = k[1:-1] * (T[2:] - T[:-2]) / (x[2:] - x[:-2])
    kpot = lambda s: theta * s + beta * s**2 / 2 + gamma * s**3 / 3
    expected = kpot(tr) - kpot(tl)
    assert np.max(np.abs(flux - expected)) < 1e-5
    # T is monotone between the boundary values
    d = np.diff(T) * np.sign(tr - tl)
    assert np.all(d > 0)


def test_kirchhoff_quadratic_closed_form():
    # gamma = 0: theta T + beta T^2/2 = (theta + beta/2) x  ->  quadratic formula
    theta, beta = 1.0, 1.5
    x = np.linspace(0, 1, 101)
    c = (theta + beta / 2) * x
    ref = (-theta + np.sqrt(theta**2 + 2 * beta * c)) / beta
    np.testing.assert_allclose(kirchhoff_steady_1d(x, theta, beta, 0.0), ref, atol=1e-14)
    # linear conductivity gives the linear profile
    np.testing.assert_allclose(kirchhoff_steady_1d(x, 2.0, 0.0, 0.0, 1.0, 3.0), 1 + 2 * x, atol=1e-14)


def test_kirchhoff_sag_and_bulge():
    # beta < 0 (k falls with T) puts the profile below the straight line; beta > 0 above
    x = np.linspace(0.1, 0.9, 9)
    assert np.all(kirchhoff_steady_1d(x, 1.0, -1.0, 0.3) < x)
    assert np.all(kirchhoff_steady_1d(x, 1.0, 1.0, 1.0) > x)


def test_kirchhoff_many_points():
    # (its speed, 10 000 points well under 0.5 s, is timed in benchmarks/bench_limits.py)
    x = np.random.default_rng(0).random(10_000)
    T = kirchhoff_steady_1d(x, 1.0, -2.0, 3.0)
    kpot = T + (-2.0) * T**2 / 2 + 3.0 * T**3 / 3
    np.testing.assert_allclose(kpot, (1.0 - 1.0 + 1.0) * x, atol=1e-13)


def test_kirchhoff_rejects_nonpositive_conductivity():
    with pytest.raises(ValueError):
        kirchhoff_steady_1d(np.linspace(0, 1, 5), 1.0, -3.0, 0.0)   # k(1) = -2
    with pytest.raises(ValueError):
        # positive at both ends (k(0)=1, k(1)=0.5) but negative at the vertex T = 4/7
        kirchhoff_steady_1d(np.linspace(0, 1, 5), 1.0, -4.0, 3.5)
    with pytest.raises(ValueError):
        kirchhoff_steady_1d(np.linspace(0, 1, 5), 1.0, -1.0, 0.0)   # k(1) = 0


# ----------------------------------------------------------------------------- Robin
@pytest.mark.parametrize("H", [0.01, 0.5, 1.0, 5.0, 100.0])
def test_robin_eigenvalues(H):
    mu = robin_eigenvalues(H, 30)
    assert mu.shape == (30,)
    n = np.arange(1, 31)
    assert np.all(mu > (n - 0.5) * PI) and np.all(mu < n * PI)
    assert np.all(np.diff(mu) > 0)
    resid = mu * np.cos(mu) + H * np.sin(mu)
    assert np.max(np.abs(resid)) < 1e-12 * np.max(mu)


def test_robin_eigenvalues_known_values():
    # tan(mu) = -mu (H = 1): mu_1 = 2.028757838110434
    assert abs(robin_eigenvalues(1.0, 1)[0] - 2.028757838110434) < 1e-12
    # H -> infinity: Dirichlet roots n pi; H -> 0: Neumann roots (n - 1/2) pi
    np.testing.assert_allclose(robin_eigenvalues(1e8, 3), PI * np.arange(1, 4), rtol=1e-7)
    np.testing.assert_allclose(robin_eigenvalues(1e-8, 3), PI * (np.arange(1, 4) - 0.5), rtol=1e-7)
    with pytest.raises(ValueError):
        robin_eigenvalues(0.0, 3)
    with pytest.raises(ValueError):
        robin_eigenvalues(-1.0, 3)


AMPS = (1.0, -0.5, 0.25)


@pytest.mark.parametrize("t", [0.01, 0.1])
def test_convective_1d_pde_residual(t):
    H, tinf = 2.0, 3.0
    x = np.linspace(0.05, 0.95, 19)
    f = lambda x, t: convective_1d(x, t, H, tinf, AMPS)
    tt = (f(x, t + H_T) - f(x, t - H_T)) / (2 * H_T)
    txx = (f(x + H_X, t) - 2 * f(x, t) + f(x - H_X, t)) / H_X**2
    assert np.max(np.abs(tt)) > 1.0
    assert np.max(np.abs(tt - txx)) < 1e-3


@pytest.mark.parametrize("t", [0.0, 0.01, 0.3])
def test_convective_1d_boundary_conditions(t):
    H, tinf = 2.0, 3.0
    f = lambda x: convective_1d(np.asarray(x, dtype=float), t, H, tinf, AMPS)
    assert abs(f(0.0)) < 1e-15
    h = 1e-4
    # second-order one-sided derivative at x = 1
    tx = (3 * f(1.0) - 4 * f(1.0 - h) + f(1.0 - 2 * h)) / (2 * h)
    assert abs(-tx - H * (f(1.0) - tinf)) < 1e-6


def test_convective_1d_initial_data_and_steady_limit():
    H, tinf = 0.7, -2.0
    x = np.linspace(0, 1, 21)
    mu = robin_eigenvalues(H, 3)
    steady = H * tinf * x / (1 + H)
    init = steady + sum(a * np.sin(m * x) for a, m in zip(AMPS, mu))
    np.testing.assert_allclose(convective_1d(x, 0.0, H, tinf, AMPS), init, atol=1e-15)
    np.testing.assert_allclose(convective_1d(x, 50.0, H, tinf, AMPS), steady, atol=1e-14)
    np.testing.assert_allclose(convective_1d(x, 0.2, H, tinf, ()), steady, atol=1e-15)


# ----------------------------------------------------------------------------- sine modes
def test_cube_mode_pde_residual_and_faces():
    rng = np.random.default_rng(1)
    p = 0.1 + 0.8 * rng.random((20, 3))
    t, D = 0.02, 0.7
    f = lambda p, t: cube_mode(p, t, diffusivity=D)
    tt = (f(p, t + H_T) - f(p, t - H_T)) / (2 * H_T)
    lap = -6 * f(p, t)
    for a in range(3):
        e = np.zeros(3)
        e[a] = H_X
        lap = lap + f(p + e, t) + f(p - e, t)
    lap /= H_X**2
    assert np.max(np.abs(tt)) > 1.0
    assert np.max(np.abs(tt - D * lap)) < 1e-4
    # zero on faces, unit amplitude at the centre at t = 0
    face = rng.random((10, 3))
    face[:, 0] = 0.0
    assert np.max(np.abs(cube_mode(face, 0.1))) < 1e-15
    face[:, 0] = 1.0
    assert np.max(np.abs(cube_mode(face, 0.1))) < 1e-15
    assert abs(cube_mode([[0.5, 0.5, 0.5]], 0.0)[0] - 1.0) < 1e-15
    np.testing.assert_allclose(cube_mode(p, t), sine_mode(p, t))


@pytest.mark.parametrize("dim,wav", [(1, None), (2, (2, 3)), (3, (1, 2, 1))])
def test_sine_mode_pde_residual(dim, wav):
    rng = np.random.default_rng(dim)
    p = 0.1 + 0.8 * rng.random((15, dim))
    t, D = 0.005, 1.3
    f = lambda p, t: sine_mode(p, t, diffusivity=D, wavenumbers=wav)
    tt = (f(p, t + H_T) - f(p, t - H_T)) / (2 * H_T)
    lap = -2 * dim * f(p, t)
    for a in range(dim):
        e = np.zeros(dim)
        e[a] = H_X
        lap = lap + f(p + e, t) + f(p - e, t)
    lap /= H_X**2
    assert np.max(np.abs(tt - D * lap)) < 1e-3 * max(1.0, np.max(np.abs(tt)))
    assert np.max(np.abs(tt)) > 1.0


def test_sine_mode_input_checks():
    with pytest.raises(ValueError):
        sine_mode(np.full((3, 2), 0.5), 0.1, wavenumbers=(1, 2, 3))
    with pytest.raises(ValueError):
        cube_mode(np.full((3, 2), 0.5), 0.1)
    with pytest.raises(ValueError):
        sine_mode(np.full((3, 2), 0.5), -0.1)


# ----------------------------------------------------------------------------- relative_l2
def test_relative_l2():
    b = np.array([3.0, 4.0])
    assert relative_l2(b, b) == 0.0
    assert abs(relative_l2(np.array([3.0, 4.5]), b) - 0.1) < 1e-15
    assert abs(relative_l2(np.zeros(2), b) - 1.0) < 1e-15
    with pytest.raises(ValueError):
        relative_l2(np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError):
        relative_l2(np.zeros(3), b)
