"""Element-free Galerkin solver (fossph.efg): MLS shape functions, orders against exact solutions,
the patch test, Nitsche walls, flux/Robin/convection walls, sources, k(T), and the paper's plate."""

import numpy as np
import pytest

from fossph import Material, exact, geometry
from fossph.boundary import Convection, Dirichlet, Flux, Robin
from fossph.efg import EFGProblem, shape_functions
from fossph.efg.mls import group_neighbours
from fossph.errors import InputError
from fossph.material import Conductivity
from fossph.reference.norms import observed_order

PI = np.pi


def l2_error(result, t, exact_f, dim, m=2000, seed=3):
    """RMS error of the EFG field at random points of the unit box (the L2 norm of the error)."""
    pts = np.random.default_rng(seed).random((m, dim))
    return float(np.sqrt(np.mean((result.evaluate(pts, t) - exact_f(pts, t)) ** 2)))


def fitted_order(sizes, errors):
    return observed_order([1.0 / (n - 1) for n in sizes], errors)


# -- shape functions -------------------------------------------------------------------------
@pytest.mark.parametrize("degree", [1, 2])
def test_mls_reproduces_its_basis_and_gradients(degree):
    rng = np.random.default_rng(0)
    g = np.linspace(0, 1, 11)
    nodes = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    nodes[:, :] += 0.02 * rng.standard_normal(nodes.shape)
    R = np.full(len(nodes), 0.1 * (2.5 if degree == 1 else 3.5))
    lo = np.array([[0.3, 0.4], [0.0, 0.0], [0.9, 0.2]])
    hi = lo + 0.1
    idx = group_neighbours(nodes, R, lo, hi)
    pts = lo[:, None, :] + rng.random((3, 6, 2)) * 0.1
    phi, dphi = shape_functions(nodes, R, idx, 0.5 * (lo + hi), pts, degree, 0.1)
    f = (lambda x: 1 + 2 * x[..., 0] - 3 * x[..., 1] + (x[..., 0] * x[..., 1] if degree == 2 else 0))
    fn = np.where(idx >= 0, f(nodes)[np.where(idx >= 0, idx, 0)], 0.0)
    assert np.allclose(phi.sum(-1), 1.0, atol=1e-12)
    assert np.allclose(np.einsum("gqn,gn->gq", phi, fn), f(pts), atol=1e-11)
    grad = np.einsum("gqdn,gn->gqd", dphi, fn)
    gx = 2 + (pts[..., 1] if degree == 2 else 0)
    gy = -3 + (pts[..., 0] if degree == 2 else 0)
    assert np.allclose(grad[..., 0], gx, atol=1e-10) and np.allclose(grad[..., 1], gy, atol=1e-10)
    # and the gradient is the derivative of phi (central differences)
    e = 1e-6
    up = pts.copy()
    up[..., 0] += e
    dn = pts.copy()
    dn[..., 0] -= e
    fd = (shape_functions(nodes, R, idx, 0.5 * (lo + hi), up, degree, 0.1)[0]
          - shape_functions(nodes, R, idx, 0.5 * (lo + hi), dn, degree, 0.1)[0]) / (2 * e)
    assert np.max(np.abs(fd - dphi[:, :, 0])) < 1e-5 * np.max(np.abs(dphi))


def test_too_small_support_is_refused():
    p = geometry.rectangle(6)
    with pytest.raises(InputError, match="support"):
        EFGProblem(p, Material(), {w: Dirichlet(0.0) for w in p.walls}, support=0.9)


# -- orders against exact solutions ----------------------------------------------------------
def run_1d(n, conditions, exact_f, t_end, source=None, dt_factor=0.02, **kw):
    p = geometry.interval(n)
    P = EFGProblem(p, Material(k=1.0), conditions, source=source, **kw)
    res = P.run(lambda x: exact_f(x, 0.0), [t_end], dt=dt_factor / (n - 1))
    return l2_error(res, t_end, exact_f, 1)


