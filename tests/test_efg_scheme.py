"""EFG as a conduction-protocol scheme (fossph.efg.scheme.EFGConduction) against EFGProblem: the same
mass, stiffness and wall loads in the protocol's row-normalised form, the same steps, state <-> temperature
hooks, probes, flux and the Jacobian of k(T)."""

import numpy as np
import pytest
import scipy.sparse as sp
from helpers import rod_case

from fossph import Material, geometry
from fossph.boundary import BoundarySet, Convection, Dirichlet, Flux
from fossph.efg import EFGProblem
from fossph.efg.scheme import EFGConduction
from fossph.material import Conductivity

PI = np.pi


def plate(n=9):
    p = geometry.rectangle(n)
    conds = {"xmin": Dirichlet(lambda x, t: 1.0 + x[:, 1]), "xmax": Flux(2.0), "ymin": Convection(3.0, 0.5),
             "ymax": Dirichlet(0.0)}
    return p, conds


def operator(p, conds, k=1.5, **options):
    return EFGConduction(p, BoundarySet(p, conds), Material(k=k).k, np.ones(p.n, bool), "cubic", options)


def test_row_normalised_mass_stiffness_and_load_are_the_galerkin_ones():
    p, conds = plate()
    op = operator(p, conds)
    P = EFGProblem(p, Material(k=1.5), conds)
    m = np.asarray(P.M.sum(axis=1)).ravel()
    assert np.allclose(op.mass.sum(axis=1), 1.0)                        # rows sum to one
    assert abs(sp.diags(m) @ op.mass - P.M).max() < 1e-12
    assert abs(sp.diags(m) @ op.matrix(np.array([1.5, 1.5])) + P.K).max() < 1e-9
    assert np.allclose(m * op.constant(None, 0.0), P.load(0.0), atol=1e-12)
    a = np.random.default_rng(0).random(p.n)
    assert np.allclose(op.apply(a, None, 0.3), op.matrix(None, 0.3) @ a + op.constant(None, 0.3))
    assert np.allclose(op.apply(a, None, 0.3, homogeneous=True), op.matrix(None, 0.3) @ a)
    assert op.free.all() and op.describe()[0].startswith("EFG: 81 nodes")


def test_protocol_steps_reproduce_the_efg_run():
    # backward Euler in the protocol's form, M C_p (a1 - a0) / h = apply(a1), against EFGProblem.run
    p, conds = plate()
    cp = 4.0
    op = operator(p, conds)
    P = EFGProblem(p, Material(k=1.5, cp=cp), conds)
    a = op.project(np.full(p.n, 0.5))
    h, L = 0.01, op.matrix(None)
    A = sp.csc_matrix(cp * op.mass / h - L)
    for step in range(1, 11):
        a = sp.linalg.spsolve(A, cp * op.mass @ a / h + op.constant(None, step * h))
    res = P.run(0.5, [0.1], dt=h, method="backward-euler")
    assert np.allclose(a, res.coefficients[-1], rtol=1e-9, atol=1e-9)
    assert np.allclose(op.temperatures(a), res.at(0.1), atol=1e-9)


def test_state_and_temperatures_probes_and_flux_of_a_linear_field():
    p = geometry.rectangle(11, jitter=0.3, seed=2)
    f = (lambda x: 2.0 + 3.0 * x[:, 0] - x[:, 1])
    op = operator(p, {w: Dirichlet(0.0) for w in p.walls}, k=2.0)
    T = f(p.x)
    a = op.project(T)
    assert np.allclose(op.temperatures(a), T, atol=1e-10)
    pts = np.array([[0.31, 0.77], [0.5, 0.5], [0.93, 0.02]])
    assert np.allclose(op.interpolate(a, pts), f(pts), atol=1e-9)   # MLS reproduces linear fields
    assert np.allclose(op.flux(a), np.array([-6.0, 2.0]), atol=1e-8)


