"""Positive (M-matrix) stencils, ``scheme="positive"``: signs, exactness, spectra, orders, the paper's cases."""

import numpy as np
import pytest

import fossph as fs
from fossph import exact
from fossph.boundary import BoundarySet
from fossph.errors import InputError
from fossph.material import Conductivity, Material
from fossph.operators.positive import PositiveConduction


def _order(e_coarse, e_fine, n_coarse, n_fine):
    return float(np.log(e_coarse / e_fine) / np.log((n_fine - 1) / (n_coarse - 1)))


def _mixed_walls(dim):
    walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=3.0, t_inf=0.5)}
    if dim >= 2:
        walls.update({"ymin": fs.Flux(0.0), "ymax": fs.Robin(b=2.0)})
    if dim == 3:
        walls.update({"zmin": fs.Flux(1.0), "zmax": fs.Dirichlet(0.0)})
    return walls


def _free_block(model):
    L = model.linear.toarray()
    f = model.free
    return L[np.ix_(f, f)]


# -- signs, exactness, spectrum ----------------------------------------------------------------
SETS = {
    "2d-lattice": lambda: fs.rectangle(15, smoothing=1.1),
    "2d-jitter-0.4d": lambda: fs.rectangle(17, jitter=0.8, seed=4),
    "2d-graded": lambda: fs.rectangle(17, grading=fs.geometry.sine_grading(0.6)),
    "1d-jitter-0.4d": lambda: fs.interval(41, jitter=0.8, seed=2),
    "3d-jitter-0.4d": lambda: fs.box(7, jitter=0.8, seed=1),
}


@pytest.mark.parametrize("name", list(SETS))
def test_weights_are_positive_and_spectrum_in_left_half_plane(name):
    p = SETS[name]()
    model = fs.HeatModel(p, Material(k=2.0, rho=1.0, cp=3.0), _mixed_walls(p.dim), scheme="positive")
    op = model.conduction
    assert op.m_matrix and op.stats["fallback"].size == 0
    assert np.all(op.W.data > 0)  # off-diagonal weights
    L = _free_block(model)
    off = L - np.diag(np.diag(L))
    assert off.min() >= 0.0
    assert np.all(L.sum(axis=1) <= 1e-9 * np.abs(np.diag(L)))  # row sums <= 0 (Dirichlet columns cut)
    ev = np.linalg.eigvals(L)
    radius = np.abs(ev).max()
    assert ev.real.max() <= 1e-10 * radius  # no growing mode, by an independent dense eigen-solve
    # the explicit bound from the diagonal alone contains the whole spectrum (Gershgorin)
    assert radius <= 2.0 * model.diagonal_bound(model.k.constant) * (1 + 1e-12)


def test_shapes_particle_set_has_no_growing_mode():
    pytest.importorskip("shapely")
    from fossph.shapes import Polygon, generate

    poly = Polygon([(0, 0), (1, 0), (1, 1), (0, 1)], holes=[[(0.35, 0.35), (0.65, 0.35), (0.65, 0.65), (0.35, 0.65)]],
                   names="outer", hole_names=["hole"])
    p = generate(poly, 1.0 / 14, jitter=0.3, seed=1)
    walls = {w: (fs.Convection(h=4.0, t_inf=0.0) if i else fs.Dirichlet(1.0)) for i, w in enumerate(p.walls)}
    model = fs.HeatModel(p, Material(k=1.0), walls, scheme="positive")
    assert model.conduction.m_matrix
    ev = np.linalg.eigvals(_free_block(model))
    assert ev.real.max() <= 1e-10 * np.abs(ev).max()


