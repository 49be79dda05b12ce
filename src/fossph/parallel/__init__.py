"""MPI domain decomposition: the same results as a serial run, on P ranks.

``pip install 'fossph[mpi]'`` (mpi4py and the MPICH wheel), then either
``mpiexec -n P fossph run CASE`` or, from Python under ``mpiexec``::

    from fossph.parallel import DistributedModel, ParallelSimulation, world
    model = DistributedModel(world(), particles, material, walls)     # same arguments on all ranks
    sim = ParallelSimulation(model, initial=0.0, dt=1e-4)
    result = sim.run([0.1, 0.2], gather=True)                          # global fields on every rank
    sim = ParallelSimulation(model, initial=0.0, dt=1e-2, integrator="bdf2")  # implicit: PETSc solves
    T = steady_state(model)                                            # owned steady temperatures
    model = DistributedPhaseModel(world(), particles, melting, walls)  # latent heat, cp(T): the enthalpy state

Nothing here is imported by ``import fossph``; mpi4py is imported only when a parallel object is
made. See :mod:`fossph.parallel.model` for the decomposition, :mod:`fossph.parallel.implicit` for
implicit steps (petsc4py), :mod:`fossph.parallel.phase` for phase change (explicit steps),
:mod:`fossph.parallel.sources` for moving heat sources and :mod:`fossph.parallel.comm` for how
failures on one rank stop every rank.
"""

from __future__ import annotations

from .comm import RankFailure, collective, world
from .implicit import steady_state
from .model import DistributedModel, parallel_schemes
from .partition import balance, rcb_partition
from .phase import DistributedPhaseModel
from .simulation import ParallelSimulation

__all__ = ["DistributedModel", "DistributedPhaseModel", "ParallelSimulation", "parallel_schemes", "RankFailure",
           "collective", "world", "rcb_partition", "balance", "steady_state"]
