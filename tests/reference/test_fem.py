"""The scikit-fem reference (fossph.reference.fem) against exact solutions."""

import numpy as np
import pytest

import fossph as fs
from fossph.errors import InputError

pytest.importorskip("skfem")

from fossph.reference.fem import HeatFEM  # noqa: E402

TIMES = (0.02, 0.05, 0.1, 0.5)


def case1_error(elements, dt_max, order=2):
    fem = HeatFEM(1, elements, {"xmin": 0.0, "xmax": 1.0}, order=order)
    res = fem.run(0.0, TIMES, dt_max=dt_max, dt_min=1e-8)
    x = np.linspace(0.0, 1.0, 201)
    return np.array([np.abs(res.evaluate(x[:, None], t) - fs.exact.linear_1d(x, t)).max() for t in TIMES])


def test_case1_bdf2_is_second_order_in_time():
    coarse, fine = case1_error(80, 2e-3), case1_error(80, 1e-3)
    assert np.all(fine <= 5e-4)  # measured 3.9e-4 at t = 0.02
    rate = np.log2(coarse / fine)[1:]  # from t = 0.05, where both runs are at dt_max
    assert np.all((rate > 1.8) & (rate < 2.2)), rate


def test_plate_centre_against_exact_series():
    fem = HeatFEM(2, 16, {"xmin": 100.0, "xmax": 100.0, "ymin": 100.0, "ymax": 500.0}, k=10.0, capacity=10.0)
    times = (0.05, 0.1, 0.5, 1.0)
    res = fem.run(0.0, times, dt_max=5e-4)
    err = [res.evaluate([[0.5, 0.5]], t)[0] - fs.exact.plate(0.5, 0.5, t) for t in times]
    assert np.abs(err).max() <= 0.02, err  # measured about 3e-3 at 0.05-0.1 s


def test_insulated_wall_is_the_natural_condition():
    # T(0) = 1, dT/dx(1) = 0, T(x, 0) = 0: T = 1 - sum 4/(m pi) sin(m pi x / 2) exp(-(m pi / 2)^2 t), m odd
    fem = HeatFEM(1, 40, {"xmin": 1.0})
    res = fem.run(0.0, (0.05, 0.2), dt_max=5e-4)
    x = np.linspace(0.0, 1.0, 101)
    m = np.arange(1, 400, 2)[:, None]
    for t in (0.05, 0.2):
        ex = 1.0 - np.sum(4 / (m * np.pi) * np.sin(m * np.pi * x / 2) * np.exp(-((m * np.pi / 2) ** 2) * t), axis=0)
        assert np.abs(res.evaluate(x[:, None], t) - ex).max() <= 1e-4


def test_nonlinear_newton_reaches_the_kirchhoff_steady_state():
    beta, gamma = 1.0, 1.0
    fem = HeatFEM(1, 40, {"xmin": 0.0, "xmax": 1.0}, k=lambda T: 1 + beta * T + gamma * T * T,
                  dk=lambda T: beta + 2 * gamma * T)
    res = fem.run(0.0, (0.1, 1.5), dt_max=2e-3)
    x = np.linspace(0.0, 1.0, 51)
    steady = fs.exact.kirchhoff_steady_1d(x, 1.0, beta, gamma)
    assert np.abs(res.evaluate(x[:, None], 1.5) - steady).max() <= 1e-6
    assert res.info["newton_iterations"] >= res.steps  # at least one Newton update per step


def test_crank_nicolson_agrees_with_bdf2_and_needs_output_multiples():
    walls = {"xmin": 100.0, "xmax": 100.0, "ymin": 100.0, "ymax": 500.0}
    fem = HeatFEM(2, 10, walls, k=10.0, capacity=10.0, order=1)
    cn = fem.run(0.0, (0.1,), dt_max=1e-4, method="cn")
    bdf = fem.run(0.0, (0.1,), dt_max=1e-4)
    assert cn.steps == 1000 and cn.info["factorisations"] == 1
    assert abs(cn.evaluate([[0.5, 0.5]], 0.1)[0] - bdf.evaluate([[0.5, 0.5]], 0.1)[0]) <= 0.05
    with pytest.raises(InputError, match="multiples"):
        fem.run(0.0, (0.10005,), dt_max=1e-4, method="cn")


def test_step_plan_hits_outputs_with_bounded_step_ratio():
    times = (0.001, 0.0015, 0.01, 0.37, 0.5)
    plan = np.array(HeatFEM.step_plan(times, 1e-7, 1e-3))
    t = np.cumsum(plan)
    for s in times:
        assert np.min(np.abs(t - s)) <= 1e-12
    ratio = plan[1:] / plan[:-1]
    assert ratio.max() < 1 + np.sqrt(2) and plan.max() <= 1.5e-3


def test_input_errors():
    with pytest.raises(InputError, match="derivative"):
        HeatFEM(1, 4, {"xmin": 0.0}, k=lambda T: 1 + T)
    with pytest.raises(InputError, match="unknown wall 'ymax'"):
        HeatFEM(1, 4, {"ymax": 0.0})
    with pytest.raises(InputError, match="dim 1 or 2"):
        HeatFEM(3, 4, {})
