"""Radiation walls (fossph.Radiation, fossph.ConvectionRadiation, a field in C) on the distributed
model: parallel vs serial temperatures, FO-SSPH and the positive stencils; then a field below
absolute zero at a radiating wall, refused alike on every rank.

Run under mpiexec: ``mpiexec -n P python radiation_walls.py OUT.json``; rank 0 also runs the serial
problem and writes the comparison to OUT.json.
"""

import json
import sys

import numpy as np

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation, world

comm = world()
report = {"ranks": comm.size, "cases": {}, "refusals": []}
p = fs.rectangle(13, smoothing=1.3, jitter=0.1, seed=5)
walls = {"xmin": fs.Dirichlet(400.0), "ymin": fs.Flux(0.0),
         "xmax": fs.Radiation(emissivity=0.8, t_surroundings=20.0, unit="C"),
         "ymax": fs.ConvectionRadiation(h=5.0, t_inf=20.0, emissivity=lambda t: 0.5 + t, unit="C")}
material = fs.Material(k=1.0)
initial = lambda x: 20.0 + 300.0 * x[:, 1]  # noqa: E731
times = [0.005, 0.01]
for name in ("fo-ssph", "positive"):
    model = DistributedModel(comm, p, material, walls, scheme=name)
    res = ParallelSimulation(model, initial).run(times, gather=True)
    if comm.rank == 0:
        serial = fs.Simulation(fs.HeatModel(p, material, walls, scheme=name), initial).run(times)
        diff = np.abs(res.temperatures - serial.temperatures) / np.abs(serial.temperatures).max()
        report["cases"][name] = {"max_rel_diff": float(diff.max()), "steps": [res.steps, serial.steps],
                                 "moved": float(np.abs(serial.temperatures[-1] - serial.temperatures[0]).max())}
model = DistributedModel(comm, p, material, walls, scheme="fo-ssph")
try:
    ParallelSimulation(model, lambda x: np.where(x[:, 0] > 0.99, -300.0, 20.0)).run(times)
    message = None
except fs.NumericalError as err:
    message = str(err)
messages = comm.gather(message, root=0)
if comm.rank == 0:
    report["refusals"] = messages
    with open(sys.argv[1], "w") as fh:
        json.dump(report, fh, indent=1)
