"""Command line: ``fossph run | check | plot | examples | validate`` (``fossph --help``).

A thin layer over :class:`fossph.io.case.CaseFile` and the observers of
:mod:`fossph.io.observers`.  Exit codes: 0 success, 1 numerical failure (instability,
non-finite temperatures), 2 bad input (one line ``fossph: error: <field>: <message>``,
never a traceback), 130 / 143 interrupted by SIGINT / SIGTERM (a checkpoint is written;
continue with ``fossph run --restart DIR``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .app.case import UNSET, CaseFile, example_path, list_examples
from .app.observers import (
    Checkpointer,
    InterruptGuard,
    LogObserver,
    ProbeRecorder,
    ProfileWriter,
    ProgressBar,
    RunLog,
    SetupPhases,
    StopRequested,
    VTKWriter,
)
from .app.run import (
    clean_stale_temporaries,
    json_list,
    output_rows,
    peak_memory_mib,
    prepare_output,
    run_info,
    summary_head,
    summary_steps,
)
from .app.stencils import stencil_lines as _stencil_lines
from .errors import FossphError, InputError, NumericalError, StabilityError
from .io.atomic import DirectoryLock, atomic_write, ensure_directory
from .io.tables import read_json, read_probes, same_time, write_json


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line ``fossph: error: ...`` and exit 2."""

    def error(self, message: str):
        raise _UsageError(f"{message} (see {self.prog} --help)")


# --------------------------------------------------------------------------- run
def _probe_summary(outdir: Path, case: CaseFile) -> dict:
    times, values = output_rows(outdir, case)
    out = {}
    for name, point in case.probes.items():
        entry = {"point": list(point), "times": times.tolist(), "values": json_list(values.get(name, []))}
        if case.exact is not None and times.size:
            ex = np.array([case.exact(np.array([point]), t)[0] for t in times])
            entry["exact"] = ex.tolist()
            err = np.abs(values[name] - ex)
            if np.all(np.isfinite(err)):
                entry["max_abs_error"] = float(err.max())
        out[name] = entry
    return out


def _field_error(case: CaseFile, model, T: np.ndarray, t: float) -> dict | None:
    """Error against the exact solution over the particles not held by Dirichlet walls.

    Dirichlet particles carry prescribed data (at corners the mean of the walls meeting
    there, where the exact solution is discontinuous), so they are left out.
    """
    if case.exact is None or not np.all(np.isfinite(T)) or not np.any(model.free):
        return None
    from .geometry import spread_subset

    free = np.flatnonzero(model.free)
    total = free.size
    free = free[spread_subset(model.particles.x[free], MAX_ERROR_POINTS)]  # all of them up to the limit
    ex = case.exact(model.particles.x[free], t)
    diff = T[free] - ex
    norm = float(np.linalg.norm(ex))
    worst = int(np.argmax(np.abs(diff)))
    out = {"time": t, "particles": int(free.size), "max_abs": float(np.abs(diff[worst])),
           "max_at": model.particles.x[free][worst].tolist(),
           "relative_l2": float(np.linalg.norm(diff) / norm) if norm > 0 else None}
    if free.size < total:
        out["subset_of"] = int(total)  # an evenly spread subset of the free particles
    # away from the walls: where walls with different values meet (the plate's 500 / 100 C corners)
    # the exact solution is discontinuous and the error next to them says little about the field
    x = model.particles.x[free]
    lo, hi = x.min(axis=0), x.max(axis=0)
    margin = INTERIOR_MARGIN * float(np.min(hi - lo)) if x.shape[0] > 1 else 0.0
    inner = np.all((x >= lo + margin) & (x <= hi - margin), axis=1)
    if np.any(inner) and margin > 0:
        k = int(np.argmax(np.abs(diff) * inner))
        out.update(interior_margin=margin, interior_max_abs=float(abs(diff[k])), interior_max_at=x[k].tolist())
    return out


#: the field error is also given over the particles at least this fraction of the domain's width
#: away from its bounding box (away from corner singularities of the boundary data)
INTERIOR_MARGIN = 0.1


#: the field error against an exact solution is evaluated on an evenly spread subset of at most
#: about this many free particles (an exact series over 1e6 particles took ~7 s per output time)
MAX_ERROR_POINTS = 200_000