@pytest.mark.parametrize("dim,jitter", [(1, 0.8), (2, 0.8), (3, 0.6)])
def test_exact_for_quadratics_with_flux_walls_and_anisotropy(dim, jitter):
    """sum_j w_ij k (T_j - T_i) - sum_s w_s (q.n)_s equals div(K grad T) for any quadratic T, at
    interior and wall particles alike, when the walls prescribe the exact flux."""
    rng = np.random.default_rng(dim)
    p = fs.block(9 if dim == 3 else 13, dim=dim, jitter=jitter, seed=5)
    kax = np.array([1.0, 3.0, 0.5][:dim])
    C = rng.standard_normal((dim, dim))
    C = C + C.T
    bvec = rng.standard_normal(dim)

    def T(x):
        return 0.3 + x @ bvec + np.einsum("na,ab,nb->n", x, C, x)

    def grad(x):
        return bvec + 2.0 * x @ C

    walls = {}
    for name, wall in p.walls.items():
        normal = wall.normal[0]
        # flux into the body k dT/dn = (K grad T) . n
        walls[name] = fs.Flux(lambda x, t, n=normal: (grad(x) * kax) @ n)
    model = fs.HeatModel(p, Material(k=Conductivity.polynomial(kax)), walls, scheme="positive")
    got = model.conduction.apply(T(p.x), model.k.values(T(p.x)), 0.0)
    want = 2.0 * np.sum(kax * np.diag(C))
    assert np.allclose(got, want, rtol=0, atol=1e-9 * max(1.0, abs(want)))


def test_widening_and_fallback_are_reported():
    p = fs.rectangle(11, jitter=0.8, seed=3)
    walls = {w: fs.Dirichlet(0.0) for w in p.walls}
    b = BoundarySet(p, walls)
    narrow = PositiveConduction(p, b, Material().k.for_dim(2), ~b.dirichlet_mask, radius=1.05)
    assert narrow.stats["widened"] > 0 and narrow.stats["fallback"].size == 0 and narrow.m_matrix
    # a lattice whose walls are not tagged: its edge particles see one side only and no wall
    # column, so no positive stencil exists there; least squares there, reported
    bare = fs.Particles(p.x, p.volume, p.spacing, p.h)
    op = PositiveConduction(bare, BoundarySet(bare, {}), Material().k.for_dim(2))
    edge = np.flatnonzero(p.boundary_mask())
    assert set(op.stats["fallback"]) == set(edge) and not op.m_matrix
    assert f"{edge.size} row(s) found no positive stencil" in op.fallback_text()
    # particles on a line in 2D: too few neighbours for any second-order stencil: refused
    x = np.column_stack([np.linspace(0, 1, 12), np.zeros(12)])
    line = fs.Particles(x, volume=1.0, spacing=1 / 11, h=1 / 11)
    with pytest.raises(fs.errors.ParticleError, match=r"particle 0 at \(0, 0\).*too few neighbours"):
        PositiveConduction(line, BoundarySet(line, {}), Material().k.for_dim(2))


@pytest.mark.parametrize("axis", [0, 1])
def test_anisotropy_ratio_moving_with_temperature(axis):
    """k_x and k_y with different T dependence (the ratio spans 1 to 2.5 over the run): corner tables
    blended per pair. T varies along one axis only, so the steady state is the 1D Kirchhoff profile."""
    beta = [0.0, 0.0]
    beta[axis] = 1.5
    k = Conductivity.polynomial([1.0, 1.0], beta=beta)
    lo, hi = ("xmin", "xmax") if axis == 0 else ("ymin", "ymax")
    errs, models = [], []
    for n in (41, 81):
        p = fs.rectangle(n, jitter=0.6, seed=2)
        walls = {w: fs.Flux(0.0) for w in p.walls}
        walls[lo], walls[hi] = fs.Dirichlet(0.0), fs.Dirichlet(1.0)
        model = fs.HeatModel(p, Material(k=k), walls, scheme="positive")
        assert model.conduction.stats["tables"] == 2 and model.conduction.m_matrix
        want = exact.kirchhoff_steady_1d(p.x[:, axis], 1.0, 1.5, 0.0)
        errs.append(np.abs(fs.steady_state(model) - want).max())
        models.append(model)
    assert errs[1] < 1e-4 and _order(errs[0], errs[1], 41, 81) >= 1.9
    # an explicit run at the bound of the largest corner's diagonal agrees with an implicit one
    model = models[0]
    r1 = fs.Simulation(model, initial=0.0, dt=None).run([0.002]).at(0.002)
    r2 = fs.Simulation(model, initial=0.0, dt=5e-5, integrator="bdf2").run([0.002]).at(0.002)  # ~1e-4 off r1
    assert np.abs(r1 - r2).max() < 5e-3


