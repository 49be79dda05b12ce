"""Deprecated: the integrators moved to :mod:`fossph.stepping` (explicit ones in
:mod:`fossph.stepping.explicit`, the registry in :mod:`fossph.stepping.registry`)."""

from ._deprecated import moved
from .stepping.base import Integrator
from .stepping.explicit import EXPLICIT, ForwardEuler, PredictorCorrector, RungeKutta4
from .stepping.registry import get_integrator

moved("fossph.integrators", "fossph.stepping")

#: the explicit integrators (as this module always listed them)
INTEGRATORS = EXPLICIT

__all__ = ["Integrator", "ForwardEuler", "PredictorCorrector", "RungeKutta4", "INTEGRATORS", "get_integrator"]
