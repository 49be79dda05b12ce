"""Weak scaling of the compiled per-rank operator, not a test:
``mpiexec -n P python benchmarks/parallel_weak.py DIM N [STEPS]`` for P = 1, 2, ...

The plate problem (Dirichlet walls, constant k, h = 1.1 d, FO-SSPH or ``--scheme positive``) on a
lattice of ``N^DIM`` particles *per rank*: the domain is ``[0, P] x [0, 1]^(DIM-1)`` with ``P N - (P - 1)``
particles along x (spacing fixed), generated distributed (``DistributedModel.from_lattice``).
Every rank steps its owned rows with the compiled kernels, one halo exchange per rate evaluation;
``STEPS`` predictor-corrector steps after one warm-up step. Prints one markdown row: owned
particles per rank, wide halo per rank (the particles one exchange receives), messages and bytes
sent per rank per step, set-up (model + simulation), ms per step (the slowest rank), M particle-steps/s
over all ranks, and, at P = 1, the serial ``fossph.Simulation`` on the same lattice for comparison.
numba threads: cores / ranks per node (fossph.parallel's default), printed.
"""

from __future__ import annotations

import argparse
import sys
import time

import fossph as fs
from fossph.geometry import axis_coordinates, lattice
from fossph.parallel import DistributedModel, ParallelSimulation, world


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("dim", type=int)
    ap.add_argument("n", type=int)
    ap.add_argument("steps", type=int, nargs="?", default=100)
    ap.add_argument("--scheme", default="fo-ssph")
    args = ap.parse_args(argv)
    comm = world()
    P, n, dim = comm.size, args.n, args.dim
    coords = [axis_coordinates(P * n - (P - 1), 0.0, float(P))] + [axis_coordinates(n, 0.0, 1.0)] * (dim - 1)
    names = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"][:2 * dim]
    walls = {w: fs.Dirichlet(500.0 if w == "ymax" else 100.0) for w in names}
    material = fs.Material(k=10.0, rho=1.0, cp=10.0)
    comm.Barrier()
    t0 = time.perf_counter()
    model = DistributedModel.from_lattice(comm, coords, material, walls, smoothing=1.1, scheme=args.scheme)
    sim = ParallelSimulation(model, 0.0, check_every=10**9)  # dt: 0.9 x the stable limit
    comm.Barrier()
    t1 = time.perf_counter()
    sim.advance_to(sim.dt)
    op = model.operator
    e0, b0, m0 = op.exchanges, op.bytes_sent, op.messages
    comm.Barrier()
    t2 = time.perf_counter()
    sim.advance_to((args.steps + 1) * sim.dt)
    t3 = time.perf_counter()
    step = comm.allreduce(t3 - t2, op=_max()) / args.steps
    comm.Barrier()
    rows = comm.gather((model.n, op.halo_size, (op.messages - m0) / args.steps, (op.bytes_sent - b0) / args.steps,
                        (op.exchanges - e0) / args.steps, op.nnz / max(op.n, 1)), root=0)
    serial = ""
    if comm.rank == 0 and P == 1:
        p = lattice(coords, smoothing=1.1)
        s = fs.Simulation(fs.HeatModel(p, material, walls, scheme=args.scheme), 0.0, dt=sim.dt, check_every=10**9)
        s.advance_to(s.dt)
        t4 = time.perf_counter()
        s.advance_to((args.steps + 1) * s.dt)
        serial = f" serial {((time.perf_counter() - t4) / args.steps) * 1e3:.2f} ms/step |"
    if comm.rank == 0:
        own = [r[0] for r in rows]
        halo = [r[1] for r in rows]
        msgs = [r[2] for r in rows]
        byt = [r[3] for r in rows]
        import numba

        print(f"| {dim}D {args.scheme} | {P} | {model.n_global:,} | {min(own):,}-{max(own):,} "
              f"| {min(halo):,}-{max(halo):,} "
              f"| {min(msgs):.0f}-{max(msgs):.0f} | {min(byt) / 1e3:.1f}-{max(byt) / 1e3:.1f} | {rows[0][4]:.0f} "
              f"| {rows[0][5]:.1f} | {t1 - t0:.2f} | {step * 1e3:.2f} | {model.n_global / step / 1e6:.1f} |{serial} "
              f"numba threads {numba.get_num_threads()} |", flush=True)
    return 0


def _max():
    from fossph.parallel.comm import mpi

    return mpi().MAX


if __name__ == "__main__":
    sys.exit(main())
