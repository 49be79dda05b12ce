"""Bad input raises specific fossph exceptions with clear one-line messages."""

import numpy as np
import pytest
from helpers import dense_eigenvalues

import fossph as fs


def walls(value=0.0):
    return {"xmin": fs.Dirichlet(value), "xmax": fs.Dirichlet(value)}


def one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and msg
    return msg


def test_theta_not_positive():
    with pytest.raises(fs.InputError, match="theta_x must be positive") as e:
        fs.Conductivity.polynomial(0.0, 1.0)
    one_line(e)
    with pytest.raises(fs.InputError, match="theta_y must be positive"):
        fs.Conductivity.polynomial([1.0, -2.0])


def test_conductivity_becoming_negative_during_the_run():
    p = fs.interval(21)
    k = fs.Conductivity.polynomial(1.0, -2.0)  # k < 0 once T > 0.5
    model = fs.HeatModel(p, fs.Material(k=k), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="fo-ssph")
    with pytest.raises(fs.NumericalError, match=r"conductivity k\(T\) <= 0") as e:
        fs.Simulation(model, 0.0).run([0.1])
    one_line(e)


def test_dt_above_stable_limit():
    case = fs.cases.plate(n=21)
    with pytest.raises(fs.StabilityError, match="exceeds the stable limit") as e:
        case.simulation(dt=0.01)
    one_line(e)


def test_automatic_dt_is_below_the_limit_and_stable():
    case = fs.cases.plate(n=21, dt=None)
    sim = case.simulation()
    assert 0 < sim.dt <= 0.9 * sim.dt_limit * (1 + 1e-12)
    # running at exactly the limit's 1.05 factor blows up: the estimate is sharp
    case_bad = fs.cases.plate(n=21)
    sim_bad = fs.Simulation(case_bad.model, 0.0, dt=sim.dt_limit)
    sim_bad.dt = 1.05 * sim.dt_limit  # bypass the check on purpose
    with pytest.raises(fs.NumericalError, match="non-finite|diverged|left the range"):
        sim_bad.run([2000 * sim.dt_limit])


def test_too_few_neighbours():
    p = fs.rectangle(5, smoothing=0.4)
    with pytest.raises(fs.ParticleError, match="neighbours"):
        fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")


def test_shape_mismatches():
    p = fs.interval(11)
    model = fs.HeatModel(p, fs.Material(1.0), walls(), scheme="fo-ssph")
    with pytest.raises(fs.InputError, match=r"initial temperature must have shape \(11,\)"):
        fs.Simulation(model, np.zeros(7))
    with pytest.raises(fs.InputError, match=r"source array must have shape \(11,\)"):
        fs.HeatModel(p, fs.Material(1.0), walls(), source=np.ones(3), scheme="fo-ssph")
    with pytest.raises(fs.InputError, match=r"rho and cp arrays must have shape \(11,\)"):
        fs.HeatModel(p, fs.Material(1.0, rho=np.ones(4)), walls(), scheme="fo-ssph")
    with pytest.raises(fs.InputError, match=r"field must have shape \(11,\)"):
        model.gradient.apply(np.zeros(12))
    with pytest.raises(fs.InputError, match="volume must have shape"):
        fs.Particles(x=np.zeros((4, 2)) + np.arange(4)[:, None], volume=np.ones(3), spacing=1.0, h=1.0)


def test_wall_without_condition_and_unknown_wall():
    p = fs.rectangle(5)
    bcs = {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(0.0), "ymin": fs.Flux(0.0)}
    with pytest.raises(fs.InputError, match="wall 'ymax' has no boundary condition") as e:
        fs.HeatModel(p, fs.Material(1.0), bcs, scheme="fo-ssph")
    one_line(e)
    bcs["ymax"] = fs.Dirichlet(1.0)
    bcs["top"] = fs.Dirichlet(1.0)
    with pytest.raises(fs.InputError, match="unknown wall 'top'"):
        fs.HeatModel(p, fs.Material(1.0), bcs, scheme="fo-ssph")


def test_bad_material_and_condition_values():
    with pytest.raises(fs.InputError, match="material rho must be positive"):
        fs.Material(1.0, rho=-1.0)
    with pytest.raises(fs.InputError, match="material cp must be positive"):
        fs.Material(1.0, cp=0.0)
    with pytest.raises(fs.InputError, match="Convection h must be non-negative"):
        fs.Convection(-1.0, 20.0)
    with pytest.raises(fs.InputError, match="Dirichlet value must be a number"):
        fs.Dirichlet("hot")


