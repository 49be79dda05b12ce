"""Phase-change outputs: liquid fraction in the VTK fields, temperatures and the 1D front in the probes;
a plain HeatModel refuses phase-change data."""

import csv

import numpy as np
import pytest

import fossph as fs
from fossph.app.observers import ProbeRecorder, VTKWriter
from fossph.io.vtk import read_series
from fossph.phase import PhaseChangeModel, front_position

MAT = fs.Material(k=1.0, rho=1.0, cp=1.0, latent_heat=1.0, melting_temperature=0.0)


def test_vtk_liquid_fraction_and_probe_front(tmp_path):
    pytest.importorskip("meshio")
    m = PhaseChangeModel(fs.interval(31, 0.0, 1.5), MAT, {"xmin": fs.Dirichlet(1.0), "xmax": fs.Flux(0.0)})
    sim = fs.Simulation(m, initial=0.0)
    rec = ProbeRecorder(tmp_path / "probes.csv", m, {"mid": [0.25]}, every=0)
    res = sim.run([0.1, 0.2], [VTKWriter(tmp_path, m), rec])
    series = read_series(tmp_path)
    f = series[-1][1].point_data["liquid_fraction"]
    np.testing.assert_allclose(f, m.liquid_fraction(res.states[-1]))
    np.testing.assert_allclose(series[-1][1].point_data["temperature"], res.fields[-1] if hasattr(res, "fields")
                               else res.at(0.2))
    rows = list(csv.reader(open(tmp_path / "probes.csv")))
    header = [c.strip() for c in rows[0]]
    assert header[-1] == "front"
    last = [float(c) for c in rows[-1]]
    assert last[-1] == pytest.approx(front_position(m, res.states[-1]))
    assert last[header.index("mid")] == pytest.approx(float(res.probe([[0.25]], 0.2)[0]), abs=1e-12)
    assert 0.0 < last[header.index("mid")] < 1.0  # a temperature, not an enthalpy


def test_heat_model_refuses_phase_change_data():
    with pytest.raises(fs.InputError, match="PhaseChangeModel"):
        fs.HeatModel(fs.interval(11), MAT, {"xmin": fs.Flux(0.0), "xmax": fs.Flux(0.0)})


def test_moving_source_melts_a_track_and_the_energy_closes():
    """A Gaussian source along a line on a 2D plate of a pure substance: a melt pool forms, and the stored
    energy grows by the deposited power to 6e-6 (the source deposits P on the quadrature weights, the positive
    stencils conserve under their own weights, 5 % apart at walls; FO-SSPH in 2D: 1.8e-6)."""
    p = fs.rectangle([31, 16], upper=[1.0, 0.5])
    mat = fs.Material(k=1.0, rho=1.0, cp=1.0, latent_heat=0.5, melting_temperature=0.5)
    src = fs.GaussianSource(fs.polyline([[0.2, 0.25], [0.8, 0.25]], speed=1.0), radius=0.1, power=2.0)
    m = PhaseChangeModel(p, mat, {w: fs.Flux(0.0) for w in p.walls}, source=src, scheme="positive")
    sim = fs.Simulation(m, initial=0.0, integrator="rk4")
    E0 = m.stored_energy(sim.T)
    res = sim.run([0.3])
    f = m.liquid_fraction(res.states[-1])
    assert f.max() == 1.0 and f.min() == 0.0  # a melt pool
    assert m.stored_energy(res.states[-1]) - E0 == pytest.approx(2.0 * 0.3, rel=1e-5)
