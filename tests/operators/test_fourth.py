"""The fourth-order scheme, ``scheme="fourth-order"``: Mehrstellen stencils with a mass operator on
lattices, RBF-FD elsewhere; orders against exact solutions, the plate against quadratic finite
elements, k(T), the consistent start, growing-mode check, integrators, case files."""

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.sparse.linalg import spsolve

import fossph as fs
from fossph.errors import InputError
from fossph.material import Conductivity, Material
from fossph.operators import mehrstellen

#: the Robin coefficient of the manufactured solutions and the wave number that satisfies it:
#: cos(mu x) has k T_x + H T = 0 at x = 1 when mu tan(mu) = H (k = 1 along x)
H = 2.0
MU = brentq(lambda m: m * np.tan(m) - H, 0.1, 1.5)


def _slope(ns, errors):
    """Observed order: the least-squares slope of log(error) against log(1 / spacing)."""
    h = 1.0 / (np.asarray(ns, dtype=float) - 1.0)
    return float(np.polyfit(np.log(h), np.log(errors), 1)[0])


# -- the lattice stencils themselves ----------------------------------------------------------------
@pytest.mark.parametrize("dim,k,shapes", [
    (1, [1.0], [(11,), (21,), (41,)]),
    (2, [1.0, 4.0], [(11, 16), (21, 31), (41, 61)]),  # anisotropic, unequal spacings
    (3, [1.0, 2.0, 0.5], [(9, 13, 9), (17, 25, 17)]),
])
def test_mehrstellen_poisson_is_fourth_order(dim, k, shapes):
    """``L u = M f`` for ``sum_a k_a u_aa = f`` with u = exp(b.x) cos(sum x) and Dirichlet data."""
    b = 0.35 * np.arange(1, dim + 1)
    errors = []
    for shape in shapes:
        axes = [np.linspace(0.0, 1.0, m) for m in shape]
        x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
        lat = mehrstellen.lattice_index(x)
        rows = mehrstellen.interior_rows(lat[0], lat[2])
        L, M = mehrstellen.operators(x, rows, np.array(k), lat)
        e, s = np.exp(x @ b), x.sum(axis=1)
        u = e * np.cos(s)
        f = sum(k[a] * (b[a] ** 2 * e * np.cos(s) - 2 * b[a] * e * np.sin(s) - e * np.cos(s)) for a in range(dim))
        A = L[rows][:, rows].tocsc()
        rhs = (M @ f)[rows] - L[rows][:, ~rows] @ u[~rows]
        errors.append(np.abs(spsolve(A, rhs) - u[rows]).max())
    assert _slope([s[0] for s in shapes], errors) >= 3.9


def test_lattice_detection():
    assert mehrstellen.lattice_index(fs.rectangle((5, 7)).x) is not None
    assert mehrstellen.lattice_index(fs.rectangle(9, jitter=0.4, seed=1).x) is None
    graded = fs.rectangle(9, grading=fs.geometry.sine_grading(0.5))
    assert mehrstellen.lattice_index(graded.x) is None


# -- orders on manufactured steady solutions -------------------------------------------------------
def _factor(a, z, order):
    """The factor of the manufactured solution along axis a and its derivatives (order 0-2)."""
    if a == 0:
        return [np.cos(MU * z), -MU * np.sin(MU * z), -MU * MU * np.cos(MU * z)][order]
    e, c, s = np.exp(0.3 * z), np.cos(0.7 * z), np.sin(0.7 * z)
    return [e * c, e * (0.3 * c - 0.7 * s), e * ((0.09 - 0.49) * c - 0.42 * s)][order]


def _manufactured(dim, kax):
    """T = cos(MU x) prod_(a>0) exp(0.3 x_a) cos(0.7 x_a), its gradient and the source -div(K grad T)."""
    def part(x, a, order):
        out = np.ones(x.shape[0])
        for b in range(dim):
            out = out * _factor(b, x[:, b], order if b == a else 0)
        return out

    def T(x):
        return part(x, 0, 0)

    def grad(x):
        return np.stack([part(x, a, 1) for a in range(dim)], axis=1)

    def source(x):
        return -sum(kax[a] * part(x, a, 2) for a in range(dim))

    return T, grad, source


