"""Timing, not a test: ``mpiexec -n P python scaling.py N [STEPS]``: a 3D N^3 box (nonlinear k,
mixed walls), seconds per predictor-corrector step, set-up time and halo bytes per step per rank.
Run with P = 1 (serial fossph.HeatModel for reference, and the distributed model on one rank)
and P = 2, 3, ... to read strong scaling; scale N^3 with P for weak scaling."""

import sys
import time

from problems import problem

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation, world

n, steps = int(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 20
comm = world()
p, material, walls, source, initial = problem(3, n, jitter=0.0)
t0 = time.perf_counter()
model = DistributedModel(comm, p, material, walls, source=source)
t1 = time.perf_counter()
sim = ParallelSimulation(model, initial, dt=1e-5)
sim.advance_to(1e-5)  # warm up
b0, t2 = model.halo.bytes_sent, time.perf_counter()
sim.advance_to((steps + 1) * 1e-5)
comm.Barrier()
t3 = time.perf_counter()
per_step = comm.allreduce(t3 - t2) / comm.size / steps
halo_bytes = comm.gather((model.halo.bytes_sent - b0) / steps, root=0)
owned = comm.gather(model.n, root=0)
halos = comm.gather(int(model.domain.halo.size), root=0)
if comm.rank == 0:
    line = (f"P={comm.size} N={p.n}: set-up {t1 - t0:.2f} s, {per_step * 1e3:.2f} ms/step, owned {min(owned)}-{max(owned)}, "
            f"halo {min(halos)}-{max(halos)} particles, halo bytes sent/step/rank {min(halo_bytes):.0f}-{max(halo_bytes):.0f}")
    if comm.size == 1:
        s = fs.Simulation(fs.HeatModel(p, material, walls, source=source, scheme="fo-ssph"), initial, dt=1e-5)
        s.advance_to(1e-5)
        t4 = time.perf_counter()
        s.advance_to((steps + 1) * 1e-5)
        line += f"; serial HeatModel {(time.perf_counter() - t4) / steps * 1e3:.2f} ms/step"
    print(line)
