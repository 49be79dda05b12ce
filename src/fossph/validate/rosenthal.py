"""Moving Gaussian sources against Rosenthal's quasi-steady solutions (:mod:`fossph.reference.rosenthal`):
:func:`~fossph.validate.rosenthal.run` is one case (used by tests/sources/test_rosenthal.py and benchmarks/bench_rosenthal.py).

The source moves along +x at v = 2 (k = rho = c_p = 1, so alpha = 1 and v / (2 alpha) = 1); the
walls hold the exact field (moving with the source) and the heated surface of the 3D case is
insulated (the y = 0 plane too: half the body, half the power, by symmetry). "exact start" runs
begin from the exact field (regularised inside r0) and move the source 0.8 (2D) or 0.6 (3D);
"cold" runs begin at T = 0 and move it 3.0 (6 alpha / v^2 of time). Measured: the largest and mean
relative error over the free particles with 3 r0 < r < L, L = 0.6 (the moving frame's steady field).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..boundary import Condition, Dirichlet, Flux
from ..geometry import block
from ..material import Material
from ..model import HeatModel
from ..reference.rosenthal import thick_plate, thin_plate
from ..runner import Simulation
from ..sources import GaussianFlux, GaussianSource, polyline

__all__ = ["run", "simulate", "Outcome", "V", "K"]

#: the speed of the source and the conductivity (rho c_p = 1)
V, K = 2.0, 1.0


def regularised(f, r, r0):
    """The exact field with r clipped to r0 (a finite start and wall data near the source)."""
    R = np.linalg.norm(r, axis=1)
    s = np.maximum(R, r0) / np.maximum(R, 1e-300)
    r = r * s[:, None]
    r[R == 0, 0] = r0
    return f(r)


@dataclass
class Outcome:
    """One run of :func:`simulate`: the particles' positions relative to the source at the end ``r``
    (n, dim), the temperatures ``T`` and Rosenthal's ``exact`` there (n,), the ``free`` particles,
    the errors measured (``mask``: 3 r0 < r < 0.6 on the free particles), the seconds stepping."""

    r: np.ndarray
    T: np.ndarray
    exact: np.ndarray
    free: np.ndarray
    mask: np.ndarray
    seconds: float

    @property
    def errors(self) -> tuple[float, float]:
        """The largest and mean relative error where it is measured."""
        e = np.abs(self.T[self.mask] / self.exact[self.mask] - 1.0)
        return float(e.max()), float(e.mean())

    def track(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(xi, T, exact)`` on the free particles of the track's line (y = 0, and z = 0 in 3D), ordered
        by ``xi``, the distance ahead of the source (the exact field is singular at ``xi = 0``)."""
        on = np.all(np.abs(self.r[:, 1:]) < 1e-9, axis=1) & self.free
        order = np.argsort(self.r[on, 0])
        return self.r[on, 0][order], self.T[on][order], self.exact[on][order]


def run(dim: int, d: float, r0: float, travel: float, cold: bool = False, surface: bool = False,
        scheme: str = "positive") -> tuple[float, float, float, int]:
    """One case: ``dim`` 2 (thin plate) or 3 (thick plate), spacing ``d``, Gaussian radius ``r0``,
    the source moved ``travel`` from a ``cold`` (T = 0) or exact start, a volume source or a
    ``surface`` flux (3D); returns the largest and mean relative error at 3 r0 < r < 0.6 on the free
    particles, the run's seconds and the particle count."""
    out = simulate(dim, d, r0, travel, cold, surface, scheme)
    return (*out.errors, out.seconds, out.T.size)


def simulate(dim: int, d: float, r0: float, travel: float, cold: bool = False, surface: bool = False,
             scheme: str = "positive") -> Outcome:
    """The run of :func:`run` (same arguments), its fields kept (:class:`Outcome`)."""
    L = 0.6
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    if dim == 2:
        lo, hi = (-1.0, -0.8), (travel + 1.2, 0.8)
        start, end = [0.0, 0.0], [travel + 1.0, 0.0]
        P = 1.0

        def f(r):
            return thin_plate(r[:, 0], r[:, 1], P, K, 1.0, V)
    else:
        lo, hi = (-L, 0.0, -L), (travel + L, L, 0.0)
        start, end = [0.0, 0.0, 0.0], [travel + 0.5, 0.0, 0.0]
        P = 1.0

        def f(r):
            return thick_plate(r[:, 0], r[:, 1], r[:, 2], P, K, 1.0, V)
    n = tuple(round((h - a) / d) + 1 for a, h in zip(lo, hi))
    p = block(list(n), list(lo), list(hi))
    path = polyline([start, end], speed=V)

    def exact(x, t):
        return regularised(f, x - path.centre(t), r0)

    walls: dict[str, Condition] = {w: Dirichlet(exact) for w in p.walls}
    src: GaussianSource | None = None
    if dim == 3:
        walls["zmax"] = walls["ymin"] = Flux(0.0)
        if surface:
            walls["zmax"] = GaussianFlux(path, r0, P / 2, wall="zmax").condition(p)
        else:
            src = GaussianSource(path, radius=r0, power=P / 2)
    else:
        src = GaussianSource(path, radius=r0, power=P)
    model = HeatModel(p, Material(k=K, rho=1.0, cp=1.0), walls, source=src, scheme=scheme)
    sim = Simulation(model, initial=0.0 if cold else (lambda x: exact(x, 0.0)))
    tic = time.perf_counter()
    res = sim.run([travel / V])
    elapsed = time.perf_counter() - tic
    r = p.x - path.centre(travel / V)
    R = np.linalg.norm(r, axis=1)
    sel = (R > 3 * r0) & (R < L) & model.free
    return Outcome(r, res.temperatures[-1], f(r), model.free, sel, elapsed)
