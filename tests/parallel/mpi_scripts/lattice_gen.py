"""Distributed lattice generation (DistributedModel.from_lattice) vs the serial run.

Run under mpiexec: ``mpiexec -n P python lattice_gen.py OUT.json``. Each rank generates only its
owned index block and halo; rank 0 also builds the serial lattice and runs the serial problem.
The report has the temperature difference, the largest local particle count relative to the
global count, whether the local particles equal the serial ones bit for bit, balance, ownership
and halo completeness.
"""

import json
import sys

import numpy as np

import fossph as fs
from fossph.geometry import axis_coordinates, lattice
from fossph.neighbors import find_pairs
from fossph.parallel import DistributedModel, ParallelSimulation, balance, world

comm = world()
report = {"ranks": comm.size, "cases": {}}


def source(x, t, T):
    return 1.0 + x[:, 0] - 0.1 * T


def props(p):  # material and source on the owned particles (per-particle cp: the owned shape)
    k = fs.Conductivity.polynomial(theta=[1.0, 0.8, 1.2][:p.dim], beta=0.3, gamma=0.1)
    return fs.Material(k=k, rho=1.0, cp=1.0 + 0.5 * p.x[:, 0]), source


initial = lambda x: 0.2 * np.sin(3 * x[:, 0]) + 0.1  # noqa: E731
cases = {
    # graded x axis (h varies), uniform y, mixed walls
    "2d-graded": ([axis_coordinates(30, 0.0, 1.5, fs.sine_grading(0.4)), axis_coordinates(16, 0.0, 1.0)],
                  {"xmin": fs.Dirichlet(lambda x, t: 1.0 + x[:, 1] * t), "xmax": fs.Convection(h=2.0, t_inf=0.5),
                   "ymin": fs.Flux(lambda x, t: 0.5 * x[:, 0]), "ymax": fs.Robin(b=0.7)}, "pc", 1e-4),
    "3d-graded-z": ([axis_coordinates(9, 0.0, 1.0), axis_coordinates(8, 0.0, 1.0),
                     axis_coordinates(10, 0.0, 1.0, fs.sine_grading(0.3))],
                    {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.3),
                     "ymax": fs.Robin(b=0.7), "zmin": fs.Flux(0.0), "zmax": fs.Dirichlet(lambda x, t: 0.2 + x[:, 0])},
                    "rk4", 4e-4),
}
for name, (coords, walls, integrator, dt) in cases.items():
    times = [0.003, 0.006]
    model = DistributedModel.from_lattice(comm, coords, None, walls, smoothing=1.3, jitter=0.15, seed=7,
                                          properties=props)
    res = ParallelSimulation(model, initial, dt=dt, integrator=integrator, check_every=5).run(times, gather=True)
    local_n = comm.gather(model.local_particles.n, root=0)
    pieces = comm.gather((model.domain.gid, model.local_particles), root=0)
    owned = comm.gather(model.gid, root=0)
    if comm.rank == 0:
        p = lattice(coords, smoothing=1.3, jitter=0.15, seed=7)
        material, _ = props(p)
        serial = fs.Simulation(fs.HeatModel(p, material, walls, source=source, scheme="fo-ssph"), initial, dt=dt,
                               integrator=integrator, check_every=5).run(times)
        diff = np.abs(res.temperatures - serial.temperatures) / np.abs(serial.temperatures).max()
        pairs = find_pairs(p, model.kernel.support)
        same, complete, extra = True, True, 0
        for (gid, lp), own in zip(pieces, owned):
            same &= all(np.array_equal(getattr(lp, a), getattr(p, a)[gid]) for a in ("x", "volume", "spacing", "h"))
            same &= all(np.array_equal(gid[lp.walls[w].index], np.intersect1d(p.walls[w].index, gid)) for w in p.walls)
            mine = np.isin(pairs.i, own)
            need = np.unique(np.concatenate([pairs.j[mine], own]))
            complete &= bool(np.isin(need, gid).all())
            extra += int(np.setdiff1d(gid, need).size)
        report["cases"][name] = {
            "n": p.n, "max_rel_diff": float(diff.max()), "steps": [res.steps, serial.steps],
            "max_local_fraction": max(local_n) / p.n, "global_owner_array": model.owner is not None,
            "same_particles": bool(same), "owned_once": bool(np.array_equal(np.sort(np.concatenate(owned)),
                                                                             np.arange(p.n))),
            "balance": balance(None, comm.size, model.counts()), "halo_complete": complete, "halo_extra": extra}
if comm.rank == 0:
    with open(sys.argv[1], "w") as fh:
        json.dump(report, fh, indent=1)
    print(json.dumps(report, indent=1))
