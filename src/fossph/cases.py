"""The paper's numerical cases (the paper's section 5), ready to run.

Each builder returns a :class:`Case`: the assembled model, the initial field,
the paper's time step and output times, and the exact solution where one exists.
The cases' parameters are those of :mod:`fossph.paper_cases` (written once there);
:func:`particles`, :func:`material` and :func:`conditions` turn one into fossph objects.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import geometry
from .boundary import Condition, Dirichlet, Flux
from .material import Conductivity, Material
from .model import HeatModel
from .paper_cases import LINEAR_1D, NONLINEAR_1D, PLATE, SQUARE_DIRICHLET, SQUARE_INSULATED_TOP, PaperCase
from .particles import Particles
from .reference import exact
from .runner import Result, Simulation


@dataclass
class Case:
    """A runnable problem: ``model``, ``initial``, ``dt`` (None = automatic), output ``times``."""

    name: str
    model: HeatModel
    initial: float | np.ndarray | Callable
    dt: float | None
    times: tuple[float, ...]
    exact: Callable[[np.ndarray, float], np.ndarray] | None = None
    probes: dict[str, tuple[float, ...]] = field(default_factory=dict)
    description: str = ""

    def simulation(self, **kw) -> Simulation:
        kw.setdefault("dt", self.dt)
        return Simulation(self.model, self.initial, **kw)

    def run(self, observers=(), **kw) -> Result:
        return self.simulation(**kw).run(self.times, observers)


def particles(case: PaperCase, n: int | None = None, smoothing: float | None = None, grading=None) -> Particles:
    """The case's uniform lattice (``n`` per axis, ``h = smoothing d``; default the case's), or a graded one."""
    block = geometry.interval if case.dim == 1 else geometry.rectangle
    return block(case.n if n is None else n, smoothing=case.smoothing if smoothing is None else smoothing,
                 grading=grading)


def material(case: PaperCase, pair: tuple[float, float] | None = None) -> Material:
    """The case's material; case 4's ``pair = (beta, gamma)`` makes ``k = case.k + beta T + gamma T^2``."""
    k = case.k if pair is None else Conductivity.polynomial(case.k, *pair)
    return Material(k=k, rho=case.rho, cp=case.cp)


def conditions(case: PaperCase) -> dict[str, Condition]:
    """The case's walls: :class:`~fossph.boundary.Dirichlet` values and :class:`~fossph.boundary.Flux` walls."""
    walls: dict[str, Condition] = {w: Dirichlet(v) for w, v in case.dirichlet.items()}
    walls.update({w: Flux(v) for w, v in case.flux.items()})
    return walls


def linear_1d(n: int = LINEAR_1D.n, scheme: str = "fo-ssph", grading=None, smoothing: float = LINEAR_1D.smoothing,
              dt: float | None = LINEAR_1D.dt, times=LINEAR_1D.times, kernel: str = "cubic") -> Case:
    """The paper's case 1 (eqs. 20-21): ``T_t = T_xx`` on [0, 1], T(0) = 0, T(1) = 1, T(x, 0) = 0."""
    c = LINEAR_1D
    model = HeatModel(particles(c, n, smoothing, grading), material(c), conditions(c), scheme=scheme, kernel=kernel)
    return Case("linear-1d", model, c.initial, dt, tuple(times), lambda x, t: exact.linear_1d(x[:, 0], t),
                {"centre": (0.5,)}, "1D linear transient (paper, case 1)")


def plate(n: int = PLATE.n, smoothing: float = PLATE.smoothing, scheme: str = "fo-ssph", dt: float | None = PLATE.dt,
          times=PLATE.times, kernel: str = "cubic") -> Case:
    """The paper's case 3: 1 m plate, top 500 C, other walls 100 C, k = 10 W/(m C), k/(rho c_p) = 1 m^2/s."""
    c = PLATE
    model = HeatModel(particles(c, n, smoothing), material(c), conditions(c), scheme=scheme, kernel=kernel)
    return Case("plate", model, c.initial, dt, tuple(times),
                lambda x, t: exact.plate(x[:, 0], x[:, 1], t), {"centre": (0.5, 0.5)},
                "dimensional plate (paper, case 3, Table 2)")


def square_2d(n: int = SQUARE_DIRICHLET.n, top: str = "dirichlet", smoothing: float = SQUARE_DIRICHLET.smoothing,
              scheme: str = "fo-ssph", dt: float | None = SQUARE_DIRICHLET.dt, times=SQUARE_DIRICHLET.times,
              kernel: str = "cubic") -> Case:
    """The paper's case 2 (eqs. 22-24): T(x, y, 0) = -1, T = 1 on the walls; ``top="insulated"`` gives dT/dy = 0 at y = 1."""
    c = SQUARE_INSULATED_TOP if top == "insulated" else SQUARE_DIRICHLET
    model = HeatModel(particles(c, n, smoothing), material(c), conditions(c), scheme=scheme, kernel=kernel)
    return Case(f"square-2d-{top}", model, c.initial, dt, tuple(times), None,
                {"centre": (0.5, 0.5)}, "2D linear transient, two boundary sets (paper, case 2)")


def nonlinear_1d(beta: float, gamma: float, n: int = NONLINEAR_1D.n, smoothing: float = NONLINEAR_1D.smoothing,
                 scheme: str = "fo-ssph", dt: float | None = None, times=NONLINEAR_1D.times,
                 kernel: str = "cubic") -> Case:
    """The paper's case 4 (eq. 26): k = 1 + beta T + gamma T^2, rho c_p = 1, T(0) = 0, T(1) = 1, T(x, 0) = 0.

    ``dt=None`` picks a stable step: the paper's 1e-4 is unstable for (beta, gamma) = (1, 1).
    """
    c = NONLINEAR_1D
    model = HeatModel(particles(c, n, smoothing), material(c, (beta, gamma)), conditions(c), scheme=scheme,
                      kernel=kernel)
    return Case(f"nonlinear-1d({beta:g},{gamma:g})", model, c.initial, dt, tuple(times),
                None, {"centre": (0.5,)}, "1D nonlinear conductivity (paper, case 4)")