def test_order_1d_dirichlet():
    f = (lambda x, t: x[:, 0] + np.sin(PI * x[:, 0]) * np.exp(-PI ** 2 * t))
    sizes = (11, 21, 41)
    errs = [run_1d(n, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, f, 0.1) for n in sizes]
    assert errs[-1] < 1e-5
    assert fitted_order(sizes, errs) >= 1.9, errs


def test_order_1d_flux_and_robin():
    # T = exp(-a^2 t) cos(a x + c): prescribed (time-dependent) flux at x = 0, Robin at x = 1
    a, c = 1.0, 0.3
    f = (lambda x, t: np.exp(-a * a * t) * np.cos(a * x[:, 0] + c))
    conds = {"xmin": Flux(lambda x, t: a * np.sin(c) * np.exp(-a * a * t)),  # k dT/dn = -dT/dx at x = 0
             "xmax": Robin(a * np.tan(a + c))}  # dT/dx + b T = 0 at x = 1
    sizes = (11, 21, 41)
    errs = [run_1d(n, conds, f, 0.5) for n in sizes]
    assert errs[-1] < 1e-5
    assert fitted_order(sizes, errs) >= 1.9, errs


def test_order_1d_source():
    # T = exp(-t) sin(pi x) with G = (pi^2 - 1) exp(-t) sin(pi x)
    f = (lambda x, t: np.exp(-t) * np.sin(PI * x[:, 0]))
    G = (lambda x, t, T: (PI ** 2 - 1) * np.exp(-t) * np.sin(PI * x[:, 0]))
    sizes = (11, 21, 41)
    errs = [run_1d(n, {"xmin": Dirichlet(0.0), "xmax": Dirichlet(0.0)}, f, 0.3, source=G) for n in sizes]
    assert fitted_order(sizes, errs) >= 1.9, errs


def run_2d(n, conditions, exact_f, t_end, k=1.0, dt_factor=0.02, **kw):
    p = geometry.rectangle(n)
    P = EFGProblem(p, Material(k=k), conditions, **kw)
    res = P.run(lambda x: exact_f(x, 0.0), [t_end], dt=dt_factor / (n - 1))
    return l2_error(res, t_end, exact_f, 2)


def test_order_2d_dirichlet_anisotropic():
    kx, ky = 1.0, 2.0
    lam = (kx + ky) * PI ** 2
    f = (lambda x, t: x[:, 0] + 2 * x[:, 1] + np.exp(-lam * t) * np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1]))
    g = Dirichlet(lambda x, t: x[:, 0] + 2 * x[:, 1])
    sizes = (11, 21, 41)
    errs = [run_2d(n, {w: g for w in ("xmin", "xmax", "ymin", "ymax")}, f, 0.05, k=[kx, ky]) for n in sizes]
    assert errs[-1] < 2e-4
    assert fitted_order(sizes, errs) >= 1.9, errs


def test_order_2d_flux_robin_convection():
    # T = exp(-(a^2 + b^2) t) cos(a x + c1) cos(b y + c2); flux walls at x = 0, y = 0,
    # Robin at x = 1, convection (T_inf = 0) at y = 1
    a, b, c1, c2 = 1.0, 0.8, 0.3, 0.2
    lam = a * a + b * b
    f = (lambda x, t: np.exp(-lam * t) * np.cos(a * x[:, 0] + c1) * np.cos(b * x[:, 1] + c2))
    conds = {
        "xmin": Flux(lambda x, t: a * np.sin(c1) * np.cos(b * x[:, 1] + c2) * np.exp(-lam * t)),
        "ymin": Flux(lambda x, t: b * np.sin(c2) * np.cos(a * x[:, 0] + c1) * np.exp(-lam * t)),
        "xmax": Robin(a * np.tan(a + c1)),
        "ymax": Convection(b * np.tan(b + c2), 0.0),
    }
    sizes = (11, 21, 41)
    errs = [run_2d(n, conds, f, 0.1) for n in sizes]
    assert errs[-1] < 1e-4
    assert fitted_order(sizes, errs) >= 1.9, errs


