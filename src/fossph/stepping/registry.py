"""One registry of the time integrators: explicit and implicit, by name.

An integrator is one :class:`fossph.stepping.base.Integrator` subclass with a ``name``; adding it
to :data:`INTEGRATORS` makes it available to :class:`fossph.Simulation`, case files and the CLI.
"""

from __future__ import annotations

from ..errors import InputError
from .base import Integrator
from .explicit import EXPLICIT
from .exponential import Exponential
from .implicit import IMPLICIT
from .sdirk import SDIRK4

#: every integrator by name: explicit first (``pc``, the paper's default), then implicit
INTEGRATORS: dict[str, type[Integrator]] = {**EXPLICIT, **IMPLICIT, SDIRK4.name: SDIRK4,
                                              Exponential.name: Exponential}


def get_integrator(name: str | Integrator) -> Integrator:
    """An integrator by name: explicit ``pc`` (default, the paper's), ``euler``, ``rk4``;
    implicit ``backward-euler``, ``crank-nicolson``, ``bdf2`` (:mod:`fossph.stepping.implicit`) and the
    fourth-order ``sdirk4`` (:mod:`fossph.stepping.sdirk`); ``exponential``, exact in time for linear
    problems with constant data (:mod:`fossph.stepping.exponential`)."""
    if isinstance(name, Integrator):
        return name
    if name in INTEGRATORS:
        return INTEGRATORS[name]()
    raise InputError(f"integrator: unknown integrator {name!r}; choose one of {', '.join(INTEGRATORS)}")
