"""Parallel vs serial temperatures, partition balance, ownership and halo completeness.

Run under mpiexec: ``mpiexec -n P python equality.py OUT.json [reference]``. Rank 0 also runs the
serial problem and writes the comparison to OUT.json. ``reference``: both sides assemble with the
pair-array path (as without numba) instead of fossph.operators.assembly.
"""

import json
import sys

import numpy as np
from problems import problem

import fossph as fs
from fossph.neighbors import find_pairs
from fossph.operators import assembly
from fossph.parallel import DistributedModel, ParallelSimulation, balance, world

if len(sys.argv) > 2 and sys.argv[2] == "reference":
    assembly.HAVE_NUMBA = False
comm = world()
report = {"ranks": comm.size, "cases": {}, "compiled": assembly.HAVE_NUMBA}
for dim, integrator, dt in ((2, "pc", 2e-4), (3, "rk4", 5e-4), (2, "euler", 5e-5)):
    # the euler case has graded particles (h varies): the general halo search
    p, material, walls, source, initial = problem(dim, graded=integrator == "euler")
    times = [0.004, 0.01]
    model = DistributedModel(comm, p, material, walls, source=source)
    sim = ParallelSimulation(model, initial, dt=dt, integrator=integrator, check_every=7)
    res = sim.run(times, gather=True)
    owned = comm.allgather(model.gid)
    # halo complete: every neighbour of an owned particle is local
    pairs = find_pairs(p, model.kernel.support)
    mine = np.isin(pairs.i, model.gid)
    halo_ok = comm.allgather(bool(np.isin(np.unique(pairs.j[mine]), model.domain.gid).all()))
    # and no more than that: every local particle is owned or a neighbour of an owned one
    extra = comm.allgather(int(np.setdiff1d(model.domain.gid, np.unique(np.concatenate([pairs.j[mine], model.gid]))).size))
    if comm.rank == 0:
        serial = fs.Simulation(fs.HeatModel(p, material, walls, source=source, scheme="fo-ssph"), initial, dt=dt,
                               integrator=integrator, check_every=7).run(times)
        diff = np.abs(res.temperatures - serial.temperatures) / np.abs(serial.temperatures).max()
        allg = np.concatenate(owned)
        report["cases"][f"{dim}d-{integrator}"] = {
            "n": p.n, "max_rel_diff": float(diff.max()),
            "bitwise": bool(np.array_equal(res.temperatures, serial.temperatures)),
            "steps": [res.steps, serial.steps],
            "owned_once": bool(np.array_equal(np.sort(allg), np.arange(p.n))),
            "balance": balance(model.owner, comm.size), "halo_complete": all(halo_ok),
            "halo_extra": sum(extra)
        }
if comm.rank == 0:
    with open(sys.argv[1], "w") as fh:
        json.dump(report, fh, indent=1)
    print(json.dumps(report, indent=1))
