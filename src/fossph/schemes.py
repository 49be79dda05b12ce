"""Comparison schemes: CSPM, FPM and MSPH corrected derivatives, and the Brookshaw / Cleary-Monaghan Laplacian.

These are the schemes the seed paper compares FO-SSPH with (its refs. 13-15) plus the
classical SPH Laplacian, so that they can be run side by side on the same particles.
Notation: pairs ``(i, j)`` with ``dx = x_j - x_i``, ``r = |dx|``, ``h = h_ij``, volumes
``V_j``; ``grad_i W_ij = W'(r) (x_i - x_j) / r`` is the kernel gradient with respect to x_i and
``H_i W_ij`` the kernel Hessian with respect to x_i.

Gradient schemes (used by :class:`fossph.HeatModel` in the seed's two-pass form
``q = -k grad T``, ``dT/dt = -div q / (rho c_p)``) return *pair vectors* ``g_ij`` (m, dim) such
that ``(grad f)_i = sum_j V_j (f_j - f_i) g_ij`` (see :mod:`fossph.operators`):

* :func:`cspm_pair_vectors` -- CSPM (Chen, Beraun & Carney 1999);
* :func:`fpm_pair_vectors` -- FPM (Liu, Xie & Liu 2005);
* :func:`msph_pair_vectors` -- MSPH first derivatives (Zhang & Batra 2004).

Direct-Laplacian schemes replace ``div(k grad T)`` as a whole (Dirichlet walls only):

* :class:`MSPHConduction` -- MSPH second derivatives (Zhang & Batra 2004);
* :class:`BrookshawConduction` -- Brookshaw (1985) with the harmonic-mean conductivity of
  Cleary & Monaghan (1999).

References
----------
- J. K. Chen, J. E. Beraun, T. C. Carney, "A corrective smoothed particle method for boundary
  value problems in heat conduction", Int. J. Numer. Meth. Eng. 46 (1999) 231-252.
- J. K. Chen, J. E. Beraun, "A generalized smoothed particle hydrodynamics method for nonlinear
  dynamic problems", Comput. Methods Appl. Mech. Eng. 190 (2000) 225-239.
- M. B. Liu, W. P. Xie, G. R. Liu, "Modeling incompressible flows using a finite particle method",
  Appl. Math. Model. 29 (2005) 1252-1270.
- G. M. Zhang, R. C. Batra, "Modified smoothed particle hydrodynamics method and its application
  to transient problems", Comput. Mech. 34 (2004) 137-146.
- L. Brookshaw, "A method of calculating radiative heat diffusion in particle simulations",
  Proc. Astron. Soc. Aust. 6 (1985) 207-210.
- P. W. Cleary, J. J. Monaghan, "Conduction modelling using smoothed particle hydrodynamics",
  J. Comput. Phys. 148 (1999) 227-264.
"""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np
import scipy.sparse as sp

from .errors import InputError
from .kernels import Kernel
from .neighbors import Pairs
from .particles import Particles

#: smallest admissible ratio of singular values of a (scaled) moment matrix
MIN_SINGULAR_RATIO = 1e-8

#: Brookshaw's regularisation ``eta = ETA * h_ij`` in ``r^2 + eta^2`` (Monaghan's usual 0.1)
ETA = 0.1


# -- kernel derivatives ------------------------------------------------------------------------
def _d2f(kernel: Kernel, q: np.ndarray) -> np.ndarray:
    """Second derivative of the kernel shape ``f''(q)`` for the kernels of :mod:`fossph.kernels`."""
    name = kernel.name
    if name == "cubic":
        return np.where(q < 1.0, -3.0 + 4.5 * q, 1.5 * np.clip(2.0 - q, 0.0, None))
    if name == "quintic":
        a, b, c = (np.clip(s - q, 0.0, None) for s in (3.0, 2.0, 1.0))
        return 20.0 * a**3 - 120.0 * b**3 + 300.0 * c**3
    if name == "wendland":
        s = np.clip(0.5 * q, 0.0, 1.0)
        if kernel.dim == 1:
            return 0.25 * (-12.0 * (1.0 - s) * (1.0 - 3.0 * s))
        return 0.25 * (-20.0 * (1.0 - s) ** 2 * (1.0 - 4.0 * s))
    raise InputError(f"MSPH needs the second derivative of the kernel; none is known for {kernel!r}")


