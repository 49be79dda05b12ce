"""Radiation walls: grey-body exchange with the surroundings, alone or with convection.

* :class:`Radiation` ``-k dT/dn = eps sigma (T_abs^4 - T_sur_abs^4)``;
* :class:`ConvectionRadiation` ``-k dT/dn = h (T - t_inf) + eps sigma (T_abs^4 - T_sur_abs^4)``.

``T_abs`` is the absolute temperature: ``T + 273.15`` for a field in degrees Celsius
(``unit="C"``), ``T`` itself in kelvin (``unit="K"``); the surroundings ``t_surroundings`` are
given in the field's unit. The conditions are nonlinear in T and enter every scheme through
their linearisation at the current field (:meth:`fossph.conditions.base.Condition.coefficients`)
with the exact derivative ``dg/dT = 4 eps sigma T_abs^3`` (+ h): explicit rates are exact, the
implicit integrators' Newton iterations get the true Jacobian, and the explicit stable step is
bounded by the linearised radiation coefficient ``4 eps sigma T_abs^3`` at the hot end of the
temperature range (:meth:`Radiation.slope_bound`). A field below absolute zero at a radiating
wall is refused (:class:`fossph.conditions.base.WallTemperatureError`), never raised to the
fourth power. See docs/method.md (wall conditions).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError
from .base import (
    CaseReader,
    Condition,
    Value,
    WallTemperatureError,
    check_number,
    of_time,
    register_condition,
)

__all__ = ["Radiation", "ConvectionRadiation", "STEFAN_BOLTZMANN", "TEMPERATURE_UNITS"]

#: the Stefan-Boltzmann constant [W/(m^2 K^4)] (CODATA 2018, exact in the SI)
STEFAN_BOLTZMANN = 5.670374419e-8
#: the temperature units a radiating wall accepts, and the offset of their zero from absolute zero [K]
TEMPERATURE_UNITS = {"K": 0.0, "C": 273.15}


def _unit_offset(unit: str) -> float:
    if unit not in TEMPERATURE_UNITS:
        raise InputError(f"radiation: temperature unit must be one of {', '.join(map(repr, TEMPERATURE_UNITS))}, "
                         f"got {unit!r}")
    return TEMPERATURE_UNITS[unit]


class _Radiating:
    """The radiative part shared by :class:`Radiation` and :class:`ConvectionRadiation`."""

    emissivity: Value
    t_surroundings: Value
    unit: str

    SIGMA: ClassVar[float] = STEFAN_BOLTZMANN

    def _check_radiation(self) -> None:
        what = type(self).__name__
        offset = _unit_offset(self.unit)
        check_number(f"{what} emissivity", self.emissivity)
        check_number(f"{what} t_surroundings", self.t_surroundings)
        if not callable(self.emissivity) and not 0.0 <= float(self.emissivity) <= 1.0:
            raise InputError(f"{what} emissivity must be in [0, 1], got {float(self.emissivity):g}")
        if not callable(self.t_surroundings) and float(self.t_surroundings) + offset < 0.0:
            raise InputError(f"{what} t_surroundings = {float(self.t_surroundings):g} {self.unit} is below absolute "
                             f"zero")

    @property
    def offset(self) -> float:
        """``T_abs - T`` [K]: 273.15 for a field in C, 0 in K."""
        return TEMPERATURE_UNITS[self.unit]

    def radiation_at(self, t: float) -> tuple[float, float]:
        """``(eps, T_sur_abs)`` at time t (each checked: eps in [0, 1], T_sur_abs >= 0)."""
        what = type(self).__name__
        eps = of_time(self.emissivity, t)
        if not 0.0 <= eps <= 1.0:
            raise InputError(f"{what} emissivity({t:.6g}) = {eps:.6g} is outside [0, 1]")
        t_sur = of_time(self.t_surroundings, t) + self.offset
        if not t_sur >= 0.0:
            raise InputError(f"{what} t_surroundings({t:.6g}) = {t_sur - self.offset:.6g} {self.unit} "
                             f"is below absolute zero")
        return eps, t_sur

    def absolute(self, x: np.ndarray, t: float, T: np.ndarray) -> np.ndarray:
        """``T_abs = T + offset`` (m,); a temperature below absolute zero raises
        :class:`WallTemperatureError` naming the first such point."""
        Ta = np.asarray(T, dtype=float) + self.offset
        if not Ta.size or Ta.min() >= 0.0:  # (a NaN fails too: never raise an undefined field to the 4th power)
            return Ta
        i = int(np.flatnonzero(~(Ta >= 0.0))[0])
        where = ", ".join(f"{c:.6g}" for c in np.atleast_2d(x)[min(i, len(x) - 1)]) if len(x) else ""
        raise WallTemperatureError(
            i, f"T = {Ta[i] - self.offset:.6g} {self.unit} is below absolute zero at ({where}), t = {t:.6g}: a "
               f"radiating wall needs T_abs = T + {self.offset:g} >= 0 (the run is unstable: a smaller dt, or "
               f"check the initial and boundary temperatures)")

    def radiative_flux(self, x, t, T) -> tuple[np.ndarray, np.ndarray]:
        """``eps sigma (T_abs^4 - T_sur_abs^4)`` and its derivative ``4 eps sigma T_abs^3``."""
        eps, t_sur = self.radiation_at(t)
        Ta = self.absolute(x, t, T)
        es = eps * self.SIGMA
        Ta3 = Ta * Ta * Ta
        return es * (Ta3 * Ta - t_sur ** 4), (4.0 * es) * Ta3

    def radiative_slope_bound(self, t: float, lo: float, hi: float) -> float:
        """The largest ``4 eps sigma T_abs^3`` over ``[lo, hi]``: at the hot end (exact; the slope
        grows with T_abs >= 0)."""
        eps, _ = self.radiation_at(t)
        top = max(float(hi) + self.offset, 0.0)
        return 4.0 * eps * self.SIGMA * top ** 3

    def notes(self) -> list[str]:
        """How the wall reads the field's temperatures (the line of ``fossph check``)."""
        if self.offset:
            return [f"temperatures in {self.unit}, converted to K (T + {self.offset:g})"]
        return ["temperatures in K (absolute)"]

    @staticmethod
    def read_radiation(read: CaseReader, surroundings: bool = True) -> tuple[Value, Value | None, str]:
        """``(emissivity, t_surroundings, unit)`` of a case table, each checked with a one-line
        error naming its field (the unit: ``units.temperature``); ``t_surroundings`` is None where
        it is optional (not ``surroundings``) and absent."""
        unit = read.temperature_unit()
        emissivity = read.time("emissivity")
        if not callable(emissivity) and not 0.0 <= emissivity <= 1.0:
            raise read.fail("emissivity", f"must be in [0, 1], got {emissivity:g}")
        if not surroundings and not read.given("t_surroundings"):
            return emissivity, None, unit
        t_sur = read.time("t_surroundings")
        if not callable(t_sur) and t_sur + TEMPERATURE_UNITS[unit] < 0.0:
            raise read.fail("t_surroundings", f"{t_sur:g} {unit} is below absolute zero "
                                              f"({-TEMPERATURE_UNITS[unit]:g} {unit})")
        return emissivity, t_sur, unit


