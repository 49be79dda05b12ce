"""The fourth-order scheme with several materials: one-sided degree-4 rows per material, the flux
balance on shared interface particles, contact conductances on twinned ones; exact layered walls,
measured orders across kinks with conductivity ratios 10 and 1e3, and the refusals."""

import numpy as np
import pytest
from scipy.optimize import brentq

import fossph as fs
from fossph.errors import InputError
from fossph.material import Conductivity
from fossph.materials import regions_from_boxes, split_interface
from fossph.particles import Interface, Particles, Wall
from fossph.stability import GrowthCheck

KS = (1.0, 10.0, 1000.0)


def _slope(hs, errors):
    """Observed order: the least-squares slope of log(error) against log(spacing)."""
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


def _layers(n=31, contact=None):
    """The three-layer wall on [0, 1] (interfaces at 1/3 and 2/3, k = 1, 10, 1000), T = 0 and 1 at the ends."""
    p = regions_from_boxes(fs.interval(n), {"a": ([0.0], [1 / 3]), "b": ([1 / 3], [2 / 3])})
    if contact is not None:
        p = split_interface(p, "a|b")
    mats = fs.Materials({m: fs.Material(k=k) for m, k in zip("abc", KS)}, regions={"a": "a", "b": "b", "c": "rest"},
                        contact=None if contact is None else {"a|b": contact})
    return fs.HeatModel(p, mats, {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="fourth-order")


@pytest.mark.parametrize("contact", [None, 5.0])
def test_three_layer_wall_is_exact(contact):
    """Piecewise linear, the series resistances 1/(3 k) per layer and 1 / h_c at the contact."""
    model = _layers(contact=contact)
    T = fs.steady_state(model)
    R = np.array([1 / (3 * k) for k in KS])
    jump = 0.0 if contact is None else 1.0 / contact
    q = 1.0 / (R.sum() + jump)
    x, mid = model.particles.x[:, 0], model.materials.material_id
    start = np.array([0.0, q * (R[0] + jump), q * (R[0] + jump + R[1])])
    exact = start[mid] + q * (x - np.array([0.0, 1 / 3, 2 / 3])[mid]) / np.array(KS)[mid]
    np.testing.assert_allclose(T, exact, rtol=0, atol=1e-10)
    st = model.conduction.stats
    if contact is None:
        assert st["interface_rows"] == 2 and st["mehrstellen_rows"] > 0
    else:
        assert st["contact_rows"] == 2 and st["interface_rows"] == 1
    assert "interface rows" in model.conduction.describe()[0]


def _kinked(ka, kb):
    """T = f / k + h on a square split at x = 1/2 (k = ka left, kb right): f = (x - 1/2) e^(0.3 x)
    cos(0.7 y) vanishes on the interface, h = cosh(pi y) cos(pi (x - 1/2)) is harmonic with h_x = 0
    there, so T and k T_x are continuous and T_x jumps by kb / ka; the source -lap f is smooth;
    T_y = 0 on y = 0 (the insulated wall meets the interface)."""
    def k(x):
        return np.where(x[:, 0] <= 0.5, ka, kb)

    def T(x):
        f = (x[:, 0] - 0.5) * np.exp(0.3 * x[:, 0]) * np.cos(0.7 * x[:, 1])
        return f / k(x) + np.cosh(np.pi * x[:, 1]) * np.cos(np.pi * (x[:, 0] - 0.5))

    def source(x):
        z, e, c = x[:, 0] - 0.5, np.exp(0.3 * x[:, 0]), np.cos(0.7 * x[:, 1])
        return -((0.6 + 0.09 * z) * e * c - 0.49 * z * e * c)

    return T, source


def _kinked_model(p, ka, kb):
    T, source = _kinked(ka, kb)
    p = regions_from_boxes(p, {"a": ([0.0, 0.0], [0.5, 1.0])})
    mats = fs.Materials({"a": fs.Material(k=ka), "b": fs.Material(k=kb)}, regions={"a": "a", "b": "rest"})
    walls = {w: fs.Dirichlet(lambda x, t: T(x)) for w in p.walls}
    walls["ymin"] = fs.Flux(0.0)
    return fs.HeatModel(p, mats, walls, source=source(p.x), scheme="fourth-order"), T


@pytest.mark.parametrize("ka,kb", [(1.0, 10.0), (1.0, 1e3), (1e3, 1.0)])
def test_steady_order_across_a_lattice_line(ka, kb):
    """Measured: slope 4.7 (rms) / 4.5 (max) for every ratio."""
    ns, errors = (11, 21, 31, 41), []
    for n in ns:
        model, T = _kinked_model(fs.rectangle(n), ka, kb)
        errors.append(np.abs(fs.steady_state(model) - T(model.particles.x)).max())
    assert model.conduction.stats["mehrstellen_rows"] > 0 and model.conduction.stats["interface_rows"] == 40
    assert _slope(1.0 / (np.array(ns) - 1.0), errors) >= 3.0, errors


def test_steady_order_jittered_particles_on_a_straight_interface():
    """+-0.2 d jitter, the particles nearest x = 1/2 moved onto it: all RBF-FD rows, measured slope 4.3."""
    ns, errors = (11, 21, 31, 41), []
    for n in ns:
        p = fs.block(n, dim=2, jitter=0.4, seed=5)
        x = p.x.copy()
        x[np.abs(x[:, 0] - 0.5) < 0.3 / (n - 1), 0] = 0.5
        model, T = _kinked_model(Particles(x, p.volume, p.spacing, p.h, p.walls), 1.0, 1e3)
        errors.append(np.abs(fs.steady_state(model) - T(model.particles.x)).max())
        if n == 11:  # the screen of growing modes finds none
            assert model.conduction.stats["mehrstellen_rows"] == 0
            assert GrowthCheck(model).rate() < 0.0
    assert _slope(1.0 / (np.array(ns) - 1.0), errors) >= 3.0, errors


def _rings(N, a_ring):
    """A disc of radius 1 on concentric rings (spacing 1/N), the ring a_ring the interface 'wire'
    between the core and the insulation (radial normals), the outer ring the wall."""
    xs, ring = [np.zeros((1, 2))], [np.zeros(1, dtype=int)]
    for j in range(1, N + 1):
        m = max(6, int(round(2 * np.pi * j)))
        th = np.arange(m) * 2 * np.pi / m + 0.5 * j
        xs.append(j / N * np.stack([np.cos(th), np.sin(th)], 1))
        ring.append(np.full(m, j))
    x, rg = np.vstack(xs), np.concatenate(ring)
    nrm = x / np.maximum(np.linalg.norm(x, axis=1), 1e-300)[:, None]
    outer, face = np.flatnonzero(rg == N), np.flatnonzero(rg == a_ring)
    n, d = x.shape[0], 1.0 / N
    return Particles(x, np.full(n, d * d), np.full(n, d), np.full(n, 1.3 * d), {"outer": Wall(outer, nrm[outer])},
                     {"core": np.flatnonzero(rg <= a_ring), "ins": np.flatnonzero(rg >= a_ring)},
                     {"wire": Interface(("core", "ins"), face, nrm[face])})


def test_curved_interface_reaches_order_two():
    """A wire (k_w = 101) in insulation (k_i = 11), the interface the circle r = 0.6 with particles on
    it: k T' = -sin r on both sides, T = cos(r) / k + c_s, Dirichlet at r = 1. Measured: slope 4.3
    over N = 10..40 (relative max errors 2.5e-6, 8.9e-8, 2.2e-8, 6.6e-9)."""
    kw, ki = 101.0, 11.0
    Ns, errors = (10, 20, 30), []
    for N in Ns:
        p = _rings(N, int(0.6 * N))
        a = int(0.6 * N) / N

        def T(x, a=a):
            r = np.linalg.norm(x, axis=1)
            ci = -np.cos(1.0) / ki
            return np.where(r <= a, np.cos(r) / kw + np.cos(a) * (1 / ki - 1 / kw) + ci, np.cos(r) / ki + ci)

        r = np.linalg.norm(p.x, axis=1)
        source = np.where(r > 0, (np.sin(r) + r * np.cos(r)) / np.maximum(r, 1e-300), 2.0)
        mats = fs.Materials({"w": fs.Material(k=kw), "i": fs.Material(k=ki)}, regions={"w": "core", "i": "ins"})
        model = fs.HeatModel(p, mats, {"outer": fs.Dirichlet(lambda x, t: T(x))}, source=source, scheme="fourth-order")
        errors.append(np.abs(fs.steady_state(model) - T(p.x)).max() / np.abs(T(p.x)).max())
    assert _slope(1.0 / np.array(Ns), errors) >= 2.0, errors


def _two_layer_mode(ka, kb, Ca, Cb):
    """The slowest mode ``e^(-lam t) X(x)`` of two layers on [0, 1] (interface x = 1/2, T = 0 at the
    ends): X = sin(mu_a x) left, B sin(mu_b (1 - x)) right, mu_s = sqrt(lam C_s / k_s), continuous
    with k X' continuous."""
    def char(lam):
        ma, mb = np.sqrt(lam * Ca / ka), np.sqrt(lam * Cb / kb)
        return ka * ma * np.cos(ma / 2) * np.sin(mb / 2) + kb * mb * np.cos(mb / 2) * np.sin(ma / 2)

    grid = np.linspace(0.1, 400.0, 40001)
    v = char(grid)
    i = int(np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0])
    lam = brentq(char, grid[i], grid[i + 1])
    ma, mb = np.sqrt(lam * Ca / ka), np.sqrt(lam * Cb / kb)
    B = np.sin(ma / 2) / np.sin(mb / 2)
    return lam, lambda x: np.where(x <= 0.5, np.sin(ma * x), B * np.sin(mb * (1.0 - x)))


