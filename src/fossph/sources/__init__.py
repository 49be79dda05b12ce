"""Moving heat sources (laser and electron-beam welding, additive manufacturing): the paths of
:mod:`~fossph.sources.paths` and the sources of :mod:`~fossph.sources.heat`; Rosenthal's
quasi-steady solutions to judge them by are :mod:`fossph.reference.rosenthal`."""

from .heat import MIN_SIGMA, STEP_FRACTION, BoundSource, GaussianFlux, GaussianSource, GoldakSource, step_limit
from .paths import ExpressionPath, ScanPath, polyline

__all__ = ["GaussianSource", "GoldakSource", "GaussianFlux", "BoundSource", "ScanPath", "ExpressionPath", "polyline",
           "step_limit", "MIN_SIGMA", "STEP_FRACTION"]
