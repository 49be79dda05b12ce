"""Implicit steps with phase change: Newton on the enthalpy, its Jacobian ``A diag(dT/dH)`` (zero across a
pure substance's jump, where the apparent capacity is a delta), on one-phase Neumann."""

import pytest

import fossph as fs
from fossph.phase import PhaseChangeModel, front_position
from fossph.reference.stefan import one_phase

EX = one_phase(1.0, 0.0, 1.0, 1.0, 1.0, 1.0)
T_END = (1.0 / (2.0 * EX.lam)) ** 2


def model(N=50):
    p = fs.interval(int(1.5 * N) + 1, 0.0, 1.5)
    return PhaseChangeModel(p, fs.Material(k=1.0, rho=1.0, cp=1.0, latent_heat=1.0, melting_temperature=0.0),
                            {"xmin": fs.Dirichlet(1.0), "xmax": fs.Flux(0.0)}, scheme="positive")


@pytest.mark.parametrize("integrator, dt, tol", [("backward-euler", 0.005, 1e-3), ("crank-nicolson", 0.004, 1e-3)])
def test_isothermal_melting_newton_converges_at_large_steps(integrator, dt, tol):
    m = model()
    sim = fs.Simulation(m, initial=0.0, integrator=integrator, dt=dt)
    res = sim.run([T_END])
    assert sim.dt >= 20 * 0.5 * (1 / 50) ** 2  # 20x the explicit limit and more
    assert res.info["newton_iterations"] <= 4 * sim.steps  # measured 2.4 per step (backward Euler)
    assert abs(front_position(m, res.states[-1]) - 1.0) < tol  # measured 4e-4 (BE), 1e-4 (CN)


def test_adaptive_steps_follow_the_front():
    m = model()
    sim = fs.Simulation(m, initial=0.0, integrator="backward-euler", adaptive=True, rtol=1e-3)
    res = sim.run([T_END])
    assert abs(front_position(m, res.states[-1]) - 1.0) < 1e-3  # measured 3e-4 in 470 steps, 194 rejected
