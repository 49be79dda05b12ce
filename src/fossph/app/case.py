"""Case files: a TOML description of a problem, validated and turned into fossph core objects.

The schema is documented key by key in ``docs/case-format.md``.  In short::

    name, description, exact                      top-level keys
    [domain]      type, lower, upper, n | spacing
    [particles]   smoothing, kernel, grading, jitter, seed, volume
    [scheme]      name
    [efg]         basis, support, quadrature, nitsche (the EFG method instead of a particle scheme)
    [material]    rho, cp, k
    [source]      G
    [initial]     T
    [boundary.<wall>]  type = dirichlet | flux | robin | convection, value / b / h / t_inf
    [time]        end, dt, integrator, safety, output | every
    [probes]      <name> = [x, y, z]
    [reference.<probe>]  label, times, values
    [output]      vtk, plots, animation, checkpoint_every, probe_every

:class:`CaseFile` validates everything that needs no particles when it is built (so a bad
file fails in milliseconds, before any assembly) and raises :class:`~fossph.errors.InputError`
whose one-line message starts with the dotted name of the offending field
(``material.k.theta: must be positive, got -1``).  Unknown keys get a "did you mean"
suggestion.  :meth:`CaseFile.build` then assembles a :class:`fossph.cases.Case`.

Numbers are accepted wherever an expression is; expressions are parsed by
:class:`fossph.io.expressions.Expression` (never ``eval``).
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import boundary as bc
from .. import cases, geometry, operators
from ..errors import InputError, NumericalError, ParticleError, StabilityError
from ..kernels import KERNELS
from ..material import Conductivity, Material
from ..model import HeatModel
from ..operators.fourth import STENCILS as FOURTH_STENCILS
from ..particles import Particles
from ..reference import exact
from ..runner import Simulation
from ..stepping import EXPLICIT, INTEGRATORS, solvers
from ..stepping import compiled as fast
from .expressions import Expression, suggest

__all__ = ["CaseFile", "OutputOptions", "Reference", "ExactSolution", "EXACT_SOLUTIONS", "list_examples",
           "example_path", "dump_toml", "apply_overrides", "parse_override"]

AXES = "xyz"
DOMAIN_TYPES = {"interval": 1, "rectangle": 2, "box": 3, "polygon": 2, "extrusion": 3, "surface": 3}
#: domain types built by :mod:`fossph.shapes` (needs the ``geometry`` extra)
SHAPE_TYPES = ("polygon", "extrusion", "surface")
BOUNDARY_KEYS = {
    "dirichlet": ("type", "value"),
    "flux": ("type", "value"),
    "robin": ("type", "b"),
    "convection": ("type", "h", "t_inf"),
}
SECTIONS = ("name", "description", "exact", "domain", "particles", "scheme", "efg", "material", "source",
            "initial", "boundary", "time", "probes", "reference", "output", "units")
#: keys of the optional ``[units]`` table (plain text for axis labels, e.g. length = "m")
UNIT_KEYS = ("length", "time", "temperature")
GRADINGS = ("uniform", "sine")
VOLUMES = ("spacing", "number_density")
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")
_PROBE_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
_MAX_OUTPUTS = 100_000


def _choices() -> dict[str, tuple[str, ...]]:
    """Names the core accepts (looked up, so new schemes and integrators appear here by themselves)."""
    return {
        "scheme": tuple(operators.MODEL_SCHEMES),
        "integrator": tuple(INTEGRATORS),
        "backend": tuple(fast.BACKENDS),
        "solver": tuple(solvers.SOLVERS),
    }


# --------------------------------------------------------------------------- small validators
def _describe(v: Any) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, (int, float)):
        return f"number {v!r}"
    if isinstance(v, str):
        text = v if len(v) <= 40 else v[:37] + "..."
        return f"string {text!r}"
    if isinstance(v, list):
        text = json.dumps(v, default=str)
        return f"array {text if len(text) <= 40 else text[:37] + '...'}"
    if isinstance(v, dict):
        return "table {" + ", ".join(list(v)[:4]) + (", ..." if len(v) > 4 else "") + "}"
    return type(v).__name__


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _fail(field: str, message: str) -> InputError:
    return InputError(f"{field}: {message}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _table(v: Any, field: str) -> dict:
    if not isinstance(v, dict):
        raise _fail(field, f"expected a table, got {_describe(v)}")
    return v


def _check_keys(table: dict, path: str, allowed: Sequence[str], required: Sequence[str] = (),
                what: str = "key") -> None:
    for key in table:
        if key not in allowed:
            hint = suggest(key, allowed)
            if path and "." not in path and key in ("name", "description", "exact"):
                hint = f" (the top-level key {key!r} must come before the first [section] in TOML)"
            raise _fail(_join(path, key), f"unknown {what}{hint}; allowed: {', '.join(allowed)}")
    for key in required:
        if key not in table:
            raise _fail(_join(path, key), "missing (this key is required)")


def _number(v: Any, field: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if not _is_number(v):
        raise _fail(field, f"expected a number, got {_describe(v)}")
    x = float(v)
    if not np.isfinite(x):
        raise _fail(field, f"must be finite, got {v!r}")
    if positive and x <= 0:
        raise _fail(field, f"must be positive, got {v!r}")
    if nonnegative and x < 0:
        raise _fail(field, f"must not be negative, got {v!r}")
    return x


def _integer(v: Any, field: str, minimum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(field, f"expected an integer, got {_describe(v)}")
    if minimum is not None and v < minimum:
        raise _fail(field, f"must be an integer >= {minimum}, got {v}")
    return int(v)


def _string(v: Any, field: str, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise _fail(field, f"expected a string, got {_describe(v)}")
    if choices is not None and v not in choices:
        raise _fail(field, f"unknown value {v!r}{suggest(v, choices)}; choose one of {', '.join(choices)}")
    return v


def _boolean(v: Any, field: str) -> bool:
    if not isinstance(v, bool):
        raise _fail(field, f"expected true or false, got {_describe(v)}")
    return v


def _per_axis(v: Any, field: str, dim: int, convert: Callable[[Any, str], Any]) -> list:
    """A scalar (repeated on every axis) or a list of exactly ``dim`` entries."""
    if isinstance(v, list):
        if len(v) != dim:
            raise _fail(field, f"expected one value or {dim} values (one per axis), got {len(v)}")
        return [convert(item, f"{field}[{a}]") for a, item in enumerate(v)]
    return [convert(v, field)] * dim


def _expression(v: Any, field: str, variables: Sequence[str]) -> float | Expression:
    """A number, or an :class:`Expression` in ``variables`` (a constant expression becomes a number)."""
    if _is_number(v):
        return _number(v, field)
    if not isinstance(v, str):
        raise _fail(field, f"expected a number or an expression string, got {_describe(v)}")
    expr = Expression(v, variables=variables, field=field)
    if expr.is_constant:
        value = float(expr.finite())
        return value
    return expr


#: largest smoothing factor h/d a case file may ask for (growing modes start at 1.2-1.5 already)
MAX_SMOOTHING = 5.0
#: deepest nesting of tables and arrays a case file may have (the schema needs 4)
MAX_NESTING = 16


def _check_nesting(data: Any) -> None:
    """Refuse absurdly nested arrays / tables, naming the key where it happens (no recursion)."""
    stack = [(data, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if depth > MAX_NESTING:
            raise _fail(path or "case", f"arrays or tables nested more than {MAX_NESTING} levels deep")
        if isinstance(node, dict):
            stack.extend((v, _join(path, str(k)), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node[:1000]))


_CONTROL_RE = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")


def _plain_text(v: Any, field: str) -> str:
    """A string for the terminal: control characters (escape sequences, newlines) are refused."""
    text = _string(v, field)
    bad = _CONTROL_RE.search(text)
    if bad:
        raise _fail(field, f"contains the control character U+{ord(bad.group()):04X} at position "
                           f"{bad.start()}; use plain text on one line")
    return text


# --------------------------------------------------------------------------- examples
def _examples_dir():
    return resources.files("fossph") / "examples"


def list_examples() -> dict[str, str]:
    """Names of the shipped example cases with their one-line descriptions (sorted by name)."""
    out = {}
    for entry in sorted(_examples_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            try:
                data = tomllib.loads(entry.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError:  # pragma: no cover - shipped files are tested
                data = {}
            out[entry.name[:-5]] = str(data.get("description", ""))
    return out


def example_path(name: str):
    """The shipped file of example ``name`` (a :mod:`importlib.resources` traversable)."""
    names = list_examples()
    if name not in names:
        raise InputError(f"unknown example {name!r}{suggest(name, names)}; examples: {', '.join(names)}")
    return _examples_dir() / f"{name}.toml"


# --------------------------------------------------------------------------- overrides and TOML output
def parse_override(text: str) -> tuple[list[str], Any]:
    """``"domain.n=41"`` -> (["domain", "n"], 41). The value is read as TOML, else taken as a string."""
    if "=" not in text:
        raise InputError(f"--set {text!r}: expected KEY=VALUE, e.g. --set domain.n=41")
    key, raw = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(_PROBE_RE.fullmatch(p) for p in parts):
        raise InputError(f"--set {text!r}: {key.strip()!r} is not a dotted key such as time.end")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return parts, value


#: prefix of an override that removes a key (``--unset exact`` is stored as ``"~exact"``)
UNSET = "~"


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    """A deep copy of ``data`` with each ``KEY=VALUE`` of ``overrides`` applied (``~KEY`` removes KEY).

    Setting ``domain.n`` removes ``domain.spacing`` and the other way round (they are alternatives).
    """
    out = json.loads(json.dumps(data))
    for text in overrides:
        if text.startswith(UNSET):
            key = text[len(UNSET):].strip()
            parts = key.split(".")
            if not all(_PROBE_RE.fullmatch(p) for p in parts):
                raise InputError(f"--unset {key!r}: not a dotted key such as exact or time.dt")
            node = out
            for depth, part in enumerate(parts[:-1]):
                node = node.get(part) if isinstance(node, dict) else None
                if not isinstance(node, dict):
                    raise InputError(f"--unset {key}: the case has no table {'.'.join(parts[:depth + 1])}")
            if not isinstance(node, dict) or parts[-1] not in node:
                raise InputError(f"--unset {key}: the case has no such key")
            del node[parts[-1]]
            continue
        parts, value = parse_override(text)
        node = out
        for depth, key in enumerate(parts[:-1]):
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise InputError(f"--set {text!r}: {'.'.join(parts[:depth + 1])} is not a table")
        node[parts[-1]] = value
        if parts[:1] == ["domain"] and len(parts) == 2 and parts[1] in ("n", "spacing"):
            node.pop("spacing" if parts[1] == "n" else "n", None)  # the one given replaces the other
    return out


def _override_text(overrides: Sequence[str]) -> str:
    return " ".join(f"--unset {o[len(UNSET):]}" if o.startswith(UNSET) else f"--set {o}" for o in overrides)


def _reconcile(data: dict, overrides: Sequence[str]) -> list[str]:
    """Make an edited case consistent where the edit implies it; returns notes saying what changed.

    A new ``time.end`` (without a new ``time.output``) drops the output times beyond it.
    """
    notes: list[str] = []
    keys = {o[len(UNSET):] if o.startswith(UNSET) else o.split("=", 1)[0].strip() for o in overrides}
    time = data.get("time")
    if "time.end" in keys and "time.output" not in keys and isinstance(time, dict):
        end, out = time.get("end"), time.get("output")
        if _is_number(end) and isinstance(out, list) and all(_is_number(v) for v in out):
            tol = 1e-12 * abs(end)
            kept = [v for v in out if v <= end + tol]
            if len(kept) < len(out):
                dropped = [v for v in out if v > end + tol]
                time["output"] = kept
                notes.append(f"time.output: {len(dropped)} output time(s) beyond time.end = {end:g} dropped "
                             f"({', '.join(f'{v:g}' for v in dropped[:6])}{', ...' if len(dropped) > 6 else ''})")
    return notes


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_\-]+", key) else json.dumps(key, ensure_ascii=False)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not np.isfinite(v):
            return ("-inf" if v < 0 else "inf") if np.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict, header: str = "") -> str:
    """TOML text for a case dictionary (tables, arrays, numbers, strings, booleans)."""
    lines = [f"# {line}" for line in header.splitlines()]

    def emit(path: str, table: dict) -> None:
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        if path and (plain or not subs):
            lines.append(f"\n[{path}]")
        for k, v in plain.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs.items():
            emit(_join(path, _toml_key(k)), v)

    emit("", data)
    return "\n".join(lines).lstrip("\n") + "\n"


# --------------------------------------------------------------------------- exact solutions
@dataclass(frozen=True)
class ExactSolution:
    """An exact solution of a case: ``func(x, t)`` with x (m, dim) -> (m,); ``steady`` if it ignores t."""

    name: str
    func: Callable[[np.ndarray, float], np.ndarray]
    steady: bool = False

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.asarray(self.func(np.asarray(x, dtype=float), float(t)), dtype=float)

    @property
    def label(self) -> str:
        return "steady exact" if self.steady else "exact"


def _unit_domain(case: "CaseFile", field: str, name: str) -> None:
    if case.shape_domain is not None or any(lo != 0.0 or hi != 1.0 for lo, hi in zip(case.lower, case.upper)):
        raise _fail(field, f"{name!r} is posed on the unit {['interval', 'square', 'cube'][case.dim - 1]} "
                           f"[0, 1]^{case.dim}, but the domain is {case.domain_text()}")


def _diffusivity(params: dict, case: "CaseFile", field: str) -> float:
    if "diffusivity" in params:
        return _number(params["diffusivity"], f"{field}.diffusivity", positive=True)
    if case.diffusivity is None:
        raise _fail(f"{field}.diffusivity", "cannot be inferred (k, rho or cp is not one constant): give it")
    return case.diffusivity


def _dirichlet_constant(case: "CaseFile", wall: str, field: str, key: str) -> float:
    spec = case.boundary_specs.get(wall, {})
    value = spec.get("value")
    if spec.get("type") != "dirichlet" or not _is_number(value):
        raise _fail(f"{field}.{key}", f"cannot be inferred (wall {wall} is not a constant Dirichlet wall): give it")
    return float(value)


def _exact_linear_1d(p: dict, case: "CaseFile", field: str):
    _check_keys(p, field, ("solution", "diffusivity"))
    _unit_domain(case, field, "linear-1d")
    d = _diffusivity(p, case, field)
    return lambda x, t: exact.linear_1d(x[:, 0], d * t), False


def _exact_plate(p: dict, case: "CaseFile", field: str):
    _check_keys(p, field, ("solution", "t_top", "t_side", "t_init", "diffusivity"))
    _unit_domain(case, field, "plate")
    d = _diffusivity(p, case, field)
    top = (_number(p["t_top"], f"{field}.t_top") if "t_top" in p
           else _dirichlet_constant(case, "ymax", field, "t_top"))
    if "t_side" in p:
        side = _number(p["t_side"], f"{field}.t_side")
    else:
        sides = {_dirichlet_constant(case, w, field, "t_side") for w in ("xmin", "xmax", "ymin")}
        if len(sides) != 1:
            raise _fail(f"{field}.t_side", "cannot be inferred: walls xmin, xmax, ymin differ; give it")
        side = sides.pop()
    if "t_init" in p:
        init = _number(p["t_init"], f"{field}.t_init")
    elif isinstance(case.initial, float):
        init = case.initial
    else:
        raise _fail(f"{field}.t_init", "cannot be inferred (initial.T is not a constant): give it")
    return lambda x, t: exact.plate(x[:, 0], x[:, 1], t, top, side, init, d), False


def _exact_kirchhoff(p: dict, case: "CaseFile", field: str):
    _check_keys(p, field, ("solution", "theta", "beta", "gamma", "t_left", "t_right"))
    _unit_domain(case, field, "kirchhoff-1d")
    coef = {}
    for i, key in enumerate(("theta", "beta", "gamma")):
        if key in p:
            coef[key] = _number(p[key], f"{field}.{key}")
        elif case.k_polynomial is not None:
            coef[key] = case.k_polynomial[i][0]
        else:
            raise _fail(f"{field}.{key}", "cannot be inferred (material.k is not a polynomial): give it")
    left = (_number(p["t_left"], f"{field}.t_left") if "t_left" in p
            else _dirichlet_constant(case, "xmin", field, "t_left"))
    right = (_number(p["t_right"], f"{field}.t_right") if "t_right" in p
             else _dirichlet_constant(case, "xmax", field, "t_right"))
    return (lambda x, t: exact.kirchhoff_steady_1d(x[:, 0], coef["theta"], coef["beta"], coef["gamma"],
                                                   left, right)), True


def _exact_sine_mode(p: dict, case: "CaseFile", field: str):
    _check_keys(p, field, ("solution", "diffusivity", "wavenumbers"))
    _unit_domain(case, field, "sine-mode")
    d = _diffusivity(p, case, field)
    m = (_per_axis(p["wavenumbers"], f"{field}.wavenumbers", case.dim, _number) if "wavenumbers" in p
         else [1.0] * case.dim)
    return lambda x, t: exact.sine_mode(x, t, d, m), False


def _exact_convective(p: dict, case: "CaseFile", field: str):
    _check_keys(p, field, ("solution", "H", "t_inf", "amplitudes"), required=("H", "t_inf"))
    _unit_domain(case, field, "convective-1d")
    H = _number(p["H"], f"{field}.H", positive=True)
    t_inf = _number(p["t_inf"], f"{field}.t_inf")
    amps = p.get("amplitudes", [])
    if not isinstance(amps, list):
        raise _fail(f"{field}.amplitudes", f"expected an array of numbers, got {_describe(amps)}")
    amps = [_number(a, f"{field}.amplitudes[{i}]") for i, a in enumerate(amps)]
    return lambda x, t: exact.convective_1d(x[:, 0], t, H, t_inf, amps), False


#: name -> (builder, dimensions it applies to, one-line description)
EXACT_SOLUTIONS: dict[str, tuple[Callable, tuple[int, ...], str]] = {
    "linear-1d": (_exact_linear_1d, (1,), "the paper's case 1: T(0)=0, T(1)=1, T(x,0)=0 (series, eq. 21)"),
    "plate": (_exact_plate, (2,), "unit square, top wall t_top, other walls t_side, T(x,0)=t_init"),
    "kirchhoff-1d": (_exact_kirchhoff, (1,), "steady state of k(T)=theta+beta T+gamma T^2 (Kirchhoff)"),
    "sine-mode": (_exact_sine_mode, (1, 2, 3), "prod sin(m_a pi x_a) exp(-pi^2 |m|^2 D t), T=0 walls"),
    "convective-1d": (_exact_convective, (1,), "T(0)=0, -T_x(1)=H (T(1)-t_inf), eigenmode amplitudes"),
}


# --------------------------------------------------------------------------- the case
@dataclass(frozen=True)
class OutputOptions:
    """The ``[output]`` section."""

    vtk: bool = True
    plots: bool = True
    animation: bool = False
    checkpoint_seconds: float | None = 300.0
    checkpoint_steps: int | None = None
    probe_every: int | None = None  # None: dense (about 2000 rows over the run)


@dataclass(frozen=True)
class Reference:
    """Published values of one probe (``[reference.<probe>]``): printed beside the run."""

    label: str
    times: tuple[float, ...]
    values: tuple[float, ...]

    def at(self, t: float) -> float | None:
        for rt, v in zip(self.times, self.values):
            if abs(rt - t) <= 1e-9 * max(1.0, abs(t)):
                return v
        return None


_CHECKPOINT_RE = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)\s*(s|min|h|steps?)\s*")


def _checkpoint_every(v: Any, field: str) -> tuple[float | None, int | None]:
    """``300`` (seconds), ``"10 min"``, ``"2 h"``, ``"500 steps"``; 0 turns periodic checkpoints off."""
    if _is_number(v):
        seconds = _number(v, field, nonnegative=True)
        return (seconds or None), None
    if isinstance(v, str):
        m = _CHECKPOINT_RE.fullmatch(v)
        if m:
            amount, unit = float(m.group(1)), m.group(2)
            if unit.startswith("step"):
                if amount != int(amount):
                    raise _fail(field, f"a number of steps must be an integer, got {v!r}")
                return None, (int(amount) or None)
            return (amount * {"s": 1.0, "min": 60.0, "h": 3600.0}[unit]) or None, None
    raise _fail(field, f"expected seconds of wall time (a number, '10 min', '2 h') or '<N> steps', "
                       f"got {_describe(v)}")


class _ExactDoesNotFit(InputError):
    """An inferred exact solution that an edited case no longer satisfies."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class CaseFile:
    """A validated case file.

    Build with :meth:`load` (a path or an example name) or :meth:`from_text`.  Validation
    of everything that needs no particles happens here; :meth:`build` assembles the model.

    Attributes (validated): ``name``, ``description``, ``dim``, ``lower``/``upper``/``n``
    (per axis), ``times`` (output times, the last is ``end``), ``end``, ``dt`` (None =
    automatic), ``integrator``, ``safety``, ``probes`` (name -> point), ``references``,
    ``exact`` (:class:`ExactSolution` or None), ``output`` (:class:`OutputOptions`),
    ``data`` (the effective case dictionary), ``text`` (text to store as ``case.toml``).
    """

    def __init__(self, data: dict, text: str, origin: str = "<string>", default_name: str = "case",
                 lenient_exact: bool = False):
        self.data = data
        self.text = text
        self.origin = origin
        #: what an edit (``--set`` / ``--unset``) changed beyond the keys it named, one line each
        self.notes: list[str] = []
        self._lenient_exact = lenient_exact
        self._validate(data, default_name)

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_text(cls, text: str, origin: str = "<string>", default_name: str = "case",
                  overrides: Sequence[str] = ()) -> "CaseFile":
        """Parse TOML ``text``; ``overrides`` are ``KEY=VALUE`` strings (``--set``)."""
        text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark (Windows editors) is not TOML
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise InputError(f"invalid TOML: {err}") from None
        except RecursionError:  # tomllib recurses into nested arrays / inline tables
            raise InputError(f"invalid case file: arrays or inline tables nested more than "
                             f"{MAX_NESTING} levels deep") from None
        _check_nesting(data)
        if not overrides:
            return cls(data, text, origin, default_name)
        data = apply_overrides(data, overrides)
        notes = _reconcile(data, overrides)
        header = f"case {origin} with {_override_text(overrides)}"
        edits_exact = any((o[len(UNSET):] if o.startswith(UNSET) else o).strip().startswith("exact")
                          for o in overrides)
        try:
            case = cls(data, dump_toml(data, header=header), origin, default_name, lenient_exact=not edits_exact)
        except _ExactDoesNotFit as lapse:  # an edit the exact solution does not survive: it lapses
            notes.append(f"exact: no longer fits the edited case ({lapse.reason}); not compared")
            data.pop("exact", None)
            case = cls(data, dump_toml(data, header=header), origin, default_name)
        case.notes = notes
        return case

    @classmethod
    def load(cls, source: str | Path, overrides: Sequence[str] = ()) -> "CaseFile":
        """A case from a file path or from the name of a shipped example."""
        path = Path(source)
        if path.is_dir():
            raise InputError(f"case file {path} is a directory, not a .toml file")
        if path.is_symlink() and not path.exists():
            try:
                path.resolve(strict=True)
                why = "cannot be followed"
            except RuntimeError:  # Python 3.11: a symlink loop
                why = "is a symlink loop"
            except OSError as err:
                why = "is a symlink loop" if getattr(err, "errno", None) == 40 else "is a dangling symlink"
            raise InputError(f"case file {path} {why}")
        if path.is_file():
            try:
                text = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as err:
                raise InputError(f"cannot read case file {path}: {err}") from None
            return cls.from_text(text, str(path), path.stem, overrides)
        names = list_examples()
        if str(source) in names:
            text = example_path(str(source)).read_text(encoding="utf-8")
            return cls.from_text(text, f"example {source}", str(source), overrides)
        if path.suffix == ".toml" or path.parent != Path("."):
            raise InputError(f"case file {path} does not exist")
        raise InputError(f"unknown case {str(source)!r}: not a file and not an example"
                         f"{suggest(str(source), names)}; examples: {', '.join(names)}")

    @property
    def sha256(self) -> str:
        """Digest of the stored case text (checked when a run is restarted)."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    # -- validation ----------------------------------------------------------------------
    def _validate(self, data: dict, default_name: str) -> None:
        _check_keys(data, "", SECTIONS, required=("domain", "material", "initial", "boundary", "time"),
                    what="section or key")
        name = data.get("name", default_name)
        name = _string(name, "name")
        if not _NAME_RE.fullmatch(name):
            raise _fail("name", f"{name!r} must be a plain name (letters, digits, '_', '-', '.'): "
                                "it names the default output directory")
        self.name = name
        self.description = _plain_text(data.get("description", ""), "description")
        self._domain(_table(data["domain"], "domain"))
        self._particles(_table(data.get("particles", {}), "particles"))
        scheme = _table(data.get("scheme", {}), "scheme")
        _check_keys(scheme, "scheme", ("name", "radius", "decay", "stencil"))
        self.scheme = _string(scheme.get("name", "fo-ssph"), "scheme.name", _choices()["scheme"])
        #: options of the positive stencils (scheme "positive"): candidate radius, decay
        self.positive: dict[str, float] = {}
        for key in ("radius", "decay"):
            if key in scheme:
                if self.scheme != "positive":
                    raise _fail(f"scheme.{key}", f"is an option of scheme 'positive', not of {self.scheme!r}")
                self.positive[key] = _number(scheme[key], f"scheme.{key}", positive=True)
        if self.positive.get("radius", 2.0) <= 1.0:
            raise _fail("scheme.radius", f"must be > 1 (local spacings), got {self.positive['radius']!r}")
        #: options of the fourth-order scheme: the stencil family
        self.fourth: dict[str, str] = {}
        if "stencil" in scheme:
            if self.scheme != "fourth-order":
                raise _fail("scheme.stencil", f"is an option of scheme 'fourth-order', not of {self.scheme!r}")
            self.fourth["stencil"] = _string(scheme["stencil"], "scheme.stencil", FOURTH_STENCILS)
        self._material(_table(data["material"], "material"))
        self._source(_table(data.get("source", {}), "source"))
        initial = _table(data["initial"], "initial")
        _check_keys(initial, "initial", ("T",), required=("T",))
        self.initial = _expression(initial["T"], "initial.T", self.axes)
        self._boundary(_table(data["boundary"], "boundary"))
        self._time(_table(data["time"], "time"))
        from ..efg.case import parse as _efg_options

        #: options of an ``[efg]`` section (the element-free Galerkin method, :mod:`fossph.efg.case`) or None
        self.efg = _efg_options(self, data.get("efg"))
        self._probes(_table(data.get("probes", {}), "probes"))
        self._references(_table(data.get("reference", {}), "reference"))
        self._output(_table(data.get("output", {}), "output"))
        units = _table(data.get("units", {}), "units")
        _check_keys(units, "units", UNIT_KEYS)
        #: unit names for labels (``[units]``): length, time, temperature; absent keys are not shown
        self.units = {k: _plain_text(v, f"units.{k}") for k, v in units.items()}
        self._exact(data.get("exact"))
        self._check_size()

    def _check_size(self) -> None:
        """Refuse, before anything is allocated, a problem whose set-up will not fit in memory."""
        from .budget import estimate_bytes, require_fits

        support = float(KERNELS[self.kernel].support) * self.smoothing
        if self.shape_domain is None:
            count, field = float(np.prod([float(n) for n in self.n])), "domain.n"
        else:
            from ..shapes.generate import CELL, domain_measure

            cell = CELL[(self.dim, self.shape_options["lattice"])]
            d = self._spacing_samples if self._spacing_samples is not None else np.array([self.shape_spacing])
            count = domain_measure(self.shape_domain) * float(np.mean(1.0 / (cell * d**self.dim)))
            field = "domain.spacing"
        est = estimate_bytes(count, support, self.dim)
        self.size_estimate = est
        if support > 6.0:  # a wide kernel, not the particle count, makes it large
            field = "particles.smoothing"
        require_fits(est, field)

    def _domain(self, d: dict) -> None:
        self.shape_domain = None
        if d.get("type") in SHAPE_TYPES:
            return self._shape_domain(d)
        _check_keys(d, "domain", ("type", "lower", "upper", "n", "spacing"), required=("type",))
        kind = _string(d["type"], "domain.type", tuple(DOMAIN_TYPES))
        self.domain_type = kind
        self.dim = dim = DOMAIN_TYPES[kind]
        self.axes = tuple(AXES[:dim])
        self.walls = tuple(f"{a}{s}" for a in self.axes for s in ("min", "max"))
        self.lower = _per_axis(d.get("lower", 0.0), "domain.lower", dim, _number)
        self.upper = _per_axis(d.get("upper", 1.0), "domain.upper", dim, _number)
        for a in range(dim):
            if not self.upper[a] > self.lower[a]:
                raise _fail("domain.upper", f"must be above domain.lower on axis {AXES[a]} "
                                            f"(lower {self.lower[a]:g}, upper {self.upper[a]:g})")
        if ("n" in d) == ("spacing" in d):
            raise _fail("domain.n", "give either domain.n (particles per axis) or domain.spacing, not "
                                    + ("both" if "n" in d else "neither"))
        if "n" in d:
            self.n = _per_axis(d["n"], "domain.n", dim, lambda v, f: _integer(v, f, minimum=2))
        else:
            spacing = _per_axis(d["spacing"], "domain.spacing", dim,
                                lambda v, f: _number(v, f, positive=True))
            self.n = []
            for a in range(dim):
                cells = (self.upper[a] - self.lower[a]) / spacing[a]
                if abs(cells - round(cells)) > 1e-6 * max(1.0, cells) or round(cells) < 1:
                    raise _fail("domain.spacing", f"{spacing[a]:g} does not divide the length "
                                                  f"{self.upper[a] - self.lower[a]:g} of axis {AXES[a]}")
                self.n.append(int(round(cells)) + 1)
        if float(np.prod([float(n) for n in self.n])) > 50_000_000:
            raise _fail("domain.n", f"{float(np.prod([float(n) for n in self.n])):.4g} particles is more than "
                                    "this build supports (5e7)")

    def _shape_domain(self, d: dict) -> None:
        """``polygon`` / ``extrusion`` / ``surface`` domains (keys: :mod:`fossph.shapes.spec`)."""
        from ..shapes.spec import GEOMETRY_KEYS, domain_from_spec

        kind = d["type"]
        _check_keys(d, "domain", ("type", "spacing", "lattice", "clearance", *sorted(GEOMETRY_KEYS[kind])),
                    required=("type", "spacing"))
        origin = Path(self.origin)
        base = origin.parent if origin.is_file() else None
        geometry_keys = {k: v for k, v in d.items() if k not in ("spacing", "lattice", "clearance")}
        self.shape_domain = dom = domain_from_spec(geometry_keys, base, "domain")
        self.domain_type = kind
        self.dim = dom.dim
        self.axes = tuple(AXES[:dom.dim])
        self.walls = tuple(dom.wall_names)
        lo, hi = dom.bounds
        self.lower, self.upper = [float(v) for v in lo], [float(v) for v in hi]
        self.shape_spacing = _expression(d["spacing"], "domain.spacing", self.axes)
        if isinstance(self.shape_spacing, float) and not self.shape_spacing > 0:
            raise _fail("domain.spacing", f"must be positive, got {self.shape_spacing:g}")
        self.shape_options = {"lattice": _string(d.get("lattice", "square" if dom.dim == 2 else "cubic"),
                                                 "domain.lattice", ("square", "hexagonal") if dom.dim == 2
                                                 else ("cubic", "hexagonal")),
                              "clearance": _number(d.get("clearance", 0.5), "domain.clearance", nonnegative=True)}
        self._spacing_samples = None
        if isinstance(self.shape_spacing, float):
            nominal = self.shape_spacing
        else:
            nominal = self._check_spacing_expression(dom, lo, hi)
        # bounding-box lattice counts at the nominal spacing: only for display and 3D slices
        self.n = [max(2, int(round((b - a) / nominal)) + 1) for a, b in zip(self.lower, self.upper)]

    def _check_spacing_expression(self, dom, lo, hi) -> float:
        """Sample ``domain.spacing`` over the domain: refuse zero, negative or non-finite values
        (naming where), before any particle is generated; returns the median spacing."""
        m = 65 if self.dim == 2 else 21
        axes = [np.linspace(a, b, m) for a, b in zip(lo, hi)]
        pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        try:
            inside = pts[np.asarray(dom.contains(pts), dtype=bool)]
        except Exception:  # noqa: BLE001 - a containment test that fails here is reported by generation
            inside = pts
        pts = inside if inside.size else pts
        try:
            d = np.broadcast_to(self.shape_spacing(**self._coordinates(pts)), (pts.shape[0],))
        except FloatingPointError:
            d = np.full(pts.shape[0], np.nan)
        bad = ~(np.isfinite(d) & (d > 0))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise _fail("domain.spacing", f"must be positive inside the domain; {self.shape_spacing.text!r} gives "
                                          f"{d[i]:.6g} at ({', '.join(f'{c:.6g}' for c in pts[i])})")
        self._spacing_samples = np.array(d, dtype=float)
        return float(np.median(d))

    def domain_text(self) -> str:
        return " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(self.lower, self.upper))

    def _particles(self, p: dict) -> None:
        _check_keys(p, "particles", ("smoothing", "kernel", "grading", "jitter", "seed", "volume"))
        self.smoothing = _number(p.get("smoothing", 1.0), "particles.smoothing", positive=True)
        if self.smoothing > MAX_SMOOTHING:
            raise _fail("particles.smoothing", f"must be at most {MAX_SMOOTHING:g} (h/d; the support then reaches "
                                               f"{2 * MAX_SMOOTHING:g}-{3 * MAX_SMOOTHING:g} spacings and every "
                                               f"operator row holds hundreds of neighbours), got {self.smoothing:g}")
        self.kernel = _string(p.get("kernel", "cubic"), "particles.kernel", tuple(KERNELS))
        self.jitter = _number(p.get("jitter", 0.0), "particles.jitter", nonnegative=True)
        if self.jitter >= 1.0:
            raise _fail("particles.jitter", f"must be below 1 (a fraction of the spacing), got {self.jitter:g}")
        self.seed = _integer(p.get("seed", 0), "particles.seed", minimum=0)
        self.volume = _string(p.get("volume", "spacing"), "particles.volume", VOLUMES)
        grading = p.get("grading", {"type": "uniform"})
        self.gradings = _per_axis(grading, "particles.grading", self.dim, self._grading)
        if self.shape_domain is not None and any(g is not None for g in self.gradings):
            raise _fail("particles.grading", f"applies to interval, rectangle and box domains; a {self.domain_type} "
                                             "domain is graded by a domain.spacing expression")

    @staticmethod
    def _grading(g: Any, field: str):
        g = _table(g, field)
        _check_keys(g, field, ("type", "amplitude"), required=("type",))
        kind = _string(g["type"], f"{field}.type", GRADINGS)
        if kind == "uniform":
            _check_keys(g, field, ("type",))
            return None
        amplitude = _number(g.get("amplitude", 0.5), f"{field}.amplitude", nonnegative=True)
        if amplitude >= 1.0:
            raise _fail(f"{field}.amplitude", f"must be in [0, 1), got {amplitude:g}")
        return geometry.sine_grading(amplitude)

    def _material(self, m: dict) -> None:
        _check_keys(m, "material", ("rho", "cp", "k"), required=("rho", "cp", "k"))
        self.rho = self._positive_field(m["rho"], "material.rho")
        self.cp = self._positive_field(m["cp"], "material.cp")
        self.k_polynomial: list[list[float]] | None = None
        self.k_table: tuple[float, float] | None = None
        self.conductivity = self._conductivity(m["k"], "material.k")
        k_const = self.conductivity.constant
        if (k_const is not None and np.all(k_const == k_const[0]) and isinstance(self.rho, float)
                and isinstance(self.cp, float)):
            self.diffusivity: float | None = float(k_const[0]) / (self.rho * self.cp)
        else:
            self.diffusivity = None

    def _positive_field(self, v: Any, field: str) -> float | Expression:
        value = _expression(v, field, self.axes)
        if isinstance(value, float) and value <= 0:
            raise _fail(field, f"must be positive, got {v!r}")
        return value

    def _conductivity(self, k: Any, field: str) -> Conductivity:
        dim = self.dim
        if isinstance(k, dict):
            if "T" in k or ("k" in k and not {"theta", "beta", "gamma"} & set(k)):
                return self._conductivity_table(k, field)
            _check_keys(k, field, ("theta", "beta", "gamma"), required=("theta",))
            coefs = [_per_axis(k.get(c, 0.0), f"{field}.{c}", dim, _number) for c in ("theta", "beta", "gamma")]
            for a, theta in enumerate(coefs[0]):
                if theta <= 0:
                    where = f"{field}.theta" + (f"[{a}]" if isinstance(k["theta"], list) else "")
                    raise _fail(where, f"must be positive, got {theta:g}")
            self.k_polynomial = coefs
            return Conductivity.polynomial(*coefs, dim=dim)
        values = _per_axis(k, field, dim, lambda v, f: _expression(v, f, ("T",)))
        for a, v in enumerate(values):
            if isinstance(v, float) and v <= 0:
                raise _fail(field + (f"[{a}]" if isinstance(k, list) else ""), f"must be positive, got {v:g}")
        if all(isinstance(v, float) for v in values):
            self.k_polynomial = [values, [0.0] * dim, [0.0] * dim]
            return Conductivity.polynomial(values, dim=dim)
        funcs = [(lambda T, c=v: np.full(np.shape(T), c)) if isinstance(v, float)
                 else (lambda T, e=v: e(T=T)) for v in values]
        return Conductivity.function(funcs)

    def _conductivity_table(self, k: dict, field: str) -> Conductivity:
        _check_keys(k, field, ("T", "k"), required=("T", "k"))
        Tt = k["T"]
        if not isinstance(Tt, list) or len(Tt) < 2:
            raise _fail(f"{field}.T", f"expected an array of at least 2 temperatures, got {_describe(Tt)}")
        Tt = np.array([_number(v, f"{field}.T[{i}]") for i, v in enumerate(Tt)])
        if np.any(np.diff(Tt) <= 0):
            raise _fail(f"{field}.T", "table temperatures must be strictly increasing")
        kv = k["k"]
        rows = kv if isinstance(kv, list) and kv and all(isinstance(r, list) for r in kv) else [kv] * self.dim
        if len(rows) != self.dim:
            raise _fail(f"{field}.k", f"expected one array of conductivities or {self.dim} (one per axis), "
                                      f"got {len(rows)}")
        tables = []
        for a, row in enumerate(rows):
            where = f"{field}.k" + (f"[{a}]" if rows is kv else "")
            if not isinstance(row, list) or len(row) != Tt.size:
                raise _fail(where, f"expected {Tt.size} conductivities (one per table temperature), "
                                   f"got {_describe(row)}")
            vals = np.array([_number(v, f"{where}[{i}]", positive=True) for i, v in enumerate(row)])
            tables.append(vals)
        lo, hi = float(Tt[0]), float(Tt[-1])
        self.k_table = (lo, hi)

        def interpolate(T, vals):
            T = np.asarray(T, dtype=float)
            if T.size and (np.min(T) < lo or np.max(T) > hi):
                bad = float(np.min(T)) if np.min(T) < lo else float(np.max(T))
                raise NumericalError(f"{field}: temperature {bad:.6g} is outside the conductivity table "
                                     f"range [{lo:g}, {hi:g}]")
            return np.interp(T, Tt, vals)

        return Conductivity.function([lambda T, v=v: interpolate(T, v) for v in tables])

    def _source(self, s: dict) -> None:
        _check_keys(s, "source", ("G",))
        self.source = _expression(s.get("G", 0.0), "source.G", (*self.axes, "t", "T"))

    def _boundary(self, b: dict) -> None:
        for wall in b:
            if wall not in self.walls:
                raise _fail(f"boundary.{wall}", f"unknown wall{suggest(wall, self.walls)}; a {self.domain_type} "
                                                f"has walls {', '.join(self.walls)}")
        for wall in self.walls:
            if wall not in b:
                raise _fail(f"boundary.{wall}", f"this wall has no boundary condition; every wall needs one "
                                                f"(walls: {', '.join(self.walls)})")
        self.boundary_specs = {w: _table(b[w], f"boundary.{w}") for w in self.walls}
        self.conditions = {w: self._condition(spec, f"boundary.{w}") for w, spec in self.boundary_specs.items()}

    def _condition(self, spec: dict, field: str):
        if "type" not in spec:
            raise _fail(f"{field}.type", f"missing (this key is required); choose one of {', '.join(BOUNDARY_KEYS)}")
        kind = _string(spec["type"], f"{field}.type", tuple(BOUNDARY_KEYS))
        allowed = BOUNDARY_KEYS[kind]
        for key in spec:
            if key not in allowed:
                other = [t for t, keys in BOUNDARY_KEYS.items() if key in keys]
                hint = f" (a key of a {other[0]!r} wall)" if other else suggest(key, allowed)
                raise _fail(f"{field}.{key}", f"not a key of a {kind!r} wall{hint}; allowed: {', '.join(allowed)}")
        space_time = (*self.axes, "t")
        if kind == "dirichlet":
            _check_keys(spec, field, allowed, required=("value",))
            return bc.Dirichlet(self._callable_xt(_expression(spec["value"], f"{field}.value", space_time)))
        if kind == "flux":
            return bc.Flux(self._callable_xt(_expression(spec.get("value", 0.0), f"{field}.value", space_time)))
        if kind == "robin":
            _check_keys(spec, field, allowed, required=("b",))
            return bc.Robin(self._callable_t(_expression(spec["b"], f"{field}.b", ("t",))))
        _check_keys(spec, field, allowed, required=("h", "t_inf"))
        h = _expression(spec["h"], f"{field}.h", ("t",))
        if isinstance(h, float) and h < 0:
            raise _fail(f"{field}.h", f"must not be negative, got {h:g}")
        return bc.Convection(self._callable_t(h), self._callable_t(_expression(spec["t_inf"], f"{field}.t_inf",
                                                                               ("t",))))

    def _coordinates(self, x: np.ndarray) -> dict[str, np.ndarray]:
        return {a: x[:, i] for i, a in enumerate(self.axes)}

    def _callable_xt(self, value: float | Expression):
        """A number, or ``f(x, t)`` with x (m, dim) -> (m,) as the core's boundary conditions expect."""
        if isinstance(value, float):
            return value
        return lambda x, t: value.finite(**self._coordinates(x), t=t)

    @staticmethod
    def _callable_t(value: float | Expression):
        if isinstance(value, float):
            return value
        return lambda t: float(value.finite(t=t))

    def _time(self, t: dict) -> None:
        _check_keys(t, "time", ("end", "dt", "integrator", "safety", "output", "every", "backend", "rtol", "atol",
                                "solver"), required=("end",))
        self.end = _number(t["end"], "time.end", positive=True)
        dt = t.get("dt", "auto")
        if dt == "auto":
            self.dt = None
        elif _is_number(dt):
            self.dt = _number(dt, "time.dt", positive=True)
            from ..runner import MAX_STEPS

            if not self.end / self.dt <= MAX_STEPS:
                raise _fail("time.dt", f"dt = {self.dt:.6g} needs {self.end / self.dt:.3g} steps to reach time.end = "
                                       f"{self.end:g}, more than {MAX_STEPS:.0e}; use a larger dt")
        else:
            raise _fail("time.dt", f"expected a positive number or \"auto\", got {_describe(dt)}")
        choices = _choices()
        self.integrator = _string(t.get("integrator", "pc"), "time.integrator", choices["integrator"])
        self.implicit = self.integrator not in EXPLICIT
        self.safety = _number(t.get("safety", 0.9), "time.safety", positive=True)
        if self.safety > 1.0:
            raise _fail("time.safety", f"must be in (0, 1] (a fraction of the stable step), got {self.safety:g}")
        self.backend = _string(t.get("backend", "auto"), "time.backend", choices["backend"])
        self.solver = _string(t.get("solver", "auto"), "time.solver", choices["solver"])
        self.rtol = _number(t.get("rtol", 1e-4), "time.rtol", positive=True)
        self.atol = _number(t["atol"], "time.atol", positive=True) if "atol" in t else None
        for key in ("rtol", "atol", "solver"):
            if key in t and not self.implicit:
                raise _fail(f"time.{key}", f"applies to the implicit integrators only "
                                           f"({', '.join(i for i in choices['integrator'] if i not in EXPLICIT)})")
        if "output" in t and "every" in t:
            raise _fail("time.every", "give either time.output (a list of times) or time.every, not both")
        tol = 1e-12 * self.end
        if "every" in t:
            every = _number(t["every"], "time.every", positive=True)
            count = int(np.floor(self.end / every * (1 + 1e-12)))
            if count > _MAX_OUTPUTS:
                raise _fail("time.every", f"{every:g} gives {count} outputs (limit {_MAX_OUTPUTS})")
            times = [float(f"{every * (i + 1):.15g}") for i in range(count)]  # 0.075, not 0.07500000000000001
        else:
            out = t.get("output", [])
            if not isinstance(out, list):
                raise _fail("time.output", f"expected an array of times, got {_describe(out)}")
            times = [_number(v, f"time.output[{i}]") for i, v in enumerate(out)]
            for i, v in enumerate(times):
                if not 0.0 < v <= self.end + tol:
                    raise _fail(f"time.output[{i}]", f"{v:g} is outside the run (0, time.end = {self.end:g}]")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise _fail("time.output", "output times must be strictly increasing")
        if times and abs(times[-1] - self.end) <= tol:
            times[-1] = self.end
        elif not times or times[-1] < self.end:
            times.append(self.end)
        self.times = tuple(times)

    def _probes(self, p: dict) -> None:
        self.probes: dict[str, tuple[float, ...]] = {}
        for name, point in p.items():
            field = f"probes.{name}"
            if not _PROBE_RE.fullmatch(name) or name == "time":
                raise _fail(field, "a probe name must be letters, digits, '_', '-', '.' (and not 'time')")
            if not isinstance(point, list) and self.dim == 1 and _is_number(point):
                point = [point]
            if not isinstance(point, list) or len(point) != self.dim:
                raise _fail(field, f"expected a point of {self.dim} coordinates, got {_describe(point)}")
            xyz = tuple(_number(v, f"{field}[{a}]") for a, v in enumerate(point))
            for a, c in enumerate(xyz):
                span = self.upper[a] - self.lower[a]
                if not self.lower[a] - 1e-9 * span <= c <= self.upper[a] + 1e-9 * span:
                    raise _fail(field, f"point {list(xyz)} is outside the domain {self.domain_text()}")
            self.probes[name] = xyz

    def _references(self, r: dict) -> None:
        self.references: dict[str, Reference] = {}
        for probe, spec in r.items():
            field = f"reference.{probe}"
            if probe not in self.probes:
                raise _fail(field, f"no probe named {probe!r}{suggest(probe, self.probes)}; "
                                   f"probes: {', '.join(self.probes) or 'none'}")
            spec = _table(spec, field)
            _check_keys(spec, field, ("label", "times", "values"), required=("times", "values"))
            label = _plain_text(spec.get("label", "reference"), f"{field}.label")
            lists = []
            for key in ("times", "values"):
                v = spec[key]
                if not isinstance(v, list):
                    raise _fail(f"{field}.{key}", f"expected an array of numbers, got {_describe(v)}")
                lists.append(tuple(_number(x, f"{field}.{key}[{i}]") for i, x in enumerate(v)))
            if len(lists[0]) != len(lists[1]):
                raise _fail(f"{field}.values", f"has {len(lists[1])} values for {len(lists[0])} times")
            self.references[probe] = Reference(label, lists[0], lists[1])

    def _output(self, o: dict) -> None:
        _check_keys(o, "output", ("vtk", "plots", "animation", "checkpoint_every", "probe_every"))
        seconds, steps = _checkpoint_every(o.get("checkpoint_every", 300.0), "output.checkpoint_every")
        animation = _boolean(o.get("animation", False), "output.animation")
        if animation and self.dim != 2:
            raise _fail("output.animation", f"animations are drawn for 2D cases; this case is {self.dim}D")
        self.output = OutputOptions(
            vtk=_boolean(o.get("vtk", True), "output.vtk"),
            plots=_boolean(o.get("plots", True), "output.plots"),
            animation=animation,
            checkpoint_seconds=seconds,
            checkpoint_steps=steps,
            probe_every=(None if o.get("probe_every", "auto") == "auto"
                         else _integer(o["probe_every"], "output.probe_every", minimum=0)),
        )

    def _exact(self, spec: Any) -> None:
        self.exact: ExactSolution | None = None
        if spec is None:
            return
        if isinstance(spec, str):
            params: dict = {"solution": spec}
        else:
            params = _table(spec, "exact")
            if "solution" not in params:
                raise _fail("exact.solution", f"missing (this key is required); solutions: "
                                              f"{', '.join(EXACT_SOLUTIONS)}")
        name = _string(params["solution"], "exact" if isinstance(spec, str) else "exact.solution",
                       tuple(EXACT_SOLUTIONS))
        builder, dims, _ = EXACT_SOLUTIONS[name]
        if self.dim not in dims:
            raise _fail("exact", f"{name!r} is a {'/'.join(map(str, dims))}D solution; this case is {self.dim}D")
        try:
            func, steady = builder(params, self, "exact")
        except InputError as err:
            if self._lenient_exact:
                raise _ExactDoesNotFit(str(err)) from None
            raise
        self.exact = ExactSolution(name, func, steady)

    # -- assembly ------------------------------------------------------------------------
    def particles(self) -> Particles:
        """The particle set of ``[domain]`` and ``[particles]``."""
        if self.shape_domain is not None:
            from ..shapes.generate import generate

            spacing = self.shape_spacing
            if not isinstance(spacing, float):
                expr = spacing
                spacing = lambda x: expr.finite(**self._coordinates(x))  # noqa: E731
            try:
                p = generate(self.shape_domain, spacing, smoothing=self.smoothing, jitter=self.jitter,
                             seed=self.seed, **self.shape_options)
            except InputError as err:
                raise _fail("domain", str(err)) from None
            if self.volume == "number_density":
                p = p.with_volume(geometry.number_density_volume(p, self.kernel))
            return p
        coords = self.lattice_coordinates()
        p = geometry.lattice(coords, smoothing=self.smoothing, jitter=self.jitter, seed=self.seed)
        if self.volume == "number_density":
            p = p.with_volume(geometry.number_density_volume(p, self.kernel))
        return p

    def lattice_coordinates(self) -> list[np.ndarray]:
        """The per-axis particle coordinates of an interval/rectangle/box domain."""
        return [geometry.axis_coordinates(self.n[a], self.lower[a], self.upper[a], self.gradings[a])
                for a in range(self.dim)]

    def _per_particle(self, value: float | Expression, x: np.ndarray, field: str, positive: bool = False):
        if isinstance(value, float):
            return value
        out = value.finite(**self._coordinates(x))
        if positive and not np.all(out > 0):
            i = int(np.flatnonzero(~(out > 0))[0])
            raise _fail(field, f"must be positive; expression {value.text!r} gives {out[i]:.6g} at "
                               f"({', '.join(f'{c:.6g}' for c in x[i])})")
        return out

    def material_and_source(self, p: Particles):
        """The :class:`Material` and the source (None, (n,) array or callable) on particles ``p``."""
        material = Material(k=self.conductivity, rho=self._per_particle(self.rho, p.x, "material.rho", True),
                            cp=self._per_particle(self.cp, p.x, "material.cp", True))
        source = self.source
        if isinstance(source, Expression):
            if source.names & {"t", "T"}:
                expr = source
                source = lambda x, t, T: expr.finite(**self._coordinates(x), t=t, T=T)  # noqa: E731
            else:
                source = self._per_particle(source, p.x, "source.G")
        elif source == 0.0:
            source = None
        return material, source

    def model(self, particles: Particles | None = None) -> HeatModel:
        """The assembled :class:`~fossph.model.HeatModel`."""
        p = self.particles() if particles is None else particles
        material, source = self.material_and_source(p)
        try:
            return HeatModel(p, material, self.conditions, source=source, scheme=self.scheme, kernel=self.kernel,
                             positive=self.positive or None, fourth=self.fourth or None)
        except ParticleError as err:
            # direct schemes: the stencils need neighbours (the particle set); kernel schemes: the support
            field = "particles" if self.scheme in ("positive", "fourth-order") else "particles.smoothing"
            raise InputError(f"{field}: {err}") from None

    def initial_value(self):
        """``initial.T`` as the core expects it: a number or ``T0(x)`` (n, dim) -> (n,)."""
        if isinstance(self.initial, float):
            return self.initial
        expr = self.initial
        return lambda x: expr.finite(**self._coordinates(x))

    def build(self, phase=None) -> cases.Case:
        """Assemble the case: particles, model, initial field, times, exact solution, probes.

        ``phase(name)`` (optional) is a context manager wrapped around each phase of the set-up
        (:class:`fossph.io.observers.SetupPhases`).
        """
        import contextlib

        phase = phase or (lambda name: contextlib.nullcontext())
        with phase("particles"):
            p = self.particles()
        with phase("neighbours and operators"):
            model = self.model(p)
        initial = self.initial_value()
        T0 = model.initial(initial)  # evaluates initial.T once: a bad expression fails here
        self._check_conductivity_range(model, T0)
        return cases.Case(self.name, model, initial, self.dt, self.times, self.exact, dict(self.probes),
                          self.description)

    def _check_conductivity_range(self, model: HeatModel, T0: np.ndarray) -> None:
        """Fail early (naming material.k) when k(T) is invalid over the initial and boundary temperatures."""
        if model.k.is_constant:
            return
        lo, hi = model.temperature_range(T0, 0.0)
        if self.k_table is not None and (lo < self.k_table[0] or hi > self.k_table[1]):
            raise _fail("material.k", f"the table covers T in [{self.k_table[0]:g}, {self.k_table[1]:g}] but the "
                                      f"initial and boundary temperatures span [{lo:.6g}, {hi:.6g}]")
        T = np.linspace(lo, hi, 201)
        for a, f in enumerate(model.k.funcs):
            k = np.broadcast_to(np.asarray(f(T), dtype=float), T.shape)
            if not np.all(np.isfinite(k) & (k > 0)):
                i = int(np.flatnonzero(~(np.isfinite(k) & (k > 0)))[0])
                raise _fail("material.k", f"k_{AXES[a]}(T) = {k[i]:.6g} is not positive at T = {T[i]:.6g}, within "
                                          f"the initial and boundary temperatures [{lo:.6g}, {hi:.6g}]")

    def simulation(self, case: cases.Case) -> Simulation:
        """The :class:`~fossph.runner.Simulation` of a built case (time step checked)."""
        kw = {"dt": self.dt, "integrator": self.integrator, "safety": self.safety}
        if self.backend != "auto":
            kw["backend"] = self.backend
        if self.implicit:
            kw.update(rtol=self.rtol, atol=self.atol, solver=self.solver)
        try:
            return Simulation(case.model, case.initial, **kw)
        except StabilityError as err:
            raise StabilityError(f"time.dt: {err}") from None
        except InputError as err:
            msg = str(err)
            raise InputError(f"time.{msg}" if msg.startswith("dt") else msg) from None
