"""Interval enclosures of whitelisted spec expressions, vectorised over many boxes.

:func:`enclose` evaluates an expression of :mod:`fjm_verify.expr` on boxes: every variable is
given as an interval ``(lo, hi)`` of arrays (one entry per box) and the result is an interval
that contains the value of the expression at every point of every box (the natural interval
extension: each operation on the intervals of its operands). Where the expression may be
undefined or infinite on a box (a division by an interval containing 0, ``log`` or ``sqrt`` of
an interval reaching below 0, a fractional power of a possibly negative base, ``tan`` across a
pole, a periodic function of an unbounded argument) the bounds become NaN inside the
computation, which every later operation propagates, and the enclosure returned is
``[-inf, inf]``: nothing is claimed there. An infinite bound counts as attainable (a float
overflows to inf), as numpy would compute it.

Rounding: numpy rounds to nearest, and its transcendental functions are accurate to a few
ulps; every result is widened outward by :data:`SLACK` relative (about 20 ulps) plus the
smallest normal number, so that the enclosure also holds for the exact real values. A bound
that is exactly 0 is kept (a sum or difference of floats that rounds to 0 is exactly 0), except
where a product, a power or ``exp`` of numbers that are not 0 underflows to 0: the exact value
is then not 0, and the bound moves outward to the smallest normal number (a product later
scaled up, ``exp(-800)*1e300``, would otherwise be enclosed in [0, 0]). The results of
functions that are never negative (abs, sqrt, exp, even powers, norms) are clipped at 0.
Number literals are the numbers written: a literal the float represents exactly (``2``,
``0.5``) is kept as that float, any other (Python rounds ``0.1``, ``9007199254740993`` and
``1e23``) is widened like a rounded result. The crests of
sin and cos and the poles of tan are located in floating point only up to about an ulp of the
argument (the float multiples of pi drift from the exact ones), so one that close to a box
counts as inside it.

:func:`branch_and_bound_lower` uses the enclosures to prove ``f >= 0`` and finite over a set
(a ball of states, as the bounding functions need), splitting the boxes where the enclosure
cannot decide, and hunting a counterexample at the box centres meanwhile.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from . import dynamics_kernel as _dk
from . import expr
from .errors import ExpressionError

Array = NDArray[np.float64]
Interval = tuple[Array, Array]

#: Relative outward widening of every computed bound (covers numpy's rounding).
SLACK = 4.0e-15
_TINY = np.finfo(float).tiny


def _out_numpy(lo: Array, hi: Array) -> Interval:
    """:func:`_out` in numpy (the reference; used where numba is not)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    lo = lo - (np.abs(lo) * SLACK + np.where(lo != 0, _TINY, 0))
    hi = hi + (np.abs(hi) * SLACK + np.where(hi != 0, _TINY, 0))
    return lo, hi