def test_lattice_classes_are_solved_once():
    p = fs.rectangle(101)
    model = fs.HeatModel(p, Material(), {w: fs.Dirichlet(0.0) for w in p.walls}, scheme="positive")
    st = model.conduction.stats
    assert st["classes"] <= 25 and st["rows"] == 99 * 99
    assert 9 <= st["nnz_per_row"] <= 13


# -- orders -------------------------------------------------------------------------------------
def _sine_error(n, dim, jitter, kax=None, walls="dirichlet", dt=2e-4, t_end=0.05):
    p = fs.block(n, dim=dim, jitter=jitter, seed=3)
    kax = np.ones(dim) if kax is None else np.asarray(kax, dtype=float)
    if walls == "dirichlet":
        bcs = {w: fs.Dirichlet(0.0) for w in p.walls}

        def f(x):
            return np.prod(np.sin(np.pi * x), axis=1)
    else:
        bcs = {w: fs.Flux(0.0) for w in p.walls}

        def f(x):
            return np.prod(np.cos(np.pi * x), axis=1)
    model = fs.HeatModel(p, Material(k=Conductivity.polynomial(kax)), bcs, scheme="positive")
    r = fs.Simulation(model, initial=f, dt=dt, integrator="crank-nicolson").run([t_end])
    e = r.at(t_end) - f(p.x) * np.exp(-np.pi**2 * kax.sum() * t_end)
    return float(np.sqrt(np.mean(e**2)))


@pytest.mark.parametrize("walls", ["dirichlet", "insulated"])
def test_second_order_2d_jitter_0p3d(walls):
    e1, e2 = _sine_error(41, 2, 0.6, walls=walls), _sine_error(81, 2, 0.6, walls=walls)
    assert _order(e1, e2, 41, 81) >= 1.9


def test_second_order_2d_anisotropic():
    e1, e2 = _sine_error(33, 2, 0.6, kax=[1.0, 4.0], dt=5e-5), _sine_error(65, 2, 0.6, kax=[1.0, 4.0], dt=5e-5)
    assert _order(e1, e2, 33, 65) >= 1.9


def test_second_order_3d_jitter_0p2d():
    e1, e2 = _sine_error(17, 3, 0.4, dt=5e-4), _sine_error(25, 3, 0.4, dt=5e-4)
    assert _order(e1, e2, 17, 25) >= 1.9


def test_second_order_case1_1d():
    errs = []
    for n in (21, 41, 81):
        p = fs.interval(n)
        model = fs.HeatModel(p, Material(), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)},
                             scheme="positive")
        r = fs.Simulation(model, initial=0.0, dt=None).run([0.1])
        errs.append(np.sqrt(np.mean((r.at(0.1) - exact.linear_1d(p.x[:, 0], 0.1)) ** 2)))
    assert _order(errs[1], errs[2], 41, 81) >= 1.9


def test_second_order_robin_and_flux_walls_steady():
    """Harmonic T = exp(-x) cos(y): Robin k dT/dn + T = 0 on x = 1, insulated y = 0, Dirichlet elsewhere."""
    def T(x):
        return np.exp(-x[:, 0]) * np.cos(x[:, 1])

    errs = []
    for n in (21, 41):
        p = fs.rectangle(n, jitter=0.4, seed=7)
        walls = {"xmin": fs.Dirichlet(lambda x, t: T(x)), "ymax": fs.Dirichlet(lambda x, t: T(x)),
                 "xmax": fs.Robin(b=1.0), "ymin": fs.Flux(0.0)}
        model = fs.HeatModel(p, Material(), walls, scheme="positive")
        errs.append(np.sqrt(np.mean((fs.steady_state(model) - T(p.x)) ** 2)))
    assert _order(errs[0], errs[1], 21, 41) >= 1.9


