"""Case files on P ranks: ``mpiexec -n P fossph run CASE`` or ``mpiexec -n P python -m fossph.parallel CASE``.

The same case file, output directory layout and exit codes as the serial ``fossph run``
(:mod:`fossph.cli`), with these differences: fields are written as VTK pieces
(``fields_NNNNNN_RRRR.vtu``, one ``fields_NNNNNN.pvtu`` per time, one ``fields.pvd``);
checkpoints are per rank (``checkpoint.rRRRR.npz``) and a restart needs the same number of
ranks; plots are not drawn (the series is a parallel one); only the explicit integrators run.

Every rank ends through :func:`finish`, a non-blocking barrier on a private communicator: when
all ranks arrive (success, or an error they agreed on), rank 0 prints one message and all exit
with the same code; a rank whose error the others cannot see (they wait on it) calls
``MPI_Abort`` after ``FOSSPH_MPI_TIMEOUT`` seconds (default 60), so the job never hangs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..app.case import CaseFile
from ..app.observers import InterruptGuard, LogObserver, ProgressBar, RunLog, StopRequested
from ..app.run import elapsed, prepare_output, probe_rows, run_info, summary_head, summary_steps
from ..errors import FossphError, InputError, NumericalError, StabilityError
from ..io.atomic import atomic_write
from ..io.tables import read_json, write_json
from .comm import collective, world
from .model import DistributedModel
from .output import (
    ParallelCheckpointer,
    ParallelInterruptGuard,
    ParallelProbeRecorder,
    ParallelVTKWriter,
    checkpoint_ranks,
    load_rank_checkpoint,
)
from .partition import balance
from .simulation import ParallelSimulation

PARALLEL_GLOBS = ("fields_*.vtu", "fields_*.pvtu", "checkpoint.r*.npz")


def _material_source(case, p):
    """Material and source of a case on the global particles (as :meth:`CaseFile.model` builds them)."""
    return case.material_and_source(p)


def distributed_generation(case) -> bool:
    """Whether a case's particles are generated distributed (interval/rectangle/box domains with
    spacing volumes); shapes domains and number-density volumes build the global set on every rank."""
    return case.shape_domain is None and case.volume == "spacing"


def _silent(message: str) -> None:
    pass


class _GlobalLog(LogObserver):
    """The serial log lines, with the temperature range reduced over the ranks (rank 0 writes)."""

    def __init__(self, log, model):
        super().__init__(log)
        self.model = model

    def on_output(self, sim) -> None:
        lo = self.model.allreduce(float(np.min(sim.T)), "min")
        hi = self.model.allreduce(float(np.max(sim.T)), "max")
        self.log(f"output t = {sim.t:.9g}: step {sim.steps}, T in [{lo:.6g}, {hi:.6g}], "
                 f"{time.perf_counter() - self._t0:.2f} s")


def run_case(comm, case, outdir: Path, *, quiet: bool = False, resume: bool = False, observers=()) -> int:
    """Run a case on the ranks of ``comm`` into ``outdir`` (prepared by rank 0); returns the exit code."""
    rank0 = comm.rank == 0
    t_start = time.perf_counter()
    with collective(comm):
        if case.implicit:
            raise InputError(f"time.integrator: {case.integrator!r} is implicit; parallel runs support the "
                             f"explicit integrators pc, euler, rk4 (run implicit ones serially)")
        log = RunLog(outdir / "fossph.log", append=resume) if rank0 else _silent
        if rank0 and not resume:
            with atomic_write(outdir / "case.toml") as fh:
                fh.write(case.text)
        log(f"fossph {__version__}: case {case.name} from {case.origin} on {comm.size} ranks"
            + (" (restart)" if resume else ""))
        distributed = distributed_generation(case)
        if not distributed:
            p = case.particles()
            material, source = _material_source(case, p)
    state = summary = None
    try:
        if distributed:  # lattice domains: each rank generates its own particles and halo only
            model = DistributedModel.from_lattice(comm, case.lattice_coordinates(), None, case.conditions,
                                                  smoothing=case.smoothing, jitter=case.jitter, seed=case.seed,
                                                  scheme=case.scheme, kernel=case.kernel,
                                                  properties=case.material_and_source,
                                                  positive=getattr(case, "positive", None))
        else:
            model = DistributedModel(comm, p, material, case.conditions, source=source, scheme=case.scheme,
                                     kernel=case.kernel, positive=getattr(case, "positive", None))
        initial = case.initial_value()
        with collective(comm):
            case._check_conductivity_range(model, model.initial(initial))
        sim = ParallelSimulation(model, initial, dt=case.dt, integrator=case.integrator, safety=case.safety)
    except FossphError as err:
        with collective(comm):
            if rank0:
                log(f"error: {err}")
                _summary(outdir, case, None, None, "failed", str(err), t_start, comm.size)
        raise
    bal = balance(None, comm.size, model.counts())
    wide = model.wide
    halo = comm.gather(int((wide.domain if wide is not None else model.domain).halo.size), root=0)
    rate = ("compiled per-rank operator, one halo exchange a rate" if model.operator is not None else
            "positive stencils, one halo exchange a rate" if wide is not None else
            f"two-pass, two halo exchanges a rate ({model.operator_why})")
    log(f"{model.n_global} particles ({case.domain_type} {case.domain_text()}) on {comm.size} ranks "
        f"(owned {min(bal['counts'])}-{max(bal['counts'])}, balance {bal['max_deviation']:.2%}, halo "
        f"{min(halo) if halo else 0}-{max(halo) if halo else 0}; particles generated "
        f"{'per rank' if model.lattice is not None else 'on every rank'}; rate: {rate}), scheme {case.scheme}, "
        f"integrator "
        f"{case.integrator}, dt = {sim.dt:.6g} (stable limit {sim.dt_limit:.6g})")
    times = [0.0, *case.times]
    resume_time = last_output = None
    prior_wall = 0.0
    if resume:
        state, meta = load_rank_checkpoint(outdir, model)
        if meta.get("status") == "completed":
            if rank0 and not quiet:
                print(f"fossph: the run in {outdir} is complete; nothing to continue")
            return 0
        sim.restore(state)
        prior_wall = float(meta.get("wall_time_s", 0.0))
        last_output = meta.get("last_output")
        done = -math.inf if last_output is None else float(last_output)
        times = [t for t in case.times if t > done and abs(t - done) > 1e-12 * max(1.0, abs(t))]
        if last_output is None:
            times = [0.0, *times]
        resume_time = sim.t

    def meta():
        return {"case_sha256": case.sha256, "name": case.name, "n": model.n_global,
                "wall_time_s": prior_wall + time.perf_counter() - t_start}

    checkpointer = ParallelCheckpointer(outdir, model, meta, case.output.checkpoint_seconds,
                                        case.output.checkpoint_steps, last_output, log)
    attached = []
    with collective(comm):
        if case.output.vtk:
            attached.append(ParallelVTKWriter(outdir, model, resume_time=resume_time))
    if case.probes:
        recorder = ParallelProbeRecorder(outdir / "probes.csv", model, case.probes, case.output.probe_every,
                                         resume_time, end=case.end)
        checkpointer.before_save.append(recorder.flush)
        attached.append(recorder)
    attached.append(_GlobalLog(log, model))
    if rank0:  # progress on rank 0 only: the bar communicates nothing
        attached.append(ProgressBar(case.end, enabled=not quiet and sys.stderr.isatty()))
    attached += [checkpointer, *observers]
    info = {}
    with InterruptGuard() as guard:
        attached.append(ParallelInterruptGuard(guard, comm))
        try:
            if times:
                info = sim.run(times, attached).info
        except StopRequested as stop:
            checkpointer.save(sim, "interrupted")
            if rank0:
                _summary(outdir, case, model, sim, "interrupted", None, t_start, comm.size, prior_wall)
                log(f"interrupted ({stop}) at t = {sim.t:.9g}; continue with: "
                    f"mpiexec -n {comm.size} fossph run --restart {outdir}")
            return stop.exit_code
        except FossphError as err:
            if rank0:
                log(f"error: {err}")
                _summary(outdir, case, model, sim, "failed", str(err), t_start, comm.size, prior_wall)
            raise
    checkpointer.save(sim, "completed")
    probes = None
    with collective(comm):
        if rank0:
            summary = _summary(outdir, case, model, sim, "completed", None, t_start, comm.size, prior_wall,
                               info, bal)
            log(f"completed: {sim.steps} steps, {summary['wall_time_s']:.2f} s on {comm.size} ranks")
            probes = summary.get("probes")
    if rank0 and not quiet:
        print(f"fossph {__version__}: {case.name}: {model.n_global} particles ({model.dim}D, {case.scheme}) on "
              f"{comm.size} ranks, dt = {sim.dt:.6g} (stable limit {sim.dt_limit:.3g}), {sim.steps} steps in "
              f"{summary['wall_time_s']:.2f} s")
        for name, entry in (probes or {}).items():
            print(f"probe {name} at ({', '.join(f'{c:g}' for c in entry['point'])}): "
                  + ", ".join(f"T({t:g}) = {v:.6g}" for t, v in zip(entry["times"], entry["values"])))
        print(f"results in {outdir}/ (summary.json{', probes.csv' if case.probes else ''}"
              f"{'; ParaView: fields.pvd' if case.output.vtk else ''})")
    return 0


def _summary(outdir, case, model, sim, status, message, t_start, ranks, prior_wall=0.0, info=None, bal=None):
    out = summary_head(case, status, message, ranks=ranks)
    if model is not None:
        out.update(particles=model.n_global, dim=model.dim, scheme=case.scheme, kernel=case.kernel,
                   integrator=case.integrator,
                   particle_generation="distributed" if model.lattice is not None else "replicated")
    if bal is not None:
        out["partition"] = {"counts": bal["counts"], "max_deviation": bal["max_deviation"]}
    if sim is not None:
        out.update(summary_steps(case, sim))
    if info:
        out["run_info"] = run_info(info)
    out.update(wall_time_s=elapsed(t_start, prior_wall), output_times=list(case.times))
    if sim is not None and case.probes and (outdir / "probes.csv").is_file():
        # the rows at the output times (probes.csv may hold a dense history), as the serial summary
        out["probes"] = probe_rows(outdir, case)
    out["files"] = sorted(f.name for f in outdir.iterdir() if f.is_file() and ".tmp" not in f.name
                          and not f.name.endswith((".vtu", ".pvtu")))
    write_json(outdir / "summary.json", out)
    return out


# --------------------------------------------------------------------------- commands
def _prepare(comm, args):
    """(case, outdir, resume) from the command line (rank 0 touches the directory; collective)."""
    outdir = None
    with collective(comm):
        if args.restart is not None:
            d = Path(args.restart)
            if args.set:
                raise InputError("--set cannot be used with --restart: the case is the one stored in DIR/case.toml")
            if not (d / "case.toml").is_file():
                raise InputError(f"--restart {d}: no case.toml there (not a fossph run directory)")
            if checkpoint_ranks(d) == 0:
                raise InputError(f"--restart {d}: no per-rank checkpoints (checkpoint.rNNNN.npz) there; "
                                 "nothing to continue")
            summary = read_json(d / "summary.json") if (d / "summary.json").is_file() else {}
            case = CaseFile.from_text((d / "case.toml").read_text(encoding="utf-8"), str(d / "case.toml"),
                                      str(summary.get("name", "case")) if isinstance(summary, dict) else "case")
            if args.case is not None and CaseFile.load(args.case).data != case.data:
                raise InputError(f"--restart {d}: {args.case} is not the case of that run")
            return case, d, True
        if args.case is None:
            raise InputError("fossph run needs a CASE (a .toml file or an example name; see fossph examples)")
        case = CaseFile.load(args.case, args.set)
        if comm.rank == 0:
            outdir = prepare_output(args.output, case.name, args.force)
            for pattern in PARALLEL_GLOBS:
                for f in outdir.glob(pattern):
                    f.unlink(missing_ok=True)
    return case, Path(comm.bcast(str(outdir) if outdir is not None else None, root=0)), False


def cmd_run(args) -> int:
    """``fossph run`` on the ranks of ``MPI.COMM_WORLD`` (``args`` as parsed by :mod:`fossph.cli`)."""

    def work(comm):
        case, outdir, resume = _prepare(comm, args)
        return run_case(comm, case, outdir, quiet=args.quiet, resume=resume)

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
    except InputError as err:
        code, message = 2, f"fossph: error: {_one_line(err)}"
    except (NumericalError, StabilityError) as err:
        code, message = 1, f"fossph: numerical failure: {_one_line(err)}"
    except FossphError as err:
        code, message = 1, f"fossph: error: {_one_line(err)}"
    except OSError as err:
        code, message = 2, f"fossph: error: {_one_line(err)}"
    except KeyboardInterrupt:
        code, message = 130, "fossph: interrupted"
    except BaseException as err:  # noqa: BLE001 - a bug or an unexpected failure on this rank
        code, message = 1, f"fossph: error: {type(err).__name__}: {_one_line(err)}"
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


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m fossph.parallel",
                                     description="Run a fossph case file on the ranks of mpiexec.")
    parser.add_argument("case", nargs="?", help="case file or example name (optional with --restart)")
    parser.add_argument("-o", "--output", help="output directory (default results/NAME)")
    parser.add_argument("--force", action="store_true", help="replace the fossph files in an existing directory")
    parser.add_argument("--restart", metavar="DIR", help="continue the run in DIR (same number of ranks)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a case value")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return cmd_run(args)