def kernel_d2W(kernel: Kernel, r, h) -> np.ndarray:
    """Second radial derivative ``d^2 W / dr^2`` (broadcast over ``r``, ``h``)."""
    r = np.asarray(r, dtype=float)
    h = np.asarray(h, dtype=float)
    q = r / h
    return kernel.norm / h ** (kernel.dim + 2) * np.where(q < kernel.support, _d2f(kernel, q), 0.0)


def kernel_gradient(kernel: Kernel, pairs: Pairs) -> np.ndarray:
    """``grad_i W_ij = W'(r) (x_i - x_j) / r`` (m, dim)."""
    return -(kernel.dW(pairs.r, pairs.h) / pairs.r)[:, None] * pairs.dx


def kernel_hessian(kernel: Kernel, pairs: Pairs) -> np.ndarray:
    """``H_i W_ij = W'' e e^T + (W'/r)(I - e e^T)``, ``e = dx / r`` (m, dim, dim)."""
    e = pairs.dx / pairs.r[:, None]
    d1 = kernel.dW(pairs.r, pairs.h) / pairs.r
    d2 = kernel_d2W(kernel, pairs.r, pairs.h)
    ee = np.einsum("ma,mb->mab", e, e)
    eye = np.eye(pairs.dx.shape[1])[None]
    return d2[:, None, None] * ee + d1[:, None, None] * (eye - ee)


# -- batched moment systems --------------------------------------------------------------------
def _sum_by_particle(i: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """``out[p] = sum of values[m] over pairs m with i[m] == p``; values (m, ...) -> (n, ...)."""
    flat = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.bincount(i, weights=flat[:, c], minlength=n) for c in range(flat.shape[1])])
    return out.reshape((n,) + values.shape[1:])


def _solve_moments(particles: Particles, pairs: Pairs, tests: np.ndarray, basis: np.ndarray,
                   self_tests: np.ndarray | None, self_basis: np.ndarray | None, name: str,
                   rows: np.ndarray | None = None) -> np.ndarray:
    """Solve ``M_i c_ij = tests_ij`` with ``M_i = sum_j V_j tests_ij basis_ij^T (+ self term)``.

    ``tests`` and ``basis`` are (m, K), already made dimensionless by powers of h so that the
    conditioning check is meaningful. ``self_*`` (n, K) add particle i's own term. ``rows``
    (bool (n,)) restricts the solve to some particles (the others get zero weights).
    Returns the weights ``c_ij`` (m, K). Raises :class:`ParticleError` at the worst particle.
    """
    n = particles.n
    vol = particles.volume[pairs.j]
    M = _sum_by_particle(pairs.i, (vol[:, None, None] * tests[:, :, None]) * basis[:, None, :], n)
    if self_tests is not None:
        M += particles.volume[:, None, None] * self_tests[:, :, None] * self_basis[:, None, :]
    want = np.ones(n, dtype=bool) if rows is None else rows
    _check_singular(particles, pairs, M, name, want)
    Minv = np.zeros_like(M)
    Minv[want] = np.linalg.inv(M[want])
    return np.einsum("mkl,ml->mk", Minv[pairs.i], tests)


# -- gradient schemes --------------------------------------------------------------------------
def cspm_pair_vectors(particles: Particles, pairs: Pairs, kernel: Kernel) -> np.ndarray:
    r"""CSPM gradient (Chen, Beraun & Carney 1999; multi-dimensional form of Chen & Beraun 2000).

    A first-order Taylor expansion of ``f_j`` about ``x_i``, multiplied by ``grad_i W_ij`` and
    summed, gives ``B_i (grad f)_i = sum_j V_j (f_j - f_i) grad_i W_ij`` with the
    **non-symmetric** moment matrix

    .. math:: B_i^{ab} = \sum_j V_j\, \partial_a W_{ij}\, (x_j^b - x_i^b),

    so ``g_ij = B_i^{-1} grad_i W_ij``. This is the seed's eq. (15) before its symmetrisation.
    Chen et al. (1999) keep only the diagonal of ``B`` (exact in 1D and wherever the
    off-diagonal moments vanish); the full matrix kept here reproduces every linear field
    exactly at every particle, corners and graded or jittered particles included.
    """
    gw = kernel_gradient(kernel, pairs)
    w = particles.volume[pairs.j][:, None, None] * gw[:, :, None] * pairs.dx[:, None, :]
    B = _sum_by_particle(pairs.i, w, particles.n)
    # B is dimensionless (kernel gradient ~ W / h times a distance ~ h): check it as it is
    _check_singular(particles, pairs, B, "CSPM")
    return np.einsum("mab,mb->ma", np.linalg.inv(B)[pairs.i], gw)


