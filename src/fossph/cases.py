"""The paper's numerical cases (the paper's section 5), ready to run.

Each builder returns a :class:`Case`: the assembled model, the initial field,
the paper's time step and output times, and the exact solution where one exists.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import geometry
from .boundary import Condition, Dirichlet, Flux
from .material import Conductivity, Material
from .model import HeatModel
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


def linear_1d(n: int = 31, scheme: str = "fo-ssph", grading=None, smoothing: float = 1.0,
              dt: float | None = 1e-4, times=(0.02, 0.05, 0.1, 0.5), kernel: str = "cubic") -> Case:
    """The paper's case 1 (eqs. 20-21): ``T_t = T_xx`` on [0, 1], T(0) = 0, T(1) = 1, T(x, 0) = 0."""
    p = geometry.interval(n, smoothing=smoothing, grading=grading)
    model = HeatModel(p, Material(k=1.0), {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)},
                      scheme=scheme, kernel=kernel)
    return Case("linear-1d", model, 0.0, dt, tuple(times), lambda x, t: exact.linear_1d(x[:, 0], t),
                {"centre": (0.5,)}, "1D linear transient (paper, case 1)")


def plate(n: int = 81, smoothing: float = 1.1, scheme: str = "fo-ssph", dt: float | None = 1e-4,
          times=(0.001, 0.01, 0.05, 0.1, 0.5, 1.0), kernel: str = "cubic") -> Case:
    """The paper's case 3: 1 m plate, top 500 C, other walls 100 C, k = 10 W/(m C), k/(rho c_p) = 1 m^2/s."""
    p = geometry.rectangle(n, smoothing=smoothing)
    bcs = {"xmin": Dirichlet(100.0), "xmax": Dirichlet(100.0), "ymin": Dirichlet(100.0), "ymax": Dirichlet(500.0)}
    model = HeatModel(p, Material(k=10.0, rho=1.0, cp=10.0), bcs, scheme=scheme, kernel=kernel)
    return Case("plate", model, 0.0, dt, tuple(times),
                lambda x, t: exact.plate(x[:, 0], x[:, 1], t), {"centre": (0.5, 0.5)},
                "dimensional plate (paper, case 3, Table 2)")


def square_2d(n: int = 51, top: str = "dirichlet", smoothing: float = 1.0, scheme: str = "fo-ssph",
              dt: float | None = 1e-4, times=(0.01, 0.05, 0.1, 0.5), kernel: str = "cubic") -> Case:
    """The paper's case 2 (eqs. 22-24): T(x, y, 0) = -1, T = 1 on the walls; ``top="insulated"`` gives dT/dy = 0 at y = 1."""
    p = geometry.rectangle(n, smoothing=smoothing)
    bcs: dict[str, Condition] = {w: Dirichlet(1.0) for w in ("xmin", "xmax", "ymin", "ymax")}
    if top == "insulated":
        bcs["ymax"] = Flux(0.0)
    model = HeatModel(p, Material(k=1.0), bcs, scheme=scheme, kernel=kernel)
    return Case(f"square-2d-{top}", model, -1.0, dt, tuple(times), None,
                {"centre": (0.5, 0.5)}, "2D linear transient, two boundary sets (paper, case 2)")


def nonlinear_1d(beta: float, gamma: float, n: int = 101, smoothing: float = 0.9, scheme: str = "fo-ssph",
                 dt: float | None = None, times=(0.01, 0.05, 0.1, 0.5), kernel: str = "cubic") -> Case:
    """The paper's case 4 (eq. 26): k = 1 + beta T + gamma T^2, rho c_p = 1, T(0) = 0, T(1) = 1, T(x, 0) = 0.

    ``dt=None`` picks a stable step: the paper's 1e-4 is unstable for (beta, gamma) = (1, 1).
    """
    p = geometry.interval(n, smoothing=smoothing)
    model = HeatModel(p, Material(k=Conductivity.polynomial(1.0, beta, gamma)),
                      {"xmin": Dirichlet(0.0), "xmax": Dirichlet(1.0)}, scheme=scheme, kernel=kernel)
    return Case(f"nonlinear-1d({beta:g},{gamma:g})", model, 0.0, dt, tuple(times),
                None, {"centre": (0.5,)}, "1D nonlinear conductivity (paper, case 4)")
