"""A wall condition nonlinear in T (fossph.VariableConvection) on the distributed model: parallel vs
serial temperatures, FO-SSPH and the positive stencils, constant k (so only the wall is nonlinear).

Run under mpiexec: ``mpiexec -n P python nonlinear_walls.py OUT.json``; rank 0 also runs the
serial problem and writes the comparison to OUT.json.
"""

import json
import sys

import numpy as np

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation, world

comm = world()
report = {"ranks": comm.size, "cases": {}}
p = fs.rectangle(17, smoothing=1.3, jitter=0.1, seed=5)
walls = {"xmin": fs.Dirichlet(1.0), "ymin": fs.Flux(0.0),
         "xmax": fs.VariableConvection(h0=2.0, h1=0.5, t_inf=3.0),
         "ymax": fs.VariableConvection(h0=1.0, h1=lambda t: 0.2 + t, t_inf=0.5)}
material = fs.Material(k=1.0)
initial = lambda x: 1.0 + 0.5 * np.sin(3 * x[:, 0]) * x[:, 1]  # noqa: E731
times = [0.005, 0.01]
for name in ("fo-ssph", "positive"):
    model = DistributedModel(comm, p, material, walls, scheme=name)
    res = ParallelSimulation(model, initial).run(times, gather=True)
    if comm.rank == 0:
        serial_model = fs.HeatModel(p, material, walls, scheme=name)
        serial = fs.Simulation(serial_model, initial).run(times)
        diff = np.abs(res.temperatures - serial.temperatures) / np.abs(serial.temperatures).max()
        report["cases"][name] = {"max_rel_diff": float(diff.max()), "steps": [res.steps, serial.steps],
                                   "why": model.operator_why, "moved": float(np.abs(serial.temperatures[-1]
                                                                                     - serial.temperatures[0]).max())}
if comm.rank == 0:
    with open(sys.argv[1], "w") as fh:
        json.dump(report, fh, indent=1)
