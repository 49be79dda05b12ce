"""The exact solutions a case file can name (``exact = "plate"`` or an ``[exact]`` table).

:data:`EXACT_SOLUTIONS` maps each name to a builder, the dimensions it applies to and a
one-line description. A builder reads its parameters from the ``exact`` table and infers the
ones not given from the validated case (the diffusivity from constant ``rho``, ``cp``, ``k``;
wall temperatures from constant Dirichlet walls; ...), so that ``exact = "plate"`` is enough for
the paper's plate. The formulas are :mod:`fossph.reference.exact`'s; :func:`exact_solution`
turns the ``exact`` key into an :class:`ExactSolution` or refuses it, naming the field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import InputError
from ..reference import exact
from .expressions import Expression
from .schema import check_keys, describe, fail, is_number, number, per_axis, string, table

__all__ = ["ExactSolution", "EXACT_SOLUTIONS", "CaseData", "Builder", "ExactDoesNotFit", "exact_solution",
           "require_unit_domain", "diffusivity", "dirichlet_constant"]

#: ``T(x, t)`` with x (m, dim) -> (m,)
Field = Callable[[np.ndarray, float], np.ndarray]


class CaseData(Protocol):
    """What the builders read from a validated case (:class:`fossph.app.case.CaseFile` has it)."""

    @property
    def dim(self) -> int: ...
    @property
    def lower(self) -> list[float]: ...
    @property
    def upper(self) -> list[float]: ...
    @property
    def shape_domain(self) -> object | None: ...
    @property
    def diffusivity(self) -> float | None: ...
    @property
    def boundary_specs(self) -> dict[str, dict]: ...
    @property
    def initial(self) -> float | Expression: ...
    @property
    def k_polynomial(self) -> list[list[float]] | None: ...

    def domain_text(self) -> str: ...


#: ``builder(params, case, field)`` -> (the field ``T(x, t)``, whether it is steady)
Builder = Callable[[dict, CaseData, str], tuple[Field, bool]]


@dataclass(frozen=True)
class ExactSolution:
    """An exact solution of a case: ``func(x, t)`` with x (m, dim) -> (m,); ``steady`` if it ignores t."""

    name: str
    func: Field
    steady: bool = False

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.asarray(self.func(np.asarray(x, dtype=float), float(t)), dtype=float)

    @property
    def label(self) -> str:
        return "steady exact" if self.steady else "exact"


# -- helpers of the builders: what a new solution needs to check and infer
def require_unit_domain(case: CaseData, field: str, name: str) -> None:
    """Refuse (naming ``field``) a case whose domain is not the unit interval / square / cube."""
    if case.shape_domain is not None or any(lo != 0.0 or hi != 1.0 for lo, hi in zip(case.lower, case.upper)):
        raise fail(field, f"{name!r} is posed on the unit {['interval', 'square', 'cube'][case.dim - 1]} "
                          f"[0, 1]^{case.dim}, but the domain is {case.domain_text()}")


def diffusivity(params: dict, case: CaseData, field: str) -> float:
    """``<field>.diffusivity`` if given, else k / (rho cp) of a case where those are one constant."""
    if "diffusivity" in params:
        return number(params["diffusivity"], f"{field}.diffusivity", positive=True)
    if case.diffusivity is None:
        raise fail(f"{field}.diffusivity", "cannot be inferred (k, rho or cp is not one constant): give it")
    return case.diffusivity


def dirichlet_constant(case: CaseData, wall: str, field: str, key: str) -> float:
    """The temperature of ``wall`` when it is a constant Dirichlet wall (else ``<field>.<key>`` is needed)."""
    spec = case.boundary_specs.get(wall, {})
    value = spec.get("value")
    if spec.get("type") != "dirichlet" or not is_number(value):
        raise fail(f"{field}.{key}", f"cannot be inferred (wall {wall} is not a constant Dirichlet wall): give it")
    return float(value)


# -- the builders
def _exact_linear_1d(p: dict, case: CaseData, field: str) -> tuple[Field, bool]:
    check_keys(p, field, ("solution", "diffusivity"))
    require_unit_domain(case, field, "linear-1d")
    d = diffusivity(p, case, field)
    return lambda x, t: exact.linear_1d(x[:, 0], d * t), False


def _exact_plate(p: dict, case: CaseData, field: str) -> tuple[Field, bool]:
    check_keys(p, field, ("solution", "t_top", "t_side", "t_init", "diffusivity"))
    require_unit_domain(case, field, "plate")
    d = diffusivity(p, case, field)
    top = (number(p["t_top"], f"{field}.t_top") if "t_top" in p
           else dirichlet_constant(case, "ymax", field, "t_top"))
    if "t_side" in p:
        side = number(p["t_side"], f"{field}.t_side")
    else:
        sides = {dirichlet_constant(case, w, field, "t_side") for w in ("xmin", "xmax", "ymin")}
        if len(sides) != 1:
            raise fail(f"{field}.t_side", "cannot be inferred: walls xmin, xmax, ymin differ; give it")
        side = sides.pop()
    if "t_init" in p:
        init = number(p["t_init"], f"{field}.t_init")
    elif isinstance(case.initial, float):
        init = case.initial
    else:
        raise fail(f"{field}.t_init", "cannot be inferred (initial.T is not a constant): give it")
    return lambda x, t: exact.plate(x[:, 0], x[:, 1], t, top, side, init, d), False


def _exact_kirchhoff(p: dict, case: CaseData, field: str) -> tuple[Field, bool]:
    check_keys(p, field, ("solution", "theta", "beta", "gamma", "t_left", "t_right"))
    require_unit_domain(case, field, "kirchhoff-1d")
    coef = {}
    for i, key in enumerate(("theta", "beta", "gamma")):
        if key in p:
            coef[key] = number(p[key], f"{field}.{key}")
        elif case.k_polynomial is not None:
            coef[key] = case.k_polynomial[i][0]
        else:
            raise fail(f"{field}.{key}", "cannot be inferred (material.k is not a polynomial): give it")
    left = (number(p["t_left"], f"{field}.t_left") if "t_left" in p
            else dirichlet_constant(case, "xmin", field, "t_left"))
    right = (number(p["t_right"], f"{field}.t_right") if "t_right" in p
             else dirichlet_constant(case, "xmax", field, "t_right"))
    return (lambda x, t: exact.kirchhoff_steady_1d(x[:, 0], coef["theta"], coef["beta"], coef["gamma"],
                                                   left, right)), True


def _exact_sine_mode(p: dict, case: CaseData, field: str) -> tuple[Field, bool]:
    check_keys(p, field, ("solution", "diffusivity", "wavenumbers"))
    require_unit_domain(case, field, "sine-mode")
    d = diffusivity(p, case, field)
    m = (per_axis(p["wavenumbers"], f"{field}.wavenumbers", case.dim, number) if "wavenumbers" in p
         else [1.0] * case.dim)
    return lambda x, t: exact.sine_mode(x, t, d, m), False


def _exact_convective(p: dict, case: CaseData, field: str) -> tuple[Field, bool]:
    check_keys(p, field, ("solution", "H", "t_inf", "amplitudes"), required=("H", "t_inf"))
    require_unit_domain(case, field, "convective-1d")
    H = number(p["H"], f"{field}.H", positive=True)
    t_inf = number(p["t_inf"], f"{field}.t_inf")
    given = p.get("amplitudes", [])
    if not isinstance(given, list):
        raise fail(f"{field}.amplitudes", f"expected an array of numbers, got {describe(given)}")
    amps = [number(a, f"{field}.amplitudes[{i}]") for i, a in enumerate(given)]
    return lambda x, t: exact.convective_1d(x[:, 0], t, H, t_inf, amps), False


#: name -> (builder, dimensions it applies to, one-line description)
EXACT_SOLUTIONS: dict[str, tuple[Builder, tuple[int, ...], str]] = {
    "linear-1d": (_exact_linear_1d, (1,), "the paper's case 1: T(0)=0, T(1)=1, T(x,0)=0 (series, eq. 21)"),
    "plate": (_exact_plate, (2,), "unit square, top wall t_top, other walls t_side, T(x,0)=t_init"),
    "kirchhoff-1d": (_exact_kirchhoff, (1,), "steady state of k(T)=theta+beta T+gamma T^2 (Kirchhoff)"),
    "sine-mode": (_exact_sine_mode, (1, 2, 3), "prod sin(m_a pi x_a) exp(-pi^2 |m|^2 D t), T=0 walls"),
    "convective-1d": (_exact_convective, (1,), "T(0)=0, -T_x(1)=H (T(1)-t_inf), eigenmode amplitudes"),
}


class ExactDoesNotFit(InputError):
    """An inferred exact solution that an edited case no longer satisfies."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def exact_solution(spec: Any, case: CaseData, lenient: bool = False) -> ExactSolution | None:
    """The solution the ``exact`` key names (a name, or a table with ``solution``), None if absent.

    Raises :class:`~fossph.errors.InputError` naming ``exact`` or ``exact.<key>`` when the name is
    unknown, the case has another dimension, or a parameter is wrong or cannot be inferred. With
    ``lenient`` (a case edited by ``--set`` that left ``exact`` alone), an error of the parameters
    is raised as :class:`ExactDoesNotFit` instead, so that the caller can drop the solution.
    """
    if spec is None:
        return None
    if isinstance(spec, str):
        params: dict = {"solution": spec}
    else:
        params = table(spec, "exact")
        if "solution" not in params:
            raise fail("exact.solution", f"missing (this key is required); solutions: "
                                         f"{', '.join(EXACT_SOLUTIONS)}")
    name = string(params["solution"], "exact" if isinstance(spec, str) else "exact.solution",
                  tuple(EXACT_SOLUTIONS))
    builder, dims, _ = EXACT_SOLUTIONS[name]
    if case.dim not in dims:
        raise fail("exact", f"{name!r} is a {'/'.join(map(str, dims))}D solution; this case is {case.dim}D")
    try:
        func, steady = builder(params, case, "exact")
    except InputError as err:
        if lenient:
            raise ExactDoesNotFit(str(err)) from None
        raise
    return ExactSolution(name, func, steady)