def _walls(p, dim, kax, T, grad, kind):
    """xmin Dirichlet, xmax Robin (k dT/dn + H T = 0, exact for this T when kax[0] = 1) or Dirichlet;
    the lower walls of the other axes prescribed flux (or Dirichlet), the upper ones Dirichlet."""
    walls = {}
    for name in p.walls:
        a, upper = "xyz".index(name[0]), name.endswith("max")
        if kind == "dirichlet" or upper and a > 0:
            walls[name] = fs.Dirichlet(lambda x, t: T(x))
        elif a == 0:
            walls[name] = fs.Robin(b=H) if upper else fs.Dirichlet(lambda x, t: T(x))
        else:  # inward flux k dT/dn with the outward normal -e_a
            walls[name] = fs.Flux(lambda x, t, a=a: -kax[a] * grad(x)[:, a])
    return walls


def _steady_error(dim, n, jitter, kind, kax=None):
    kax = np.ones(dim) if kax is None else np.asarray(kax, dtype=float)
    T, grad, source = _manufactured(dim, kax)
    p = fs.block(n, dim=dim, jitter=jitter, seed=7)
    model = fs.HeatModel(p, Material(k=Conductivity.polynomial(kax)), _walls(p, dim, kax, T, grad, kind),
                         source=source(p.x), scheme="fourth-order")
    e = fs.steady_state(model) - T(p.x)
    return float(np.sqrt(np.mean(e ** 2))), model


@pytest.mark.parametrize("dim,ns", [(1, (11, 21, 41)), (2, (11, 16, 21, 31)), (3, (11, 13, 15))])
@pytest.mark.parametrize("jitter", [0.0, 0.4])  # +-0.2 d
@pytest.mark.parametrize("kind", ["dirichlet", "flux-robin"])
def test_steady_orders(dim, ns, jitter, kind):
    if dim == 1 and jitter:
        ns = (21, 41, 81)
    errors = [_steady_error(dim, n, jitter, kind)[0] for n in ns]
    assert _slope(ns, errors) >= 3.8, errors


def test_steady_order_anisotropic_flux_walls():
    ns = (11, 16, 21)
    errors = [_steady_error(2, n, 0.0, "flux-robin", kax=[1.0, 4.0])[0] for n in ns]
    assert _slope(ns, errors) >= 3.8, errors


def test_rows_where_the_stencil_families_meet():
    """On a lattice with flux walls the interior rows are compact and the wall rows RBF-FD."""
    _, model = _steady_error(2, 11, 0.0, "flux-robin")
    st = model.conduction.stats
    assert st["lattice"] and st["mehrstellen_rows"] == 9 * 9 and st["rbf_rows"] > 0
    _, jittered = _steady_error(2, 11, 0.4, "flux-robin")
    assert not jittered.conduction.stats["lattice"] and jittered.conduction.stats["mehrstellen_rows"] == 0


# -- transient: the mass operator, the consistent start and sdirk4 -----------------------------------
def test_transient_order_with_flux_and_robin_walls():
    """e^{-lam t} cos(MU x) cos(b y) with insulated xmin/ymin, Robin xmax and Dirichlet ymax."""
    b = 0.9
    lam = MU ** 2 + b ** 2

    def exact(x, t):
        return np.exp(-lam * t) * np.cos(MU * x[:, 0]) * np.cos(b * x[:, 1])

    errors, ns = [], (11, 21)
    for n in ns:
        p = fs.rectangle(n)
        walls = {"xmin": fs.Flux(0.0), "ymin": fs.Flux(0.0), "xmax": fs.Robin(b=H),
                 "ymax": fs.Dirichlet(lambda x, t: exact(x, t))}
        model = fs.HeatModel(p, Material(), walls, scheme="fourth-order")
        sim = fs.Simulation(model, initial=lambda x: exact(x, 0.0), integrator="sdirk4", rtol=1e-9, atol=1e-11)
        e = sim.run([0.1]).at(0.1) - exact(p.x, 0.1)
        errors.append(np.sqrt(np.mean(e ** 2)))
    assert _slope(ns, errors) >= 3.8, errors


