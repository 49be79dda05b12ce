"""Moving heat sources (fossph.sources): paths, the deposited power, the refusals, the step limit."""

import numpy as np
import pytest

import fossph as fs
from fossph.sources import ExpressionPath, GaussianFlux, GaussianSource, GoldakSource, ScanPath, polyline, step_limit
from fossph.sources.heat import quadrature_weights

MAT = fs.Material(k=1.0, rho=1.0, cp=1.0)


def insulated(p):
    return {w: fs.Flux(0.0) for w in p.walls}


def test_polyline_times_powers_and_off_segments():
    path = polyline([[0, 0], [1, 0], [1, 1]], speed=[2.0, 1.0], power=[1.0, 0.0], start=0.5)
    assert path.t.tolist() == [0.5, 1.0, 2.0]
    np.testing.assert_allclose(path.centre(0.75), [0.5, 0.0])
    assert path.power(0.6) == 1.0 and path.power(1.5) == 0.0 and path.power(0.1) == 0.0 and path.power(2.5) == 0.0
    assert path.max_speed == 2.0  # the travel move (off) does not limit the step
    np.testing.assert_allclose(path.velocity(1.5), [0.0, 1.0])


def test_scan_path_csv(tmp_path):
    f = tmp_path / "scan.csv"
    f.write_text("t,x,y,power\n0,0.1,0.5,100\n0.5,0.9,0.5,0\n# a comment\n0.6,0.9,0.6,50\n1.0,0.1,0.6,0\n")
    path = ScanPath.from_csv(f, dim=2)
    assert path.t.tolist() == [0.0, 0.5, 0.6, 1.0]
    assert path.power(0.2) == 100 and path.power(0.55) == 0 and path.power(0.7) == 50
    f.write_text("0,0.1,0.5,100\n0.5,0.9,0.5,0\n0.4,0.9,0.6,50\n")
    with pytest.raises(fs.InputError, match=r"strictly increasing; row 2 \(t = 0.4\)"):
        ScanPath.from_csv(f, dim=2)
    f.write_text("0,0.1,100\n")
    with pytest.raises(fs.InputError, match="need 4 columns"):
        ScanPath.from_csv(f, dim=2)


@pytest.mark.parametrize("make", [
    lambda path: GaussianSource(path, radius=0.1, power=7.0, eta=0.5),
    lambda path: GoldakSource(path, a_f=0.1, a_r=0.25, b=0.12, c=0.1, power=7.0, eta=0.5),
])
@pytest.mark.parametrize("dim", [2, 3])
def test_deposited_power_is_prescribed(make, dim):
    p = fs.rectangle(31) if dim == 2 else fs.box(17)
    z = [0.5] * (dim - 2) if dim == 3 else []
    path = polyline([[0.05, 0.5, *z], [0.6, 0.5, *z], [0.6, 0.9, *z]], speed=1.0, power=[1.0, 0.0])
    model = fs.HeatModel(p, MAT, insulated(p), source=make(path), scheme="positive")
    w = quadrature_weights(p)
    for t in (0.0, 0.2, 0.54):  # on (the first point: half the Gaussian off the wall)
        np.testing.assert_allclose(w @ model.source_values(t, np.zeros(p.n)), 3.5, rtol=1e-13)
    for t in (0.6, 2.0):  # off: the travel move and after the end
        assert not np.any(model.source_values(t, np.zeros(p.n)))


def test_surface_flux_power_is_prescribed():
    p = fs.box(13)
    path = polyline([[0.2, 0.5, 1.0], [0.8, 0.5, 1.0]], speed=1.0)
    flux = GaussianFlux(path, radius=0.2, power=3.0, wall="zmax").condition(p)
    top = p.walls["zmax"].index
    area = 2 * quadrature_weights(p)[top] / p.spacing[top]
    np.testing.assert_allclose(area.sum(), 1.0)  # the trapezoid weights of the face
    for t in (0.0, 0.3):
        np.testing.assert_allclose(area @ flux.value(p.x[top], t), 3.0, rtol=1e-13)
    # the FO-SSPH walls deposit it: the energy rate is the power
    walls = insulated(p) | {"zmax": flux}
    model = fs.HeatModel(p, MAT, walls, scheme="fo-ssph")
    np.testing.assert_allclose(quadrature_weights(p) @ model.rate(0.3, np.zeros(p.n)), 3.0, rtol=1e-5)


def test_surface_flux_on_an_edge():
    p = fs.rectangle(21)  # 2D: a flux per unit thickness along the edge ymax
    path = polyline([[0.2, 1.0], [0.8, 1.0]], speed=1.0)
    walls = insulated(p) | {"ymax": GaussianFlux(path, radius=0.1, power=2.0, wall="ymax").condition(p)}
    model = fs.HeatModel(p, MAT, walls, scheme="fo-ssph")
    np.testing.assert_allclose(quadrature_weights(p) @ model.rate(0.25, np.zeros(p.n)), 2.0, rtol=1e-10)


def test_goldak_front_and_rear():
    path = polyline([[0.2, 0.5], [0.8, 0.5]], speed=1.0)
    src = GoldakSource(path, a_f=0.1, a_r=0.3, b=0.1, f_f=0.5, f_r=1.5)
    c, u = path.centre(0.1), src.direction(0.1)
    g = src.shape(np.array([c + 0.05 * u, c - 0.15 * u]), c, u)
    np.testing.assert_allclose(g, [5.0 * np.exp(-0.75), 5.0 * np.exp(-0.75)])  # f/a = 5 on both sides
    with pytest.raises(fs.InputError, match="source.f_f \\+ f_r must be 2"):
        GoldakSource(path, a_f=0.1, a_r=0.3, b=0.1, f_f=0.6, f_r=1.0)