@pytest.mark.parametrize("kb,Cb", [(10.0, 2.0), (1e3, 4.0)])
def test_transient_order_with_two_capacities(kb, Cb):
    """sdirk4 through the mass operator, the combined interface capacity; measured slope 4.7 (kb = 1e3)."""
    lam, X = _two_layer_mode(1.0, kb, 1.0, Cb)
    ns, errors = (21, 41, 81), []
    for n in ns:
        p = regions_from_boxes(fs.interval(n), {"a": ([0.0], [0.5])})
        mats = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=kb, rho=Cb)}, regions={"a": "a", "b": "rest"})
        model = fs.HeatModel(p, mats, {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(0.0)}, scheme="fourth-order")
        sim = fs.Simulation(model, initial=lambda x: X(x[:, 0]), integrator="sdirk4", rtol=1e-10, atol=1e-12)
        t = 0.5 / lam
        errors.append(np.abs(sim.run([t]).at(t) - np.exp(-lam * t) * X(p.x[:, 0])).max())
    assert _slope(1.0 / (np.array(ns) - 1.0), errors) >= 3.0, errors


def test_interface_rows_combine_both_sides_capacities():
    """theta_a + theta_b = 1 per shared row; the row's capacity is theta_a C_a + theta_b C_b."""
    p = fs.block(11, dim=2, jitter=0.4, seed=2)
    x = p.x.copy()
    x[np.abs(x[:, 0] - 0.5) < 0.03, 0] = 0.5  # jittered, the interface particles on x = 1/2
    p = regions_from_boxes(Particles(x, p.volume, p.spacing, p.h, p.walls), {"a": ([0.0, 0.0], [0.5, 1.0])})
    mats = fs.Materials({"a": fs.Material(k=2.0, rho=3.0), "b": fs.Material(k=20.0, rho=7.0)},
                        regions={"a": "a", "b": "rest"})
    model = fs.HeatModel(p, mats, {w: fs.Flux(0.0) for w in p.walls}, scheme="fourth-order")
    rows = model.conduction.materials
    assert rows is not None and rows.shared.size == 11
    np.testing.assert_allclose(rows.theta.sum(axis=1), 1.0)
    assert np.ptp(rows.theta[:, 0]) > 0.01  # the sides' stencils differ off a lattice
    np.testing.assert_allclose(model.capacity[rows.shared], rows.theta @ np.array([3.0, 7.0]))
    # an insulated box: constants are steady, the row sums vanish
    assert np.abs(model.conduction.apply(np.ones(p.n), model.k.constant)).max() < 1e-9