def test_quadratic_basis_third_order_steady():
    # -lap T = G with T = x + y + sin(pi x) sin(pi y) (2D), x + sin(pi x) (1D); measured orders ~3.0
    errs1, errs2 = [], []
    for n in (11, 21, 41):
        p = geometry.interval(n)
        P = EFGProblem(p, Material(), {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, basis="quadratic",
                       source=lambda x, t, T: PI ** 2 * np.sin(PI * x[:, 0]))
        xs = np.linspace(0, 1, 1001)[:, None]
        e = P.shape_matrix(xs) @ P.steady_coefficients() - (xs[:, 0] + np.sin(PI * xs[:, 0]))
        errs1.append(float(np.sqrt(np.mean(e ** 2))))
    assert fitted_order((11, 21, 41), errs1) > 2.7, errs1
    g = Dirichlet(lambda x, t: x[:, 0] + x[:, 1])
    for n in (11, 21):
        p = geometry.rectangle(n)
        P = EFGProblem(p, Material(), {w: g for w in p.walls}, basis="quadratic",
                       source=lambda x, t, T: 2 * PI ** 2 * np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1]))
        xs = np.random.default_rng(1).random((2000, 2))
        e = P.shape_matrix(xs) @ P.steady_coefficients() - (
            xs[:, 0] + xs[:, 1] + np.sin(PI * xs[:, 0]) * np.sin(PI * xs[:, 1]))
        errs2.append(float(np.sqrt(np.mean(e ** 2))))
    assert fitted_order((11, 21), errs2) > 2.7, errs2


def test_3d_box_dirichlet():
    # T = x + exp(-3 pi^2 t) sin(pi x) sin(pi y) sin(pi z) on the unit cube, 4^3 and 5^3 nodes
    # (measured L2 error 5.9e-3 and 1.2e-3)
    f = (lambda x, t: x[:, 0] + np.exp(-3 * PI ** 2 * t) * np.prod(np.sin(PI * x), axis=1))
    errs = []
    for n in (4, 5):
        p = geometry.box(n)
        P = EFGProblem(p, Material(), {w: Dirichlet(lambda x, t: x[:, 0]) for w in p.walls})
        res = P.run(lambda x: f(x, 0.0), [0.02], dt=0.001)
        errs.append(l2_error(res, 0.02, f, 3, m=1000))
    assert errs[1] < 2e-3 and errs[1] < 0.4 * errs[0], errs


# -- patch test, quadrature, Nitsche -----------------------------------------------------------
def patch_error(order, conditions_kind="dirichlet", n=5, jitter=0.3, cells=None):
    p = geometry.lattice([np.linspace(0, 1, n)] * 2, jitter=jitter, seed=4)
    lin = (lambda x, t=0.0: 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1])
    if conditions_kind == "dirichlet":
        conds = {w: Dirichlet(lin) for w in p.walls}
    else:  # flux walls: k dT/dn = -2 at x = 0, +2 at x = 1, -3 at y = 1; Dirichlet at y = 0
        conds = {"xmin": Flux(-2.0), "xmax": Flux(2.0), "ymin": Dirichlet(lin), "ymax": Flux(-3.0)}
    P = EFGProblem(p, Material(k=1.0), conds, order=order, cells=cells)
    T = P.steady_state()
    pts = np.random.default_rng(0).random((500, 2))
    a = P.steady_coefficients()
    return max(float(np.max(np.abs(T - lin(p.x)))), float(np.max(np.abs(P.shape_matrix(pts) @ a - lin(pts)))))


def test_patch_test_linear_field_reproduced_with_enough_quadrature():
    # MLS functions are rational: Gauss quadrature is never exact, so the linear field is reproduced
    # up to the integration error, which vanishes as the quadrature is refined (measured: 2.3e-3 with
    # 2 points per axis on the 4 x 4 lattice cells, 6.8e-4 with 3, 1.1e-5 with 8, 5.5e-8 with 8 on 24 x 24 cells)
    rules = [(2, None), (3, None), (8, None), (8, 24)]
    errs = [patch_error(q, cells=c) for q, c in rules]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-7, errs
    assert errs[0] > 1e3 * errs[-1]  # too few points: the integration error is visible
    assert patch_error(8, jitter=0.0, cells=24) < 1e-8  # regular lattice
    assert patch_error(8, "mixed", cells=24) < 1e-7  # flux walls as boundary integrals


