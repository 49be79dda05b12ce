"""Spectral checks of an assembled linear rate ``dT/dt = L T + c``.

A heat-conduction discretisation must not have growing modes: every eigenvalue of
``L`` restricted to the free (non-Dirichlet) particles should have a non-positive
real part. The two-pass first-derivative schemes lose this on strongly irregular
particle sets (graded lattices with large spacing ratios, strong jitter), so fossph
looks for the rightmost eigenvalues before a run.

Methods: on lattices (operators that are mostly stencil sweeps, cheap to apply), implicitly
restarted Arnoldi on ``L`` for the eigenvalues of largest real part
(:func:`rightmost_by_products`); otherwise, or when that does not converge, shift-invert
Arnoldi about ``sigma`` = the Gershgorin radius (:func:`rightmost_eigenvalues`): every
stable eigenvalue lies at distance ``>= sigma`` from the shift, while an unstable one with
``|lambda - sigma| < sigma`` lies closer, so the eigenvalues nearest the shift are the
unstable ones whenever there are any. Both start from a seeded random vector.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: problems above this many free particles skip the check (one sparse LU of L)
MAX_PARTICLES = 200_000


def rightmost_eigenvalues(L: sp.spmatrix, radius: float, k: int = 2) -> np.ndarray:
    """Eigenvalues of ``L`` nearest the shift ``sigma = radius`` (complex, sorted by real part, descending).

    Shift-invert with a sparse LU (minimum-degree ordering on ``A + A^T``: 2x faster than
    COLAMD on these stencils, same eigenvalues) and a seeded random start vector (a symmetric
    one, e.g. all ones, is blind to the antisymmetric modes of a symmetric lattice: it missed
    the plate's odd-even mode at 81^2).
    """
    n = L.shape[0]
    if n <= 300:
        ev = np.linalg.eigvals(L.toarray())
        return ev[np.argsort(-ev.real)][:k]
    sigma = float(radius)
    kk = min(k, n - 2)
    # a loose tolerance suffices to find growing modes (they are the eigenvalues nearest the shift);
    # a tight one costs hundreds of iterations in the cluster of slow decaying modes
    lu = spla.splu(sp.csc_matrix(L - sigma * sp.identity(n, format="csc")), permc_spec="MMD_AT_PLUS_A")
    op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    ev = spla.eigs(L, k=kk, sigma=sigma, OPinv=op, which="LM", return_eigenvectors=False,
                   tol=1e-4, ncv=min(n - 1, 30), v0=np.random.default_rng(0).standard_normal(n))
    return ev[np.argsort(-ev.real)]


def growth_rate(L: sp.spmatrix, free: np.ndarray, radius: float, stepper=None) -> float | None:
    """Largest real part of the eigenvalues of ``L`` on the free particles (None when too large to check).

    Positive values are growing modes of the semi-discrete system: they grow at any time step.
    When there is none the value is a decaying eigenvalue, not necessarily the slowest one.
    ``stepper`` (a compiled :class:`fossph.fast.LinearStepper` of the same ``L``) whose rows are
    mostly stencil rows (lattices) lets :func:`rightmost_by_products` find them with cheap products
    instead of a sparse LU; it falls back to the LU when it does not converge.
    """
    idx = np.flatnonzero(free)
    if idx.size == 0 or idx.size > MAX_PARTICLES:
        return None
    if stepper is not None and idx.size > 300 and _mostly_stencils(stepper):
        try:
            return float(rightmost_by_products(stepper, idx)[0].real)
        except (TooManyProducts, spla.ArpackNoConvergence):
            pass
    Lf = sp.csr_matrix(L, copy=True)[idx][:, idx]  # a copy: indexing may sort the indices in place
    return float(rightmost_eigenvalues(Lf, radius)[0].real)


def _mostly_stencils(stepper) -> bool:
    """Whether most rows of a compiled stepper are stencil rows (cheap products: lattices)."""
    split = getattr(stepper, "split", None)
    return split is not None and split.stencil_rows >= 0.5 * stepper.rows.size


class TooManyProducts(RuntimeError):
    """:func:`rightmost_by_products` gave up (the caller falls back to shift-invert with an LU)."""


#: products allowed to :func:`rightmost_by_products` (the 81^2 plate needs ~600)
MAX_PRODUCTS = 20_000


def rightmost_by_products(stepper, idx: np.ndarray, k: int = 2, max_products: int = MAX_PRODUCTS) -> np.ndarray:
    """The ``k`` eigenvalues of largest real part of ``L`` on the particles ``idx`` by implicitly
    restarted Arnoldi on ``L`` itself (ARPACK ``which="LR"``), with the compiled stepper's products.

    No factorisation: on lattices, where the products are stencil sweeps, this is 4x faster
    than shift-invert with a sparse LU of the wide two-pass stencil at 81^2 (0.17 against 0.74 s)
    and the LU's fill would not fit at 2e5 particles. ``tol = 1e-3`` of the Ritz value (the
    rightmost eigenvalues are small against the spectral radius; 1e-3 resolved the plate's
    odd-even mode -1.3871 against -1.3872 from shift-invert). Raises :class:`TooManyProducts`
    after ``max_products`` products.
    """
    n = stepper.n
    full = np.zeros(n)
    count = [0]

    def matvec(v):
        count[0] += 1
        if count[0] > max_products:
            raise TooManyProducts(f"more than {max_products} products")
        full[idx] = np.ravel(v)
        return stepper.matvec(full)[idx]

    m = idx.size
    op = spla.LinearOperator((m, m), matvec=matvec, dtype=float)
    ev = spla.eigs(op, k=min(k, m - 2), which="LR", tol=1e-3, ncv=min(m - 1, 30),
                   v0=np.random.default_rng(0).standard_normal(m), maxiter=10 * max_products,
                   return_eigenvectors=False)
    return ev[np.argsort(-ev.real)]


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