def test_jacobian_of_a_temperature_dependent_conductivity():
    p = geometry.rectangle(7)
    conds = {"xmin": Dirichlet(1.0), "xmax": Flux(-0.5), "ymin": Flux(0.0), "ymax": Convection(2.0, 0.0)}
    op = EFGConduction(p, BoundarySet(p, conds), Conductivity.polynomial(1.0, 0.5, 0.2), np.ones(p.n, bool),
                       "cubic", {})
    a = op.project(1.0 + 0.3 * np.sin(PI * p.x[:, 0]))
    J = op.jacobian(a, None, None, 0.0).toarray()
    e = 1e-6
    fd = np.column_stack([(op.apply(a + e * np.eye(p.n)[j]) - op.apply(a - e * np.eye(p.n)[j])) / (2 * e)
                          for j in range(p.n)])
    assert np.max(np.abs(J - fd)) < 1e-6 * np.max(np.abs(J))


def test_on_a_polygon_with_a_hole():
    shapes = pytest.importorskip("fossph.shapes")
    dom = shapes.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)], holes=[shapes.circle((0, 0), 0.4)], names="outer",
                         hole_names=["hole"])
    p = shapes.generate(dom, 0.2)
    op = operator(p, {"outer": Dirichlet(1.0), "hole": Flux(0.0)})
    # the steady state of apply(a) = 0 is T = 1 (Nitsche walls reproduce constants exactly)
    a = sp.linalg.spsolve(sp.csc_matrix(op.matrix(None)), -op.constant(None))
    assert np.allclose(op.temperatures(a), 1.0, atol=1e-10)
    assert op.stats["cells"] > p.n   # triangles


# -- through HeatModel / Simulation: scheme="efg" like every other scheme --------------------------------
A, B = 1.3, 0.9
RATE = A * A + B * B


def exact(x, t):
    return np.exp(-RATE * t) * np.sin(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1])


def hole_flux(x, t):
    e = np.exp(-RATE * t)
    g = np.column_stack([e * A * np.cos(A * x[:, 0] + 0.4) * np.cos(B * x[:, 1]),
                         -e * B * np.sin(A * x[:, 0] + 0.4) * np.sin(B * x[:, 1])])
    return -np.einsum("pd,pd->p", g, x) / np.hypot(x[:, 0], x[:, 1])   # k dT/dn, n = -x/r into the hole


@pytest.mark.parametrize("integrator", ["bdf2", "crank-nicolson", "backward-euler", "sdirk4"])
def test_heat_model_with_scheme_efg_on_a_disc_with_a_hole(integrator):
    import fossph as fs

    shapes = pytest.importorskip("fossph.shapes")
    dom = shapes.Polygon(shapes.circle((0, 0), 1.0), holes=[shapes.circle((0, 0), 0.4)], names="outer",
                         hole_names=["hole"])
    spacings = (0.2, 2 / 14, 0.1) if integrator == "bdf2" else (0.2,)
    errors = []
    for d in spacings:
        p = shapes.generate(dom, d)
        model = fs.HeatModel(p, fs.Material(k=1.0), {"outer": fs.Dirichlet(exact), "hole": fs.Flux(hole_flux)},
                             scheme="efg")
        assert model.free.all() and model.mass is not None
        res = fs.Simulation(model, lambda x: exact(x, 0.0), integrator=integrator, dt=0.1 * d).run([0.1, 0.2])
        assert res.states is not None
        assert np.allclose(res.at(0.2), model.temperatures(res.states[-1]))
        errors.append(model.conduction.problem.l2_error(res.states[-1], exact, 0.2))
        # probes through the shape functions
        pt = np.array([[0.7, 0.1]])
        assert abs(res.probe(pt, 0.2)[0] - exact(pt, 0.2)[0]) < (2e-3 if integrator != "backward-euler" else 5e-3)
    # the same discretisation as EFGProblem.run (tests/shapes/test_efg_shapes.py): L2 1.04e-3 at d = 0.2
    assert errors[0] < (1.2e-3 if integrator != "backward-euler" else 2.5e-3), errors
    if len(errors) > 1:
        from fossph.reference.norms import observed_order

        assert observed_order(spacings, errors) >= 1.9, errors   # measured 1.95


