"""
An MPI run and its output read back
===================================

Any case runs on MPI ranks with the same command line (the ``mpi`` extra brings mpi4py and the
MPICH wheel, whose ``mpiexec`` is installed beside ``python``)::

    mpiexec -n 2 fossph run plate -o plate-mpi
    mpiexec -n 2 python -m fossph.parallel plate -o plate-mpi     # the same run

The ranks split the particles by recursive bisection, each holds its rows and a halo, and the
output is written in pieces (a ``.pvtu`` per output time for ParaView, per-rank checkpoints);
:func:`fossph.load` reads it back in the serial particle order. This page runs the plate on
31 x 31 particles to t = 0.1 s on 2 ranks (serially where ``mpiexec`` or mpi4py is missing) and
compares it with the serial run of the same case.
"""

import importlib.util
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import meshio
import numpy as np

import fossph as fs
from fossph.app.case import CaseFile

args = ["plate", "--set", "domain.n=31", "--set", "time.end=0.1", "-o", "plate-mpi", "-q"]
work = Path(tempfile.mkdtemp(prefix="fossph-gallery-"))
mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
if mpiexec and importlib.util.find_spec("mpi4py"):
    prefix, shown = [mpiexec, "-n", "2", sys.executable, "-m", "fossph.parallel"], "mpiexec -n 2 python -m fossph.parallel"
else:  # a docs build without MPI: the same run on one process
    prefix, shown = [sys.executable, "-m", "fossph", "run"], "python -m fossph run"
print("$", shown, " ".join(args))
subprocess.run(prefix + args, check=True, cwd=work, timeout=300)

run = fs.load(work / "plate-mpi")
print(f"ranks: {run.summary['ranks']}, particles per rank: {run.summary['partition']['counts']}, "
      f"outputs at t = {run.times.tolist()}")

# %%
# The serial run of the same case, in Python, and the difference: the ranks compute the serial
# operator's rows and step them by the same kernels, so the two agree to rounding.

cf = CaseFile.load("plate", overrides=["domain.n=31", "time.end=0.1"])
case = cf.build()
serial = cf.simulation(case).run(case.times)
order = np.lexsort(serial.particles.x.T[::-1])  # match the particles by position
back = np.lexsort(run.x.T[::-1])
diff = np.max(np.abs(run.at(0.1)[back] - serial.at(0.1)[order]))
print(f"max |MPI - serial| at t = 0.1: {diff:.1e} C")

# %%
# The particles of each rank, read from the output's VTK pieces (``fields_NNNNNN_RRRR.vtu``, one per
# rank and output time; meshio, the ``vtk`` extra), and the field at t = 0.1 s.

pieces = sorted((work / "plate-mpi").glob("fields_000000_*.vtu")) or [work / "plate-mpi" / "fields_000000.vtu"]
fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 4), constrained_layout=True)
for rank, piece in enumerate(pieces):
    pts = meshio.read(piece).points
    a.scatter(pts[:, 0], pts[:, 1], s=4, label=f"rank {rank}: {len(pts)} particles")
a.legend(loc="upper right", fontsize=8)
a.set_title("the ranks' particles")
c = b.tricontourf(run.x[:, 0], run.x[:, 1], run.at(0.1), levels=np.linspace(100, 500, 21), cmap="inferno",
                  extend="min")
fig.colorbar(c, ax=b, label="T [C]")
b.set_title(f"plate on {run.summary['ranks']} rank(s), t = 0.1 s")
for ax in (a, b):
    ax.set_aspect("equal")
plt.show()
shutil.rmtree(work, ignore_errors=True)
