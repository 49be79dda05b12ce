"""Case files with an ``[efg]`` section: the same problem solved by the element-free Galerkin method.

A case file selects EFG by having an ``[efg]`` table (its keys, all optional: ``basis``,
``support``, ``quadrature``, ``nitsche``); ``[scheme]`` is then not used. Everything else --
domain, particles (the EFG nodes), material, source, initial field, walls, probes, exact
solution -- is read as for the particle schemes. EFG steps implicitly, so ``time.dt`` must be a
number and ``time.integrator`` one of ``bdf2`` (default), ``crank-nicolson``, ``backward-euler``.
``fossph run`` writes ``summary.json``, ``probes.csv`` and ``fossph.log`` for an EFG case (no VTK
fields, plots or checkpoints). Documented in ``docs/case-format.md``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..app.observers import RunLog
from ..errors import FossphError, InputError
from ..io.atomic import atomic_write
from ..io.tables import ProbeTable, write_json
from .mls import BASES
from .problem import DEFAULT_NITSCHE, EFGProblem
from .stepping import METHODS

KEYS = ("basis", "support", "quadrature", "nitsche")
#: domain types EFG integrates over (axis-aligned boxes)
BOX_DOMAINS = ("interval", "rectangle", "box")


@dataclass(frozen=True)
class EFGOptions:
    basis: str = "linear"
    support: float | None = None
    quadrature: int | None = None
    nitsche: float | None = None
    method: str = "bdf2"


def _fail(field: str, message: str) -> InputError:
    return InputError(f"{field}: {message}")


def parse(case, table) -> EFGOptions | None:
    """Check an ``[efg]`` table (None: not an EFG case) against the rest of a parsed case file."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise _fail("efg", f"expected a table, got {type(table).__name__}")
    for key in table:
        if key not in KEYS:
            raise _fail(f"efg.{key}", f"unknown key; allowed: {', '.join(KEYS)}")
    basis = table.get("basis", "linear")
    if basis not in BASES:
        raise _fail("efg.basis", f"must be one of {', '.join(BASES)}, got {basis!r}")
    opts: dict[str, Any] = {}
    for key in ("support", "nitsche"):
        if key in table:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
                raise _fail(f"efg.{key}", f"must be a positive number, got {v!r}")
            opts[key] = float(v)
    if "quadrature" in table:
        v = table["quadrature"]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise _fail("efg.quadrature", f"must be an integer >= 1 (Gauss points per axis per cell), got {v!r}")
        opts["quadrature"] = int(v)
    if getattr(case, "domain_type", None) not in BOX_DOMAINS:
        raise _fail("efg", f"EFG integrates over box domains ({', '.join(BOX_DOMAINS)}); this case's domain is "
                           f"a {case.domain_type}")
    tdata = case.data.get("time", {}) if hasattr(case, "data") else {}
    method = tdata.get("integrator", "bdf2")
    if method not in METHODS:
        raise _fail("time.integrator", f"an EFG run steps implicitly: use one of {', '.join(METHODS)}, "
                                       f"got {method!r}")
    if case.dt is None:
        raise _fail("time.dt", "an EFG run needs a number (implicit steps have no stability limit: the step "
                               "sets the accuracy)")
    for key in ("rtol", "atol", "solver", "backend", "safety"):
        if key in tdata:
            raise _fail(f"time.{key}", "is not used by EFG runs (constant implicit steps, direct solver)")
    return EFGOptions(basis, opts.get("support"), opts.get("quadrature"), opts.get("nitsche"), method)


def build(case):
    """``(problem, initial)`` of an EFG case file."""
    o = case.efg
    p = case.particles()
    material, source = case.material_and_source(p)
    problem = EFGProblem(p, material, case.conditions, source=source, basis=o.basis, support=o.support,
                         order=o.quadrature, nitsche=o.nitsche if o.nitsche is not None else DEFAULT_NITSCHE)
    return problem, case.initial_value()