def test_materials_meeting_between_particles_are_refused():
    p = fs.rectangle(21)  # the box face x = 0.47 lies between lattice lines: no interface particles
    mats = fs.Materials({"a": fs.Material(k=1.0), "b": fs.Material(k=100.0)},
                        regions={"a": ([0.0, 0.0], [0.47, 1.0]), "b": "rest"})
    with pytest.raises(InputError, match=r"scheme 'fourth-order' needs interface particles.*use scheme 'positive'"):
        fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fourth-order")


def _kirchhoff_layers():
    """k_a = 1 + T / 2 on [0, 1/2], k_b = 20 (1 + T / 5) beyond, source 4 sin(2x), T = 0 and 2 at the
    ends: the Kirchhoff variables Phi_s = int k_s are sin(2x) + c1 x + c0_s (one flux k T' both
    sides), c1 from the continuity of T at x = 1/2."""
    Ai = (lambda P: (-1.0 + np.sqrt(1.0 + P)) / 0.5)  # the inverse of Phi_a = T + T^2 / 4
    B, Bi = (lambda T: 20.0 * (T + 0.1 * T ** 2)), (lambda P: (-1.0 + np.sqrt(1.0 + 0.02 * P)) / 0.2)

    def c0b(c1):
        return B(2.0) - np.sin(2.0) - c1

    c1 = brentq(lambda c: Ai(np.sin(1.0) + 0.5 * c) - Bi(np.sin(1.0) + 0.5 * c + c0b(c)), 0.0, 40.0)

    def exact(x):
        return np.where(x <= 0.5, Ai(np.sin(2 * x) + c1 * x), Bi(np.sin(2 * x) + c1 * x + c0b(c1)))

    mats = fs.Materials({"a": fs.Material(k=lambda T: 1.0 + 0.5 * T), "b": fs.Material(k=lambda T: 20.0 * (1.0 + 0.2 * T))},
                        regions={"a": "a", "b": "rest"})
    return mats, exact


