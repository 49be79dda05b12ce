"""Case 4 of the paper (Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011): nonlinear
k(T) = 1 + beta T + gamma T^2 against the exact Kirchhoff steady state."""

import numpy as np
import pytest

import fossph as fs


@pytest.mark.parametrize("beta,gamma", [(-1.0, 0.3), (1.0, 1.0), (-2.0, 3.0)])
def test_late_time_profile_matches_kirchhoff_steady_state(beta, gamma):
    case = fs.cases.nonlinear_1d(beta, gamma, times=(0.5, 1.5))
    res = case.run()
    x = case.model.particles.x[:, 0]
    steady = fs.exact.kirchhoff_steady_1d(x, 1.0, beta, gamma)
    assert np.abs(res.at(1.5) - steady).max() <= 2e-3
    # the sag / bulge against the linear profile (Figs. 6-7)
    linear = x
    mid = np.argmin(np.abs(x - 0.5))
    assert np.sign(res.at(1.5)[mid] - linear[mid]) == np.sign(steady[mid] - linear[mid])


def test_paper_step_is_unstable_for_beta1_gamma1_and_is_refused():
    case = fs.cases.nonlinear_1d(1.0, 1.0, dt=1e-4)
    with pytest.raises(fs.StabilityError, match=r"dt = 0.0001 exceeds the stable limit 6.66\d*e-05"):
        case.simulation()


def test_conductivity_growth_during_the_run_shrinks_the_automatic_step():
    # initial field 0 with k(0) = 1, but the hot wall brings k up to 3: the step must follow
    case = fs.cases.nonlinear_1d(1.0, 1.0, times=(0.2,))
    sim = case.simulation()
    assert sim.dt <= 0.9 * 2 / (3 / 0.01**2) * (1 + 1e-9)
    res = sim.run(case.times)
    # a step that did not follow k would leave the stable range and oscillate; the exact solution obeys
    # the maximum principle (walls 0 and 1, start 0) and stays monotone in x (monotone data, 1D)
    assert res.temperatures.min() >= -1e-12 and res.temperatures.max() <= 1.0 + 1e-12
    assert np.all(np.diff(res.at(0.2)) >= -1e-12)
    # the hot wall has raised k towards k(1) = 3: the step still satisfies the limit for the largest k reached
    k_max = 1.0 + res.temperatures.max() + res.temperatures.max() ** 2
    assert k_max > 2.9 and sim.dt <= 0.9 * 2 / (k_max / 0.01**2) * (1 + 1e-9)
