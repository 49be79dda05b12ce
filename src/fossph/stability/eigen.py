"""Eigenvalue estimates of a linear operator, the tools of :mod:`fossph.stability`'s checks.

* :func:`rightmost_eigenvalues` -- the eigenvalues nearest a shift (shift-invert Arnoldi, a sparse LU);
* :func:`screen_growth` -- the rightmost Ritz value after a Chebyshev filter (products only);
* :func:`ritz_values`, :func:`dominant_eigenvalue` -- short Arnoldi bases, and the eigenvalue of
  largest modulus by power steps then Arnoldi (the stable explicit step of large problems);
* :class:`Reductions` (:data:`LOCAL`) -- the sums, norms and decisions of those Krylov estimates,
  local here and over the ranks in :mod:`fossph.parallel.eigen`.

All start from a seeded random vector.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def rightmost_eigenvalues(L: sp.spmatrix, radius: float, k: int = 2, mass: sp.spmatrix | None = None) -> np.ndarray:
    """Eigenvalues of ``L`` nearest the shift ``sigma = radius`` (complex, sorted by real part, descending);
    with a ``mass`` matrix M those of ``M^-1 L`` (``L v = lambda M v``).

    Shift-invert with a sparse LU (minimum-degree ordering on ``A + A^T``: 2x faster than
    COLAMD on these stencils, same eigenvalues) and a seeded random start vector (a symmetric
    one, e.g. all ones, is blind to the antisymmetric modes of a symmetric lattice: it missed
    the plate's odd-even mode at 81^2).
    """
    n = L.shape[0]
    if n <= 300:
        if mass is not None:
            import scipy.linalg as sla

            ev = sla.eigvals(L.toarray(), mass.toarray())
        else:
            ev = np.linalg.eigvals(L.toarray())
        return ev[np.argsort(-ev.real)][:k]
    sigma = float(radius)
    kk = min(k, n - 2)
    # a loose tolerance suffices to find growing modes (they are the eigenvalues nearest the shift);
    # a tight one costs hundreds of iterations in the cluster of slow decaying modes
    M = sp.identity(n, format="csc") if mass is None else sp.csc_matrix(mass)
    lu = spla.splu(sp.csc_matrix(L - sigma * M), permc_spec="MMD_AT_PLUS_A")
    if mass is None:
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        A = L
    else:  # (M^-1 L - sigma)^-1 = (L - sigma M)^-1 M
        mlu = spla.splu(M, permc_spec="MMD_AT_PLUS_A")
        op = spla.LinearOperator((n, n), matvec=lambda v: lu.solve(M @ v), dtype=float)
        A = spla.LinearOperator((n, n), matvec=lambda v: mlu.solve(L @ v), dtype=float)
    ev = spla.eigs(A, k=kk, sigma=sigma, OPinv=op, which="LM", return_eigenvectors=False,
                   tol=1e-4, ncv=min(n - 1, 30), v0=np.random.default_rng(0).standard_normal(n))
    return ev[np.argsort(-ev.real)]



def screen_growth(matvec, n: int, radius: float, detect: float, amplification: float = 1e8,
                  krylov: int = 10, seed: int = 0) -> complex:
    """Screen for growing modes: the rightmost Ritz value after a Chebyshev filter.

    The Chebyshev polynomial ``T_m((2 lambda + radius) / radius)`` is bounded by 1 on
    ``[-radius, 0]`` (where a stable lattice operator has its spectrum) and grows as
    ``cosh(m acosh(1 + 2 g / radius))`` at ``lambda = g > 0``. Its degree m is chosen so that a mode
    growing at ``g = detect`` is amplified ``amplification``-fold: applied to a seeded random
    vector (three-term recurrence, 3 vectors), it leaves such a mode dominant, and ``krylov``
    Arnoldi steps from there give its Ritz value. The cost is ``m ~ sqrt(radius / detect)``
    products and ``krylov + 1`` vectors: no factorisation, no long restarted basis (ARPACK's
    restarts took 22 s at 321^2 to resolve the plate's odd-even mode; this screen 2.6 s, and
    0.05 s at 81^2 for the run's own threshold). Without a growing mode the result is a decaying
    Ritz value, not an eigenvalue.
    """
    radius = float(radius)
    m = max(1, int(np.ceil(np.arccosh(amplification) / np.arccosh(1.0 + 2.0 * detect / radius))))
    v = np.random.default_rng(seed).standard_normal(n)
    v /= np.linalg.norm(v)

    def shifted(x):  # (2 L + radius I) / radius: [-radius, 0] -> [-1, 1]
        return (2.0 * np.asarray(matvec(x), dtype=float) + radius * x) / radius

    y0, y1 = v, shifted(v)
    for k in range(1, m):
        y0, y1 = y1, 2.0 * shifted(y1) - y0
        if k % 16 == 0:  # keep the magnitudes in range
            s = np.linalg.norm(y1)
            y0, y1 = y0 / s, y1 / s
    ev = ritz_values(matvec, y1 / np.linalg.norm(y1), krylov)
    return complex(ev[np.argmax(ev.real)])


class Reductions:
    """The reductions of the Krylov estimates on one process: sums and norms are local and a
    decision is this process's own. The distributed model passes its ranks' (sums by
    ``Allreduce``, decisions and eigenvalues from rank 0: :mod:`fossph.parallel.eigen`), so
    that one Arnoldi and one power iteration serve serial and MPI runs."""

    def sum(self, a: np.ndarray) -> np.ndarray:
        return a

    def norm(self, v: np.ndarray) -> float:
        return float(np.linalg.norm(v))

    def agree(self, flag: bool) -> bool:
        return bool(flag)

    def eigvals(self, H: np.ndarray) -> np.ndarray:
        return np.linalg.eigvals(H)


LOCAL = Reductions()


def ritz_values(matvec, v: np.ndarray, krylov: int, red: Reductions = LOCAL) -> np.ndarray:
    """Ritz values of ``krylov`` Arnoldi steps from the unit vector ``v`` (two-pass classical
    Gram-Schmidt; fewer when an invariant subspace is found, whose Ritz values are eigenvalues)."""
    n = v.size
    V = np.empty((krylov + 1, n))
    H = np.zeros((krylov + 1, krylov))
    V[0] = v
    m = krylov
    for k in range(krylov):
        w = np.array(matvec(V[k]), dtype=float)
        for _ in range(2):  # re-orthogonalised once
            c = red.sum(V[:k + 1] @ w)
            w -= c @ V[:k + 1]
            H[:k + 1, k] += c
        H[k + 1, k] = red.norm(w)
        if red.agree(H[k + 1, k] <= 1e-14 * np.abs(H[:k + 2, :k + 1]).max()):
            m = k + 1
            break
        V[k + 1] = w / H[k + 1, k]
    return red.eigvals(H[:m, :m])


def dominant_eigenvalue(matvec, n: int, power_steps: int = 100, krylov: int = 8, seed: int = 0,
                       red: Reductions = LOCAL, start: np.ndarray | None = None) -> complex:
    """Eigenvalue of largest modulus of a linear operator, cheaply: ``power_steps`` power
    iterations from a seeded random vector, then ``krylov`` Arnoldi steps (two-pass classical
    Gram-Schmidt) from the result; the Ritz value of largest modulus.

    Used in place of ARPACK above :data:`fossph.model.ARPACK_MAX` particles, where ARPACK's
    restarts on long vectors cost seconds: the power steps concentrate the start vector on
    the top of the spectrum, so a short Krylov basis (``krylov + 1`` vectors of memory)
    resolves its modulus and phase. On the plate (161^2), a jittered flux/convection square
    (161^2), a graded square with a flux wall (61^2) and the 3D plate (21^3) it matched
    ARPACK's ``tol = 1e-6`` modulus to 1e-4 relative or better (tests/operators/test_assembly.py); it
    approaches from below, which the 0.9 default safety factor of the explicit step covers.

    ``red`` (:class:`Reductions`) and ``start`` (this process's entries of the start vector) make it
    the estimate of a distributed operator.
    """
    v = np.random.default_rng(seed).standard_normal(n) if start is None else np.array(start, dtype=float)
    v /= red.norm(v)
    for _ in range(power_steps):
        w = matvec(v)
        nw = red.norm(w)
        if nw == 0.0:
            return 0j
        v = w / nw
    ev = ritz_values(matvec, v, krylov, red)
    return complex(ev[np.argmax(np.abs(ev))])
