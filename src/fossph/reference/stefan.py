"""Neumann's exact solutions of the Stefan problem on a half line (melting from the wall x = 0).

A liquid wall at ``T_L`` melts a material with melting point ``T_m``; the front is at
``s(t) = 2 lambda sqrt(alpha_l t)`` (Carslaw and Jaeger, sec. 11.2; Alexiades and Solomon, 1993):

* :func:`one_phase`: the solid at ``T_m``: ``lambda exp(lambda^2) erf(lambda) = St / sqrt(pi)``,
  ``St = c_l (T_L - T_m) / L``, and in the liquid
  ``T = T_L - (T_L - T_m) erf(x / (2 sqrt(alpha_l t))) / erf(lambda)``;
* :func:`two_phase`: the solid initially at ``T_0 < T_m``: ``lambda`` from
  ``St_l / (exp(lambda^2) erf(lambda)) - St_s / (nu exp(nu^2 lambda^2) erfc(nu lambda)) = sqrt(pi) lambda``,
  ``nu = sqrt(alpha_l / alpha_s)``, ``St_s = c_s (T_m - T_0) / L``; the solid's temperature
  ``T_0 + (T_m - T_0) erfc(x / (2 sqrt(alpha_s t))) / erfc(nu lambda)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import erf, erfc, erfcx

__all__ = ["Neumann", "one_phase", "two_phase"]


@dataclass(frozen=True)
class Neumann:
    """One Neumann solution: ``lam`` and the data; :meth:`front` and :meth:`temperature` at t > 0."""

    lam: float
    T_L: float
    T_m: float
    T_0: float
    alpha_l: float
    alpha_s: float

    def front(self, t) -> np.ndarray:
        """``s(t) = 2 lambda sqrt(alpha_l t)``."""
        return 2.0 * self.lam * np.sqrt(self.alpha_l * np.asarray(t, dtype=float))

    def temperature(self, x, t: float) -> np.ndarray:
        """T at points x (m,) and time t > 0."""
        x = np.asarray(x, dtype=float)
        liquid = self.T_L - (self.T_L - self.T_m) * erf(x / (2.0 * np.sqrt(self.alpha_l * t))) / erf(self.lam)
        if self.T_0 == self.T_m:
            solid = np.full(x.shape, self.T_m)
        else:
            nu = np.sqrt(self.alpha_l / self.alpha_s)
            solid = self.T_0 + (self.T_m - self.T_0) * erfc(x / (2.0 * np.sqrt(self.alpha_s * t))) / erfc(nu * self.lam)
        return np.where(x < self.front(t), liquid, solid)


def one_phase(T_L: float, T_m: float, k: float, rho: float, c: float, L: float) -> Neumann:
    """The one-phase solution (solid at ``T_m``)."""
    St = c * (T_L - T_m) / L
    lam = brentq(lambda s: s * np.exp(s * s) * erf(s) - St / np.sqrt(np.pi), 1e-12, 10.0, xtol=1e-15)
    alpha = k / (rho * c)
    return Neumann(float(lam), T_L, T_m, T_m, alpha, alpha)


def two_phase(T_L: float, T_m: float, T_0: float, k_l: float, k_s: float, rho: float, c_l: float, c_s: float,
              L: float) -> Neumann:
    """The two-phase solution (solid initially at ``T_0 < T_m``), one density for both phases."""
    a_l, a_s = k_l / (rho * c_l), k_s / (rho * c_s)
    nu = np.sqrt(a_l / a_s)
    St_l, St_s = c_l * (T_L - T_m) / L, c_s * (T_m - T_0) / L

    def g(s):  # erfcx(z) = exp(z^2) erfc(z): no overflow for a large nu lambda
        return St_l / (np.exp(s * s) * erf(s)) - St_s / (nu * erfcx(nu * s)) - np.sqrt(np.pi) * s

    lam = brentq(g, 1e-12, 10.0, xtol=1e-15)
    return Neumann(float(lam), T_L, T_m, T_0, a_l, a_s)
