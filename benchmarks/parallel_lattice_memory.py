"""Memory of parallel set-up, not a test: ``mpiexec -n P python benchmarks/parallel_lattice_memory.py N MODE``.

A 2D N x N rectangle (graded x, jitter, nonlinear k, mixed walls) set up as a DistributedModel,
MODE ``lattice`` (DistributedModel.from_lattice: each rank generates its own particles) or
``replicated`` (the global particle set on every rank), or ``serial`` (fossph.HeatModel, one
process). Prints per rank: peak traced numpy/Python allocation during particle generation and
model set-up (tracemalloc), in bytes per global particle, and the peak RSS of the process.
"""

import resource
import sys
import tracemalloc

import numpy as np

import fossph as fs
from fossph.geometry import axis_coordinates, lattice

n, mode = int(sys.argv[1]), sys.argv[2]
coords = [axis_coordinates(n, 0.0, 1.0, fs.sine_grading(0.3)), axis_coordinates(n, 0.0, 1.0)]
walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.3),
         "ymax": fs.Robin(b=0.7)}
k = fs.Conductivity.polynomial(theta=[1.0, 0.8], beta=0.3, gamma=0.1)
material = fs.Material(k=k, rho=1.0, cp=1.0)
N = n * n
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if mode != "serial":
    from fossph.parallel import DistributedModel, world
    comm = world()
# particle generation alone: this rank's block + halo, or the whole lattice
tracemalloc.start()
if mode == "lattice":
    from fossph.kernels import get_kernel
    from fossph.parallel.lattice import LatticePartition

    part = LatticePartition(coords, comm.size, comm.rank, get_kernel("cubic", 2).support, 1.3, 0.1, 1)
    gen_n = part.particles.n
else:
    part = lattice(coords, smoothing=1.3, jitter=0.1, seed=1)
    gen_n = part.n
gen_cur, gen_peak = tracemalloc.get_traced_memory()
del part
tracemalloc.stop()
tracemalloc.start()
if mode == "lattice":
    model = DistributedModel.from_lattice(comm, coords, material, walls, smoothing=1.3, jitter=0.1, seed=1)
elif mode == "replicated":
    p = lattice(coords, smoothing=1.3, jitter=0.1, seed=1)
    model = DistributedModel(comm, p, material, walls)
else:
    p = lattice(coords, smoothing=1.3, jitter=0.1, seed=1)
    model = fs.HeatModel(p, material, walls, scheme="fo-ssph")
T = np.zeros(model.n)
model.rate(0.0, T)
cur, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
local = model.local_particles.n if mode != "serial" else N
line = (f"{mode} N={N}: generation: {gen_n} particles, held {gen_cur / 2**20:.1f} MiB, peak "
        f"{gen_peak / 2**20:.1f} MiB ({gen_peak / N:.0f} B per global particle); set-up + one rate: local "
        f"{local} ({local / N:.3f} of N), held {cur / 2**20:.0f} MiB ({cur / local:.0f} B/local particle), peak "
        f"{peak / 2**20:.0f} MiB ({peak / local:.0f} B/local particle); peak RSS {rss / 1024:.0f} MiB "
        f"(after imports {rss0 / 1024:.0f} MiB)")
if mode == "serial":
    print(line)
else:
    lines = comm.gather(line, root=0)
    if comm.rank == 0:
        print("\n".join(f"rank {r}: {l}" for r, l in enumerate(lines)))