def test_conductivity_of_T_per_material_kirchhoff():
    """Each side's rows on its own Kirchhoff variable; measured slope 5.0 (max errors 5.4e-7, 1.6e-8,
    5.1e-10 at 21, 41, 81 particles); the Jacobian is the derivative of the rate."""
    mats, exact = _kirchhoff_layers()
    ns, errors = (21, 41, 81), []
    for n in ns:
        p = regions_from_boxes(fs.interval(n), {"a": ([0.0], [0.5])})
        x = p.x[:, 0]
        model = fs.HeatModel(p, mats, {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(2.0)},
                             source=4.0 * np.sin(2.0 * x), scheme="fourth-order")
        errors.append(np.abs(fs.steady_state(model, guess=2.0 * x) - exact(x)).max())
    assert _slope(1.0 / (np.array(ns) - 1.0), errors) >= 3.0, errors
    op, T = model.conduction, 2.0 * x + 0.3 * np.sin(7.0 * x)
    J, dT = op.jacobian(T, None, None).toarray(), 1e-6
    fd = np.column_stack([(op.apply(T + dT * e, None) - op.apply(T - dT * e, None)) / (2 * dT) for e in np.eye(p.n)])
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-6 * np.abs(J).max())


def test_conductivity_shapes_of_different_temperature_dependence_are_refused():
    p = regions_from_boxes(fs.rectangle(11), {"a": ([0.0, 0.0], [0.5, 1.0])})
    k = Conductivity.polynomial([1.0, 2.0], beta=[1.0, 0.0])  # k_x(T), constant k_y
    mats = fs.Materials({"a": fs.Material(k=k), "b": fs.Material(k=2.0)}, regions={"a": "a", "b": "rest"})
    with pytest.raises(InputError, match=r"materials\.a\.k: scheme 'fourth-order'.*use scheme 'positive'"):
        fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fourth-order")


