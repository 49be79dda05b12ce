"""Closed forms for radiation walls (:class:`fossph.Radiation`), in absolute temperatures [K].

* :func:`slab_wall_temperature`: a slab ``0 <= x <= L`` held at ``T0`` at ``x = 0`` and radiating
  at ``x = L``, steady: T is linear and the wall temperature ``Ts`` solves the quartic
  ``k (T0 - Ts) / L = eps sigma (Ts^4 - T_sur^4)`` (one root between ``T_sur`` and ``T0``: the left
  side falls and the right side rises with Ts);
* :func:`lumped_cooling_time` / :func:`lumped_temperature`: a body of uniform temperature
  (Biot number -> 0) radiating from its surface ``A``, ``dT/dt = -(eps sigma A / (rho c_p V))
  (T^4 - T_sur^4)``, integrated in closed form: with ``a = eps sigma A / (rho c_p V)``,
  ``t(T) = (1 / (4 a T_sur^3)) [ln |(T + T_sur) / (T - T_sur)| - ln |(Ti + T_sur) / (Ti - T_sur)|
  + 2 (atan(T / T_sur) - atan(Ti / T_sur))]`` (``t = (T^-3 - Ti^-3) / (3 a)`` for ``T_sur = 0``).
  Differentiating, ``dt/dT = (1 / (4 a S^3)) (-2 S / (T^2 - S^2) + 2 S / (T^2 + S^2))
  = -1 / (a (T^4 - S^4))``: the equation.
"""

from __future__ import annotations

import math

from scipy.optimize import brentq

from ..conditions.radiation import STEFAN_BOLTZMANN

__all__ = ["slab_wall_temperature", "lumped_cooling_time", "lumped_temperature"]


def slab_wall_temperature(t0: float, length: float, k: float, emissivity: float, t_sur: float) -> float:
    """The steady temperature [K] of the radiating face of a slab of thickness ``length`` and
    conductivity ``k`` whose other face is held at ``t0`` [K], radiating with ``emissivity`` to
    surroundings at ``t_sur`` [K]: the root of ``k (t0 - Ts) / length = eps sigma (Ts^4 - t_sur^4)``."""
    es = emissivity * STEFAN_BOLTZMANN

    def balance(ts: float) -> float:
        return k * (t0 - ts) / length - es * (ts ** 4 - t_sur ** 4)

    lo, hi = min(t0, t_sur), max(t0, t_sur)
    if lo == hi:
        return float(lo)
    return float(brentq(balance, lo, hi, xtol=1e-14 * hi, rtol=1e-15, maxiter=200))


def lumped_cooling_time(T: float, t_initial: float, t_sur: float, emissivity: float, rho_cp: float,
                        volume: float, area: float) -> float:
    """The time [s] a lumped body takes from ``t_initial`` to ``T`` [K] (both on the same side of
    ``t_sur``), radiating from ``area`` with ``emissivity``; ``rho_cp`` [J/(m^3 K)], ``volume``."""
    a = emissivity * STEFAN_BOLTZMANN * area / (rho_cp * volume)
    S = float(t_sur)
    if S == 0.0:
        return (T ** -3 - t_initial ** -3) / (3.0 * a)

    def F(u: float) -> float:
        return math.log(abs((u + S) / (u - S))) + 2.0 * math.atan(u / S)

    return (F(T) - F(t_initial)) / (4.0 * a * S ** 3)


def lumped_temperature(t: float, t_initial: float, t_sur: float, emissivity: float, rho_cp: float,
                       volume: float, area: float) -> float:
    """The lumped body's temperature [K] at time ``t`` (the inverse of :func:`lumped_cooling_time`)."""
    if t <= 0.0 or t_initial == t_sur:
        return float(t_initial)
    args = (t_initial, t_sur, emissivity, rho_cp, volume, area)
    # between the initial and the surroundings' temperatures; t(T) is monotonic there and
    # tends to infinity at t_sur
    edge = t_sur + (t_initial - t_sur) * 1e-12
    lo, hi = sorted((t_initial, edge))
    return float(brentq(lambda u: lumped_cooling_time(u, *args) - t, lo, hi, xtol=1e-13 * hi, rtol=1e-15,
                        maxiter=200))
