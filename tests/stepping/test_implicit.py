"""Implicit integrators, Newton for k(T), adaptive steps and the steady state (fossph.stepping.implicit)."""

import numpy as np
import pytest
from helpers import StopAfter

import fossph as fs
from fossph.reference.norms import observed_order
from fossph.stepping import compiled as fast
from fossph.stepping.implicit import ImplicitProblem, steady_state

IMPLICIT = ["backward-euler", "crank-nicolson", "bdf2"]


def rod(n=11, hot=lambda x, t: 1.0 + np.sin(5.0 * t)):
    """1D rod with a time-dependent Dirichlet value at x = 1 (constrained rows hold g(t_new))."""
    return fs.HeatModel(fs.interval(n), fs.Material(1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(hot)},
                        scheme="fo-ssph")


def sine(x):
    return np.sin(np.pi * x[:, 0])


@pytest.fixture(scope="module")
def rod_reference():
    model = rod()
    return model, fs.Simulation(model, sine, dt=2e-5, integrator="rk4").run([0.1]).at(0.1)


@pytest.mark.parametrize("name,order", [("backward-euler", 1), ("crank-nicolson", 2), ("bdf2", 2)])
def test_temporal_order_against_a_fine_step_reference(rod_reference, name, order):
    model, ref = rod_reference
    dts = [1e-2, 5e-3, 2.5e-3, 1.25e-3]
    errs = [np.abs(fs.Simulation(model, sine, dt=dt, integrator=name).run([0.1]).at(0.1) - ref).max()
            for dt in dts]
    assert observed_order(dts, errs) == pytest.approx(order, abs=0.15)


@pytest.mark.parametrize("solver", ["direct", "ilu", pytest.param("chebyshev", marks=pytest.mark.skipif(
    not fast.HAVE_NUMBA, reason="numba not installed"))])
def test_implicit_plate_to_t01_matches_the_exact_series(solver):
    case = fs.cases.plate(n=81)
    sim = fs.Simulation(case.model, 0.0, dt=1e-3, integrator="crank-nicolson", solver=solver)
    assert sim.dt_limit == np.inf
    res = sim.run([0.05, 0.1])
    for t in (0.05, 0.1):
        assert abs(res.probe([[0.5, 0.5]], t)[0] - fs.exact.plate(0.5, 0.5, t)) < 0.1
    assert res.info["solver"] == solver
    if solver == "direct":
        assert res.info["factorisations"] == 1  # one LU for all 100 steps


def test_solvers_agree():
    model = fs.cases.plate(n=21).model
    out = {s: fs.Simulation(model, 0.0, dt=2e-3, integrator="bdf2", solver=s).run([0.02]).at(0.02)
           for s in (["direct", "ilu"] + (["chebyshev"] if fast.HAVE_NUMBA else []))}
    for s, T in out.items():
        assert np.abs(T - out["direct"]).max() <= 1e-8 * 500, s


def test_nonlinear_case_with_the_papers_step_runs_implicitly():
    # (beta, gamma) = (1, 1), dt = 1e-4: refused explicitly (test_case4), fine implicitly
    case = fs.cases.nonlinear_1d(1.0, 1.0, dt=1e-4)
    with pytest.raises(fs.StabilityError):
        case.simulation()
    sim = case.simulation(integrator="bdf2")
    res = sim.run([0.05])
    explicit = fs.cases.nonlinear_1d(1.0, 1.0).simulation().run([0.05])
    assert np.abs(res.at(0.05) - explicit.at(0.05)).max() < 2e-4
    assert res.info["newton_iterations"] <= 4 * res.steps
    # then on to the late-time profile with error-controlled steps: the Kirchhoff steady state
    late = fs.Simulation(case.model, 0.0, integrator="bdf2", rtol=1e-5).run([1.5])
    x = case.model.particles.x[:, 0]
    assert np.abs(late.at(1.5) - fs.exact.kirchhoff_steady_1d(x, 1.0, 1.0, 1.0)).max() <= 2e-3
    assert late.steps < 400


def test_newton_jacobian_matches_finite_differences():
    p = fs.rectangle(7, smoothing=1.3)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(2.0, 0.5), "ymin": fs.Flux(0.3), "ymax": fs.Robin(0.4)}
    k = fs.Conductivity.polynomial(theta=[1.0, 2.0], beta=[0.5, -0.2], gamma=0.1)
    model = fs.HeatModel(p, fs.Material(k=k, rho=2.0, cp=1.5), walls, source=lambda x, t, T: 0.3 * T ** 2 + x[:, 0],
                         scheme="fo-ssph")
    P = ImplicitProblem(model)
    T = 1.0 + 0.3 * np.random.default_rng(5).random(p.n)
    model.constrain(0.0, T)
    J = P.jacobian(0.0, T).toarray()
    x = T[P.free]
    eps = 1e-6
    fd = np.column_stack([(P.rate_free(0.0, x + eps * e) - P.rate_free(0.0, x - eps * e)) / (2 * eps)
                          for e in np.eye(x.size)])
    assert np.abs(J - fd).max() <= 1e-6 * np.abs(fd).max()


