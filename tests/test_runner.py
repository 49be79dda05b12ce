"""Time loop: exact output times, restart equality, integrators' orders, observers."""

import numpy as np
import pytest
from helpers import StopAfter

import fossph as fs
from fossph.reference.norms import observed_order
from fossph.runner import planned_steps


def model_1d(n=21):
    p = fs.interval(n)
    return fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="fo-ssph")


def test_outputs_land_exactly_on_requested_times():
    times = [0.0123, 0.05, 0.0777]
    res = fs.Simulation(model_1d(), 0.0, dt=1e-3).run(times)
    assert res.times.tolist() == times
    # 0.0123 / 1e-3 -> 13 equal steps, then ceil(0.0377 / 1e-3) = 38, then 28
    assert res.steps == 13 + 38 + 28


def test_restart_from_state_is_bit_identical():
    times = [0.01, 0.02, 0.03]
    full = fs.Simulation(model_1d(), 0.0, dt=7e-4).run(times)

    stopper = StopAfter(20)  # mid-way through the second segment
    with pytest.raises(KeyboardInterrupt):
        fs.Simulation(model_1d(), 0.0, dt=7e-4).run(times, [stopper])
    resumed = fs.Simulation(model_1d(), 0.0, dt=7e-4)
    resumed.restore(stopper.saved)
    res = resumed.run([t for t in times if t > resumed.t])
    assert np.array_equal(res.temperatures[-1], full.temperatures[-1])
    assert resumed.steps == full.steps


@pytest.mark.parametrize("name,order", [("euler", 1), ("pc", 2), ("rk4", 4)])
def test_integrator_orders_in_time(name, order):
    # a single interior mode with fixed spatial discretisation: compare with a fine-step reference
    model = model_1d(11)
    ref = fs.Simulation(model, lambda x: np.sin(np.pi * x[:, 0]), dt=1e-6, integrator="rk4").run([0.02]).at(0.02)
    dts = [4e-3, 2e-3, 1e-3] if name != "rk4" else [8e-3, 4e-3, 2e-3]
    errs = []
    for dt in dts:
        try:
            r = fs.Simulation(model, lambda x: np.sin(np.pi * x[:, 0]), dt=dt, integrator=name).run([0.02])
        except fs.StabilityError:
            pytest.fail(f"{name} dt={dt} unstable")
        errs.append(np.abs(r.at(0.02) - ref).max())
    assert observed_order(dts, errs) == pytest.approx(order, abs=0.3)


def test_stable_dt_of_each_integrator_for_real_negative_eigenvalues():
    lam = complex(-1000.0, 0.0)
    assert fs.get_integrator("pc").stable_dt(lam) == pytest.approx(2e-3)
    assert fs.get_integrator("euler").stable_dt(lam) == pytest.approx(2e-3)
    assert fs.get_integrator("rk4").stable_dt(lam) == pytest.approx(2.785293563405282e-3)
    # a complex eigenvalue: the bisection agrees with |R| = 1
    pc = fs.get_integrator("pc")
    lam = complex(-800.0, 600.0)
    dt = pc.stable_dt(lam)
    assert abs(pc.amplification(dt * lam)) == pytest.approx(1.0, abs=1e-9)


def test_observers_see_every_output_and_finish():
    seen = []

    class Recorder(fs.Observer):
        def on_start(self, sim):
            seen.append(("start", sim.t))

        def on_output(self, sim):
            seen.append(("output", sim.t))

        def on_finish(self, sim, completed):
            seen.append(("finish", completed))

    fs.Simulation(model_1d(), 0.0, dt=1e-3).run([0.01, 0.02], [Recorder()])
    assert seen == [("start", 0.0), ("output", 0.01), ("output", 0.02), ("finish", True)]


def test_probe_interpolation_is_exact_for_linear_fields():
    p = fs.rectangle(7, smoothing=1.2)
    model = fs.HeatModel(p, fs.Material(1.0), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fo-ssph")
    T = 1 + 2 * p.x[:, 0] - 3 * p.x[:, 1]
    pts = np.array([[0.13, 0.77], [0.5, 0.5], [0.99, 0.01]])
    assert np.allclose(model.interpolate(T, pts), 1 + 2 * pts[:, 0] - 3 * pts[:, 1])


def test_linear_fast_path_equals_generic_rate():
    p = fs.rectangle(9, smoothing=1.2, jitter=0.2, seed=4)
    bcs = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(3.0, 2.0), "ymin": fs.Flux(0.5), "ymax": fs.Robin(0.7)}
    model = fs.HeatModel(p, fs.Material(k=[1.0, 2.0], rho=2.0, cp=0.5), bcs, source=np.linspace(0, 1, p.n), scheme="fo-ssph")
    assert model.linear is not None
    T = np.random.default_rng(1).standard_normal(p.n)
    assert np.allclose(model.rate(0.3, T), model.generic_rate(0.3, T), rtol=1e-12, atol=1e-10)


def test_planned_steps_count_the_equal_steps_between_outputs():
    times = [0.0123, 0.05, 0.0777]
    assert planned_steps(times, 1e-3) == 13 + 38 + 28  # ceil(12.3), ceil(37.7), ceil(27.7)
    assert planned_steps([0.01], 1e-3) == 10  # a whole number of steps is not rounded up
    assert fs.Simulation(model_1d(), 0.0, dt=1e-3).run(times).steps == planned_steps(times, 1e-3)


def test_the_parallel_simulation_replaces_no_private_method_of_the_serial_one():
    from fossph.parallel.simulation import ParallelSimulation

    own = {name for name in vars(ParallelSimulation) if name.startswith("_") and not name.startswith("__")}
    assert not own & set(dir(fs.Simulation))
    assert {"stepper", "check_state"} <= set(dir(fs.Simulation))  # the extension points it documents


def test_user_mistakes_of_the_implicit_options_are_one_line_input_errors():
    """No TypeError or division warning for a missing dt, a zero rtol or a state that is not a dict."""
    import warnings

    from fossph import cases

    model = cases.linear_1d(11).model
    with pytest.raises(fs.InputError, match="dt: fixed implicit steps"):
        fs.Simulation(model, 0.0, integrator="bdf2", adaptive=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(fs.InputError, match="rtol must be positive"):
            fs.Simulation(model, 0.0, integrator="bdf2", rtol=0.0)
    sim = fs.Simulation(model, 0.0, dt=1e-3, integrator="bdf2")
    with pytest.raises(fs.InputError, match="must be a dictionary"):
        sim.restore(5)