def test_nonlinear_steady_state_matches_kirchhoff():
    """Case 4 at steady state: exact by the Kirchhoff transform; Newton with the scheme's Jacobian."""
    beta, gamma = -1.0, 0.3
    errs = []
    for n in (21, 41):
        p = fs.interval(n, jitter=0.4, seed=1)
        model = fs.HeatModel(p, Material(k=Conductivity.polynomial(1.0, beta, gamma)),
                             {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="positive")
        want = exact.kirchhoff_steady_1d(p.x[:, 0], 1.0, beta, gamma)
        errs.append(np.abs(fs.steady_state(model) - want).max())
    assert errs[1] < 1e-3 and _order(errs[0], errs[1], 21, 41) >= 1.9


# -- the paper's cases ---------------------------------------------------------------------------
def test_plate_81_centre_errors():
    case = fs.cases.plate(81, scheme="positive", dt=None)
    sim = fs.Simulation(case.model, initial=0.0, dt=None)
    times = [0.05, 0.5]
    c = sim.run(times).probe([[0.5, 0.5]])[:, 0]
    ex = np.array([exact.plate(np.array([0.5]), np.array([0.5]), t)[0] for t in times])
    err = np.abs(c - ex)
    assert err[0] <= 0.035 and err[1] <= 0.002
    # the scheme's own explicit bound: no eigenvalue solve, and below the paper's 1e-4 here
    assert sim.dt_limit == pytest.approx(1.0 / case.model.diagonal_bound(case.model.k.constant))


def test_case4_close_to_fine_reference():
    pytest.importorskip("skfem")
    from fossph.reference.fem import HeatFEM

    beta, gamma = -1.0, 0.3
    # P2 on 300 elements: within 1e-8 of 1000 elements at t = 0.01
    ref = HeatFEM(1, 300, {"xmin": 0.0, "xmax": 1.0}, k=lambda T: 1 + beta * T + gamma * T * T,
                  dk=lambda T: beta + 2 * gamma * T, order=2).run(0.0, [0.01], dt_max=2e-5, dt_min=1e-7)
    x = fs.interval(101).x
    errors = {}
    for name in ("positive", "fo-ssph"):
        case = fs.cases.nonlinear_1d(beta, gamma, n=101, scheme=name)
        r = fs.Simulation(case.model, initial=0.0, dt=1e-5).run([0.01])
        errors[name] = np.abs(r.at(0.01) - ref.evaluate(x, 0.01)).max()
    assert errors["positive"] <= 2e-3
    assert errors["fo-ssph"] > 5 * errors["positive"]  # the odd-even mode of the two-pass operator


@pytest.mark.parametrize("jitter", [0.0, 0.4])
def test_case2_insulated_top_close_to_fine_reference(jitter):
    pytest.importorskip("skfem")
    times = [0.05, 0.1]
    ref = _case2_reference()
    p = fs.rectangle(51, jitter=jitter, seed=11)
    walls = {w: fs.Dirichlet(1.0) for w in ("xmin", "xmax", "ymin")}
    walls["ymax"] = fs.Flux(0.0)
    model = fs.HeatModel(p, Material(), walls, scheme="positive")
    r = fs.Simulation(model, initial=-1.0, dt=None).run(times)
    inside = ~model.boundaries.dirichlet_mask
    for t in times:
        assert np.abs(r.at(t) - ref.evaluate(p.x, t))[inside].max() <= 1e-3


_REF = {}


def _case2_reference():
    from fossph.reference.fem import HeatFEM

    if "case2" not in _REF:
        # P2 on 40 x 40 cells: within 7e-5 of 64 x 64 at these times
        fem = HeatFEM(2, 40, {"xmin": 1.0, "xmax": 1.0, "ymin": 1.0}, order=2)
        _REF["case2"] = fem.run(-1.0, [0.05, 0.1], dt_max=5e-4, dt_min=1e-6)
    return _REF["case2"]


def test_case_file_selects_positive_scheme(tmp_path):
    from fossph.io.case import CaseFile  # the old path: the test reads fs.io.case below

    case = CaseFile.load(fs.io.case._examples_dir() / "plate.toml",
                         ["scheme.name=positive", "scheme.decay=4", "domain.n=21"])
    model = case.model()
    assert (model.scheme, model.conduction.decay) == ("positive", 4.0)
    with pytest.raises(InputError, match="scheme.radius"):
        CaseFile.load(fs.io.case._examples_dir() / "plate.toml", ["scheme.radius=2"])


def test_stencils_do_not_depend_on_which_rows_are_built():
    """A row built alone (as a parallel rank builds its owned rows) equals the same row built with
    all others, whose class representative may be another particle with the same neighbourhood."""
    p = fs.rectangle((31, 17), upper=(1.5, 1.0))
    walls = {w: fs.Dirichlet(0.0) for w in p.walls}
    walls["ymax"] = fs.Robin(2.0)
    b = BoundarySet(p, walls)
    full = PositiveConduction(p, b, Material().k.for_dim(2), ~b.dirichlet_mask)
    rows = np.array([50, 100, 356, 480, 500])
    part = PositiveConduction(p, b, Material().k.for_dim(2), ~b.dirichlet_mask, rows=rows)
    assert (abs(part.W[rows] - full.W[rows])).max() == 0.0
    assert np.array_equal(part.apply(p.x[:, 0] ** 2, 1.0)[rows], full.apply(p.x[:, 0] ** 2, 1.0)[rows])


@pytest.mark.parametrize("integrator", ["euler", "pc", "rk4", "backward-euler", "bdf2"])
def test_every_integrator_and_a_bit_identical_restart(integrator):
    """Time-dependent Dirichlet and flux walls on a jittered set: each integrator at the scheme's own
    explicit bound (or a fixed implicit step) matches a fine Crank-Nicolson run, and a run restarted
    from its state halfway equals the uninterrupted one bit for bit."""
    p = fs.rectangle(15, jitter=0.6, seed=8)
    walls = {"xmin": fs.Dirichlet(lambda x, t: np.sin(np.pi * x[:, 1]) * (1 + t)), "xmax": fs.Dirichlet(0.0),
             "ymin": fs.Flux(lambda x, t: 0.5 * t), "ymax": fs.Convection(h=2.0, t_inf=0.3)}
    model = fs.HeatModel(p, Material(), walls, scheme="positive")
    implicit = integrator in ("backward-euler", "bdf2")
    dt = 1e-4 if implicit else None
    sim = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    full = sim.run([0.02, 0.04]).at(0.04)
    first = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    first.run([0.02])
    again = fs.Simulation(model, initial=0.0, dt=dt, integrator=integrator)
    again.restore(first.state())
    assert np.array_equal(again.run([0.04]).at(0.04), full)
    ref = fs.Simulation(model, initial=0.0, dt=2e-5, integrator="crank-nicolson").run([0.04]).at(0.04)
    assert np.abs(full - ref).max() < (5e-3 if integrator in ("backward-euler", "euler") else 2e-3)


def test_a_temperature_outside_the_ratios_seen_rebuilds_the_stencils_mid_rate():
    """Adaptive BDF2 on a moving anisotropy ratio: a trial step overshoots the temperatures seen, the
    corner tables are rebuilt inside the rate, and the rate must use the rebuilt stencils (it once
    mixed the old pattern with the new weights: a shape error)."""
    k = Conductivity.polynomial([1.0, 1.0], beta=[0.0, 1.5])
    p = fs.rectangle(41, jitter=0.6, seed=2)
    walls = {w: fs.Flux(0.0) for w in p.walls}
    walls["ymin"], walls["ymax"] = fs.Dirichlet(0.0), fs.Dirichlet(1.0)
    model = fs.HeatModel(p, Material(k=k), walls, scheme="positive")
    nnz = model.conduction.W.nnz
    r1 = fs.Simulation(model, initial=0.0, dt=None).run([0.002]).at(0.002)
    r2 = fs.Simulation(model, initial=0.0, integrator="bdf2", rtol=1e-5).run([0.002]).at(0.002)
    assert model.conduction.W.nnz != nnz  # the stencils were rebuilt during the run
    assert np.abs(r1 - r2).max() < 5e-3
