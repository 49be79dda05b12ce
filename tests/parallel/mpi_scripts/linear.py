"""Linear problems on the compiled per-rank operator (fossph.parallel.operator) vs the serial run,
and the positive stencils (linear and k(T)), which run on the wide halo with one exchange a rate.

Run under mpiexec: ``mpiexec -n P python linear.py OUT.json``. Every case is linear (constant,
anisotropic k; per-particle heat capacity; an array source; Dirichlet, flux, Robin and convection
walls), so each rank steps the owned rows of the pre-composed rate with one halo exchange per
rate evaluation. Rank 0 runs the serial problem (fossph.HeatModel + the compiled LinearStepper)
and writes the comparison, the exchange counts during the stepping, and which path ran.
"""

import json
import sys

import numpy as np

import fossph as fs
from fossph.geometry import axis_coordinates, lattice
from fossph.parallel import DistributedModel, ParallelSimulation, world

comm = world()
report = {"ranks": comm.size, "cases": {}}
PER_STEP = {"pc": 2, "euler": 1, "rk4": 4}


def walls2d(time_dependent=False):
    return {"xmin": fs.Dirichlet(lambda x, t: 1.0 + x[:, 1] * t) if time_dependent else fs.Dirichlet(1.0),
            "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.3), "ymax": fs.Robin(b=0.7)}


def run(name, make_model, serial_particles, material, walls, source, integrator, dt, times=(0.004, 0.01),
        stepper=True, scheme="fo-ssph"):
    model = make_model()
    sim = ParallelSimulation(model, lambda x: 0.2 * np.sin(3 * x[:, 0]) + 0.1, dt=dt, integrator=integrator,
                             check_every=7)
    op = model.wide
    e0, h0 = op.exchanges, model.halo.exchanges
    res = sim.run(list(times), gather=True)
    rate_exchanges = comm.allgather(op.exchanges - e0)
    two_pass = comm.allgather(model.halo.exchanges - h0)
    if comm.rank == 0:
        p = serial_particles
        smat = material(p) if callable(material) else material
        ssrc = source(p) if callable(source) else source
        serial = fs.Simulation(fs.HeatModel(p, smat, walls, source=ssrc, scheme=scheme),
                               lambda x: 0.2 * np.sin(3 * x[:, 0]) + 0.1,
                               dt=dt, integrator=integrator, check_every=7).run(list(times))
        diff = np.abs(res.temperatures - serial.temperatures) / np.abs(serial.temperatures).max()
        report["cases"][name] = {
            "n": p.n, "max_rel_diff": float(diff.max()), "steps": [res.steps, serial.steps],
            "backend": res.info.get("backend"), "serial_backend": serial.info.get("backend"),
            "exchanges_per_step": [e / res.steps for e in rate_exchanges], "expected_per_step": PER_STEP[integrator],
            "two_pass_exchanges": two_pass, "dt_limit": [sim.dt_limit, serial.info["dt_limit"]],
            "halo_wide": int(op.halo_size), "halo_narrow": int(model.domain.halo.size), "stepper": stepper,
            "operator": model.operator is not None}


# 2D, replicated particles (jittered: CSR rows), pc
p2 = fs.rectangle(23, smoothing=1.3, jitter=0.1, seed=3)
mat2 = fs.Material(k=[1.0, 0.8], rho=1.0, cp=np.linspace(1.0, 1.5, p2.n))
src2 = np.linspace(0.0, 1.0, p2.n)
run("2d-pc-replicated", lambda: DistributedModel(comm, p2, mat2, walls2d(), source=src2), p2, mat2, walls2d(), src2,
    "pc", 2e-4)
# 2D uniform lattice generated per rank (stencil classes), euler, SPH and FO-SSPH
coords = [axis_coordinates(31, 0.0, 1.5), axis_coordinates(17, 0.0, 1.0)]
pl = lattice(coords, smoothing=1.1)
mat_l = fs.Material(k=[1.0, 0.8], rho=2.0, cp=1.5)
run("2d-euler-lattice", lambda: DistributedModel.from_lattice(comm, coords, mat_l, walls2d(), source=1.0,
                                                            smoothing=1.1), pl, mat_l, walls2d(), 1.0, "euler", 2e-5)
pl_sph = lattice(coords, smoothing=1.3)
run("2d-pc-lattice-sph", lambda: DistributedModel.from_lattice(comm, coords, mat_l, walls2d(), smoothing=1.3,
                                                             scheme="sph"), pl_sph, mat_l, walls2d(), None, "pc", 1e-4,
    scheme="sph")
# 2D graded + jittered lattice per rank (h varies: the reach uses the largest h), rk4
coords_g = [axis_coordinates(25, 0.0, 1.0, fs.sine_grading(0.4)), axis_coordinates(19, 0.0, 1.0)]
pg = lattice(coords_g, smoothing=1.3, jitter=0.15, seed=7)
run("2d-rk4-graded", lambda: DistributedModel.from_lattice(comm, coords_g, mat_l, walls2d(), smoothing=1.3,
                                                         jitter=0.15, seed=7), pg, mat_l, walls2d(), None, "rk4", 2e-4)
# 3D box, every wall type, rk4
p3 = fs.box(9, smoothing=1.3, jitter=0.1, seed=4)
walls3 = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.3),
          "ymax": fs.Robin(b=0.7), "zmin": fs.Flux(0.0), "zmax": fs.Dirichlet(0.2)}