def test_transient_patch_constant_field_stays_constant():
    p = geometry.rectangle(7)
    P = EFGProblem(p, Material(k=2.0, rho=3.0, cp=1.5), {w: Dirichlet(5.0) for w in p.walls})
    res = P.run(5.0, [0.01, 0.1], dt=0.005)
    assert np.max(np.abs(res.temperatures - 5.0)) < 1e-10


def test_nitsche_stiffness_is_symmetric_positive_definite():
    p = geometry.rectangle(9)
    P = EFGProblem(p, Material(k=[1.0, 3.0]), {w: Dirichlet(0.0) for w in p.walls})
    K = P.K.toarray()
    assert np.allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > 0
    assert np.linalg.eigvalsh(P.M.toarray()).min() > 0


def test_too_few_quadrature_points_degrade_accuracy():
    f = (lambda x, t: np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1]) * np.exp(-2 * PI ** 2 * t))
    conds = {w: Dirichlet(0.0) for w in ("xmin", "xmax", "ymin", "ymax")}
    e1 = run_2d(13, conds, f, 0.05, order=1)
    e3 = run_2d(13, conds, f, 0.05, order=3)
    assert e1 > 3 * e3


# -- time integrators, nonlinear k(T) ---------------------------------------------------------
def test_time_methods_second_order():
    f = (lambda x, t: np.sin(PI * x[:, 0]) * np.exp(-PI ** 2 * t))
    p = geometry.interval(21)
    P = EFGProblem(p, Material(), {"xmin": Dirichlet(0.0), "xmax": Dirichlet(0.0)})
    ref = P.run(lambda x: f(x, 0), [0.1], dt=1e-4, method="crank-nicolson").coefficients[0]
    for method in ("bdf2", "crank-nicolson"):
        e = [np.max(np.abs(P.run(lambda x: f(x, 0), [0.1], dt=dt, method=method).coefficients[0] - ref))
             for dt in (0.01, 0.005)]
        assert np.log2(e[0] / e[1]) > 1.8, (method, e)
    e = [np.max(np.abs(P.run(lambda x: f(x, 0), [0.1], dt=dt, method="backward-euler").coefficients[0] - ref))
         for dt in (0.01, 0.005)]
    assert 0.8 < np.log2(e[0] / e[1]) < 1.3


@pytest.mark.parametrize("beta,gamma", [(-1.0, 0.3), (1.0, 1.0)])
def test_nonlinear_conductivity_reaches_kirchhoff_steady_state(beta, gamma):
    p = geometry.interval(41)
    P = EFGProblem(p, Material(k=Conductivity.polynomial(1.0, beta, gamma)),
                   {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)})
    x = p.x[:, 0]
    steady = exact.kirchhoff_steady_1d(x, 1.0, beta, gamma)
    assert np.max(np.abs(P.steady_state() - steady)) < 5e-5  # measured 2.2e-5 and 1.3e-5
    res = P.run(0.0, [0.05, 2.0], dt=[1e-3, 2e-2])
    assert res.info["newton_iterations"] > 0
    assert np.max(np.abs(res.at(2.0) - steady)) < 5e-5


def test_nonlinear_transient_matches_fem_reference():
    pytest.importorskip("skfem")
    from fossph.reference.fem import HeatFEM

    beta, gamma = -1.0, 0.3
    p = geometry.interval(51)
    P = EFGProblem(p, Material(k=Conductivity.polynomial(1.0, beta, gamma)),
                   {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)})
    res = P.run(0.0, [0.05, 0.1], dt=1e-3)
    fem = HeatFEM(1, 100, {"xmin": 0.0, "xmax": 1.0}, k=lambda T: 1 + beta * T + gamma * T * T,
                  dk=lambda T: beta + 2 * gamma * T, order=2).run(0.0, [0.05, 0.1], dt_max=1e-3, dt_min=1e-7)
    xs = np.linspace(0.05, 0.95, 19)[:, None]
    for t in (0.05, 0.1):
        assert np.max(np.abs(res.evaluate(xs, t) - fem.evaluate(xs, t))) < 5e-4  # measured 1.1e-4, 5.3e-5


