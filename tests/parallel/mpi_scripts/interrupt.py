"""``mpiexec -n P python interrupt.py CASE DIR STEP``: run CASE into DIR and stop every rank at
step STEP as an interrupt would (a checkpoint is written; exit 143); continue it with
``python -m fossph.parallel --restart DIR``."""

import signal
import sys
from pathlib import Path

from fossph.app.case import CaseFile
from fossph.app.observers import StopRequested
from fossph.cli import prepare_output
from fossph.parallel.run import guarded, run_case
from fossph.runner import Observer

case_path, outdir, stop_step = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])


class StopAt(Observer):
    def on_step(self, sim):
        if sim.steps == stop_step:
            raise StopRequested(signal.SIGTERM)


def main(comm):
    case = CaseFile.load(case_path)
    if comm.rank == 0:
        prepare_output(outdir, case.name, True)
    comm.Barrier()
    return run_case(comm, case, outdir, quiet=True, observers=[StopAt()])


sys.exit(guarded(main))