class _Run:
    """The bookkeeping of one ``fossph run`` session (fresh or restarted)."""

    def __init__(self, case: CaseFile, outdir: Path, resume: tuple[dict, dict] | None):
        self.case, self.outdir = case, outdir
        self.state, self.meta = resume if resume else (None, {})
        self.prior_wall = float(self.meta.get("wall_time_s", 0.0))
        self.restarts = int(self.meta.get("restarts", -1)) + 1 if resume else 0
        self.t0 = time.perf_counter()
        self.sim = None
        self.built = None
        self.info: dict = {}

    def wall(self) -> float:
        return self.prior_wall + time.perf_counter() - self.t0

    def checkpoint_meta(self) -> dict:
        return {"case_sha256": self.case.sha256, "name": self.case.name, "n": self.built.model.n,
                "wall_time_s": self.wall(), "restarts": self.restarts}

    def summary(self, status: str, message: str | None = None) -> dict:
        case, sim = self.case, self.sim
        out = summary_head(case, status, message)
        if self.built is not None:
            model = self.built.model
            out.update(particles=model.n, dim=model.dim, scheme=case.scheme, kernel=case.kernel,
                       integrator=case.integrator)
        if sim is not None:
            out.update(summary_steps(case, sim))
        if self.info:
            out["run_info"] = run_info(self.info)
        out.update(wall_time_s=self.wall(), wall_time_session_s=time.perf_counter() - self.t0,
                   restarts=self.restarts, peak_memory_mib=peak_memory_mib(),
                   output_times=list(case.times))
        if sim is not None and case.probes:
            out["probes"] = _probe_summary(self.outdir, case)
        if sim is not None and status == "completed":
            err = _field_error(case, self.built.model, sim.T, sim.t)
            if err is not None:
                out["field_error"] = err
        out["files"] = sorted(p.name for p in self.outdir.iterdir()
                              if p.is_file() and ".tmp" not in p.name and not p.name.startswith("."))
        return out

    def write_summary(self, status: str, message: str | None = None) -> None:
        write_json(self.outdir / "summary.json", self.summary(status, message))


def run_case(case: CaseFile, outdir: Path, *, quiet: bool = False, resume: tuple[dict, dict] | None = None,
             observers=(), skip_mode_check: bool = False) -> int:
    """Run a case into ``outdir`` (already prepared); returns the exit code.

    ``resume`` is ``(state, meta)`` of a checkpoint.  ``observers`` are attached after the
    built-in ones (tests use this to interrupt a run at a known step).
    """
    if getattr(case, "efg", None) is not None:  # an [efg] section: the element-free Galerkin method
        if resume is not None:
            raise InputError("EFG runs write no checkpoint and cannot be restarted; run the case again")
        from .efg.case import run_efg_case

        return run_efg_case(case, outdir, quiet=quiet)
    run = _Run(case, outdir, resume)
    log = RunLog(outdir / "fossph.log", append=resume is not None)
    if resume is None:
        with atomic_write(outdir / "case.toml") as fh:
            fh.write(case.text)
        run.write_summary("running")
        log(f"fossph {__version__}: case {case.name} from {case.origin}")
        for note in getattr(case, "notes", ()):
            log(f"note: {note}")
    else:
        log(f"fossph {__version__}: restart {run.restarts} of case {case.name} from t = {run.state['t']:.9g}")
    if case.output.vtk:
        try:
            import meshio  # noqa: F401
        except ImportError:
            raise InputError("output.vtk: VTK output needs meshio: pip install 'fossph[vtk]' "
                             "(or set output.vtk = false)") from None
    guard = InterruptGuard(immediate=True)  # in set-up a signal stops at once: nothing to checkpoint
    phases = SetupPhases(None if quiet else sys.stderr, log=log)
    with guard:
        try:
            run.built = built = case.build(phases)
            with phases("stable time step" + ("" if _KERNELS_COMPILED else " (and compiling kernels, first run only)")):
                run.sim = sim = case.simulation(built)
            if resume is not None:
                try:
                    sim.restore(run.state)
                except InputError as err:
                    raise InputError(f"checkpoint {outdir / 'checkpoint.npz'}: {err}") from None
            if skip_mode_check:
                sim.check_modes = False
                log(f"growing-mode check skipped (--skip-mode-check): {SKIP_RISK}")
                run.info["mode_check"] = "skipped"
                if not quiet:
                    print(f"fossph: note: growing-mode check skipped: {SKIP_RISK}", file=sys.stderr)
            else:
                with phases("growing-mode check"):
                    sim.growth_rate(max(case.end - sim.t, 0.0))
        except (StopRequested, KeyboardInterrupt) as stop:
            guard.shield()
            code = stop.exit_code if isinstance(stop, StopRequested) else 130
            name = str(stop) if isinstance(stop, StopRequested) else "SIGINT"
            log(f"interrupted ({name}) during set-up; nothing to checkpoint")
            run.write_summary("interrupted", f"interrupted ({name}) during set-up")
            print(f"fossph: interrupted ({name}) during set-up; nothing to continue from", file=sys.stderr)
            return code
        except FossphError as err:
            guard.shield()
            log(f"error: {err}")
            run.write_summary("failed", str(err))
            raise
        _mark_compiled()
        run.info["setup_s"] = round(sum(phases.times.values()), 3)
        model = built.model
        log(f"{model.n} particles ({case.domain_type} {case.domain_text()}), scheme {case.scheme}, "
            f"integrator {case.integrator}, dt = {sim.dt:.6g} (stable limit {sim.dt_limit:.6g}); "
            f"set-up {phases.text()}")
        for line in _stencil_lines(model):
            log(line)
        if resume is None:
            times = [0.0, *case.times]
            resume_time = None
            last_output = None
        else:
            last_output = run.meta.get("last_output")
            done = -math.inf if last_output is None else float(last_output)
            times = [t for t in case.times if t > done and not same_time(t, done)]
            resume_time = sim.t
            if last_output is None:
                times = [0.0, *times]
        checkpointer = Checkpointer(outdir / "checkpoint.npz", run.checkpoint_meta, case.output.checkpoint_seconds,
                                    case.output.checkpoint_steps, last_output, log)
        attached = []
        if case.output.vtk:
            attached.append(VTKWriter(outdir, model, resume_time))
        elif case.dim == 1 and case.output.plots:  # no VTK: keep the 1D profiles for the plot
            attached.append(ProfileWriter(outdir / "profiles.csv", model, resume_time))
        if case.probes:
            attached.append(ProbeRecorder(outdir / "probes.csv", model, case.probes, case.output.probe_every,
                                          resume_time, end=case.end))
        progress = ProgressBar(case.end, enabled=not quiet and sys.stderr.isatty())
        attached += [LogObserver(log), checkpointer, progress, *observers]
        guard.immediate = False  # stepping: stop at the next step boundary, with a checkpoint
        attached.append(guard)
        try:
            if times:
                info = sim.run(times, attached).info
                run.info = {**info, **{k: v for k, v in run.info.items() if k in ("setup_s", "mode_check")}}
        except (StopRequested, KeyboardInterrupt) as stop:
            guard.shield()  # a second signal must not cut the checkpoint and summary short
            code = stop.exit_code if isinstance(stop, StopRequested) else 130
            if isinstance(stop, KeyboardInterrupt) and guard.signum is not None:
                log("aborted by a repeated interrupt: no checkpoint written")
                run.write_summary("aborted")
                print("fossph: aborted (repeated interrupt); no checkpoint written", file=sys.stderr)
                return code
            checkpointer.save(sim, "interrupted")
            run.write_summary("interrupted")
            reason = str(stop) or "KeyboardInterrupt"
            log(f"interrupted ({reason}) at t = {sim.t:.9g}; continue with: fossph run --restart {outdir}")
            print(f"fossph: interrupted at t = {sim.t:.6g} (step {sim.steps}); checkpoint written; "
                  f"continue with: fossph run --restart {outdir}", file=sys.stderr)
            return code
        except FossphError as err:
            guard.shield()
            log(f"error: {err}")
            _try_summary(run, "failed", str(err))
            raise
        except OSError as err:  # disk full, a file system gone read-only: name the file
            guard.shield()
            message = _os_error_text(err)
            log(f"error: {message}")
            _try_summary(run, "failed", message)
            raise InputError(message) from None
        guard.shield()
        if run.info.get("growth_warning"):
            log(f"warning: {run.info['growth_warning']}")
            if not quiet:
                print(f"fossph: warning: {run.info['growth_warning']}", file=sys.stderr)
        checkpointer.save(sim, "completed")
        run.write_summary("completed")
    files = []
    if case.output.plots:
        try:
            files = draw_plots(outdir, case)
        except FossphError as err:  # matplotlib missing: the results are still written
            log(f"no plots: {err}")
            print(f"fossph: no plots ({err})", file=sys.stderr)
    run.write_summary("completed")
    log(f"completed: {sim.steps} steps, {run.wall():.2f} s" + (f"; plots: {', '.join(files)}" if files else ""))
    if not quiet:
        _report(run, files)
    return 0


