"""The time loop on a :class:`~fossph.parallel.model.DistributedModel`: :class:`ParallelSimulation`.

A subclass of :class:`fossph.runner.Simulation`: the loop, exact output times, segment
bookkeeping and restartable state are the serial ones; the state vector is each rank's owned
temperatures. What changes is collective: the stable step comes from the distributed eigenvalue
(every rank gets the same number), and the finiteness / divergence / k(T) checks are global
reductions, taken with the deferred failures of the rate evaluations at the same sync points,
so all ranks raise together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..boundary import Dirichlet
from ..errors import InputError, NumericalError
from ..runner import Result, Simulation
from ..stepping import EXPLICIT, get_integrator
from ..stepping.compiled import EXPLICIT_METHODS
from .model import DistributedModel


class ParallelSimulation(Simulation):
    """Advance a :class:`DistributedModel` (every rank constructs it with the same arguments).

    Parameters as :class:`fossph.runner.Simulation`; only the explicit integrators
    (``pc``, ``euler``, ``rk4``) run in parallel.
    """

    def __init__(self, model: DistributedModel, initial=0.0, dt: float | None = None, integrator="pc",
                 safety: float = 0.9, t0: float = 0.0, check_every: int = 100):
        if not isinstance(model, DistributedModel):
            raise InputError("ParallelSimulation needs a fossph.parallel.DistributedModel")
        integ = get_integrator(integrator)
        if getattr(integ, "implicit", False):
            raise InputError(f"integrator: {integ.name!r} is implicit; parallel runs support the explicit "
                             f"integrators {', '.join(EXPLICIT)} (implicit ones run serially)")
        super().__init__(model, initial, dt=dt, integrator=integ, safety=safety, t0=t0,
                         check_every=check_every, backend="reference")
        lo, hi = model.temperature_range(self.T, self.t)
        self._scale = max(1.0, model.allreduce(float(np.max(np.abs(self.T))), "max"), abs(lo), abs(hi))

    def _fast_stepper(self):
        """The model's compiled per-rank operator (:class:`~fossph.parallel.operator.LocalOperator`)
        as the stepper of a linear autonomous problem with a standard explicit integrator, else
        None (the integrator's steps on the model's rate). Agreed over the ranks, decided once."""
        if getattr(self, "_stepper_decided", False):
            return self._stepper
        model, integ = self.model, self.integrator
        op = model.operator
        ok = (op is not None and op.c is not None and not self.implicit and integ.name in EXPLICIT_METHODS
              and type(integ) is type(get_integrator(integ.name))
              and not any(isinstance(c, Dirichlet) and callable(c.value) for c in model.conditions.values()))
        ok = bool(model.allreduce(int(ok), "min"))
        self._stepper = op if ok else None
        self._stepper_decided = True
        return self._stepper

    def _check(self) -> None:
        model = self.model
        model.raise_failures()
        T = self.T
        finite = np.isfinite(T)
        first_bad = int(model.gid[np.flatnonzero(~finite)[0]]) if not finite.all() else model.n_global
        first_bad = model.allreduce(first_bad, "min")
        if first_bad < model.n_global:
            raise NumericalError(
                f"temperature became non-finite at t = {self.t:.6g} (step {self.steps}, particle {first_bad}); "
                f"dt = {self.dt:.6g}, stable limit estimate {self.dt_limit:.6g}"
            )
        if model.allreduce(float(np.max(np.abs(T))), "max") > 1e10 * self._scale:
            raise NumericalError(f"temperature diverged (|T| > {1e10 * self._scale:.3g}) at t = {self.t:.6g}")
        if not model.k.is_constant:
            self._follow_conductivity(*model.temperature_range(T, self.t))

    def gather(self, T: np.ndarray | None = None, root: int | None = 0) -> np.ndarray | None:
        """The global field (n_global,) on ``root`` (every rank with None) from owned values."""
        return self.model.gather(self.T if T is None else T, root)

    def run(self, times, observers=(), gather: bool = False) -> Result:
        """As :meth:`Simulation.run`; the result holds the owned temperatures, or with ``gather``
        the global ones (n_global columns, on every rank)."""
        result = super().run(times, observers)
        result.info["ranks"] = self.model.size
        result = ParallelResult(**vars(result), owned=result.temperatures)
        if gather:
            result.temperatures = np.array([self.model.gather(T, None) for T in result.temperatures])
        return result


@dataclass
class ParallelResult(Result):
    """A :class:`fossph.runner.Result` of a parallel run: ``temperatures`` are the owned ones, or
    the global ones after ``run(..., gather=True)``; :meth:`probe` works either way (collective:
    call it on every rank; every rank gets the values)."""

    owned: np.ndarray | None = None  # (m, n_owned): each rank's own temperatures at the outputs

    def probe(self, points, time: float | None = None) -> np.ndarray:
        from .output import ParallelProbes

        probes = ParallelProbes(self.model, points)
        if time is not None:
            k = np.flatnonzero(np.isclose(self.times, time, rtol=1e-12, atol=1e-15))
            if k.size == 0:
                raise InputError(f"no output at t = {time!r}; outputs are {self.times.tolist()}")
            return probes(self.owned[k[0]], root=None)
        return np.array([probes(T, root=None) for T in self.owned])
