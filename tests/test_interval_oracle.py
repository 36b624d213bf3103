"""Interval enclosures against an independent rigorous oracle: mpmath's interval arithmetic.

Two comparisons, both sound:

* **points**: at many points of every box (its corners, its centre, random points inside) the
  expression is evaluated with :mod:`mpmath.iv` on point intervals at :data:`PREC` bits, which
  encloses the exact real value within about 1e-24 relative; the project's enclosure of the
  whole box must contain that interval.
* **boxes**: for expressions in which every variable occurs at most once there is no
  dependency effect, so mpmath's natural interval extension is the exact range up to its own
  rounding; the project's enclosure must contain mpmath's.

The oracle is written here from the syntax tree, independently of :mod:`fjm_verify.interval`:
literals are read from their source text (``0.1`` is the decimal 0.1, not the float), ``pi``
and ``e`` are mpmath's, and where the real expression is undefined somewhere (a division by an
interval containing 0, ``log``/``sqrt`` of an interval reaching 0/below 0, a pole of ``tan``, a
fractional power of a possibly negative base) the oracle claims nothing and the point or box is
skipped, since the project claims nothing there either ([-inf, inf]). A real expression has no
overflow: where float64 overflows, the project's bound must be infinite.

The default run is seeded and takes a few seconds; the ``slow`` variants run many more seeds.
"""

from __future__ import annotations

import ast
import math
import random
from collections.abc import Callable, Iterator, Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from mpmath import iv, mp

from fjm_verify import interval

#: Working precision of the oracle (bits); float64 has 53.
PREC = 80

IvMpf = Any  # an mpmath.iv.mpf interval (mpmath has no type stubs)
Mpf = Any  # an mpmath.mpf number
Box = dict[str, tuple[float, float]]


@pytest.fixture(autouse=True)
def _oracle_precision() -> Iterator[None]:
    """Run every test at :data:`PREC` bits in mpmath's interval context, then restore it."""
    saved = iv.prec
    iv.prec = PREC
    yield
    iv.prec = saved


class Undefined(Exception):
    """The real expression may be undefined (or infinite) somewhere on the oracle's interval."""


def _lo(x: IvMpf) -> Mpf:
    """Exact lower endpoint of an mpmath interval, as an mpf."""
    return mp.make_mpf(x._mpi_[0])  # type: ignore[attr-defined]


def _hi(x: IvMpf) -> Mpf:
    """Exact upper endpoint of an mpmath interval, as an mpf."""
    return mp.make_mpf(x._mpi_[1])  # type: ignore[attr-defined]


def _interval(lo: object, hi: object) -> IvMpf:
    """The mpmath interval [lo, hi] (rounded outward to :data:`PREC` bits)."""
    return iv.mpf([lo, hi])


def _finite(x: IvMpf) -> IvMpf:
    """``x``, or :class:`Undefined` when an endpoint is NaN or infinite (a pole)."""
    if not (mp.isfinite(_lo(x)) and mp.isfinite(_hi(x))):
        raise Undefined
    return x


#: Beyond float64's range (about 2**1024); larger magnitudes are clamped as follows.
HUGE = mp.mpf(2) ** 1100


def _exp(x: IvMpf) -> IvMpf:
    """exp, with an infinite upper bound past e**10000 (a real number far beyond float64,
    whose enclosure must then be infinite; mpmath would spend its time on the exponent) and a
    lower bound 0 below e**-10000."""
    a, b = _lo(x), _hi(x)
    lower = mp.mpf(0) if a < -10000 else _lo(iv.exp(_interval(min(a, 10000), min(a, 10000))))
    upper = mp.inf if b > 10000 else _hi(iv.exp(_interval(max(b, -10000), max(b, -10000))))
    return _interval(max(lower, 0), upper)


def _periodic(fn: Callable[[IvMpf], IvMpf], x: IvMpf) -> IvMpf:
    """sin or cos, in [-1, 1]; that whole range past :data:`HUGE` (never a float argument)."""
    if not (abs(_lo(x)) < HUGE and abs(_hi(x)) < HUGE):
        return _interval(-1, 1)
    return _meet(fn(x), -1.0, 1.0)


def _meet(x: IvMpf, lo: float, hi: float) -> IvMpf:
    """``x`` intersected with [lo, hi], a range known to hold the function's values."""
    return _interval(max(_lo(x), mp.mpf(lo)), min(_hi(x), mp.mpf(hi)))


def _monotone(fn: Callable[[Mpf], Mpf], x: IvMpf) -> IvMpf:
    """An increasing function that mpmath's interval context lacks (tanh, atan), from its
    values at the endpoints at 40 extra bits, widened by 2**-PREC relative."""
    with mp.workprec(PREC + 40):
        a, b = fn(_lo(x)), fn(_hi(x))
        a -= abs(a) * mp.mpf(2) ** -PREC
        b += abs(b) * mp.mpf(2) ** -PREC
    return _interval(a, b)


def _is_integer(x: IvMpf) -> bool:
    """Whether ``x`` is a point whose value is an integer."""
    return bool(_lo(x) == _hi(x) and mp.isint(_lo(x)))