#: whether this process has compiled its kernels already (the first set-up compiles numba kernels)
_KERNELS_COMPILED = False


def _mark_compiled() -> None:
    global _KERNELS_COMPILED
    _KERNELS_COMPILED = True


def _os_error_text(err: OSError) -> str:
    where = f" {err.filename}" if getattr(err, "filename", None) else ""
    return f"cannot write{where}: {err.strerror or err}"


def _try_summary(run: "_Run", status: str, message: str) -> None:
    """Write the summary of a failed run if the disk still allows it (it may be full)."""
    try:
        run.write_summary(status, message)
    except (OSError, FossphError):
        pass


def _report(run: _Run, plots: list[str]) -> None:
    case, sim, model = run.case, run.sim, run.built.model
    limit = f"stable limit {sim.dt_limit:.3g}" if math.isfinite(sim.dt_limit) else f"implicit {case.integrator}"
    step = "last dt" if getattr(sim, "adaptive", False) else "dt"
    print(f"fossph {__version__}: {case.name}: {model.n} particles ({model.dim}D, {case.scheme}), "
          f"{step} = {sim.dt:.6g} ({limit}), {sim.steps} steps in {run.wall():.2f} s")
    times, values = output_rows(run.outdir, case)
    if case.probes and case.exact is None and not case.references:
        names = list(case.probes)
        print("probes at " + "; ".join(f"{k} ({', '.join(f'{c:g}' for c in case.probes[k])})" for k in names) + ":")
        print(" ".join([f"{'t':>9}", *(f"{k[:12]:>12}" for k in names)]))
        for i, t in enumerate(times):
            print(" ".join([f"{t:9.4g}", *(f"{values[k][i]:12.6g}" for k in names)]))
    for name, point in case.probes.items() if case.exact is not None or case.references else ():
        ref = case.references.get(name)
        cols = [f"{'t':>9}", f"{'fossph':>12}"]
        if case.exact is not None:
            cols += [f"{case.exact.label:>12}", f"{'error':>10}"]
        if ref is not None:
            cols.append(f"{ref.label:>9}")
        print(f"probe {name} at ({', '.join(f'{c:g}' for c in point)}):")
        print(" ".join(cols))
        for t, v in zip(times, values[name]):
            row = [f"{t:9.4g}", f"{v:12.6g}"]
            if case.exact is not None:
                e = float(case.exact(np.array([point]), t)[0])
                row += [f"{e:12.6g}", f"{v - e:+10.2e}"]
            if ref is not None:
                r = ref.at(t)
                row.append(f"{r:9g}" if r is not None else f"{'':9}")
            print(" ".join(row))
    err = _field_error(case, model, sim.T, sim.t)
    if err is not None:
        rel = f", relative L2 {err['relative_l2']:.3e}" if err["relative_l2"] is not None else ""
        where = ", ".join(f"{c:.4g}" for c in err["max_at"])
        which = (f"{err['particles']} of the {err['subset_of']} particles off Dirichlet walls, evenly spread"
                 if "subset_of" in err else f"{err['particles']} particles off Dirichlet walls")
        print(f"field at t = {sim.t:g} ({which}): "
              f"max |T - {case.exact.label}| = {err['max_abs']:.3e} at ({where}){rel}")
        if "interior_max_abs" in err and err["interior_max_abs"] < err["max_abs"]:
            inner = ", ".join(f"{c:.4g}" for c in err["interior_max_at"])
            print(f"  (largest next to the walls, where the boundary data may jump, e.g. at a corner; "
                  f"{INTERIOR_MARGIN:.0%} of the width or more inside: max {err['interior_max_abs']:.3e} at ({inner}))")
    extra = f"; plots {', '.join(plots)}" if plots else ""
    pvd = "; ParaView: fields.pvd" if case.output.vtk else ""
    print(f"results in {run.outdir}/ (summary.json, probes.csv{pvd}{extra})" if case.probes
          else f"results in {run.outdir}/ (summary.json{pvd}{extra})")


