"""Time stepping: one integrator registry; explicit and implicit methods, the linear solvers of the
implicit steps, adaptive step control and the compiled steppers of linear problems.

* :mod:`~fossph.stepping.base` -- the :class:`Integrator` interface (step, stability polynomial);
* :mod:`~fossph.stepping.explicit` -- forward Euler, the paper's predictor-corrector, RK4;
* :mod:`~fossph.stepping.implicit` -- backward Euler, Crank-Nicolson, BDF2, Newton, steady state;
* :mod:`~fossph.stepping.solvers` -- shifted linear solvers ``(I - gamma A) x = b``;
* :mod:`~fossph.stepping.adaptive` -- error-controlled step sizes and the adaptive loop;
* :mod:`~fossph.stepping.compiled` -- explicit steps and Chebyshev solves of linear problems in
  compiled kernels (numba) or in-place sparse products;
* :mod:`~fossph.stepping.registry` -- :data:`INTEGRATORS` and :func:`get_integrator`.
"""

from .base import Integrator
from .explicit import EXPLICIT, ForwardEuler, PredictorCorrector, RungeKutta4
from .implicit import BDF2, IMPLICIT, BackwardEuler, CrankNicolson, ImplicitIntegrator, steady_state
from .registry import INTEGRATORS, get_integrator

__all__ = ["Integrator", "EXPLICIT", "IMPLICIT", "INTEGRATORS", "ForwardEuler", "PredictorCorrector",
           "RungeKutta4", "BackwardEuler", "CrankNicolson", "BDF2", "ImplicitIntegrator", "steady_state",
           "get_integrator"]
