"""The wall-condition protocol and the one table of condition types.

A wall condition is a class derived from :class:`Condition` that fixes, on the particles of a
wall, either the temperature (the *held* kind, :class:`~fossph.conditions.affine.Dirichlet`) or
the outward normal heat flux as a function of position, time and temperature,
``q.n = g(x, t, T)``, with its derivative ``dg/dT``. Everything that consumes walls
(:class:`fossph.boundary.BoundarySet`, the stability checks, EFG, the MPI model, the case-file
parser) reads the condition through this protocol and the table kept by
:func:`register_condition`; none of them names a condition class.

Affine conditions (:class:`AffineCondition`) are the special case ``g = alpha(x, t) + beta(x, t) T``.
A condition nonlinear in T enters the particle schemes through its linearisation at the current
field, ``beta = dg/dT``, ``alpha = g - beta T`` (exact at that field: explicit rates are exact,
and the implicit integrators' Newton iterations get the true Jacobian); see docs/method.md
(wall conditions) and docs/extending.md (adding one).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import ClassVar, Protocol

import numpy as np

from ..errors import InputError, NumericalError

__all__ = ["Condition", "AffineCondition", "TowardsAmbient", "CaseReader", "WallTemperatureError", "register_condition",
           "condition_types", "evaluate", "of_time", "check_number"]

Value = float | Callable


def evaluate(value, x: np.ndarray, t: float) -> np.ndarray:
    """A constant, or ``value(x, t)`` with x of shape (m, dim), broadcast to (m,)."""
    if callable(value):
        out = np.asarray(value(x, t), dtype=float)
    else:
        out = np.asarray(value, dtype=float)
    return np.broadcast_to(out, (x.shape[0],))


def of_time(value, t: float) -> float:
    """A constant, or ``value(t)``, as a float."""
    return float(value(t)) if callable(value) else float(value)


def check_number(name: str, value, positive: bool = False) -> None:
    """Refuse (one-line :class:`InputError` naming ``name``) a value that is neither a callable
    nor a finite number (non-negative with ``positive``)."""
    if callable(value):
        return
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number or a callable, got {value!r}") from None
    if not np.isfinite(v) or (positive and v < 0):
        raise InputError(f"{name} must be {'non-negative and ' if positive else ''}finite, got {value!r}")


class CaseReader(Protocol):
    """What a condition's :meth:`Condition.from_case` reads a ``[boundary.<wall>]`` table with.

    The case-file layer (:mod:`fossph.app.case`) provides it: the type name and the keys have been
    checked against the class's :attr:`Condition.keys` / :attr:`Condition.required` already, and
    each reader names the field (``boundary.<wall>.<key>``) in its one-line messages."""

    #: the dotted name of the table, ``boundary.<wall>``
    field: str

    def space_time(self, key: str, default: float | None = None) -> float | Callable:
        """A number or an expression of the coordinates and t, as ``f(x, t)`` (x of shape (m, dim))."""
        ...

    def time(self, key: str, default: float | None = None) -> float | Callable:
        """A number or an expression of t, as ``f(t)``."""
        ...

    def number(self, key: str, default: float | None = None, positive: bool = False) -> float:
        """A plain number."""
        ...

    def fail(self, key: str, message: str) -> InputError:
        """The one-line error ``boundary.<wall>.<key>: message`` (to raise)."""
        ...

    def given(self, key: str) -> bool:
        """Whether the table holds ``key`` (for an optional key without a numeric default)."""
        ...

    def temperature_unit(self) -> str:
        """The case's temperature unit, ``"C"`` or ``"K"`` (``[units] temperature``), for a
        condition that needs absolute temperatures; a missing or other unit raises the one-line
        error naming ``units.temperature``."""
        ...


class WallTemperatureError(NumericalError):
    """A wall condition met a temperature it cannot take (below absolute zero at a radiating wall):
    the one-line numerical failure. ``index`` is the offending point among those the condition was
    given; :class:`fossph.boundary.BoundarySet` re-raises it naming the wall and the particle
    (:meth:`at_wall`)."""

    def __init__(self, index: int, detail: str):
        super().__init__(detail)
        self.index, self.detail = int(index), detail

    def at_wall(self, wall: str, particle: int) -> "WallTemperatureError":
        """The same failure, naming the wall and the particle."""
        return WallTemperatureError(self.index, f"wall '{wall}', particle {particle}: {self.detail}")


class Condition:
    """The wall-condition protocol (derive from it, then :func:`register_condition` the class).

    Class attributes: :attr:`type_name` (the case file's ``type``), :attr:`keys` /
    :attr:`required` (its other keys), :attr:`held` (True for the held-value kind, which provides
    :meth:`values`), :attr:`linear` (whether ``q.n`` is affine in T). A flux-type condition
    provides :meth:`flux`; :meth:`time_dependent`, :meth:`imposed` and :meth:`ambient` describe it
    to the stability checks.
    """

    type_name: ClassVar[str] = ""
    keys: ClassVar[tuple[str, ...]] = ()
    required: ClassVar[tuple[str, ...]] = ()
    held: ClassVar[bool] = False
    linear: ClassVar[bool] = True
    #: samples of [lo, hi] where :meth:`slope_bound` looks for the largest dg/dT
    SAMPLES: ClassVar[int] = 9

    # -- the flux-type kind -----------------------------------------------------------------
    def flux(self, x: np.ndarray, t: float, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(g, dg/dT)`` (m,) each: the outward normal heat flux ``q.n`` [W/m^2] at the wall points
        ``x`` (m, dim), time ``t`` and temperatures ``T`` (m,), and its derivative in T."""
        raise NotImplementedError(f"{type(self).__name__} gives no wall flux")

    def coefficients(self, x: np.ndarray, t: float, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The linearisation ``q.n ~ alpha + beta T`` at ``T``: ``beta = dg/dT``, ``alpha = g - beta T``."""
        g, dg = self.flux(x, t, T)
        return np.asarray(g, dtype=float) - np.asarray(dg, dtype=float) * T, np.asarray(dg, dtype=float)

    def frozen(self, x: np.ndarray, t: float, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
        """The linearisation without a field (the stable-step estimate's frozen operator): ``beta``
        the largest dg/dT over temperatures in ``[lo, hi]`` (:meth:`slope_bound`), ``alpha``
        completing the linearisation at the middle of the range."""
        beta = self.slope_bound(x, t, lo, hi)
        mid = np.full(x.shape[0], 0.5 * (lo + hi))
        g, _ = self.flux(x, t, mid)
        return np.asarray(g, dtype=float) - beta * mid, beta

    def slope_bound(self, x: np.ndarray, t: float, lo: float, hi: float) -> np.ndarray:
        """The largest ``dg/dT`` (m,) over temperatures in ``[lo, hi]``, sampled at :attr:`SAMPLES`
        points (exact for a slope linear in T, such as an h(T) linear in T; a condition may give
        its own bound)."""
        best = np.full(x.shape[0], -np.inf)
        for T in np.linspace(lo, hi, self.SAMPLES if hi > lo else 1):
            _, dg = self.flux(x, t, np.full(x.shape[0], T))
            best = np.maximum(best, np.broadcast_to(np.asarray(dg, dtype=float), best.shape))
        return best

    def time_dependent(self) -> tuple[bool, bool]:
        """Whether ``(alpha, beta)`` of the linearisation depend on t (the held kind: whether its
        values do, and False)."""
        return False, False

    def imposed(self, x: np.ndarray, t: float) -> np.ndarray:
        """The temperatures this wall imposes at time t besides held values (an ambient T_inf, ...),
        for the temperature range of :meth:`fossph.HeatModel.temperature_range`."""
        return np.zeros(0)

    def ambient(self, t: float) -> np.ndarray | None:
        """The temperatures the wall drives the field towards (for the maximum principle of the
        data-range check, :class:`fossph.stability.step.DataRange`), or None where it adds heat of
        its own (then no maximum principle bounds the solution)."""
        return np.zeros(0)

    def notes(self) -> list[str]:
        """Lines ``fossph check`` prints about this wall (how it reads the temperatures, ...); none
        by default."""
        return []

    # -- the held kind ----------------------------------------------------------------------------
    def values(self, x: np.ndarray, t: float) -> np.ndarray:
        """The held temperatures (m,) at the wall points ``x`` (m, dim) and time ``t``."""
        raise NotImplementedError(f"{type(self).__name__} holds no temperature")

    # -- case files --------------------------------------------------------------------------------
    @classmethod
    def from_case(cls, read: CaseReader) -> "Condition":
        """The condition of a ``[boundary.<wall>]`` table whose ``type`` is :attr:`type_name`."""
        raise NotImplementedError(f"{cls.__name__} cannot be read from a case file")


class TowardsAmbient:
    """Mixin of a convective wall, which draws the field towards its ambient temperature ``t_inf``
    (a number or a function of t): the temperature it imposes and its ambient are ``t_inf``."""

    t_inf: Value

    def imposed(self, x, t):
        return np.atleast_1d(of_time(self.t_inf, t))

    def ambient(self, t):
        return np.atleast_1d(of_time(self.t_inf, t))


class AffineCondition(Condition):
    """A flux-type condition affine in T: ``q.n = alpha(x, t) + beta(x, t) T`` (:meth:`affine`)."""

    def affine(self, x: np.ndarray, t: float) -> tuple[np.ndarray | float, np.ndarray | float]:
        """``(alpha, beta)``, each a number or (m,)."""
        raise NotImplementedError

    def flux(self, x, t, T):
        alpha, beta = self.affine(x, t)
        m = x.shape[0]
        beta = np.broadcast_to(np.asarray(beta, dtype=float), (m,))
        return np.broadcast_to(np.asarray(alpha, dtype=float), (m,)) + beta * T, beta

    def coefficients(self, x, t, T=None):
        return self.affine(x, t)

    def frozen(self, x, t, lo, hi):
        return self.affine(x, t)

    def slope_bound(self, x, t, lo, hi):
        return np.broadcast_to(np.asarray(self.affine(x, t)[1], dtype=float), (x.shape[0],))


_TYPES: dict[str, type[Condition]] = {}


def register_condition(cls: type[Condition]) -> type[Condition]:
    """Enter a condition class in the one table of wall conditions, under ``cls.type_name`` (its
    case-file ``type``); returns the class, so it also serves as a decorator. Registering a class
    again, or a new version of it (same module and name: a reloaded plugin), replaces the entry;
    another class under a taken name is refused."""
    if not (isinstance(cls, type) and issubclass(cls, Condition)):
        raise InputError(f"register_condition: {cls!r} is not a subclass of fossph.boundary.Condition")
    name = cls.type_name
    if not isinstance(name, str) or not name:
        raise InputError(f"register_condition: {cls.__name__} has no type_name (its case-file type)")
    old = _TYPES.get(name)
    if old is not None and old is not cls and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                                     cls.__qualname__):
        raise InputError(f"register_condition: type {name!r} is taken by {old.__module__}.{old.__qualname__}")
    for key in (*cls.keys, *cls.required):
        if key == "type":
            raise InputError(f"register_condition: {cls.__name__}.keys must not name 'type' (it is implied)")
    if not set(cls.required) <= set(cls.keys):
        raise InputError(f"register_condition: {cls.__name__}.required names keys not in {cls.__name__}.keys")
    _TYPES[name] = cls
    return cls


def condition_types() -> Mapping[str, type[Condition]]:
    """The registered condition classes by case-file type name (a read-only view, in order of
    registration)."""
    return MappingProxyType(_TYPES)
