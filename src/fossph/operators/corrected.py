"""Comparison schemes: CSPM, FPM and MSPH corrected derivatives, and the Brookshaw / Cleary-Monaghan Laplacian.

These are the schemes the paper compares FO-SSPH with (its refs. 13-15) plus the
classical SPH Laplacian, so that they can be run side by side on the same particles.
Notation: pairs ``(i, j)`` with ``dx = x_j - x_i``, ``r = |dx|``, ``h = h_ij``, volumes
``V_j``; ``grad_i W_ij = W'(r) (x_i - x_j) / r`` is the kernel gradient with respect to x_i and
``H_i W_ij`` the kernel Hessian with respect to x_i.

Gradient schemes (used by :class:`fossph.HeatModel` in the paper's two-pass form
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

from ..kernels import Kernel
from ..neighbors import Pairs
from ..particles import Particles
from .moments import moment_error

#: smallest admissible ratio of singular values of a (scaled) moment matrix
MIN_SINGULAR_RATIO = 1e-8



# -- kernel derivatives ------------------------------------------------------------------------
def kernel_d2W(kernel: Kernel, r, h) -> np.ndarray:
    """Second radial derivative ``d^2 W / dr^2`` (broadcast over ``r``, ``h``)."""
    return kernel.d2W(r, h)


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
        assert self_basis is not None  # given together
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

    so ``g_ij = B_i^{-1} grad_i W_ij``. This is the paper's eq. (15) before its symmetrisation.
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
        raise moment_error(particles, pairs.count(particles.n), worst, name,
                           f"singular value ratio {max(float(ratio.min()), 0.0):.3g}")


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