# --------------------------------------------------------------------------- plots
def _pick(times: list[float], most: int) -> list[int]:
    """Indices of at most ``most`` output times, evenly spread, the last included, t = 0 left out."""
    idx = [i for i, t in enumerate(times) if t > 0] or list(range(len(times)))
    if len(idx) <= most:
        return idx
    return [idx[int(round(k))] for k in np.linspace(0, len(idx) - 1, most)]


def _label(case: CaseFile, quantity: str, symbol: str) -> str:
    unit = case.units.get(quantity) if hasattr(case, "units") else None
    return f"{symbol} [{unit}]" if unit else symbol


def _profiles_1d(outdir: Path) -> tuple[list[float], np.ndarray, list[np.ndarray]] | None:
    """``profiles.csv`` (a 1D run without VTK output): times, x and the fields."""
    path = outdir / "profiles.csv"
    if not path.is_file():
        return None
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
        times = [float(c.split("=", 1)[1]) for c in lines[0].split(",")[1:]]
        data = np.array([[float(v) for v in line.split(",")] for line in lines[1:] if line.strip()])
    except (OSError, ValueError, IndexError) as err:
        raise InputError(f"cannot read {path}: {err}") from None
    if data.ndim != 2 or data.shape[1] != len(times) + 1:
        raise InputError(f"cannot read {path}: malformed table")
    return times, data[:, 0], [data[:, j + 1] for j in range(len(times))]


def draw_plots(outdir: Path, case: CaseFile) -> list[str]:
    """Redraw the PNG plots (and the GIF if ``output.animation``) of a run from its files."""
    from .io import plots
    from .io.vtk import read_series

    written: list[Path] = []
    title = f"{case.name}: temperature"
    T_label = _label(case, "temperature", "temperature T")
    x_label = _label(case, "length", "x")
    series = read_series(outdir) if (outdir / "fields.pvd").is_file() else []
    if series:
        times = [t for t, _ in series]
        x = np.asarray(series[0][1].points)[:, :case.dim]
        fields = [np.asarray(m.point_data["temperature"], dtype=float) for _, m in series]
    elif case.dim == 1 and (profiles := _profiles_1d(outdir)) is not None:
        times, x1, fields = profiles
        x = x1[:, None]
    else:
        times, x, fields = [], None, []
    if fields:
        ex = case.exact
        if case.dim == 1:
            sel = _pick(times, 8)
            exact = None if ex is None or ex.steady else (lambda xf, t: ex(xf[:, None], t))
            steady = (lambda xf: ex(xf[:, None], 0.0)) if ex is not None and ex.steady else None
            written.append(plots.plot_profiles_1d(outdir / "profiles.png", x[:, 0], [times[i] for i in sel],
                                                  [fields[i] for i in sel], exact=exact, title=title,
                                                  xlabel=x_label, ylabel=T_label, steady=steady))
        elif case.dim == 2:
            sel = _pick(times, 6)
            written.append(plots.plot_contours_2d(outdir / "contours.png", x, [fields[i] for i in sel],
                                                  [times[i] for i in sel], title=title, label=T_label))
            if case.output.animation:
                frames = sorted({0, *_pick(times, 199)})  # the initial state and at most 199 more
                written.append(plots.animate_2d(outdir / "animation.gif", x, [times[i] for i in frames],
                                                [fields[i] for i in frames], title=case.name))
        else:
            z = x[:, 2]
            mid = 0.5 * (case.lower[2] + case.upper[2])
            layer = z[np.argmin(np.abs(z - mid))]
            step = (case.upper[2] - case.lower[2]) / (case.n[2] - 1)
            mask = np.abs(z - layer) <= 0.25 * step
            if mask.sum() >= 3:
                sel = _pick(times, 6)
                written.append(plots.plot_contours_2d(outdir / "slice.png", x[mask, :2],
                                                      [fields[i][mask] for i in sel], [times[i] for i in sel],
                                                      title=f"{title}, slice z = {layer:.4g}", label=T_label))
    if (outdir / "probes.csv").is_file():
        t, values = read_probes(outdir / "probes.csv")
        if t.size >= 2 and values:
            exact = None
            if case.exact is not None:
                te = t[np.unique(np.linspace(0, t.size - 1, min(t.size, 400)).astype(int))]
                exact = {k: (te, np.array([case.exact(np.array([case.probes[k]]), tt)[0] for tt in te]))
                         for k in values if k in case.probes}
            refs = {k: (r.label, r.times, r.values) for k, r in case.references.items() if k in values}
            written.append(plots.plot_probes(outdir / "probes.png", t, values, title=f"{case.name}: probes",
                                             xlabel=_label(case, "time", "time t"), ylabel=T_label,
                                             exact=exact, references=refs,
                                             output_times=[0.0, *case.times]))
    return [p.name for p in written]


