"""Tests of the whitelist expression grammar (fjm_verify/expr.py)."""

from __future__ import annotations

import builtins
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from fjm_verify import expr
from fjm_verify.errors import ExpressionError

PAYLOAD = "__import__('os').system('touch pwned')"


def value(text: str, **env: object) -> object:
    return expr.parse(text)(env)


@pytest.fixture(autouse=True)
def _isolated_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run every test in an empty directory: should a payload ever run, it cannot touch the
    repository, and the tests that look for its file see it."""
    monkeypatch.chdir(tmp_path)


# --------------------------------------------------------------------------------------------
# What the grammar accepts, and that it computes the right numbers
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1 + 2*3", 7.0),
        ("2**3**2", 512.0),  # right-associative, as in Python and in mathematics
        ("-2**2", -4.0),  # unary minus binds weaker than **
        ("10 - 3 - 2", 5.0),  # left-associative chain
        ("100/10/5", 2.0),
        ("2*3 - 4/2 + +1", 5.0),
        ("(1 + 2)*(3 - 5)", -6.0),
        ("1e-3*1000", 1.0),
        ("pi", math.pi),
        ("e", math.e),
        ("7", 7.0),
    ],
)
def test_arithmetic(text: str, expected: float) -> None:
    assert value(text) == pytest.approx(expected, rel=1e-15, abs=0.0)


@pytest.mark.parametrize(
    ("name", "reference", "arity"),
    [
        ("sin", np.sin, 1), ("cos", np.cos, 1), ("tan", np.tan, 1), ("exp", np.exp, 1),
        ("log", np.log, 1), ("sqrt", np.sqrt, 1), ("abs", np.abs, 1), ("tanh", np.tanh, 1),
        ("atan", np.arctan, 1), ("sign", np.sign, 1), ("min", np.minimum, 2),
        ("max", np.maximum, 2),
    ],
)
def test_functions_match_numpy(name: str, reference: object, arity: int) -> None:
    x = np.linspace(0.1, 3.0, 7)
    y = np.linspace(2.0, -1.0, 7)
    text = f"{name}(x)" if arity == 1 else f"{name}(x, y)"
    got = expr.parse(text)({"x": x, "y": y})
    want = reference(x) if arity == 1 else reference(x, y)  # type: ignore[operator]
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0.0)


def test_every_listed_function_is_tested() -> None:
    assert set(expr.FUNCTIONS) == {"sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh",
                                   "atan", "sign", "min", "max"}


def test_vectorised_time_variation() -> None:
    t = np.linspace(0.0, 20.0, 101)
    got = expr.parse("1 + 0.2*sin(t)")({"t": t})
    np.testing.assert_allclose(got, 1 + 0.2 * np.sin(t), rtol=1e-15, atol=0.0)


def test_names_and_uses_t() -> None:
    e = expr.parse("a*t + b*pi", allowed_names={"a", "b", "t"})
    assert e.names == frozenset({"a", "b", "t"})  # pi is built in, not a free name
    assert e.uses_t()
    assert not expr.parse("2*a", allowed_names={"a"}).uses_t()
    assert e({"a": 2.0, "b": 1.0, "t": 3.0}) == pytest.approx(6.0 + math.pi, rel=1e-15)


def test_missing_value_at_evaluation() -> None:
    with pytest.raises(ExpressionError, match="no value for b"):
        expr.parse("a + b")({"a": 1.0})


def test_long_polynomial_is_one_level() -> None:
    # A long sum is a chain, not deep nesting: far more terms than MAX_DEPTH still work and
    # evaluate without recursion trouble.
    n = 3 * expr.MAX_DEPTH
    text = " + ".join(f"{k}*x**2" for k in range(1, n + 1))
    assert len(text) < expr.MAX_LENGTH
    assert expr.parse(text)({"x": 2.0}) == pytest.approx(4.0 * n * (n + 1) / 2, rel=1e-12)
    prod = "*".join(["x"] * 400)
    assert expr.parse(prod)({"x": 1.001}) == pytest.approx(1.001**400, rel=1e-12)


def test_float_semantics_no_huge_integers() -> None:
    # literals are float64: 10**400 overflows to inf at once instead of building a huge int
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert value("10**400") == math.inf
        assert value("9**9**9**9") == math.inf
        assert value("1/0") == math.inf  # no RuntimeWarning escapes either
        assert np.isnan(value("sqrt(-1)"))


# --------------------------------------------------------------------------------------------
# What it rejects
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (PAYLOAD, "call of \"__import__('os').system\" is not allowed"),
        ("__import__('os')", "call of '__import__' is not allowed"),
        ("().__class__.__bases__[0].__subclasses__()", "is not allowed"),
        ("t.real", "attribute access"),
        ("x[0]", "indexing"),
        ("lambda: 0", "lambda is not allowed"),
        ("[x for x in (1, 2)]", "ListComp is not allowed"),
        ("'a'", "only real numbers are allowed as literals"),
        ("b'a'", "only real numbers are allowed as literals"),
        ("1j", "only real numbers"),
        ("True", "only real numbers"),
        ("1e999", "is not finite"),
        ("sin(x=1)", "keyword arguments are not allowed"),
        ("sin(1, 2)", "sin() takes 1 argument(s), got 2"),
        ("max(1)", "max() takes 2 argument(s), got 1"),
        ("sin(*x)", "takes 1 argument(s)"),
        ("sin", "function 'sin' used without a call"),
        ("7 % 2", "operator '%' is not allowed"),
        ("7 // 2", "operator '//' is not allowed"),
        ("~1", "operator '~' is not allowed"),
        ("not 1", "operator 'not' is not allowed"),
        ("1 < 2", "comparisons are not allowed"),
        ("1 and 2", "and/or are not allowed"),
        ("1 if t else 2", "if/else is not allowed"),
        ("f'{t}'", "f-strings are not allowed"),
        ("(x := 1)", "NamedExpr is not allowed"),
        ("eval('1')", "call of 'eval' is not allowed"),
        ("exec('x = 1')", "call of 'exec' is not allowed"),
        ("open('pwned', 'w')", "call of 'open' is not allowed"),
        ("x = 1", "does not parse"),
        ("1 +", "does not parse"),
        ("import os", "does not parse"),
        ("", "empty expression"),
        ("   ", "empty expression"),
        ("\x00", "the character '\\x00' (U+0000)"),
        # what is shown is what is evaluated (a hostile test: a comment, a terminal escape, a
        # right-to-left override carried hidden text into the certificate)
        ("1 + e1 # + 5*e1", "a comment ('#')"),
        ("1 + \x1b[31me1", "(U+001B)"),
        ("1 + \u202ee1", "RIGHT-TO-LEFT OVERRIDE (U+202E)"),
        ("1 + e1\u200b", "ZERO WIDTH SPACE (U+200B)"),
        ("\uff45" + "1 + 1", "FULLWIDTH LATIN SMALL LETTER E"),
    ],
)
def test_rejected(text: str, message: str) -> None:
    with pytest.raises(ExpressionError) as info:
        expr.parse(text)
    assert message in str(info.value)


def test_non_string_rejected() -> None:
    with pytest.raises(ExpressionError, match="expected an expression string, got int"):
        expr.parse(3)  # type: ignore[arg-type]


def test_allowed_names_enforced() -> None:
    with pytest.raises(ExpressionError, match="unknown name 'y'"):
        expr.parse("x + y", allowed_names={"x"})
    # dunder names are plain free names: rejected when not allowed, never looked up
    with pytest.raises(ExpressionError, match="unknown name '__builtins__'"):
        expr.parse("__builtins__", allowed_names={"t"})


def test_huge_input_rejected_gracefully() -> None:
    too_long = "1+" * expr.MAX_LENGTH + "1"
    with pytest.raises(ExpressionError, match="longer than"):
        expr.parse(too_long)


@pytest.mark.parametrize(
    "text",
    [
        "(" * 300 + "1" + ")" * 300,  # Python's parser refuses: a SyntaxError
        "-" * 3000 + "1",  # deep unary chain
        "sin(" * 500 + "t" + ")" * 500,  # deep calls
        "2**" * 1000 + "2",  # deep right-associative power tower
    ],
)
def test_deep_nesting_rejected_without_recursion_error(text: str) -> None:
    with pytest.raises(ExpressionError):  # a RecursionError would fail this test
        expr.parse(text)


def test_depth_limit_is_exact() -> None:
    def nested(k: int) -> str:
        return "sin(" * k + "t" + ")" * k

    ok = expr.parse(nested(expr.MAX_DEPTH))
    assert ok({"t": 0.0}) == 0.0
    with pytest.raises(ExpressionError, match=f"nested more than {expr.MAX_DEPTH} levels"):
        expr.parse(nested(expr.MAX_DEPTH + 1))


# --------------------------------------------------------------------------------------------
# Nothing runs
# --------------------------------------------------------------------------------------------


def test_payload_would_run_if_evaluated(tmp_path: Path) -> None:
    """Control for the next test: executed by Python, the payload does create the file."""
    subprocess.run([sys.executable, "-c", PAYLOAD], cwd=tmp_path, check=True)
    assert (tmp_path / "pwned").exists()


def test_payload_does_not_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for text in (PAYLOAD, f"1 + {PAYLOAD}", f"sin({PAYLOAD})", f"-({PAYLOAD})**2"):
        with pytest.raises(ExpressionError):
            expr.parse(text)
        with pytest.raises(ExpressionError):
            expr.parse(text, allowed_names={"t"})
    assert not (tmp_path / "pwned").exists()


def test_no_eval_or_exec(monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("eval/exec called")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    e = expr.parse("sqrt(abs(x)) + max(x, 2)*exp(-t)")
    assert e({"x": -4.0, "t": 0.0}) == pytest.approx(4.0, rel=1e-15)
    with pytest.raises(ExpressionError):
        expr.parse(PAYLOAD)


# ---- symbolic derivative (the rate proof's) ---------------------------------------------------

_DERIVATIVE_CASES = [
    "1 + 0.2*sin(t)", "1 + 0.1*sin(400*pi*t)", "t**2/(1 + t)", "exp(-t)*cos(3*t)",
    "sqrt(1 + t**2)", "atan(t) - tanh(2*t)", "2**t", "t**t", "-(3*t)", "log(2 + t)",
    "tan(t/10)", "(1 + t)**-2", "1/(2 + sin(t))", "abs(t - 1.5)*3",
]


@pytest.mark.parametrize("text", _DERIVATIVE_CASES)
def test_symbolic_derivative_matches_finite_differences(text: str) -> None:
    """expr.derivative is checked against central differences, independently of the
    forward-mode slope it sits beside."""
    d = expr.derivative(text, "t")
    assert d is not None
    f, df = expr.parse(text), expr.parse(d)
    t = np.linspace(0.11, 2.93, 97)     # away from the kink of abs at 1.5
    h = 1e-6
    fd = (np.asarray(f({"t": t + h})) - np.asarray(f({"t": t - h}))) / (2 * h)
    assert np.allclose(df({"t": t}), fd, rtol=1e-6, atol=1e-6)


def test_derivative_of_what_does_not_depend_on_t_is_none() -> None:
    assert expr.derivative("3*pi + sin(2)", "t") is None
    assert expr.derivative("sign(t - 1)", "t") is None   # a jump: a value, checked as one


def test_derivative_dominates_at_kinks() -> None:
    """|d max(a, b)| is bounded by max(|da|, |db|) on both sides of a crossing."""
    d = expr.derivative("max(sin(t), 2*cos(t))", "t")
    assert d is not None
    t = np.linspace(0, 6, 601)
    bound = np.asarray(expr.parse(d)({"t": t}))
    exact = np.abs(np.where(np.sin(t) > 2 * np.cos(t), np.cos(t), -2 * np.sin(t)))
    assert np.all(bound >= exact - 1e-12)


def test_directional_derivative_of_functions_with_a_constant_argument_and_at_zero() -> None:
    """expr.directional: min/max with a constant argument (its rate a scalar 0 beside an
    array), sqrt of a square at 0 (0, not NaN), abs at 0 (0); elsewhere the central
    difference."""
    from fjm_verify.expr import directional

    x = np.array([-0.7, 0.0, 0.3, 1.2])
    dx = np.array([0.5, 2.0, -1.0, 0.25])
    text = "min(x, 0.5) + max(0.1, x) + sqrt(x**2) + abs(x) + x**3"
    value, rate = directional(text, {"x": x}, {"x": dx})
    assert np.all(np.isfinite(rate))
    h = 1e-6
    fd = (directional(text, {"x": x + h * dx}, {})[0]
          - directional(text, {"x": x - h * dx}, {})[0]) / (2 * h)
    away = x != 0
    assert np.allclose(rate[away], fd[away], rtol=1e-6, atol=1e-9)
    # at 0, sqrt(x**2) and abs(x) move at 0 (the central difference's value) and x**3 too;
    # min(x, 0.5) moves with x, max(0.1, x) does not
    assert rate[1] == pytest.approx(dx[1])
    # u**0 is constant, also at u = 0 (0 * inf would be NaN)
    assert directional("x**0 + x**p", {"x": x, "p": 0.0}, {"x": dx})[1].tolist() == [0.0] * 4