def _power(base: IvMpf, exponent: IvMpf) -> IvMpf:
    """Real ``base ** exponent``: any base for an integer exponent (undefined at 0 for a
    negative one), else a positive base, or a base >= 0 with a positive exponent."""
    if _is_integer(exponent):
        n = int(_lo(exponent))
        if n < 0 and _lo(base) <= 0 <= _hi(base):
            raise Undefined
        return base ** n  # mpmath's integer power: the exact range, even powers >= 0
    if _lo(base) > 0:
        return _exp(exponent * iv.log(base))
    if _lo(base) == 0 and _lo(exponent) > 0:  # 0 ** y = 0 for y > 0, increasing in the base
        if _hi(base) == 0:
            return _interval(0, 0)
        top = _exp(exponent * iv.log(_interval(_hi(base), _hi(base))))
        return _interval(0, _hi(top))
    raise Undefined


def _sign(x: IvMpf) -> IvMpf:
    """sign, a non-decreasing function (mpmath's iv.sign of [-1, 2] is [-1, -1])."""
    return _interval(mp.sign(_lo(x)), mp.sign(_hi(x)))


def _min(x: IvMpf, y: IvMpf) -> IvMpf:
    """min, non-decreasing in both arguments."""
    return _interval(min(_lo(x), _lo(y)), min(_hi(x), _hi(y)))


def _max(x: IvMpf, y: IvMpf) -> IvMpf:
    """max, non-decreasing in both arguments."""
    return _interval(max(_lo(x), _lo(y)), max(_hi(x), _hi(y)))


def _log(x: IvMpf) -> IvMpf:
    """log, undefined (or -inf) where the interval reaches 0."""
    if _lo(x) <= 0:
        raise Undefined
    return iv.log(x)


def _sqrt(x: IvMpf) -> IvMpf:
    """sqrt, undefined where the interval reaches below 0."""
    if _lo(x) < 0:
        raise Undefined
    return _meet(iv.sqrt(x), 0.0, math.inf)


def _tan(x: IvMpf) -> IvMpf:
    """tan, undefined where a pole may lie in the interval."""
    if not (abs(_lo(x)) < HUGE and abs(_hi(x)) < HUGE):
        raise Undefined  # poles everywhere at that scale
    _finite(iv.tan(x))  # mpmath's sin/cos: [-inf, inf] if cos may vanish (a pole) in x
    # between poles tan increases; mpmath's sin(x)/cos(x) of intervals would be wider
    a, b = _lo(x), _hi(x)
    return _interval(_lo(iv.tan(_interval(a, a))), _hi(iv.tan(_interval(b, b))))


_CALLS: dict[str, Callable[..., IvMpf]] = {
    "sin": lambda x: _periodic(iv.sin, x),
    "cos": lambda x: _periodic(iv.cos, x),
    "tan": _tan,
    "exp": _exp,
    "log": _log,
    "sqrt": _sqrt,
    "abs": lambda x: abs(x),
    "tanh": lambda x: _meet(_monotone(mp.tanh, x), -1.0, 1.0),
    "atan": lambda x: _monotone(mp.atan, x),
    "sign": _sign,
    "min": _min,
    "max": _max,
}


class Oracle:
    """The expression ``text`` in mpmath's interval arithmetic, from its syntax tree."""

    def __init__(self, text: str) -> None:
        self.text = text.strip()
        self.tree = ast.parse(self.text, mode="eval").body

    def __call__(self, env: Mapping[str, IvMpf]) -> IvMpf:
        """An enclosure of the expression over the intervals ``env`` (:class:`Undefined`
        where it may be undefined somewhere). An infinite bound stands for a real number
        beyond float64's range (the project's bound must then be infinite too)."""
        value = self._walk(self.tree, env)
        if mp.isnan(_lo(value)) or mp.isnan(_hi(value)):
            raise Undefined
        return value

    def _walk(self, node: ast.AST, env: Mapping[str, IvMpf]) -> IvMpf:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, int):
                return iv.mpf(node.value)
            source = ast.get_source_segment(self.text, node)
            assert source is not None
            return iv.mpf(source.replace("_", ""))  # the decimal literal, not the float
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return +iv.pi
            if node.id == "e":
                return +iv.e
            return env[node.id]
        if isinstance(node, ast.UnaryOp):
            a = self._walk(node.operand, env)
            return -a if isinstance(node.op, ast.USub) else a
        if isinstance(node, ast.BinOp):
            a, b = self._walk(node.left, env), self._walk(node.right, env)
            if isinstance(node.op, ast.Add):
                return a + b
            if isinstance(node.op, ast.Sub):
                return a - b
            if isinstance(node.op, ast.Mult):
                return a * b
            if isinstance(node.op, ast.Div):
                if _lo(b) <= 0 <= _hi(b):
                    raise Undefined
                return a / b
            assert isinstance(node.op, ast.Pow)
            return _power(a, b)
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        return _CALLS[node.func.id](*(self._walk(arg, env) for arg in node.args))


# --- comparing the project's enclosure with the oracle ---------------------------------------