def _check_singular(particles: Particles, pairs: Pairs, A: np.ndarray, name: str,
                    rows: np.ndarray | None = None) -> None:
    """Raise :class:`ParticleError` at the worst particle (among ``rows``) whose matrix is near singular."""
    index = np.arange(particles.n) if rows is None else np.flatnonzero(rows)
    if index.size == 0:
        return
    sv = np.linalg.svd(A[index], compute_uv=False)
    ratio = np.where(sv[:, 0] > 0, sv[:, -1] / np.where(sv[:, 0] > 0, sv[:, 0], 1.0), 0.0)
    worst = int(index[np.argmin(ratio)])
    if ratio.min() < MIN_SINGULAR_RATIO:
        from .operators import moment_error  # operators imports this module at load time

        raise moment_error(particles, pairs.count(particles.n), worst, name, f"singular value ratio {max(float(ratio.min()), 0.0):.3g}")


def fpm_pair_vectors(particles: Particles, pairs: Pairs, kernel: Kernel) -> np.ndarray:
    r"""FPM gradient (Liu, Xie & Liu 2005): function and gradient from one (dim+1) system.

    The first-order Taylor expansion ``f_j = f_i + (x_j - x_i) . grad f_i`` is multiplied by
    the test functions ``W_ij`` and ``grad_i W_ij`` and summed over the support (particle i
    included), giving

    .. math::

        \begin{pmatrix} \sum_j V_j W_{ij} & \sum_j V_j (x_j - x_i)^T W_{ij} \\
                        \sum_j V_j \nabla_i W_{ij} & \sum_j V_j \nabla_i W_{ij} (x_j - x_i)^T
        \end{pmatrix}
        \begin{pmatrix} f_i \\ \nabla f_i \end{pmatrix}
        = \sum_j V_j f_j \begin{pmatrix} W_{ij} \\ \nabla_i W_{ij} \end{pmatrix}.

    The matrix is non-symmetric and uses the kernel gradient. The gradient rows reproduce
    constants and linear fields exactly at every particle; here they are written in the
    difference form ``sum_j V_j (f_j - f_i) g_ij`` (identical, since the rows sum to zero).
    """
    n, dim = particles.n, particles.dim
    h = particles.h[pairs.i]  # one length scale per particle i keeps the scaled unknowns consistent
    W = kernel.W(pairs.r, pairs.h)
    gw = kernel_gradient(kernel, pairs)
    tests = np.column_stack([W, gw * h[:, None]])              # [W, h dW]
    basis = np.column_stack([np.ones_like(W), pairs.dx / h[:, None]])
    self_t = np.zeros((n, dim + 1))
    self_t[:, 0] = kernel.W(0.0, particles.h)
    self_b = np.zeros((n, dim + 1))
    self_b[:, 0] = 1.0
    c = _solve_moments(particles, pairs, tests, basis, self_t, self_b, "FPM")
    return c[:, 1:] / h[:, None]


def _quadratic_index(dim: int) -> list[tuple[int, int]]:
    return list(combinations_with_replacement(range(dim), 2))


