"""Wall conditions nonlinear in T.

* :class:`VariableConvection` ``-k dT/dn = h(T) (T - T_inf)`` with a heat-transfer coefficient
  linear in the wall temperature, ``h(T) = h0 + h1 T`` (natural convection and boiling
  correlations are often fitted so over a working range).

The schemes take the condition through its linearisation at the current field
(:meth:`fossph.conditions.base.Condition.coefficients`), so explicit rates are exact and the
implicit integrators' Newton iterations use the true derivative ``dg/dT``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import CaseReader, Condition, TowardsAmbient, Value, check_number, of_time, register_condition

__all__ = ["VariableConvection"]


@dataclass(frozen=True)
class VariableConvection(TowardsAmbient, Condition):
    """Convective wall with a temperature-dependent coefficient, ``q.n = (h0 + h1 T) (T - t_inf)``.

    ``h0`` [W/(m^2 K)], ``h1`` [W/(m^2 K^2)] and ``t_inf`` are numbers or functions of t. The
    coefficient ``h0 + h1 T`` must stay non-negative over the run's temperatures (the wall then
    only draws the field towards ``t_inf``, and the data-range check applies)."""

    h0: Value
    h1: Value
    t_inf: Value

    type_name = "variable-convection"
    keys = ("h0", "h1", "t_inf")
    required = ("h0", "h1", "t_inf")
    linear = False

    def __post_init__(self):
        check_number("VariableConvection h0", self.h0)
        check_number("VariableConvection h1", self.h1)
        check_number("VariableConvection t_inf", self.t_inf)

    def flux(self, x, t, T):
        h0, h1, t_inf = of_time(self.h0, t), of_time(self.h1, t), of_time(self.t_inf, t)
        T = np.asarray(T, dtype=float)
        return (h0 + h1 * T) * (T - t_inf), h0 + h1 * (2.0 * T - t_inf)

    def slope_bound(self, x, t, lo, hi):
        # dg/dT is linear in T: its largest value over [lo, hi] is at an end
        _, dg = self.flux(x, t, np.array([lo, hi]))
        return np.full(x.shape[0], float(np.max(dg)))

    def time_dependent(self):
        varies = callable(self.h0) or callable(self.h1) or callable(self.t_inf)
        return varies, varies

    @classmethod
    def from_case(cls, read: CaseReader) -> "VariableConvection":
        return cls(read.time("h0"), read.time("h1"), read.time("t_inf"))


register_condition(VariableConvection)