def _enclose(text: str, boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """The project's enclosure of ``text`` on every box (one vectorised call)."""
    names = boxes[0].keys()
    env = {n: (np.array([b[n][0] for b in boxes]), np.array([b[n][1] for b in boxes]))
           for n in names}
    return interval.enclose(text, env, len(boxes))


def _contains(lo: float, hi: float, exact: IvMpf) -> bool:
    """Whether the float interval [lo, hi] contains the mpmath interval ``exact``."""
    return bool(lo <= _lo(exact) and _hi(exact) <= hi)


def _points(box: Box, rng: random.Random, count: int) -> Iterator[dict[str, float]]:
    """The two extreme corners, the centre, then points mixing endpoints and random values."""
    yield {n: a for n, (a, _) in box.items()}
    yield {n: b for n, (_, b) in box.items()}
    yield {n: min(max(0.5 * a + 0.5 * b, a), b) for n, (a, b) in box.items()}
    for _ in range(count - 3):
        point = {}
        for n, (a, b) in box.items():
            r = rng.random()
            v = a if r < 0.2 else b if r < 0.4 else a + rng.random() * (b - a)
            point[n] = min(max(v, a), b)
        yield point


def check_points(text: str, boxes: Sequence[Box], rng: random.Random, count: int = 8) -> int:
    """Assert that the project's enclosure of every box holds the exact value at ``count``
    points of it; returns how many points had a defined value (were compared)."""
    lo, hi = _enclose(text, boxes)
    oracle = Oracle(text)
    compared = 0
    for i, box in enumerate(boxes):
        for point in _points(box, rng, count):
            try:
                exact = oracle({n: iv.mpf(v) for n, v in point.items()})
            except Undefined:
                continue
            compared += 1
            assert _contains(lo[i], hi[i], exact), (
                f"{text} on {box}: the enclosure [{lo[i]!r}, {hi[i]!r}] misses the value "
                f"{exact} at {point}")
    return compared


def check_box(text: str, boxes: Sequence[Box]) -> int:
    """Assert that the project's enclosure of every box contains mpmath's (for expressions
    where every variable occurs at most once); returns how many boxes were compared."""
    lo, hi = _enclose(text, boxes)
    oracle = Oracle(text)
    compared = 0
    for i, box in enumerate(boxes):
        try:
            exact = oracle({n: iv.mpf([a, b]) for n, (a, b) in box.items()})
        except Undefined:
            continue
        compared += 1
        assert _contains(lo[i], hi[i], exact), (
            f"{text} on {box}: the enclosure [{lo[i]!r}, {hi[i]!r}] does not contain the "
            f"range {exact}")
    return compared


def _single_use(text: str) -> bool:
    """Whether every variable occurs at most once in ``text`` (no dependency effect)."""
    tree = ast.parse(text, mode="eval")
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    seen = [n.id for n in ast.walk(tree)
            if isinstance(n, ast.Name) and n.id not in ("pi", "e") and id(n) not in calls]
    return len(seen) == len(set(seen))


# --- random expressions and boxes ------------------------------------------------------------

ANGLES = ("q1", "q2")
PARAMETERS = ("m", "l")
GENERAL = ("x", "y")
NAMES = ANGLES + PARAMETERS + GENERAL
CONSTANTS = ("2", "3", "0.5", "0.1", "9.81", "1e-3", "2.5", "pi", "e", "1e3", "0.3")


def _variable(rng: random.Random) -> str:
    return rng.choice(NAMES)


def _positive(rng: random.Random, depth: int) -> str:
    """An expression > 0 on every box (so divisions, logs and roots of it are defined)."""
    sub = _expression(rng, depth - 1)
    return rng.choice([
        f"({rng.choice(CONSTANTS[:6])} + abs({sub}))",
        f"(1 + ({sub})**2)",
        f"(2 + sin({sub}))",
        f"exp(-abs({sub}))",
        rng.choice(PARAMETERS),
        f"(1.5 + cos({sub}))",
    ])


def _expression(rng: random.Random, depth: int) -> str:
    """A random expression of the kinds specs use: polynomials, masses and lengths times sin
    and cos of angles, lengths of vectors, divisions by positive expressions, integer and
    fractional powers, exp, log, tanh, atan, abs, sign, min, max, tan, nested ``depth`` deep;
    sometimes a division or power of anything (often undefined somewhere)."""
    if depth <= 0 or rng.random() < 0.15:
        return _variable(rng) if rng.random() < 0.75 else rng.choice(CONSTANTS)

    def sub() -> str:
        return _expression(rng, depth - 1)

    kind = rng.randrange(14)
    if kind == 0:  # a polynomial in two variables
        x, y = rng.choice(GENERAL + ANGLES), rng.choice(GENERAL + PARAMETERS)
        terms = [f"{rng.choice(['', '-'])}{rng.choice(CONSTANTS[:7])}*{x}**{rng.randrange(4)}"
                 f"*{y}**{rng.randrange(3)}" for _ in range(rng.randrange(1, 4))]
        return "(" + " + ".join(terms) + ")"
    if kind == 1:  # masses, lengths and trigonometric functions of the angles
        q1, q2 = rng.choice(ANGLES), rng.choice(ANGLES)
        return rng.choice([f"m*l*sin({q1})*cos({q2})", f"m*9.81*l*cos({q1})",
                           f"(m*l**2 + 0.1*m)*sin({q1} - {q2})", f"m*l**2*sin({q2})**2",
                           f"l*cos({q1}) + l*cos({q1} + {q2})"])
    if kind == 2:  # the length of a vector
        parts = [f"({sub()})**2" for _ in range(rng.randrange(1, 4))]
        return "sqrt(" + " + ".join(parts) + ")"
    if kind == 3:
        return f"({sub()}) / {_positive(rng, depth)}"
    if kind == 4:
        return f"({sub()})**{rng.choice(['2', '3', '4', '5', '-1', '-2', '-3', '0', '1'])}"
    if kind == 5:
        base = rng.choice([_positive(rng, depth), f"abs({sub()})", rng.choice(PARAMETERS)])
        return f"{base}**{rng.choice(['0.5', '1.5', '0.25', '2.5', '(1/3)', '-0.5', 'x', 'y'])}"
    if kind == 6:
        return f"exp({rng.choice(['-', '', '0.1*'])}({sub()}))"
    if kind == 7:
        return f"log({_positive(rng, depth)})"
    if kind == 8:
        return f"{rng.choice(['tanh', 'atan', 'abs', 'sign', 'sin', 'cos'])}({sub()})"
    if kind == 9:
        return f"tan({sub()})"
    if kind == 10:
        return f"{rng.choice(['min', 'max'])}({sub()}, {sub()})"
    if kind == 11:
        return f"({sub()} {rng.choice(['+', '-', '*'])} {sub()})"
    if kind == 12:
        return f"-({sub()})"
    return f"({sub()} {rng.choice(['/', '**'])} {sub()})"  # anything, often undefined


def _single_use_expression(rng: random.Random, pool: list[str], depth: int) -> str:
    """A random expression in which each variable of ``pool`` occurs at most once (the
    variables are taken from ``pool``, which shrinks)."""
    if depth <= 0 or rng.random() < 0.2:
        if pool and rng.random() < 0.8:
            return pool.pop(rng.randrange(len(pool)))
        return rng.choice(CONSTANTS)
    kind = rng.randrange(9)
    if kind == 0:
        fn = rng.choice(["sin", "cos", "tan", "exp", "tanh", "atan", "abs", "sign"])
        return f"{fn}({_single_use_expression(rng, pool, depth - 1)})"
    if kind == 1:
        fn = rng.choice(["log", "sqrt"])
        return f"{fn}({rng.choice(['', '0.5 + ', '1e-3 + '])}abs(" \
               f"{_single_use_expression(rng, pool, depth - 1)}))"
    if kind == 2:
        k = rng.choice(["2", "3", "4", "-1", "-2", "-3", "7"])
        return f"({_single_use_expression(rng, pool, depth - 1)})**{k}"
    if kind == 3:
        y = rng.choice(["0.5", "1.5", "2.5", "0.25", "-0.5", "-1.5"])
        return f"abs({_single_use_expression(rng, pool, depth - 1)})**{y}"
    if kind == 4:
        return f"{rng.choice(['min', 'max'])}({_single_use_expression(rng, pool, depth - 1)}, " \
               f"{_single_use_expression(rng, pool, depth - 1)})"
    if kind == 5:
        a = _single_use_expression(rng, pool, depth - 1)
        return f"({a}) / ({rng.choice(['1', '0.2', '3'])} + abs(" \
               f"{_single_use_expression(rng, pool, depth - 1)}))"
    op = rng.choice(["+", "-", "*", "/", "*"])
    return f"({_single_use_expression(rng, pool, depth - 1)} {op} " \
           f"{_single_use_expression(rng, pool, depth - 1)})"


def _log_uniform(rng: random.Random, lo: float, hi: float) -> float:
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def _width(rng: random.Random, scale: float) -> float:
    """0 (a point box) a tenth of the time, else from 1e-12 to ``scale`` (log-uniform)."""
    return 0.0 if rng.random() < 0.1 else _log_uniform(rng, 1e-12, scale)


def _box(rng: random.Random) -> Box:
    """One random box over :data:`NAMES`: angles anywhere (sometimes many periods out),
    positive masses and lengths, and general variables of any magnitude and sign."""
    box: Box = {}
    for n in ANGLES:
        c = rng.uniform(-7, 7) + (2 * math.pi * rng.randrange(-1000, 1000)
                                  if rng.random() < 0.2 else 0.0)
        box[n] = (c, c + _width(rng, 4.0))
    for n in PARAMETERS:
        c = _log_uniform(rng, 1e-2, 1e2)
        box[n] = (c, c * (1 + _width(rng, 0.5)))
    for n in GENERAL:
        r = rng.random()
        c = rng.uniform(-3, 3) if r < 0.5 else 0.0 if r < 0.6 else \
            rng.choice([-1, 1]) * _log_uniform(rng, 1e-8, 1e8)
        box[n] = (c, c + _width(rng, 5.0) * max(1.0, abs(c)))
    return {n: (a, max(a, b)) for n, (a, b) in box.items()}


def _general_box(rng: random.Random, names: Sequence[str]) -> Box:
    """A random box for the single-use variables: any sign and magnitude."""
    box: Box = {}
    for n in names:
        r = rng.random()
        c = rng.uniform(-4, 4) if r < 0.6 else 0.0 if r < 0.7 else \
            rng.choice([-1, 1]) * _log_uniform(rng, 1e-6, 1e6)
        w = _width(rng, 3.0) * max(1.0, abs(c))
        box[n] = (c, max(c, c + w))
    return box


def run_random(seed: int, expressions: int, boxes: int, points: int) -> int:
    """Point checks of ``expressions`` random expressions on ``boxes`` boxes each."""
    rng = random.Random(seed)
    compared = 0
    for _ in range(expressions):
        text = _expression(rng, rng.randrange(1, 4))
        compared += check_points(text, [_box(rng) for _ in range(boxes)], rng, points)
    return compared


def run_single_use(seed: int, expressions: int, boxes: int, points: int) -> int:
    """Box and point checks of ``expressions`` random single-use expressions."""
    rng = random.Random(seed)
    names = [f"v{k}" for k in range(6)]
    compared = 0
    for _ in range(expressions):
        text = _single_use_expression(rng, list(names), rng.randrange(1, 5))
        assert _single_use(text), text
        bs = [_general_box(rng, names) for _ in range(boxes)]
        compared += check_box(text, bs)
        compared += check_points(text, bs, rng, points)
    return compared


# --- the property tests ----------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_random_expressions_hold_every_exact_value(seed: int) -> None:
    # at least some values were compared: a run that skips everything would test nothing
    assert run_random(seed, expressions=12, boxes=6, points=6) > 100


@pytest.mark.parametrize("seed", range(12))
def test_single_use_expressions_contain_the_exact_range(seed: int) -> None:
    assert run_single_use(seed, expressions=12, boxes=6, points=4) > 100


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100, 130))
def test_random_expressions_hold_every_exact_value_many(seed: int) -> None:
    assert run_random(seed, expressions=15, boxes=10, points=8) > 300


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100, 130))
def test_single_use_expressions_contain_the_exact_range_many(seed: int) -> None:
    assert run_single_use(seed, expressions=15, boxes=10, points=6) > 300