def run_efg_case(case, outdir: Path, quiet: bool = False) -> int:
    """``fossph run`` of an EFG case: summary.json, probes.csv, fossph.log in ``outdir``."""
    log = RunLog(outdir / "fossph.log")
    with atomic_write(outdir / "case.toml") as fh:
        fh.write(case.text)
    t0 = time.perf_counter()
    summary = {"format": "fossph-run", "fossph": __version__, "name": case.name, "description": case.description,
               "origin": case.origin, "case": case.data, "method": "efg", "integrator": case.efg.method,
               "output_times": list(case.times)}
    log(f"fossph {__version__}: case {case.name} from {case.origin} (EFG)")
    try:
        problem, initial = build(case)
        setup = time.perf_counter() - t0
        log(f"EFG: {problem.n} nodes ({case.domain_type} {case.domain_text()}), {problem.basis} basis, support "
            f"{problem.support:g} d, {problem.order} Gauss points per axis per cell, {case.efg.method}, "
            f"dt = {case.dt:.6g}; set-up {setup:.2f} s")
        res = problem.run(initial, case.times, dt=case.dt, method=case.efg.method)
    except FossphError as err:
        log(f"error: {err}")
        summary.update(status="failed", message=str(err))
        write_json(outdir / "summary.json", summary)
        raise
    wall = time.perf_counter() - t0
    summary.update(status="completed", nodes=problem.n, dim=problem.dim, basis=problem.basis, support=problem.support,
                   quadrature=problem.order, dt=case.dt, steps=res.steps, t=float(case.times[-1]),
                   wall_time_s=wall, run_info={k: v for k, v in res.info.items()
                                               if isinstance(v, (str, int, bool, float))})
    names = list(case.probes)
    if names:
        pts = np.array([case.probes[k] for k in names], dtype=float)
        a0 = problem.project(initial)
        S = problem.shape_matrix(pts)
        table = ProbeTable(outdir / "probes.csv", names)
        table.append(0.0, S @ a0)
        values = res.probe(pts)
        for t, row in zip(res.times, values):
            table.append(float(t), row)
        probes = {}
        for j, k in enumerate(names):
            entry: dict[str, Any] = {"point": list(case.probes[k]), "times": [float(t) for t in res.times],
                     "values": [float(v) for v in values[:, j]]}
            if case.exact is not None:
                ex = [float(case.exact(pts[j:j + 1], t)[0]) for t in res.times]
                entry["exact"] = ex
                entry["max_abs_error"] = float(np.max(np.abs(values[:, j] - ex)))
            probes[k] = entry
        summary["probes"] = probes
    if case.exact is not None:
        free = ~problem.boundaries.dirichlet_mask
        x = problem.nodes[free]
        ex = case.exact(x, res.times[-1])
        diff = res.temperatures[-1][free] - ex
        norm = float(np.linalg.norm(ex))
        summary["field_error"] = {"time": float(res.times[-1]), "particles": int(free.sum()),
                                  "max_abs": float(np.max(np.abs(diff))),
                                  "relative_l2": float(np.linalg.norm(diff) / norm) if norm > 0 else None}
    summary["files"] = sorted(p.name for p in outdir.iterdir() if p.is_file()) + ["summary.json"]
    write_json(outdir / "summary.json", summary)
    log(f"completed: {res.steps} steps, {wall:.2f} s")
    if not quiet:
        print(f"fossph {__version__}: {case.name}: EFG, {problem.n} nodes ({problem.dim}D, {problem.basis} basis), "
              f"{case.efg.method} dt = {case.dt:.6g}, {res.steps} steps in {wall:.2f} s")
        for k, e in summary.get("probes", {}).items():
            print(f"probe {k} at ({', '.join(f'{c:g}' for c in e['point'])}):")
            for i, t in enumerate(e["times"]):
                extra = (f"  exact {e['exact'][i]:12.6g}  error {e['values'][i] - e['exact'][i]:+10.2e}"
                         if "exact" in e else "")
                print(f"  t = {t:9.4g}  T = {e['values'][i]:12.6g}{extra}")
        if "field_error" in summary:
            fe = summary["field_error"]
            print(f"field at t = {fe['time']:g} ({fe['particles']} particles off Dirichlet walls): max |T - exact| = "
                  f"{fe['max_abs']:.3e}" + (f", relative L2 {fe['relative_l2']:.3e}" if fe["relative_l2"] else ""))
        print(f"results in {outdir}/ (summary.json{', probes.csv' if names else ''})", file=sys.stdout)
    return 0
