"""Field output: the XDMF file (``output.format = "xdmf"``) against the VTK series, side by side
(timing, not a test).

Serial (one invocation writes both, one after the other, into a fresh temporary directory each)::

    python benchmarks/bench_output.py --particles 1000000 --outputs 100 [--read] [--formats vtk xdmf]

The particles are a cube lattice (m^3 >= ``--particles``); the fields are what a 3D run writes at
every output (:class:`fossph.app.observers.VTKWriter`): ``temperature`` (n,), ``heat_flux`` (n, 3),
``wall_tag`` (n,) int64 and ``normal`` (n, 3), smooth analytic fields of the time. Timed: the
writer calls only (``VTKSeries.write``: a ``.vtu`` per output, meshio's default zlib-compressed
binary, plus the ``.pvd``; ``XDMFSeries(...)`` with the positions and static fields, then
``XDMFSeries.write`` per output: one HDF5 file laid out for ``--outputs`` steps at the first write,
closed and fsynced per output, plus the index).
Reported: wall seconds in all and per output, CPU seconds of the process per output (on a shared
machine the wall time includes waiting for a core and for the disk), bytes on disk, and with ``--read`` the seconds to read the
series back (``read_series`` / ``read_xdmf``).

MPI (how an MPI run should write its XDMF file)::

    mpiexec -n 2 python benchmarks/bench_output.py --mpi --particles 1000000 --outputs 10

Each rank owns the particles of its RCB part of the lattice (:func:`fossph.parallel.partition.rcb_partition`).
Per output, side by side:

* ``gather``: ``comm.gather`` of (global ids, temperature and flux) to rank 0, which puts them in the
  global order and writes the step with ``XDMFSeries.write`` (what :class:`fossph.app.observers.XDMFWriter`
  does, through ``DistributedModel.gather``);
* ``slabs``: rank 0 writes the step's time into its slot, then each rank in turn (a token passed
  along the ranks) opens the file, writes its rows as one contiguous slab (rank order; the best
  case of per-rank writing: no scattered rows) and closes it; rank 0 fsyncs and lists the step. The wheels of h5py on PyPI
  have no parallel HDF5 (``h5py.get_config().mpi`` is False), so ranks cannot write one file at once.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def lattice(n: int) -> np.ndarray:
    m = int(np.ceil(round(n ** (1 / 3), 9)))
    g = np.linspace(0.0, 1.0, m)
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)


def static_fields(x: np.ndarray) -> dict[str, np.ndarray]:
    on = [(x[:, a] == v) for a in range(3) for v in (0.0, 1.0)]
    tags = np.zeros(x.shape[0], dtype=np.int64)
    normal = np.zeros_like(x)
    for k, mask in enumerate(on):
        tags[mask] |= 1 << k
        normal[mask, k // 2] += 1.0 if k % 2 else -1.0
    length = np.linalg.norm(normal, axis=1)
    normal[length > 0] /= length[length > 0, None]
    return {"wall_tag": tags, "normal": normal}


def fields(x: np.ndarray, t: float) -> dict[str, np.ndarray]:
    s = np.sin(np.pi * x)
    c = np.cos(np.pi * x)
    T = np.exp(-t) * s[:, 0] * s[:, 1] * s[:, 2]
    q = -np.pi * np.exp(-t) * np.column_stack([c[:, 0] * s[:, 1] * s[:, 2], s[:, 0] * c[:, 1] * s[:, 2],
                                               s[:, 0] * s[:, 1] * c[:, 2]])
    return {"temperature": T, "heat_flux": q}


def size_of(directory: Path) -> int:
    return sum(p.stat().st_size for p in directory.iterdir() if p.is_file())


def serial(n: int, outputs: int, read: bool, formats: list[str]) -> None:
    from fossph.io.vtk import VTKSeries, read_series
    from fossph.io.xdmf import XDMFSeries, read_xdmf

    x = lattice(n)
    static = static_fields(x)
    times = [0.01 * k for k in range(outputs)]
    print(f"{x.shape[0]} particles, {outputs} outputs")
    print("| format | outputs | files | write s | s per output | CPU s per output | MB on disk | MB per output |"
          + (" read s |" if read else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|" if read else ""))
    for fmt in formats:
        d = Path(tempfile.mkdtemp(prefix=f"bench-output-{fmt}-", dir="."))
        try:
            spent = cpu = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            series = XDMFSeries(d, x, static, slots=outputs) if fmt == "xdmf" else VTKSeries(d)
            spent, cpu = spent + time.perf_counter() - t0, cpu + time.process_time() - c0
            for t in times:
                data = fields(x, t)
                t0, c0 = time.perf_counter(), time.process_time()
                if isinstance(series, XDMFSeries):
                    series.write(t, data)
                else:
                    series.write(t, x, {**data, **static})
                spent, cpu = spent + time.perf_counter() - t0, cpu + time.process_time() - c0
            mb = size_of(d) / 1e6
            files = len(list(d.iterdir()))
            row = (f"| {fmt} | {outputs} | {files} | {spent:.1f} | {spent / outputs:.3f} | {cpu / outputs:.3f} | {mb:.0f} "
                   f"| {mb / outputs:.1f} |")
            if read:
                t0 = time.perf_counter()
                back = read_xdmf(d / "fields.xdmf") if fmt == "xdmf" else read_series(d)
                assert len(back) == outputs
                row += f" {time.perf_counter() - t0:.1f} |"
                del back
            print(row, flush=True)
        finally:
            shutil.rmtree(d, ignore_errors=True)


def mpi(n: int, outputs: int) -> None:
    from mpi4py import MPI

    from fossph.io.xdmf import XDMFSeries, h5py_module
    from fossph.parallel.partition import rcb_partition

    comm = MPI.COMM_WORLD
    rank, size = comm.rank, comm.size
    x = lattice(n)
    owner = rcb_partition(x, size)
    gid = np.flatnonzero(owner == rank)
    mine = x[gid]
    counts = comm.allgather(gid.size)
    offset = int(sum(counts[:rank]))
    h5py = h5py_module()
    d = Path(comm.bcast(tempfile.mkdtemp(prefix="bench-output-mpi-", dir=".") if rank == 0 else None))
    rows = {}
    try:
        for how in ("gather", "slabs"):
            sub = d / how
            series = None
            if rank == 0:
                everything = {"global_index": np.concatenate([np.flatnonzero(owner == r) for r in range(size)])} \
                    if how == "slabs" else {}
                series = XDMFSeries(sub, x if how == "gather" else x[everything["global_index"]],
                                    {**static_fields(x), **everything} if how == "gather" else everything,
                                    slots=outputs)
            comm.Barrier()
            spent = []
            for k in range(outputs):
                data = fields(mine, 0.01 * k)
                both = np.column_stack([data["temperature"], data["heat_flux"]])
                comm.Barrier()
                t0 = MPI.Wtime()
                if how == "gather":
                    parts = comm.gather((gid, both), root=0)
                    if rank == 0:
                        full = np.empty((x.shape[0], 4))
                        for g, v in parts:
                            full[g] = v
                        series.write(0.01 * k, {"temperature": full[:, 0], "heat_flux": full[:, 1:]})
                else:
                    group = None
                    if rank == 0:  # the step's slot (laid out at the first output) and its time
                        group = series._begin(0.01 * k, {"temperature": ((x.shape[0],), "float64"),
                                                         "heat_flux": ((x.shape[0], 3), "float64")})
                        with h5py.File(series.h5_path, "r+", locking=False) as f:
                            f[group]["time"][()] = 0.01 * k
                    group = comm.bcast(group, root=0)
                    if rank > 0:
                        comm.recv(source=rank - 1, tag=k)
                    with h5py.File(sub / "fields.h5", "r+", locking=False) as f:
                        f[group]["temperature"][offset:offset + gid.size] = both[:, 0]
                        f[group]["heat_flux"][offset:offset + gid.size] = both[:, 1:]
                    if rank < size - 1:
                        comm.send(None, dest=rank + 1, tag=k)
                    comm.Barrier()
                    if rank == 0:
                        series._commit()  # fsync, then the index lists the step
                spent.append(comm.allreduce(MPI.Wtime() - t0, op=MPI.MAX))
            rows[how] = spent
    finally:
        comm.Barrier()
        if rank == 0:
            shutil.rmtree(d, ignore_errors=True)
    if rank == 0:
        print(f"{x.shape[0]} particles on {size} ranks, {outputs} outputs; seconds per output (slowest rank)")
        print("| strategy | mean s | min s | max s |")
        print("|---|---|---|---|")
        for how, spent in rows.items():
            print(f"| {how} | {np.mean(spent):.3f} | {np.min(spent):.3f} | {np.max(spent):.3f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1_000_000)
    parser.add_argument("--outputs", type=int, default=100)
    parser.add_argument("--read", action="store_true", help="also time reading the series back")
    parser.add_argument("--formats", nargs="+", choices=("vtk", "xdmf"), default=["vtk", "xdmf"],
                        help="which to write (default both)")
    parser.add_argument("--mpi", action="store_true", help="gathered against per-rank slab writes (under mpiexec)")
    args = parser.parse_args(argv)
    if args.mpi:
        mpi(args.particles, args.outputs)
    else:
        serial(args.particles, args.outputs, args.read, args.formats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
