"""The held-value wall and the conditions affine in T (the paper's walls, eq. 4, and their kin).

* :class:`Dirichlet` ``T = g(x, t)`` -- the particle holds the value;
* :class:`Flux` ``k dT/dn = q_in(x, t)`` -- prescribed heat flux *into* the body [W/m^2]
  (``Flux(0)`` is an insulated wall);
* :class:`Robin` the paper's form (Jiang, Ouyang et al., Acta Physica Sinica 60, 090206, 2011,
  eq. 4) ``k dT/dn + b T = 0``;
* :class:`Convection` ``-k dT/dn = h (T - T_inf)`` with ``h``, ``T_inf`` constants or functions of t.

``n`` is the outward normal, so each flux-type wall fixes ``q.n = alpha + beta T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import (
    AffineCondition,
    CaseReader,
    Condition,
    TowardsAmbient,
    Value,
    check_number,
    evaluate,
    of_time,
    register_condition,
)

__all__ = ["Dirichlet", "Flux", "Robin", "Convection"]


@dataclass(frozen=True)
class Dirichlet(Condition):
    """Prescribed temperature ``T = value`` (a number or ``f(x, t)`` with x of shape (m, dim))."""

    value: Value

    type_name = "dirichlet"
    keys = ("value",)
    required = ("value",)
    held = True

    def __post_init__(self):
        check_number("Dirichlet value", self.value)

    def values(self, x, t):
        return evaluate(self.value, x, t)

    def time_dependent(self):
        return callable(self.value), False

    @classmethod
    def from_case(cls, read: CaseReader) -> "Dirichlet":
        return cls(read.space_time("value"))


@dataclass(frozen=True)
class Flux(AffineCondition):
    """Prescribed heat flux into the body ``k dT/dn = value`` [W/m^2]; ``Flux(0.0)`` is insulated."""

    value: Value = 0.0

    type_name = "flux"
    keys = ("value",)

    def __post_init__(self):
        check_number("Flux value", self.value)

    def affine(self, x, t):
        return -evaluate(self.value, x, t), 0.0

    def time_dependent(self):
        return callable(self.value), False

    def ambient(self, t):
        # an insulated wall keeps the maximum principle; any other flux heats or cools the body
        return None if callable(self.value) or self.value != 0.0 else np.zeros(0)

    @classmethod
    def from_case(cls, read: CaseReader) -> "Flux":
        return cls(read.space_time("value", 0.0))


@dataclass(frozen=True)
class Robin(AffineCondition):
    """The paper's Robin condition ``k dT/dn + b T = 0`` (b a number or a function of t)."""

    b: Value

    type_name = "robin"
    keys = ("b",)
    required = ("b",)

    def __post_init__(self):
        check_number("Robin b", self.b)

    def affine(self, x, t):
        return 0.0, of_time(self.b, t)

    def time_dependent(self):
        return False, callable(self.b)

    def ambient(self, t):
        return np.zeros(1)  # relaxes towards T = 0

    @classmethod
    def from_case(cls, read: CaseReader) -> "Robin":
        return cls(read.time("b"))


@dataclass(frozen=True)
class Convection(TowardsAmbient, AffineCondition):
    """Convective wall ``-k dT/dn = h (T - t_inf)``; ``h`` [W/(m^2 K)] >= 0, both numbers or functions of t."""

    h: Value
    t_inf: Value

    type_name = "convection"
    keys = ("h", "t_inf")
    required = ("h", "t_inf")

    def __post_init__(self):
        check_number("Convection h", self.h, positive=True)
        check_number("Convection t_inf", self.t_inf)

    def affine(self, x, t):
        h = of_time(self.h, t)
        return -h * of_time(self.t_inf, t), h

    def time_dependent(self):
        return callable(self.h) or callable(self.t_inf), callable(self.h)

    @classmethod
    def from_case(cls, read: CaseReader) -> "Convection":
        h = read.time("h")
        if not callable(h) and h < 0:
            raise read.fail("h", f"must not be negative, got {h:g}")
        return cls(h, read.time("t_inf"))


for _cls in (Dirichlet, Flux, Robin, Convection):
    register_condition(_cls)
