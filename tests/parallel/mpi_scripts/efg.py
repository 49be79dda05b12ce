"""The EFG scheme on ranks against the serial run: ``mpiexec -n P python efg.py OUT.json [SOLVER_RTOL]``.

The owned rows of the consistent mass, of the stiffness (Nitsche and flux-wall terms) and of the
constant part (the load) against the serial rows; linear problems with every wall type (a
time-dependent Dirichlet wall, imposed by Nitsche's method), per-particle heat capacities and an
anisotropic conductivity on a 2D lattice (the plate), a jittered 2D set (equal background cells) and
a small 3D box: backward Euler, Crank-Nicolson, BDF2 (fixed and adaptive), SDIRK4 (adaptive), the
steady state; k(T) by the serial simplified Newton iteration; explicit steps (a mass solve at every
rate); a lattice generated distributed; probes (the shape functions at the points) and a restart.
PETSc at relative SOLVER_RTOL (default 1e-12; EFG's systems have condition numbers of 1e5 (2D) to 1e6
(3D), so the tests take 1e-14), the serial reference by sparse LU. Rank 0 writes the
comparison to OUT.json, with ``fossph.__file__`` (the tests check which fossph ran).
"""

import json
import sys

import numpy as np
import scipy.sparse as sp
from problems import Report, StepTimes, linear_problem, restart_bitwise

import fossph as fs
from fossph.parallel import DistributedModel, ParallelSimulation, world
from fossph.parallel.implicit import steady_state

comm = world()
report = Report(comm)
compare = report.compare
RTOL = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-12
report.data["fossph"] = fs.__file__


def problem(dim: int, n: int, jitter: float = 0.0):
    """The linear case of the MPI scripts (3D with a Dirichlet bottom)."""
    return linear_problem(dim, n, jitter, zmin=fs.Dirichlet(0.0))


def global_rows(model, rows: sp.csr_matrix) -> sp.csr_matrix | None:
    """The owned rows (wide local columns) of every rank as one global matrix on rank 0."""
    c = sp.coo_matrix(rows)
    parts = comm.gather((model.gid[c.row], model.wide_gid[c.col], c.data), 0)
    if comm.rank:
        return None
    r, k, v = (np.concatenate([p[i] for p in parts]) for i in range(3))
    return sp.csr_matrix((v, (r, k)), shape=(model.n_global, model.n_global))


def rel(a, b) -> float:
    a, b = sp.csr_matrix(a), sp.csr_matrix(b)
    return float(abs(a - b).max() / abs(b).max())


# the rows: L, M C and the constant part against the serial model's
for dim, n, jitter in ((2, 15, 0.0), (2, 15, 0.4), (3, 7, 0.0)):
    p, material, walls, source, _ = problem(dim, n, jitter)
    model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
    op = model.wide
    L = global_rows(model, op.L[op.own])
    M = global_rows(model, model.mass_rows)
    c = model.gather(model.mass_rate(0.5, np.zeros(model.n)), 0)
    if comm.rank == 0:
        smodel = fs.HeatModel(p, material, walls, source=source, scheme="efg")
        c_ser = smodel.mass_rate(0.5, np.zeros(p.n))
        report.data["cases"][f"rows-{dim}d-{'jittered' if jitter else 'lattice'}"] = {
            "max_rel_diff": max(rel(L, smodel.stiffness), rel(M, smodel.mass),
                                float(np.abs(c - c_ser).max() / np.abs(c_ser).max())),
            "nonzeros": [int(L.nnz), int(smodel.stiffness.nnz), int(M.nnz), int(smodel.mass.nnz)],
            "reach": float(model.wide_reach / model.dmax)}

CASES = (  # dim, n, jitter, integrator, dt (None: adaptive), times, solver
    (2, 15, 0.0, "backward-euler", 2e-3, [0.01, 0.02], "auto"),
    (2, 15, 0.0, "crank-nicolson", 2e-3, [0.02], "auto"),
    (2, 15, 0.0, "bdf2", 2e-3, [0.01, 0.02], "auto"),
    (2, 15, 0.0, "bdf2", None, [0.01, 0.03], "auto"),
    (2, 15, 0.0, "sdirk4", None, [0.01, 0.03], "auto"),
    # jittered: the small steps' systems took 300-450 ASM iterations (1000 and more at times), GAMG ~200
    (2, 15, 0.4, "bdf2", None, [0.03], "amg"),
    (3, 7, 0.0, "bdf2", 5e-3, [0.02], "auto"),
    (3, 7, 0.0, "bdf2", None, [0.01], "auto"),
    (3, 7, 0.0, "crank-nicolson", 5e-3, [0.02], "auto"),
)
for dim, n, jitter, integ, dt, times, solver in CASES:
    p, material, walls, source, initial = problem(dim, n, jitter)
    model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
    obs = StepTimes()
    sim = ParallelSimulation(model, initial, dt=dt, integrator=integ, rtol=1e-5, solver=solver, solver_rtol=RTOL)
    res = sim.run(times, [obs], gather=True)
    if comm.rank == 0:
        smodel = fs.HeatModel(p, material, walls, source=source, scheme="efg")
        sobs = StepTimes()
        ssim = fs.Simulation(smodel, initial, dt=dt, integrator=integ, rtol=1e-5, solver="direct")
        sres = ssim.run(times, [sobs])
        # the same steps: the first step of an adaptive run is set by a rate, a solve with the mass operator
        # (at 1e-12, condition numbers of 1e5-1e6), and the others follow it on the ladder h0 2^j
        same = len(obs.t) == len(sobs.t) and np.allclose(obs.t, sobs.t, rtol=1e-8, atol=0)
        compare(f"{dim}d-{'jittered' if jitter else 'lattice'}-{integ}-{'fixed' if dt else 'adaptive'}",
                res.temperatures, sres.temperatures,
                {"steps": [res.steps, sres.steps], "rejected": [sim.rejected, ssim.rejected], "same_steps": bool(same),
                 "solver": res.info.get("solver"), "krylov_iterations": res.info.get("krylov_iterations"),
                 "states": bool(res.states is not None and sres.states is not None)})

