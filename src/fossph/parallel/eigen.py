"""Distributed eigenvalue of largest modulus: restarted Arnoldi with ``Allreduce`` dot products.

This replaces ARPACK (``scipy.sparse.linalg.eigs(..., which="LM")``) for the explicit stability
limit of a :class:`~fossph.parallel.model.DistributedModel`. Vectors are distributed (each rank
holds its owned entries); every inner product is an ``Allreduce``, orthogonalisation is
classical Gram-Schmidt applied twice (two reductions a step). The small Hessenberg matrix is the
same on all ranks; its eigenvalues and every decision taken from them come from rank 0 (a
broadcast), so all ranks take the same path.

Convergence: the Ritz value theta of largest modulus with relative residual
``|h_{m+1,m} y_m| / |theta| <= tol`` (``tol = 1e-6``, the serial ARPACK tolerance). The returned
modulus is inflated by that residual (``|theta| (1 + resid)``): for a normal operator an
eigenvalue lies within the residual of theta (Bauer-Fike), so the step it gives is not above the
true limit. Explicit restarts use the real and imaginary parts of the Ritz vector.
"""

from __future__ import annotations

import numpy as np

from ..errors import NumericalError
from ..stability import Reductions
from ..stability import dominant_eigenvalue as serial_dominant


def largest_eigenvalue(comm, matvec, v0: np.ndarray, m: int = 40, tol: float = 1e-6,
                       max_restarts: int = 200) -> complex:
    """Eigenvalue of largest modulus of the distributed operator ``matvec`` (collective)."""
    red = RankReductions(comm)
    allsum, norm = red.sum, red.norm

    n_global = comm.allreduce(v0.size)
    m = int(min(m, max(2, n_global - 1)))
    nv = norm(v0)
    if nv == 0:
        raise NumericalError("Arnoldi start vector is zero")
    v = v0 / nv
    theta, resid = 0.0, 0.0
    for _ in range(max_restarts):
        V = np.zeros((m + 1, v.size))
        H = np.zeros((m + 1, m))
        V[0] = v
        k = m
        for j in range(m):
            w = matvec(V[j])
            h = allsum(V[: j + 1] @ w)
            w = w - h @ V[: j + 1]
            h2 = allsum(V[: j + 1] @ w)
            w -= h2 @ V[: j + 1]
            H[: j + 1, j] = h + h2
            beta = norm(w)
            H[j + 1, j] = beta
            scale = comm.bcast(float(np.abs(H[: j + 2, : j + 1]).max()) if comm.rank == 0 else None, root=0)
            if not np.isfinite(beta):
                raise NumericalError("Arnoldi iteration for the stable time step produced NaN")
            if comm.bcast(beta <= 1e-12 * scale if comm.rank == 0 else None, root=0):
                k = j + 1  # invariant subspace: the Ritz values are exact
                break
            V[j + 1] = w / beta
        decision = None
        if comm.rank == 0:
            ev, Y = np.linalg.eig(H[:k, :k])
            i = int(np.argmax(np.abs(ev)))
            y = Y[:, i] / np.linalg.norm(Y[:, i])
            resid = 0.0 if k < m else float(H[k, k - 1] * abs(y[-1])) / max(abs(ev[i]), 1e-300)
            decision = (complex(ev[i]), resid, y)
        theta, resid, y = comm.bcast(decision, root=0)
        if abs(theta) == 0.0 or resid <= tol:
            return theta * (1.0 + resid)
        x = V[:k].T @ y
        v = x.real + x.imag
        v /= norm(v)
    return theta * (1.0 + max(resid, tol))  # not converged: the last residual bounds the error


def serial_start_vector(gid: np.ndarray, n_global: int, seed: int = 0, chunk: int = 1 << 20) -> np.ndarray:
    """``default_rng(seed).standard_normal(n_global)[gid]`` (``gid`` increasing) without the
    global array: the stream is drawn in chunks and only the owned entries kept (O(n_global)
    time, O(chunk) memory)."""
    rng = np.random.default_rng(seed)
    out = np.empty(gid.size)
    lo = 0
    pos = 0
    while lo < n_global and pos < gid.size:
        hi = min(n_global, lo + chunk)
        block = rng.standard_normal(hi - lo)
        end = int(np.searchsorted(gid, hi, side="left"))
        out[pos:end] = block[gid[pos:end] - lo]
        pos, lo = end, hi
    return out


class RankReductions(Reductions):
    """The reductions of :mod:`fossph.stability`'s Krylov estimates over the ranks of ``comm``:
    sums by ``Allreduce``, decisions and eigenvalues taken on rank 0 and broadcast."""

    def __init__(self, comm):
        from .comm import mpi

        self.comm, self.MPI = comm, mpi()

    def sum(self, a):
        a = np.ascontiguousarray(a, dtype=float)
        out = np.empty_like(a)
        self.comm.Allreduce(a, out, op=self.MPI.SUM)
        return out

    def norm(self, v):
        return float(np.sqrt(self.sum(np.array([v @ v]))[0]))

    def agree(self, flag):
        return bool(self.comm.bcast(bool(flag) if self.comm.rank == 0 else None, root=0))

    def eigvals(self, H):
        return self.comm.bcast(np.linalg.eigvals(H) if self.comm.rank == 0 else None, root=0)


def dominant_eigenvalue(comm, matvec, gid: np.ndarray, n_global: int, power_steps: int = 100, krylov: int = 8,
                        seed: int = 0) -> complex:
    """The serial :func:`fossph.stability.dominant_eigenvalue` on distributed vectors (collective):
    the same seeded start vector (the owned entries of the serial one), ``power_steps`` power
    iterations and ``krylov`` Arnoldi steps, dot products by ``Allreduce``; the Ritz values come
    from rank 0. Equals the serial estimate to rounding, so an automatic step does too."""
    start = serial_start_vector(np.asarray(gid, dtype=np.int64), n_global, seed)
    return serial_dominant(matvec, n_global, power_steps, krylov, seed, red=RankReductions(comm), start=start)
