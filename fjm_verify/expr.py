"""Whitelist expression grammar for spec strings.

Spec fields such as a time variation ``1 + 0.2*sin(t)`` or a bounding function are strings.
They are parsed with :func:`ast.parse` in ``mode="eval"`` (which only builds a syntax tree and
runs nothing) and every node is checked against a whitelist: numbers, names, the operators
``+ - * / **`` and unary minus, and calls of the functions in :data:`FUNCTIONS`. Anything else
(attributes, subscripts, lambdas, comprehensions, keyword arguments, strings, ...) is rejected
before the tree is turned into a small closure over numpy. No spec text ever reaches ``eval``,
``exec`` or ``sympify``.

Numbers are real and finite (``1e999`` and ``1j`` are rejected); every value is computed in
float64 with numpy, so ``10**400`` gives ``inf`` instead of a huge integer. Input is bounded:
at most :data:`MAX_LENGTH` characters and :data:`MAX_DEPTH` levels of nesting, so a hostile or
runaway expression gives an :class:`~fjm_verify.errors.ExpressionError`, never a
``RecursionError``.
"""

from __future__ import annotations

import ast
import functools
import math
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ExpressionError

#: Functions an expression may call, with their arity.
FUNCTIONS: dict[str, tuple[Callable[..., Any], int]] = {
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

#: Deepest nesting accepted (parentheses, function calls, powers, products inside sums...).
#: A chain ``a + b - c + ...`` or ``a * b / c * ...`` counts as one level however long it is,
#: so long polynomials are fine; the limit keeps parsing and evaluation far from Python's
#: recursion limit.
MAX_DEPTH = 100

_OP_SYMBOLS: dict[type, str] = {
    ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**", ast.Mod: "%",
    ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^",
    ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~", ast.Not: "not", ast.USub: "-",
    ast.UAdd: "+",
}

_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}

Evaluator = Callable[[Mapping[str, Any]], Any]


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

    Returns
    -------
    Expression
        The checked expression; call it with a mapping of its free names to numbers or arrays.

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
    # what is shown is what is evaluated: no comment (hidden text after '#'), no control or
    # format character (terminal escapes, a right-to-left override, zero-width spaces) and
    # nothing outside ASCII (Python folds a fullwidth 'ｅ1' into the name e1)
    odd = next((c for c in text if c == "#" or not (c.isascii() and (c.isprintable()
                                                                  or c in " \t\n"))), None)
    if odd is not None:
        what = ("a comment ('#')" if odd == "#" else
                f"the character {unicodedata.name(odd, repr(odd))} (U+{ord(odd):04X})")
        raise ExpressionError(f"{what} in {_short(text)}: an expression is printable ASCII "
                              "(numbers, names, + - * / ** and parentheses), so that the text "
                              "shown in the certificate is the formula evaluated")
    try:
        # ast.parse only builds the syntax tree; nothing in it is executed.
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"does not parse: {exc.msg} in {_short(text)}") from None
    except ValueError as exc:
        raise ExpressionError(f"does not parse: {exc} in {_short(text)}") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"does not parse: nested too deeply in {_short(text)}") from None
    names: set[str] = set()
    fn = _compile(tree.body, names, allowed_names, 0)
    return Expression(text=text, names=frozenset(names), _fn=fn)


def _short(text: str, limit: int = 80) -> str:
    """``repr`` of ``text``, cut to ``limit`` characters for messages."""
    return repr(text) if len(text) <= limit else repr(text[: limit - 3] + "...")


def _symbol(op: ast.AST) -> str:
    return _OP_SYMBOLS.get(type(op), type(op).__name__)