mat3 = fs.Material(k=[1.0, 0.8, 1.2], rho=1.0, cp=np.linspace(1.0, 1.5, p3.n))
run("3d-rk4", lambda: DistributedModel(comm, p3, mat3, walls3, source=2.0), p3, mat3, walls3, 2.0, "rk4", 4e-4)
# time-dependent Dirichlet values: no fused stepper, but every rate is the compiled operator's
run("2d-pc-time-dirichlet", lambda: DistributedModel(comm, p2, mat2, walls2d(True), source=src2), p2, mat2,
    walls2d(True), src2, "pc", 2e-4, stepper=False)
# the positive (M-matrix) stencils: strongly jittered particles (FO-SSPH refuses those), every
# wall type; linear (compiled operator) and k(T) (generic rate on the wide halo)
pj = fs.rectangle(25, smoothing=1.1, jitter=0.6, seed=5)
matj = fs.Material(k=[1.0, 0.8], rho=1.0, cp=np.linspace(1.0, 1.5, pj.n))
run("2d-pc-positive", lambda: DistributedModel(comm, pj, matj, walls2d(), source=1.0,
                                             scheme="positive"), pj, matj, walls2d(), 1.0, "pc", 1e-4,
    scheme="positive")
kT = fs.Conductivity.polynomial(theta=[1.0, 0.8], beta=[0.3, 0.24], gamma=0.0)
matk = fs.Material(k=kT, rho=1.0, cp=1.2)
run("2d-rk4-positive-kT", lambda: DistributedModel(comm, pj, matk, walls2d(), scheme="positive"), pj, matk,
    walls2d(), None, "rk4", 1e-4, stepper=False, scheme="positive")
# lattice generated per rank, jittered (on uniform lattices the serial stencils themselves depend on
# which particle represents a class of equal neighbourhoods: see the closing note of issue 11)
plj = lattice(coords, smoothing=1.1, jitter=0.3, seed=2)
run("2d-euler-positive-lattice", lambda: DistributedModel.from_lattice(comm, coords, mat_l, walls2d(), smoothing=1.1,
                                                                     jitter=0.3, seed=2, scheme="positive"),
    plj, mat_l, walls2d(), None, "euler", 2e-5, scheme="positive")
if comm.rank == 0:
    with open(sys.argv[1], "w") as fh:
        json.dump(report, fh, indent=1)
    print(json.dumps(report, indent=1))
