"""Particle operators: the scheme registry and every scheme, assembled as sparse matrices.

* :mod:`~fossph.operators.registry` -- the scheme names (:data:`SCHEMES`, :data:`CONDUCTION_SCHEMES`,
  :data:`MODEL_SCHEMES`) and the factories a model uses;
* :mod:`~fossph.operators.gradient` -- SPH and FO-SSPH gradients (:class:`GradientOperator`);
* :mod:`~fossph.operators.corrected` -- the corrected CSPM, FPM and MSPH gradients;
* :mod:`~fossph.operators.laplacian` -- the direct MSPH and Brookshaw Laplacians;
* :mod:`~fossph.operators.positive` -- the positive (M-matrix) stencils;
* :mod:`~fossph.operators.corners` -- direct rows of the two-pass schemes at re-entrant flux corners;
* :mod:`~fossph.operators.moments` -- moment-matrix checks shared by the corrected schemes;
* :mod:`~fossph.operators.assembly` -- the compiled assembly (numba) of FO-SSPH / SPH operators.
"""

from .gradient import GradientOperator, fitted_rows, gradient_operator, pair_vectors
from .moments import MIN_MOMENT_RATIO, check_moments, moment_error
from .registry import (
                       CONDUCTION_SCHEMES,
                       MIN_NEIGHBOURS,
                       MODEL_SCHEMES,
                       PAIR_VECTORS,
                       POSITIVE,
                       SCHEMES,
                       conduction_operator,
                       model_gradient_scheme,
)

__all__ = ["GradientOperator", "gradient_operator", "pair_vectors", "fitted_rows", "check_moments",
           "moment_error", "MIN_MOMENT_RATIO", "PAIR_VECTORS", "SCHEMES", "CONDUCTION_SCHEMES", "POSITIVE",
           "MODEL_SCHEMES", "MIN_NEIGHBOURS", "model_gradient_scheme", "conduction_operator"]