@dataclass(frozen=True)
class Radiation(_Radiating, Condition):
    """Grey-body radiation to surroundings at ``t_surroundings``: outward flux
    ``q.n = eps sigma (T_abs^4 - T_sur_abs^4)``.

    ``emissivity`` (in [0, 1]) and ``t_surroundings`` (in ``unit``, "C" or "K") are numbers or
    functions of t. The wall draws the field towards ``t_surroundings`` (its ambient, for the
    data-range check)."""

    emissivity: Value
    t_surroundings: Value
    unit: str = "K"

    type_name = "radiation"
    keys = ("emissivity", "t_surroundings")
    required = ("emissivity", "t_surroundings")
    linear = False

    def __post_init__(self):
        self._check_radiation()

    def flux(self, x, t, T):
        return self.radiative_flux(x, t, T)

    def slope_bound(self, x, t, lo, hi):
        return np.full(x.shape[0], self.radiative_slope_bound(t, lo, hi))

    def time_dependent(self):
        return callable(self.emissivity) or callable(self.t_surroundings), callable(self.emissivity)

    def imposed(self, x, t):
        return np.atleast_1d(of_time(self.t_surroundings, t))

    def ambient(self, t):
        return np.atleast_1d(of_time(self.t_surroundings, t))

    @classmethod
    def from_case(cls, read: CaseReader) -> "Radiation":
        emissivity, t_sur, unit = cls.read_radiation(read)
        assert t_sur is not None  # required here
        return cls(emissivity, t_sur, unit)


@dataclass(frozen=True)
class ConvectionRadiation(_Radiating, Condition):
    """Convection and radiation together: ``q.n = h (T - t_inf) + eps sigma (T_abs^4 - T_sur_abs^4)``.

    ``h`` [W/(m^2 K)] >= 0, ``t_inf``, ``emissivity`` (in [0, 1]) and ``t_surroundings``
    (default: ``t_inf``) are numbers or functions of t, temperatures in ``unit`` ("C" or "K")."""

    h: Value
    t_inf: Value
    emissivity: Value
    t_surroundings: Value | None = None  # type: ignore[assignment]  # None: t_inf
    unit: str = "K"

    type_name = "convection-radiation"
    keys = ("h", "t_inf", "emissivity", "t_surroundings")
    required = ("h", "t_inf", "emissivity")
    linear = False

    def __post_init__(self):
        if self.t_surroundings is None:
            object.__setattr__(self, "t_surroundings", self.t_inf)
        check_number("ConvectionRadiation h", self.h, positive=True)
        check_number("ConvectionRadiation t_inf", self.t_inf)
        self._check_radiation()

    def flux(self, x, t, T):
        g, dg = self.radiative_flux(x, t, T)
        h = of_time(self.h, t)
        return g + h * (np.asarray(T, dtype=float) - of_time(self.t_inf, t)), dg + h

    def slope_bound(self, x, t, lo, hi):
        return np.full(x.shape[0], of_time(self.h, t) + self.radiative_slope_bound(t, lo, hi))

    def time_dependent(self):
        varies = any(callable(v) for v in (self.h, self.t_inf, self.emissivity, self.t_surroundings))
        return varies, callable(self.h) or callable(self.emissivity)

    def imposed(self, x, t):
        return np.array([of_time(self.t_inf, t), of_time(self.t_surroundings, t)])

    def ambient(self, t):
        return np.array([of_time(self.t_inf, t), of_time(self.t_surroundings, t)])

    @classmethod
    def from_case(cls, read: CaseReader) -> "ConvectionRadiation":
        h = read.time("h")
        if not callable(h) and h < 0:
            raise read.fail("h", f"must not be negative, got {h:g}")
        emissivity, t_sur, unit = cls.read_radiation(read, surroundings=False)
        return cls(h, read.time("t_inf"), emissivity, t_sur, unit)


for _cls in (Radiation, ConvectionRadiation):
    register_condition(_cls)