if _dk.AVAILABLE:  # pragma: no cover - the machine has numba or not
    import numba

    # the same IEEE operations as _out_numpy, element by element in one call: the proofs call
    # _out hundreds of thousands of times on a few boxes, where numpy's cost per operation
    # is most of the work (tests/test_interval.py holds the two equal bit for bit)
    @numba.vectorize(["float64(float64)"], cache=True)
    def _down(x: float) -> float:
        return x - (abs(x) * SLACK + (_TINY if x != 0 else 0.0))

    @numba.vectorize(["float64(float64)"], cache=True)
    def _up(x: float) -> float:
        return x + (abs(x) * SLACK + (_TINY if x != 0 else 0.0))

    def _out(lo: Array, hi: Array) -> Interval:
        """Widen outward for rounding; NaN (possibly undefined) stays NaN."""
        return _down(lo), _up(hi)

    _VEC = numba.float64[::1]
    _PAIR = numba.types.UniTuple(_VEC, 2)(_VEC, _VEC, _VEC, _VEC)

    @numba.njit(_PAIR, cache=True, nogil=True, error_model="numpy")
    def _product_kernel(alo, ahi, blo, bhi):
        lo, hi = np.empty(alo.shape[0]), np.empty(alo.shape[0])
        for k in range(alo.shape[0]):
            p1, p2 = alo[k] * blo[k], alo[k] * bhi[k]
            p3, p4 = ahi[k] * blo[k], ahi[k] * bhi[k]
            if p1 != p1 or p2 != p2 or p3 != p3 or p4 != p4:
                lo[k] = hi[k] = np.nan
                continue
            m = min(min(p1, p2), min(p3, p4))
            lo[k] = m - (abs(m) * SLACK + (_TINY if m != 0 else 0.0))
            m = max(max(p1, p2), max(p3, p4))
            hi[k] = m + (abs(m) * SLACK + (_TINY if m != 0 else 0.0))
        return lo, hi

    @numba.njit(_PAIR, cache=True, nogil=True, error_model="numpy")
    def _sum_kernel(alo, ahi, blo, bhi):
        lo, hi = np.empty(alo.shape[0]), np.empty(alo.shape[0])
        for k in range(alo.shape[0]):
            m = alo[k] + blo[k]
            lo[k] = m - (abs(m) * SLACK + (_TINY if m != 0 else 0.0))
            m = ahi[k] + bhi[k]
            hi[k] = m + (abs(m) * SLACK + (_TINY if m != 0 else 0.0))
        return lo, hi

    def product_out(alo: Array, ahi: Array, blo: Array, bhi: Array) -> Interval:
        """[alo, ahi] x [blo, bhi] elementwise, widened outward: the smallest and largest of
        the four products, then :func:`_out`, in one compiled pass (the interval model of
        D multiplies a few boxes at a time some 10^5 times per run, where numpy's cost per
        operation is most of the work). NaN in any product gives NaN. Arrays the kernel is
        not compiled for (its one signature: writable, contiguous, 1-d float64; a single
        specialisation keeps numba's cache safe for concurrent writers) take the numpy
        reference, :func:`product_out_numpy`, which gives the same numbers."""
        try:
            return _product_kernel(alo, ahi, blo, bhi)
        except TypeError:
            return product_out_numpy(alo, ahi, blo, bhi)

    def sum_out(alo: Array, ahi: Array, blo: Array, bhi: Array) -> Interval:
        """[alo + blo, ahi + bhi] widened outward (:func:`_out`) in one compiled pass; as
        :func:`product_out`, other arrays take :func:`sum_out_numpy`."""
        try:
            return _sum_kernel(alo, ahi, blo, bhi)
        except TypeError:
            return sum_out_numpy(alo, ahi, blo, bhi)
else:  # pragma: no cover
    _out = _out_numpy


def product_out_numpy(alo: Array, ahi: Array, blo: Array, bhi: Array) -> Interval:
    """:func:`product_out` in numpy (the reference; used where numba is not).

    Parameters
    ----------
    alo, ahi, blo, bhi
        The ends of the two factors' intervals, arrays of one shape.

    Returns
    -------
    Interval
        The product's (lower, upper), widened outward by :func:`_out`; NaN where a product
        of ends is NaN.
    """
    p = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    return _out_numpy(p.min(axis=0), p.max(axis=0))


def sum_out_numpy(alo: Array, ahi: Array, blo: Array, bhi: Array) -> Interval:
    """:func:`sum_out` in numpy (the reference; used where numba is not).

    Parameters
    ----------
    alo, ahi, blo, bhi
        The ends of the two terms' intervals, arrays of one shape.

    Returns
    -------
    Interval
        The sum's (lower, upper), widened outward by :func:`_out`.
    """
    return _out_numpy(alo + blo, ahi + bhi)


if not _dk.AVAILABLE:  # pragma: no cover
    product_out = product_out_numpy
    sum_out = sum_out_numpy


def _nonneg(a: Interval) -> Interval:
    """Clip the lower bound of a function that is never negative at 0."""
    return np.maximum(a[0], 0.0), a[1]


def _undefined(like: Array) -> Interval:
    """Possibly undefined somewhere in the box (NaN bounds, which every later operation
    propagates and :func:`enclose` turns into [-inf, inf]: no claim)."""
    return np.full_like(like, np.nan), np.full_like(like, np.nan)


def _mul(a: Interval, b: Interval) -> Interval:
    pairs = [(a[0], b[0]), (a[0], b[1]), (a[1], b[0]), (a[1], b[1])]
    with np.errstate(invalid="ignore", over="ignore", under="ignore"):
        p = np.stack([x * y for x, y in pairs])
        # a product of two factors that are not 0 but rounds to 0 underflowed: its exact
        # value lies between 0 and TINY with the sign of the (signed) zero
        under = np.stack([(x * y == 0) & (x != 0) & (y != 0) for x, y in pairs])
    tiny = np.copysign(_TINY, p)
    p_lo = np.where(under, np.minimum(tiny, 0.0), p)
    p_hi = np.where(under, np.maximum(tiny, 0.0), p)
    # an infinite bound may be attained (a float overflows to inf), and 0 * inf is NaN in
    # numpy as here: NaN propagates (np.min/np.max do)
    return _out(p_lo.min(axis=0), p_hi.max(axis=0))