def _msph_weights(particles: Particles, pairs: Pairs, kernel: Kernel, rows: np.ndarray | None = None):
    """MSPH weights: (m, dim) gradient and (m, dim, dim) Hessian pair vectors (difference form)."""
    n, dim = particles.n, particles.dim
    h = particles.h[pairs.i]  # one length scale per particle i keeps the scaled unknowns consistent
    quad = _quadratic_index(dim)
    W = kernel.W(pairs.r, pairs.h)
    gw = kernel_gradient(kernel, pairs)
    hw = kernel_hessian(kernel, pairs)
    d = pairs.dx / h[:, None]
    tests = np.column_stack([W, gw * h[:, None]] + [hw[:, a, b] * h**2 for a, b in quad])
    basis = np.column_stack([np.ones_like(W), d] + [(0.5 if a == b else 1.0) * d[:, a] * d[:, b] for a, b in quad])
    K = 1 + dim + len(quad)
    self_t = np.zeros((n, K))
    self_t[:, 0] = kernel.W(0.0, particles.h)
    d2_0 = kernel_d2W(kernel, 0.0, particles.h) * particles.h**2       # H W(0) = W''(0) I
    for k, (a, b) in enumerate(quad):
        if a == b:
            self_t[:, 1 + dim + k] = d2_0
    self_b = np.zeros((n, K))
    self_b[:, 0] = 1.0
    c = _solve_moments(particles, pairs, tests, basis, self_t, self_b, "MSPH", rows)
    grad = c[:, 1:1 + dim] / h[:, None]
    hess = np.zeros((pairs.i.size, dim, dim))
    for k, (a, b) in enumerate(quad):
        hess[:, a, b] = hess[:, b, a] = c[:, 1 + dim + k] / h**2
    return grad, hess


def msph_pair_vectors(particles: Particles, pairs: Pairs, kernel: Kernel) -> np.ndarray:
    r"""MSPH first derivatives (Zhang & Batra 2004): second-order Taylor expansion.

    ``f_j = f_i + dx^a f_{,a} + 1/2 dx^a dx^b f_{,ab}`` is multiplied by the test functions
    ``W_ij``, ``partial_a W_ij`` and ``partial_a partial_b W_ij`` (a <= b) and summed over the
    support (particle i included), giving a ``(1 + d + d(d+1)/2)`` square system per particle
    (3, 6, 10 in 1, 2, 3 dimensions) for ``f_i``, its gradient and its Hessian. The derivatives
    reproduce every **quadratic** field exactly. Needs the kernel's second derivative and
    enough neighbours in every direction (a larger h than FO-SSPH at walls).
    """
    return _msph_weights(particles, pairs, kernel)[0]


# -- direct-Laplacian schemes ------------------------------------------------------------------
def _pair_matrix(n: int, pairs: Pairs, weights: np.ndarray) -> sp.csr_matrix:
    """Sparse ``A[i, j] = weights_ij``, ``A[i, i] = -sum_j weights_ij`` (rows sum to zero)."""
    diag = -np.bincount(pairs.i, weights=weights, minlength=n)
    A = sp.csr_matrix((np.concatenate([weights, diag]),
                       (np.concatenate([pairs.i, np.arange(n)]), np.concatenate([pairs.j, np.arange(n)]))),
                      shape=(n, n))
    A.eliminate_zeros()
    return A


class Conduction:
    """A direct approximation of the conduction term ``C(T) = div(k grad T)`` (n,).

    ``matrix(k)`` is the (n, n) operator for a constant conductivity ``k`` (dim,);
    ``apply(T, k)`` evaluates ``C(T)`` with a per-particle conductivity ``k`` (n, dim).
    Rows of Dirichlet particles are zero. Flux-type walls are not supported.
    """

    name = ""

    def __init__(self, particles: Particles, pairs: Pairs, kernel: Kernel, free: np.ndarray | None = None,
                 has_flux: bool = False):
        if has_flux:
            raise InputError(
                f"scheme {self.name!r} replaces div(k grad T) directly and supports Dirichlet walls only; "
                f"use a gradient scheme (fo-ssph, sph, cspm, fpm) for flux, Robin or convective walls"
            )
        self.particles = particles
        self.pairs = pairs
        self.kernel = kernel
        self.n, self.dim = particles.n, particles.dim
        self.free = np.ones(self.n, dtype=bool) if free is None else np.asarray(free, dtype=bool)

    def matrix(self, k) -> sp.csr_matrix:
        raise NotImplementedError

    def apply(self, T: np.ndarray, k: np.ndarray, t: float = 0.0, homogeneous: bool = False) -> np.ndarray:
        """``C(T)``; ``t`` and ``homogeneous`` matter only to schemes with flux walls."""
        raise NotImplementedError


