"""Whitelist expression grammar for spec strings.

Spec fields such as a time variation ``1 + 0.2*sin(t)`` or a bounding function are strings.
They are parsed with :func:`ast.parse` in ``mode="eval"`` (which only builds a syntax tree and
runs nothing) and every node is checked against a whitelist: numbers, names, the operators
``+ - * / **`` and unary minus, and calls of the functions in :data:`FUNCTIONS`. Anything else
(attributes, subscripts, lambdas, comprehensions, keyword arguments, strings, ...) is rejected
before the tree is turned into a small closure over numpy. No spec text ever reaches ``eval``,
``exec`` or ``sympify``.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .errors import ExpressionError

#: Functions an expression may call, with their arity.
FUNCTIONS: dict[str, tuple[Callable[..., object], int]] = {
    "sin": (np.sin, 1),
    "cos": (np.cos, 1),
    "tan": (np.tan, 1),
    "exp": (np.exp, 1),
    "log": (np.log, 1),
    "sqrt": (np.sqrt, 1),
    "abs": (np.abs, 1),
    "tanh": (np.tanh, 1),
    "atan": (np.arctan, 1),
    "sign": (np.sign, 1),
    "min": (np.minimum, 2),
    "max": (np.maximum, 2),
}

#: Names every expression knows.
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}

#: Longest expression accepted; a bound on the parser's work, not a style rule.
MAX_LENGTH = 4000

_BINOPS: dict[type, Callable[[object, object], object]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}

Evaluator = Callable[[Mapping[str, object]], object]


@dataclass(frozen=True)
class Expression:
    """A parsed, whitelisted expression.

    Attributes
    ----------
    text
        The source text, as written in the spec.
    names
        The free variable names the expression uses (constants such as ``pi`` excluded).
    """

    text: str
    names: frozenset[str]
    _fn: Evaluator = field(repr=False, compare=False)

    def __call__(self, env: Mapping[str, object]) -> object:
        """Evaluate with numpy semantics; ``env`` maps every name in :attr:`names`."""
        missing = self.names - set(env)
        if missing:
            raise ExpressionError(f"no value for {', '.join(sorted(missing))} in {self.text!r}")
        with np.errstate(all="ignore"):
            return self._fn(env)

    def uses_t(self) -> bool:
        """Whether the expression depends on time ``t``."""
        return "t" in self.names


def parse(text: str, allowed_names: frozenset[str] | set[str] | None = None) -> Expression:
    """Parse ``text`` under the whitelist grammar.

    Parameters
    ----------
    text
        The expression.
    allowed_names
        Free names the expression may use besides :data:`CONSTANTS`; ``None`` allows any name
        (it must then be supplied at evaluation).

    Raises
    ------
    ExpressionError
        With a message saying what is not allowed, when the text does not parse or uses
        anything outside the grammar.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"does not parse: {exc.msg} in {text!r}") from None
    except (ValueError, RecursionError, MemoryError):
        raise ExpressionError(f"does not parse: {text!r}") from None
    names: set[str] = set()
    fn = _compile(tree.body, names, allowed_names)
    return Expression(text=text, names=frozenset(names), _fn=fn)


def _compile(
    node: ast.AST, names: set[str], allowed: frozenset[str] | set[str] | None
) -> Evaluator:
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"only numbers are allowed as literals, got {value!r}")
        number = float(value)
        return lambda env: number
    if isinstance(node, ast.Name):
        name = node.id
        if name in CONSTANTS:
            constant = CONSTANTS[name]
            return lambda env: constant
        if name in FUNCTIONS:
            raise ExpressionError(f"function {name!r} used without a call")
        if allowed is not None and name not in allowed:
            known = ", ".join(sorted(set(allowed) | set(CONSTANTS)))
            raise ExpressionError(f"unknown name {name!r} (known: {known})")
        names.add(name)
        return lambda env: env[name]
    if isinstance(node, ast.BinOp):
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise ExpressionError(f"operator {type(node.op).__name__} is not allowed")
        left = _compile(node.left, names, allowed)
        right = _compile(node.right, names, allowed)
        return lambda env: op(left(env), right(env))
    if isinstance(node, ast.UnaryOp):
        operand = _compile(node.operand, names, allowed)
        if isinstance(node.op, ast.USub):
            return lambda env: np.negative(operand(env))
        if isinstance(node.op, ast.UAdd):
            return operand
        raise ExpressionError(f"operator {type(node.op).__name__} is not allowed")
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            allowed_fns = ", ".join(sorted(FUNCTIONS))
            raise ExpressionError(
                f"call of {ast.unparse(node.func)!r} is not allowed (allowed: {allowed_fns})"
            )
        if node.keywords:
            raise ExpressionError("keyword arguments are not allowed")
        func, arity = FUNCTIONS[node.func.id]
        if len(node.args) != arity:
            raise ExpressionError(
                f"{node.func.id}() takes {arity} argument(s), got {len(node.args)}"
            )
        args = [_compile(a, names, allowed) for a in node.args]
        if arity == 1:
            (a0,) = args
            return lambda env: func(a0(env))
        a0, a1 = args
        return lambda env: func(a0(env), a1(env))
    raise ExpressionError(f"{type(node).__name__} is not allowed in an expression")