def _div(a: Interval, b: Interval) -> Interval:
    zero = (b[0] <= 0) & (b[1] >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = (np.where(zero, 1.0, 1.0 / np.where(zero, 1.0, b[1])),
               np.where(zero, 1.0, 1.0 / np.where(zero, 1.0, b[0])))
    lo, hi = _mul(a, _out(*inv))
    return np.where(zero, np.nan, lo), np.where(zero, np.nan, hi)


def _monotone(fn: Callable[[Array], Array], a: Interval) -> Interval:
    with np.errstate(all="ignore"):
        return _out(fn(a[0]), fn(a[1]))


def _exp(a: Interval) -> Interval:
    """exp, never negative; an upper bound that underflows to 0 (below -745) is raised to the
    smallest normal number, since the exact value is positive."""
    lo, hi = _nonneg(_monotone(np.exp, a))
    return lo, np.where((hi == 0) & (a[1] > -np.inf), _TINY, hi)


def _tiny_power(p: Array, base: Array) -> Array:
    """``p``, a power of ``base``, with a 0 from underflow (``base`` not 0) replaced by the
    smallest normal number with the sign of ``base``: an outward bound of the exact value when
    ``p`` is an upper bound and ``base`` > 0, or a lower bound and ``base`` < 0."""
    return np.where((p == 0) & (base != 0), np.sign(base) * _TINY, p)


def _abs(a: Interval) -> Interval:
    straddle = (a[0] < 0) & (a[1] > 0)
    m = np.maximum(np.abs(a[0]), np.abs(a[1]))
    return np.where(straddle, 0.0, np.minimum(np.abs(a[0]), np.abs(a[1]))), m


def norm(lo: Array, hi: Array) -> Interval:
    """Enclosure of the Euclidean norm over boxes [lo, hi] (B, d): the distances from the
    origin of the nearest and the farthest point of each box.

    Parameters
    ----------
    lo, hi
        Lower and upper corners of the boxes, shape (B, d).

    Returns
    -------
    Interval
        (lower, upper) bounds of ||x|| on each box, arrays of shape (B,), both >= 0.
    """
    near, far = _abs((lo, hi))
    with np.errstate(all="ignore"):
        s_lo, s_hi = np.sum(near**2, axis=1), np.sum(far**2, axis=1)
        # the sums of squares are widened before the root: a square below TINY is subnormal
        # or 0 (off by up to half the smallest subnormal, far more than an ulp of its root,
        # about 1e-162), and a sum that underflowed to 0 from coordinates not 0 is not 0
        q_lo, q_hi = _out(s_lo, s_hi)
        q_hi = np.where((q_hi == 0) & np.any(far != 0, axis=1), _TINY, q_hi)
        n_lo, n_hi = _out(np.sqrt(np.maximum(q_lo, 0.0)), np.sqrt(q_hi))
    # squares that overflow (a coordinate past 1e154) leave the largest coordinate as the
    # lower bound, instead of inf - inf (NaN)
    if np.any(s_lo == np.inf):
        n_lo = np.where(s_lo == np.inf, np.max(near, axis=1), n_lo)
    return _nonneg((n_lo, n_hi))


def _sqrt(a: Interval) -> Interval:
    lo, hi = _monotone(np.sqrt, (np.maximum(a[0], 0.0), np.maximum(a[1], 0.0)))
    bad = a[0] < 0  # sqrt of a negative number is nan: undefined somewhere in the box
    return np.where(bad, np.nan, np.maximum(lo, 0.0)), np.where(bad, np.nan, hi)


def _log(a: Interval) -> Interval:
    lo, hi = _monotone(np.log, a)
    bad = ~(a[0] > 0)  # log(0) = -inf, log(< 0) = nan; NaN input stays NaN
    return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)


