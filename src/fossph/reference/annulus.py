"""An exact solution on the annulus ``inner < r < 1`` with a Dirichlet outer wall and a flux hole wall.

``T_t = D laplace(T)``, ``T = 0`` on ``r = 1``, a constant heat flux ``k dT/dn = -k / inner``
into the body on ``r = inner`` (``n`` the outward normal of the domain, towards the centre), and

    T(r, t) = ln r + u(r) exp(-mu^2 D t),   u(r) = J0(mu r) Y0(mu) - Y0(mu r) J0(mu),

the steady logarithm (``T = 0`` at ``r = 1``, ``dT/dr = 1 / inner`` at the hole) plus the slowest
radial mode of the annulus with those homogeneous walls: ``u(1) = 0``, ``u'(inner) = 0``, ``mu``
the first root of ``J1(mu inner) Y0(mu) - Y1(mu inner) J0(mu)``; ``u`` is scaled to ``max |u| = 1``.
The data do not vanish (the wall flux), so a growing mode is judged against an answer that keeps
its scale (docs/method.md, "Growing modes"). Used by the tests and ``benchmarks/bench_default_scheme.py``
of the default scheme (:mod:`fossph.operators.auto`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import brentq
from scipy.special import j0, j1, y0, y1

from ..errors import InputError


@lru_cache(maxsize=16)
def annulus_root(inner: float) -> tuple[float, float]:
    """``(mu, scale)``: the first root ``mu`` of the annulus' radial mode and ``1 / max |u|``."""
    if not 0.0 < inner < 1.0:
        raise InputError(f"inner radius must be in (0, 1), got {inner!r}")

    def slope(m):
        return j1(m * inner) * y0(m) - y1(m * inner) * j0(m)

    grid = np.linspace(0.05, 40.0, 4000)
    values = slope(grid)
    first = int(np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0])
    mu = brentq(slope, grid[first], grid[first + 1], xtol=1e-14)
    r = np.linspace(inner, 1.0, 2001)
    u = j0(mu * r) * y0(mu) - y0(mu * r) * j0(mu)
    return float(mu), float(1.0 / np.abs(u).max())


def annulus(points, t: float, inner: float = 0.4, diffusivity: float = 1.0) -> np.ndarray:
    """The exact field (n,) at ``points`` (n, 2) and time ``t`` (see the module docstring)."""
    x = np.asarray(points, dtype=float).reshape(-1, 2)
    mu, scale = annulus_root(float(inner))
    r = np.linalg.norm(x, axis=1)
    u = scale * (j0(mu * r) * y0(mu) - y0(mu * r) * j0(mu))
    return np.log(r) + u * np.exp(-(mu ** 2) * diffusivity * float(t))


def annulus_flux(inner: float = 0.4, conductivity: float = 1.0) -> float:
    """The heat flux into the body on the hole wall, ``k dT/dn`` [W/m^2] (``Flux(value)``)."""
    return -conductivity / float(inner)
