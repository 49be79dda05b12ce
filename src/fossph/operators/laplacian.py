"""Direct-Laplacian schemes: ``div(k grad T)`` approximated as a whole (Dirichlet walls only).

* :class:`MSPHConduction` -- MSPH second derivatives (Zhang & Batra 2004);
* :class:`BrookshawConduction` -- Brookshaw (1985) with the harmonic-mean conductivity of
  Cleary & Monaghan (1999).

The positive (M-matrix) stencils of :mod:`fossph.operators.positive` are the third direct
scheme, with every wall type. References are listed in :mod:`fossph.operators.corrected`.

**Several materials** (a :class:`fossph.materials.MaterialConductivity`): both take the
harmonic-mean pair conductivity of Cleary & Monaghan (J. Comput. Phys. 148, 1999,
:mod:`fossph.operators.smeared`), ``C_i = sum_a sum_j k^H_ij,a A^a_ij (T_j - T_i)`` with ``A^a``
MSPH's second-derivative weights of axis ``a`` (Brookshaw: its pair weights, isotropic), which is
Brookshaw's own formula with per-particle k and, for MSPH, consistent with ``div(K grad T)``
(``k^H_ij = k_i + grad k . (x_j - x_i) / 2 + O(d^2)`` and the weights reproduce quadratics).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..boundary import BoundarySet
from ..errors import InputError
from ..kernels import Kernel, get_kernel
from ..material import Conductivity
from ..neighbors import Pairs
from ..particles import Particles
from .corrected import _msph_weights
from .gradient import gradient_operator
from .output import GradientOutput, scale_rows
from .protocol import ConductionOperator
from .smeared import pair_conductivity

#: Brookshaw's regularisation ``eta = ETA * h_ij`` in ``r^2 + eta^2`` (Monaghan's usual 0.1)
ETA = 0.1


# -- direct-Laplacian schemes ------------------------------------------------------------------
def _pair_matrix(n: int, pairs: Pairs, weights: np.ndarray) -> sp.csr_matrix:
    """Sparse ``A[i, j] = weights_ij``, ``A[i, i] = -sum_j weights_ij`` (rows sum to zero)."""
    diag = -np.bincount(pairs.i, weights=weights, minlength=n)
    A = sp.csr_matrix((np.concatenate([weights, diag]),
                       (np.concatenate([pairs.i, np.arange(n)]), np.concatenate([pairs.j, np.arange(n)]))),
                      shape=(n, n))
    A.eliminate_zeros()
    return A


class Conduction(GradientOutput, ConductionOperator):
    """A direct approximation of the conduction term ``C(T) = div(k grad T)`` (n,) (Dirichlet walls only).

    ``matrix(k)`` is the (n, n) operator for a constant conductivity ``k`` (dim,);
    ``apply(T, k)`` evaluates ``C(T)`` with a per-particle conductivity ``k`` (n, dim).
    Rows of Dirichlet particles are zero. Flux-type walls are not supported. The neighbour pairs
    are FO-SSPH's (within the kernel support), whose gradient gives the flux output, unless
    ``pairs`` are given.
    """

    name = ""

    def __init__(self, particles: Particles, boundaries: BoundarySet, conductivity: Conductivity | None = None,
                 free: np.ndarray | None = None, kernel: str | Kernel = "cubic", *, pairs: Pairs | None = None):
        if boundaries.has_flux:
            raise InputError(
                f"scheme {self.name!r} replaces div(k grad T) directly and supports Dirichlet walls only; "
                f"use a gradient scheme (fo-ssph, sph, cspm, fpm) for flux, Robin or convective walls"
            )
        self._output(particles, boundaries, kernel)
        if pairs is None:
            self._gradient = gradient_operator(particles, "fo-ssph", kernel)
            pairs = self._gradient.pairs
        self.pairs = pairs
        self.kernel = get_kernel(kernel, particles.dim)
        self.n, self.dim = particles.n, particles.dim
        self.free = np.ones(self.n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
        self.stats: dict = {"rows": int(np.count_nonzero(self.free)), "pairs": int(pairs.i.size)}
        #: several materials: the harmonic-mean pair conductivity (:mod:`fossph.operators.smeared`), else None
        self.pair = pair_conductivity(particles, conductivity)

    def _matrix(self, k) -> sp.csr_matrix:
        raise NotImplementedError

    def matrix(self, k, t: float = 0.0, rowscale: np.ndarray | None = None) -> sp.csr_matrix:
        """The (n, n) operator for a constant conductivity ``k`` ((dim,); several materials: (n, dim)
        per particle), rows scaled by ``rowscale``."""
        return scale_rows(self._smeared(k) if self.pair is not None else self._matrix(k), rowscale)

    # -- several materials: the pair-weighted form (module docstring) ----------------------------
    def _pair_rows(self) -> sp.csr_matrix:
        """The difference operators ``A^a`` stacked (dim_A n, n) whose pair-weighted sum over axes is C."""
        raise NotImplementedError

    def _pair_k(self, k) -> np.ndarray:
        """The materials' conductivity (n, dim) as the pair weights take it."""
        return np.broadcast_to(np.asarray(k, dtype=float), (self.n, self.dim))

    def _axis_sum(self, Y: sp.csr_matrix) -> sp.csr_matrix:
        n = self.n
        return sp.csr_matrix(sum((Y[a * n:(a + 1) * n] for a in range(1, Y.shape[0] // n)), Y[:n]))

    def _smeared(self, k) -> sp.csr_matrix:
        assert self.pair is not None
        return self._axis_sum(self.pair.weighted(self._pair_rows(), self.pair.effective(self._pair_k(k))))

    def _smeared_jacobian(self, T: np.ndarray, k, kp) -> sp.csr_matrix:
        assert self.pair is not None
        kp = np.broadcast_to(np.asarray(kp, dtype=float), (self.n, self.dim))
        return self._axis_sum(self.pair.weighted_jacobian(self._pair_rows(), T, self._pair_k(k), kp))

    def flux(self, T: np.ndarray, k, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """Heat flux ``q = -k grad T`` (n, dim); several materials: shared interface particles with the
        harmonic mean of their two sides' k (exact there for a piecewise linear field)."""
        if self.pair is not None:
            k = self.pair.effective(k)
        return super().flux(T, k, t, homogeneous)

    def apply(self, T: np.ndarray, k: np.ndarray, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``C(T)``; ``t`` and ``homogeneous`` matter only to schemes with flux walls."""
        raise NotImplementedError

    def jacobian(self, T: np.ndarray, k, kp, t: float = 0.0) -> sp.csr_matrix:
        """``dC/dT`` (n, n) for conductivity values ``k`` and their derivatives ``kp`` (n, dim)."""
        raise NotImplementedError


class MSPHConduction(Conduction):
    r"""MSPH conduction term (Zhang & Batra 2004): second derivatives from the MSPH system.

    ``div(k grad T) = sum_a [ k_a T_{,aa} + (k_a)_{,a} T_{,a} ]`` with ``T_{,aa}`` and
    ``T_{,a}`` the MSPH derivatives (see :func:`msph_pair_vectors`) and ``(k_a)_{,a}`` the MSPH
    gradient of the conductivity field ``k_a(T_j)``. Exact for quadratic T and constant k.
    Only the rows of non-Dirichlet particles are built (the others are held).
    """

    name = "msph"

    def __init__(self, particles, boundaries, conductivity=None, free=None, kernel="cubic", *, pairs=None):
        super().__init__(particles, boundaries, conductivity, free, kernel, pairs=pairs)
        pairs, kernel = self.pairs, self.kernel
        grad, hess = _msph_weights(particles, pairs, kernel, rows=self.free)
        vol = particles.volume[pairs.j]
        keep = self.free[pairs.i]
        self._grad = [_pair_matrix(self.n, pairs, np.where(keep, vol * grad[:, a], 0.0)) for a in range(self.dim)]
        self._hess = [_pair_matrix(self.n, pairs, np.where(keep, vol * hess[:, a, a], 0.0)) for a in range(self.dim)]
        self._hess_stacked = sp.vstack(self._hess, format="csr") if self.pair is not None else None

    def _pair_rows(self) -> sp.csr_matrix:
        assert self._hess_stacked is not None
        return self._hess_stacked

    def _matrix(self, k) -> sp.csr_matrix:
        k = np.broadcast_to(np.asarray(k, dtype=float), (self.dim,))
        out = sum(k[a] * self._hess[a] for a in range(self.dim))
        return sp.csr_matrix(out)

    def apply(self, T, k, t=0.0, homogeneous=False):
        if self.pair is not None:
            return self._smeared(k) @ T
        k = np.broadcast_to(k, (self.n, self.dim))
        out = np.zeros(self.n)
        for a in range(self.dim):
            out += k[:, a] * (self._hess[a] @ T) + (self._grad[a] @ k[:, a]) * (self._grad[a] @ T)
        return out


    def jacobian(self, T, k, kp, t=0.0):
        """``sum_a diag(k_a) H_a + diag(k'_a H_a T) + diag(G_a T) G_a diag(k'_a) + diag(G_a k_a) G_a`` (several
        materials: the exact derivative of the pair form)."""
        if self.pair is not None:
            return self._smeared_jacobian(T, k, kp)
        k = np.broadcast_to(k, (self.n, self.dim))
        kp = np.broadcast_to(kp, (self.n, self.dim))
        J = sp.csr_matrix((self.n, self.n))
        for a in range(self.dim):
            H, G = self._hess[a], self._grad[a]
            J = J + (sp.diags(k[:, a]) @ H + sp.diags(kp[:, a] * (H @ T)) + sp.diags(G @ T) @ G @ sp.diags(kp[:, a])
                     + sp.diags(G @ k[:, a]) @ G)
        return sp.csr_matrix(J)


class BrookshawConduction(Conduction):
    r"""SPH Laplacian of Brookshaw (1985) with the harmonic-mean conductivity of Cleary & Monaghan (1999).

    .. math::

        \nabla\cdot(k\nabla T)_i = \sum_j V_j \frac{4 k_i k_j}{k_i + k_j} (T_i - T_j)
            \frac{(x_i - x_j)\cdot\nabla_i W_{ij}}{r_{ij}^2 + \eta^2}, \qquad \eta = 0.1\, h_{ij}.

    Only kernel first derivatives are used, the pair flux is antisymmetric (heat is conserved
    exactly) and ``4 k_i k_j / (k_i + k_j)`` (twice the harmonic mean) keeps the flux
    continuous across jumps in k; with constant k it is Brookshaw's ``2 k``. It has no
    boundary correction: particles whose support crosses a wall see a truncated kernel.
    Isotropic conductivity only.
    """

    name = "brookshaw"

    def __init__(self, particles, boundaries, conductivity=None, free=None, kernel="cubic", *, pairs=None):
        super().__init__(particles, boundaries, conductivity, free, kernel, pairs=pairs)
        pairs = self.pairs
        dw = self.kernel.dW(pairs.r, pairs.h)
        # (x_i - x_j) . grad_i W = r W'(r)
        self._f = particles.volume[pairs.j] * pairs.r * dw / (pairs.r**2 + (ETA * pairs.h) ** 2)
        self._keep = self.free[pairs.i]
        self._rows = (_pair_matrix(self.n, pairs, np.where(self._keep, -2.0 * self._f, 0.0))
                      if self.pair is not None else None)

    def _pair_rows(self) -> sp.csr_matrix:
        assert self._rows is not None  # C_i = sum_j 2 k^H_ij f_ij (T_i - T_j)
        return self._rows

    def _pair_k(self, k) -> np.ndarray:
        k = np.broadcast_to(np.asarray(k, dtype=float), (self.n, self.dim))
        return np.broadcast_to(self._isotropic(k)[:, None], (self.n, self.dim))

    def _isotropic(self, k: np.ndarray) -> np.ndarray:
        if k.ndim == 2:
            if k.shape[1] > 1 and not np.allclose(k, k[:, :1]):
                raise InputError("scheme 'brookshaw' needs an isotropic conductivity")
            k = k[:, 0]
        return k

    def _matrix(self, k) -> sp.csr_matrix:
        k = np.atleast_1d(np.asarray(k, dtype=float))
        if k.size > 1 and not np.allclose(k, k[0]):
            raise InputError("scheme 'brookshaw' needs an isotropic conductivity")
        # C_i = sum_j 2 k f_ij (T_i - T_j): off-diagonal -2 k f_ij (>= 0), diagonal +2k sum f_ij
        return _pair_matrix(self.n, self.pairs, np.where(self._keep, -2.0 * float(k[0]) * self._f, 0.0))

    def apply(self, T, k, t=0.0, homogeneous=False):
        if self.pair is not None:
            return self._smeared(k) @ T
        k = self._isotropic(np.broadcast_to(k, (self.n, self.dim)) if np.ndim(k) else np.full(self.n, float(k)))
        ki, kj = k[self.pairs.i], k[self.pairs.j]
        kbar = 4.0 * ki * kj / (ki + kj)
        flux = np.where(self._keep, kbar * self._f * (T[self.pairs.i] - T[self.pairs.j]), 0.0)
        return np.bincount(self.pairs.i, weights=flux, minlength=self.n)


    def jacobian(self, T, k, kp, t=0.0):
        """``dC_i/dT_j = -kbar_ij f_ij + f_ij (T_i - T_j) 4 k_i^2 / (k_i + k_j)^2 k'_j`` (j != i), the
        diagonal minus the sum of the first terms plus the derivative of ``kbar`` in ``k_i`` (several materials:
        the same for the pair form with the interface particles' k)."""
        if self.pair is not None:
            return self._smeared_jacobian(T, k, kp)
        k = self._isotropic(np.broadcast_to(k, (self.n, self.dim)) if np.ndim(k) else np.full(self.n, float(k)))
        kp = np.broadcast_to(kp, (self.n, self.dim))[:, 0] if np.ndim(kp) else np.full(self.n, float(kp))
        i, j = self.pairs.i, self.pairs.j
        ki, kj = k[i], k[j]
        f = np.where(self._keep, self._f, 0.0)
        kbar = 4.0 * ki * kj / (ki + kj)
        dT = T[i] - T[j]
        s2 = (ki + kj) ** 2
        off = -kbar * f + f * dT * 4.0 * ki**2 / s2 * kp[j]
        diag = np.bincount(i, weights=kbar * f + f * dT * 4.0 * kj**2 / s2 * kp[i], minlength=self.n)
        J = sp.csr_matrix((off, (i, j)), shape=(self.n, self.n)) + sp.diags(diag)
        return sp.csr_matrix(J)

#: direct-Laplacian schemes by name
CONDUCTION: dict[str, type[Conduction]] = {c.name: c for c in (MSPHConduction, BrookshawConduction)}
