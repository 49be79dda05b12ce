"""Implicit time stepping of ``M da/dt + R(t, a) = 0`` and the steady state, for :class:`EFGProblem`.

The integrators of :mod:`fossph.stepping.implicit` solve ``x - gamma F(x) = rhs`` for a particle rate
``F`` (identity mass); EFG has a consistent mass matrix, so the same three methods are written
here with M, with the variable-step BDF2 coefficients of :class:`fossph.stepping.implicit.BDF2`
(``w = h / h_prev``, ``a2 = (1 + 2w)/(1 + w)``, ``a1 = -(1 + w)``, ``a0 = w^2/(1 + w)``):

* ``backward-euler``: ``M (x - a) + h R(t + h, x) = 0``;
* ``crank-nicolson``: ``M (x - a) + h/2 (R(t, a) + R(t + h, x)) = 0``;
* ``bdf2`` (default, L-stable, first step backward Euler): ``M (a2 x + a1 a + a0 a_prev) + h R(t + h, x) = 0``.

Linear problems (``R = K a - f(t)``) factorise ``c M + h' K`` once per distinct step (SuperLU,
cached); nonlinear ones use Newton's method with the analytic Jacobian of
:meth:`EFGProblem.residual`. Steps: a constant ``dt``, or with ``dt_min`` a geometric ramp from
``dt_min`` to ``dt`` fitted to land on every output time (:meth:`fossph.reference.fem.HeatFEM.step_plan`),
which resolves the start of discontinuous data (the plate) without a small step throughout.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError, NumericalError
from ..stepping.implicit import OMEGA_MAX
from ..stepping.solvers import backtrack, newton


class ShapeFunctions(Protocol):
    """What a result needs of its :class:`~fossph.efg.problem.EFGProblem`: the MLS shape functions."""

    def shape_matrix(self, points: Any) -> sp.csr_matrix: ...

METHODS = ("bdf2", "crank-nicolson", "backward-euler")


@dataclass
class EFGResult:
    """Nodal parameters ``coefficients`` (m, n) at ``times`` (m,); ``temperatures`` (m, n) at the particles."""

    problem: ShapeFunctions
    times: np.ndarray
    coefficients: np.ndarray
    temperatures: np.ndarray
    steps: int
    seconds: float
    info: dict = field(default_factory=dict)

    def index(self, t: float) -> int:
        k = np.flatnonzero(np.isclose(self.times, t, rtol=1e-12, atol=1e-15))
        if k.size == 0:
            raise InputError(f"no EFG output at t = {t!r}; outputs are {self.times.tolist()}")
        return int(k[0])

    def at(self, t: float) -> np.ndarray:
        """The temperature at the particles at output time t (n,)."""
        return self.temperatures[self.index(t)]

    def evaluate(self, points, t: float) -> np.ndarray:
        """The EFG field ``sum_I phi_I(x) a_I`` at ``points`` (m, dim) and output time t."""
        return self.problem.shape_matrix(points) @ self.coefficients[self.index(t)]

    def probe(self, points, t: float | None = None) -> np.ndarray:
        """The field at ``points`` at time t, or at every output time ((m_times, m_points))."""
        S = self.problem.shape_matrix(points)
        if t is None:
            return self.coefficients @ S.T.toarray()
        return S @ self.coefficients[self.index(t)]


def _plan(times: np.ndarray, dt, dt_min: float | None, growth: float) -> list[float]:
    dts = np.broadcast_to(np.asarray(dt, dtype=float), times.shape) if np.ndim(dt) == 0 else np.asarray(dt, float)
    if dts.shape != times.shape or not np.all((dts > 0) & np.isfinite(dts)):
        raise InputError(f"EFG dt must be a positive number or one per output time, got {dt!r}")
    if dt_min is not None:
        from ..reference.fem import HeatFEM

        if np.ndim(dt) != 0:
            raise InputError("EFG: a ramp (dt_min) takes a single largest step dt")
        return HeatFEM.step_plan(times, dt_min, float(dt), growth)
    plan: list[float] = []
    t = 0.0
    for b, dt in zip(times, dts):
        if b <= t:
            raise InputError(f"EFG output times must be increasing and positive, got {times.tolist()}")
        steps = max(1, int(math.ceil((b - t) / dt * (1 - 1e-9))))
        plan += [(b - t) / steps] * steps
        t = b
    return plan


def integrate(problem, initial, times: Sequence[float], dt, method: str = "bdf2",
              dt_min: float | None = None, growth: float = 1.15, newton_tol: float = 1e-10,
              max_newton: int = 25) -> EFGResult:
    """Integrate from ``initial`` through the output ``times`` with steps of at most ``dt``.

    Without ``dt_min`` each output interval is split into equal steps of at most ``dt`` (a number,
    or one largest step per output interval: small steps early, large ones near steady state).
    ``method``: one of :data:`METHODS`.
    """
    if method not in METHODS:
        raise InputError(f"EFG time method must be one of {', '.join(METHODS)}, got {method!r}")
    out_times = np.asarray(list(times), dtype=float)
    plan = _plan(out_times, dt, dt_min, growth)
    P = problem
    a = P.project(initial)
    S = P.shape_matrix(P.nodes)
    out, k = [], 0
    prev, h_prev, t = None, 0.0, 0.0
    cache: dict = {}
    info = {"method": method, "newton_iterations": 0, "factorisations": 0, "factor_seconds": 0.0,
            "linear": P.linear, "basis": P.basis, "support": P.support, "order": P.order,
            "quadrature_points": P.quadrature_points, "nnz_K": int(P.M.nnz), "dt_max": float(np.max(dt))}
    r_old = None
    t0 = time.perf_counter()
    for h in plan:
        if method == "bdf2" and prev is not None and h <= OMEGA_MAX * h_prev:
            w = h / h_prev
            c2, c1, c0 = (1 + 2 * w) / (1 + w), -(1 + w), w * w / (1 + w)
            hist = -(c1 * a + c0 * prev)
            theta = 1.0
        elif method == "crank-nicolson":
            c2, hist, theta = 1.0, a, 0.5
        else:
            c2, hist, theta = 1.0, a, 1.0
        if P.linear:
            key = (round(c2, 12), float(f"{theta * h:.11e}"))
            if key not in cache:
                ts = time.perf_counter()
                cache[key] = spla.splu(sp.csc_matrix(c2 * P.M + theta * h * P.K), permc_spec="MMD_AT_PLUS_A")
                info["factorisations"] += 1
                info["factor_seconds"] += time.perf_counter() - ts
            rhs = P.M @ hist + theta * h * P.load(t + h)
            if theta < 1.0:
                rhs += (1 - theta) * h * (P.load(t) - P.K @ a)
            a_new = cache[key].solve(rhs)
        else:
            extra = None
            if theta < 1.0:
                r_old = P.residual(t, a, jacobian=False)[0] if r_old is None else r_old
                extra = (1 - theta) * h * r_old
            a_new, its = _newton(P, a, c2, hist, theta * h, t + h, extra, newton_tol, max_newton)
            info["newton_iterations"] += its
            info["factorisations"] += its
            r_old = None
        if not np.all(np.isfinite(a_new)):
            raise NumericalError(f"EFG: the solution became non-finite at t = {t + h:.6g}")
        prev, h_prev, a = a, h, a_new
        t += h
        while k < out_times.size and abs(t - out_times[k]) <= 1e-9 * max(1.0, out_times[k]):
            out.append(a.copy())
            k += 1
    seconds = time.perf_counter() - t0
    coef = np.array(out)
    return EFGResult(P, out_times, coef, coef @ S.T.toarray() if P.n <= 4000 else np.array([S @ c for c in coef]),
                     len(plan), seconds, info)


def _newton(P, a, c2, hist, gh, t_new, extra, tol, maxit):
    """Solve ``M (c2 x - hist) + gh R(t_new, x) [+ extra] = 0`` by Newton's method."""
    def system(x):
        r, J = P.residual(t_new, x)
        F = P.M @ (c2 * x - hist) + gh * r
        return (F if extra is None else F + extra), c2 * P.M + gh * J

    return newton(system, a.copy(), tol, maxit, t_new, "EFG Newton")


