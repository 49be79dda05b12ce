"""Where a moving heat source is and how much power it has: scan paths of time.

* :class:`ScanPath` -- tabulated ``(t, x, y[, z], power)`` rows (a CSV scan path,
  :meth:`ScanPath.from_csv`): the centre moves linearly between rows, the power of a row holds
  until the next one (a row of power 0 switches the source off: the jumps are exact);
* :func:`polyline` -- vertices and a speed per segment (a power per segment, 0 for a travel move),
  made into a :class:`ScanPath`;
* :class:`ExpressionPath` -- the centre and the power as functions of t.

Every path gives ``centre(t)``, ``power(t)`` (a multiplier of the source's power, 1 when on),
``velocity(t)`` and ``max_speed`` (the time-step limit of :mod:`fossph.sources.heat`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.tables import read_number_rows

__all__ = ["ScanPath", "ExpressionPath", "polyline", "SPEED_SAMPLES"]

#: samples of [start, end] where an :class:`ExpressionPath` without a given speed looks for its largest one
SPEED_SAMPLES = 2001


class ScanPath:
    """A tabulated scan path: times ``t`` (m,), strictly increasing, centres ``x`` (m, dim) and powers
    ``power`` (m,) >= 0 (the fraction of the source's power, or watts when the source's power is 1).

    Between rows ``i`` and ``i + 1`` the centre moves linearly and the power is ``power[i]``; before
    the first row the source is off at the first point, after the last it is off at the last point.
    ``field`` names the input in the one-line errors (e.g. ``source.path``).
    """

    def __init__(self, t, x, power=1.0, field: str = "path"):
        t = np.asarray(t, dtype=float).ravel()
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if t.size < 2:
            raise InputError(f"{field}: a scan path needs at least 2 rows, got {t.size}")
        if x.shape[0] != t.size or x.shape[1] not in (1, 2, 3):
            raise InputError(f"{field}: positions must have shape ({t.size}, dim), got {x.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise InputError(f"{field}: times and positions must be finite")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0])
            raise InputError(f"{field}: times must be strictly increasing; row {i + 1} (t = {t[i + 1]:g}) "
                             f"follows t = {t[i]:g}")
        p = np.broadcast_to(np.asarray(power, dtype=float), t.shape).copy()
        if not np.all(np.isfinite(p)) or np.any(p < 0):
            i = int(np.flatnonzero(~(np.isfinite(p) & (p >= 0)))[0])
            raise InputError(f"{field}: power must be finite and >= 0; row {i} has {p[i]:g}")
        self.t, self.x, self.powers, self.field = t, x, p, field
        seg = np.diff(x, axis=0) / np.diff(t)[:, None]
        self._speeds = np.linalg.norm(seg, axis=1)
        self._velocities = seg

    @property
    def dim(self) -> int:
        return self.x.shape[1]

    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    @property
    def max_speed(self) -> float:
        """The largest speed of a segment on which the source is on [m/s]."""
        on = self.powers[:-1] > 0
        return float(self._speeds[on].max()) if on.any() else 0.0

    def _segment(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2))

    def centre(self, t: float) -> np.ndarray:
        """The centre at ``t`` (dim,)."""
        return np.array([np.interp(t, self.t, self.x[:, a]) for a in range(self.dim)])

    def power(self, t: float) -> float:
        """The power multiplier at ``t``: ``power[i]`` on ``[t_i, t_{i+1})``, 0 outside the path."""
        if t < self.t[0] or t >= self.t[-1]:
            return 0.0
        return float(self.powers[self._segment(t)])

    def velocity(self, t: float) -> np.ndarray:
        """The velocity of the centre at ``t`` (dim,) (that of the segment holding ``t``)."""
        return self._velocities[self._segment(t)].copy()

    def heading(self, t: float) -> np.ndarray:
        """The velocity of the segment holding ``t``, or where it does not move (a dwell) of the last
        moving segment before it (the first one after it at the start); zero if none moves."""
        i = self._segment(t)
        moving = np.flatnonzero(self._speeds > 0)
        if moving.size == 0 or self._speeds[i] > 0:
            return self._velocities[i].copy()
        before = moving[moving < i]
        return self._velocities[before[-1] if before.size else moving[0]].copy()

    def samples(self) -> np.ndarray:
        """Points of the path (k, dim) to check it against the particles: the rows and the segments'
        midpoints where it is on."""
        on = self.powers[:-1] > 0
        mids = 0.5 * (self.x[:-1] + self.x[1:])[on]
        ends = self.x[np.union1d(np.flatnonzero(on), np.flatnonzero(on) + 1)]
        return np.concatenate([ends, mids]) if ends.size else self.x[:1]

    @classmethod
    def from_csv(cls, path: str | Path, dim: int, field: str = "path") -> "ScanPath":
        """Read ``t, x, y[, z], power`` rows (a header line of names is allowed, ``#`` starts a comment)."""
        rows = read_number_rows(path, field)
        for vals, lineno in rows:
            if len(vals) != dim + 2:
                raise InputError(f"{field}: {str(path)!r} line {lineno}: need {dim + 2} columns "
                                 f"(t, {', '.join('xyz'[:dim])}, power), got {len(vals)}")
        if not rows:
            raise InputError(f"{field}: {str(path)!r} holds no rows")
        a = np.array([vals for vals, _ in rows])
        return cls(a[:, 0], a[:, 1:1 + dim], a[:, -1], field=f"{field} ({Path(path).name})")


def polyline(points, speed, power=1.0, start: float = 0.0, field: str = "path") -> ScanPath:
    """A :class:`ScanPath` through the vertices ``points`` (m, dim) from time ``start``, at ``speed``
    [m/s] on each segment (a number or m - 1 of them, > 0) with the power multiplier ``power`` of each
    segment (a number or m - 1 of them; 0 moves with the source off)."""
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise InputError(f"{field}: a polyline needs at least 2 points (m, dim), got shape {x.shape}")
    m = x.shape[0]
    v = np.broadcast_to(np.asarray(speed, dtype=float), (m - 1,)) if np.ndim(speed) == 0 else np.asarray(speed, float)
    p = np.broadcast_to(np.asarray(power, dtype=float), (m - 1,)) if np.ndim(power) == 0 else np.asarray(power, float)
    if v.shape != (m - 1,) or p.shape != (m - 1,):
        raise InputError(f"{field}: give one speed and one power per segment ({m - 1}), got {v.size} and {p.size}")
    if not np.all(np.isfinite(v) & (v > 0)):
        raise InputError(f"{field}: speeds must be positive, got {v.tolist()}")
    length = np.linalg.norm(np.diff(x, axis=0), axis=1)
    if np.any(length == 0):
        raise InputError(f"{field}: segment {int(np.flatnonzero(length == 0)[0])} has zero length")
    t = start + np.concatenate([[0.0], np.cumsum(length / v)])
    return ScanPath(t, x, np.concatenate([p, [0.0]]), field=field)


class ExpressionPath:
    """A path given by functions of time: ``centre(t)`` -> (dim,) and ``power(t)`` -> the multiplier
    (a number or a callable, >= 0), on ``[start, end]`` (off outside). ``speed`` is the largest speed
    [m/s]; None estimates it from :data:`SPEED_SAMPLES` central differences over ``[start, end]``."""

    def __init__(self, centre: Callable[[float], Sequence[float]], power: float | Callable[[float], float] = 1.0,
                 start: float = 0.0, end: float = np.inf, speed: float | None = None, field: str = "path"):
        if not callable(centre):
            raise InputError(f"{field}: the centre must be a callable of t")
        self._centre, self._power, self.field = centre, power, field
        self.start, self.end = float(start), float(end)
        if not self.end > self.start:
            raise InputError(f"{field}: end must be after start, got [{start}, {end}]")
        c0 = self.centre(self.start)
        self.dim = c0.size
        if speed is None:
            if not np.isfinite(self.end):
                raise InputError(f"{field}: give the speed (or an end time to estimate it from)")
            ts = np.linspace(self.start, self.end, SPEED_SAMPLES)
            xs = np.array([self.centre(s) for s in ts])
            speed = float(np.max(np.linalg.norm(np.diff(xs, axis=0), axis=1)) / (ts[1] - ts[0]))
        if not (np.isfinite(speed) and speed >= 0):
            raise InputError(f"{field}: speed must be finite and >= 0, got {speed!r}")
        self.max_speed = float(speed)

    def centre(self, t: float) -> np.ndarray:
        c = np.atleast_1d(np.asarray(self._centre(t), dtype=float)).ravel()
        if not np.all(np.isfinite(c)):
            raise InputError(f"{self.field}: the centre is not finite at t = {t:g}")
        return c

    def power(self, t: float) -> float:
        if t < self.start or t > self.end:
            return 0.0
        p = float(self._power(t)) if callable(self._power) else float(self._power)
        if not (np.isfinite(p) and p >= 0):
            raise InputError(f"{self.field}: power must be finite and >= 0, got {p!r} at t = {t:g}")
        return p

    def velocity(self, t: float) -> np.ndarray:
        eps = 1e-6 * max(1.0, self.end - self.start if np.isfinite(self.end) else 1.0)
        return (self.centre(t + eps) - self.centre(t - eps)) / (2 * eps)

    def samples(self) -> np.ndarray:
        end = self.end if np.isfinite(self.end) else self.start
        return np.array([self.centre(s) for s in np.linspace(self.start, end, 65)])
