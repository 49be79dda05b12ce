"""Wall conditions: the protocol (:class:`Condition`), the one table of condition types
(:func:`register_condition`, :func:`condition_types`) and the built-in conditions.

:mod:`fossph.boundary` compiles them onto particles (:class:`fossph.boundary.BoundarySet`);
docs/extending.md shows how to add one from outside the package.
"""

from .affine import Convection, Dirichlet, Flux, Robin
from .base import AffineCondition, CaseReader, Condition, WallTemperatureError, condition_types, register_condition
from .nonlinear import VariableConvection
from .radiation import STEFAN_BOLTZMANN, ConvectionRadiation, Radiation

__all__ = ["Condition", "AffineCondition", "CaseReader", "WallTemperatureError", "register_condition", "condition_types",
           "Dirichlet", "Flux", "Robin", "Convection", "VariableConvection", "Radiation", "ConvectionRadiation",
           "STEFAN_BOLTZMANN"]