def test_consistent_start_integrates_the_jump():
    """``(M C)_ff T_f(0+) = (M C)_ff T_f(0-) - (M C)_fd (T_d(0+) - T_d(0-))`` after the initial field."""
    case = fs.cases.plate(n=11, scheme="fourth-order")
    model = case.model
    T0 = model.initial(0.0)
    f, d = model.free, ~model.free
    M = model.mass.toarray()
    jump = T0[d] - 0.0
    assert np.allclose(M[np.ix_(f, f)] @ T0[f], -M[np.ix_(f, d)] @ jump, rtol=0, atol=1e-10)
    # the correction decays away from the walls, ~10x per spacing: below 2e-3 of the jump (500 C)
    # three spacings in
    inner = np.all((p := model.particles.x) >= 0.3 - 1e-9, axis=1) & np.all(p <= 0.7 + 1e-9, axis=1)
    assert np.abs(T0[inner]).max() <= 1.0 and np.abs(T0[f]).max() >= 20.0


def _skfem_p2_plate(n, times, dt=1e-3):
    """The plate in scikit-fem, quadratic triangles on an n x n node lattice, Crank-Nicolson."""
    import scipy.sparse.linalg as spla
    from skfem import Basis, ElementTriP2, MeshTri, asm
    from skfem.models.poisson import laplace, mass

    cells = (n - 1) // 2
    mesh = MeshTri.init_tensor(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    basis = Basis(mesh, ElementTriP2())
    K, Mm = asm(laplace, basis), asm(mass, basis)
    x, y = basis.doflocs
    top = np.isclose(y, 1.0)
    side = np.isclose(x, 0.0) | np.isclose(x, 1.0) | np.isclose(y, 0.0)
    g = np.where(top & side, 300.0, np.where(top, 500.0, 100.0))
    inner, wall = np.flatnonzero(~(top | side)), np.flatnonzero(top | side)
    c = int(np.argmin(np.hypot(x - 0.5, y - 0.5)))
    u = np.zeros(x.size)
    u[wall] = g[wall]
    A = (Mm + 0.5 * dt * K).tocsr()
    B = (Mm - 0.5 * dt * K).tocsr()
    lu = spla.splu(A[inner][:, inner].tocsc())
    out, t = [], 0.0
    for target in times:
        while t < target - 1e-12:
            u[inner] = lu.solve((B @ u)[inner] - A[inner][:, wall] @ u[wall])
            t += dt
        out.append(u[c])
    return np.array(out)


def test_plate_centre_beats_quadratic_elements():
    """Within 0.05 C at every Table 2 time from 0.05 s on 11^2 particles; on 21^2, within the error
    of scikit-fem's quadratic triangles on the same 21^2 nodes (computed here)."""
    times = [0.05, 0.1, 0.5, 1.0]
    exact = np.array([fs.exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in times])
    errors = {}
    for n in (11, 21):
        case = fs.cases.plate(n=n, scheme="fourth-order")
        sim = fs.Simulation(case.model, initial=0.0, integrator="sdirk4", rtol=1e-4)
        errors[n] = np.abs(sim.run(times).probe([[0.5, 0.5]])[:, 0] - exact).max()
    assert errors[11] <= 0.05
    pytest.importorskip("skfem")
    fem = np.abs(_skfem_p2_plate(21, times) - exact).max()
    assert errors[21] <= fem, (errors, fem)


def test_nonlinear_conductivity_kirchhoff():
    """k(T) through the Kirchhoff variable: the steady state is exact (Phi linear), and the transient
    case 4 converges to a fine quadratic-element reference."""
    beta, gamma = -1.0, 0.3
    case = fs.cases.nonlinear_1d(beta, gamma, n=11, scheme="fourth-order")
    T = fs.steady_state(case.model)
    want = fs.exact.kirchhoff_steady_1d(fs.interval(11).x[:, 0], 1.0, beta, gamma, 0.0, 1.0)
    assert np.abs(T - want).max() <= 1e-12
    pytest.importorskip("skfem")
    from fossph.reference.fem import HeatFEM

    # P2 on 80 elements, BDF2 to dt 2e-4: within 8e-7 of 300 elements and dt 1e-4 at t = 0.1
    ref = HeatFEM(1, 80, {"xmin": 0.0, "xmax": 1.0}, k=lambda T: 1 + beta * T + gamma * T * T,
                  dk=lambda T: beta + 2 * gamma * T, order=2).run(0.0, [0.1], dt_max=2e-4, dt_min=1e-8)
    errors = []
    for n in (11, 21):
        case = fs.cases.nonlinear_1d(beta, gamma, n=n, scheme="fourth-order")
        r = fs.Simulation(case.model, initial=0.0, integrator="sdirk4", rtol=1e-7, atol=1e-9).run([0.1])
        errors.append(np.abs(r.at(0.1) - ref.evaluate(fs.interval(n).x, 0.1)).max())
    assert errors[1] <= 5e-5 and errors[0] / errors[1] >= 2 ** 3


def test_growing_mode_check_on_scattered_particles():
    """The stencils are not positive: the check runs (generalised eigenvalues of L v = lam M C v)
    and finds the rightmost eigenvalue of a dense solve."""
    p = fs.rectangle(13, jitter=0.6, seed=3)
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Flux(0.0), "ymin": fs.Convection(h=3.0, t_inf=0.5),
             "ymax": fs.Robin(b=2.0)}
    model = fs.HeatModel(p, Material(k=2.0, rho=1.0, cp=3.0), walls, scheme="fourth-order")
    sim = fs.Simulation(model, initial=0.0, integrator="sdirk4", rtol=1e-5)
    g = sim.growth_rate()
    f = model.free
    import scipy.linalg as sla

    ev = sla.eigvals(model.stiffness.toarray()[np.ix_(f, f)], model.mass.toarray()[np.ix_(f, f)])
    assert sim.growth_method == "eigenvalues"
    assert g == pytest.approx(ev.real.max(), rel=1e-6)
    assert g < 0