class MSPHConduction(Conduction):
    r"""MSPH conduction term (Zhang & Batra 2004): second derivatives from the MSPH system.

    ``div(k grad T) = sum_a [ k_a T_{,aa} + (k_a)_{,a} T_{,a} ]`` with ``T_{,aa}`` and
    ``T_{,a}`` the MSPH derivatives (see :func:`msph_pair_vectors`) and ``(k_a)_{,a}`` the MSPH
    gradient of the conductivity field ``k_a(T_j)``. Exact for quadratic T and constant k.
    Only the rows of non-Dirichlet particles are built (the others are held).
    """

    name = "msph"

    def __init__(self, particles, pairs, kernel, free=None, has_flux=False):
        super().__init__(particles, pairs, kernel, free, has_flux)
        grad, hess = _msph_weights(particles, pairs, kernel, rows=self.free)
        vol = particles.volume[pairs.j]
        keep = self.free[pairs.i]
        self._grad = [_pair_matrix(self.n, pairs, np.where(keep, vol * grad[:, a], 0.0)) for a in range(self.dim)]
        self._hess = [_pair_matrix(self.n, pairs, np.where(keep, vol * hess[:, a, a], 0.0)) for a in range(self.dim)]

    def matrix(self, k) -> sp.csr_matrix:
        k = np.broadcast_to(np.asarray(k, dtype=float), (self.dim,))
        out = sum(k[a] * self._hess[a] for a in range(self.dim))
        return sp.csr_matrix(out)

    def apply(self, T, k, t=0.0, homogeneous=False):
        k = np.broadcast_to(k, (self.n, self.dim))
        out = np.zeros(self.n)
        for a in range(self.dim):
            out += k[:, a] * (self._hess[a] @ T) + (self._grad[a] @ k[:, a]) * (self._grad[a] @ T)
        return out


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

    def __init__(self, particles, pairs, kernel, free=None, has_flux=False):
        super().__init__(particles, pairs, kernel, free, has_flux)
        dw = kernel.dW(pairs.r, pairs.h)
        # (x_i - x_j) . grad_i W = r W'(r)
        self._f = particles.volume[pairs.j] * pairs.r * dw / (pairs.r**2 + (ETA * pairs.h) ** 2)
        self._keep = self.free[pairs.i]

    def _isotropic(self, k: np.ndarray) -> np.ndarray:
        if k.ndim == 2:
            if k.shape[1] > 1 and not np.allclose(k, k[:, :1]):
                raise InputError("scheme 'brookshaw' needs an isotropic conductivity")
            k = k[:, 0]
        return k

    def matrix(self, k) -> sp.csr_matrix:
        k = np.atleast_1d(np.asarray(k, dtype=float))
        if k.size > 1 and not np.allclose(k, k[0]):
            raise InputError("scheme 'brookshaw' needs an isotropic conductivity")
        # C_i = sum_j 2 k f_ij (T_i - T_j): off-diagonal -2 k f_ij (>= 0), diagonal +2k sum f_ij
        return _pair_matrix(self.n, self.pairs, np.where(self._keep, -2.0 * float(k[0]) * self._f, 0.0))

    def apply(self, T, k, t=0.0, homogeneous=False):
        k = self._isotropic(np.broadcast_to(k, (self.n, self.dim)) if np.ndim(k) else np.full(self.n, float(k)))
        ki, kj = k[self.pairs.i], k[self.pairs.j]
        kbar = 4.0 * ki * kj / (ki + kj)
        flux = np.where(self._keep, kbar * self._f * (T[self.pairs.i] - T[self.pairs.j]), 0.0)
        return np.bincount(self.pairs.i, weights=flux, minlength=self.n)


#: direct-Laplacian schemes by name
CONDUCTION: dict[str, type[Conduction]] = {c.name: c for c in (MSPHConduction, BrookshawConduction)}