def _meets(lo: Array, hi: Array, phase: float, period: float) -> NDArray[np.bool_]:
    """Whether [lo, hi] may contain a point ``phase + k period`` (k an integer; ``phase`` and
    ``period`` are the floats of multiples of pi).

    In floating point the k-th point is off by the rounding and by k times the error of the
    float ``period``, in all less than SLACK (|point| + pi): a point that close to the box
    counts. The first index at or past ``lo`` is found up to one either way while the index
    is below 2**50; past that a box that is not a single point counts (its width is then at
    least an ulp of 2**50 periods, and a point is never exactly a crest or a pole).
    """
    k = np.ceil((lo - phase) / period)
    meets = (np.abs(k) > 2.0**50) & (hi > lo)
    for shift in (-1.0, 0.0, 1.0):
        c = phase + period * (k + shift)
        margin = SLACK * (np.abs(c) + math.pi)
        meets |= (c - margin <= hi) & (c + margin >= lo)
    return meets


def _sin(a: Interval) -> Interval:
    """sin on an interval: the endpoint values, and ±1 where a crest may lie inside."""
    lo, hi = a
    unbounded = ~(np.isfinite(lo) & np.isfinite(hi))  # sin(inf) is nan
    wide = hi - lo >= 2 * math.pi
    with np.errstate(all="ignore"):
        s0, s1 = np.sin(lo), np.sin(hi)
        # crests at pi/2 + 2 k pi, troughs at -pi/2 + 2 k pi (the float multiples of pi are
        # off from the exact ones by up to an ulp of the argument: the comparison has slack)
        has_max = _meets(lo, hi, math.pi / 2, 2 * math.pi)
        has_min = _meets(lo, hi, -math.pi / 2, 2 * math.pi)
    out_lo = np.where(has_min | wide, -1.0, np.minimum(s0, s1))
    out_hi = np.where(has_max | wide, 1.0, np.maximum(s0, s1))
    lo2, hi2 = _out(out_lo, out_hi)
    return (np.where(unbounded, np.nan, np.maximum(lo2, -1.0)),
            np.where(unbounded, np.nan, np.minimum(hi2, 1.0)))


def _cos(a: Interval) -> Interval:
    # cos x = sin(x + pi/2); the shifted argument is widened by the rounding of the sum
    # (absolute: near x = -pi/2 the sum is about 0 while its error is an ulp of pi/2)
    err_lo = SLACK * (np.abs(a[0]) + math.pi)
    err_hi = SLACK * (np.abs(a[1]) + math.pi)
    return _sin((a[0] + math.pi / 2 - err_lo, a[1] + math.pi / 2 + err_hi))


def _tan(a: Interval) -> Interval:
    lo, hi = a
    with np.errstate(all="ignore"):
        # poles at pi/2 + k pi; one that may be in the box claims nothing (else a pole missed
        # by rounding gives an inverted interval, tan(lo) > tan(hi))
        pole = ~(np.isfinite(lo) & np.isfinite(hi)) | _meets(lo, hi, math.pi / 2, math.pi)
    t_lo, t_hi = _monotone(np.tan, a)
    return np.where(pole, np.nan, t_lo), np.where(pole, np.nan, t_hi)


def _pow(a: Interval, b: Interval) -> Interval:
    """x ** y; exact cases for a constant integer exponent, exp(y log x) for x > 0."""
    point = b[0] == b[1]
    y = b[0]
    integer = point & np.isfinite(y) & (np.round(y) == y)
    out_lo, out_hi = _undefined(a[0])
    with np.errstate(all="ignore"):
        # integer exponent k: |x|^k even, x^k odd (monotone); negative k through 1/x^|k|
        k = np.where(integer, y, 0.0)
        m_lo, m_hi = _abs(a)
        even = integer & (np.mod(k, 2) == 0)
        ak = np.abs(k)
        # a lower bound of |x|^k that underflows to 0 is still one; an upper bound is not
        e_lo, e_hi = _nonneg(_out(m_lo ** ak, _tiny_power(m_hi ** ak, m_hi)))
        o_lo = np.sign(a[0]) * np.abs(a[0]) ** ak
        o_hi = np.sign(a[1]) * np.abs(a[1]) ** ak
        o_lo, o_hi = _out(np.where(a[0] < 0, _tiny_power(o_lo, a[0]), o_lo),
                          np.where(a[1] > 0, _tiny_power(o_hi, a[1]), o_hi))
        i_lo = np.where(even, e_lo, o_lo)
        i_hi = np.where(even, e_hi, o_hi)
        neg = integer & (k < 0)
        if np.any(neg):
            r_lo, r_hi = _div((np.ones_like(i_lo), np.ones_like(i_hi)), (i_lo, i_hi))
            i_lo = np.where(neg, r_lo, i_lo)
            i_hi = np.where(neg, r_hi, i_hi)
        zero_exp = integer & (k == 0)
        i_lo = np.where(zero_exp, 1.0, i_lo)
        i_hi = np.where(zero_exp, 1.0, i_hi)
        out_lo = np.where(integer, i_lo, out_lo)
        out_hi = np.where(integer, i_hi, out_hi)
        # otherwise: defined for x > 0 only, exp(y log x)
        pos = ~integer & (a[0] > 0)
        if np.any(pos):
            lg = _log(a)
            g_lo, g_hi = _exp(_mul(b, lg))
            out_lo = np.where(pos, g_lo, out_lo)
            out_hi = np.where(pos, g_hi, out_hi)
        # x >= 0 (0 included) with a positive exponent: 0 ** y = 0, increasing in x, and
        # for fixed x > 0 monotone in y, so the extremes are at the corners of the box
        nonneg = ~integer & ~pos & (b[0] > 0) & (a[0] >= 0)
        if np.any(nonneg):
            x0 = np.maximum(a[0], 0.0)
            n_lo, n_hi = _out(np.minimum(x0 ** b[0], x0 ** b[1]),
                              _tiny_power(np.maximum(a[1] ** b[0], a[1] ** b[1]), a[1]))
            out_lo = np.where(nonneg, n_lo, out_lo)
            out_hi = np.where(nonneg, n_hi, out_hi)
    return out_lo, out_hi


