"""Heat flux and first-order interpolation from a particle gradient, shared by the particle schemes.

Every particle scheme of :mod:`fossph.operators.registry` gives the heat flux ``q = -K grad T`` at
the particles and the field between them from a particle gradient: the two-pass schemes their own
(:class:`fossph.operators.twopass.TwoPassConduction`), the direct ones FO-SSPH's (the paper's
eqs. 16-17: Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011), built on first use where
the rate does not need it. :class:`GradientOutput` is that part of
:class:`fossph.operators.protocol.ConductionOperator`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..kernels import Kernel
from ..particles import Particles
from .gradient import GradientOperator, gradient_operator

__all__ = ["GradientOutput", "scale_rows"]


def scale_rows(L: sp.csr_matrix, rowscale: np.ndarray | None) -> sp.csr_matrix:
    """``diag(rowscale) L`` in place (``L`` CSR), in canonical form (sorted, no duplicates, no zeros)."""
    if rowscale is not None:
        L.data *= np.repeat(rowscale, np.diff(L.indptr))
    L.sum_duplicates()
    L.eliminate_zeros()
    return L


class GradientOutput:
    """:meth:`flux`, :meth:`interpolate` and :attr:`gradient` of a particle scheme from the particle
    gradient ``gradient_scheme`` (FO-SSPH by default), built on first use unless given."""

    particles: Particles
    boundaries: BoundarySet
    _kernel: str | Kernel
    _gradient_scheme: str = "fo-ssph"
    _gradient: GradientOperator | None = None

    def _output(self, particles: Particles, boundaries: BoundarySet, kernel: str | Kernel,
                gradient_scheme: str = "fo-ssph") -> None:
        self.particles, self.boundaries = particles, boundaries
        self._kernel, self._gradient_scheme = kernel, gradient_scheme

    @property
    def gradient(self) -> GradientOperator:
        """The particle gradient (:class:`fossph.operators.GradientOperator`) of the flux output."""
        if self._gradient is None:
            self._gradient = gradient_operator(self.particles, self._gradient_scheme, self._kernel)
        return self._gradient

    def flux(self, T: np.ndarray, k: Any, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """Heat flux ``q = -k grad T`` (n, dim) with the wall conditions imposed."""
        n, dim = self.particles.n, self.particles.dim
        grad = (self.gradient.matrix() @ T).reshape(dim, n).T
        q = -k * grad
        if self.boundaries.has_flux:
            self.boundaries.apply_flux(t, T, q, homogeneous)
        return q

    def interpolate(self, T: np.ndarray, points: np.ndarray) -> np.ndarray:
        """First order, ``T_i + grad T_i . (p - x_i)`` from the nearest particle i (exact for linear fields)."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.particles.dim)
        i = self.particles.nearest(pts)
        grad = self.gradient.apply(T)
        return T[i] + np.einsum("md,md->m", grad[i], pts - self.particles.x[i])

    def release(self) -> None:
        """Drop the gradient's matrices (compiled assembly only: rebuilt, identical, on next use)."""
        if self._gradient is not None:
            self._gradient.release()