# --------------------------------------------------------------------------- commands
def cmd_run(args) -> int:
    from .parallel.launch import launched_size  # reads the environment only: no mpi4py

    if launched_size() > 1:  # mpiexec -n P fossph run ...: fossph.parallel runs it on P ranks
        from .parallel.run import cmd_run as parallel_cmd_run

        return parallel_cmd_run(args)
    if args.restart is not None:
        return _restart(args)
    if args.case is None:
        raise InputError("fossph run needs a CASE (a .toml file or an example name; see fossph examples)")
    case = CaseFile.load(args.case, args.set)
    _print_notes(case, args.quiet)
    with DirectoryLock() as lock:
        outdir = prepare_output(args.output, case.name, args.force, lock)
        return run_case(case, outdir, quiet=args.quiet, skip_mode_check=args.skip_mode_check)


def _print_notes(case: CaseFile, quiet: bool) -> None:
    if not quiet:
        for note in getattr(case, "notes", ()):
            print(f"fossph: note: {note}", file=sys.stderr)


def _restart(args) -> int:
    from .io.checkpoint import load_checkpoint

    d = Path(args.restart)
    if args.set:
        raise InputError("--set / --unset cannot be used with --restart: the case is the one stored in "
                         "DIR/case.toml")
    if args.output is not None and Path(args.output).resolve() != d.resolve():
        raise InputError("-o cannot be used with --restart: the run continues in the restart directory")
    if not d.is_dir():
        raise InputError(f"--restart {d}: no such directory")
    if not (d / "case.toml").is_file():
        raise InputError(f"--restart {d}: no case.toml there (not a fossph run directory)")
    if not (d / "checkpoint.npz").is_file():
        raise InputError(f"--restart {d}: no checkpoint.npz there; nothing to continue")
    state = load_checkpoint(d / "checkpoint.npz")
    meta = _checked_meta(state.pop("meta"), d / "checkpoint.npz")
    try:
        text = (d / "case.toml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read {d / 'case.toml'}: {err}") from None
    case = CaseFile.from_text(text, str(d / "case.toml"), str(meta.get("name", "case")))
    if meta.get("case_sha256") != case.sha256:
        raise InputError(f"--restart {d}: case.toml changed after the checkpoint was written; "
                         "a restart must continue the same case")
    if args.case is not None and CaseFile.load(args.case).data != case.data:
        raise InputError(f"--restart {d}: {args.case} is not the case of that run (see {d / 'case.toml'})")
    if meta.get("status") == "completed":
        if not args.quiet:
            print(f"fossph: the run in {d} is complete; nothing to continue")
        return 0
    with DirectoryLock() as lock:
        lock.acquire(d)
        removed = clean_stale_temporaries(d)  # again, now that no other run can be writing them
        if removed and not args.quiet:
            print(f"fossph: removed {len(removed)} temporary file(s) of an interrupted write: {', '.join(removed)}",
                  file=sys.stderr)
        return run_case(case, d, quiet=args.quiet, resume=(state, meta), skip_mode_check=args.skip_mode_check)


def _checked_meta(meta, path: Path) -> dict:
    """The run's entries of a checkpoint's meta, checked (a tampered file is refused, naming the entry)."""
    def bad(key, what):
        return InputError(f"checkpoint {path}: entry meta.{key} {what}")

    if not isinstance(meta, dict):
        raise InputError(f"checkpoint {path}: meta is not a table")
    for key in ("case_sha256", "name", "status"):
        if key in meta and not isinstance(meta[key], str):
            raise bad(key, f"must be a string, got {type(meta[key]).__name__}")
    if not isinstance(meta.get("case_sha256"), str):
        raise bad("case_sha256", "is missing")
    for key in ("wall_time_s",):
        v = meta.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise bad(key, f"must be a non-negative number, got {v!r}")
    for key in ("restarts", "n"):
        v = meta.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, int) or v < -1:
            raise bad(key, f"must be an integer, got {v!r}")
    v = meta.get("last_output")
    if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
        raise bad("last_output", f"must be a time or null, got {v!r}")
    return meta