def test_a_source_in_one_material_combines_on_interface_rows():
    """The insulated wire (a = 0.6, b = 1, q = 5, k_w = 101, k_i = 11, T = 0 at r = b): centre
    ``q a^2 / (4 k_w) [1 + 2 (k_w / k_i) ln(b / a)]``. The source of the combined interface rows is
    ``theta_a q`` (``side_mean``): measured relative centre errors 1.4e-3, 1.0e-4, 7.0e-6 at
    N = 10, 20, 40; the core's q there instead gives 8.7e-2, 4.2e-2, 2.1e-2 (first order)."""
    kw, ki, q = 101.0, 11.0, 5.0
    errors = []
    for N in (10, 20):
        p = _rings(N, int(0.6 * N))
        a = int(0.6 * N) / N
        mats = fs.Materials({"w": fs.Material(k=kw), "i": fs.Material(k=ki)}, regions={"w": "core", "i": "ins"})
        model = fs.HeatModel(p, mats, {"outer": fs.Dirichlet(0.0)}, scheme="fourth-order")
        source = model.conduction.side_mean([q, 0.0])
        face = p.interfaces["wire"].index
        np.testing.assert_allclose(source[face], q * model.conduction.materials.theta[:, 0])
        model = fs.HeatModel(p, mats, {"outer": fs.Dirichlet(0.0)}, source=source, scheme="fourth-order")
        centre = q * a ** 2 / (4 * kw) * (1 + 2 * kw / ki * np.log(1.0 / a))
        errors.append(abs(fs.steady_state(model)[0] - centre) / centre)
    assert errors[1] < 2e-4 and errors[0] / errors[1] > 8.0, errors


def test_contact_conductance_order_across_a_lattice_line():
    """Twinned x = 1/2 (h_c = 3, k = 1 | 1000): T_a = f / k_a + h, T_b = f / k_b + h + G / h_c with
    f = (x - 1/2) e^(0.3 x) cos(pi y / 2), G = e^0.15 cos(pi y / 2) = k T_x on the interface, so
    ``q . n = h_c (T_a - T_b)``; side b's source has the extra ``k_b (pi/2)^2 G / h_c``
    (``side_mean``). Measured slope 4.4 (max errors 1.2e-3, 7.0e-5, 1.1e-5, 2.9e-6)."""
    ka, kb, hc, w = 1.0, 1e3, 3.0, np.pi / 2

    def G(x):
        return np.exp(0.15) * np.cos(w * x[:, 1])

    def T(x):  # side b's value off the interface (the twins get + G / h_c below)
        f = (x[:, 0] - 0.5) * np.exp(0.3 * x[:, 0]) * np.cos(w * x[:, 1])
        h = np.cosh(np.pi * x[:, 1]) * np.cos(np.pi * (x[:, 0] - 0.5))
        return np.where(x[:, 0] <= 0.5, f / ka + h, f / kb + h + G(x) / hc)

    def lapf(x):
        z, e, c = x[:, 0] - 0.5, np.exp(0.3 * x[:, 0]), np.cos(w * x[:, 1])
        return (0.6 + 0.09 * z) * e * c - w * w * z * e * c

    ns, errors = (11, 21, 31), []
    for n in ns:
        p = split_interface(regions_from_boxes(fs.rectangle(n), {"a": ([0.0, 0.0], [0.5, 1.0])}), "a|rest")
        mats = fs.Materials({"a": fs.Material(k=ka), "b": fs.Material(k=kb)}, regions={"a": "a", "b": "rest"},
                            contact={"a|rest": hc})
        walls = {name: fs.Dirichlet(lambda x, t: T(x)) for name in p.walls}  # G = 0 where twins meet ymax
        walls["ymin"] = fs.Flux(0.0)
        plain = fs.HeatModel(p, mats, walls, scheme="fourth-order")
        source = plain.conduction.side_mean([-lapf(p.x), -lapf(p.x) + kb * w * w * G(p.x) / hc])
        model = fs.HeatModel(p, mats, walls, source=source, scheme="fourth-order")
        exact = T(p.x)
        twin = p.interfaces["a|rest"].twin
        exact[twin] += G(p.x[twin]) / hc
        errors.append(np.abs(fs.steady_state(model) - exact).max())
    assert model.conduction.stats["contact_rows"] == 2 * (n - 1)
    assert _slope(1.0 / (np.array(ns) - 1.0), errors) >= 3.0, errors
