"""Smoothing kernels W(r, h) and their radial derivatives dW/dr, d2W/dr2.

Every kernel is radial, compactly supported on ``r < support * h`` and
normalised so that its integral over R^dim is 1, for dim = 1, 2, 3.
All functions are vectorised: ``r`` and ``h`` broadcast against each other.

Each kernel's shape ``f(q)`` and its derivatives are written once, as the static methods
``f``, ``df``, ``d2f`` of its class: arithmetic on ``q`` and the three helpers :func:`select`,
:func:`ramp`, :func:`clamp`. Here they run on numpy arrays; the compiled assembly
(:mod:`fossph.operators._numba_assembly`) compiles the same functions for scalars with numba,
which gives the helpers their scalar forms. numpy evaluates the integer powers with the C
library's ``pow``, numba as products: the two agree to an ulp or two (float exponents would make
them bit-identical, and the compiled kernel values several times slower).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError


# -- the elementwise helpers of the shape functions (scalar forms: fossph.operators._numba_assembly)
def select(cond, a, b):
    """``a`` where ``cond``, else ``b`` (both are evaluated)."""
    return np.where(cond, a, b)


def ramp(x):
    """``max(x, 0)``."""
    return np.clip(x, 0.0, None)


def clamp(x, lo: float, hi: float):
    """``x`` clipped to ``[lo, hi]``."""
    return np.clip(x, lo, hi)


class Kernel:
    """Base class of radial kernels ``W(r, h) = sigma_dim / h^dim * f(r / h)``.

    Subclasses define ``support`` (radius in units of h), ``sigma`` (the normalisation per
    dimension) and the shape as static methods ``f(q, dim)``, ``df(q, dim)`` (``f'``) and,
    where known, ``d2f(q, dim)`` (``f''``, which MSPH needs); ``dim`` is for shapes that depend
    on the dimension. The built-in kernels write them so that numba can compile them (see the
    module docstring).
    """

    name: str = ""
    support: float = 2.0
    sigma: dict[int, float] = {}

    def __init__(self, dim: int):
        if dim not in (1, 2, 3):
            raise InputError(f"kernel dimension must be 1, 2 or 3, got {dim}")
        self.dim = dim
        self.norm = self.sigma[dim]

    @staticmethod
    def f(q, dim: int):
        """The shape ``f(q)``."""
        raise NotImplementedError

    @staticmethod
    def df(q, dim: int):
        """``f'(q)``."""
        raise NotImplementedError

    @staticmethod
    def d2f(q, dim: int):
        """``f''(q)``; kernels that do not define it cannot serve MSPH."""
        raise NotImplementedError

    def W(self, r, h):
        """Kernel value; ``r`` distances and ``h`` smoothing lengths (broadcast)."""
        r = np.asarray(r, dtype=float)
        h = np.asarray(h, dtype=float)
        q = r / h
        return self.norm / h**self.dim * np.where(q < self.support, self.f(q, self.dim), 0.0)

    def dW(self, r, h):
        """Radial derivative ``dW/dr`` (<= 0 for these kernels)."""
        r = np.asarray(r, dtype=float)
        h = np.asarray(h, dtype=float)
        q = r / h
        return self.norm / h ** (self.dim + 1) * np.where(q < self.support, self.df(q, self.dim), 0.0)

    def d2W(self, r, h):
        """Second radial derivative ``d^2 W / dr^2`` (the MSPH second derivatives use it)."""
        if type(self).d2f is Kernel.d2f:
            raise InputError(f"MSPH needs the second derivative of the kernel; none is known for {self!r}")
        r = np.asarray(r, dtype=float)
        h = np.asarray(h, dtype=float)
        q = r / h
        return self.norm / h ** (self.dim + 2) * np.where(q < self.support, self.d2f(q, self.dim), 0.0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dim={self.dim})"


class CubicSpline(Kernel):
    """Cubic B-spline of Monaghan & Lattanzio (1985), the paper's kernel (Liu & Liu 2003, eq. 3.6).

    ``f(q) = 1 - 3/2 q^2 + 3/4 q^3`` for ``0 <= q < 1``, ``1/4 (2 - q)^3`` for
    ``1 <= q < 2``, 0 beyond; support radius 2h.
    ``sigma = 2/3, 10/(7 pi), 1/pi`` in 1, 2, 3 dimensions.
    """

    name = "cubic"
    support = 2.0
    sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}

    @staticmethod
    def f(q, dim: int):
        return select(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, 0.25 * ramp(2.0 - q) ** 3)

    @staticmethod
    def df(q, dim: int):
        return select(q < 1.0, -3.0 * q + 2.25 * q**2, -0.75 * ramp(2.0 - q) ** 2)

    @staticmethod
    def d2f(q, dim: int):
        return select(q < 1.0, -3.0 + 4.5 * q, 1.5 * ramp(2.0 - q))


