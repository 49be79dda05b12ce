"""Moment matrices of the corrected schemes: the conditioning checks and their one error message."""

from __future__ import annotations

import numpy as np

from ..errors import ParticleError
from ..particles import Particles

#: smallest admissible ratio of eigenvalues of the FO-SSPH moment matrix
MIN_MOMENT_RATIO = 1e-8


def check_moments(particles: Particles, counts: np.ndarray, A: np.ndarray) -> None:
    """Raise :class:`ParticleError` at the worst particle whose moment matrix is singular or ill-conditioned."""
    ev = np.linalg.eigvalsh(A)
    ratio = np.where(ev[:, -1] > 0, ev[:, 0] / np.where(ev[:, -1] > 0, ev[:, -1], 1.0), -np.inf)
    worst = int(np.argmin(ratio))
    if ratio[worst] < MIN_MOMENT_RATIO:
        raise moment_error(particles, counts, worst, "FO-SSPH", f"eigenvalue ratio {max(ratio[worst], 0.0):.3g}")


def moment_error(particles: Particles, counts: np.ndarray, worst: int, scheme: str, measure: str) -> ParticleError:
    """The one-line error for a singular moment matrix: particle, position, neighbours (``counts``
    per particle), remedy."""
    count = int(counts[worst])
    pos = ", ".join(f"{c:.6g}" for c in particles.x[worst])
    return ParticleError(
        f"{scheme} moment matrix of particle {worst} at ({pos}) is singular or ill-conditioned "
        f"({measure}, {count} neighbours); "
        f"increase the smoothing factor h/d (now {particles.h[worst] / particles.spacing[worst]:.3g})"
    )
