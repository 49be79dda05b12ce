"""Under mpiexec: ParallelSimulation(...).run(..., gather=True) then result.probe(...) equals serial."""
import sys

import numpy as np

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation, world

p = fs.rectangle(21, smoothing=1.1)
walls = {"xmin": fs.Dirichlet(100.0), "xmax": fs.Dirichlet(100.0), "ymin": fs.Dirichlet(100.0),
         "ymax": fs.Dirichlet(500.0)}
material = fs.Material(k=10.0, rho=1.0, cp=10.0)
points = [[0.5, 0.5], [0.25, 0.7], [0.9, 0.1]]
comm = world()
model = DistributedModel(comm, p, material, walls)
for gather in (True, False):
    result = ParallelSimulation(model, initial=0.0, dt=1e-4).run([0.01, 0.02], gather=gather)
    values = result.probe(points)
    one = result.probe(points, time=0.02)
    serial = fs.Simulation(fs.HeatModel(p, material, walls, scheme="fo-ssph"), initial=0.0, dt=1e-4).run([0.01, 0.02])
    expected = serial.probe(points)
    assert values.shape == expected.shape == (2, 3), values.shape
    assert np.max(np.abs(values - expected)) <= 1e-9 * np.max(np.abs(expected)), (values, expected)
    assert np.allclose(one, expected[1], rtol=1e-9)
    if gather:
        assert result.temperatures.shape == (2, p.n)
        assert np.max(np.abs(result.at(0.02) - serial.at(0.02))) <= 1e-9 * 500
if comm.rank == 0:
    print("gather-probe OK")
sys.exit(0)
