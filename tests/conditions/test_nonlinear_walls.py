"""A wall condition nonlinear in T (:class:`fossph.VariableConvection`, ``h(T) = h0 + h1 T``) in
every scheme: its linearisation against finite differences, the 1D steady state against the
closed form (explicit, implicit and Newton steady solves), Newton's quadratic convergence, and the
models' Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import fossph as fs
from fossph.boundary import BoundarySet
from fossph.stepping import steady_state
from fossph.stepping.implicit import implicit_problem

T0, H0, H1, TINF, K = 1.0, 2.0, 0.5, 3.0, 1.5


def wall_temperature() -> float:
    """The steady wall temperature of T(0) = T0, ``-k T'(1) = (h0 + h1 Tw)(Tw - T_inf)`` on [0, 1]:
    T is linear, ``T' = Tw - T0``, so Tw solves ``h1 Tw^2 + (h0 - h1 T_inf + k) Tw - (h0 T_inf + k T0) = 0``."""
    a, b, c = H1, H0 - H1 * TINF + K, -(H0 * TINF + K * T0)
    return (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)


def model_1d(scheme: str, n: int = 11) -> fs.HeatModel:
    p = fs.interval(n)
    return fs.HeatModel(p, fs.Material(k=K), {"xmin": fs.Dirichlet(T0), "xmax": fs.VariableConvection(H0, H1, TINF)},
                        scheme=scheme)


def exact_1d(model) -> np.ndarray:
    return T0 + (wall_temperature() - T0) * model.particles.x[:, 0]


def test_closed_form_solves_the_wall_equation():
    Tw = wall_temperature()
    assert abs(-K * (Tw - T0) - (H0 + H1 * Tw) * (Tw - TINF)) < 1e-12
    assert T0 < Tw < TINF


def test_linearisation_equals_the_finite_difference_derivative():
    cond = fs.VariableConvection(H0, H1, TINF)
    x = np.zeros((5, 1))
    T = np.array([-1.0, 0.0, 0.7, 2.5, 10.0])
    g, dg = cond.flux(x, 0.0, T)
    assert np.allclose(g, (H0 + H1 * T) * (T - TINF), rtol=1e-15)
    eps = 1e-6
    fd = (cond.flux(x, 0.0, T + eps)[0] - cond.flux(x, 0.0, T - eps)[0]) / (2 * eps)
    assert np.abs(dg - fd).max() <= 1e-8 * np.abs(fd).max()
    alpha, beta = cond.coefficients(x, 0.0, T)
    assert np.allclose(alpha + beta * T, g, rtol=1e-14) and np.array_equal(beta, dg)
    # BoundarySet: the linearisation at a field, per wall entry, equals g there
    m = model_1d("fo-ssph")
    Tf = np.linspace(0.0, 4.0, m.n)
    a, b = m.boundaries.entry_coefficients(0.0, Tf)
    g_wall, dg_wall = cond.flux(x[:1], 0.0, Tf[-1:])
    assert np.allclose(a + b * Tf[-1], g_wall) and np.allclose(b, dg_wall)
    # without a field: the largest slope over the span (dg/dT linear in T: at an end)
    m.boundaries.linearise_over(1.0, 3.0)
    _, b_frozen = m.boundaries.entry_coefficients(0.0)
    assert np.allclose(b_frozen, H0 + H1 * (2 * 3.0 - TINF))
    assert m.boundaries.nonlinear and m.linear is None  # no pre-composed linear rate


def test_affine_conditions_ignore_the_field():
    p = fs.rectangle(6)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(2.0, 0.5), "ymin": fs.Flux(0.3), "ymax": fs.Robin(0.7)}
    b = BoundarySet(p, walls)
    assert not b.nonlinear
    a0, b0 = b.entry_coefficients(0.0)
    a1, b1 = b.entry_coefficients(0.0, np.random.default_rng(0).uniform(-5, 5, p.n))
    assert np.array_equal(a0, a1) and np.array_equal(b0, b1)


@pytest.mark.parametrize("scheme", ["fo-ssph", "positive", "fourth-order"])
def test_steady_state_matches_the_closed_form(scheme):
    model = model_1d(scheme)
    ex = exact_1d(model)
    # Newton on the steady equations
    assert np.abs(steady_state(model) - ex).max() < 1e-10
    # explicit and implicit runs reach the same steady state (the schemes are exact on linear fields)
    runs = {"pc": dict(dt=None, end=8.0), "backward-euler": dict(dt=0.25, end=12.0), "bdf2": dict(dt=0.25, end=12.0)}
    for integrator, o in runs.items():
        res = fs.Simulation(model, 1.0, integrator=integrator, dt=o["dt"]).run([o["end"]])
        assert np.abs(res.temperatures[-1] - ex).max() < 1e-9, integrator


def _newton_residuals(model, h: float = 0.1, iterations: int = 6) -> list[float]:
    """Residuals of one backward-Euler step ``C M (x - x0) = h F(x)`` (M: the mass operator, or
    identity) solved by Newton's method with the model's Jacobian, from the old field."""
    P = implicit_problem(model)
    free = model.free
    T_old = model.initial(lambda x: 1.0 + 2.0 * x[:, 0] ** 2)
    x0 = T_old[free]
    mass = model.mass is not None
    M = model.mass.toarray()[np.ix_(free, free)] if mass else np.eye(x0.size)
    x = x0.copy()
    out = []
    for _ in range(iterations):
        T = P.full(h, x)
        F = model.mass_rate(h, T)[free] if mass else model.rate(h, T)[free]
        J = (model.mass_jacobian(h, T) if mass else model.jacobian(h, T)).toarray()[np.ix_(free, free)]
        r = M @ (x - x0) - h * F
        out.append(float(np.abs(r).max()))
        x = x + np.linalg.solve(M - h * J, -r)
    return out