def steady_state(problem, t: float = 0.0, guess=None, tol: float = 1e-10, max_iter: int = 50) -> np.ndarray:
    """Nodal parameters of the steady field ``R(t, a) = 0`` (Newton with backtracking for k(T))."""
    P = problem
    if P.boundaries.dirichlet.size == 0 and not any(np.any(b != 0) for b in P.wall_coefficients(t)[1:]):
        raise InputError("EFG steady state: the steady problem is singular (no Dirichlet, Robin or convective "
                         "wall fixes the temperature level)")
    if P.linear:
        try:
            return spla.splu(sp.csc_matrix(P.K), permc_spec="MMD_AT_PLUS_A").solve(P.load(t))
        except RuntimeError:
            raise InputError("EFG steady state: singular stiffness (no Dirichlet, Robin or convective wall "
                             "fixes the temperature level)") from None
    lo, hi = P.boundaries.value_range(t) or (0.0, 0.0)
    x = P.project(0.5 * (lo + hi) if guess is None else guess)
    r, J = P.residual(t, x)
    rn = float(np.linalg.norm(r))
    for _ in range(max_iter):
        dx = spla.splu(sp.csc_matrix(J), permc_spec="MMD_AT_PLUS_A").solve(-r)
        x, lam = backtrack(x, dx, lambda xn: np.linalg.norm(P.residual(t, xn, jacobian=False)[0]), rn)
        r, J = P.residual(t, x)
        rn = float(np.linalg.norm(r))
        if np.max(np.abs(lam * dx)) <= tol * max(1.0, float(np.max(np.abs(x)))):
            return x
    raise NumericalError(f"EFG steady state: Newton did not converge in {max_iter} iterations (residual {rn:.3g})")
