"""Finite-element reference solutions (scikit-fem) for the paper's cases, where the paper used FEM.

``pip install 'fossph[validate]'`` (scikit-fem). Lagrange P1 or P2 elements on a uniform
mesh of the unit interval or square, Dirichlet walls (any others are insulated: the natural
condition), conductivity constant or ``k(T)`` with its derivative. Time integration:

* ``"bdf2"`` (default) -- variable-step BDF2 (first step backward Euler), L-stable, so the
  discontinuous initial data of the paper's cases (interior 0 or -1, walls at other values)
  leave no oscillation. Step sizes grow geometrically from ``dt_min`` to ``dt_max`` and are
  fitted to land exactly on every output time (consecutive step ratio <= 1.6 < 1 + sqrt 2);
* ``"cn"`` -- Crank-Nicolson with constant step, one LU factorisation (Table 3 timings).

Linear problems factor ``a0 M + dt K`` once per distinct step (scipy ``splu``); nonlinear k(T)
is solved by Newton's method at every step (``k'(T)`` enters the Jacobian). This module only
assembles and time-steps scikit-fem forms: the finite-element machinery is scikit-fem's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import FossphError, InputError, NumericalError

AXES = "xyz"


def _skfem():
    try:
        import skfem
    except ImportError:
        raise FossphError("the FEM reference needs scikit-fem: pip install 'fossph[validate]'") from None
    return skfem


@dataclass
class FEMResult:
    """Nodal solutions ``values`` (m, ndofs) at ``times`` (m,); ``evaluate`` samples them at points."""

    problem: "HeatFEM"
    times: np.ndarray
    values: np.ndarray
    steps: int
    seconds: float
    info: dict = field(default_factory=dict)

    def at(self, t: float) -> np.ndarray:
        k = np.flatnonzero(np.isclose(self.times, t, rtol=1e-12, atol=1e-15))
        if k.size == 0:
            raise InputError(f"no FEM output at t = {t!r}; outputs are {self.times.tolist()}")
        return self.values[k[0]]

    def evaluate(self, points, t: float) -> np.ndarray:
        """The finite-element field at ``points`` (m, dim) and output time t -> (m,)."""
        return self.problem.evaluate(self.at(t), points)


class HeatFEM:
    """``c dT/dt = div(k(T) grad T)`` on [0, 1]^dim (dim 1 or 2) with scikit-fem.

    Parameters
    ----------
    dim : 1 or 2.
    elements : elements per axis (the mesh has ``elements + 1`` vertices per axis).
    dirichlet : wall name (``xmin`` ... ``ymax``) -> temperature; other walls are insulated.
        Where Dirichlet walls meet, a node takes the mean of their values.
    k : a number, or a callable ``k(T)`` (vectorised) with ``dk`` its derivative.
    capacity : ``rho c_p`` (a number).
    order : 1 (P1) or 2 (P2) Lagrange elements.
    """

    def __init__(self, dim: int, elements: int, dirichlet: dict[str, float], k: float | Callable = 1.0,
                 dk: Callable | None = None, capacity: float = 1.0, order: int = 2):
        skfem = _skfem()
        if dim not in (1, 2):
            raise InputError(f"the FEM reference supports dim 1 or 2, got {dim}")
        if order not in (1, 2):
            raise InputError(f"FEM order must be 1 or 2, got {order}")
        if int(elements) != elements or elements < 1:
            raise InputError(f"elements per axis must be a positive integer, got {elements!r}")
        self.dim, self.order, self.elements = dim, order, int(elements)
        c = np.linspace(0.0, 1.0, self.elements + 1)
        if dim == 1:
            mesh = skfem.MeshLine(c)
            elem = skfem.ElementLineP1() if order == 1 else skfem.ElementLineP2()
        else:
            mesh = skfem.MeshTri.init_tensor(c, c)
            elem = skfem.ElementTriP1() if order == 1 else skfem.ElementTriP2()
        self.mesh = mesh
        self.basis = skfem.Basis(mesh, elem)
        self.capacity = float(capacity)
        self.nonlinear = callable(k)
        if self.nonlinear and dk is None:
            raise InputError("a conductivity function k(T) needs its derivative dk(T) for Newton's method")
        self.k, self.dk = k, dk
        self._set_dirichlet(dirichlet)
        from skfem.helpers import dot, grad

        @skfem.BilinearForm
        def mass(u, v, w):
            return u * v

        @skfem.BilinearForm
        def stiffness(u, v, w):
            return dot(grad(u), grad(v))

        self.M = self.capacity * skfem.asm(mass, self.basis).tocsr()
        self.K = None if callable(k) else float(k) * skfem.asm(stiffness, self.basis).tocsr()
        if self.nonlinear:
            kf, dkf = self.k, self.dk

            @skfem.LinearForm
            def flux_form(v, w):
                return kf(np.asarray(w.u)) * dot(grad(w.u), grad(v))

            @skfem.BilinearForm
            def jac_form(du, v, w):
                u = np.asarray(w.u)
                return kf(u) * dot(grad(du), grad(v)) + dkf(u) * du * dot(grad(w.u), grad(v))

            self._flux_form, self._jac_form = flux_form, jac_form

    @property
    def ndofs(self) -> int:
        return self.basis.N

    def _set_dirichlet(self, dirichlet):
        x = self.basis.doflocs
        tol = 1e-12
        total = np.zeros(self.basis.N)
        count = np.zeros(self.basis.N)
        names = [f"{AXES[a]}{s}" for a in range(self.dim) for s in ("min", "max")]
        for name, value in dirichlet.items():
            if name not in names:
                raise InputError(f"unknown wall {name!r}; walls are {', '.join(names)}")
            a = AXES.index(name[0])
            on = np.abs(x[a] - (0.0 if name.endswith("min") else 1.0)) < tol
            total[on] += float(value)
            count[on] += 1
        self.D = np.flatnonzero(count > 0)
        self.free = np.setdiff1d(np.arange(self.basis.N), self.D)
        self.wall_values = total[self.D] / count[self.D]

    def initial(self, value: float) -> np.ndarray:
        """Nodal initial field: ``value`` inside, the Dirichlet values on the walls."""
        u = np.full(self.basis.N, float(value))
        u[self.D] = self.wall_values
        return u

    def evaluate(self, u: np.ndarray, points) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        return self.basis.probes(pts.T) @ u

    # -- time stepping ------------------------------------------------------------------
    @staticmethod
    def step_plan(times: Sequence[float] | np.ndarray, dt_min: float, dt_max: float, growth: float = 1.15) -> list[float]:
        """Step sizes from t = 0 growing by ``growth`` from ``dt_min`` to ``dt_max``, fitted to hit every time."""
        plan: list[float] = []
        t, s = 0.0, dt_min / growth
        for b in times:
            span = b - t
            if span <= 0:
                raise InputError(f"FEM output times must be increasing and positive, got {list(times)}")
            steps, total = [], 0.0
            while True:  # the geometric sequence whose sum is closest (in ratio) to the span
                s = min(s * growth, dt_max)
                steps.append(s)
                total += s
                if total >= span:
                    break
            if len(steps) > 1 and span / (total - steps[-1]) < total / span:
                total -= steps.pop()
                s = steps[-1]
            scale = span / total
            plan.extend(st * scale for st in steps)
            s = steps[-1] * scale
            t = b
        return plan

    def run(self, initial: float, times: Sequence[float], dt_max: float, dt_min: float | None = None,
            method: str = "bdf2", growth: float = 1.15, newton_tol: float = 1e-10) -> FEMResult:
        """Integrate from ``initial`` through the output ``times``; returns :class:`FEMResult`."""
        out_times = np.asarray(list(times), dtype=float)
        if method == "cn":
            counts = out_times / dt_max
            if np.any(np.abs(counts - np.round(counts)) > 1e-6) or np.any(np.round(counts) < 1):
                raise InputError("with method='cn' the output times must be multiples of dt_max")
            plan = [dt_max] * int(round(counts[-1]))
        elif method == "bdf2":
            plan = self.step_plan(out_times, dt_min if dt_min is not None else dt_max * 1e-4, dt_max, growth)
        else:
            raise InputError(f"FEM time method must be 'bdf2' or 'cn', got {method!r}")
        u = self.initial(initial)
        prev, prev_dt = None, 0.0  # the previous field and step (BDF2)
        t = 0.0
        out, k = [], 0
        cache: dict = {}
        newton_its = 0
        self._factor_seconds = 0.0
        t0 = time.perf_counter()
        for dt in plan:
            if method == "cn":
                u_new = self._cn_step(u, dt, cache)
            else:
                if prev is None:
                    a0, rhs_hist = 1.0, u
                else:
                    w = dt / prev_dt
                    a0 = (1 + 2 * w) / (1 + w)
                    rhs_hist = (1 + w) * u - w * w / (1 + w) * prev
                if self.nonlinear:
                    u_new, its = self._newton(u, a0, rhs_hist, dt, newton_tol)
                    newton_its += its
                else:
                    u_new = self._linear_step(a0, rhs_hist, dt, cache)
            prev, prev_dt, u = u, dt, u_new
            t += dt
            while k < out_times.size and abs(t - out_times[k]) <= 1e-9 * max(1.0, out_times[k]):
                out.append(u.copy())
                k += 1
        if not np.all(np.isfinite(u)):
            raise NumericalError("the FEM solution became non-finite")
        seconds = time.perf_counter() - t0
        return FEMResult(self, out_times, np.array(out), len(plan), seconds,
                         {"method": method, "order": self.order, "elements": self.elements,
                          "ndofs": int(self.ndofs), "newton_iterations": newton_its,
                          "factorisations": len(cache), "factor_seconds": self._factor_seconds,
                          "dt_max": dt_max})

    def _factor(self, A: sp.csr_matrix):
        t0 = time.perf_counter()
        lu = spla.splu(A[self.free][:, self.free].tocsc())
        self._factor_seconds += time.perf_counter() - t0
        return lu

    def _linear_step(self, a0, hist, dt, cache):
        key = (round(a0, 12), round(dt, 15))
        if key not in cache:
            A = (a0 * self.M + dt * self.K).tocsr()
            cache[key] = (self._factor(A), A[:, self.D] @ self.wall_values)
        lu, lift = cache[key]
        u = np.empty_like(hist)
        u[self.D] = self.wall_values
        rhs = self.M @ hist - lift
        u[self.free] = lu.solve(rhs[self.free])
        return u

    def _cn_step(self, u, dt, cache):
        key = ("cn", round(dt, 15))
        if key not in cache:
            A = self.M + 0.5 * dt * self.K
            cache[key] = (self._factor(A), (self.M - 0.5 * dt * self.K).tocsr(), A[:, self.D] @ self.wall_values)
        lu, B, lift = cache[key]
        rhs = B @ u - lift
        out = np.empty_like(u)
        out[self.D] = self.wall_values
        out[self.free] = lu.solve(rhs[self.free])
        return out

    def _newton(self, u, a0, hist, dt, tol, maxit: int = 30):
        skfem = _skfem()
        x = u.copy()
        x[self.D] = self.wall_values
        free = self.free
        scale = None
        for it in range(1, maxit + 1):
            field_u = self.basis.interpolate(x)
            r = self.M @ (a0 * x - hist) + dt * skfem.asm(self._flux_form, self.basis, u=field_u)
            J = a0 * self.M + dt * skfem.asm(self._jac_form, self.basis, u=field_u)
            dx = spla.spsolve(J[free][:, free].tocsc(), -r[free])
            x[free] += dx
            size = float(np.max(np.abs(dx)))
            scale = max(1.0, float(np.max(np.abs(x))))
            if size <= tol * scale:
                return x, it
        raise NumericalError(f"Newton's method did not converge in {maxit} iterations (last update {size:.3g})")