@pytest.mark.parametrize("scheme", ["fo-ssph", "positive", "fourth-order"])
def test_backward_euler_newton_converges_quadratically(scheme):
    r = _newton_residuals(model_1d(scheme))
    # measured (fo-ssph): 5.4, 0.14, 1.9e-4, 3.6e-10, 1.8e-15: from the second iteration on each
    # residual is about 0.01 times the square of the last (quadratic convergence) down to rounding
    assert r[0] > 1.0
    assert r[2] <= r[1] ** 2 and r[3] <= r[2] ** 2, r
    assert r[4] < 1e-13, r


def _jacobian_error(model, T: np.ndarray, t: float = 0.3) -> float:
    mass = model.mass is not None
    rate = model.mass_rate if mass else model.rate
    J = (model.mass_jacobian(t, T) if mass else model.jacobian(t, T)).toarray()
    eps = 1e-6
    fd = np.column_stack([(rate(t, T + eps * e) - rate(t, T - eps * e)) / (2 * eps) for e in np.eye(model.n)])
    return float(np.abs(J - fd).max() / np.abs(fd).max())


@pytest.mark.parametrize("scheme", ["fo-ssph", "sph", "cspm", "fpm", "positive", "fourth-order"])
def test_jacobian_matches_finite_differences(scheme):
    # two nonlinear walls meeting at a corner (both flux conditions imposed there), k(T)
    p = fs.rectangle(7)
    walls = {"xmin": fs.Dirichlet(1.0), "ymin": fs.Dirichlet(lambda x, t: 1.0 + x[:, 0]),
             "xmax": fs.VariableConvection(H0, H1, TINF), "ymax": fs.VariableConvection(1.0, lambda t: 0.3 + t, 0.5)}
    k = fs.Conductivity.polynomial(1.0, 0.2) if scheme != "fourth-order" else 1.0
    model = fs.HeatModel(p, fs.Material(k=k), walls, scheme=scheme)
    T = model.initial(lambda x: 1.0 + x[:, 0] + 2.0 * x[:, 1] ** 2)
    assert _jacobian_error(model, T) < 1e-7


def test_explicit_stable_step_uses_the_largest_wall_slope():
    # h(T) grows with T, so the stable step over the data range [1, 5] (T0 = 1, initial field 5) is
    # set by the wall slope at T = 5, h0 + h1 (2 T - T_inf): the same limit as a linear convective
    # wall with that coefficient (the slope at the walls' own range [1, 3] would give a larger one)
    model = model_1d("fo-ssph", n=21)
    steep = H0 + H1 * (2 * 5.0 - TINF)
    same = fs.HeatModel(model.particles, fs.Material(k=K), {"xmin": fs.Dirichlet(T0), "xmax": fs.Convection(steep, 0.0)},
                        scheme="fo-ssph")
    mild = fs.HeatModel(model.particles, fs.Material(k=K),
                        {"xmin": fs.Dirichlet(T0), "xmax": fs.Convection(H0 + H1 * (2 * 3.0 - TINF), 0.0)},
                        scheme="fo-ssph")
    limit = fs.Simulation(model, 5.0).dt_limit
    assert limit == pytest.approx(fs.Simulation(same, 5.0).dt_limit, rel=1e-9)
    assert limit < fs.Simulation(mild, 5.0).dt_limit * (1 - 1e-3)


def test_efg_steady_state_and_jacobian_with_the_nonlinear_wall():
    from fossph.efg.problem import EFGProblem

    errs = []
    for n in (11, 21):
        p = fs.interval(n)
        P = EFGProblem(p, fs.Material(k=K), {"xmin": fs.Dirichlet(T0), "xmax": fs.VariableConvection(H0, H1, TINF)})
        assert not P.linear
        ex = T0 + (wall_temperature() - T0) * p.x[:, 0]
        T = P.steady_state()
        errs.append(np.abs(T - ex).max())
        # BDF2 to the same steady state
        assert np.abs(P.run(1.0, [8.0], 0.25, method="bdf2").at(8.0) - T).max() < 1e-10
    # measured 2.0e-6, 9.8e-7: the linear field up to the MLS quadrature / Nitsche error, first order in h
    assert errs[0] < 5e-6 and errs[1] < 0.6 * errs[0], errs
    p = fs.rectangle(6)
    walls = {"xmin": fs.Dirichlet(1.0), "ymin": fs.Dirichlet(1.0), "xmax": fs.VariableConvection(H0, H1, TINF),
             "ymax": fs.VariableConvection(1.0, lambda t: 0.3 + t, 0.5)}
    P = EFGProblem(p, fs.Material(k=fs.Conductivity.polynomial(1.0, 0.2)), walls)
    a = P.project(lambda x: 1.0 + x[:, 0] + 2.0 * x[:, 1] ** 2)
    _, J = P.residual(0.3, a)
    eps = 1e-6
    fd = np.column_stack([(P.residual(0.3, a + eps * e, False)[0] - P.residual(0.3, a - eps * e, False)[0]) / (2 * eps)
                          for e in np.eye(P.n)])
    assert np.abs(J.toarray() - fd).max() < 1e-7 * np.abs(fd).max()
