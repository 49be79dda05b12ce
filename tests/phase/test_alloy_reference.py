"""An alloy with a mushy range (linear release between solidus and liquidus) against a fine
finite-volume solution of the same enthalpy model, written here (explicit, cell-centred)."""

import numpy as np
import pytest

import fossph as fs
from fossph.enthalpy import EnthalpyCurve
from fossph.phase import PhaseChangeModel

CURVE = EnthalpyCurve(1.0, 1.0, latent_heat=1.0, solidus=-0.2, liquidus=0.2)
T_L, T_0, T_END = 1.0, -1.0, 0.2


def finite_volumes(M: int):
    """``(x, T)`` at T_END on [0, 1]: M cells, T_L on the face x = 0, insulated at x = 1."""
    dx = 1.0 / M
    H = CURVE.enthalpy(np.full(M, T_0))
    steps = int(np.ceil(T_END / (0.4 * dx * dx * CURVE.min_capacity)))
    dt = T_END / steps
    q = np.zeros(M + 1)
    for _ in range(steps):
        T = CURVE.temperature(H)
        q[1:-1] = -(T[1:] - T[:-1]) / dx
        q[0] = -(T[0] - T_L) / (0.5 * dx)
        H -= dt * (q[1:] - q[:-1]) / dx
    T = CURVE.temperature(H)
    return np.concatenate([[0.0], (np.arange(M) + 0.5) * dx, [1.0]]), np.concatenate([[T_L], T, [T[-1]]])


@pytest.fixture(scope="module")
def reference():
    return finite_volumes(200)  # differs from 400 cells by ~1e-4


def particles_error(N, scheme, reference):
    p = fs.interval(N + 1, 0.0, 1.0)
    mat = fs.Material(k=1.0, rho=1.0, cp=1.0, latent_heat=1.0, solidus=-0.2, liquidus=0.2)
    m = PhaseChangeModel(p, mat, {"xmin": fs.Dirichlet(T_L), "xmax": fs.Flux(0.0)}, scheme=scheme)
    res = fs.Simulation(m, initial=T_0).run([T_END])
    x = p.x[:, 0]
    assert 0.0 < m.liquid_fraction(res.states[-1]).mean() < 1.0  # a mushy zone inside
    return np.abs(res.at(T_END) - np.interp(x, *reference)).max()


@pytest.mark.parametrize("scheme", ["positive", "fourth-order"])
def test_mushy_alloy_matches_finite_volumes_and_converges(reference, scheme):
    e20, e40 = particles_error(20, scheme, reference), particles_error(40, scheme, reference)
    # measured: positive 2.2e-3, 4.5e-4; fourth-order 2.9e-3, 4.5e-4 (order 2.3 and 2.7)
    assert e40 < 1e-3 and e20 / e40 > 3.0
