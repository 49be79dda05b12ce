"""Safe, vectorised math expressions for case files.

Case files give initial temperatures, boundary values and heat sources as
strings such as ``"100 + 50*sin(pi*x)*exp(-t)"``, ``"where(x < 0.5, 1, 0)"``
or ``"1e3 * T**2"``.  :class:`Expression` parses such a string once with
Python's :mod:`ast` module, checks every node against a whitelist and turns
the tree into a chain of numpy calls.  The user's text is never passed to
``eval``, ``exec`` or ``compile``; anything outside the grammar below is
rejected when the expression is built, with a one-line
:class:`~fossph.errors.InputError` that names the field and the offending
construct.

Grammar
-------
The syntax is a subset of Python expression syntax, with Python's precedence
(lowest first)::

    expr       := a "if" cond "else" b            (elementwise: where(cond, a, b))
                | expr "or" expr | expr "and" expr | "not" expr
                | expr cmp expr [cmp expr ...]     (chained: a < b < c)
                | expr ("+" | "-") expr
                | expr ("*" | "/" | "%") expr
                | ("+" | "-") expr
                | expr "**" expr                   (right-associative; -x**2 == -(x**2))
                | "(" expr ")" | number | name | function "(" expr, ... ")"
    cmp        := "<" | "<=" | ">" | ">=" | "==" | "!="
    number     := integer or float literal: 2, 0.5, 1e-3, 1_000

* **Numbers** are evaluated as 64-bit floats (integer literals too, so
  ``9**9**9`` overflows to ``inf`` at once instead of building a huge
  integer).  A literal that does not fit a float (``1e400``) is rejected.
* **Names** are the variables of the field (by default ``x``, ``y``, ``z``,
  ``t``; the case-file parser may allow others such as ``T``) and the
  constants ``pi`` and ``e``.  ``inf`` and ``nan`` are not names.
* **Functions**, called by plain name with positional arguments only (numpy
  semantics)::

      sin cos tan arcsin arccos arctan arctan2(y, x)
      sinh cosh tanh exp log log10 sqrt abs floor ceil sign
      minimum(a, b, ...) maximum(a, b, ...)   (two or more arguments)
      where(cond, a, b) clip(a, lo, hi) hypot(a, b) heaviside(a, h0)

* **Truth values**: comparisons, ``and``, ``or`` and ``not`` work elementwise
  and give 1.0 (true) or 0.0 (false); any nonzero value counts as true.  Both
  sides of ``and``/``or`` and both branches of ``a if c else b`` are always
  evaluated.  So ``(x < 0.5) * 100`` is a step of height 100.
* ``%`` is numpy's ``mod`` (the result takes the sign of the divisor, as in
  Python).
* Not allowed: attribute access (``np.sin``), subscripts, strings, ``None``,
  ``True``/``False``, complex numbers, lists/tuples/dicts/sets,
  comprehensions, lambdas, f-strings, ``:=``, keyword or starred arguments,
  calls of anything but a whitelisted function name (``(sin)(x)``,
  ``f(x)(y)``), ``//``, ``@``, bitwise operators (``^`` is not a power: use
  ``**``), ``is``/``in``.
* Limits: at most :data:`MAX_LENGTH` characters and :data:`MAX_DEPTH` levels
  of nesting.

Evaluation
----------
``Expression(text)(x=..., t=...)`` evaluates with numpy broadcasting and
always returns a new float64 array whose shape is the broadcast shape of
*all* the values given, so a constant or time-only expression still yields
one value per point.  Floating-point problems (``log(0)``, ``1/0``) give
``inf``/``nan`` silently; :meth:`Expression.finite` evaluates and raises
:class:`~fossph.errors.InputError` if any value is not finite.
"""

from __future__ import annotations

import ast
import difflib
import functools
import keyword
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from fossph.errors import InputError

__all__ = [
    "CONSTANTS",
    "DEFAULT_VARIABLES",
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_LENGTH",
    "Expression",
    "suggest",
]

#: Longest expression text accepted, in characters.
MAX_LENGTH = 1000
#: Deepest nesting of operations accepted (``x+x+...+x`` with 200 terms nests 199 deep).
MAX_DEPTH = 200
#: Variables an :class:`Expression` may use unless told otherwise.
DEFAULT_VARIABLES: tuple[str, ...] = ("x", "y", "z", "t")
#: Named constants available in every expression.
CONSTANTS: dict[str, float] = {"pi": float(np.pi), "e": float(np.e)}


