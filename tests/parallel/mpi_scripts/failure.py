"""A failure on one rank: ``mpiexec -n P python failure.py MODE``; every rank must exit non-zero.

MODE: ``rate`` (MemoryError inside a rate evaluation on the rank owning x > 0.8, deferred and
agreed), ``nan`` (a NaN source on one rank: the global finiteness check), ``setup`` (an initial
field that is NaN on one rank only), ``bug`` (an observer raising on rank 1 only, outside any
agreed region: the other ranks wait on it, so the job is aborted after FOSSPH_MPI_TIMEOUT).
"""

import sys

import numpy as np

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation
from fossph.parallel.run import guarded

MODE = sys.argv[1]


def source(x, t, T):
    if MODE == "rate" and t > 0.002 and np.any(x[:, 0] > 0.8):
        raise MemoryError("cannot allocate the source array")
    if MODE == "nan" and t > 0.002:
        return np.where(x[:, 0] > 0.8, np.nan, 1.0)
    return np.ones(x.shape[0])


def initial(x):
    return np.where(x[:, 0] > 0.8, np.nan, 0.0) if MODE == "setup" else np.zeros(x.shape[0])


class Bug(fs.Observer):
    def __init__(self, rank):
        self.rank = rank

    def on_step(self, sim):
        if sim.steps == 5 and self.rank == 1:
            raise RuntimeError("a bug on rank 1")


def main(comm):
    p = fs.rectangle(21, smoothing=1.3)
    walls = {"xmin": fs.Dirichlet(0.0), "xmax": fs.Flux(1.0), "ymin": fs.Flux(0.0), "ymax": fs.Robin(1.0)}
    model = DistributedModel(comm, p, fs.Material(k=fs.Conductivity.polynomial(1.0, 0.1)), walls, source=source)
    sim = ParallelSimulation(model, initial, dt=1e-4, check_every=10)
    sim.run([0.01, 0.02], [Bug(comm.rank)] if MODE == "bug" else [])
    return 0


sys.exit(guarded(main))
