"""Particle operators: the scheme protocol and registry, and every scheme, assembled as sparse matrices.

* :mod:`~fossph.operators.protocol` -- what a scheme gives a model (:class:`ConductionOperator`,
  :class:`Capabilities`, :class:`Option`, :class:`SchemeSpec`);
* :mod:`~fossph.operators.registry` -- the schemes by name (:func:`register_scheme`,
  :func:`get_scheme`, :func:`scheme_names`);
* :mod:`~fossph.operators.gradient` -- SPH and FO-SSPH gradients (:class:`GradientOperator`) and the
  gradient schemes (:data:`PAIR_VECTORS`, :data:`SCHEMES`, :data:`MIN_NEIGHBOURS`);
* :mod:`~fossph.operators.twopass` -- the paper's two-pass form on a gradient;
* :mod:`~fossph.operators.output` -- heat flux and interpolation from a particle gradient;
* :mod:`~fossph.operators.corrected` -- the corrected CSPM, FPM and MSPH gradients;
* :mod:`~fossph.operators.laplacian` -- the direct MSPH and Brookshaw Laplacians;
* :mod:`~fossph.operators.positive` -- the positive (M-matrix) stencils;
* :mod:`~fossph.operators.fourth` -- the fourth-order scheme (Mehrstellen and RBF-FD stencils);
* :mod:`~fossph.operators.corners` -- direct rows of the two-pass schemes at re-entrant flux corners;
* :mod:`~fossph.operators.moments` -- moment-matrix checks shared by the corrected schemes;
* :mod:`~fossph.operators.assembly` -- the compiled assembly (numba) of FO-SSPH / SPH operators.
"""

from .gradient import MIN_NEIGHBOURS, PAIR_VECTORS, SCHEMES, GradientOperator, fitted_rows, gradient_operator, pair_vectors
from .moments import MIN_MOMENT_RATIO, check_moments, moment_error
from .protocol import Capabilities, ConductionOperator, Option, SchemeSpec
from .registry import get_scheme, model_gradient_scheme, register_scheme, scheme_names, unregister_scheme

__all__ = ["GradientOperator", "gradient_operator", "pair_vectors", "fitted_rows", "check_moments",
           "moment_error", "MIN_MOMENT_RATIO", "PAIR_VECTORS", "SCHEMES", "MIN_NEIGHBOURS", "ConductionOperator",
           "Capabilities", "Option", "SchemeSpec", "register_scheme", "unregister_scheme", "get_scheme",
           "scheme_names", "model_gradient_scheme"]