def _compile(
    node: ast.AST, names: set[str], allowed: frozenset[str] | set[str] | None, depth: int
) -> Evaluator:
    if depth > MAX_DEPTH:
        raise ExpressionError(f"expression nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"only real numbers are allowed as literals, got {value!r}")
        try:
            number = float(value)
        except OverflowError:
            digits = int(abs(int(value)).bit_length() * math.log10(2)) + 1
            raise ExpressionError(f"an integer literal of about {digits} digits is beyond the "
                                  "range of floating point (about 1.8e308)") from None
        if not math.isfinite(number):
            raise ExpressionError(f"number {value!r} is not finite")
        return lambda env: number
    if isinstance(node, ast.Name):
        name = node.id
        if name in CONSTANTS:
            constant = CONSTANTS[name]
            return lambda env: constant
        if name in FUNCTIONS:
            raise ExpressionError(f"function {name!r} used without a call")
        if allowed is not None and name not in allowed:
            known = sorted(set(allowed) | set(CONSTANTS))
            listed = ", ".join(known[:12]) + (", ..." if len(known) > 12 else "")
            raise ExpressionError(f"unknown name {name!r} (known: {listed})")
        names.add(name)
        return lambda env: env[name]
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
        return _compile_chain(node, names, allowed, depth)
    if isinstance(node, ast.BinOp):
        if not isinstance(node.op, ast.Pow):
            raise ExpressionError(f"operator {_symbol(node.op)!r} is not allowed "
                                  "(allowed: + - * / **)")
        base = _compile(node.left, names, allowed, depth + 1)
        exponent = _compile(node.right, names, allowed, depth + 1)
        return lambda env: np.power(base(env), exponent(env))
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise ExpressionError(f"operator {_symbol(node.op)!r} is not allowed")
        operand = _compile(node.operand, names, allowed, depth + 1)
        if isinstance(node.op, ast.USub):
            return lambda env: np.negative(operand(env))
        return operand
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            allowed_fns = ", ".join(sorted(FUNCTIONS))
            try:
                callee = _short(ast.unparse(node.func), 60)  # formats the tree, runs nothing
            except RecursionError:
                callee = "a nested expression"
            raise ExpressionError(f"call of {callee} is not allowed (allowed: {allowed_fns})")
        if node.keywords:
            raise ExpressionError("keyword arguments are not allowed")
        func, arity = FUNCTIONS[node.func.id]
        if len(node.args) != arity or any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(
                f"{node.func.id}() takes {arity} argument(s), got {len(node.args)}"
            )
        args = [_compile(a, names, allowed, depth + 1) for a in node.args]
        if arity == 1:
            (a0,) = args
            return lambda env: func(a0(env))
        a0, a1 = args
        return lambda env: func(a0(env), a1(env))
    what = {ast.Attribute: "attribute access (a.b) is", ast.Subscript: "indexing (a[b]) is",
            ast.Compare: "comparisons are", ast.BoolOp: "and/or are", ast.IfExp: "if/else is",
            ast.Lambda: "lambda is", ast.JoinedStr: "f-strings are"}.get(type(node))
    raise ExpressionError(f"{what or type(node).__name__ + ' is'} not allowed in an expression")


def _compile_chain(
    node: ast.BinOp, names: set[str], allowed: frozenset[str] | set[str] | None, depth: int
) -> Evaluator:
    """A left-leaning chain ``a + b - c ...`` (or ``a * b / c ...``) as one level, looped."""
    additive = isinstance(node.op, (ast.Add, ast.Sub))
    kinds = (ast.Add, ast.Sub) if additive else (ast.Mult, ast.Div)
    tail: list[tuple[ast.AST, ast.AST]] = []
    head: ast.AST = node
    while isinstance(head, ast.BinOp) and isinstance(head.op, kinds):
        tail.append((head.op, head.right))
        head = head.left
    first = _compile(head, names, allowed, depth + 1)
    rest = [
        (_BINOPS[type(op)], _compile(right, names, allowed, depth + 1))
        for op, right in reversed(tail)
    ]

    def evaluate(env: Mapping[str, Any]) -> Any:
        acc = first(env)
        for op, term in rest:
            acc = op(acc, term(env))
        return acc

    return evaluate


_DERIVATIVES: dict[str, Callable[..., tuple[Any, Any]]] = {
    "sin": lambda u, du: (np.sin(u), np.cos(u) * du),
    "cos": lambda u, du: (np.cos(u), -np.sin(u) * du),
    "tan": lambda u, du: (np.tan(u), du / np.cos(u) ** 2),
    "exp": lambda u, du: (np.exp(u), np.exp(u) * du),
    "log": lambda u, du: (np.log(u), du / u),
    "sqrt": lambda u, du: (np.sqrt(u), du / (2 * np.sqrt(u))),
    "abs": lambda u, du: (np.abs(u), np.sign(u) * du),
    "tanh": lambda u, du: (np.tanh(u), (1 - np.tanh(u) ** 2) * du),
    "atan": lambda u, du: (np.arctan(u), du / (1 + u**2)),
    "sign": lambda u, du: (np.sign(u), 0 * du),
    "min": lambda u, du, v, dv: (np.minimum(u, v), np.where(u <= v, du, dv)),
    "max": lambda u, du, v, dv: (np.maximum(u, v), np.where(u >= v, du, dv)),
}


def derivative(text: str, name: str) -> str | None:
    """d(text)/d(name) as an expression of the same whitelist (None: identically 0).

    Symbolic differentiation of the parsed, whitelisted syntax tree (the string is never
    evaluated), so that the derivative can be enclosed on intervals
    (:func:`fjm_verify.interval.enclose`). Where the expression is not differentiable the
    result dominates every one-sided derivative in magnitude: ``abs`` gives ``sign(u) du``,
    ``min``/``max`` give ``max(abs(da), abs(db))``; ``sign`` gives 0 (its jumps are values,
    which callers check as values).

    Parameters
    ----------
    text
        A whitelisted expression.
    name
        The variable to differentiate by (e.g. 't').

    Returns
    -------
    str or None
        The derivative as expression text (itself checked by the whitelist); None when
        ``text`` does not depend on ``name``.
    """
    parse(text)  # the whitelist first
    tree = ast.parse(text.strip(), mode="eval").body

    def g(node: ast.AST) -> str:
        return "(" + ast.unparse(node) + ")"

    def mul(a: str | None, b: str) -> str | None:
        return None if a is None else f"({a})*{b}"

    def d(node: ast.AST) -> str | None:
        if isinstance(node, ast.Constant):
            return None
        if isinstance(node, ast.Name):
            return "1" if node.id == name else None
        if isinstance(node, ast.UnaryOp):
            du = d(node.operand)
            if du is None:
                return None
            return f"(-({du}))" if isinstance(node.op, ast.USub) else du
        if isinstance(node, ast.BinOp):
            u, v = node.left, node.right
            du, dv = d(u), d(v)
            if isinstance(node.op, (ast.Add, ast.Sub)):
                sign = "+" if isinstance(node.op, ast.Add) else "-"
                if du is None and dv is None:
                    return None
                if dv is None:
                    return du
                return f"({du or '0'}){sign}({dv})"
            if isinstance(node.op, ast.Mult):
                terms = [t for t in (mul(du, g(v)), mul(dv, g(u))) if t is not None]
                return "+".join(terms) if terms else None
            if isinstance(node.op, ast.Div):
                terms = []
                if du is not None:
                    terms.append(f"({du})/{g(v)}")
                if dv is not None:
                    terms.append(f"-({g(u)}*({dv}))/({g(v)}**2)")
                return "".join(terms) if terms else None
            # power
            if dv is None:
                if du is None:
                    return None
                if not any(isinstance(x, ast.Name) for x in ast.walk(v)):
                    # a constant exponent: write k - 1 as one literal, so that an integer
                    # power stays one for interval evaluation (x**(2-1) would not)
                    k = float(np.asarray(parse(ast.unparse(v))({}), dtype=float))
                    return f"{g(v)}*{g(u)}**({k - 1.0!r})*({du})"
                return f"{g(v)}*{g(u)}**({g(v)}-1)*({du})"
            inner = f"({dv})*log({g(u)})" + (f"+{g(v)}*({du})/{g(u)}" if du else "")
            return f"{g(u)}**{g(v)}*({inner})"
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        fn = node.func.id
        args = node.args
        if fn in ("min", "max"):
            da, db = d(args[0]), d(args[1])
            if da is None and db is None:
                return None
            return f"max(abs({da or '0'}), abs({db or '0'}))"
        du = d(args[0])
        if du is None or fn == "sign":
            return None
        arg = g(args[0])
        outer = {
            "sin": f"cos({arg})", "cos": f"(-sin({arg}))", "tan": f"(1/cos({arg})**2)",
            "exp": f"exp({arg})", "log": f"(1/{arg})", "sqrt": f"(1/(2*sqrt({arg})))",
            "abs": f"sign({arg})", "tanh": f"(1-tanh({arg})**2)",
            "atan": f"(1/(1+{arg}**2))",
        }[fn]
        return f"{outer}*({du})"

    out = d(tree)
    if out is not None:
        parse(out)  # the derivative stays inside the whitelist
    return out


def slope(text: str, name: str, env: Mapping[str, Any]) -> Any:
    """d(text)/d(name) at the points of ``env``, exactly (forward-mode differentiation of the
    whitelisted syntax tree, evaluated with numpy; nothing is executed).

    Where the expression is not differentiable (``abs`` at 0, ``min``/``max`` where the two
    agree) one of the one-sided derivatives is returned; at a jump of ``sign`` the slope is
    infinite but reported as 0, so a caller looking for steep changes also compares values.

    Parameters
    ----------
    text
        A whitelisted expression.
    name
        The variable to differentiate by.
    env
        Every free name: a number or an array (the points, broadcast together).

    Returns
    -------
    float or ndarray
        The derivative at each point, broadcast like the values of ``env``.
    """
    return directional(text, env, {name: 1.0})[1]


@functools.lru_cache(maxsize=64)
def _checked_tree(text: str) -> ast.AST:
    """The syntax tree of a whitelisted expression (checked by :func:`parse` first), parsed
    once per text: the closed loop differentiates the same bounding function at every
    right-hand side call."""
    parse(text)
    return ast.parse(text.strip(), mode="eval").body


def directional(text: str, env: Mapping[str, Any], rates: Mapping[str, Any]
                ) -> tuple[Any, Any]:
    """The value of ``text`` and its derivative along a direction: Σ_v ∂text/∂v · rates[v]
    (the rate of change when each variable v moves at ``rates[v]``; names without a rate are
    held fixed), by forward-mode differentiation of the whitelisted syntax tree in numpy.
    Non-differentiable points as :func:`slope`.

    Parameters
    ----------
    text
        A whitelisted expression.
    env
        Every free name: a number or an array (the points, broadcast together).
    rates
        The rate of each moving name (a number or an array broadcast with ``env``).

    Returns
    -------
    tuple
        (value, derivative), each a float or an array broadcast like ``env``.
    """
    tree = _checked_tree(text)

    def walk(node: ast.AST) -> tuple[Any, Any]:
        if isinstance(node, ast.Constant):
            assert isinstance(node.value, (int, float))
            return float(node.value), 0.0
        if isinstance(node, ast.Name):
            if node.id in CONSTANTS:
                return CONSTANTS[node.id], 0.0
            return env[node.id], rates.get(node.id, 0.0)
        if isinstance(node, ast.UnaryOp):
            u, du = walk(node.operand)
            return (np.negative(u), np.negative(du)) if isinstance(node.op, ast.USub) \
                else (u, du)
        if isinstance(node, ast.BinOp):
            (u, du), (v, dv) = walk(node.left), walk(node.right)
            if isinstance(node.op, ast.Add):
                return u + v, du + dv
            if isinstance(node.op, ast.Sub):
                return u - v, du - dv
            if isinstance(node.op, ast.Mult):
                return u * v, du * v + u * dv
            if isinstance(node.op, ast.Div):
                return u / v, (du * v - u * dv) / v**2
            p = np.power(u, v)
            # u**0 is constant (0**0 = 1 included): it moves at 0, not 0 * inf
            d = np.where((np.asarray(du) == 0) | (np.asarray(v) == 0), 0.0,
                         v * np.power(u, v - 1) * du)
            return p, d + np.where(np.asarray(dv) == 0, 0.0, p * np.log(u) * dv)
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        parts = [x for arg in node.args for x in walk(arg)]
        value, rate = _DERIVATIVES[node.func.id](*parts)
        # an argument that does not move moves nothing (sqrt at 0 with rate 0: 0, not NaN)
        still: Any = True
        for r in parts[1::2]:
            still = still & (np.asarray(r) == 0)
        return value, np.where(still, 0.0, rate)

    with np.errstate(all="ignore"):
        return walk(tree)


# --------------------------------------------------------------------------------------------
# Programs: an expression as postfix code for the compiled closed loop
# --------------------------------------------------------------------------------------------

#: Opcodes of :func:`program` (the compiled interpreter is fjm_verify.control_kernel).
OP_CONST, OP_VAR, OP_ADD, OP_SUB, OP_MUL, OP_DIV, OP_POW, OP_NEG = 0, 1, 2, 3, 4, 5, 6, 7
OP_FUNCTIONS = {"sin": 10, "cos": 11, "tan": 12, "exp": 13, "log": 14, "sqrt": 15, "abs": 16,
                "tanh": 17, "atan": 18, "sign": 19, "min": 20, "max": 21}
_OP_BIN = {ast.Add: OP_ADD, ast.Sub: OP_SUB, ast.Mult: OP_MUL, ast.Div: OP_DIV,
           ast.Pow: OP_POW}


def program(text: str, variables: tuple[str, ...], constants: Mapping[str, float] | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """``text`` as a postfix program over the variables ``variables`` (data, not code).

    The expression is parsed and checked by the same whitelist as :func:`parse`; the program
    evaluates the same operations in the same order as the numpy evaluator (a chain
    ``a + b - c`` left to right), so the two agree to the last bits where the elementary
    functions do.

    Parameters
    ----------
    text
        A whitelisted expression.
    variables
        The names a value vector provides, by position (``OP_VAR`` arguments index it).
    constants
        Further names with fixed values (the spec's constants), substituted as numbers.

    Returns
    -------
    tuple of ndarray
        Opcodes (int64) and their arguments (float64: the number of ``OP_CONST``, the index
        of ``OP_VAR``, 0 otherwise), of equal length.

    Raises
    ------
    ExpressionError
        When the text is not a whitelisted expression or uses a name that is neither a
        variable, a constant nor one of :data:`CONSTANTS`.
    """
    fixed = dict(constants or {})
    parse(text, frozenset(variables) | frozenset(fixed))       # the whitelist first
    tree = ast.parse(text.strip(), mode="eval").body
    codes: list[int] = []
    args: list[float] = []
    index = {name: i for i, name in enumerate(variables)}

    def emit(op: int, arg: float = 0.0) -> None:
        codes.append(op)
        args.append(arg)

    def walk(node: ast.AST) -> None:
        if isinstance(node, ast.Constant):
            emit(OP_CONST, float(node.value))  # type: ignore[arg-type]  # parse(): a number
        elif isinstance(node, ast.Name):
            if node.id in index:
                emit(OP_VAR, float(index[node.id]))
            elif node.id in fixed:
                emit(OP_CONST, float(fixed[node.id]))
            else:
                emit(OP_CONST, CONSTANTS[node.id])
        elif isinstance(node, ast.BinOp) and not isinstance(node.op, ast.Pow):
            # a chain a + b - c ... (or a * b / c ...) may be long: its spine iteratively
            kinds = (ast.Add, ast.Sub) if isinstance(node.op, (ast.Add, ast.Sub)) \
                else (ast.Mult, ast.Div)
            tail: list[tuple[ast.operator, ast.AST]] = []
            head: ast.AST = node
            while isinstance(head, ast.BinOp) and isinstance(head.op, kinds):
                tail.append((head.op, head.right))
                head = head.left
            walk(head)
            for op, right in reversed(tail):
                walk(right)
                emit(_OP_BIN[type(op)])
        elif isinstance(node, ast.BinOp):
            walk(node.left)
            walk(node.right)
            emit(OP_POW)
        elif isinstance(node, ast.UnaryOp):
            walk(node.operand)
            if isinstance(node.op, ast.USub):
                emit(OP_NEG)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            for a in node.args:
                walk(a)
            emit(OP_FUNCTIONS[node.func.id])
        else:  # pragma: no cover - parse() refused it already
            raise ExpressionError(f"not allowed in an expression: {type(node).__name__}")

    walk(tree)
    return np.asarray(codes, dtype=np.int64), np.asarray(args, dtype=np.float64)
