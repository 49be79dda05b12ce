"""The melt pool of a run: its extent, volume and peak temperature over time (``meltpool.csv``).

The pool is the set of particles that are at least half liquid, ``f_l >= 0.5`` (a phase-change run,
:class:`fossph.PhaseChangeModel`: for a pure substance the particles the front has passed half way,
for an alloy those above the middle of the solidus-liquidus range), or, for a run without latent
heat, those at or above ``[output] melt_temperature``. Each particle stands for the cube of its own
spacing ``d_i`` around it, so the pool's extent along an axis is the span of
``[x_i - d_i / 2, x_i + d_i / 2]`` over the pool (clipped to the particles' bounding box): one melted
particle is one spacing long. Its volume (an area in 2D, a length in 1D) is the liquid volume
``sum_i w_i f_l,i`` (``w`` the quadrature weights, :func:`fossph.sources.heat.quadrature_weights`),
which grows smoothly as a particle melts; without latent heat the volume of the pool's particles
``sum_{pool} w_i``. With a moving source the pool is also measured in the source's frame: its
length along the direction of motion and its width across it (the span of the particle centres
projected on them, plus one spacing).

:class:`MeltPool` is the run observer: a row of :func:`columns` at every output and a dense history
between them (about :attr:`MeltPool.ROWS` rows over the run), appended to ``meltpool.csv``
(:class:`fossph.io.tables.ProbeTable`: continued after a restart), the last output's row in
``summary.json`` with the largest pool of the run. On MPI ranks the sums and spans are reduced over the ranks.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io.tables import ProbeTable, read_probes
from ..runner import Observer, Simulation
from ..sources.heat import quadrature_weights
from .ranks import SERIAL, Ranks

__all__ = ["columns", "HALF_LIQUID", "MeltPool", "measure", "pool_kind", "read_meltpool"]

#: the liquid fraction from which a particle belongs to the pool of a phase-change run
HALF_LIQUID = 0.5


def columns(model: Any, source: Any = None) -> list[str]:
    """The columns of a run's ``meltpool.csv`` after ``time``: ``volume`` (an area in 2D, a length in
    1D), ``x_extent`` ... (one an axis), with a moving source ``scan_length`` and (2D and 3D)
    ``scan_width``, for a phase-change run ``mushy_volume`` (of the particles with ``0 < f_l < 1``),
    and ``peak_temperature``, the highest particle temperature at that time."""
    out = ["volume", *(f"{a}_extent" for a in "xyz"[:model.dim])]
    if model.dim > 1 and _direction(model, 0.0, source) is not None:
        out += ["scan_length", "scan_width"]
    if hasattr(model, "liquid_fraction"):
        out.append("mushy_volume")
    return out + ["peak_temperature"]


def pool_kind(model: Any, melt_temperature: float | None) -> str | None:
    """How a run's pool is found: ``"liquid_fraction"`` (a phase-change model), ``"temperature"``
    (``melt_temperature`` given, no latent heat), or None (no pool to measure)."""
    if hasattr(model, "liquid_fraction"):
        return "liquid_fraction"
    return None if melt_temperature is None else "temperature"


def _direction(model: Any, t: float, source: Any = None) -> np.ndarray | None:
    """The unit direction of motion at ``t`` of the moving source ``source`` (a
    :class:`fossph.sources.heat.MovingSource`), else of the model's own (None without one)."""
    moving = source if source is not None else getattr(getattr(model, "source", None), "source", None)
    direction = getattr(moving, "direction", None)
    return None if direction is None else np.asarray(direction(t), dtype=float)


def _across(u: np.ndarray) -> np.ndarray | None:
    """The unit direction across the motion ``u``: in 2D its normal, in 3D the horizontal one (in the
    x-y plane: across the track on a top surface); None for a vertical motion."""
    across = np.array([-u[1], u[0], *([0.0] * (u.size - 2))])
    norm = float(np.linalg.norm(across))
    return None if norm == 0 else across / norm


