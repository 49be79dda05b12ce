"""Tests of the safe expression evaluator in fossph.app.expressions."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from fossph.app.expressions import (
    CONSTANTS,
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    Expression,
    suggest,
)
from fossph.errors import InputError

X = np.linspace(-0.9, 0.9, 7)
Y = np.linspace(0.1, 2.0, 7)


def ev(text: str, **values):
    return Expression(text)(**values)


# ---------------------------------------------------------------- arithmetic


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1 + 2 * 3", 7.0),
        ("(1 + 2) * 3", 9.0),
        ("2 ** 3 ** 2", 512.0),  # right-associative
        ("-2 ** 2", -4.0),  # unary minus binds looser than **
        ("(-2) ** 2", 4.0),
        ("10 - 4 - 3", 3.0),
        ("12 / 4 / 3", 1.0),
        ("7 % 3", 1.0),
        ("-7 % 3", 2.0),  # Python/numpy sign convention
        ("+5 - -2", 7.0),
        ("1 / 2", 0.5),  # true division even for integer literals
        ("1_000 * 1e-3", 1.0),
        ("2 * pi", 2 * np.pi),
        ("e ** 2", np.e**2),
    ],
)
def test_arithmetic_and_precedence(text, expected):
    result = ev(text)
    assert isinstance(result, np.ndarray)
    assert result.dtype == np.float64
    assert result.shape == ()
    assert result == pytest.approx(expected, rel=1e-15)


def test_arrays_and_precedence():
    got = ev("1 + 2*x**2 - y/3 % 2", x=X, y=Y)
    np.testing.assert_allclose(got, 1 + 2 * X**2 - np.mod(Y / 3, 2), rtol=1e-15)


def test_constants_are_numpy_values():
    assert CONSTANTS == {"pi": np.pi, "e": np.e}
    np.testing.assert_allclose(ev("sin(pi*x) + e*x", x=X), np.sin(np.pi * X) + np.e * X)


# ---------------------------------------------------------------- broadcasting


def test_broadcast_array_and_scalar():
    got = ev("x * t + 1", x=X, t=2.0)
    assert got.shape == X.shape
    np.testing.assert_allclose(got, X * 2.0 + 1)


def test_broadcast_two_dimensional_grid():
    xs = X[:, None]
    got = ev("x + 10*y", x=xs, y=Y[:4])
    assert got.shape == (X.size, 4)
    np.testing.assert_allclose(got, xs + 10 * Y[:4])


def test_constant_expression_fills_shape_of_given_values():
    expr = Expression("300")
    assert expr.is_constant
    assert expr.names == frozenset()
    got = expr(x=X, t=0.0)
    assert got.shape == X.shape
    np.testing.assert_array_equal(got, np.full_like(X, 300.0))
    assert expr().shape == ()


def test_time_only_expression_gives_one_value_per_point():
    got = ev("100*exp(-t)", x=X, y=Y, t=1.0)
    np.testing.assert_allclose(got, np.full(X.shape, 100 * np.exp(-1.0)))


def test_result_is_a_new_float_array():
    xi = np.arange(4)  # integer input is converted
    got = ev("x", x=xi)
    assert got.dtype == np.float64
    got[0] = 99.0
    assert xi[0] == 0


def test_names_and_is_constant():
    expr = Expression("100 + 50*sin(pi*x)*exp(-t)")
    assert expr.names == {"x", "t"}
    assert not expr.is_constant
    assert Expression("sin(pi/2) + e").is_constant


def test_incompatible_shapes_raise_input_error():
    with pytest.raises(InputError, match="incompatible shapes"):
        ev("x + y", x=np.ones(3), y=np.ones(4))


def test_missing_variable_at_call_time():
    expr = Expression("x + t", field="source")
    with pytest.raises(InputError) as info:
        expr(x=X)
    msg = str(info.value)
    assert msg.startswith("source: ")
    assert "t" in msg and "\n" not in msg


def test_unknown_keyword_at_call_time():
    with pytest.raises(TypeError, match="'T'"):
        Expression("x")(x=1.0, T=2.0)


# ---------------------------------------------------------------- functions

UNARY = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "arcsin": np.arcsin,
    "arccos": np.arccos,
    "arctan": np.arctan,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "exp": np.exp,
    "abs": np.abs,
    "floor": np.floor,
    "ceil": np.ceil,
    "sign": np.sign,
}
POSITIVE = {"log": np.log, "log10": np.log10, "sqrt": np.sqrt}
BINARY = {
    "arctan2": np.arctan2,
    "minimum": np.minimum,
    "maximum": np.maximum,
    "hypot": np.hypot,
    "heaviside": np.heaviside,
}


@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_function(name):
    np.testing.assert_allclose(ev(f"{name}(x)", x=X), UNARY[name](X), rtol=1e-15)


@pytest.mark.parametrize("name", sorted(POSITIVE))
def test_function_of_positive_argument(name):
    np.testing.assert_allclose(ev(f"{name}(y)", y=Y), POSITIVE[name](Y), rtol=1e-15)


@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_function(name):
    xs = np.array([-1.0, 0.0, 0.5, 2.0])
    ys = np.array([0.5, 0.25, -3.0, 2.0])
    np.testing.assert_allclose(ev(f"{name}(x, y)", x=xs, y=ys), BINARY[name](xs, ys), rtol=1e-15)


def test_where_and_clip():
    np.testing.assert_array_equal(ev("where(x < 0, -1, x)", x=X), np.where(X < 0, -1.0, X))
    np.testing.assert_array_equal(ev("clip(x, -0.5, 0.25)", x=X), np.clip(X, -0.5, 0.25))


def test_minimum_maximum_take_several_arguments():
    np.testing.assert_array_equal(ev("minimum(x, y, 0.3)", x=X, y=Y), np.minimum(np.minimum(X, Y), 0.3))
    np.testing.assert_array_equal(ev("maximum(x, -x, 0.5)", x=X), np.maximum(np.abs(X), 0.5))


def test_every_function_is_tested():
    tested = set(UNARY) | set(POSITIVE) | set(BINARY) | {"where", "clip"}
    assert tested == set(FUNCTIONS)


# ---------------------------------------------------------------- logic


def test_comparisons_give_one_and_zero():
    xs = np.array([0.0, 0.5, 1.0])
    for op, func in [("<", np.less), ("<=", np.less_equal), (">", np.greater),
                     (">=", np.greater_equal), ("==", np.equal), ("!=", np.not_equal)]:
        got = ev(f"x {op} 0.5", x=xs)
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, func(xs, 0.5).astype(float))


def test_chained_comparison():
    np.testing.assert_array_equal(ev("-0.5 < x <= 0.3", x=X), ((X > -0.5) & (X <= 0.3)).astype(float))
    np.testing.assert_array_equal(ev("0 < x < y < 1.5", x=X, y=Y), ((X > 0) & (X < Y) & (Y < 1.5)).astype(float))


def test_and_or_not_elementwise():
    got = ev("x > 0 and y < 1 or not x < 0.8", x=X, y=Y)
    expected = ((X > 0) & (Y < 1)) | ~(X < 0.8)
    np.testing.assert_array_equal(got, expected.astype(float))
    np.testing.assert_array_equal(ev("x and y", x=np.array([0.0, 2.0, 3.0]), y=np.array([1.0, 0.0, 4.0])),
                                  [0.0, 0.0, 1.0])


def test_conditional_expression():
    got = ev("100 if x < 0.5 else 20*t", x=X, t=3.0)
    np.testing.assert_array_equal(got, np.where(X < 0.5, 100.0, 60.0))


def test_comparison_used_as_number():
    np.testing.assert_array_equal(ev("(x < 0) * 100 - (x >= 0)", x=X), np.where(X < 0, 100.0, -1.0))


# ---------------------------------------------------------------- example strings


def test_examples_from_the_docs():
    t = 0.7
    np.testing.assert_allclose(
        ev("100 + 50*sin(pi*x)*exp(-t)", x=X, t=t), 100 + 50 * np.sin(np.pi * X) * np.exp(-t), rtol=1e-15
    )
    np.testing.assert_array_equal(ev("where(x < 0.5, 1, 0)", x=X), np.where(X < 0.5, 1.0, 0.0))
    temps = np.array([250.0, 300.0, 1000.0])
    got = Expression("1e3 * T**2", variables=("T",), field="source")(T=temps)
    np.testing.assert_allclose(got, 1e3 * temps**2, rtol=1e-15)


def test_whitespace_and_multiline_text():
    expr = Expression("  (1 +\n   2*x)  ")
    assert expr.text == "(1 +\n   2*x)"
    np.testing.assert_allclose(expr(x=X), 1 + 2 * X)


# ---------------------------------------------------------------- non-finite values


def test_floating_point_problems_are_silent_on_call():
    got = ev("log(x) + 1/(x - 0.5)", x=np.array([0.0, 0.5, 1.0]))
    assert got[0] == -np.inf
    assert not np.isfinite(got[1])
    assert got[2] == pytest.approx(2.0)
    assert np.isnan(ev("sqrt(-1)"))
    assert np.isnan(ev("arcsin(2)"))


def test_finite_raises_naming_field_and_point():
    expr = Expression("log(x)", field="initial")
    with pytest.raises(InputError) as info:
        expr.finite(x=np.array([1.0, 0.0, 2.0]), t=0.0)
    msg = str(info.value)
    assert msg.startswith("initial: ") and "\n" not in msg
    assert "log(x)" in msg and "x=0" in msg and "1 of 3" in msg
    np.testing.assert_allclose(expr.finite(x=Y), np.log(Y))


def test_finite_on_scalar():
    with pytest.raises(InputError, match="non-finite"):
        Expression("1/0").finite()


def test_huge_power_is_infinite():
    # 9**9**9 has ~3.7e8 digits: evaluated in floating point it overflows to inf (the time this takes,
    # well under 1 s, is checked by benchmarks/bench_limits.py)
    assert ev("9**9**9") == np.inf
    assert np.all(ev("x**x**x**99", x=np.full(3, 9.0)) == np.inf)


def test_depth_limit_is_usable():
    text = "+".join(["x"] * MAX_DEPTH)  # MAX_DEPTH - 1 nested additions
    assert len(text) < MAX_LENGTH
    np.testing.assert_allclose(ev(text, x=X), MAX_DEPTH * X)


# ---------------------------------------------------------------- rejections


def rejected(text: str, field: str = "initial", **kwargs) -> str:
    with pytest.raises(InputError) as info:
        Expression(text, field=field, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(f"{field}: "), msg
    assert "Traceback" not in msg
    return msg


def test_unknown_name_with_suggestion():
    msg = rejected("100 + sine(x)")
    assert "'sine'" in msg and "did you mean 'sin'?" in msg
    msg = rejected("xx + 1")
    assert "name 'xx' is not allowed" in msg and "did you mean 'x'?" in msg
    assert "allowed names: x, y, z, t, pi, e, sin, cos" in msg
    assert "heaviside" in msg


def test_unknown_name_case_suggestion_and_custom_variables():
    msg = rejected("1e3 * t**2", variables=("T",))
    assert "name 't' is not allowed" in msg and "did you mean 'T'?" in msg


def test_unknown_name_without_close_match():
    msg = rejected("qwertyuiop")
    assert "'qwertyuiop' is not allowed" in msg and "did you mean" not in msg


def test_aliases_get_the_right_suggestion():
    assert "did you mean 'minimum'?" in rejected("min(x, y)")
    assert "did you mean 'maximum'?" in rejected("max(x, 0)")
    assert "did you mean 'log'?" in rejected("ln(x)")
    assert "'inf'" in rejected("inf")


def test_attribute_access():
    msg = rejected("x.__class__")
    assert "attribute access" in msg and "x.__class__" in msg
    msg = rejected("np.sin(x)")
    assert "attribute access" in msg and "np.sin" in msg


def test_dunder_import():
    msg = rejected('__import__("os")')
    assert "__import__" in msg and "not allowed" in msg
    msg = rejected('__import__("os").system("ls")')
    assert "attribute access" in msg


def test_lambda():
    msg = rejected("(lambda: 1)()")
    assert "call through an expression" in msg
    msg = rejected("lambda x: x")
    assert "lambda" in msg


def test_subscript():
    msg = rejected("x[0] + 1")
    assert "subscript" in msg and "x[0]" in msg


@pytest.mark.parametrize("text", ['"abc"', "'os'", "x + 'a'", 'b"a"'])
def test_string_literals(text):
    msg = rejected(text)
    assert "literal" in msg and "not allowed" in msg


def test_fstring():
    msg = rejected('f"{x}"')
    assert "f-string" in msg


def test_keyword_argument():
    msg = rejected("clip(x, a_min=0, a_max=1)")
    assert "keyword argument 'a_min='" in msg and "clip()" in msg
    msg = rejected("sin(**x)")
    assert "'**'" in msg


def test_starred_argument():
    msg = rejected("maximum(*x)")
    assert "starred argument '*x'" in msg


def test_call_of_non_whitelisted_name():
    for name in ("eval", "exec", "open", "getattr", "print"):
        msg = rejected(f"{name}(x)")
        assert f"function '{name}' is not allowed" in msg
        assert "allowed functions: sin," in msg


def test_call_of_variable_or_constant():
    assert "'x' is not a function" in rejected("x(1)")
    assert "'pi' is not a function" in rejected("pi(2)")


def test_call_through_expression():
    for text in ("(sin)(x)", "( sin )(x)", "sin(x)(y)", "(x + 1)(2)"):
        msg = rejected(text)
        assert "call through an expression" in msg, msg


def test_function_name_without_call():
    msg = rejected("sin + 1")
    assert "function 'sin' must be called" in msg


@pytest.mark.parametrize(
    ("text", "construct"),
    [
        ("[x for x in y]", "list comprehension"),
        ("{x for x in y}", "set comprehension"),
        ("{x: 1 for x in y}", "dict comprehension"),
        ("sum(x for x in y)", "function 'sum'"),
        ("minimum(x for x in y)", "generator expression"),
    ],
)
def test_comprehensions(text, construct):
    assert construct in rejected(text)


@pytest.mark.parametrize(
    ("text", "construct"),
    [
        ("(y := 2)", "assignment expression"),
        ("(1, 2)", "tuple"),
        ("[1, 2]", "list"),
        ("{1: 2}", "dict"),
        ("{1, 2}", "set"),
        ("None", "None"),
        ("True", "boolean literal"),
        ("2j", "complex literal"),
        ("...", "'...'"),
        ("1e400", "too large"),
        ("9" * 400, "too large"),
        ("x // 2", "'//'"),
        ("x ^ 2", "'^'"),
        ("x & y", "'&'"),
        ("x @ y", "'@'"),
        ("x << 1", "'<<'"),
        ("~x", "'~'"),
        ("x is y", "'is'"),
        ("x in y", "'in'"),
        ("x not in y", "'not in'"),
        ("sin(x, y)", "sin() takes 1 argument, got 2"),
        ("where(x, 1)", "where() takes 3 arguments, got 2"),
        ("minimum(x)", "minimum() takes at least 2 arguments, got 1"),
    ],
)
def test_other_rejections(text, construct):
    assert construct in rejected(text)


@pytest.mark.parametrize("text", ["1 +* 2", "sin(x", "x if y", "x = 1", "import os", "1 2"])
def test_syntax_error(text):
    msg = rejected(text)
    assert "syntax error" in msg
    assert "SyntaxError" not in msg and "<unknown>" not in msg


def test_syntax_error_mentions_column():
    msg = rejected("1 +* 2")
    assert "'1 +* 2'" in msg and "column 4" in msg


@pytest.mark.parametrize("text", ["", "   ", "\n"])
def test_empty(text):
    assert "empty" in rejected(text)


def test_null_character():
    msg = rejected("x\0")
    # the text is shown escaped (no raw NUL reaches a terminal) and the reason is named
    assert "\0" not in msg and "'x\\x00'" in msg and "null" in msg, msg


def test_over_long_text():
    text = "+".join(["1"] * 501)
    assert len(text) == MAX_LENGTH + 1
    msg = rejected(text)
    assert str(MAX_LENGTH + 1) in msg and str(MAX_LENGTH) in msg


def test_too_deep_nesting():
    assert "nested too deeply" in rejected("-" * 500 + "x")
    assert "nested too deeply" in rejected("+".join(["x"] * 400))
    rejected("(" * 300 + "x" + ")" * 300)  # the parser's own limit, still a one-line InputError


def test_non_string_text():
    msg = rejected(100)  # type: ignore[arg-type]
    assert "expected an expression string" in msg and "int" in msg


@pytest.mark.parametrize("variables", [("x", "sin"), ("pi",), ("1x",), ("lambda",), "xyz"])
def test_bad_variable_names(variables):
    with pytest.raises(InputError):
        Expression("1", variables=variables)


def test_input_error_is_value_error():
    with pytest.raises(ValueError):
        Expression("foo")


# ---------------------------------------------------------------- object protocol


def test_repr_str_eq_hash_and_pickle():
    expr = Expression(" 1 + x ", field="initial")
    assert repr(expr) == "Expression('1 + x', field='initial')"
    assert str(expr) == "1 + x"
    assert expr == Expression("1 + x")
    assert hash(expr) == hash(Expression("1 + x"))
    assert expr != Expression("x + 1")
    for clone in (pickle.loads(pickle.dumps(expr)), copy.deepcopy(expr)):
        assert clone == expr and clone.field == "initial"
        np.testing.assert_allclose(clone(x=X), 1 + X)


def test_module_never_calls_eval_exec_or_compile():
    import ast
    import inspect

    import fossph.app.expressions as module

    banned = {"eval", "exec", "compile", "__import__", "getattr", "open"}
    tree = ast.parse(inspect.getsource(module))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", None)
            assert name not in banned, ast.unparse(node)


# ---------------------------------------------------------------- suggest


def test_suggest():
    assert suggest("sine", ["sin", "cos"]) == " (did you mean 'sin'?)"
    assert suggest("Conductivity", {"conductivity", "density"}) == " (did you mean 'conductivity'?)"
    assert suggest("zzzz", ["sin", "cos"]) == ""
    assert suggest("sin", ["sin"]) == ""
    assert suggest("x", []) == ""
    assert suggest("", ["a"]) == ""
    assert suggest("densty", (k for k in ["density", "dt"])) == " (did you mean 'density'?)"
