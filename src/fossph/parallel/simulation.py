"""The time loop on a :class:`~fossph.parallel.model.DistributedModel`: :class:`ParallelSimulation`.

A subclass of :class:`fossph.runner.Simulation` that replaces none of its steps: the loop, exact
output times, segment bookkeeping, restartable state and the checks of the field are the serial
ones; the state vector is each rank's owned temperatures. What changes is collective and comes
from the model: the stable step from the distributed eigenvalue (every rank gets the same number),
the stepper of linear problems from its per-rank compiled operator
(:meth:`DistributedModel.linear_stepper`, agreed over the ranks), and the finiteness / divergence /
data-range / k(T) checks of :meth:`Simulation.check_state` are global reductions
(``allreduce``, ``temperature_range``, ``gid``), taken with the deferred failures of the rate
evaluations (``raise_failures``) at the same sync points, so all ranks raise together.

Implicit integrators (backward Euler, Crank-Nicolson, BDF2, SDIRK4; fixed or adaptive steps) are
the serial ones, given the distributed restricted problem of :mod:`fossph.parallel.implicit`
(PETSc Krylov solves of the distributed ``I - gamma L_ff``) and, for adaptive steps, the
controller with global error norms (:class:`~fossph.parallel.implicit.ParallelAdaptiveSteps`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from ..errors import InputError
from ..runner import Result, Simulation
from ..stepping import get_integrator
from .implicit import KSP_MAXIT, KSP_RTOL, DistributedImplicitProblem, ParallelAdaptiveSteps, implicit_problem
from .model import DistributedModel
from .output import ParallelProbes


class ParallelSimulation(Simulation):
    """Advance a :class:`DistributedModel` (every rank constructs it with the same arguments).

    Parameters as :class:`fossph.runner.Simulation`. Implicit integrators solve with PETSc or the
    distributed Chebyshev iteration: ``solver`` is ``"auto"`` (Chebyshev for linear problems where
    the serial ``"auto"`` takes it, else GMRES + PCGAMG), ``"chebyshev"``, ``"amg"`` / ``"petsc"``
    (GMRES + PCGAMG) or ``"ilu"`` (GMRES + block Jacobi ILU); ``solver_rtol`` and ``solver_maxit``
    are the solves' relative residual and the Krylov iteration limit. Explicit steps of the
    fourth-order scheme solve with its mass operator at every rate (PETSc GMRES + block Jacobi).
    """

    model: DistributedModel

    def __init__(self, model: DistributedModel, initial=0.0, dt: float | None = None, integrator="pc",
                 safety: float = 0.9, t0: float = 0.0, check_every: int = 100, adaptive: bool | None = None,
                 rtol: float = 1e-4, atol: float | None = None, solver: str = "auto",
                 solver_rtol: float = KSP_RTOL, solver_maxit: int = KSP_MAXIT):
        if not isinstance(model, DistributedModel):
            raise InputError("ParallelSimulation needs a fossph.parallel.DistributedModel")
        integ = get_integrator(integrator)
        why = getattr(integ, "serial_only", None)
        if why is not None:
            raise InputError(f"integrator: {integ.name!r} {why}; parallel runs take pc, euler, rk4, backward-euler, "
                             "crank-nicolson, bdf2 or sdirk4")
        self._krylov = (float(solver_rtol), int(solver_maxit))
        super().__init__(model, initial, dt=dt, integrator=integ, safety=safety, t0=t0,
                         check_every=check_every, adaptive=adaptive, rtol=rtol, atol=atol, solver=solver)

    def implicit_problem(self, solver: str) -> DistributedImplicitProblem:
        """The serial integrators step the distributed restricted problem (PETSc solving its systems)."""
        return implicit_problem(self.model, solver, *self._krylov)

    def adaptive_steps(self, dt, rtol, atol) -> ParallelAdaptiveSteps:
        """Adaptive steps with global error norms: every rank takes the identical step sequence."""
        return ParallelAdaptiveSteps(self.model, self._implicit, self.T, self.t, dt, rtol, atol, self._scale,
                                     h_max=self.source_dt)

    def gather(self, T: np.ndarray | None = None, root: int | None = 0) -> np.ndarray | None:
        """The global field (n_global,) on ``root`` (every rank with None) from owned values."""
        return self.model.gather(self.T if T is None else T, root)

    def run(self, times, observers=(), gather: bool = False) -> Result:
        """As :meth:`Simulation.run`; the result holds the owned temperatures, or with ``gather``
        the global ones (n_global columns, on every rank)."""
        result = super().run(times, observers)
        result.info["ranks"] = self.model.size
        problem = getattr(self.integrator, "_problem", None)
        if isinstance(problem, DistributedImplicitProblem):
            result.info.update(problem.info())
        # the probes read the state (EFG: the MLS coefficients), the temperatures are those of the particles
        result = ParallelResult(**vars(result), owned=result.temperatures if result.states is None else result.states)
        if gather:
            result.temperatures = np.array([self.model.gather(T, None) for T in result.temperatures])
        return result


@dataclass
class ParallelResult(Result):
    """A :class:`fossph.runner.Result` of a parallel run: ``temperatures`` are the owned ones, or
    the global ones after ``run(..., gather=True)``; :meth:`probe` works either way (collective:
    call it on every rank; every rank gets the values)."""

    owned: np.ndarray | None = None  # (m, n_owned): each rank's own states (temperatures) at the outputs

    def probe(self, points, time: float | None = None) -> np.ndarray:
        probes = ParallelProbes(self.model, points)
        owned = self.temperatures if self.owned is None else self.owned
        if time is not None:
            k = np.flatnonzero(np.isclose(self.times, time, rtol=1e-12, atol=1e-15))
            if k.size == 0:
                raise InputError(f"no output at t = {time!r}; outputs are {self.times.tolist()}")
            return cast(np.ndarray, probes(owned[k[0]], root=None))  # root None: on every rank
        return np.array([probes(T, root=None) for T in owned])