@pytest.mark.parametrize("integrator", ["pc", "rk4", "backward-euler", "crank-nicolson", "bdf2", "sdirk4"])
def test_every_integrator_and_a_bit_identical_restart(integrator):
    """Time-dependent Dirichlet and flux walls: each integrator (explicit ones solve with M C at
    every rate) against a tight sdirk4 run, and a restart halfway equals the uninterrupted run."""
    p = fs.rectangle(9)
    walls = {"xmin": fs.Dirichlet(lambda x, t: np.sin(np.pi * x[:, 1]) * (1 + t)), "xmax": fs.Dirichlet(0.0),
             "ymin": fs.Flux(lambda x, t: 0.5 * t), "ymax": fs.Convection(h=2.0, t_inf=0.3)}
    model = fs.HeatModel(p, Material(), walls, scheme="fourth-order")
    ref = fs.Simulation(model, initial=0.0, integrator="sdirk4", rtol=1e-10, atol=1e-12).run([0.04]).at(0.04)
    explicit = integrator in ("pc", "rk4")
    dt = None if explicit else 1e-4
    sim = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    full = sim.run([0.02, 0.04]).at(0.04)
    tol = {"backward-euler": 2e-3, "pc": 3e-4, "rk4": 3e-4}.get(integrator, 2e-5)
    assert np.abs(full - ref).max() <= tol
    first = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    first.run([0.02])
    state = first.state()
    second = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    second.restore(state)
    assert np.array_equal(second.run([0.04]).at(0.04), full)


def test_options_and_refusals(tmp_path):
    from fossph.app.case import CaseFile
    from fossph.app.examples import examples_dir as _examples_dir

    case = CaseFile.load(_examples_dir() / "plate.toml",
                         ["scheme.name=fourth-order", 'scheme.stencil="rbf-fd"', "domain.n=11"])
    model = case.model()
    assert model.conduction.stats["rbf_rows"] == 81 and model.conduction.stats["mehrstellen_rows"] == 0
    with pytest.raises(InputError, match="scheme.stencil"):
        CaseFile.load(_examples_dir() / "plate.toml", ['scheme.stencil="rbf-fd"'])
    with pytest.raises(InputError, match="uniform tensor lattice"):
        fs.HeatModel(fs.rectangle(9, jitter=0.4, seed=1), Material(),
                     {w: fs.Dirichlet(0.0) for w in "xmin xmax ymin ymax".split()},
                     scheme="fourth-order", options={"stencil": "mehrstellen"})
    k = Conductivity.function([lambda T: 1 + T, lambda T: 2 + 0 * T])  # ratio moves with T
    with pytest.raises(InputError, match="one temperature dependence"):
        fs.HeatModel(fs.rectangle(9), Material(k=k), {w: fs.Dirichlet(0.0) for w in "xmin xmax ymin ymax".split()},
                     scheme="fourth-order")


