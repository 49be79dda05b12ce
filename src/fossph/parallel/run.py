"""Case files on P ranks: ``mpiexec -n P fossph run CASE`` or ``mpiexec -n P python -m fossph.parallel CASE``.

The run is the serial one, :func:`fossph.app.session.run_case`, given the ranks of the
communicator (:class:`fossph.parallel.ranks.MPIRanks`): the same case file, output directory
layout, summary, plots (drawn by rank 0) and exit codes, with these differences: fields are
written as VTK pieces (``fields_NNNNNN_RRRR.vtu``, one ``fields_NNNNNN.pvtu`` per time, one
``fields.pvd``); checkpoints are per rank (``checkpoint.rRRRR.npz``) and a restart needs the same
number of ranks; only the explicit integrators run, and the growing-mode screen is not run.

Every rank ends through :func:`finish`, a non-blocking barrier on a private communicator: when
all ranks arrive (success, or an error they agreed on), rank 0 prints one message and all exit
with the same code; a rank whose error the others cannot see (they wait on it) calls
``MPI_Abort`` after ``FOSSPH_MPI_TIMEOUT`` seconds (default 60), so the job never hangs.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..app import session
from ..app.case import CaseFile
from ..app.exits import exit_for
from .comm import world
from .ranks import MPIRanks, distributed_generation

__all__ = ["run_case", "cmd_run", "guarded", "finish", "distributed_generation"]


def run_case(comm, case: CaseFile, outdir: Path, *, quiet: bool = False, resume: tuple[dict, dict] | None = None,
             observers=()) -> int:
    """Run a case on the ranks of ``comm`` into ``outdir`` (prepared by rank 0); returns the exit code.

    :func:`fossph.app.session.run_case` with the ranks of ``comm``."""
    return session.run_case(case, outdir, quiet=quiet, resume=resume, observers=observers, ranks=MPIRanks(comm))


def cmd_run(args) -> int:
    """``fossph run`` on the ranks of ``MPI.COMM_WORLD`` (``args`` as parsed by :mod:`fossph.cli`)."""

    def work(comm):
        ranks = MPIRanks(comm)
        skip = getattr(args, "skip_mode_check", False)
        if args.restart is not None:
            return session.restart(args.restart, args.case, args.set, args.output, quiet=args.quiet,
                                   skip_mode_check=skip, ranks=ranks)
        return session.start(args.case, args.set, args.output, args.force, quiet=args.quiet,
                             skip_mode_check=skip, ranks=ranks)

    return guarded(work)


def guarded(work, comm=None) -> int:
    """Run ``work(comm)`` (returns an exit code) on every rank and end through :func:`finish`:
    one message, the same non-zero exit code on all ranks, never a hang. For scripts:
    ``sys.exit(guarded(main))`` under ``mpiexec``."""
    comm = world() if comm is None else comm
    ctl = comm.Dup()
    code, message = 0, None
    try:
        code = int(work(comm) or 0)
    except BaseException as err:  # noqa: BLE001 - every rank must reach finish(), whatever happened
        code, message = exit_for(err)
    return finish(ctl, code, message)


def finish(ctl, code: int, message: str | None, timeout: float | None = None) -> int:
    """Every rank ends here: agree on the exit code (printed once by rank 0) or abort after ``timeout``."""
    timeout = float(os.environ.get("FOSSPH_MPI_TIMEOUT", "60")) if timeout is None else timeout
    req = ctl.Ibarrier()
    start = time.monotonic()
    while not req.Test():
        if time.monotonic() - start > timeout:
            print(f"{message or 'fossph: error'} (rank {ctl.rank} of {ctl.size}; the other ranks did not "
                  f"respond within {timeout:g} s: aborting all ranks)", file=sys.stderr, flush=True)
            ctl.Abort(code or 1)
        time.sleep(0.002)
    results = ctl.allgather((code, message))
    failed = [(r, c, m) for r, (c, m) in enumerate(results) if c != 0]
    if not failed:
        return 0
    rank, final, text = failed[0]
    if ctl.rank == 0 and text:
        print(text, file=sys.stderr, flush=True)
    return final
