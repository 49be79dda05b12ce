"""The stable explicit step (:class:`StableStep`, following k(T) during a run) and the run-time
checks of a field: finite and not diverged (:func:`check_field`), and inside the range of the data
where a maximum principle bounds the solution (:class:`DataRange`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import NumericalError, StabilityError


def conductivity_bound(model, lo: float, hi: float) -> np.ndarray:
    """The largest conductivity per axis (dim,) of ``model`` over temperatures in ``[lo, hi]`` ((n, dim),
    per particle, for several materials)."""
    k = model.k
    if k.is_constant:
        c = np.asarray(k.constant, dtype=float)
        return c.copy() if c.ndim == 2 else np.broadcast_to(c, (model.dim,)).astype(float)
    return k.maximum(lo, hi)


class StableStep:
    """The stable limit of an explicit time step, following the conductivity during a run.

    An explicit integrator with stability polynomial ``R`` is stable at ``dt`` when
    ``|R(dt lambda)| <= 1`` for the eigenvalues ``lambda`` of the rate's Jacobian; fossph takes
    ``lam``, the eigenvalue of largest modulus of the linear rate with the conductivity frozen at
    ``k_assumed`` (per axis, the largest k(T) over the temperatures seen so far), and
    ``dt_limit = integrator.stable_dt(lam)`` (``2 / |lam|`` for explicit Euler and a real
    negative ``lam``). The rate is linear in k, so when k(T) grows past ``k_assumed``
    :meth:`follow` scales ``lam`` by the growth. Implicit integrators have ``lam = 0`` and no
    limit (``dt_limit`` inf).
    """

    def __init__(self, integrator, lam: complex, k_assumed: np.ndarray):
        self.integrator = integrator
        self.lam = lam
        self.k_assumed = np.asarray(k_assumed, dtype=float)
        self.dt_limit = math.inf if getattr(integrator, "implicit", False) else integrator.stable_dt(lam)

    @classmethod
    def of(cls, model, integrator, lo: float, hi: float, t: float = 0.0, matvec=None) -> "StableStep":
        """The limit for ``model`` with temperatures in ``[lo, hi]`` at time ``t`` (``matvec``: a
        fast product of the linear rate, passed to ``model.jacobian_radius``; collective on a
        distributed model). Implicit integrators skip the eigenvalue estimate."""
        k = conductivity_bound(model, lo, hi)
        if getattr(integrator, "implicit", False):
            return cls(integrator, complex(0.0, 0.0), k)
        walls = getattr(model, "boundaries", None)
        if walls is not None and walls.nonlinear:  # walls nonlinear in T: their largest slope over the range
            walls.linearise_over(lo, hi)
        return cls(integrator, model.jacobian_radius(k, t, matvec=matvec), k)

    def require(self, dt: float) -> None:
        """Raise :class:`StabilityError` when ``dt`` exceeds the limit (by more than 1e-9 relative)."""
        if dt > self.dt_limit * (1 + 1e-9):
            raise StabilityError(
                f"dt = {dt:.6g} exceeds the stable limit {self.dt_limit:.6g} of the "
                f"'{self.integrator.name}' integrator for this problem (largest Jacobian eigenvalue "
                f"|lambda| = {abs(self.lam):.6g}); use dt <= {self.dt_limit:.6g} or leave dt unset"
            )

    def follow(self, model, lo: float, hi: float) -> bool:
        """Rescale the estimate when k(T) on ``[lo, hi]`` exceeds the value it assumed; True when
        it did (the limit then fell)."""
        k = conductivity_bound(model, lo, hi)
        if not np.any(k > self.k_assumed * (1 + 1e-6)):
            return False
        growth = float(np.max(k / self.k_assumed))
        self.k_assumed = np.maximum(k, self.k_assumed)
        self.lam = self.lam * growth
        self.dt_limit = self.integrator.stable_dt(self.lam)
        return True


class DataRange:
    """The range ``[lo, hi]`` of the initial and boundary data, where the maximum principle bounds
    the solution: without sources and with walls that add no heat of their own (Dirichlet,
    insulated, Robin/convection towards their ambient value) the exact temperature stays in it.
    :meth:`check` refuses a field that leaves it by more than its width (a growing mode)."""

    def __init__(self, model, lo: float, hi: float):
        self.model, self.lo, self.hi = model, lo, hi

    @classmethod
    def of(cls, model, T: np.ndarray, t: float) -> "DataRange | None":
        """The range of ``model``'s data with initial field ``T`` at ``t``; None where no maximum
        principle bounds the solution (a source, or a flux wall that heats or cools)."""
        if model.source is not None or not getattr(model, "bounded_state", True):
            return None
        if model.boundaries.adds_heat(t):
            return None
        lo, hi = model.temperature_range(_temperatures(model, T), t)
        ambient = model.boundaries.ambient_range(t)
        if ambient is not None:
            lo, hi = min(lo, ambient[0]), max(hi, ambient[1])
        return cls(model, lo, hi)

    def check(self, T: np.ndarray, t: float, scale: float, dt: float, dt_limit: float) -> None:
        """Raise :class:`NumericalError` when ``T`` (at ``t``) leaves the range (widened by the
        boundary values at ``t``) by more than its width (at least ``1e-9 scale``).

        Collective on a distributed model: the widening and the field's extremes are reductions
        (``model.temperature_range``, ``model.allreduce``), so every rank decides alike."""
        model = self.model
        # the range so far joined with the values the conditions impose at t (all ranks' walls)
        self.lo, self.hi = model.temperature_range(np.array([self.lo, self.hi]), t)
        lo, hi = self.lo, self.hi
        span = max(hi - lo, 1e-9 * scale)
        T = _temperatures(model, T)  # EFG's state is its MLS coefficients, which may overshoot the field
        tmin, tmax = model.allreduce(float(np.min(T)), "min"), model.allreduce(float(np.max(T)), "max")
        if tmin < lo - span or tmax > hi + span:
            raise NumericalError(
                f"temperature left the range of the initial and boundary data [{lo:.6g}, {hi:.6g}] "
                f"(min {tmin:.6g}, max {tmax:.6g}) at t = {t:.6g}: the run is unstable (dt = "
                f"{dt:.6g} against the limit {dt_limit:.6g}, or growing modes of the "
                f"discretisation: see Simulation.growth_rate())"
            )


def check_field(model, T: np.ndarray, t: float, steps: int, dt: float, dt_limit: float, scale: float) -> None:
    """Raise :class:`NumericalError` when ``T`` (at ``t``, after ``steps`` steps) holds a non-finite
    value (naming the first such particle by its global index ``model.gid``) or exceeds
    ``1e10 scale`` in magnitude. Collective on a distributed model (``model.allreduce``)."""
    finite = np.isfinite(T)
    none = np.iinfo(np.int64).max
    first = int(model.gid[np.flatnonzero(~finite)[0]]) if not finite.all() else none
    first = model.allreduce(first, "min")
    if first < none:
        raise NumericalError(
            f"temperature became non-finite at t = {t:.6g} (step {steps}, particle {first}); "
            f"dt = {dt:.6g}, stable limit estimate {dt_limit:.6g}"
        )
    if model.allreduce(float(np.max(np.abs(T))), "max") > 1e10 * scale:
        raise NumericalError(f"temperature diverged (|T| > {1e10 * scale:.3g}) at t = {t:.6g}")


def _temperatures(model, state: np.ndarray) -> np.ndarray:
    """The particle temperatures of a state (the state itself for a model without the hook;
    collective on a distributed EFG model)."""
    hook = getattr(model, "temperatures", None)
    return state if hook is None else hook(state)

