"""Spectral checks of an assembled linear rate ``dT/dt = L T + c``.

A heat-conduction discretisation must not have growing modes: every eigenvalue of
``L`` restricted to the free (non-Dirichlet) particles should have a non-positive
real part. The two-pass first-derivative schemes lose this on strongly irregular
particle sets (graded lattices with large spacing ratios, strong jitter), so fossph
looks for the rightmost eigenvalues before a run.

Method: shift-invert Arnoldi about ``sigma = |lambda_max|`` (the spectral radius).
Every stable eigenvalue lies at distance ``>= sigma`` from the shift, while an unstable
one with ``|lambda - sigma| < sigma`` lies closer, so the eigenvalues nearest the shift
are the unstable ones whenever there are any.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: problems above this many free particles skip the check (one sparse LU of L)
MAX_PARTICLES = 200_000


def rightmost_eigenvalues(L: sp.spmatrix, radius: float, k: int = 2) -> np.ndarray:
    """Eigenvalues of ``L`` nearest the shift ``sigma = radius`` (complex, sorted by real part, descending)."""
    n = L.shape[0]
    if n <= 300:
        ev = np.linalg.eigvals(L.toarray())
        return ev[np.argsort(-ev.real)][:k]
    sigma = float(radius)
    kk = min(k, n - 2)
    # a loose tolerance suffices to find growing modes (they are the eigenvalues nearest the shift);
    # a tight one costs hundreds of iterations in the cluster of slow decaying modes
    ev = spla.eigs(sp.csc_matrix(L), k=kk, sigma=sigma, which="LM", return_eigenvectors=False,
                   tol=1e-4, ncv=min(n - 1, 30), v0=np.ones(n))
    return ev[np.argsort(-ev.real)]


def growth_rate(L: sp.spmatrix, free: np.ndarray, radius: float) -> float | None:
    """Largest real part of the eigenvalues of ``L`` on the free particles (None when too large to check).

    Positive values are growing modes of the semi-discrete system: they grow at any time step.
    When there is none the value is a decaying eigenvalue, not necessarily the slowest one.
    """
    idx = np.flatnonzero(free)
    if idx.size == 0 or idx.size > MAX_PARTICLES:
        return None
    Lf = sp.csr_matrix(L, copy=True)[idx][:, idx]  # a copy: indexing may sort the indices in place
    return float(rightmost_eigenvalues(Lf, radius)[0].real)


def dominant_eigenvalue(matvec, n: int, power_steps: int = 100, krylov: int = 8, seed: int = 0) -> complex:
    """Eigenvalue of largest modulus of a linear operator, cheaply: ``power_steps`` power
    iterations from a seeded random vector, then ``krylov`` Arnoldi steps (two-pass classical
    Gram-Schmidt) from the result; the Ritz value of largest modulus.

    Used in place of ARPACK above :data:`fossph.model.ARPACK_MAX` particles, where ARPACK's
    restarts on long vectors cost seconds: the power steps concentrate the start vector on
    the top of the spectrum, so a short Krylov basis (``krylov + 1`` vectors of memory)
    resolves its modulus and phase. On the plate (161^2), a jittered flux/convection square
    (161^2), a graded square with a flux wall (61^2) and the 3D plate (21^3) it matched
    ARPACK's ``tol = 1e-6`` modulus to 1e-4 relative or better (tests/test_assembly.py); it
    approaches from below, which the 0.9 default safety factor of the explicit step covers.
    """
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    v /= np.linalg.norm(v)
    for _ in range(power_steps):
        w = matvec(v)
        nw = np.linalg.norm(w)
        if nw == 0.0:
            return 0j
        v = w / nw
    m = krylov
    V = np.empty((m + 1, n))
    H = np.zeros((m + 1, m))
    V[0] = v
    for k in range(m):
        w = np.array(matvec(V[k]), dtype=float)
        for _ in range(2):  # re-orthogonalised once
            c = V[:k + 1] @ w
            w -= c @ V[:k + 1]
            H[:k + 1, k] += c
        H[k + 1, k] = np.linalg.norm(w)
        if H[k + 1, k] <= 1e-14 * np.abs(H[:k + 2, :k + 1]).max():
            m = k + 1  # invariant subspace found: its Ritz values are eigenvalues
            break
        V[k + 1] = w / H[k + 1, k]
    ev = np.linalg.eigvals(H[:m, :m])
    return complex(ev[np.argmax(np.abs(ev))])
