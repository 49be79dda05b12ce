"""Positive stencils across material interfaces: the flux balance of shared interface particles,
contact conductances on twinned ones, the harmonic mean across boundaries without interface
particles, per-particle conductivity, and the M-matrix property (issue 22, item 2)."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import fossph as fs
from fossph.errors import InputError
from fossph.materials import regions_from_boxes, split_interface

XC = 0.5  # the straight interface x = XC of the 2D cases
KA, KB = 1.0, 1000.0  # conductivity ratio 1e3


def _steady(model, source=0.0, exact=None):
    """The steady field from the linear operator: ``L T = -source`` on the free particles, the
    Dirichlet particles at ``exact`` (or the model's values)."""
    L = model.conduction.matrix(model.k.constant).tocsr()
    free = model.free
    T = np.zeros(model.n) if exact is None else np.array(exact, dtype=float)
    if exact is None:
        model.constrain(0.0, T)
    alpha = np.zeros(model.n)
    alpha[free] = model.conduction.apply(np.zeros(model.n), model.k.constant)[free]  # the known fluxes
    b = -np.broadcast_to(source, (model.n,))[free] - alpha[free] - L[free][:, ~free] @ T[~free]
    T[free] = spla.spsolve(L[free][:, free].tocsc(), b)
    return T


def _slab(contact):
    p = regions_from_boxes(fs.interval(31, 0.0, 3.0), {"A": (0.0, 1.0), "B": (1.0, 2.0)})
    if contact is not None:
        p = split_interface(p, "A|B")
    ks = {"A": 1.0, "B": 10.0, "rest": 0.01}
    mats = fs.Materials({m: fs.Material(k=k, rho=1.0, cp=1.0) for m, k in ks.items()},
                        contact=None if contact is None else {"A|B": contact})
    return p, ks, fs.HeatModel(p, mats, {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="positive")


@pytest.mark.parametrize("contact", [None, 2.0])
def test_three_layer_wall_is_exact(contact):
    p, ks, model = _slab(contact)
    T = fs.steady_state(model, solver="direct")
    jump = 0.0 if contact is None else 1.0 / contact
    q = 1.0 / (1 / ks["A"] + 1 / ks["B"] + 1 / ks["rest"] + jump)  # the heat flux through the wall
    x = p.x[:, 0]
    side_a = np.zeros(p.n, dtype=bool)
    side_a[p.regions["A"]] = True
    exact = np.where(side_a, q * x / ks["A"], np.where(
        x <= 2.0 + 1e-12, q / ks["A"] + q * jump + q * (x - 1.0) / ks["B"],
        q / ks["A"] + q * jump + q / ks["B"] + q * (x - 2.0) / ks["rest"]))
    assert np.abs(T - exact).max() < 1e-10
    st = model.conduction.stats
    assert st["interface_rows"] == (2 if contact is None else 1)
    assert st["twinned_rows"] == (0 if contact is None else 2)
    assert model.conduction.m_matrix


def _plate(n, jitter=0.4, seed=3, contact=None, lines=(XC,), boxes=None):
    """Jittered unit square (interior +-0.2 d), the interface lines x = XC (``lines``) and the walls
    on their lines, regions from ``boxes`` (the box A = x <= XC)."""
    pj, p0 = fs.rectangle(n, jitter=jitter, seed=seed), fs.rectangle(n)
    on = np.any(np.abs(p0.x[:, :1] - np.array(lines)[None, :]) < 1e-9, axis=1)
    x = pj.x.copy()
    x[on] = p0.x[on]
    p = regions_from_boxes(fs.Particles(x, pj.volume, pj.spacing, pj.h, pj.walls),
                           boxes or {"A": ((0.0, 0.0), (XC, 1.0))})
    if contact is not None:
        p = split_interface(p, "A|rest")
    return p


def _two_materials(contact=None, cp_b=1.0):
    return fs.Materials({"A": fs.Material(k=KA, rho=1.0, cp=1.0), "rest": fs.Material(k=KB, rho=2.0, cp=cp_b)},
                        contact=None if contact is None else {"A|rest": contact})


@pytest.mark.parametrize("contact", [None, 50.0])
def test_piecewise_linear_across_a_jittered_interface_is_exact(contact):
    # the interface particles on the insulated walls y = 0, 1 combine the wall and interface columns
    p = _plate(21, contact=contact)
    side_a = np.zeros(p.n, dtype=bool)
    side_a[p.regions["A"]] = True
    q = 3.0  # heat flux in +x
    jump = 0.0 if contact is None else q / contact
    x = p.x[:, 0]
    exact = np.where(side_a, 1.0 - q * x / KA, 1.0 - q * XC / KA - jump - q * (x - XC) / KB)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Dirichlet(float(exact[np.argmax(x)])),
             "ymin": fs.Flux(0.0), "ymax": fs.Flux(0.0)}
    model = fs.HeatModel(p, _two_materials(contact), walls, scheme="positive")
    T = _steady(model)
    assert np.abs(T - exact).max() < 1e-10
    assert model.conduction.stats["fallback"].size == 0


def test_piecewise_quadratic_with_anisotropic_materials_is_exact():
    """Each side its own constant Khat: T quadratic on either side, continuous, with k_x dT/dx
    continuous at the interface; the one-sided stencils are exact for quadratics, so is the row."""
    p = _plate(17)
    ka, kb = np.array([1.0, 4.0]), np.array([300.0, 30.0])
    mats = fs.Materials({"A": fs.Material(k=tuple(ka), rho=1.0, cp=1.0), "rest": fs.Material(k=tuple(kb), rho=1.0, cp=1.0)})
    x, y = p.x[:, 0] - XC, p.x[:, 1]
    alpha, gam_a, gam_b, c = 2.0, 1.5, -0.7, 0.3
    beta = ka[0] * alpha / kb[0]
    side_a = np.zeros(p.n, dtype=bool)
    side_a[p.regions["A"]] = True
    common = c * y + y**2
    exact = np.where(side_a, alpha * x + gam_a * x**2, beta * x + gam_b * x**2) + common
    model = fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    source = model.conduction.side_mean([-(2 * ka[0] * gam_a + 2 * ka[1]), -(2 * kb[0] * gam_b + 2 * kb[1])])
    T = _steady(model, source, exact)
    assert np.abs(T - exact).max() < 1e-9
    assert model.conduction.m_matrix


@pytest.mark.parametrize("contact", [None, 5.0])
def test_3d_layers_with_anisotropic_materials_are_exact(contact):
    p = regions_from_boxes(fs.box(7), {"A": ((0.0, 0.0, 0.0), (XC, 1.0, 1.0))})
    if contact is not None:
        p = split_interface(p, "A|rest")
    mats = fs.Materials({"A": fs.Material(k=(1.0, 2.0, 3.0)), "rest": fs.Material(k=(100.0, 50.0, 10.0))},
                        contact=None if contact is None else {"A|rest": contact})
    side_a = np.zeros(p.n, dtype=bool)
    side_a[p.regions["A"]] = True
    x, q = p.x[:, 0], 2.0
    jump = 0.0 if contact is None else q / contact
    exact = np.where(side_a, 1.0 - q * x, 1.0 - q * XC - jump - q * (x - XC) / 100.0)
    walls = {w: fs.Dirichlet(0.0) if w.startswith("x") else fs.Flux(0.0) for w in p.walls}
    model = fs.HeatModel(p, mats, walls, scheme="positive")
    T = _steady(model, 0.0, exact)
    assert np.abs(T - exact).max() < 1e-10 and model.conduction.m_matrix


def _g(x, hc):
    """T = g(x) sin(pi y): g continuous (or jumping by the contact's) with k g' continuous at XC."""
    ga = np.exp(x)
    gb = np.exp(XC) + KA / KB * np.exp(XC) * (x - XC) + np.sin(2 * (x - XC)) ** 2
    if hc is not None:
        gb = gb + KA * np.exp(XC) / hc
    return ga, gb, ga, 8 * np.cos(4 * (x - XC))  # g_a, g_b, g_a'', g_b''


def _manufactured_error(n, contact):
    p = _plate(n, contact=contact)
    side_a = np.zeros(p.n, dtype=bool)
    side_a[p.regions["A"]] = True
    x, sy = p.x[:, 0], np.sin(np.pi * p.x[:, 1])
    ga, gb, ga2, gb2 = _g(x, contact)
    exact = np.where(side_a, ga, gb) * sy
    model = fs.HeatModel(p, _two_materials(contact), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    # the source of each side; at a shared interface particle combined as its row combines the sides
    source = model.conduction.side_mean([-KA * (ga2 - np.pi**2 * ga) * sy, -KB * (gb2 - np.pi**2 * gb) * sy])
    T = _steady(model, source, exact)
    return np.abs(T - exact).max()


@pytest.mark.parametrize("contact", [None, 50.0])
def test_second_order_across_a_conductivity_jump_of_1e3_on_jittered_particles(contact):
    ns = np.array([21, 41, 81])
    errors = np.array([_manufactured_error(n, contact) for n in ns])
    order = np.polyfit(np.log(1.0 / (ns - 1)), np.log(errors), 1)[0]  # log-log slope of the max error
    assert order >= 1.8, (errors, order)
    assert errors[-1] < 1e-4


def _rings(d, a=2.0, b=3.0):
    """Concentric rings of spacing d (a centre particle, ring k at r = k d with round(2 pi r / d)
    particles), the wire (r <= a) and its insulation (r >= a) sharing the ring r = a."""
    nr, na = int(round(b / d)), int(round(a / d))
    xs, vol, ring = [np.zeros((1, 2))], [np.pi * (d / 2) ** 2], [0]
    for k in range(1, nr + 1):
        m = int(round(2 * np.pi * k))
        th = 2 * np.pi * (np.arange(m) + 0.5 * (k % 2)) / m
        xs.append(k * d * np.column_stack([np.cos(th), np.sin(th)]))
        vol += [2 * np.pi * k * d * d / m] * m
        ring += [k] * m
    x, ring = np.vstack(xs), np.array(ring)
    outer, face = np.flatnonzero(ring == nr), np.flatnonzero(ring == na)

    def radial(idx):
        return x[idx] / np.linalg.norm(x[idx], axis=1)[:, None]

    return fs.Particles(x, np.array(vol), d, d, {"outer": fs.Wall(outer, radial(outer))},
                        {"wire": np.flatnonzero(ring <= na), "insulation": np.flatnonzero(ring >= na)},
                        {"surface": fs.Interface(("wire", "insulation"), face, radial(face))})


def test_insulated_wire_centre_temperature():
    a, b, q, h, kw, ki = 2.0, 3.0, 5.0, 7.0, 101.0, 11.0
    exact = q * a**2 / (4 * kw) * (1 + 2 * (kw / ki) * np.log(b / a) + 2 * kw / (b * h))
    errors = []
    for d in (a / 10, a / 20):
        mats = fs.Materials({"wire": fs.Material(k=kw, rho=1.0, cp=1.0), "insulation": fs.Material(k=ki, rho=1.0, cp=1.0)})
        model = fs.HeatModel(_rings(d), mats, {"outer": fs.Convection(h, 0.0)}, scheme="positive")
        assert model.conduction.m_matrix and model.conduction.stats["fallback"].size == 0
        T = _steady(model, model.conduction.side_mean([q, 0.0]))
        errors.append(abs(T[0] / exact - 1.0))
    # measured: 1.64e-3 at a/10 (the same, 1.2e-3 to 1.5e-3, with one conductivity on both sides: the
    # ring particle set and its curved convective wall, not the interface), 4.1e-4 at a/20
    assert errors[0] < 2.5e-3 and errors[1] < 1e-3
    assert np.log2(errors[0] / errors[1]) >= 1.8


def test_m_matrix_and_the_explicit_step_bound_with_interfaces_contacts_and_convection():
    p = _plate(17, contact=True, lines=(XC, 0.75), boxes={"A": ((0.0, 0.0), (XC, 1.0)), "B": ((0.75, 0.0), (1.0, 1.0))})
    mats = fs.Materials({"A": fs.Material(k=KA, rho=1.0, cp=1.0), "rest": fs.Material(k=KB, rho=2.0, cp=3.0),
                         "B": fs.Material(k=30.0, rho=1.0, cp=0.5)}, contact={"A|rest": 20.0})
    walls = {"xmin": fs.Dirichlet(100.0), "xmax": fs.Convection(10.0, 0.0), "ymin": fs.Flux(0.0),
             "ymax": fs.Convection(5.0, 20.0)}
    model = fs.HeatModel(p, mats, walls, scheme="positive")
    c = model.conduction
    assert c.m_matrix and c.stats["interface_rows"] > 0 and c.stats["twinned_rows"] > 0
    L = c.matrix(model.k.constant).toarray()[model.free]
    off = L.copy()
    off[:, model.free] -= np.diag(np.diag(L[:, model.free]))
    assert off.min() >= 0.0
    assert L.sum(axis=1).max() <= 1e-9 * np.abs(L).max()
    # the Gershgorin centres are the diagonal, exactly
    assert np.allclose(c.diagonal_bound(model.k.constant)[model.free], -np.diag(L[:, model.free]), rtol=1e-12)
    # the combined capacity of shared interface particles lies between the two sides'
    C = model.capacity
    for face in (f for f in model.materials.interfaces if f.h_c is None):
        lo = np.minimum(model.materials.side_capacity(face.a), model.materials.side_capacity(face.b))[face.face.index]
        hi = np.maximum(model.materials.side_capacity(face.a), model.materials.side_capacity(face.b))[face.face.index]
        assert np.all((C[face.face.index] >= lo - 1e-12) & (C[face.face.index] <= hi + 1e-12))
    # forward Euler at the bound: I + dt C^-1 L is non-negative with row sums <= 1, so the distance to
    # the steady field in the max norm never grows, and the field stays in the data range
    dt = 1.0 / model.diagonal_bound(model.k.constant)
    steady = _steady(model)
    res = fs.Simulation(model, initial=50.0, dt=dt, integrator="euler").run([m * 200 * dt for m in range(1, 6)])
    gaps = [np.abs(T - steady).max() for T in res.temperatures]
    assert np.all(np.isfinite(res.temperatures)) and np.all(np.diff(gaps) <= 1e-9)
    assert res.temperatures.min() >= -1e-9 and res.temperatures.max() <= 100.0 + 1e-9
    assert gaps[-1] < gaps[0]


def _bodies_in_contact(m, ratio, t, c1=1.0, c2=2.0):
    """Two bodies at 0 and 1 brought into contact at x = 0 (spacings 2/m left, 2/(1.5 m) right): the
    contact temperature ``e_2 / (e_1 + e_2)`` (effusivities ``e = sqrt(k rho c_p)``), erf profiles;
    returns the errors at the contact particle and over all particles at time t."""
    from scipy.special import erf

    k1, k2 = 1.0, ratio
    coords = np.concatenate([np.linspace(-2.0, 0.0, m + 1), np.linspace(0.0, 2.0, int(1.5 * m) + 1)[1:]])
    p = regions_from_boxes(fs.lattice([coords]), {"left": (-2.0, 0.0)})
    mats = fs.Materials({"left": fs.Material(k=k1, rho=1.0, cp=c1), "rest": fs.Material(k=k2, rho=1.0, cp=c2)})
    model = fs.HeatModel(p, mats, {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="positive")
    op = model.conduction
    initial = op.side_mean([0.0, c2]) / op.side_mean([c1, c2])  # the heat of both half cells at the contact
    T = fs.Simulation(model, initial=initial, integrator="euler").run([t]).temperatures[-1]
    e1, e2 = np.sqrt(k1 * c1), np.sqrt(k2 * c2)
    tc = e2 / (e1 + e2)
    x = p.x[:, 0]
    exact = np.where(x < 0, tc * (1 + erf(x / (2 * np.sqrt(k1 / c1 * t)))),
                     tc + (1 - tc) * erf(x / (2 * np.sqrt(k2 / c2 * t))))
    return abs(T[np.argmin(np.abs(x))] - tc), np.abs(T - exact).max()


def test_bodies_brought_into_contact_transient_is_second_order():
    # the combined capacity of the contact particle matters: with the plain mean of both sides' rho c_p
    # the same runs converge at first order only (measured 5.5e-4, 2.7e-4, 1.3e-4 at the contact)
    errs = np.array([_bodies_in_contact(m, 10.0, 0.02) for m in (50, 100, 200)])  # measured 7.7e-4 .. 4.9e-5
    assert np.all(np.log2(errs[:-1, 1] / errs[1:, 1]) >= 1.8), errs
    assert errs[-1, 0] < 1e-6
    hard = np.array([_bodies_in_contact(m, 1000.0, 4e-4) for m in (100, 200)])  # measured 1.2e-2, 3.5e-3
    assert np.log2(hard[0, 1] / hard[1, 1]) >= 1.7 and hard[1, 0] < 1e-4, hard


def test_material_boundary_without_interface_particles_is_smeared_with_the_harmonic_mean():
    p = fs.rectangle(21, jitter=0.4, seed=5)
    mats = fs.Materials({"A": fs.Material(k=1.0, rho=1.0, cp=1.0), "B": fs.Material(k=100.0, rho=1.0, cp=1.0)},
                        regions={"A": lambda x: x[:, 0] < 0.43, "B": "rest"})
    model = fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    c = model.conduction
    assert c.stats["smeared_pairs"] > 0 and c.stats["interface_rows"] == 0 and c.m_matrix
    assert any("smeared" in line and "harmonic" in line for line in c.describe())
    sides = c.sides
    kap, ki, kj = sides.pair_k(np.asarray(model.k.constant)[:, 0], None)
    h = sides.harm
    assert np.allclose(kap[h], 2 * ki[h] * kj[h] / (ki[h] + kj[h])) and np.all(ki[h] != kj[h])
    assert np.allclose(kap[~h], ki[~h]) and np.all(ki[~h] == kj[~h])


def test_per_particle_conductivity_of_one_material():
    p = fs.rectangle(9, jitter=0.3, seed=2)
    model = fs.HeatModel(p, fs.Material(k=(2.0, 3.0), rho=1.0, cp=1.0), {w: fs.Dirichlet(0.0) for w in p.walls},
                         scheme="positive")
    c = model.conduction
    k = np.array([2.0, 3.0])
    A = c.matrix(k)
    B = c.matrix(np.broadcast_to(k, (p.n, 2)).copy())
    assert (A != B).nnz == 0  # uniform per-particle values: the same matrix
    kk = np.column_stack([1.0 + p.x[:, 0], 1.5 * (1.0 + p.x[:, 0])])
    T = np.sin(3 * p.x[:, 0]) + p.x[:, 1] ** 2
    assert np.allclose(c.matrix(kk) @ T, c.apply(T, kk), rtol=1e-12, atol=1e-10)
    J = c.jacobian(T, kk, np.zeros_like(kk)).toarray()
    assert np.allclose(J, c.matrix(kk).toarray(), atol=1e-10)


def test_jacobian_of_temperature_dependent_materials_matches_differences():
    p = _plate(11)
    mats = fs.Materials({"A": fs.Material(k=lambda T: 1.0 + 0.01 * T, rho=1.0, cp=1.0),
                         "rest": fs.Material(k=lambda T: 50.0 + 0.2 * T, rho=1.0, cp=1.0)})
    model = fs.HeatModel(p, mats, {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    c = model.conduction
    T = 10.0 + 20.0 * np.sin(2 * p.x[:, 0]) * np.cos(p.x[:, 1])
    dT = 1e-6 * (1.0 + np.abs(T))
    kp = (model.k.values(T + dT) - model.k.values(T - dT)) / (2.0 * dT)[:, None]
    J = c.jacobian(T, model.k.values(T), kp).toarray()
    v = np.cos(5 * p.x[:, 1])
    eps = 1e-6
    fd = (c.apply(T + eps * v, model.k.values(T + eps * v)) - c.apply(T - eps * v, model.k.values(T - eps * v))) / (2 * eps)
    assert np.allclose(J @ v, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_refusals():
    p = _plate(11)
    moving = fs.Material(k=(lambda T: 1.0 + T, lambda T: 2.0 + 0.5 * T), rho=1.0, cp=1.0)
    with pytest.raises(InputError, match="materials.A.k: scheme 'positive'"):
        fs.HeatModel(p, fs.Materials({"A": moving, "rest": fs.Material(k=1.0, rho=1.0, cp=1.0)}),
                     {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    twinned = split_interface(p, "A|rest")
    one = fs.Material(k=1.0, rho=1.0, cp=1.0)
    with pytest.raises(InputError, match="interfaces.A|rest: scheme 'positive' needs two materials"):
        fs.HeatModel(twinned, fs.Materials({"steel": one}, regions={"steel": "rest"}, contact={"A|rest": 3.0}),
                     {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