_FUNCTIONS: dict[str, Callable[..., Interval]] = {
    "sin": _sin,
    "cos": _cos,
    "tan": _tan,
    "exp": _exp,
    "log": _log,
    "sqrt": _sqrt,
    "abs": _abs,
    "tanh": lambda a: _monotone(np.tanh, a),
    "atan": lambda a: _monotone(np.arctan, a),
    "sign": lambda a: (np.sign(a[0]), np.sign(a[1])),
    "min": lambda a, b: (np.minimum(a[0], b[0]), np.minimum(a[1], b[1])),
    "max": lambda a, b: (np.maximum(a[0], b[0]), np.maximum(a[1], b[1])),
}


def _exact_literal(node: ast.Constant, source: str) -> bool:
    """Whether a number literal is exactly the float Python reads it as: ``1e23``,
    ``9007199254740993`` and ``1.0000000000000001`` are not (each is rounded to a float)."""
    if isinstance(node.value, int):
        return float(node.value) == node.value
    written = ast.get_source_segment(source, node)
    value = node.value
    return written is not None and isinstance(value, float) and \
        Decimal(written) == Decimal(value)


#: + - * on exact rationals (division and powers need their own guards).
_RATIONAL_OPS: dict[type, Callable[[Fraction, Fraction], Fraction]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul}


def _exact_value(node: ast.AST, source: str) -> float | None:
    """The value of a constant subexpression of exact literals under + - * / (and integer
    powers), when the float represents it exactly (rational arithmetic, so 1 + 1 is a point
    2 and an exponent written ``(1+1)`` is an integer); None otherwise."""

    def value(nd: ast.AST) -> Fraction | None:
        if isinstance(nd, ast.Constant) and isinstance(nd.value, (int, float)) \
                and not isinstance(nd.value, bool):
            return Fraction(nd.value) if _exact_literal(nd, source) else None
        if isinstance(nd, ast.UnaryOp) and isinstance(nd.op, (ast.USub, ast.UAdd)):
            v = value(nd.operand)
            return None if v is None else (-v if isinstance(nd.op, ast.USub) else v)
        if isinstance(nd, ast.BinOp):
            a, b = value(nd.left), value(nd.right)
            if a is None or b is None:
                return None
            ring = _RATIONAL_OPS.get(type(nd.op))
            if ring is not None:
                return ring(a, b)
            if isinstance(nd.op, ast.Div):
                return a / b if b != 0 else None
            if isinstance(nd.op, ast.Pow) and b.denominator == 1 and abs(b) <= 64 \
                    and (a != 0 or b >= 0):
                return a ** int(b)
        return None

    v = value(node)
    if v is None or abs(v) > 2.0 ** 1000:
        return None
    f = float(v)
    return f if math.isfinite(f) and Fraction(f) == v else None