def _span(ranks: Ranks, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """(min of ``lo``, max of ``hi``) over the ranks (+inf, -inf where empty everywhere)."""
    return (ranks.allreduce(float(np.min(lo)) if lo.size else math.inf, "min"),
            ranks.allreduce(float(np.max(hi)) if hi.size else -math.inf, "max"))


def measure(model: Any, state: np.ndarray, t: float, melt_temperature: float | None = None,
            ranks: Ranks = SERIAL, weights: np.ndarray | None = None, source: Any = None) -> dict[str, float]:
    """The pool of ``state`` at ``t`` (see the module docstring): :func:`columns` -> value (extents 0
    for an empty pool); ``source`` the moving source whose frame it is measured in (default: the
    model's; a surface flux is a wall condition's). Collective on MPI ranks (``ranks``)."""
    p = model.particles
    x, d = p.x, p.spacing
    w = quadrature_weights(p) if weights is None else weights
    T = np.asarray(model.temperatures(state) if hasattr(model, "temperatures") else state, dtype=float)
    out: dict[str, float] = {}
    if hasattr(model, "liquid_fraction"):
        f = np.asarray(model.liquid_fraction(state), dtype=float)
        pool = f >= HALF_LIQUID
        out["volume"] = ranks.allreduce(float(np.dot(w, f)), "sum")
        out["mushy_volume"] = ranks.allreduce(float(np.sum(w[(f > 0) & (f < 1)])), "sum")
    else:
        pool = T >= (math.inf if melt_temperature is None else float(melt_temperature))
        out["volume"] = ranks.allreduce(float(np.sum(w[pool])), "sum")
    out["peak_temperature"] = ranks.allreduce(float(np.max(T)) if T.size else -math.inf, "max")
    empty = ranks.allreduce(int(np.any(pool)), "max") == 0
    xp, half = x[pool], 0.5 * d[pool]
    for a in range(model.dim):
        lo, hi = _span(ranks, xp[:, a] - half, xp[:, a] + half)
        box_lo, box_hi = _span(ranks, x[:, a], x[:, a])
        out[f"{'xyz'[a]}_extent"] = 0.0 if empty else max(min(hi, box_hi) - max(lo, box_lo), 0.0)
    u = _direction(model, t, source) if model.dim > 1 else None
    if u is not None:
        spacing = ranks.allreduce(float(np.max(d[pool])) if half.size else 0.0, "max")
        for key, axis in (("scan_length", u), ("scan_width", _across(u))):
            if axis is None or empty:
                out[key] = 0.0
                continue
            lo, hi = _span(ranks, xp @ axis, xp @ axis)
            out[key] = hi - lo + spacing
    return out


class MeltPool(Observer):
    """``meltpool.csv``: the pool (:func:`measure`) at every output time and about :attr:`ROWS` times
    over the run between them; :attr:`last` the row of the last output, :attr:`largest` the row of the
    largest volume so far (both ``{"time": t, column: value}``). ``resume_time`` continues the table of
    a restarted run (its rows after that time dropped); the largest pool before it is read back.
    ``source``: the moving source of the run (:func:`measure`)."""

    #: rows of the dense history over a whole run
    ROWS = 400
    NAME = "meltpool.csv"

    def __init__(self, directory: str | Path, model: Any, melt_temperature: float | None = None,
                 end: float | None = None, resume_time: float | None = None, *, ranks: Ranks = SERIAL,
                 source: Any = None):
        self.model, self.melt, self.end, self.ranks, self.source = model, melt_temperature, end, ranks, source
        self.path = Path(directory) / self.NAME
        self.weights = quadrature_weights(model.particles)
        #: the table's columns (:func:`columns`)
        self.columns = columns(model, source)
        self.last: dict[str, float] | None = None
        self.largest: dict[str, float] | None = None
        self._spacing = 0.0
        self._last_t = -math.inf
        self.table: ProbeTable | None = None
        with ranks.collective():
            if ranks.root:
                self.table = (ProbeTable(self.path, self.columns) if resume_time is None
                              else ProbeTable.resume(self.path, resume_time, self.columns))
                if resume_time is not None:
                    self.largest = _largest(self.path)
        # every rank takes the same row decisions (a row is collective): the time of the table's last row
        last = ranks.bcast(self.table.last_time if self.table is not None else None)
        if last is not None:
            self._last_t = float(last)

    def _record(self, sim: Simulation) -> dict[str, float]:
        row = measure(self.model, sim.T, sim.t, self.melt, self.ranks, self.weights, self.source)
        self._last_t = sim.t
        with self.ranks.collective():
            if self.table is not None:
                self.table.append(sim.t, [row[c] for c in self.columns])
        entry = {"time": float(sim.t), **row}
        if self.largest is None or row["volume"] > self.largest["volume"]:
            self.largest = entry
        return entry

    def on_start(self, sim: Simulation) -> None:
        end = self.end if self.end is not None else sim.t
        self._spacing = max(end, sim.t) / self.ROWS

    def on_step(self, sim: Simulation) -> None:
        if self._spacing > 0 and sim.t - self._last_t >= self._spacing * (1 - 1e-9):
            self._record(sim)

    def on_output(self, sim: Simulation) -> None:
        self.last = self._record(sim)
        if self.table is not None:
            self.table.sync()

    def on_finish(self, sim: Simulation, completed: bool) -> None:
        if self.table is not None:
            self.table.close()

    def summary(self) -> dict | None:
        """``{"kind", "definition", "last", "largest"}`` for ``summary.json`` (None before an output);
        values the problem does not have (NaN) left out."""
        if self.last is None:
            return None
        kind = pool_kind(self.model, self.melt)
        definition = (f"particles with liquid fraction >= {HALF_LIQUID:g}; volume = sum of w_i f_l,i"
                      if kind == "liquid_fraction" else f"particles with T >= {self.melt:g}; volume = sum of w_i")

        return {"kind": kind, "definition": definition, "last": self.last, "largest": self.largest}

    def text(self, units: str = "") -> str | None:
        """The report's line on the pool at the last output (None without one)."""
        if self.last is None:
            return None
        row = self.last
        unit = f" {units}" if units else ""
        dims = ", ".join(f"{a} {row[f'{a}_extent']:.4g}" for a in "xyz"[:self.model.dim])
        volume = ("length", "area", "volume")[self.model.dim - 1]
        line = (f"melt pool at t = {row['time']:.6g}: extent {dims}{unit}, {volume} {row['volume']:.4g}, "
                f"peak T {row['peak_temperature']:.6g}")
        if "scan_length" in row:
            line += f"; along the scan {row['scan_length']:.4g}{unit}"
        big = self.largest
        if big is not None and big["volume"] > row["volume"]:
            line += f"; largest at t = {big['time']:.6g}: {volume} {big['volume']:.4g}"
        return line + " (meltpool.csv)"


def _largest(path: Path) -> dict[str, float] | None:
    """The row of the largest volume of an existing ``meltpool.csv`` (None if empty)."""
    times, values = read_probes(path)
    if times.size == 0:
        return None
    i = int(np.argmax(values["volume"]))
    return {"time": float(times[i]), **{c: float(v[i]) for c, v in values.items()}}


def read_meltpool(directory: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """``meltpool.csv`` of a run directory: ``(times, {column: values})``, None where there is none."""
    path = Path(directory) / MeltPool.NAME
    return read_probes(path) if path.is_file() else None
