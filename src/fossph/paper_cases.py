"""The parameters of the paper's numerical cases, written once.

The cases of section 5 of Jiang, Ouyang et al., Acta Physica Sinica 60, 090206 (2011): the 1D
linear transient (case 1), the 2D square with two boundary sets (case 2), the dimensional plate
(case 3, Table 2) and the 1D nonlinear conductivity ``k = 1 + beta T + gamma T^2`` (case 4).

This module is plain data (no numpy, no fossph object): :mod:`fossph.cases` builds the runnable
models from it, :mod:`fossph.validate` runs them, :func:`fossph.reference.exact.plate` takes its
default walls from :data:`PLATE`, and ``tests/test_paper_cases.py`` checks that every shipped example
of :data:`EXAMPLES` (``src/fossph/examples/*.toml``) builds the same model as its definition here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import NamedTuple

__all__ = ["PaperCase", "LINEAR_1D", "LINEAR_1D_GRADING", "SQUARE_DIRICHLET", "SQUARE_INSULATED_TOP",
           "PLATE", "NONLINEAR_1D", "NONLINEAR_PAIRS", "Example", "EXAMPLES"]


def _frozen(values: Mapping[str, float]) -> Mapping[str, float]:
    return MappingProxyType(dict(values))


@dataclass(frozen=True)
class PaperCase:
    """One case of the paper on the unit interval or square (the plate's unit is 1 m).

    ``n`` particles per axis (uniform lattice, walls included), ``smoothing`` = h / d0, ``dt`` the
    paper's time step, ``times`` the output times, ``k`` [W/(m C)] (case 4: ``theta``), ``rho``,
    ``cp``, the uniform ``initial`` temperature, the Dirichlet wall values ``dirichlet`` and the
    prescribed heat fluxes into the body ``flux`` (0 = insulated), by wall name (``xmin``, ...).
    ``automatic_dt``: the paper's step is unstable for some of the case's data, so runs choose
    their own (case 4).
    """

    label: str
    dim: int
    n: int
    smoothing: float
    dt: float
    times: tuple[float, ...]
    k: float
    rho: float
    cp: float
    initial: float
    dirichlet: Mapping[str, float]
    flux: Mapping[str, float] = field(default_factory=lambda: _frozen({}))
    automatic_dt: bool = False

    @property
    def walls(self) -> tuple[str, ...]:
        """Every wall of the case, Dirichlet first."""
        return (*self.dirichlet, *self.flux)


_UNIT_WALLS_2D = ("xmin", "xmax", "ymin", "ymax")

#: case 1 (eqs. 20-21): ``T_t = T_xx`` on [0, 1], T(x, 0) = 0, T(0) = 0, T(1) = 1 (Table 1, Figs. 1-2)
LINEAR_1D = PaperCase("case 1", dim=1, n=31, smoothing=1.0, dt=1e-4, times=(0.02, 0.05, 0.1, 0.5),
                      k=1.0, rho=1.0, cp=1.0, initial=0.0, dirichlet=_frozen({"xmin": 0.0, "xmax": 1.0}))

#: amplitude of the non-uniform particles of case 1 (Fig. 1): ``fossph.sine_grading(0.5)``, densest to
#: sparsest spacing 1 : 3 (the paper does not give its non-uniform set; this is fossph's)
LINEAR_1D_GRADING = 0.5

#: case 2, boundary set 1 (eqs. 22-24): T(x, y, 0) = -1, T = 1 on every wall (Figs. 3a, 4)
SQUARE_DIRICHLET = PaperCase("case 2, set 1", dim=2, n=51, smoothing=1.0, dt=1e-4, times=(0.01, 0.05, 0.1, 0.5),
                             k=1.0, rho=1.0, cp=1.0, initial=-1.0,
                             dirichlet=_frozen({w: 1.0 for w in _UNIT_WALLS_2D}))

#: case 2, boundary set 2: the top wall y = 1 insulated (dT/dy = 0), T = 1 on the other three (Fig. 3b)
SQUARE_INSULATED_TOP = replace(SQUARE_DIRICHLET, label="case 2, set 2",
                               dirichlet=_frozen({w: SQUARE_DIRICHLET.dirichlet[w] for w in _UNIT_WALLS_2D[:3]}),
                               flux=_frozen({"ymax": 0.0}))

#: case 3: the dimensional 1 m plate (Lewis et al., Holman), top 500 C, other walls 100 C, initially
#: 0 C, k = 10 W/(m C), k/(rho c_p) = 1 m^2/s (Table 2, Fig. 5)
PLATE = PaperCase("case 3", dim=2, n=81, smoothing=1.1, dt=1e-4, times=(0.001, 0.01, 0.05, 0.1, 0.5, 1.0),
                  k=10.0, rho=1.0, cp=10.0, initial=0.0,
                  dirichlet=_frozen({"xmin": 100.0, "xmax": 100.0, "ymin": 100.0, "ymax": 500.0}))

#: case 4 (eq. 26): ``k = theta + beta T + gamma T^2`` with ``theta = k``, rho c_p = 1, T(x, 0) = 0,
#: T(0) = 0, T(1) = 1 (Figs. 6-7); the paper's dt = 1e-4 is unstable for (beta, gamma) = (1, 1)
NONLINEAR_1D = PaperCase("case 4", dim=1, n=101, smoothing=0.9, dt=1e-4, times=(0.01, 0.05, 0.1, 0.5),
                         k=1.0, rho=1.0, cp=1.0, initial=0.0, dirichlet=LINEAR_1D.dirichlet, automatic_dt=True)

#: case 4's ``(beta, gamma)`` pairs, by the name of the shipped example that runs each
NONLINEAR_PAIRS: Mapping[str, tuple[float, float]] = MappingProxyType({
    "softening": (-1.0, 0.3), "hardening": (1.0, 1.0), "mixed": (-2.0, 3.0)})


class Example(NamedTuple):
    """A shipped example that reproduces a case: the case, case 4's ``(beta, gamma)``, a grading amplitude."""

    case: PaperCase
    pair: tuple[float, float] | None = None
    grading: float | None = None


#: the shipped examples (``src/fossph/examples/<name>.toml``) that reproduce a case of the paper
EXAMPLES: Mapping[str, Example] = MappingProxyType({
    "linear-1d": Example(LINEAR_1D),
    "linear-1d-graded": Example(LINEAR_1D, grading=LINEAR_1D_GRADING),
    "square-dirichlet": Example(SQUARE_DIRICHLET),
    "square-insulated-top": Example(SQUARE_INSULATED_TOP),
    "plate": Example(PLATE),
    **{f"nonlinear-1d-{name}": Example(NONLINEAR_1D, pair) for name, pair in NONLINEAR_PAIRS.items()},
})
