"""Deprecated: the comparison schemes moved to :mod:`fossph.operators.corrected` (CSPM, FPM, MSPH
gradients) and :mod:`fossph.operators.laplacian` (MSPH, Brookshaw Laplacians)."""

from ._deprecated import moved
from .operators.corrected import (
                                  MIN_SINGULAR_RATIO,
                                  cspm_pair_vectors,
                                  fpm_pair_vectors,
                                  kernel_d2W,
                                  kernel_gradient,
                                  kernel_hessian,
                                  msph_pair_vectors,
)
from .operators.laplacian import CONDUCTION, ETA, BrookshawConduction, Conduction, MSPHConduction

moved("fossph.schemes", "fossph.operators.corrected and fossph.operators.laplacian")

__all__ = ["MIN_SINGULAR_RATIO", "ETA", "cspm_pair_vectors", "fpm_pair_vectors", "msph_pair_vectors",
           "kernel_d2W", "kernel_gradient", "kernel_hessian", "Conduction", "MSPHConduction",
           "BrookshawConduction", "CONDUCTION"]