# -- the paper's plate (Table 2) ----------------------------------------------------------------
def test_plate_81_centre_within_0p1_of_exact_series():
    from fossph.validate import experiments, paper

    res, _ = experiments.efg_plate(81)
    for t in paper.TABLE2_TIMES:
        err = float(res.probe([[0.5, 0.5]], t)[0]) - float(exact.plate(0.5, 0.5, t))
        assert abs(err) < 0.1, (t, err)


# -- input checks ---------------------------------------------------------------------------------
def test_non_box_walls_and_bad_options_are_refused():
    p = geometry.rectangle(5)
    conds = {w: Dirichlet(0.0) for w in p.walls}
    with pytest.raises(InputError, match="basis"):
        EFGProblem(p, Material(), conds, basis="cubic")
    with pytest.raises(InputError, match="order"):
        EFGProblem(p, Material(), conds, order=0)
    P = EFGProblem(p, Material(), conds)
    with pytest.raises(InputError, match="time method"):
        P.run(0.0, [0.1], dt=0.01, method="rk4")


def test_steady_state_without_level_is_refused():
    p = geometry.interval(9)
    P = EFGProblem(p, Material(), {"xmin": Flux(0.0), "xmax": Flux(0.0)})
    with pytest.raises(InputError, match="singular"):
        P.steady_coefficients()
    # but the transient problem is fine: an insulated bar keeps its heat
    res = P.run(lambda x: x[:, 0], [0.5], dt=0.01)
    assert abs(float(res.evaluate(np.linspace(0, 1, 2001)[:, None], 0.5).mean()) - 0.5) < 1e-3


# -- fossph validate: the EFG rows of Tables 2 and 3 -----------------------------------------------
def test_validate_table2_and_table3_efg_rows():
    import dataclasses

    from fossph.validate import QUICK, experiments, report

    cfg = dataclasses.replace(QUICK, table3_sizes=(11, 21), table3_end=0.0005, plate_n=11)
    r3, _ = experiments.run_table3(cfg)
    assert set(r3["efg"]) == set(r3["fossph"]) == {"11", "21"}
    assert all(v > 0 for v in r3["efg"].values())
    assert r3["ratio_efg_fossph"]["21"] == pytest.approx(r3["efg"]["21"] / r3["fossph"]["21"])
    assert r3["paper_ratio_efg_fossph"]["21"] == pytest.approx(0.952 / 0.082)
    r2, _ = experiments.run_plate(cfg)
    assert set(r2["efg"]) == set(r2["exact"])
    assert abs(r2["efg_error"]["0.1"]) < 1.0  # 11 x 11 nodes
    lines: list[str] = []
    report._plate(lines, r2)
    md = "\n".join(lines)
    assert "fossph EFG - exact" in md and f"{r2['efg']['0.1']:.6g}" in md


# -- case files: [scheme] name = "efg" ---------------------------------------------------------
EFG_CASE = """
name = "bar-efg"
exact = "linear-1d"
[domain]
type = "interval"
n = 21
[scheme]
name = "efg"
basis = "linear"
support = 2.5
[material]
rho = 1.0
cp = 1.0
k = 1.0
[initial]
T = 0.0
[boundary.xmin]
type = "dirichlet"
value = 0.0
[boundary.xmax]
type = "dirichlet"
value = 1.0
[time]
end = 0.1
dt = 1e-3
integrator = "bdf2"
output = [0.05, 0.1]
[probes]
mid = [0.5]
"""


