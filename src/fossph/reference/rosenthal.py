"""Rosenthal's quasi-steady temperatures around a moving point or line source.

In the frame moving with the source at speed ``v`` along ``+x`` (``xi = x - v t`` from the source,
negative behind it), an infinite body reaches a steady field (D. Rosenthal, Trans. ASME 68, 849,
1946):

* :func:`thin_plate`: a line source of power ``P`` [W] through a plate of thickness ``delta``
  (2D, no loss from the faces), ``T - T_0 = P / (2 pi k delta) exp(-v xi / (2 alpha))
  K_0(v r / (2 alpha))`` with ``r`` the distance to the source in the plane;
* :func:`thick_plate`: a point source of power ``P`` on the surface of a semi-infinite body (3D),
  ``T - T_0 = P / (2 pi k R) exp(-v (xi + R) / (2 alpha))`` with ``R`` the distance to the source.

``alpha = k / (rho c_p)``. Both are singular at the source: compare away from it.
"""

from __future__ import annotations

import numpy as np
from scipy.special import k0

__all__ = ["thin_plate", "thick_plate"]


def _check(k: float, alpha: float, v: float) -> None:
    from ..errors import InputError

    if not (k > 0 and alpha > 0 and v >= 0):
        raise InputError(f"Rosenthal: need k > 0, alpha > 0, v >= 0; got k={k!r}, alpha={alpha!r}, v={v!r}")


def thin_plate(xi, y, power: float, k: float, alpha: float, v: float, thickness: float = 1.0) -> np.ndarray:
    """``T - T_0`` of a line source through a plate (2D): ``xi`` along the motion from the source,
    ``y`` across it; ``power`` [W] through the ``thickness`` (``power / thickness`` is the 2D model's
    power per unit thickness)."""
    _check(k, alpha, v)
    xi, y = np.broadcast_arrays(np.asarray(xi, dtype=float), np.asarray(y, dtype=float))
    r = np.hypot(xi, y)
    s = v / (2.0 * alpha)
    return power / (2.0 * np.pi * k * thickness) * np.exp(-s * xi) * k0(s * r)


def thick_plate(xi, y, z, power: float, k: float, alpha: float, v: float) -> np.ndarray:
    """``T - T_0`` of a point source of ``power`` [W] on the surface ``z = 0`` of a semi-infinite body
    (3D; ``z <= 0`` inside): ``xi`` along the motion from the source, ``y`` across it."""
    _check(k, alpha, v)
    xi, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (xi, y, z)))
    R = np.sqrt(xi ** 2 + y ** 2 + z ** 2)
    return power / (2.0 * np.pi * k * R) * np.exp(-v * (xi + R) / (2.0 * alpha))