def test_dirichlet_lattice_pencil_is_symmetric_definite():
    """Compact rows only (Dirichlet walls, anisotropic k): the growing-mode search is skipped, and a
    dense solve confirms every eigenvalue of (M C)^-1 L is real and negative."""
    import scipy.linalg as sla

    p = fs.rectangle((9, 13), upper=(1.0, 1.5))
    walls = {w: fs.Dirichlet(0.0) for w in p.walls}
    model = fs.HeatModel(p, Material(k=Conductivity.polynomial([1.0, 3.0]), rho=2.0, cp=1.5), walls,
                         scheme="fourth-order")
    sim = fs.Simulation(model, initial=1.0, integrator="sdirk4", rtol=1e-5)
    assert sim.growth_rate() == 0.0 and sim.growth_method == "symmetric"
    f = model.free
    ev = sla.eigvals(model.stiffness.toarray()[np.ix_(f, f)], model.mass.toarray()[np.ix_(f, f)])
    assert np.abs(ev.imag).max() <= 1e-9 * np.abs(ev).max() and ev.real.max() < 0


@pytest.mark.parametrize("scheme,walls", [
    ("fourth-order", "dirichlet"),      # the modes of the symmetric-definite pencil
    ("fourth-order", "flux"),           # RBF-FD wall rows: the augmented matrix exponential
    ("positive", "flux"),               # no mass operator
])
def test_exponential_is_exact_in_time(scheme, walls):
    p = fs.rectangle(9)
    bcs = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Dirichlet(0.0), "ymin": fs.Dirichlet(0.5),
           "ymax": fs.Dirichlet(0.0) if walls == "dirichlet" else fs.Convection(h=2.0, t_inf=0.3)}
    model = fs.HeatModel(p, Material(k=2.0, rho=1.0, cp=3.0), bcs, source=1.5, scheme=scheme)
    times = [0.01, 0.1, 1.0]
    ex = fs.Simulation(model, initial=0.0, integrator="exponential").run(times)
    ref = fs.Simulation(model, initial=0.0, integrator="sdirk4", rtol=1e-9, atol=1e-11).run(times)
    assert ex.steps == len(times)
    for t in times:
        assert np.abs(ex.at(t) - ref.at(t)).max() <= 1e-7


def test_exponential_refuses_what_it_cannot_integrate():
    p = fs.rectangle(7)
    moving = {w: fs.Dirichlet(lambda x, t: t) for w in p.walls}
    model = fs.HeatModel(p, Material(), moving, scheme="fourth-order")
    with pytest.raises(InputError, match="time-independent data"):
        fs.Simulation(model, initial=0.0, integrator="exponential").run([0.1])
    nonlinear = fs.HeatModel(p, Material(k=Conductivity.polynomial(1.0, 0.5)), {w: fs.Dirichlet(1.0) for w in p.walls},
                             scheme="fourth-order")
    with pytest.raises(InputError, match="linear problem"):
        fs.Simulation(nonlinear, initial=0.0, integrator="exponential").run([0.1])


@pytest.mark.parametrize("kind", ["dirichlet", "flux-robin"])
def test_graded_lattice_order(kind):
    """Graded lattices (spacing ratio 3) take the RBF-FD rows; fourth order once resolved."""
    T, grad, source = _manufactured(2, np.ones(2))
    errors, ns = [], (31, 41, 61)
    for n in ns:
        p = fs.rectangle(n, grading=fs.geometry.sine_grading(0.5))
        model = fs.HeatModel(p, Material(), _walls(p, 2, np.ones(2), T, grad, kind), source=source(p.x),
                             scheme="fourth-order")
        assert model.conduction.stats["mehrstellen_rows"] == 0
        errors.append(np.sqrt(np.mean((fs.steady_state(model) - T(p.x)) ** 2)))
    assert _slope(ns, errors) >= 3.8, errors


@pytest.mark.parametrize("jitter", [0.0, 0.4])
def test_probes_between_particles_are_high_order(jitter):
    f = lambda x: np.exp(x[:, 0]) * np.sin(2 * x[:, 1])  # noqa: E731
    pts = np.random.default_rng(0).random((100, 2))
    errors = []
    for n in (11, 21):
        p = fs.rectangle(n, jitter=jitter, seed=1)
        model = fs.HeatModel(p, Material(), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="fourth-order")
        errors.append(np.abs(model.interpolate(f(p.x), pts) - f(pts)).max())
        assert np.array_equal(model.interpolate(f(p.x), p.x[:7]), f(p.x[:7]))
    assert np.log2(errors[0] / errors[1]) >= 4.0, errors