def test_nan_from_a_source_is_detected_not_returned():
    p = fs.interval(11)
    model = fs.HeatModel(p, fs.Material(1.0), walls(), source=lambda x, t, T: np.where(t > 0.01, np.nan, 0.0), scheme="fo-ssph")
    with pytest.raises(fs.NumericalError, match="non-finite"):
        fs.Simulation(model, 0.0, dt=1e-3).run([0.05])


def test_bad_times():
    model = fs.HeatModel(fs.interval(11), fs.Material(1.0), walls(), scheme="fo-ssph")
    sim = fs.Simulation(model, 0.0)
    with pytest.raises(fs.InputError, match="strictly increasing"):
        sim.run([0.2, 0.1])
    with pytest.raises(fs.InputError, match="dt must be a positive number"):
        fs.Simulation(model, 0.0, dt=-1.0)
    with pytest.raises(fs.InputError, match="unknown integrator 'leapfrog'"):
        fs.Simulation(model, 0.0, integrator="leapfrog")


def graded_square(n=21, amplitude=0.5):
    p = fs.rectangle(n, smoothing=1.1, grading=fs.sine_grading(amplitude))
    return fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")


def test_growing_modes_of_irregular_particles_are_refused_before_the_run():
    # strong 2D grading (spacing ratio 3): the two-pass FO-SSPH operator has eigenvalues with Re > 0
    sim = fs.Simulation(graded_square(), lambda x: np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]))
    assert sim.growth_rate() > 50.0
    with pytest.raises(fs.NumericalError, match=r"growing mode \(eigenvalue real part \+\d") as e:
        sim.run([0.1])
    one_line(e)


def test_uniform_lattice_has_no_growing_mode_and_runs():
    model = fs.cases.plate(n=21).model
    sim = fs.Simulation(model, 0.0, dt=1e-4)
    # the rate fossph reports is the rightmost eigenvalue of a dense eigen-solve (numpy, built through
    # model.rate): the odd-even mode at -1.43 1/s on 21 x 21
    rightmost = dense_eigenvalues(model)[0].real
    assert rightmost < 0
    assert sim.growth_rate() == pytest.approx(rightmost, abs=1e-6)
    res = sim.run([0.01])
    # the run is stable and right: maximum principle (walls 100 / 500 C, start 0 C) and the exact centre
    # (0.33 C; 21 x 21 particles read 1.45 C this early, when the front is two spacings wide)
    assert res.temperatures.min() >= -1e-9 and res.temperatures.max() <= 500.0 + 1e-9
    assert res.probe([[0.5, 0.5]], 0.01)[0] == pytest.approx(fs.exact.plate(0.5, 0.5, 0.01), abs=1.5)


def test_solution_leaving_the_data_range_is_caught_long_before_overflow():
    sim = fs.Simulation(graded_square(), lambda x: np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]))
    sim.growth_rate = lambda duration=None: 0.0  # pretend the spectral check passed: the run-time guard must still stop it
    with pytest.raises(fs.NumericalError, match="left the range of the initial and boundary data"):
        sim.run([1.0])
    assert np.max(np.abs(sim.T)) < 1e5  # caught within a check interval, far below the overflow guard


def test_wide_kernel_on_a_uniform_lattice_is_refused_naming_the_smoothing():
    # the two-pass operator has a wall-localised growing mode once the support reaches ~2.8 d
    # (cubic h/d = 1.5: +6.18 1/s at 29 x 29; docs/method.md)
    p = fs.block(29, dim=2, smoothing=1.5)
    sim = fs.Simulation(fs.HeatModel(p, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph"), 1.0)
    # the screen's rate against the rightmost eigenvalue of a dense eigen-solve (6.18 1/s)
    rightmost = dense_eigenvalues(sim.model)[0].real
    assert rightmost > 5.0
    assert sim.growth_rate(1.0) == pytest.approx(rightmost, abs=0.02)
    with pytest.raises(fs.NumericalError, match=r"h/d = 1\.5; .*smaller smoothing factor"):
        sim.run([1.0])
    q = fs.block(29, dim=2, smoothing=1.2)
    ok = fs.Simulation(fs.HeatModel(q, fs.Material(k=1.0), {w: fs.Dirichlet(0.0) for w in q.walls}, scheme="fo-ssph"), 1.0)
    assert ok.growth_rate(1.0) < 0