# --- edge cases ------------------------------------------------------------------------------


def _check(text: str, boxes: Sequence[Box], points: int = 12, seed: int = 0) -> int:
    """Point checks on every box, and the box check where each variable occurs once."""
    rng = random.Random(seed)
    compared = check_points(text, boxes, rng, points)
    if _single_use(text):
        compared += check_box(text, boxes)
    return compared


def _finite_claim(text: str, box: Box) -> bool:
    """Whether the project claims a finite enclosure of ``text`` on ``box``."""
    lo, hi = _enclose(text, [box])
    return bool(np.isfinite(lo[0]) and np.isfinite(hi[0]))


ZERO_BOXES = [(0.0, 1.0), (-0.0, 2.0), (0.0, 0.0), (-1.0, 0.0), (5e-324, 1e-300), (0.0, 5e-324),
              (-1e-300, 1e-300), (1e-300, 1.0), (1e-320, 1e-310), (-2.0, -1e-300)]


@pytest.mark.parametrize("text", ["1/x", "y/x", "x/y", "log(x)", "sqrt(x)", "log(x*y)",
                                  "sqrt(x*y)", "1/(x - y)", "y/sqrt(x)", "log(sqrt(x))",
                                  "sqrt(abs(x))", "log(1 + x)", "sqrt(x - y)", "x/(x + y)",
                                  "log(x)/x", "1/x - 1/y", "sqrt(x)*1e300", "log(abs(x))"])