class QuinticSpline(Kernel):
    """Quintic B-spline of Morris, Fox & Zhu (1997); support radius 3h.

    ``f(q) = (3-q)^5 - 6 (2-q)^5 + 15 (1-q)^5`` with each term present only
    while its bracket is positive.
    ``sigma = 1/120, 7/(478 pi), 1/(120 pi)`` in 1, 2, 3 dimensions.
    """

    name = "quintic"
    support = 3.0
    sigma = {1: 1.0 / 120.0, 2: 7.0 / (478.0 * math.pi), 3: 1.0 / (120.0 * math.pi)}

    @staticmethod
    def f(q, dim: int):
        return ramp(3.0 - q) ** 5 - 6.0 * ramp(2.0 - q) ** 5 + 15.0 * ramp(1.0 - q) ** 5

    @staticmethod
    def df(q, dim: int):
        return -5.0 * ramp(3.0 - q) ** 4 + 30.0 * ramp(2.0 - q) ** 4 - 75.0 * ramp(1.0 - q) ** 4

    @staticmethod
    def d2f(q, dim: int):
        return 20.0 * ramp(3.0 - q) ** 3 - 120.0 * ramp(2.0 - q) ** 3 + 300.0 * ramp(1.0 - q) ** 3


class WendlandC2(Kernel):
    """Wendland C2 kernel (Wendland 1995; Dehnen & Aly 2012), support radius 2h.

    With ``s = q/2``: 1D ``f = (1 - s)^3 (1 + 3 s)``, ``sigma = 5/8``;
    2D/3D ``f = (1 - s)^4 (1 + 4 s)``, ``sigma = 7/(4 pi)`` and ``21/(16 pi)``.
    """

    name = "wendland"
    support = 2.0
    sigma = {1: 5.0 / 8.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}

    @staticmethod
    def f(q, dim: int):
        s = clamp(0.5 * q, 0.0, 1.0)
        if dim == 1:
            return (1.0 - s) ** 3 * (1.0 + 3.0 * s)
        return (1.0 - s) ** 4 * (1.0 + 4.0 * s)

    @staticmethod
    def df(q, dim: int):
        s = clamp(0.5 * q, 0.0, 1.0)
        # d/dq = 1/2 d/ds
        if dim == 1:
            return 0.5 * (-12.0 * s * (1.0 - s) ** 2)
        return 0.5 * (-20.0 * s * (1.0 - s) ** 3)

    @staticmethod
    def d2f(q, dim: int):
        s = clamp(0.5 * q, 0.0, 1.0)
        # d2/dq2 = 1/4 d2/ds2
        if dim == 1:
            return 0.25 * (-12.0 * (1.0 - s) * (1.0 - 3.0 * s))
        return 0.25 * (-20.0 * (1.0 - s) ** 2 * (1.0 - 4.0 * s))


KERNELS: dict[str, type[Kernel]] = {k.name: k for k in (CubicSpline, QuinticSpline, WendlandC2)}


def get_kernel(kernel: str | Kernel, dim: int) -> Kernel:
    """Return a kernel instance from a name (``cubic``, ``quintic``, ``wendland``) or pass one through."""
    if isinstance(kernel, Kernel):
        if kernel.dim != dim:
            raise InputError(f"kernel {kernel!r} is for dim={kernel.dim}, the particles have dim={dim}")
        return kernel
    try:
        return KERNELS[kernel](dim)
    except KeyError:
        raise InputError(f"kernel: unknown kernel {kernel!r}; choose one of {', '.join(KERNELS)}") from None
