"""fossph: meshless transient heat conduction with first-order symmetric SPH (FO-SSPH).

Typical use::

    import fossph as fs
    p = fs.rectangle(81, smoothing=1.1)
    model = fs.HeatModel(p, fs.Material(k=10.0, rho=1.0, cp=10.0),
                         {"xmin": fs.Dirichlet(100), "xmax": fs.Dirichlet(100),
                          "ymin": fs.Dirichlet(100), "ymax": fs.Dirichlet(500)}, scheme="fo-ssph")
    result = fs.Simulation(model, initial=0.0, dt=1e-4).run([0.05, 0.1])
    result.probe([[0.5, 0.5]])
"""

from . import cases, ordering
from ._version import __version__
from .boundary import Convection, ConvectionRadiation, Dirichlet, Flux, Radiation, Robin, VariableConvection, register_condition
from .errors import FossphError, InputError, NumericalError, ParticleError, StabilityError
from .geometry import block, box, interval, lattice, number_density_volume, rectangle, sine_grading
from .io.results import RunResults, load
from .kernels import CubicSpline, QuinticSpline, WendlandC2, get_kernel
from .material import Conductivity, Material
from .materials import Materials
from .model import HeatModel
from .operators import GradientOperator, gradient_operator
from .particles import Interface, Particles, Wall
from .phase import PhaseChangeModel
from .reference import exact
from .runner import Observer, Result, Simulation
from .sources import ExpressionPath, GaussianFlux, GaussianSource, GoldakSource, ScanPath, polyline
from .stepping import get_integrator, implicit, steady_state

__all__ = [
    "__version__", "cases", "exact", "implicit", "ordering", "steady_state", "Convection", "Dirichlet", "Flux", "Robin",
    "FossphError", "InputError",
    "VariableConvection", "register_condition", "Radiation", "ConvectionRadiation",
    "NumericalError", "ParticleError", "StabilityError", "block", "box", "interval", "lattice",
    "number_density_volume", "rectangle", "sine_grading", "get_integrator", "CubicSpline",
    "QuinticSpline", "WendlandC2", "get_kernel", "Conductivity", "Material", "Materials", "HeatModel",
    "GradientOperator", "gradient_operator", "Particles", "Wall", "Interface", "Observer", "Result", "Simulation",
    "load", "RunResults", "GaussianSource", "GoldakSource", "GaussianFlux", "ScanPath", "ExpressionPath", "polyline",
    "PhaseChangeModel",
]