def test_division_log_and_sqrt_on_boxes_touching_zero(text: str) -> None:
    boxes = [{"x": x, "y": y} for x in ZERO_BOXES for y in [(0.0, 1.0), (1.0, 2.0), (-1.0, 0.0)]]
    assert _check(text, boxes) > 0


@pytest.mark.parametrize(("text", "undefined"), [
    ("1/x", lambda a, b: a <= 0 <= b), ("log(x)", lambda a, b: a <= 0),
    ("sqrt(x)", lambda a, b: a < 0), ("x**-0.5", lambda a, b: a <= 0),
    ("log(x**2)", lambda a, b: a <= 0 <= b), ("1/sin(x)", lambda a, b: a <= 0 <= b)])
def test_no_finite_claim_where_the_expression_is_undefined(
        text: str, undefined: Callable[[float, float], bool]) -> None:
    # the real function has no value at a point of these boxes (0 for the division, a negative
    # number for the root): the project must claim nothing there
    for a, b in ZERO_BOXES:
        if undefined(a, b):
            assert not _finite_claim(text, {"x": (a, b)}), (text, a, b)


def _around(t: Mpf) -> list[tuple[float, float]]:
    """Float boxes that contain the real number ``t``: the tightest one, a few ulps either
    side, and wider ones; every one is checked to contain ``t`` exactly."""
    f = float(t)
    down = f if mp.mpf(f) <= t else float(np.nextafter(f, -np.inf))
    up = f if mp.mpf(f) >= t else float(np.nextafter(f, np.inf))
    ulp = float(np.spacing(abs(f)))
    rel = 1e-15 * max(1.0, abs(f))
    boxes = [(down, up), (down - 3 * ulp, up + 3 * ulp), (down - rel, up + rel)]
    boxes += [(down - w, up + w) for w in (1e-9, 1e-6, 1e-3, 0.5) if w > 4 * ulp]
    for a, b in boxes:
        assert mp.mpf(a) <= t <= mp.mpf(b)
    return boxes


PERIODS = [0, 1, -1, 7, -13, 1000, -10**6, 10**9, -3 * 10**12, 10**15]


@pytest.mark.parametrize("k", PERIODS)
@pytest.mark.parametrize(("text", "phase", "extreme"), [
    ("sin(x)", 0.5, 1), ("sin(x)", -0.5, -1), ("cos(x)", 0.0, 1), ("cos(x)", 1.0, -1),
    ("-sin(x)", 0.5, -1), ("cos(-x)", 1.0, -1),
])
def test_sin_and_cos_reach_their_crests_and_troughs(text: str, phase: float, extreme: int,
                                                    k: int) -> None:
    # the crest or trough at (phase + 2 k) pi, in mpmath at 300 bits; every box holds it
    with mp.workprec(300):
        t = (mp.mpf(phase) + 2 * k) * mp.pi
    boxes = [{"x": ab} for ab in _around(t)]
    lo, hi = _enclose(text, boxes)
    for i, box in enumerate(boxes):
        # the exact extreme value is attained inside the box
        assert (hi[i] >= 1) if extreme == 1 else (lo[i] <= -1), (text, box, lo[i], hi[i])
    _check(text, boxes)


