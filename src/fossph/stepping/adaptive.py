"""Error-controlled step sizes for the implicit integrators (see :mod:`fossph.stepping.implicit`)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


class StepController:
    """Error-controlled step sizes for an implicit integrator (see the module docstring).

    ``propose(err, h)`` returns the next step; ``ladder`` (linear problems) rounds steps down
    to ``h0 * 2^j`` so that factorisations are reused.
    """

    def __init__(self, order: int, rtol: float, atol: float, ladder: float | None = None,
                 safety: float = 0.9, grow: float = 2.0, shrink: float = 0.2):
        if not (rtol > 0 and np.isfinite(rtol)):
            raise InputError(f"rtol must be positive, got {rtol!r}")
        if not (atol >= 0 and np.isfinite(atol)):
            raise InputError(f"atol must be non-negative, got {atol!r}")
        self.order, self.rtol, self.atol = order, float(rtol), float(atol)
        self.ladder = ladder
        self.safety, self.grow, self.shrink = safety, grow, shrink

    def norm(self, err: np.ndarray, x: np.ndarray, x0: np.ndarray) -> float:
        if err.size == 0:
            return 0.0
        w = self.atol + self.rtol * np.maximum(np.abs(x), np.abs(x0))
        w = np.where(w > 0, w, 1.0)
        return float(np.sqrt(np.mean((err / w) ** 2)))

    def propose(self, err: float, h: float) -> float:
        fac = self.grow if err == 0 else min(self.grow, max(self.shrink,
                                                             self.safety * err ** (-1.0 / (self.order + 1))))
        return self.snap(h * fac)

    def snap(self, h: float) -> float:
        if self.ladder is None:
            return h
        j = math.floor(math.log2(h / self.ladder) + 1e-9)
        return self.ladder * 2.0 ** j