def _where(cond: Any, a: Any, b: Any) -> Any:
    return np.where(cond, a, b)


def _reduce(ufunc: np.ufunc) -> Callable[..., Any]:
    def apply(*args: Any) -> Any:
        return functools.reduce(ufunc, args)

    return apply


# name -> (implementation, least number of arguments, most (None: no limit))
_FUNCTION_TABLE: dict[str, tuple[Callable[..., Any], int, int | None]] = {
    "sin": (np.sin, 1, 1),
    "cos": (np.cos, 1, 1),
    "tan": (np.tan, 1, 1),
    "arcsin": (np.arcsin, 1, 1),
    "arccos": (np.arccos, 1, 1),
    "arctan": (np.arctan, 1, 1),
    "arctan2": (np.arctan2, 2, 2),
    "sinh": (np.sinh, 1, 1),
    "cosh": (np.cosh, 1, 1),
    "tanh": (np.tanh, 1, 1),
    "exp": (np.exp, 1, 1),
    "log": (np.log, 1, 1),
    "log10": (np.log10, 1, 1),
    "sqrt": (np.sqrt, 1, 1),
    "abs": (np.abs, 1, 1),
    "floor": (np.floor, 1, 1),
    "ceil": (np.ceil, 1, 1),
    "minimum": (_reduce(np.minimum), 2, None),
    "maximum": (_reduce(np.maximum), 2, None),
    "where": (_where, 3, 3),
    "clip": (np.clip, 3, 3),
    "hypot": (np.hypot, 2, 2),
    "sign": (np.sign, 1, 1),
    "heaviside": (np.heaviside, 2, 2),
}

#: Names of the functions an expression may call, in documentation order.
FUNCTIONS: tuple[str, ...] = tuple(_FUNCTION_TABLE)

# Common spellings from other languages -> the name used here (or a hint).
_ALIASES: dict[str, str] = {
    "min": "minimum",
    "max": "maximum",
    "amin": "minimum",
    "amax": "maximum",
    "fmin": "minimum",
    "fmax": "maximum",
    "asin": "arcsin",
    "acos": "arccos",
    "atan": "arctan",
    "atan2": "arctan2",
    "fabs": "abs",
    "absolute": "abs",
    "ln": "log",
    "step": "heaviside",
    "signum": "sign",
    "ifelse": "where",
    "select": "where",
}
_ALIAS_HINTS: dict[str, str] = {
    "pow": "use a**b",
    "power": "use a**b",
    "square": "use a**2",
    "inf": "infinite values are not allowed in expressions",
    "nan": "NaN values are not allowed in expressions",
    "np": "call functions by plain name, e.g. sin(x)",
    "numpy": "call functions by plain name, e.g. sin(x)",
    "math": "call functions by plain name, e.g. sin(x)",
}

_UNARY_OPS: dict[type, tuple[str, Callable[[Any], Any]]] = {
    ast.UAdd: ("+", np.positive),
    ast.USub: ("-", np.negative),
}
_BINARY_OPS: dict[type, tuple[str, Callable[[Any, Any], Any]]] = {
    ast.Add: ("+", np.add),
    ast.Sub: ("-", np.subtract),
    ast.Mult: ("*", np.multiply),
    ast.Div: ("/", np.true_divide),
    ast.Pow: ("**", np.power),
    ast.Mod: ("%", np.mod),
}
_REJECTED_BINARY_OPS: dict[type, tuple[str, str]] = {
    ast.FloorDiv: ("//", "use floor(a / b)"),
    ast.MatMult: ("@", "use *"),
    ast.BitAnd: ("&", "use 'and'"),
    ast.BitOr: ("|", "use 'or'"),
    ast.BitXor: ("^", "use ** for powers"),
    ast.LShift: ("<<", "bit shifts are not supported"),
    ast.RShift: (">>", "bit shifts are not supported"),
}
_COMPARE_OPS: dict[type, tuple[str, Callable[[Any, Any], Any]]] = {
    ast.Lt: ("<", np.less),
    ast.LtE: ("<=", np.less_equal),
    ast.Gt: (">", np.greater),
    ast.GtE: (">=", np.greater_equal),
    ast.Eq: ("==", np.equal),
    ast.NotEq: ("!=", np.not_equal),
}
_REJECTED_COMPARE_OPS: dict[type, str] = {
    ast.Is: "is",
    ast.IsNot: "is not",
    ast.In: "in",
    ast.NotIn: "not in",
}
# Friendly names of node types that are rejected as a whole.
_CONSTRUCT_NAMES: dict[type, str] = {
    ast.Attribute: "attribute access",
    ast.Subscript: "subscript",
    ast.Lambda: "lambda",
    ast.ListComp: "list comprehension",
    ast.SetComp: "set comprehension",
    ast.DictComp: "dict comprehension",
    ast.GeneratorExp: "generator expression",
    ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string",
    ast.NamedExpr: "assignment expression",
    ast.Starred: "starred expression",
    ast.List: "list",
    ast.Tuple: "tuple",
    ast.Dict: "dict",
    ast.Set: "set",
    ast.Slice: "slice",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield from",
}