def test_refusals_name_the_field():
    p = fs.rectangle(21)  # spacing 0.05
    path = polyline([[0.2, 0.5], [0.8, 0.5]], speed=1.0)
    with pytest.raises(fs.InputError, match="source.radius must be positive"):
        GaussianSource(path, radius=0.0)
    with pytest.raises(fs.InputError, match="source.power must be >= 0"):
        GaussianSource(path, radius=0.1, power=-1.0)
    with pytest.raises(fs.InputError, match=r"source.radius: 0.03 is too narrow for the particle spacing 0.05 "
                                            r"near the path: it must be >= 0.05 \(or the spacing <= 0.03\)$"):
        fs.HeatModel(p, MAT, insulated(p), source=GaussianSource(path, radius=0.03))
    with pytest.raises(fs.InputError, match=r"source.a_r: 0.05 is too narrow .* it must be >= 0.0612 "
                                            r"\(or the spacing <= 0.0408\)"):
        GoldakSource(path, a_f=0.1, a_r=0.05, b=0.1).bind(p)
    out = polyline([[0.2, 0.5], [1.4, 0.5]], speed=1.0)
    with pytest.raises(fs.InputError, match=r"source.path leaves the domain at \(.*\); set leaves = true"):
        GaussianSource(out, radius=0.1).bind(p)
    GaussianSource(out, radius=0.1, leaves=True).bind(p)
    with pytest.raises(fs.InputError, match="path: power must be finite and >= 0; row 1"):
        ScanPath([0, 1, 2], [[0, 0], [1, 0], [1, 1]], power=[1, -2, 0])


class StepLog(fs.Observer):
    def __init__(self):
        self.t = []

    def on_step(self, sim):
        self.t.append(sim.t)


@pytest.mark.parametrize("integrator", ["pc", "backward-euler"])
def test_steps_follow_the_source(integrator):
    p = fs.rectangle(21)
    path = polyline([[0.2, 0.5], [0.8, 0.5]], speed=10.0)
    src = GaussianSource(path, radius=0.1, fraction=0.2)
    model = fs.HeatModel(p, fs.Material(k=1e-3, rho=1.0, cp=1.0), insulated(p), source=src, scheme="positive")
    assert step_limit(model) == pytest.approx(0.2 * 0.1 / 10.0)
    sim = fs.Simulation(model, integrator=integrator)
    assert sim.dt <= 2e-3 * (1 + 1e-12) and sim.dt_limit > 10 * 2e-3
    log = StepLog()
    sim.run([0.05], [log])
    assert np.max(np.diff([0.0, *log.t])) <= 2e-3 * (1 + 1e-9)
    fixed = fs.Simulation(model, integrator=integrator, dt=0.01, adaptive=False) if integrator != "pc" else None
    if fixed is not None:
        assert fixed.dt == pytest.approx(2e-3)


def test_expression_path_speed():
    path = ExpressionPath(lambda t: [0.2 + 0.3 * t, 0.5], end=2.0)
    assert path.max_speed == pytest.approx(0.3)
    assert GaussianSource(path, radius=0.1).max_dt() == pytest.approx(0.25 * 0.1 / 0.3)
    assert path.power(2.5) == 0.0


def test_a_dwell_keeps_its_heading():
    path = ScanPath([0.0, 1.0, 2.0, 3.0], [[0.2, 0.5], [0.6, 0.5], [0.6, 0.5], [0.6, 0.9]])
    src = GoldakSource(path, a_f=0.1, a_r=0.3, b=0.1)
    np.testing.assert_allclose(src.direction(1.5), [1.0, 0.0])  # dwelling at (0.6, 0.5): still heading +x
    np.testing.assert_allclose(src.direction(2.5), [0.0, 1.0])
    assert not np.any(path.velocity(1.5))


def test_a_distributed_model_of_one_rank_takes_a_moving_source_as_serial():
    pytest.importorskip("mpi4py")
    from mpi4py import MPI

    from fossph.parallel.model import DistributedModel

    p = fs.rectangle(11)
    src = GaussianSource(polyline([[0.2, 0.5], [0.8, 0.5]], speed=1.0), radius=0.2, power=3.0)
    serial = fs.HeatModel(p, MAT, insulated(p), source=src, scheme="positive")
    par = DistributedModel(MPI.COMM_SELF, p, MAT, insulated(p), source=src, scheme="positive")
    T = np.linspace(0.0, 1.0, p.n)
    for t in (0.1, 0.35):
        assert np.max(np.abs(par.rate(t, T[par.gid]) - serial.rate(t, T)[par.gid])) <= 1e-12 * np.max(np.abs(serial.rate(t, T)))
    assert par.source.max_dt == serial.source.max_dt
    off = GaussianSource(polyline([[0.2, 0.5], [1.8, 0.5]], speed=1.0), radius=0.2)
    with pytest.raises(fs.InputError, match="^source.path leaves the domain at"):
        DistributedModel(MPI.COMM_SELF, p, MAT, insulated(p), source=off, scheme="positive")