def enclose(text: str, env: Mapping[str, Interval | float], size: int) -> Interval:
    """An interval enclosure of expression ``text`` over ``size`` boxes.

    Parameters
    ----------
    text
        An expression that :func:`fjm_verify.expr.parse` accepts (it is parsed and checked by
        that whitelist first; nothing is executed).
    env
        Every free name: an interval (lo, hi) of arrays of length ``size``, or a number.
    size
        The number of boxes.

    Returns
    -------
    Interval
        (lower, upper), arrays of shape (``size``,); -inf, inf where nothing is claimed (a
        NaN in the evaluation).
    """
    expr.parse(text)  # the whitelist: anything outside it raises ExpressionError here
    tree = ast.parse(text.strip(), mode="eval").body
    ones = np.ones(size)

    def point(v: float, exact: bool) -> Interval:
        """A number: kept as is if ``exact`` (it is the float itself), else widened like a
        rounded result."""
        if exact:
            return v * ones, v * ones
        return _out(v * ones, v * ones)

    def walk(node: ast.AST) -> Interval:
        if isinstance(node, ast.Constant):
            assert isinstance(node.value, (int, float))  # the whitelist admits only numbers
            # a literal the float represents exactly (2, 0.5, 0.75) stays a point: a power
            # x ** 0.5 at x = 0 is then defined (an interval exponent around 0.5 is too, by
            # its corners, but a point keeps the bound tighter)
            return point(float(node.value), _exact_literal(node, text.strip()))
        if isinstance(node, ast.Name):
            if node.id in expr.CONSTANTS:   # pi, e: rounded
                c = expr.CONSTANTS[node.id]
                return point(c, float(c).is_integer())
            v = env[node.id]
            if isinstance(v, tuple):
                return np.asarray(v[0], dtype=float), np.asarray(v[1], dtype=float)
            return point(float(v), float(v).is_integer())
        if isinstance(node, ast.UnaryOp):
            a = walk(node.operand)
            return (-a[1], -a[0]) if isinstance(node.op, ast.USub) else a
        if isinstance(node, ast.BinOp):
            exact = _exact_value(node, text.strip())
            if exact is not None:   # 1 + 1, 4/2, 3*0.5: the float is the exact value
                return point(exact, True)
            a, b = walk(node.left), walk(node.right)
            if isinstance(node.op, ast.Add):
                # inf + (-inf) is NaN in numpy: two bounds that may cancel claim nothing
                clash = ((a[1] == np.inf) & (b[0] == -np.inf)) | \
                    ((a[0] == -np.inf) & (b[1] == np.inf))
                lo, hi = _out(a[0] + b[0], a[1] + b[1])
                return np.where(clash, np.nan, lo), np.where(clash, np.nan, hi)
            if isinstance(node.op, ast.Sub):
                clash = ((a[1] == np.inf) & (b[1] == np.inf)) | \
                    ((a[0] == -np.inf) & (b[0] == -np.inf))
                lo, hi = _out(a[0] - b[1], a[1] - b[0])
                return np.where(clash, np.nan, lo), np.where(clash, np.nan, hi)
            if isinstance(node.op, ast.Mult):
                return _mul(a, b)
            if isinstance(node.op, ast.Div):
                return _div(a, b)
            return _pow(a, b)
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        return _FUNCTIONS[node.func.id](*(walk(arg) for arg in node.args))

    with np.errstate(all="ignore"):
        lo, hi = walk(tree)
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (size,)).copy()
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (size,)).copy()
    return np.where(np.isnan(lo), -np.inf, lo), np.where(np.isnan(hi), np.inf, hi)