_Evaluator = Callable[[dict[str, np.ndarray]], Any]


def suggest(name: str, candidates: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the candidate closest to *name*, or ``""``.

    A candidate differing from *name* only in letter case wins; otherwise the
    best :func:`difflib.get_close_matches` match (cutoff 0.6) is used.  The
    leading space lets callers append the result directly to a message.
    """
    options = [c for c in candidates if isinstance(c, str)]
    if not isinstance(name, str) or not name or not options:
        return ""
    folded = [c for c in options if c.lower() == name.lower() and c != name]
    if folded:
        return f" (did you mean {folded[0]!r}?)"
    matches = difflib.get_close_matches(name, options, n=1)
    if matches and matches[0] != name:
        return f" (did you mean {matches[0]!r}?)"
    return ""


def _one_line(text: str, limit: int = 60) -> str:
    """Collapse whitespace and shorten *text* for use inside a message."""
    flat = " ".join(text.split())
    if len(flat) > limit:
        flat = flat[: limit - 3] + "..."
    return flat


def _message(field: str, detail: str) -> str:
    return " ".join(f"{field}: {detail}".split("\n")).replace("\r", " ")


class Expression:
    """A user-written math expression, validated once and evaluated on numpy arrays.

    Parameters
    ----------
    text:
        The expression, e.g. ``"100 + 50*sin(pi*x)*exp(-t)"``; see the module
        documentation for the grammar.  Leading and trailing whitespace is
        ignored.
    variables:
        The variable names the expression may use.  They must be identifiers
        distinct from the constants and function names.
    field:
        What the expression is for (``"initial"``, ``"boundary.left.value"``);
        every error message starts with it.

    Raises
    ------
    InputError
        If *text* is not a string, is too long, is not valid syntax, or uses
        anything outside the grammar; also if *variables* is unusable.
    """

    __slots__ = ("_text", "_variables", "_field", "_names", "_evaluate")

    def __init__(
        self,
        text: str,
        variables: Iterable[str] = DEFAULT_VARIABLES,
        field: str = "expression",
    ) -> None:
        self._field = str(field)
        self._variables = self._check_variables(variables)
        if not isinstance(text, str):
            raise InputError(
                _message(
                    self._field,
                    f"expected an expression string, got {type(text).__name__} {_one_line(repr(text))}",
                )
            )
        if len(text) > MAX_LENGTH:
            raise InputError(
                _message(
                    self._field,
                    f"expression is {len(text)} characters long; the limit is {MAX_LENGTH}",
                )
            )
        self._text = text.strip()
        tree = self._parse()
        self._names: frozenset[str] = frozenset()
        used: set[str] = set()
        self._evaluate = _Builder(self, used).build(tree.body, 0)
        self._names = frozenset(used)

    # ------------------------------------------------------------------ construction
    def _check_variables(self, variables: Iterable[str]) -> tuple[str, ...]:
        if isinstance(variables, str):
            raise InputError(
                _message(self._field, f"variables must be a sequence of names, not the string {variables!r}")
            )
        result: list[str] = []
        for name in variables:
            if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
                raise InputError(_message(self._field, f"variable name {name!r} is not a valid identifier"))
            if name in CONSTANTS or name in _FUNCTION_TABLE:
                raise InputError(
                    _message(self._field, f"variable name {name!r} clashes with a built-in constant or function")
                )
            if name not in result:
                result.append(name)
        return tuple(result)

    def _parse(self) -> ast.Expression:
        if not self._text:
            raise InputError(_message(self._field, "expression is empty"))
        try:
            return ast.parse(self._text, mode="eval")
        except SyntaxError as exc:
            where = ""
            if exc.offset:
                multiline = "\n" in self._text
                where = f" (line {exc.lineno}, column {exc.offset})" if multiline else f" (column {exc.offset})"
            reason = _one_line(exc.msg or "invalid syntax", 100)
            raise InputError(
                _message(self._field, f"syntax error in {_one_line(self._text)!r}: {reason}{where}")
            ) from None
        except (ValueError, RecursionError, MemoryError) as exc:  # null bytes; pathological nesting
            raise InputError(
                _message(self._field, f"cannot parse {_one_line(self._text)!r}: {_one_line(str(exc), 100)}")
            ) from None

    # ------------------------------------------------------------------ properties
    @property
    def text(self) -> str:
        """The expression text (stripped of surrounding whitespace)."""
        return self._text

    @property
    def field(self) -> str:
        """The field name used in error messages."""
        return self._field

    @property
    def variables(self) -> tuple[str, ...]:
        """The variables the expression was allowed to use."""
        return self._variables

    @property
    def names(self) -> frozenset[str]:
        """The variables the expression actually uses."""
        return self._names

    @property
    def is_constant(self) -> bool:
        """True when the expression uses no variables."""
        return not self._names

    # ------------------------------------------------------------------ evaluation
    def _inputs(self, values: dict[str, Any]) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
        unknown = [k for k in values if k not in self._variables]
        if unknown:
            raise TypeError(
                f"{self._field}: unexpected variable(s) {', '.join(map(repr, unknown))}; "
                f"this expression takes {', '.join(self._variables) or 'no variables'}"
            )
        missing = sorted(self._names.difference(values))
        if missing:
            raise InputError(
                _message(
                    self._field,
                    f"expression {_one_line(self._text)!r} uses {', '.join(missing)} "
                    f"but no value was given (given: {', '.join(values) or 'none'})",
                )
            )
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        except ValueError:
            shapes = ", ".join(f"{k}: {a.shape}" for k, a in arrays.items())
            detail = f"variable values have incompatible shapes ({shapes})"
            raise InputError(_message(self._field, detail)) from None
        return arrays, shape

    def _run(self, values: dict[str, Any]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        arrays, shape = self._inputs(values)
        with np.errstate(all="ignore"):
            result = self._evaluate(arrays)
            out = np.empty(shape, dtype=np.float64)
            out[...] = result
        return out, arrays

    def __call__(self, /, **values: Any) -> np.ndarray:
        """Evaluate with the given variable values (scalars or arrays, broadcast together).

        Returns a new float64 array of the broadcast shape of all given values.
        Non-finite results (``log(0)``) are returned as they are; see :meth:`finite`.

        Raises
        ------
        InputError
            If a variable the expression uses has no value, or the shapes do not broadcast.
        TypeError
            If a keyword is not one of :attr:`variables`.
        """
        return self._run(values)[0]

    def finite(self, /, **values: Any) -> np.ndarray:
        """Like calling the expression, but raise :class:`InputError` if any value is inf or nan."""
        out, arrays = self._run(values)
        bad = ~np.isfinite(out)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            where = ""
            if out.ndim:
                index = np.unravel_index(first, out.shape)
                coords = ", ".join(
                    f"{k}={float(np.broadcast_to(a, out.shape)[index]):.6g}" for k, a in arrays.items()
                )
                where = f" at {int(bad.sum())} of {out.size} points, first at {coords}"
            raise InputError(
                _message(
                    self._field,
                    f"expression {_one_line(self._text)!r} gives a non-finite value "
                    f"({float(out.flat[first])!r}){where}",
                )
            )
        return out

    # ------------------------------------------------------------------ dunder
    def __repr__(self) -> str:
        return f"Expression({self._text!r}, field={self._field!r})"

    def __str__(self) -> str:
        return self._text

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Expression):
            return NotImplemented
        return (self._text, self._variables) == (other._text, other._variables)

    def __hash__(self) -> int:
        return hash((Expression, self._text, self._variables))

    def __reduce__(self) -> tuple[Any, ...]:
        return (Expression, (self._text, self._variables, self._field))


class _Builder:
    """Turns a validated AST into nested closures ``f(env) -> array``."""

    def __init__(self, expr: Expression, used: set[str]) -> None:
        self.text = expr.text
        self.field = expr.field
        self.variables = expr.variables
        self.used = used

    # -------------------------------------------------------------- messages
    def snippet(self, node: ast.AST) -> str:
        segment = ast.get_source_segment(self.text, node)
        if segment is None:
            segment = ast.unparse(node)
        return repr(_one_line(segment, 40))

    def error(self, detail: str) -> InputError:
        return InputError(_message(self.field, detail))

    def allowed_names(self) -> str:
        return ", ".join((*self.variables, *CONSTANTS, *FUNCTIONS))

    def unknown_name(self, name: str, kind: str, candidates: Iterable[str], listing: str) -> InputError:
        if name in _ALIASES and _ALIASES[name] in candidates:
            hint = f" (did you mean {_ALIASES[name]!r}?)"
        elif name in _ALIAS_HINTS:
            hint = f" ({_ALIAS_HINTS[name]})"
        else:
            hint = suggest(name, candidates)
        return self.error(f"{kind} {name!r} is not allowed{hint}; {listing}")

    # -------------------------------------------------------------- build
    def build(self, node: ast.AST, depth: int) -> _Evaluator:
        if depth > MAX_DEPTH:
            raise self.error(f"expression is nested too deeply (more than {MAX_DEPTH} levels)")
        method = _Builder._VISITORS.get(type(node))
        if method is None:
            construct = _CONSTRUCT_NAMES.get(type(node), type(node).__name__)
            raise self.error(f"{construct} {self.snippet(node)} is not allowed")
        return method(self, node, depth + 1)

    def visit_Constant(self, node: ast.Constant, depth: int) -> _Evaluator:
        value = node.value
        if isinstance(value, bool):
            raise self.error(f"boolean literal {self.snippet(node)} is not allowed (use 1 or 0)")
        if isinstance(value, str):
            raise self.error(f"string literal {self.snippet(node)} is not allowed")
        if isinstance(value, bytes):
            raise self.error(f"bytes literal {self.snippet(node)} is not allowed")
        if isinstance(value, complex):
            raise self.error(f"complex literal {self.snippet(node)} is not allowed")
        if value is None:
            raise self.error("None is not allowed")
        if value is Ellipsis:
            raise self.error("'...' is not allowed")
        if not isinstance(value, (int, float)):
            raise self.error(f"literal {self.snippet(node)} is not allowed")
        try:
            number = float(value)
        except OverflowError:
            number = float("inf")
        if not np.isfinite(number):
            raise self.error(f"number {self.snippet(node)} is too large for a 64-bit float")
        constant = np.float64(number)
        return lambda env: constant

    def visit_Name(self, node: ast.Name, depth: int) -> _Evaluator:
        name = node.id
        if name in self.variables:
            self.used.add(name)
            return lambda env: env[name]
        if name in CONSTANTS:
            constant = np.float64(CONSTANTS[name])
            return lambda env: constant
        if name in _FUNCTION_TABLE:
            raise self.error(f"function {name!r} must be called with arguments, e.g. {name}(x)")
        candidates = (*self.variables, *CONSTANTS, *FUNCTIONS)
        raise self.unknown_name(name, "name", candidates, f"allowed names: {self.allowed_names()}")

    def visit_UnaryOp(self, node: ast.UnaryOp, depth: int) -> _Evaluator:
        operand = self.build(node.operand, depth)
        if isinstance(node.op, ast.Not):
            return lambda env: np.logical_not(operand(env)).astype(np.float64)
        if isinstance(node.op, ast.Invert):
            raise self.error(f"operator '~' in {self.snippet(node)} is not allowed (use 'not')")
        _, func = _UNARY_OPS[type(node.op)]
        return lambda env: func(operand(env))

    def visit_BinOp(self, node: ast.BinOp, depth: int) -> _Evaluator:
        rejected = _REJECTED_BINARY_OPS.get(type(node.op))
        if rejected is not None:
            symbol, hint = rejected
            raise self.error(f"operator {symbol!r} in {self.snippet(node)} is not allowed ({hint})")
        _, func = _BINARY_OPS[type(node.op)]
        left = self.build(node.left, depth)
        right = self.build(node.right, depth)
        return lambda env: func(left(env), right(env))

    def visit_BoolOp(self, node: ast.BoolOp, depth: int) -> _Evaluator:
        func = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        operands = [self.build(value, depth) for value in node.values]

        def evaluate(env: dict[str, np.ndarray]) -> Any:
            result = operands[0](env)
            for operand in operands[1:]:
                result = func(result, operand(env))
            return np.asarray(result, dtype=np.float64)

        return evaluate

    def visit_Compare(self, node: ast.Compare, depth: int) -> _Evaluator:
        funcs = []
        for op in node.ops:
            if type(op) in _REJECTED_COMPARE_OPS:
                symbol = _REJECTED_COMPARE_OPS[type(op)]
                raise self.error(f"operator {symbol!r} in {self.snippet(node)} is not allowed")
            funcs.append(_COMPARE_OPS[type(op)][1])
        first = self.build(node.left, depth)
        rest = [self.build(c, depth) for c in node.comparators]
        steps = list(zip(funcs, rest))

        def evaluate(env: dict[str, np.ndarray]) -> Any:
            left = first(env)
            result: Any = None
            for func, operand in steps:
                right = operand(env)
                value = func(left, right)
                result = value if result is None else np.logical_and(result, value)
                left = right
            return np.asarray(result, dtype=np.float64)

        return evaluate

    def visit_IfExp(self, node: ast.IfExp, depth: int) -> _Evaluator:
        cond = self.build(node.test, depth)
        yes = self.build(node.body, depth)
        no = self.build(node.orelse, depth)
        return lambda env: np.where(cond(env), yes(env), no(env))

    def visit_Call(self, node: ast.Call, depth: int) -> _Evaluator:
        func_node = node.func
        if isinstance(func_node, ast.Attribute):
            raise self.error(
                f"attribute access {self.snippet(func_node)} is not allowed "
                "(call functions by plain name, e.g. sin(x))"
            )
        if not isinstance(func_node, ast.Name):
            raise self.error(
                f"call through an expression {self.snippet(node)} is not allowed; "
                "call a function by its plain name, e.g. sin(x)"
            )
        if (func_node.lineno, func_node.col_offset) != (node.lineno, node.col_offset):
            # The callee is wrapped in parentheses, as in "(sin)(x)".
            raise self.error(
                f"call through an expression {self.snippet(node)} is not allowed; "
                "call a function by its plain name, e.g. sin(x)"
            )
        name = func_node.id
        if name not in _FUNCTION_TABLE:
            if name in self.variables or name in CONSTANTS:
                raise self.error(f"{name!r} is not a function; allowed functions: {', '.join(FUNCTIONS)}")
            raise self.unknown_name(name, "function", FUNCTIONS, f"allowed functions: {', '.join(FUNCTIONS)}")
        for keyword_node in node.keywords:
            if keyword_node.arg is None:
                raise self.error(f"'**' argument unpacking in {self.snippet(node)} is not allowed")
            raise self.error(
                f"keyword argument '{keyword_node.arg}=' in {name}() is not allowed; pass arguments by position"
            )
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self.error(f"starred argument {self.snippet(arg)} in {name}() is not allowed")
        args = [self.build(arg, depth) for arg in node.args]
        impl, least, most = _FUNCTION_TABLE[name]
        count = len(node.args)
        if count < least or (most is not None and count > most):
            if most is None:
                wanted = f"at least {least} arguments"
            else:
                wanted = f"{least} argument" + ("s" if least != 1 else "")
            raise self.error(f"{name}() takes {wanted}, got {count}")
        if len(args) == 1:
            (only,) = args
            return lambda env: impl(only(env))
        return lambda env: impl(*[arg(env) for arg in args])

    # Whitelist: the only node types that can appear in an accepted expression.
    _VISITORS: dict[type, Callable[..., _Evaluator]] = {
        ast.Constant: visit_Constant,
        ast.Name: visit_Name,
        ast.UnaryOp: visit_UnaryOp,
        ast.BinOp: visit_BinOp,
        ast.BoolOp: visit_BoolOp,
        ast.Compare: visit_Compare,
        ast.IfExp: visit_IfExp,
        ast.Call: visit_Call,
    }
