"""Linear solvers of the implicit steps: ``(I - gamma A) x = b`` with one cached solver per gamma.

See :mod:`fossph.stepping.implicit` for the choice between them (Chebyshev iteration on the
compiled operator, sparse LU, GMRES with algebraic multigrid or incomplete LU).
"""

from __future__ import annotations

import importlib.util
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError, NumericalError

SOLVERS = ("auto", "direct", "chebyshev", "amg", "ilu")
#: "auto" uses Chebyshev iteration (compiled kernels) while the condition bound of I - gamma L is below this
CHEBYSHEV_KAPPA = 2500.0
#: the spectral radius estimate is widened by this factor for the Chebyshev interval
SPECTRUM_MARGIN = 1.05
#: "auto" switches from a direct factorisation to an iterative solver above this many unknowns
DIRECT_LIMIT = 150_000
#: up to this many unknowns ``M - gamma A`` is formed on a precomputed common pattern
PATTERN_LIMIT = 20_000
#: relative residual of the iterative solvers
ITERATIVE_RTOL = 1e-11


def round_gamma(gamma: float) -> float:
    """gamma to 12 significant digits: one factorisation for steps equal up to rounding."""
    return float(f"{gamma:.11e}")


class ShiftedSolver:
    """Solves ``(I - gamma A) x = b`` (``(M - gamma A) x = b`` with a ``mass`` matrix M) for a
    sparse square ``A``, caching one solver per gamma.

    ``method``: ``"direct"`` (SuperLU, minimum-degree ordering on A + A^T), ``"amg"``
    (GMRES preconditioned by pyamg smoothed aggregation), ``"ilu"`` (GMRES with an
    incomplete LU), or ``"auto"`` (direct up to :data:`DIRECT_LIMIT` unknowns, then amg when
    pyamg is installed, else ilu).
    """

    def __init__(self, A: sp.spmatrix, method: str = "auto", cache: int = 6, mass: sp.spmatrix | None = None):
        if method not in SOLVERS:
            raise InputError(f"solver: unknown solver {method!r}; choose one of {', '.join(SOLVERS)}")
        self.A = sp.csr_matrix(A)
        self.n = self.A.shape[0]
        self.mass = None if mass is None else sp.csr_matrix(mass)
        if method == "chebyshev":
            method = "auto"  # the fallback when a Chebyshev solve is not possible
        if method == "auto":
            if self.n <= DIRECT_LIMIT:
                method = "direct"
            else:
                method = "amg" if have_pyamg() else "ilu"
        if method == "amg" and not have_pyamg():
            raise InputError("solver 'amg' needs pyamg: pip install 'fossph[amg]'")
        self.method = method
        self._pattern: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._cache: OrderedDict = OrderedDict()
        self._size = cache
        self.factorisations = 0
        self.iterations = 0

    def matrix(self, gamma: float) -> sp.csr_matrix:
        M = sp.identity(self.n, format="csr") if self.mass is None else self.mass
        if self.n > PATTERN_LIMIT:
            return sp.csr_matrix(M - gamma * self.A)
        # small problems: M and A on one sparsity pattern, so that ``M - gamma A`` is one vector
        # operation per gamma (scipy's sparse sum costs more than the factorisation there)
        if self._pattern is None:
            self._pattern = _common_pattern(M, self.A)
        indptr, indices, m, a = self._pattern
        return sp.csr_matrix((m - gamma * a, indices, indptr), shape=(self.n, self.n))

    def _solver(self, gamma: float):
        s = self._cache.get(gamma)
        if s is not None:
            self._cache.move_to_end(gamma)
            return s
        M = self.matrix(gamma)
        if self.method == "direct":
            s = spla.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A")
        elif self.method == "amg":
            import pyamg

            ml = pyamg.smoothed_aggregation_solver(M, symmetry="nonsymmetric", max_coarse=500)
            s = (M, ml.aspreconditioner(cycle="V"))
        else:
            ilu = spla.spilu(M.tocsc(), drop_tol=1e-5, fill_factor=8)
            s = (M, spla.LinearOperator(M.shape, matvec=ilu.solve, dtype=float))
        self.factorisations += 1
        self._cache[gamma] = s
        if len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return s

    def solve(self, gamma: float, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        s = self._solver(gamma)
        if self.method == "direct":
            return s.solve(b)
        M, P = s
        count = [0]

        def cb(_):
            count[0] += 1

        x, info = spla.gmres(M, b, x0=x0, rtol=ITERATIVE_RTOL, atol=0.0, M=P, restart=40, maxiter=50,
                             callback=cb, callback_type="pr_norm")
        self.iterations += count[0]
        if info != 0:
            raise NumericalError(f"iterative solver ({self.method}) did not converge (gamma = {gamma:.6g})")
        return x


def _common_pattern(M: sp.spmatrix, A: sp.spmatrix) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(indptr, indices, m, a)``: the union sparsity pattern of two (n, n) matrices (sorted CSR)
    with each one's values on it (zeros where it has no entry)."""
    M, A = sp.coo_matrix(M), sp.coo_matrix(A)
    n = M.shape[0]
    km = M.row.astype(np.int64) * n + M.col
    ka = A.row.astype(np.int64) * n + A.col
    keys = np.union1d(km, ka)
    m = np.zeros(keys.size)
    a = np.zeros(keys.size)
    np.add.at(m, np.searchsorted(keys, km), M.data)
    np.add.at(a, np.searchsorted(keys, ka), A.data)
    rows = keys // n
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    idx_dtype = np.int32 if keys.size < 2**31 and n < 2**31 else np.int64
    return indptr.astype(idx_dtype), (keys % n).astype(idx_dtype), m, a


def have_pyamg() -> bool:
    return importlib.util.find_spec("pyamg") is not None


def newton(system, x: np.ndarray, tol: float, maxit: int, t: float, what: str = "Newton") -> tuple[np.ndarray, int]:
    """Full Newton for ``F(x) = 0`` from ``x`` (updated in place): ``system(x) -> (F, J)`` with the
    Jacobian ``J`` sparse, factorised (SuperLU, minimum degree on ``J + J^T``) at every iteration;
    stops when the update is below ``tol`` relative to ``max(1, max |x|)``. Returns (x, iterations).
    ``what`` and ``t`` name the solve in the errors. The implicit steps of the particle models and
    of EFG both use it."""
    scale = max(1.0, float(np.max(np.abs(x))) if x.size else 1.0)
    for it in range(1, maxit + 1):
        F, J = system(x)
        try:
            dx = spla.splu(sp.csc_matrix(J), permc_spec="MMD_AT_PLUS_A").solve(-F)
        except RuntimeError as err:
            raise NumericalError(f"{what}: singular Jacobian at t = {t:.6g} ({err})") from None
        x += dx
        if not np.all(np.isfinite(x)):
            raise NumericalError(f"{what} iteration diverged at t = {t:.6g}")
        if np.max(np.abs(dx)) <= tol * scale:
            return x, it
    raise NumericalError(f"{what} did not converge in {maxit} iterations at t = {t:.6g} "
                         f"(last update {np.max(np.abs(dx)):.3g}); use a smaller step")


def backtrack(x: np.ndarray, dx: np.ndarray, residual_norm, rn: float, floor: float = 1e-4) -> tuple[np.ndarray, float]:
    """A damped Newton update: ``x + lam dx`` with the first ``lam = 1, 1/2, 1/4, ...`` that lowers the
    residual norm below ``rn`` (or ``lam`` below ``floor``); a residual that cannot be evaluated
    (:class:`NumericalError`) counts as infinite. Returns ``(x_new, lam)``."""
    lam = 1.0
    while True:
        xn = x + lam * dx
        try:
            rn_new = float(residual_norm(xn))
        except NumericalError:
            rn_new = float("inf")
        if rn_new < rn or lam < floor:
            return xn, lam
        lam *= 0.5