@pytest.mark.parametrize("k", [0, -1, 1, 5, -10**3, 10**6, 10**9])
def test_cos_near_minus_half_pi_through_the_shifted_argument(k: int) -> None:
    # cos x = sin(x + pi/2): near x = -pi/2 (+ 2 k pi) the shifted argument is about 0 and
    # its rounding (an ulp of pi/2) is large relative to it
    with mp.workprec(300):
        t = -mp.pi / 2 + 2 * k * mp.pi
    boxes = [{"x": ab} for ab in _around(t)]
    f = float(t)
    ulp = float(np.spacing(abs(f)))
    for w in (0.0, ulp, 1e-12, 1e-3, 0.6):  # boxes that end an ulp from the zero, either side
        boxes += [{"x": (f - ulp - w, f - ulp)}, {"x": (f + ulp, f + ulp + w)}]
    boxes += [{"x": (f, f)}, {"x": (-2.2447, -1.5775123892826646)}]
    for text in ("cos(x)", "cos(x)*1e15", "cos(x)/1e-300", "1 + cos(x)", "cos(x)**2"):
        assert _check(text, boxes) > 0


@pytest.mark.parametrize("k", [0, 1, -1, 2, 3, 4, 5, -2, -3, -4])
def test_integer_powers_straddling_zero(k: int) -> None:
    boxes = [{"x": ab} for ab in [(-2.0, 3.0), (-3.0, 2.0), (-1.0, 1.0), (-0.0, 0.0), (0.0, 0.0),
                                  (-5.0, -1.0), (1.0, 5.0), (-1e-200, 1e-200), (-1e100, 1e100),
                                  (-1e-170, -1e-180), (-0.5, 0.0), (0.0, 0.5), (-7.0, -7.0),
                                  (-1.0, -1.0), (-1e-5, 2e-5)]]
    for text in (f"x**{k}", f"(x)**({k})", f"2*x**{k} - 1", f"abs(x)**{k}"):
        assert _check(text, boxes) > 0
    # x**k for k < 0 has a pole at 0: no finite claim on a box with 0
    if k < 0:
        for box in boxes:
            if box["x"][0] <= 0 <= box["x"][1]:
                assert not _finite_claim(f"x**{k}", box), (k, box)


@pytest.mark.parametrize("text", ["x**0.5", "x**1.5", "x**2.5", "x**0.25", "x**(1/3)",
                                  "x**-0.5", "x**p", "x**p*1e300", "(x*1e-10)**p", "x**q",
                                  "sqrt(x)**3", "(x + y)**1.5", "x**y"])
def test_fractional_powers_with_the_base_touching_zero(text: str) -> None:
    xs = [(0.0, 2.0), (0.0, 0.0), (0.0, 1e-300), (0.0, 5e-324), (1e-320, 1.0), (0.0, 1e300),
          (-0.0, 3.0), (4.0, 4.0), (1e-300, 1e-300), (0.5, 7.0)]
    # p a point from a spec constant (the exponent path for a base touching 0), q an interval
    boxes = [{"x": x, "y": y, "p": (0.5, 0.5), "q": (0.25, 2.5)}
             for x in xs for y in [(0.0, 1.0), (2.0, 2.0)]]
    assert _check(text, boxes) > 0


@pytest.mark.parametrize("k", [0, -1, 1, 2, -7, 10**3, 10**6, 10**9, 10**12])
def test_tan_claims_nothing_across_a_pole_and_is_enclosed_near_one(k: int) -> None:
    with mp.workprec(300):
        t = mp.pi / 2 + k * mp.pi
    around = _around(t)
    for box in around:
        assert not _finite_claim("tan(x)", {"x": box}), (k, box)  # the pole is in the box
    # boxes next to the pole, on either side: finite, huge values
    a, b = around[0]
    ulp = float(np.spacing(abs(a)))
    near = [{"x": (a - w, a)} for w in (0.0, ulp, 1e-9, 1e-3) if mp.mpf(a) < t] + \
           [{"x": (b, b + w)} for w in (0.0, ulp, 1e-9, 1e-3) if mp.mpf(b) > t]
    for text in ("tan(x)", "1/tan(x)", "atan(tan(x))", "tan(x)*1e-300"):
        assert _check(text, near) > 0


HUGE_BOXES = [(1e300, 1.7e308), (-1.7e308, -1e300), (1.7976931348623157e308,) * 2,
              (-1.7976931348623157e308, 1.7976931348623157e308), (1e154, 1e155),
              (8e307, 9e307), (1e200, 1e200)]


@pytest.mark.parametrize("text", ["x*y", "x + y", "x - y", "x**2", "x**3", "x**-2", "sqrt(x)",
                                  "x/y", "log(x)", "sqrt(x**2 + y**2)", "tanh(x)", "atan(x)",
                                  "x*y/1e300", "x/1e-300", "abs(x)*0.5 + abs(y)*0.5",
                                  "min(x, y) - max(x, y)", "sin(x)", "cos(y)", "exp(x/1e306)",
                                  "x**0.5 * y**0.5", "log(abs(x)) + log(abs(y))"])
def test_huge_magnitudes_near_overflow(text: str) -> None:
    boxes = [{"x": x, "y": y} for x in HUGE_BOXES for y in HUGE_BOXES[::2] + [(1.0, 2.0)]]
    _check(text, boxes)


@pytest.mark.parametrize("text", ["exp(x)", "exp(x)*exp(-x)", "exp(x) - 1", "exp(x)/1e-300",
                                  "2**x", "x**2"])
def test_exp_near_overflow(text: str) -> None:
    boxes = [{"x": x} for x in [(709.7, 709.8), (709.78, 709.79), (700.0, 720.0), (-745.2, -745.1),
                                (-746.0, -740.0), (-800.0, -700.0), (1e3, 1e4)]]
    assert _check(text, boxes) > 0