def _segments_steps(times, dt: float, t0: float = 0.0) -> int:
    steps, a = 0, t0
    for b in times:
        steps += max(0, math.ceil((b - a) / dt * (1 - 1e-12)))
        a = b
    return steps


def _size(nbytes: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes:.0f} B"


def _closest_pair(x) -> float:
    """The smallest distance between two particles."""
    from scipy.spatial import cKDTree

    return float(cKDTree(x).query(x, k=2)[0][:, 1].min()) if len(x) > 1 else float("inf")


def _nbytes(m) -> int:
    return int(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes)


#: what skipping the growing-mode check risks (said wherever it is skipped)
SKIP_RISK = ("a growing mode of the operator would go unnoticed until the temperature leaves the range of "
             "the initial and boundary data, and could spoil the answer before that")

#: ``fossph check`` assembles the model only up to this many (estimated) particles unless --build
CHECK_BUILD_LIMIT = 1_000_000


def cmd_check(args) -> int:
    from .runner import Simulation

    case = CaseFile.load(args.case, args.set)
    _print_notes(case, False)
    est = getattr(case, "size_estimate", None)
    if est is not None and est.particles > CHECK_BUILD_LIMIT and not getattr(args, "build", False):
        # assembling millions of particles takes minutes: answer from the estimate
        print(f"case {case.name} ({case.origin}){': ' + case.description if case.description else ''}")
        print(f"  {'size':<11} {est.text()} at the set-up peak")
        print(f"  {'not built':<11} more than {CHECK_BUILD_LIMIT:.0e} particles: the model was not assembled, so "
              "time step, modes and run time are not estimated (fossph check --build does it)")
        print("case OK (validated, not assembled)")
        return 0
    phases = SetupPhases(sys.stderr)
    built = case.build(phases)
    model = built.model
    with phases("stable time step" + ("" if _KERNELS_COMPILED else " (and compiling kernels, first run only)")):
        try:
            sim = case.simulation(built)
            stable = True
        except StabilityError:  # report the limit, time the steps at the automatic dt, then fail
            sim = Simulation(model, built.initial, dt=None, integrator=case.integrator, safety=case.safety)
            stable = False
    if not args.skip_mode_check:
        with phases("growing-mode check"):
            sim.growth_rate(case.end)
    _mark_compiled()
    setup = sum(phases.times.values())
    adaptive = bool(getattr(sim, "adaptive", False))
    dt = sim.dt
    # time a few real steps (the first one apart: it may compile kernels)
    sim.advance_to(sim.t + dt)
    n_steps, t1 = 0, time.perf_counter()
    while n_steps < 3 or (n_steps < 200 and time.perf_counter() - t1 < 0.3):
        sim.advance_to(sim.t + dt)
        n_steps += 1
    per_step = (time.perf_counter() - t1) / n_steps
    p = model.particles
    counts = model.gradient.counts
    steps = None if adaptive else _segments_steps(case.times, dt)
    g = model.gradient
    operators = _nbytes(g.matrix())  # the gradient is stored once (stacked)
    if model.linear is not None:
        operators += _nbytes(model.linear)
    pr = g._pairs  # kept by the reference assembly only
    if pr is not None:
        operators += pr.i.nbytes + pr.j.nbytes + pr.dx.nbytes + pr.r.nbytes + pr.h.nbytes
    fields = ((6 + 2 * model.dim) + len(case.times) + 1) * model.n * 8
    limit = sim.dt_limit
    print(f"case {case.name} ({case.origin}){': ' + case.description if case.description else ''}")
    shape = " x ".join(map(str, case.n)) + f" = {model.n}" if case.dim > 1 else f"{model.n}"
    if adaptive:
        step_text = f"adaptive (error-controlled, rtol {case.rtol:g}), first step {dt:.6g}"
    elif case.dt is not None:
        step_text = f"dt = {case.dt:.6g} (given)"
    else:
        step_text = f"dt = {dt:.6g} (auto, {case.safety:g} x the limit)"
    if math.isfinite(limit):
        step_text += f"; stable explicit limit {limit:.6g}"
        if case.dt is not None:
            step_text += f" ({case.dt / limit:.0%} of it)"
    else:
        step_text += f"; no stability limit ({case.integrator} is implicit)"
    rows = [
        ("domain", f"{case.domain_type} {case.domain_text()}, {shape} particles"),
        ("particles", f"smoothing h/d = {case.smoothing:g}, kernel {case.kernel}, volume {case.volume}"
                      + (f", jitter {case.jitter:g} (seed {case.seed})" if case.jitter else "")),
        ("neighbours", f"min {counts.min()}, mean {counts.mean():.1f}, max {counts.max()} per particle"),
        ("spacing", f"smallest {p.spacing.min():.6g} (closest pair {_closest_pair(p.x):.6g})"),
        ("scheme", f"{case.scheme}, integrator {case.integrator}"),
        ("time step", step_text),
        ("steps", (f"{steps} to t = {case.end:g}" if steps is not None else f"adaptive, to t = {case.end:g}")
                  + f" ({len(case.times)} output times)"
                  + ("" if model.k.is_constant or case.dt is not None or adaptive else "; more if k(T) grows")),
        ("memory", f"~{_size(operators + fields)} estimated (operators {_size(operators)}, fields "
                   f"{_size(fields)}); this check peaked at {peak_memory_mib() or 0:.0f} MiB"),
        ("run time", (f"~{setup + steps * per_step:.3g} s estimated" if steps is not None else "not estimated")
                     + f" ({per_step * 1e3:.3g} ms per step over {n_steps} steps, + {setup:.2g} s set-up: "
                       f"{phases.text()}; "
                       "outputs not included)"),
        ("outputs", ", ".join(filter(None, [
            "VTK" if case.output.vtk else "", "plots" if case.output.plots else "",
            "animation" if case.output.animation else "",
            f"probes {', '.join(case.probes)}" if case.probes else "",
            f"exact {case.exact.name}" if case.exact else ""])) or "summary only"),
    ]
    growth = None if args.skip_mode_check else sim.growth_rate(case.end)
    if args.skip_mode_check:
        modes = f"not checked (--skip-mode-check): {SKIP_RISK}"
    elif growth is None:
        modes = "not checked (nonlinear k(T) or a very large problem)"
    elif getattr(sim, "growth_method", "") == "M-matrix":
        modes = "none possible (positive stencils: an M-matrix, every eigenvalue in a Gershgorin disc left of 0)"
    elif getattr(sim, "growth_method", "") == "symmetric":
        modes = ("none possible (compact stencils with Dirichlet walls: L symmetric negative definite, the mass "
                 "symmetric positive definite, every eigenvalue real and negative)")
    elif growth <= 0 and getattr(sim, "growth_method", "") == "screen":
        modes = (f"no growing mode (lattice screen: none grows faster than {sim.growth_threshold:.3g} 1/s, "
                 f"x100 by t = {case.end:g})")
    elif growth <= 0:
        modes = f"no growing mode (rightmost eigenvalue real part {growth:.4g} 1/s)"
    else:
        verdict = sim.growth_verdict(case.end)
        against = (f" on the answer, which decays at {verdict['answer_decay']:.4g} 1/s"
                   if verdict["answer_decay"] > 0 else "")
        modes = (f"GROWING mode, real part +{growth:.4g} 1/s: x{math.exp(min(verdict['log_factor'], 700)):.3g}"
                 f"{against} by t = {case.end:g} (runs where a mode gains more than x{sim.GROWTH_LIMIT:g} on the "
                 f"answer are refused{'' if verdict['refused'] else '; this one is accepted, with a warning'})")
    rows.insert(3, ("modes", modes))
    if model.n <= 200_000:
        from .shapes.quality import quality_report

        worst = quality_report(p).to_dict()
        rows.insert(4, ("moments", f"worst moment-matrix condition number {worst['worst_condition']:.3g} "
                                   f"at particle {worst['worst_at']} {tuple(round(c, 6) for c in worst['worst_position'])}"))
    for i, line in enumerate(_stencil_lines(model, dt_bound=True)):
        rows.insert(4 + i, ("stencils" if i == 0 else "", line))
    for key, text in rows:
        print(f"  {key:<11} {text}")
    if growth is not None and growth > 0 and (refusal := sim.growing_mode_error(case.end)) is not None:
        raise refusal
    if not stable:
        raise StabilityError(f"time.dt: dt = {case.dt:.6g} exceeds the stable limit {limit:.6g} of the "
                             f"'{case.integrator}' integrator; use dt <= {limit:.6g} or dt = \"auto\"")
    print("case OK")
    return 0