def non_smooth(text: str, env: Mapping[str, Interval | float],
               harmless_zero: str | None = None) -> list[str]:
    """Where expression ``text`` may fail to be continuously differentiable with a bounded
    second derivative over the box ``env``, or to be finite: each place where a kink, an
    infinite slope, an unbounded second derivative or a singularity may lie.

    Checked, each by the interval enclosure of its argument over the box:

    * kinks: ``abs(u)`` where u = 0, ``min(a, b)``, ``max(a, b)`` where a = b; a power p >= 2
      of the call smooths the kink to C¹ (with a bounded second derivative) only where the
      call is 0 at the switch: always for ``abs``, for ``min``/``max`` when one argument is 0;
    * ``u ** p``, p < 2 not a whole number (or not a number): where u = 0 the slope is
      infinite (p < 1) or the second derivative unbounded (1 <= p < 2); ``sqrt(u)`` likewise;
    * singularities: ``log(u)`` where u <= 0, ``a / v`` and ``u ** p`` (p < 0) where v, u = 0,
      ``tan(u)`` where cos u = 0.

    An enclosure is an over-estimate, so a place may be listed although its argument never
    vanishes there; a place not listed is proven free of these. The other functions of the
    whitelist are smooth. A subexpression that cannot be enclosed (too deeply nested) is
    listed as such: nothing is waived unchecked.

    Parameters
    ----------
    text
        An expression :func:`fjm_verify.expr.parse` accepts.
    env
        Every free name: an interval (lo, hi) of length-1 arrays, or a number.
    harmless_zero
        A variable whose zero is harmless for a kink or for a power 1 <= p < 2 of it, when
        the argument is that variable itself (``abs(z1norm)``, ``z1norm**1.5``,
        ``max(z1norm, 0)``): not an infinite slope, not a singularity, and not an argument
        that merely contains it (``max(z1norm, 1e-9)`` has its kink where z1norm = 1e-9).

    Returns
    -------
    list of str
        One line per place, in the order they appear.
    """
    expr.parse(text)  # the whitelist first
    src = text.strip()
    tree = ast.parse(src, mode="eval").body
    found: list[str] = []

    def seg(node: ast.AST) -> str:
        """The node's own text (no recursion, unlike ast.unparse, whatever its length)."""
        return ast.get_source_segment(src, node) or ""

    def bounds(sub: str) -> tuple[float, float] | None:
        try:
            lo, hi = enclose(sub, env, 1)
        except (RecursionError, ExpressionError):
            return None
        return float(lo[0]), float(hi[0])

    def vanishes(sub: str) -> bool:
        b = bounds(sub)
        return b is None or not (b[0] > 0.0 or b[1] < 0.0)

    def zero(node: ast.AST) -> bool:
        b = bounds(seg(node))
        return b is not None and b[0] == b[1] == 0.0

    def bare(node: ast.AST) -> bool:
        return harmless_zero is not None and isinstance(node, ast.Name) \
            and node.id == harmless_zero

    def say(node: ast.AST, what: str) -> None:
        found.append(f"{seg(node)}: {what}")

    # (node, 0 | SMOOTHED: the argument of a power >= 2 | REPORTED: of a power reported)
    todo: list[tuple[ast.AST, int]] = [(tree, 0)]
    while todo:
        node, smoothed = todo.pop()
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            p = bounds(seg(node.right))
            base = seg(node.left)
            what: str | None = None
            if p is None:
                what = "too deeply nested to check for kinks"
            elif p[0] == p[1] and p[0] >= 0 and float(p[0]).is_integer() or p[0] >= 2:
                pass                                    # a polynomial, or C² at a zero
            elif p[1] < 0:
                what = f"not finite where {base} = 0"
            elif p[0] < 1:
                what = (f"its slope is infinite where {base} = 0" if p[0] >= 0 else
                        f"it may not be finite or differentiable where {base} = 0")
            elif not bare(node.left):
                what = f"its second derivative is unbounded where {base} = 0"
            flagged = what is not None and (p is None or vanishes(base))
            if flagged:
                say(node, what or "")
            todo.append((node.right, 0))
            todo.append((node.left, _REPORTED if flagged else
                         _SMOOTHED if p is not None and p[0] >= 2 else 0))
            continue
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            if vanishes(seg(node.right)):
                say(node, f"not finite where {seg(node.right)} = 0")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            fn, args = node.func.id, node.args
            arg = seg(args[0])
            if fn == "abs":
                if not smoothed and not bare(args[0]) and vanishes(arg):
                    say(node, f"a kink where {arg} = 0")
            elif fn in ("min", "max"):
                at_zero = zero(args[0]) or zero(args[1])
                harmless = at_zero and (bare(args[0]) or bare(args[1]))
                if smoothed != _REPORTED and not (smoothed and at_zero) and not harmless \
                        and vanishes(f"({arg}) - ({seg(args[1])})"):
                    say(node, f"a kink where {arg} = {seg(args[1])}")
            elif fn == "sqrt":
                if vanishes(arg):
                    say(node, f"its slope is infinite where {arg} = 0")
            elif fn == "log":
                b = bounds(arg)
                if b is None or b[0] <= 0.0:
                    say(node, f"not finite where {arg} <= 0")
            elif fn == "tan":
                b = bounds(arg)
                # an odd multiple of pi/2 in [lo, hi] (or bounds that claim nothing)
                k = math.ceil(b[0] / math.pi - 0.5) if b and math.isfinite(b[0]) else None
                if b is None or k is None or not math.isfinite(b[1]) \
                        or (k + 0.5) * math.pi <= b[1]:
                    say(node, f"not finite where cos({arg}) = 0")
        todo.extend((child, 0) for child in reversed(list(ast.iter_child_nodes(node))))
    return found


