"""Explicit one-step integrators for ``dT/dt = F(t, T)`` with Dirichlet constraints.

Implicit ones (backward Euler, Crank-Nicolson, BDF2) live in :mod:`fossph.stepping.implicit`.

Each integrator advances one step and knows its stability polynomial ``R(z)``,
from which :meth:`Integrator.stable_dt` gives the largest stable step for an
eigenvalue of the rate's Jacobian. Dirichlet values are imposed at every stage
through ``model.constrain`` (boundary logic stays in the model).
"""

from __future__ import annotations

from .base import Integrator


class ForwardEuler(Integrator):
    """``T^{n+1} = T^n + dt F(t^n, T^n)``; first order, stable for ``dt |lam| <= 2`` on the negative axis."""

    name = "euler"
    order = 1
    stability_poly = (1.0, 1.0)
    real_limit = 2.0

    def step(self, model, t, T, dt):
        out = T + dt * model.rate(t, T)
        model.constrain(t + dt, out)
        return out


class PredictorCorrector(Integrator):
    """The paper's second-order predictor-corrector (Liu & Liu 2003, sec. 4.3; Monaghan 1989).

    predictor ``T* = T^n + dt/2 F(t^n, T^n)``; corrector ``T** = T^n + dt/2 F(t^n + dt/2, T*)``;
    final ``T^{n+1} = 2 T** - T^n = T^n + dt F(t^n + dt/2, T*)`` -- the explicit midpoint rule.
    ``R(z) = 1 + z + z^2/2``, stable for ``dt |lam| <= 2`` on the negative real axis.
    """

    name = "pc"
    order = 2
    stability_poly = (1.0, 1.0, 0.5)
    real_limit = 2.0

    def step(self, model, t, T, dt):
        half = T + 0.5 * dt * model.rate(t, T)
        model.constrain(t + 0.5 * dt, half)
        out = T + dt * model.rate(t + 0.5 * dt, half)
        model.constrain(t + dt, out)
        return out


class RungeKutta4(Integrator):
    """Classical fourth-order Runge-Kutta; stable for ``dt |lam| <= 2.7853`` on the negative axis."""

    name = "rk4"
    order = 4
    stability_poly = (1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0)
    real_limit = 2.785293563405282

    def step(self, model, t, T, dt):
        def stage(base, k, c):
            y = base + c * dt * k
            model.constrain(t + c * dt, y)
            return y

        k1 = model.rate(t, T)
        k2 = model.rate(t + 0.5 * dt, stage(T, k1, 0.5))
        k3 = model.rate(t + 0.5 * dt, stage(T, k2, 0.5))
        k4 = model.rate(t + dt, stage(T, k3, 1.0))
        out = T + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        model.constrain(t + dt, out)
        return out


EXPLICIT: dict[str, type[Integrator]] = {c.name: c for c in (PredictorCorrector, ForwardEuler, RungeKutta4)}