def cmd_plot(args) -> int:
    d = Path(args.dir)
    if not (d / "case.toml").is_file():
        raise InputError(f"{d} is not a fossph run directory (no case.toml)")
    name = "case"
    if (d / "summary.json").is_file():
        summary = read_json(d / "summary.json")
        if isinstance(summary, dict):
            name = str(summary.get("name", name))
    try:
        text = (d / "case.toml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read {d / 'case.toml'}: {err}") from None
    case = CaseFile.from_text(text, str(d / "case.toml"), name)
    files = draw_plots(d, case)
    if not files:
        raise InputError(f"{d} has no fields.pvd, profiles.csv or probes.csv to plot")
    print(f"wrote {', '.join(str(d / f) for f in files)}")
    return 0


def cmd_examples(args) -> int:
    if args.name is None:
        names = list_examples()
        width = max(map(len, names))
        for name, description in names.items():
            print(f"{name:<{width}}  {description}")
        print("\nrun one with: fossph run NAME; copy one out with: fossph examples NAME DIR")
        return 0
    source = example_path(args.name)
    text = source.read_text(encoding="utf-8")
    if args.dir is None:
        sys.stdout.write(text)
        return 0
    target = ensure_directory(args.dir) / f"{args.name}.toml"
    if target.exists() and not args.force:
        raise InputError(f"{target} exists; use --force to replace it")
    with atomic_write(target) as fh:
        fh.write(text)
    print(f"wrote {target}; run it with: fossph run {target}")
    return 0


def _docs_dir():
    """The shipped documents: ``fossph/docs`` in a built wheel, the checkout's ``docs/`` otherwise."""
    from importlib import resources

    shipped = resources.files("fossph") / "docs"
    if shipped.is_dir():
        return shipped
    checkout = Path(__file__).resolve().parents[2] / "docs"
    return checkout if checkout.is_dir() else None