HOLE_CASE = """
name = "hole-efg"
[domain]
type = "polygon"
vertices = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
holes = [{{center = [0, 0], radius = 0.4}}]
hole_names = ["hole"]
spacing = {d}
[scheme]
name = "efg"
[material]
k = 1.0
rho = 1.0
cp = 1.0
[initial]
T = "sin(1.3*x+0.4)*cos(0.9*y)"
[boundary.outer]
type = "dirichlet"
value = "exp(-2.5*t)*sin(1.3*x+0.4)*cos(0.9*y)"
[boundary.hole]
type = "flux"
value = "-exp(-2.5*t)*(1.3*cos(1.3*x+0.4)*cos(0.9*y)*x - 0.9*sin(1.3*x+0.4)*sin(0.9*y)*y)/sqrt(x*x+y*y)"
[time]
end = 0.2
dt = {dt}
integrator = "bdf2"
output = [0.1, 0.2]
[probes]
a = [0.7, 0.1]
"""


def test_fossph_run_with_scheme_efg_on_a_square_with_a_hole_writes_every_output_and_converges(tmp_path):
    import json

    meshio = pytest.importorskip("meshio")
    pytest.importorskip("shapely")
    from fossph.cli import main
    from fossph.reference.norms import observed_order

    spacings = (0.2, 2 / 14, 0.1)
    rms = []
    for k, d in enumerate(spacings):
        case = tmp_path / f"hole{k}.toml"
        case.write_text(HOLE_CASE.format(d=d, dt=0.1 * d))
        out = tmp_path / f"out{k}"
        assert main(["run", str(case), "-o", str(out), "-q"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert (summary["status"], summary["scheme"]) == ("completed", "efg")
        assert {"fields.pvd", "fields_000002.vtu", "probes.csv", "summary.json", "fossph.log"} <= set(summary["files"])
        mesh = meshio.read(out / "fields_000002.vtu")
        x, T = mesh.points[:, :2], mesh.point_data["temperature"]
        rms.append(float(np.sqrt(np.mean((T - exact(x, 0.2)) ** 2))))
        probe = summary["probes"]["a"]
        assert abs(probe["values"][-1] - exact(np.array([[0.7, 0.1]]), 0.2)[0]) < 2e-3
    # measured 5.79e-4, 2.90e-4, 1.44e-4: order 2.01 (rms over the particles of the written field)
    assert observed_order(spacings, rms) >= 1.9, rms


def test_a_case_file_naming_efg_and_no_integrator_gets_bdf2():
    from fossph.app.case import CaseFile
    from fossph.operators.registry import default_integrator

    text = rod_case(11, 0.1, tail='dt = 1e-3\n[scheme]\nname = "efg"\n')
    assert (CaseFile.from_text(text).integrator, default_integrator("efg"), default_integrator("auto")) == (
        "bdf2", "bdf2", "pc")
    named = text.replace("dt = 1e-3", 'dt = 1e-3\nintegrator = "crank-nicolson"')
    assert CaseFile.from_text(named).integrator == "crank-nicolson"


def test_the_data_range_check_reads_the_temperatures_not_the_coefficients(tmp_path):
    """The plate (500 C top, 100 C sides: discontinuous corner data) with EFG and BDF2 at the default
    step: its MLS coefficients overshoot the data range (-607 to 603) where its field does not; the
    maximum-principle check stopped the run at the first step as unstable."""
    from fossph.cli import main

    args = ["run", "plate", "-o", str(tmp_path / "out"), "-q", "--set", "domain.n=21", "--set", 'scheme.name="efg"',
            "--set", 'time.integrator="bdf2"', "--set", "time.end=0.001", "--set", "time.output=[0.0001, 0.001]",
            "--set", "output.vtk=false", "--set", "output.plots=false"]
    assert main(args) == 0