# the steady state
for dim, n, jitter in ((2, 15, 0.0), (2, 15, 0.4), (3, 7, 0.0)):
    p, material, walls, source, _ = problem(dim, n, jitter)
    model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
    T = model.gather(model.temperatures(steady_state(model, 0.5, solver="amg" if jitter else "auto", rtol=RTOL)), 0)
    if comm.rank == 0:
        smodel = fs.HeatModel(p, material, walls, source=source, scheme="efg")
        ref = smodel.temperatures(fs.steady_state(smodel, 0.5, solver="direct"))
        compare(f"steady-{dim}d-{'jittered' if jitter else 'lattice'}", T, ref)

# k(T) (anisotropic): the serial simplified Newton iteration on the distributed (M C)_ff - gamma J_ff, its
# solves at 1e-12 (Newton's iteration refines every step to its own tolerance)
for integ, dt, times in (("backward-euler", 2e-3, [0.01]), ("bdf2", None, [0.005, 0.01])):
    p, _, walls, source, initial = problem(2, 13)
    k = fs.Conductivity.polynomial(theta=[1.0, 0.8], beta=[0.3, 0.24], gamma=[0.1, 0.08])
    material = fs.Material(k=k, rho=1.0, cp=np.linspace(1.0, 1.5, p.n))
    model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
    obs = StepTimes()
    sim = ParallelSimulation(model, initial, dt=dt, integrator=integ, rtol=1e-5, solver_rtol=1e-12)
    res = sim.run(times, [obs], gather=True)
    if comm.rank == 0:
        sobs = StepTimes()
        ssim = fs.Simulation(fs.HeatModel(p, material, walls, source=source, scheme="efg"), initial, dt=dt,
                             integrator=integ, rtol=1e-5)
        sres = ssim.run(times, [sobs])
        # no step ladder for a nonlinear problem: the step times agree to Newton's tolerance
        same = len(obs.t) == len(sobs.t) and np.allclose(obs.t, sobs.t, rtol=0, atol=1e-8 * times[-1])
        compare(f"nonlinear-2d-{integ}-{'fixed' if dt else 'adaptive'}", res.temperatures, sres.temperatures,
                {"steps": [res.steps, sres.steps], "rejected": [sim.rejected, ssim.rejected], "same_steps": bool(same),
                 "newton": [res.info["newton_iterations"], sres.info["newton_iterations"]],
                 "krylov_iterations": res.info.get("krylov_iterations")})

# explicit steps (a mass solve at every rate) at the stable step of the distributed eigenvalue
p, material, walls, source, initial = problem(2, 11)
model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
sim = ParallelSimulation(model, initial, integrator="rk4")
res = sim.run([0.002], gather=True)
if comm.rank == 0:
    ssim = fs.Simulation(fs.HeatModel(p, material, walls, source=source, scheme="efg"), initial, integrator="rk4")
    sres = ssim.run([0.002])
    compare("explicit-2d-rk4", res.temperatures, sres.temperatures, {"dt": [sim.dt, ssim.dt]})

# a lattice generated distributed, probes (the shape functions at the points) and a restart
coords = [np.linspace(0.0, 1.0, 15), np.linspace(0.0, 0.5, 8)]
walls = {"xmin": fs.Dirichlet(1.0), "xmax": fs.Convection(h=2.0, t_inf=0.5), "ymin": fs.Flux(0.5),
         "ymax": fs.Dirichlet(0.0)}
material = fs.Material(k=1.5, rho=2.0, cp=0.5)
points = [[0.5, 0.25], [0.03, 0.41], [0.97, 0.02], [0.3, 0.0]]
model = DistributedModel.from_lattice(comm, coords, material, walls, source=0.5, scheme="efg")
res = ParallelSimulation(model, 0.0, dt=None, integrator="bdf2", rtol=1e-5, solver_rtol=RTOL).run([0.05], gather=True)
probes = res.probe(points, 0.05)
if comm.rank == 0:
    ref = fs.Simulation(fs.HeatModel(fs.lattice(coords), material, walls, source=0.5, scheme="efg"), 0.0, dt=None,
                        integrator="bdf2", rtol=1e-5, solver="direct").run([0.05])
    compare("from-lattice-bdf2-adaptive", res.temperatures, ref.temperatures, {"steps": [res.steps, ref.steps]})
    compare("probes", probes, ref.probe(points, 0.05))

p, material, walls, source, initial = problem(2, 15)
model = DistributedModel(comm, p, material, walls, source=source, scheme="efg")
bitwise = restart_bitwise(comm, model, initial)
if comm.rank == 0:
    report.data["restart_bitwise"] = bitwise
    with open(sys.argv[1], "w") as fh:
        json.dump(report.data, fh, indent=1)
    print(json.dumps(report.data, indent=1))