def cmd_docs(args) -> int:
    d = _docs_dir()
    names = sorted(e.name[:-3] for e in d.iterdir() if e.name.endswith(".md")) if d is not None else []
    if not names:
        raise InputError("this build of fossph has no documents (docs/*.md)")
    if args.name is None:
        for name in names:
            print(name)
        print("\nprint one with: fossph docs NAME (e.g. fossph docs case-format)")
        return 0
    if args.name not in names:
        from .app.expressions import suggest

        raise InputError(f"unknown document {args.name!r}{suggest(args.name, names)}; documents: {', '.join(names)}")
    sys.stdout.write((d / f"{args.name}.md").read_text(encoding="utf-8"))
    return 0


def _validate(argv: list[str]) -> int:
    try:
        from .validate import cli as validate_cli
    except ModuleNotFoundError as err:
        if err.name not in ("fossph.validate", "fossph.validate.cli"):
            raise
        print("fossph validate is not available in this build", file=sys.stderr)
        return 2
    try:
        return int(validate_cli.main(argv) or 0)
    except SystemExit as exit_:  # its --help, or an argparse error of its own
        return exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 2)


def _parser() -> _Parser:
    parser = _Parser(prog="fossph", description="Meshless transient heat conduction with FO-SSPH. "
                     "Case files are described by: fossph docs case-format.")
    parser.add_argument("--version", action="version", version=f"fossph {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    overrides = dict(action="append", default=[], metavar="KEY=VALUE",
                     help="override a case value, e.g. --set domain.n=41 (repeatable); domain.n and "
                          "domain.spacing replace each other; a new time.end drops the outputs beyond it")
    unset = dict(action="append", dest="set", type=lambda key: UNSET + key, metavar="KEY",
                 help="remove a case key, e.g. --unset exact (repeatable)")

    run = sub.add_parser("run", help="run a case (a .toml file or an example name)")
    run.add_argument("case", nargs="?", help="case file or example name (optional with --restart)")
    run.add_argument("-o", "--output", help="output directory (default results/NAME)")
    run.add_argument("--force", action="store_true", help="replace the fossph files in an existing directory")
    run.add_argument("--restart", metavar="DIR", help="continue the interrupted run in DIR")
    run.add_argument("--set", **overrides)
    run.add_argument("--unset", **unset)
    run.add_argument("--skip-mode-check", action="store_true", help=f"skip the growing-mode check ({SKIP_RISK})")
    run.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a case and estimate its cost without running it")
    check.add_argument("case", help="case file or example name")
    check.add_argument("--set", **overrides)
    check.add_argument("--unset", **unset)
    check.add_argument("--skip-mode-check", action="store_true", help=f"skip the growing-mode check ({SKIP_RISK})")
    check.add_argument("--build", action="store_true",
                       help=f"assemble the model even above {CHECK_BUILD_LIMIT:.0e} particles (slow)")
    check.set_defaults(func=cmd_check)

    plot = sub.add_parser("plot", help="redraw the plots of a run directory")
    plot.add_argument("dir", help="a directory written by fossph run")
    plot.set_defaults(func=cmd_plot)

    ex = sub.add_parser("examples", help="list the shipped examples, print one, or copy one out")
    ex.add_argument("name", nargs="?", help="example name (prints it when DIR is not given)")
    ex.add_argument("dir", nargs="?", help="directory to copy the example into")
    ex.add_argument("--force", action="store_true", help="replace an existing file")
    ex.set_defaults(func=cmd_examples)

    docs = sub.add_parser("docs", help="print a shipped document: case-format (every case-file key), method")
    docs.add_argument("name", nargs="?", help="document name (lists them when not given)")
    docs.set_defaults(func=cmd_docs)

    sub.add_parser("validate", help="the validation suite (fossph validate --help)", add_help=False)
    return parser


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def main(argv=None) -> int:
    """Entry point of the ``fossph`` command; returns the exit code."""
    code = _main(argv)
    if argv is None and code in (130, 143):
        # the command was interrupted and has written what it had: a late repeated signal must not
        # turn its exit into a KeyboardInterrupt during shutdown
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    return code


def _main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["validate"]:
        return _validate(argv[1:])
    try:
        args = _parser().parse_args(argv)
    except _UsageError as err:
        print(f"fossph: error: {err}", file=sys.stderr)
        return 2
    except SystemExit as exit_:  # --help, --version
        return int(exit_.code or 0)
    try:
        return args.func(args)
    except InputError as err:
        print(f"fossph: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except (NumericalError, StabilityError) as err:
        print(f"fossph: numerical failure: {_one_line(err)}", file=sys.stderr)
        return 1
    except FossphError as err:
        print(f"fossph: error: {_one_line(err)}", file=sys.stderr)
        return 1
    except OSError as err:
        print(f"fossph: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fossph: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("fossph: error: out of memory: the problem does not fit in this machine's memory; use fewer "
              "particles or a smaller smoothing factor (FOSSPH_MEMORY_LIMIT makes the check before allocating "
              "stricter)", file=sys.stderr)
        return 2
    except Exception as err:  # noqa: BLE001 - a bug: one line, the traceback on request
        if os.environ.get("FOSSPH_TRACEBACK"):
            raise
        print(f"fossph: internal error (a bug, please report it; FOSSPH_TRACEBACK=1 shows where): "
              f"{type(err).__name__}: {_one_line(err)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
