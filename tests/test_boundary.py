"""Flux, Robin and convective walls against exact series; corner rules."""

import numpy as np
import pytest

import fossph as fs
from fossph.reference.norms import observed_order

SIZES = (21, 41, 81)
DX = [1 / (n - 1) for n in SIZES]


def test_convective_wall_converges_at_second_order():
    H, t_inf, amps = 2.0, 1.5, (1.0, 0.5)
    errors = {0.05: [], 0.2: []}
    for n in SIZES:
        p = fs.interval(n)
        model = fs.HeatModel(p, fs.Material(k=1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Convection(H, t_inf)},
                             scheme="fo-ssph")
        res = fs.Simulation(model, lambda x: fs.exact.convective_1d(x[:, 0], 0.0, H, t_inf, amps), dt=5e-5).run(
            list(errors))
        for t in errors:
            errors[t].append(fs.exact.relative_l2(res.at(t), fs.exact.convective_1d(p.x[:, 0], t, H, t_inf, amps)))
    for t, e in errors.items():
        assert observed_order(DX, e) >= 1.8, (t, e)


def test_papers_robin_form_with_conductivity_scaling():
    # k T_x + b T = 0 at x = 1 with k = 4: equivalent to H = b / k in the unit-diffusivity series
    k, b = 4.0, 6.0
    H = b / k
    mu = fs.exact.robin_eigenvalues(H, 1)[0]
    errors = []
    for n in SIZES:
        p = fs.interval(n)
        model = fs.HeatModel(p, fs.Material(k=k, rho=1.0, cp=k), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Robin(b)},
                             scheme="fo-ssph")
        res = fs.Simulation(model, lambda x: np.sin(mu * x[:, 0]), dt=5e-5).run([0.1])
        errors.append(fs.exact.relative_l2(res.at(0.1), np.sin(mu * p.x[:, 0]) * np.exp(-mu**2 * 0.1)))
    assert observed_order(DX, errors) >= 1.8, errors


def test_prescribed_inflow_reaches_the_linear_steady_state():
    # k dT/dn = q_in at x = 1 (heat entering), T = 0 at x = 0: steady T = q_in x / k
    k, q_in = 2.0, 3.0
    p = fs.interval(21)
    model = fs.HeatModel(p, fs.Material(k=k), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Flux(q_in)}, scheme="fo-ssph")
    res = fs.Simulation(model, 0.0).run([3.0])
    assert np.abs(res.at(3.0) - q_in * p.x[:, 0] / k).max() < 1e-6


def test_mixed_walls_2d_with_insulated_wall_converge():
    # T = sin(pi x) cos(pi y / 2): T = 0 on xmin, xmax, ymax; insulated ymin
    rate = np.pi**2 * 1.25

    def exact(x, t):
        return np.sin(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1] / 2) * np.exp(-rate * t)

    errors = []
    sizes = (11, 21, 41)
    for n in sizes:
        p = fs.rectangle(n, smoothing=1.1)
        bcs = {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(0.0), "ymax": fs.Dirichlet(0.0), "ymin": fs.Flux(0.0)}
        res = fs.Simulation(fs.HeatModel(p, fs.Material(1.0), bcs, scheme="fo-ssph"), lambda x: exact(x, 0), dt=1e-4).run([0.05])
        errors.append(fs.exact.relative_l2(res.at(0.05), exact(p.x, 0.05)))
    assert observed_order([1 / (n - 1) for n in sizes], errors) >= 1.8, errors


def test_corner_rules_dirichlet_wins_and_dirichlet_walls_average():
    p = fs.rectangle(5)
    bcs = {"xmin": fs.Dirichlet(10.0), "ymin": fs.Flux(0.0), "xmax": fs.Dirichlet(lambda x, t: 20.0 + t),
           "ymax": fs.Dirichlet(30.0)}
    model = fs.HeatModel(p, fs.Material(1.0), bcs, scheme="fo-ssph")
    T = model.initial(0.0)
    at = {tuple(np.round(xi, 6)): Ti for xi, Ti in zip(p.x, T)}
    assert at[(0.0, 0.0)] == 10.0  # Dirichlet xmin beats the flux wall ymin
    assert at[(1.0, 0.0)] == 20.0
    assert at[(0.0, 1.0)] == 20.0  # mean of 10 and 30
    assert at[(1.0, 1.0)] == 25.0  # mean of 20 + t and 30 at t = 0
    model.constrain(2.0, T)
    assert T[np.flatnonzero((p.x[:, 0] == 1) & (p.x[:, 1] == 1))[0]] == 26.0
    # corner of two flux walls gets both normal components imposed
    bcs2 = {"xmin": fs.Dirichlet(0.0), "xmax": fs.Flux(1.0), "ymin": fs.Flux(-2.0), "ymax": fs.Dirichlet(0.0)}
    m2 = fs.HeatModel(p, fs.Material(k=3.0), bcs2, scheme="fo-ssph")
    q = m2.flux(0.0, np.random.default_rng(0).standard_normal(p.n))
    corner = np.flatnonzero((p.x[:, 0] == 1) & (p.x[:, 1] == 0))[0]
    assert q[corner] == pytest.approx([-1.0, -2.0])  # q.n = -q_in on each wall: n = (1, 0) and (0, -1)


def test_time_dependent_dirichlet_and_source_against_manufactured_solution():
    # T = x^2 t + 1 on [0, 1]: T_t - T_xx = x^2 - 2 t  (linear in x^2: FO-SSPH two-pass Laplacian of x^2 is exact inside)
    p = fs.interval(31)
    bcs = {"xmin": fs.Dirichlet(lambda x, t: 1.0 + 0 * x[:, 0]), "xmax": fs.Dirichlet(lambda x, t: 1.0 + t + 0 * x[:, 0])}
    model = fs.HeatModel(p, fs.Material(1.0), bcs, source=lambda x, t, T: x[:, 0] ** 2 - 2 * t, scheme="fo-ssph")
    res = fs.Simulation(model, 1.0, dt=1e-4).run([0.5])
    x = p.x[:, 0]
    assert np.abs(res.at(0.5) - (x**2 * 0.5 + 1)).max() < 2e-3