def test_newton_converges_quadratically():
    model = fs.cases.nonlinear_1d(-2.0, 3.0).model
    P = ImplicitProblem(model)
    T = model.initial(lambda x: x[:, 0] ** 2)
    x0 = T[P.free]
    h = 1e-2
    steps = []
    x = x0.copy()
    for _ in range(6):
        r = x - h * P.rate_free(h, x) - x0
        steps.append(np.abs(r).max())
        J = np.eye(x.size) - h * P.jacobian(h, P.full(h, x)).toarray()
        x = x + np.linalg.solve(J, -r)
    # residuals 0.18, 0.015, 1.6e-5, 6e-11, 1e-14: each iteration squares the error (to rounding)
    assert all(steps[i + 1] <= steps[i] ** 2 for i in range(3))
    assert steps[4] < 1e-12


@pytest.mark.parametrize("name,factor", [("backward-euler", 100), ("crank-nicolson", 10), ("bdf2", 10)])
def test_adaptive_steps_meet_the_tolerance(name, factor):
    # the local error of each step is controlled; the global error measured here is
    # 0.5-5 x rtol (CN), 0.9-7 x (BDF2), 6-74 x (BE: first order, many steps) for rtol 1e-3..1e-5
    case = fs.cases.linear_1d(n=41)
    x = case.model.particles.x[:, 0]
    times = [0.02, 0.1, 0.5]
    ref = fs.Simulation(case.model, 0.0, dt=2e-5).run(times)  # fixed discretisation, fine steps
    errs = []
    for rtol in (1e-3, 1e-4):
        res = fs.Simulation(case.model, 0.0, integrator=name, rtol=rtol, atol=rtol).run(times)
        assert res.info["adaptive"]
        err = np.abs(res.temperatures - ref.temperatures).max()
        assert err <= factor * rtol
        errs.append((err, res.steps))
    assert errs[1][0] < errs[0][0] and errs[1][1] > errs[0][1]
    # and against the exact series: time error within the tolerance on top of the spatial error
    spatial = np.abs(ref.at(0.1) - fs.exact.linear_1d(x, 0.1)).max()
    res = fs.Simulation(case.model, 0.0, integrator=name, rtol=1e-4, atol=1e-4).run([0.1])
    assert np.abs(res.at(0.1) - fs.exact.linear_1d(x, 0.1)).max() <= spatial + factor * 1e-4


@pytest.mark.parametrize("name,adaptive", [("bdf2", False), ("bdf2", True), ("crank-nicolson", True)])
def test_implicit_restart_is_bit_identical(name, adaptive):
    model = rod(21)
    times = [0.01, 0.02, 0.05]
    kw = dict(integrator=name, dt=None if adaptive else 7e-4, rtol=1e-4)
    full = fs.Simulation(model, sine, **kw).run(times)

    stopper = StopAfter(full.steps // 2)
    with pytest.raises(KeyboardInterrupt):
        fs.Simulation(model, sine, **kw).run(times, [stopper])
    resumed = fs.Simulation(model, sine, **kw)
    resumed.restore(stopper.saved)
    res = resumed.run([t for t in times if t > resumed.t])
    assert np.array_equal(res.temperatures[-1], full.temperatures[-1])
    assert resumed.steps == full.steps


def test_adaptive_needs_an_implicit_integrator():
    with pytest.raises(fs.InputError, match="implicit"):
        fs.Simulation(rod(), 0.0, integrator="pc", adaptive=True)


def test_steady_state_of_the_plate():
    errs = []
    for n in (41, 81):
        model = fs.cases.plate(n=n).model
        T = steady_state(model)
        x = model.particles.x
        assert model.interpolate(T, [[0.5, 0.5]])[0] == pytest.approx(200.0, abs=1e-9)  # four-fold symmetry
        below = x[:, 1] <= 0.75  # away from the discontinuous hot corners
        errs.append(np.abs(T - fs.exact.plate_steady(x[:, 0], x[:, 1]))[below].max())
    assert errs[1] < 0.6 and errs[0] / errs[1] > 3.0  # 1.84 -> 0.54: second order
    # the transient tends to it
    late = fs.Simulation(model, 0.0, integrator="bdf2", rtol=1e-6).run([3.0]).at(3.0)
    assert np.abs(late - T).max() < 1e-3


@pytest.mark.parametrize("beta,gamma", [(-1.0, 0.3), (1.0, 1.0), (-2.0, 3.0)])
def test_nonlinear_steady_state_is_the_kirchhoff_solution(beta, gamma):
    model = fs.cases.nonlinear_1d(beta, gamma).model
    T = steady_state(model)
    x = model.particles.x[:, 0]
    assert np.abs(T - fs.exact.kirchhoff_steady_1d(x, 1.0, beta, gamma)).max() <= 5e-4
    assert np.abs(model.rate(0.0, T)).max() <= 1e-8


def test_singular_steady_problem_is_refused():
    p = fs.interval(11)
    model = fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Flux(0.0), "xmax": fs.Flux(0.0)}, scheme="fo-ssph")
    with pytest.raises(fs.InputError, match="singular"):
        steady_state(model, solver="direct")