TINY_BOXES = [(5e-324, 5e-324), (5e-324, 1e-310), (1e-320, 1e-300), (1e-200, 1e-190),
              (-1e-200, -1e-300), (2.2250738585072014e-308,) * 2, (-1e-160, 1e-160),
              (1.9e-162, 2.6e-162), (0.0, 1e-310)]


@pytest.mark.parametrize("text", ["x*y", "x*y*1e300", "1e300*(x*y)*1e300", "x**2*1e300",
                                  "x**3/1e-300", "x*x*y", "x/y", "y/x", "sqrt(x)", "log(x)",
                                  "x**-1", "x + y", "x - y", "sqrt(x**2 + y**2)", "tanh(x)/x",
                                  "sin(x)*1e300", "atan(y)*1e308", "exp(x) - 1", "x**2.5*1e300",
                                  "(x*y)**0.5", "abs(x)**y"])
def test_tiny_magnitudes_near_underflow(text: str) -> None:
    boxes = [{"x": x, "y": y} for x in TINY_BOXES for y in TINY_BOXES[::2] + [(1.0, 2.0)]]
    _check(text, boxes)


@pytest.mark.parametrize(("text", "box"), [
    ("exp(x)*1e300", {"x": (-800.0, -800.0)}),  # was [0, 0]; exactly about 3.7e-48
    ("x*y*1e300", {"x": (1e-200, 1e-200), "y": (1e-200, 2e-200)}),  # was [0, 0]; 1e-100
    ("x**2*1e300", {"x": (-1e-200, -1e-200)}),  # was [0, 0]; 1e-100
    ("x**3*1e300", {"x": (-1e-200, 1e-200)}),  # was [0, 0]; -1e-300 to 1e-300
    ("x**2.5*1e300", {"x": (1e-200, 1e-200)}),  # exp(2.5 log x), was [0, 0]; 1e-200
    ("x**p*1e300", {"x": (0.0, 1e-200), "p": (2.5, 2.5)}),  # 0 ** p path, was [0, 0]
    ("sqrt(x*y)", {"x": (1e-200, 1.0), "y": (1e-200, 1.0)}),  # stays defined, >= 0
])
def test_underflow_to_zero_is_not_exact(text: str, box: Box) -> None:
    # regression: a product, power or exp of numbers that are not 0 which underflowed to 0
    # was kept as an exact 0 bound, and a later factor scaled the error up at will
    assert _check(text, [box]) > 0
    lo, hi = _enclose(text, [box])
    assert np.isfinite(lo[0]) and np.isfinite(hi[0]) and hi[0] > 0


@pytest.mark.parametrize("seed", range(4))
def test_point_boxes(seed: int) -> None:
    # degenerate boxes: every variable a single float (the enclosure of a value)
    rng = random.Random(1000 + seed)
    compared = 0
    for _ in range(15):
        text = _expression(rng, rng.randrange(1, 4))
        boxes = []
        for _ in range(6):
            box = _box(rng)
            boxes.append({n: (a, a) for n, (a, _) in box.items()})
        compared += check_points(text, boxes, rng, 1)
        if _single_use(text):
            compared += check_box(text, boxes)
    assert compared > 30


# --- crests, troughs and poles far out -------------------------------------------------------


def _tight_boxes(targets: Sequence[Mpf], rng: random.Random) -> list[tuple[float, float]]:
    """For each real target: the tightest float box around it, and boxes that end at one of
    those two floats (the target then lies within an ulp of the box's end)."""
    boxes = []
    for t in targets:
        (down, up), *_ = _around(t)
        w = rng.choice([1e-15, 1e-12, 1e-9]) * abs(down)
        boxes += [(down, up), (down, up + w), (down - w, up)]
    return boxes


def _far_out(phase: float, period: int, seed: int, count: int) -> list[Mpf]:
    """``count`` points (phase + period k) pi, k of 3 to 16 digits, exact to 300 bits."""
    rng = random.Random(seed)
    with mp.workprec(300):
        return [(mp.mpf(phase) + period * rng.choice([-1, 1]) * int(10 ** rng.uniform(3, 16)))
                * mp.pi for _ in range(count)]


# crests and poles the project's float arithmetic located on the wrong side of a box (its
# index k and its position pi/2 + 2 k pi were compared exactly though both are rounded)
FAR_CRESTS = [-1344658641898932, 22425672220619]
FAR_TROUGHS = [11588116514115, -9973561696]
FAR_POLES = [70337707151697, -78347808]


def _check_extremes(text: str, targets: Sequence[Mpf], extreme: int,
                    rng: random.Random) -> None:
    """On boxes that hold a crest (``extreme`` 1: the exact maximum 1 is attained), a trough
    (-1) or a pole (0: unbounded), the project's enclosure reaches 1, -1, or is not finite."""
    boxes = _tight_boxes(targets, rng)
    lo, hi = _enclose(text, [{"x": b} for b in boxes])
    for i, box in enumerate(boxes):
        ok = hi[i] >= 1 if extreme == 1 else lo[i] <= -1 if extreme == -1 else \
            not (np.isfinite(lo[i]) and np.isfinite(hi[i]))
        assert ok, (text, box, lo[i], hi[i])


EXTREMES = [("sin(x)", 0.5, 2, 1), ("sin(x)", -0.5, 2, -1), ("cos(x)", 0.0, 2, 1),
            ("cos(x)", 1.0, 2, -1), ("tan(x)", 0.5, 1, 0)]


