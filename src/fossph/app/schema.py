"""The vocabulary of case-file validation: the schema's constants and one checker per kind of field.

Each checker takes a raw TOML value and the dotted name of its field and returns the value in
the form the core wants, or raises :class:`~fossph.errors.InputError` (made by :func:`fail`)
whose one-line message starts with that dotted name::

    number(-1, "material.k.theta", positive=True)   ->  "material.k.theta: must be positive, got -1"

:func:`check_keys` refuses unknown keys with a "did you mean" suggestion and names missing ones;
:func:`check_nesting` refuses absurdly nested input before anything walks it. What the sections
mean is :class:`fossph.app.case.CaseFile`'s business; this module knows fields, not problems.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from typing import Any, TypeGuard, TypeVar

import numpy as np

from .. import operators
from ..boundary import condition_types
from ..errors import InputError
from ..operators.auto import AUTO
from ..stepping import INTEGRATORS, solvers
from ..stepping import compiled as fast
from .expressions import Expression, suggest

__all__ = ["AXES", "DOMAIN_TYPES", "SHAPE_TYPES", "boundary_keys", "SECTIONS", "UNIT_KEYS", "GRADINGS", "VOLUMES",
           "NAME_RE", "KEY_RE", "CONTROL_RE", "MAX_OUTPUTS", "MAX_SMOOTHING", "MAX_NESTING", "core_choices",
           "describe", "dotted", "fail", "is_number", "table", "check_keys", "number", "integer", "string",
           "boolean", "per_axis", "expression", "check_nesting", "plain_text"]

AXES = "xyz"
DOMAIN_TYPES = {"interval": 1, "rectangle": 2, "box": 3, "polygon": 2, "extrusion": 3, "surface": 3, "assembly": 2,
                "gmsh": 2}
#: domain types built by :mod:`fossph.shapes` (needs the ``geometry`` extra)
SHAPE_TYPES = ("polygon", "extrusion", "surface", "assembly", "gmsh")
SECTIONS = ("name", "description", "plugins", "exact", "domain", "particles", "scheme", "efg", "material", "source",
            "materials", "interfaces", "initial", "boundary", "time", "probes", "reference", "output", "units")
#: keys of the optional ``[units]`` table (plain text for axis labels, e.g. length = "m")
UNIT_KEYS = ("length", "time", "temperature")
GRADINGS = ("uniform", "sine")
VOLUMES = ("spacing", "number_density")
#: a case name (it names the default output directory)
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")
#: a probe name, or one part of a dotted key such as ``time.end``
KEY_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
#: most output times ``time.every`` may ask for
MAX_OUTPUTS = 100_000
#: largest smoothing factor h/d a case file may ask for (growing modes start at 1.2-1.5 already)
MAX_SMOOTHING = 5.0
#: deepest nesting of tables and arrays a case file may have (the schema needs 4)
MAX_NESTING = 16

_T = TypeVar("_T")


def core_choices() -> dict[str, tuple[str, ...]]:
    """Names the core accepts (looked up, so new schemes and integrators appear here by themselves)."""
    return {
        "scheme": (AUTO, *operators.scheme_names()),
        "integrator": tuple(INTEGRATORS),
        "backend": tuple(fast.BACKENDS),
        "solver": tuple(solvers.SOLVERS),
    }


def boundary_keys() -> dict[str, tuple[str, ...]]:
    """The keys of a ``[boundary.<wall>]`` table by its ``type``, read from the table of wall
    conditions (:func:`fossph.boundary.register_condition`: a plugin's conditions appear here)."""
    return {name: ("type", *cls.keys) for name, cls in condition_types().items()}


def describe(v: Any) -> str:
    """A short description of a TOML value for a message (``number 3``, ``string 'abc'``, ...)."""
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


def dotted(path: str, key: str) -> str:
    """``path.key`` (or ``key`` at the top level)."""
    return f"{path}.{key}" if path else key


def fail(field: str, message: str) -> InputError:
    """The error to raise for ``field``: its message is ``"<field>: <message>"``."""
    return InputError(f"{field}: {message}")


def is_number(v: Any) -> TypeGuard[int | float]:
    """An int or float (a TOML boolean is not a number)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def table(v: Any, field: str) -> dict:
    if not isinstance(v, dict):
        raise fail(field, f"expected a table, got {describe(v)}")
    return v


def check_keys(given: dict, path: str, allowed: Sequence[str], required: Sequence[str] = (),
               what: str = "key") -> None:
    """Refuse a key of ``given`` not in ``allowed`` (with a suggestion) and a missing ``required`` one."""
    for key in given:
        if key not in allowed:
            hint = suggest(key, allowed)
            if path and "." not in path and key in ("name", "description", "exact"):
                hint = f" (the top-level key {key!r} must come before the first [section] in TOML)"
            raise fail(dotted(path, key), f"unknown {what}{hint}; allowed: {', '.join(allowed)}")
    for key in required:
        if key not in given:
            raise fail(dotted(path, key), "missing (this key is required)")


def number(v: Any, field: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if not is_number(v):
        raise fail(field, f"expected a number, got {describe(v)}")
    x = float(v)
    if not np.isfinite(x):
        raise fail(field, f"must be finite, got {v!r}")
    if positive and x <= 0:
        raise fail(field, f"must be positive, got {v!r}")
    if nonnegative and x < 0:
        raise fail(field, f"must not be negative, got {v!r}")
    return x


def integer(v: Any, field: str, minimum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise fail(field, f"expected an integer, got {describe(v)}")
    if minimum is not None and v < minimum:
        raise fail(field, f"must be an integer >= {minimum}, got {v}")
    return int(v)


def string(v: Any, field: str, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise fail(field, f"expected a string, got {describe(v)}")
    if choices is not None and v not in choices:
        raise fail(field, f"unknown value {v!r}{suggest(v, choices)}; choose one of {', '.join(choices)}")
    return v


def boolean(v: Any, field: str) -> bool:
    if not isinstance(v, bool):
        raise fail(field, f"expected true or false, got {describe(v)}")
    return v


def per_axis(v: Any, field: str, dim: int, convert: Callable[[Any, str], _T]) -> list[_T]:
    """A scalar (repeated on every axis) or a list of exactly ``dim`` entries."""
    if isinstance(v, list):
        if len(v) != dim:
            raise fail(field, f"expected one value or {dim} values (one per axis), got {len(v)}")
        return [convert(item, f"{field}[{a}]") for a, item in enumerate(v)]
    return [convert(v, field)] * dim


def expression(v: Any, field: str, variables: Sequence[str]) -> float | Expression:
    """A number, or an :class:`Expression` in ``variables`` (a constant expression becomes a number)."""
    if is_number(v):
        return number(v, field)
    if not isinstance(v, str):
        raise fail(field, f"expected a number or an expression string, got {describe(v)}")
    expr = Expression(v, variables=variables, field=field)
    if expr.is_constant:
        value = float(expr.finite())
        return value
    return expr


def check_nesting(data: Any) -> None:
    """Refuse absurdly nested arrays / tables, naming the key where it happens (no recursion)."""
    stack = [(data, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if depth > MAX_NESTING:
            raise fail(path or "case", f"arrays or tables nested more than {MAX_NESTING} levels deep")
        if isinstance(node, dict):
            stack.extend((v, dotted(path, str(k)), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node[:1000]))


#: characters a one-line text for the terminal may not hold (escape sequences, line breaks)
CONTROL_RE = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")


def plain_text(v: Any, field: str) -> str:
    """A string for the terminal: control characters (escape sequences, newlines) are refused."""
    text = string(v, field)
    bad = CONTROL_RE.search(text)
    if bad:
        raise fail(field, f"contains the control character U+{ord(bad.group()):04X} at position "
                          f"{bad.start()}; use plain text on one line")
    return text