def test_case_file_efg_scheme_runs_with_fossph_run(tmp_path):
    import json

    from fossph.app.case import CaseFile
    from fossph.cli import main

    case = CaseFile.from_text(EFG_CASE)
    assert (case.scheme, case.options["support"]) == ("efg", 2.5)
    path = tmp_path / "bar.toml"
    path.write_text(EFG_CASE)
    assert main(["run", str(path), "-o", str(tmp_path / "out"), "-q"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert (summary["status"], summary["scheme"]) == ("completed", "efg")
    assert summary["probes"]["mid"]["max_abs_error"] < 2e-3      # measured 4.5e-5
    assert summary["field_error"]["max_abs"] < 2e-3
    assert {"probes.csv", "fields.pvd", "summary.json", "fossph.log"} <= set(summary["files"])
    with pytest.raises(InputError, match=r"^efg: the \[efg\] table is gone; write \[scheme\] name = \"efg\""):
        CaseFile.from_text(EFG_CASE.replace("[scheme]\nname = \"efg\"", "[efg]"))


@pytest.mark.parametrize("edit,field", [
    (('basis = "linear"', 'basis = "cubic"'), "scheme.basis"),
    (("support = 2.5", "support = -1"), "scheme.support"),
    (("support = 2.5", "quadrature = 0"), "scheme.quadrature"),
    (("support = 2.5", "radius = 3"), "scheme.radius"),
])
def test_case_file_efg_errors_name_the_field(edit, field):
    from fossph.app.case import CaseFile

    with pytest.raises(InputError, match=f"^{field}"):
        CaseFile.from_text(EFG_CASE.replace(*edit))


# -- more conditions: T-dependent source, time-dependent Robin, k(T) with a flux wall, from_model ----------
def test_temperature_dependent_source_newton():
    # T_t = T_xx - T: T = exp(-(pi^2 + 1) t) sin(pi x); G = -T goes through Newton (dG/dT = -1)
    f = (lambda x, t: np.exp(-(PI ** 2 + 1) * t) * np.sin(PI * x[:, 0]))
    p = geometry.interval(21)
    P = EFGProblem(p, Material(), {"xmin": Dirichlet(0.0), "xmax": Dirichlet(0.0)}, source=lambda x, t, T: -T)
    assert not P.linear
    res = P.run(lambda x: f(x, 0.0), [0.2], dt=1e-3)
    assert l2_error(res, 0.2, f, 1) < 5e-6  # measured 1.8e-6
    assert res.info["newton_iterations"] >= 200


def test_time_dependent_robin_and_particle_capacity_match_the_linear_run():
    a, c = 1.0, 0.3
    f = (lambda x, t: np.exp(-a * a * t) * np.cos(a * x[:, 0] + c))
    flux = Flux(lambda x, t: a * np.sin(c) * np.exp(-a * a * t))
    p = geometry.interval(15)
    lin = EFGProblem(p, Material(), {"xmin": flux, "xmax": Robin(a * np.tan(a + c))})
    var = EFGProblem(p, Material(rho=np.full(15, 2.0), cp=0.5),
                     {"xmin": flux, "xmax": Robin(lambda t: a * np.tan(a + c))})
    assert lin.linear and not var.linear
    r1 = lin.run(lambda x: f(x, 0.0), [0.3], dt=2e-3)
    r2 = var.run(lambda x: f(x, 0.0), [0.3], dt=2e-3)
    assert np.max(np.abs(r1.temperatures - r2.temperatures)) < 1e-9


def test_nonlinear_conductivity_with_flux_wall_steady():
    # k = 1 + b T, T(0) = 0, k dT/dx = q at x = 1: Kirchhoff u = T + b T^2 / 2 = q x
    b, q = 0.5, 2.0
    p = geometry.interval(41)
    P = EFGProblem(p, Material(k=Conductivity.polynomial(1.0, b)), {"xmin": Dirichlet(0.0), "xmax": Flux(q)})
    x = p.x[:, 0]
    assert np.max(np.abs(P.steady_state() - (np.sqrt(1 + 2 * b * q * x) - 1) / b)) < 2e-5  # measured 6.5e-6


def test_from_model_solves_the_particle_case():
    from fossph import cases

    case = cases.linear_1d(21)
    P = EFGProblem.from_model(case.model)
    res = P.run(case.initial, [0.1], dt=1e-3)
    x = case.model.particles.x[:, 0]
    assert np.max(np.abs(res.at(0.1)[1:-1] - exact.linear_1d(x[1:-1], 0.1))) < 1e-4  # measured 1.7e-5
