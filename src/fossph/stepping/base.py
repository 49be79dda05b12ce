"""The integrator interface: ``step(model, t, T, dt)`` and the stability polynomial ``R(z)``.

Every integrator, explicit (:mod:`fossph.stepping.explicit`) or implicit
(:mod:`fossph.stepping.implicit`), subclasses :class:`Integrator`;
:mod:`fossph.stepping.registry` collects them by name.
"""

from __future__ import annotations

import numpy as np


class Integrator:
    """Base class: ``step(model, t, T, dt) -> T_new`` and the stability polynomial ``R(z)``."""

    name = ""
    order = 0
    #: implicit methods (fossph.stepping.implicit) have no stability limit on dt
    implicit = False
    #: coefficients of R(z) = sum c_k z^k
    stability_poly: tuple[float, ...] = ()

    def step(self, model, t: float, T: np.ndarray, dt: float) -> np.ndarray:
        raise NotImplementedError

    def amplification(self, z):
        return np.polyval(self.stability_poly[::-1], z)

    def stable_dt(self, lam: complex) -> float:
        """Largest dt with ``|R(s lam)| <= 1`` for all ``0 < s <= dt`` (inf for lam = 0)."""
        if abs(lam) == 0.0:
            return np.inf
        if abs(lam.imag) <= 1e-12 * abs(lam) and lam.real < 0:
            return self.real_limit / abs(lam)
        s = np.linspace(0.0, 4.0, 4001)[1:] / abs(lam)
        bad = np.abs(self.amplification(s * lam)) > 1.0 + 1e-12
        if not bad.any():
            return float(s[-1])
        if bad[0]:
            return 0.0
        lo, hi = s[np.argmax(bad) - 1], s[np.argmax(bad)]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if abs(self.amplification(mid * lam)) <= 1.0 + 1e-12 else (lo, mid)
        return float(lo)

    real_limit = 2.0