_SMOOTHED, _REPORTED = 1, 2


def bisect(lo: Array, hi: Array, axis: NDArray[np.intp]) -> Interval:
    """Boxes [lo, hi] (B, d) cut in two at the midpoint of side ``axis[b]`` of box b: the
    lower halves, then the upper halves, (2B, d) each.

    Parameters
    ----------
    lo, hi
        Lower and upper corners of the boxes, shape (B, d).
    axis
        The side to cut per box, shape (B,).

    Returns
    -------
    Interval
        The lows and highs of the 2B halves, shape (2B, d) each.
    """
    rows = np.arange(lo.shape[0])
    mid = 0.5 * (lo[rows, axis] + hi[rows, axis])
    hi_left = hi.copy()
    hi_left[rows, axis] = mid
    lo_right = lo.copy()
    lo_right[rows, axis] = mid
    return np.concatenate([lo, lo_right]), np.concatenate([hi_left, hi])


@dataclass(frozen=True)
class Proof:
    """Outcome of :func:`branch_and_bound_lower`."""

    status: str
    """'proven' (f >= 0 and finite on the whole set), 'refuted' (a point of the set where
    f < 0 or is not finite) or 'undecided' (neither within the budget)."""
    lower: float
    """A proven lower bound of f over the set ('proven'), else -inf."""
    upper: float
    """A proven upper bound of f over the set ('proven'), else inf."""
    boxes: int
    """Boxes evaluated."""
    witness: Array | None
    """The refuting point ('refuted')."""
    value: float
    """f at the witness (nan otherwise)."""


def branch_and_bound_lower(enclosure: Callable[[Array, Array], Interval],
                           value: Callable[[Array], Array], lower: Array, upper: Array,
                           inside: Callable[[Array, Array], NDArray[np.bool_]],
                           contains: Callable[[Array], NDArray[np.bool_]], *,
                           max_boxes: int = 20000, max_active: int = 2048) -> Proof:
    """Prove f >= 0 and finite on a set covered by the box [lower, upper], or refute it.

    Parameters
    ----------
    enclosure
        (box lows (B, d), box highs (B, d)) -> interval of f on each box.
    value
        Points (B, d) -> f (a counterexample must be a real value, not an enclosure).
    lower, upper
        The first box (d,).
    inside
        (lows, highs) -> whether each box meets the set (a box that does not is dropped).
    contains
        Points -> whether each lies in the set (a witness must).
    max_boxes, max_active
        Budget: boxes evaluated in all, and undecided boxes allowed in one round; past
        either the answer is 'undecided'.

    Returns
    -------
    Proof
        'proven' with lower and upper bounds of f over the boxes that meet the set (0, 0 when
        none does), 'refuted' with a box centre in the set where f < 0 or is not finite, or
        'undecided'.
    """
    lo = np.asarray(lower, dtype=float)[None, :]
    hi = np.asarray(upper, dtype=float)[None, :]
    boxes = 0
    proven_lo, proven_hi = math.inf, -math.inf
    while lo.shape[0]:
        keep = inside(lo, hi)
        lo, hi = lo[keep], hi[keep]
        if not lo.shape[0]:
            break
        f_lo, f_hi = enclosure(lo, hi)
        boxes += lo.shape[0]
        centre = 0.5 * (lo + hi)
        fc = np.asarray(value(centre), dtype=float)
        bad = (~np.isfinite(fc) | (fc < 0)) & contains(centre)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            return Proof("refuted", -math.inf, math.inf, boxes, centre[i], float(fc[i]))
        done = (f_lo >= 0) & np.isfinite(f_hi)
        if np.any(done):
            proven_lo = min(proven_lo, float(f_lo[done].min()))
            proven_hi = max(proven_hi, float(f_hi[done].max()))
        lo, hi, f_lo = lo[~done], hi[~done], f_lo[~done]
        if not lo.shape[0]:
            break
        if boxes + 2 * lo.shape[0] > max_boxes or lo.shape[0] > max_active:
            return Proof("undecided", -math.inf, math.inf, boxes, None, math.nan)
        # split each undecided box in two along its widest side
        lo, hi = bisect(lo, hi, np.argmax(hi - lo, axis=1))
    if proven_lo == math.inf:  # every box was outside the set
        proven_lo, proven_hi = 0.0, 0.0
    return Proof("proven", proven_lo, proven_hi, boxes, None, math.nan)