@pytest.mark.parametrize(("text", "phase", "period", "extreme"), EXTREMES)
def test_far_out_crests_troughs_and_poles_are_found(text: str, phase: float, period: int,
                                                    extreme: int) -> None:
    # (phase + period k) pi for 300 random k of 3 to 16 digits
    targets = _far_out(phase, period, int(4 * phase) + period, 300)
    _check_extremes(text, targets, extreme, random.Random(period))


@pytest.mark.parametrize(("text", "phase", "period", "extreme", "k"), [
    ("sin(x)", 0.5, 2, 1, k) for k in FAR_CRESTS] + [
    ("sin(x)", -0.5, 2, -1, k) for k in FAR_TROUGHS] + [
    ("tan(x)", 0.5, 1, 0, k) for k in FAR_POLES])
def test_crests_troughs_and_poles_that_rounding_misplaced(text: str, phase: float, period: int,
                                                          extreme: int, k: int) -> None:
    # regression: sin's enclosure of (-8448739421951426, -8448739421951425) was
    # [0.589, 0.998] (the crest inside missed) and tan's of (-246136896.46686733,
    # -246136896.4668673) the inverted [4.3e7, -1.5e8] (a pole inside missed)
    with mp.workprec(300):
        t = (mp.mpf(phase) + period * k) * mp.pi
    _check_extremes(text, [t], extreme, random.Random(k))


# --- number literals -------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["1e23 - 99999999999999991611392",
                                  "9007199254740993 - 9007199254740992",
                                  "1.0000000000000001 - 1", "(1e23 - 1e23) + x",
                                  "(2.0000000000000001 - 2)*1e16*x", "x**2.0000000000000001",
                                  "1e22 - 10000000000000000000000", "x - 0.1*x*10",
                                  "x**9007199254740993", "x**-9007199254740993"])
def test_literals_are_the_numbers_written(text: str) -> None:
    # regression: Python reads 1e23 and 2**53 + 1 as nearby floats, which the project kept
    # as exact integers (1e23 - 99999999999999991611392 was [0, 0], exactly 8388608; an odd
    # exponent 2**53 + 1 was even); the oracle reads the literal's text
    boxes = [{"x": x} for x in [(1.0, 1.0), (0.5, 2.0), (-3.0, -1.0)]]
    assert _check(text, boxes) > 0


# --- the Euclidean norm of boxes -------------------------------------------------------------


def _norm_boxes(rng: random.Random, count: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` boxes in ``d`` dimensions, each side of a random scale from 1e-310 to 1e200
    (squares that are subnormal, underflow or overflow), some of them points."""
    scales = [1.0, 1e-3, 1e-160, 1e-162, 2e-162, 1e-200, 1e-310, 1e150, 1e154, 1e200, 0.0]
    lo = np.empty((count, d))
    hi = np.empty((count, d))
    for i in range(count):
        for j in range(d):
            s = rng.choice(scales)
            a = rng.uniform(-2, 2) * s
            lo[i, j], hi[i, j] = a, a + rng.choice([0.0, rng.random() * s])
    return lo, hi


@pytest.mark.parametrize("d", [1, 2, 4, 8])
def test_norm_contains_the_exact_norm(d: int) -> None:
    # the norm's range over a box is [|nearest point|, |farthest point|]; compared through
    # the squares in exact rational arithmetic (floats are rationals), so nothing is rounded
    lo, hi = _norm_boxes(random.Random(d), 300, d)
    n_lo, n_hi = interval.norm(lo, hi)
    for i in range(lo.shape[0]):
        near = sum((Fraction(0) if a <= 0 <= b else min(Fraction(abs(a)), Fraction(abs(b))))**2
                   for a, b in zip(lo[i], hi[i], strict=True))
        far = sum(max(Fraction(abs(a)), Fraction(abs(b)))**2
                  for a, b in zip(lo[i], hi[i], strict=True))
        assert 0 <= n_lo[i] and Fraction(n_lo[i])**2 <= near, (lo[i], hi[i], n_lo[i])
        assert n_hi[i] == np.inf or Fraction(n_hi[i])**2 >= far, (lo[i], hi[i], n_hi[i])


@pytest.mark.parametrize(("lo", "hi"), [
    ([2.6e-162], [2.6e-162]),  # its square rounds down to the smallest subnormal: the upper
    ([1.9e-162], [1.9e-162]),  # bound was 2.2e-162 < 2.6e-162; here the lower one too high
    ([1.5e-162, 0.0], [1.5e-162, 0.0]),  # the square underflows to 0: the upper bound was 0
    ([-1.8e200, 0.0], [-1.2e200, 1.0]),  # the square overflows: the lower bound was NaN
])
def test_norm_of_tiny_and_huge_coordinates(lo: list[float], hi: list[float]) -> None:
    # regression: interval.norm rooted the float sums of squares, whose subnormal or
    # overflowing squares are off by far more than its widening covers
    a, b = np.array([lo]), np.array([hi])
    n_lo, n_hi = interval.norm(a, b)
    near = sum((Fraction(0) if x <= 0 <= y else min(Fraction(abs(x)), Fraction(abs(y))))**2
               for x, y in zip(lo, hi, strict=True))
    far = sum(max(Fraction(abs(x)), Fraction(abs(y)))**2 for x, y in zip(lo, hi, strict=True))
    assert 0 <= n_lo[0] and Fraction(n_lo[0])**2 <= near, n_lo
    assert n_hi[0] == np.inf or Fraction(n_hi[0])**2 >= far, n_hi
