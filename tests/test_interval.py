"""Interval enclosures contain every value they enclose; the branch and bound proves, refutes
or gives up honestly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fjm_verify import expr, interval

EXPRESSIONS = [
    "x + y", "x - y", "x * y", "x / y", "x**2", "x**3", "x**-2", "y**0.5", "x**y",
    "2**x", "sqrt(x)", "log(x)", "exp(x)", "abs(x)", "sin(x)", "cos(x)", "tan(x)",
    "tanh(x)", "atan(x)", "sign(x)", "min(x, y)", "max(x, y)", "-x + 3*y", "x*x - 2*x*y",
    "sqrt((1 + x**2)**2 + (2 - y)**2)", "exp(-(x - 1)**2 * 1e6)", "1/abs(x - 0.5)**0.05",
    "sin(x)**2 + cos(x)**2", "log(abs(x)) * y", "(x - y)/(1 + x**2)", "sin(1000*x)",
]


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.sampled_from(EXPRESSIONS),
       st.floats(-20, 20), st.floats(0, 10), st.floats(-20, 20), st.floats(0, 10),
       st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=8))
def test_an_enclosure_contains_every_value(text, x0, wx, y0, wy, points):
    box = {"x": (np.array([x0]), np.array([x0 + wx])),
           "y": (np.array([y0]), np.array([y0 + wy]))}
    lo, hi = interval.enclose(text, box, 1)
    e = expr.parse(text)
    px = np.array([x0 + a * wx for a, _ in points])
    py = np.array([y0 + b * wy for _, b in points])
    values = np.broadcast_to(np.asarray(e({"x": px, "y": py}), dtype=float), px.shape)
    for v in values:
        if np.isfinite(v):
            assert lo[0] <= v <= hi[0], (text, v, lo, hi)
        else:  # undefined or infinite somewhere in the box: no finite claim
            assert not (np.isfinite(lo[0]) and np.isfinite(hi[0])), (text, v, lo, hi)


def test_enclosures_are_tight_where_the_expression_is_monotone():
    box = {"x": (np.array([1.0]), np.array([2.0]))}
    lo, hi = interval.enclose("exp(x) + x**2", box, 1)
    assert lo[0] == pytest.approx(math.e + 1, rel=1e-13)
    assert hi[0] == pytest.approx(math.exp(2) + 4, rel=1e-13)


def test_a_pole_or_a_negative_root_has_no_finite_enclosure():
    box = {"x": (np.array([-1.0]), np.array([1.0]))}
    for text in ("1/x", "log(x)", "sqrt(x)", "x**0.5", "tan(x*2)"):
        lo, hi = interval.enclose(text, box, 1)
        assert not (np.isfinite(lo[0]) and np.isfinite(hi[0])), text


def _ball_bnb(text, radius, dim=2):
    names = ["x", "y", "w", "v"][:dim]
    e = expr.parse(text)

    def enc(lo, hi):
        return interval.enclose(text, {n: (lo[:, k], hi[:, k]) for k, n in enumerate(names)},
                                lo.shape[0])

    def val(z):
        return np.broadcast_to(np.asarray(e({n: z[:, k] for k, n in enumerate(names)}),
                                          dtype=float), z.shape[:1])

    def inside(lo, hi):
        near = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(abs(lo), abs(hi)))
        return np.sqrt((near**2).sum(1)) <= radius

    return interval.branch_and_bound_lower(enc, val, -radius * np.ones(dim),
                                           radius * np.ones(dim), inside,
                                           lambda z: np.sqrt((z**2).sum(1)) <= radius)


def test_branch_and_bound_proves_refutes_or_gives_up():
    assert _ball_bnb("1 + x**2 + y**2", 3.0).status == "proven"
    # negative only in the corners of the box, outside the ball: proven on the ball
    corner = _ball_bnb("10 - x**2 - y**2", 3.0)
    assert corner.status == "proven" and corner.lower >= 0
    dip = _ball_bnb("1 - 2*exp(-((x - 1)**2 + y**2)*1e6)", 3.0)
    assert dip.status == "refuted" and dip.value < 0
    assert math.hypot(dip.witness[0] - 1, dip.witness[1]) < 1e-3
    # the dependency problem (x - x) with a narrow budget: no false proof, no false refutation
    hard = interval.branch_and_bound_lower(
        lambda lo, hi: interval.enclose("x - x + 1e-9", {"x": (lo[:, 0], hi[:, 0])},
                                        lo.shape[0]),
        lambda z: z[:, 0] - z[:, 0] + 1e-9, np.array([-1e6]), np.array([1e6]),
        lambda lo, hi: np.ones(lo.shape[0], bool), lambda z: np.ones(z.shape[0], bool),
        max_boxes=64)
    assert hard.status in ("proven", "undecided")


def _tree(depth: int) -> st.SearchStrategy[str]:
    leaf = st.one_of(st.sampled_from(["x", "y", "pi", "0", "1", "2", "0.5", "3.7", "1e3",
                                      "1e-3", "-2"]))
    if depth == 0:
        return leaf
    sub = _tree(depth - 1)
    return st.one_of(
        leaf,
        st.tuples(sub, st.sampled_from(["+", "-", "*", "/", "**"]), sub).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(st.sampled_from(["sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh",
                                   "atan", "sign", "-"]), sub).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(st.sampled_from(["min", "max"]), sub, sub).map(
            lambda t: f"{t[0]}({t[1]}, {t[2]})"),
    )


@settings(max_examples=400, derandomize=True, deadline=None)
@given(_tree(3), st.floats(-5, 5), st.floats(0, 3), st.floats(-5, 5), st.floats(0, 3))
def test_random_expressions_are_enclosed(text, x0, wx, y0, wy):
    box = {"x": (np.array([x0]), np.array([x0 + wx])),
           "y": (np.array([y0]), np.array([y0 + wy]))}
    lo, hi = interval.enclose(text, box, 1)
    e = expr.parse(text)
    grid = np.linspace(0.0, 1.0, 7)
    px, py = np.meshgrid(x0 + grid * wx, y0 + grid * wy)
    values = np.broadcast_to(np.asarray(e({"x": px.ravel(), "y": py.ravel()}), dtype=float),
                             px.ravel().shape)
    finite = np.isfinite(values)
    assert np.all((lo[0] <= values[finite]) & (values[finite] <= hi[0])), (text, lo, hi)
    if not np.all(finite):
        assert not (np.isfinite(lo[0]) and np.isfinite(hi[0])), (text, lo, hi)


def test_bounds_that_may_cancel_claim_nothing():
    # inf - inf is NaN in numpy: an enclosure must not squeeze it into a finite range
    box = {"V": (np.array([1.0]), np.array([np.inf]))}
    for text in ("2 + tanh(V - V)", "1 + exp(-(V - V)**2)", "2 + atan(V + (-V))"):
        lo, hi = interval.enclose(text, box, 1)
        assert not (np.isfinite(lo[0]) and np.isfinite(hi[0])), text


def test_cos_is_enclosed_near_its_zero():
    box = {"x": (np.array([-2.2447]), np.array([-1.5775123892826646]))}
    lo, hi = interval.enclose("cos(x)", box, 1)
    assert lo[0] <= np.cos(-1.5775123892826646) <= hi[0]


def test_slope_is_the_exact_derivative():
    t = np.linspace(0.1, 3.0, 7)
    text = "1 + 0.2*sin(3*t)**2 + t**t + abs(t - 0.5) + max(t, 0.3)/(1 + t) + sqrt(t)*log(t)"
    e = expr.parse(text)
    h = 1e-6
    numeric = (np.asarray(e({"t": t + h})) - np.asarray(e({"t": t - h}))) / (2 * h)
    assert np.allclose(expr.slope(text, "t", {"t": t}), numeric, rtol=1e-6, atol=1e-8)


def test_the_compiled_outward_rounding_is_the_numpy_one_bit_for_bit():
    """interval._out (numba, where available) against interval._out_numpy on values that
    exercise every branch: zeros of both signs, NaN, infinities, subnormals, huge values."""
    from fjm_verify import interval as iv

    rng = np.random.default_rng(8)
    x = np.concatenate([rng.normal(size=500) * 10.0 ** rng.integers(-300, 300, 500),
                        [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324,
                         np.finfo(float).max, -np.finfo(float).max]])
    with np.errstate(all="ignore"):      # inf - inf: NaN in both, as intended
        pairs = list(zip(iv._out(x, x[::-1]), iv._out_numpy(x, x[::-1]), strict=True))
    for a, b in pairs:
        assert np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(np.signbit(a), np.signbit(b))
    lo, hi = iv._out(0.25, 0.5)
    assert (lo, hi) == tuple(float(v) for v in iv._out_numpy(0.25, 0.5))
    assert isinstance(lo, float)


def test_the_compiled_interval_product_and_sum_are_the_numpy_ones():
    """interval.product_out / sum_out (one compiled pass, where numba is) against their numpy
    references on intervals with zeros, NaN, infinities, subnormals and huge ends; read-only
    and strided arrays (which the kernels are not compiled for) give the same numbers."""
    from fjm_verify import interval as iv

    rng = np.random.default_rng(9)
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, np.finfo(float).max]
    ends = np.concatenate([rng.normal(size=400) * 10.0 ** rng.integers(-200, 200, 400),
                           special * 3])
    a, b = ends, rng.permutation(ends)
    alo, ahi = np.minimum(a, b), np.maximum(a, b)
    c = rng.permutation(ends)
    d = rng.permutation(ends)
    blo, bhi = np.minimum(c, d), np.maximum(c, d)
    frozen = np.broadcast_to(blo, blo.shape)
    with np.errstate(all="ignore"):
        cases = [(iv.product_out(alo, ahi, blo, bhi), iv.product_out_numpy(alo, ahi, blo, bhi)),
                 (iv.sum_out(alo, ahi, blo, bhi), iv.sum_out_numpy(alo, ahi, blo, bhi)),
                 (iv.product_out(alo, ahi, frozen, bhi),
                  iv.product_out_numpy(alo, ahi, blo, bhi)),
                 (iv.sum_out(alo[::2], ahi[::2], blo[::2], bhi[::2]),
                  iv.sum_out_numpy(alo[::2], ahi[::2], blo[::2], bhi[::2]))]
    for got, want in cases:
        for g, w in zip(got, want, strict=True):
            assert np.array_equal(g, w, equal_nan=True)
            # a zero bound may differ in sign only (min(-0, 0) is either): the same number
    lo, hi = iv.product_out(np.array([-2.0]), np.array([3.0]), np.array([-5.0]), np.array([1.0]))
    assert lo[0] < -15.0 and hi[0] > 10.0 and lo[0] > -15.0 * (1 + 1e-14)


def test_a_fractional_power_of_a_quantity_that_may_be_zero_is_enclosed() -> None:
    """x ** 0.5 on a box reaching x = 0 (a norm, an abs): 0.5 is an exact literal, so the
    power is defined there (it was undefined, and a rho written so could never be proven);
    an interval exponent (1/3, rounded) by the corners of the box. Each enclosure holds
    sampled values, and x ** 0.5 with x possibly negative stays undefined."""
    e = (np.array([-0.1, 0.0, 0.3]), np.array([0.1, 0.2, 2.0]))
    xs = np.linspace(e[0], e[1], 2001)
    for text, f in (("abs(e1)**0.5", lambda x: np.abs(x) ** 0.5),
                    ("(e1**2)**0.75", lambda x: (x * x) ** 0.75),
                    ("abs(e1)**(1/3)", lambda x: np.abs(x) ** (1 / 3)),
                    ("abs(e1)**0.1", lambda x: np.abs(x) ** 0.1)):
        lo, hi = interval.enclose(text, {"e1": e}, 3)
        assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)), text
        vals = f(xs)
        assert np.all(lo <= vals.min(axis=0)) and np.all(vals.max(axis=0) <= hi), text
        assert np.all(hi - vals.max(axis=0) <= 1e-9 * np.maximum(1.0, hi)), text   # tight
    lo, hi = interval.enclose("e1**0.5", {"e1": e}, 3)
    assert lo[0] == -math.inf and hi[0] == math.inf   # e1 < 0 possible: nothing claimed
    lo, hi = interval.enclose("abs(e1)**(-0.5)", {"e1": e}, 3)
    assert lo[0] == -math.inf and hi[0] == math.inf   # a pole at 0
    lo, hi = interval.enclose("0.1 + 0*e1", {"e1": e}, 3)
    assert np.all(lo < 0.1) and np.all(hi > 0.1)       # an inexact literal is widened


def test_a_constant_exponent_written_as_arithmetic_is_exact() -> None:
    """e1**(1+1) is the square e1**2 (a constant subexpression of exact literals is the exact
    float), so a negative base is defined; an inexact one (1/3, 0.1 + 0.2) stays an interval."""
    e = (np.array([-0.3, 0.0]), np.array([0.2, 0.5]))
    square = interval.enclose("e1**2", {"e1": e}, 2)
    for text in ("e1**(1+1)", "e1**(2*1)", "e1**(4/2)", "e1**(3-1)", "e1**(2**1)"):
        lo, hi = interval.enclose(text, {"e1": e}, 2)
        assert np.array_equal(lo, square[0]) and np.array_equal(hi, square[1]), text
    for text in ("e1**(1/3)", "e1**(0.1+0.2)"):
        lo, hi = interval.enclose(text, {"e1": e}, 2)
        assert lo[0] == -math.inf and hi[0] == math.inf, text   # e1 < 0: undefined
    lo, hi = interval.enclose("(0.1 + 0.2) + 0*e1", {"e1": e}, 2)
    assert np.all(lo < 0.1 + 0.2) and np.all(hi > 0.3)          # inexact: widened


_KINK_BOX = {"e1": (np.array([-3.0]), np.array([3.0])), "de1": (np.array([-3.0]), np.array([3.0])),
             "z1norm": (np.array([0.0]), np.array([3.0])), "c": 2.0}
_AWAY = "z1norm"


@pytest.mark.parametrize("text, where", [
    ("1 + abs(de1)", "abs(de1): a kink where de1 = 0"),
    ("max(e1, de1) + 2", "max(e1, de1): a kink where e1 = de1"),
    ("min(e1, 1)**1.5 + 5", "its second derivative is unbounded where min(e1, 1) = 0"),
    ("sqrt(e1**2 + de1**2)", "sqrt(e1**2 + de1**2): its slope is infinite"),
    ("abs(e1)**0.5", "abs(e1)**0.5: its slope is infinite where abs(e1) = 0"),
    ("abs(z1norm - 1)", "a kink where z1norm - 1 = 0"),
    ("(1 + e1)**c**0.5", "where 1 + e1 = 0"),
    # an infinite slope at z1 = 0 is not harmless: with rho1 = c0 + sqrt(||z1||), u1 ~
    # alpha1 rho1^2 holds alpha1 ||z1||^(1/2), whose second derivative is unbounded there
    ("1 + sqrt(z1norm)", "sqrt(z1norm): its slope is infinite where z1norm = 0"),
    ("exp(0.5*log(e1**2))", "log(e1**2): not finite where e1**2 <= 0"),
    ("1 + 1/z1norm", "1/z1norm: not finite where z1norm = 0"),
    ("2 + z1norm**(-0.5)", "not finite where z1norm = 0"),
    ("2 + tan(e1)", "tan(e1): not finite where cos(e1) = 0"),
    # a square smooths a kink only where the call is 0 at the switch (review)
    ("1 + max(1, de1)**2", "max(1, de1): a kink where 1 = de1"),
    # the harmless zero is z1norm's own, not a kink near it (review)
    ("1 + max(z1norm, 1e-9)", "a kink where z1norm = 1e-9"),
])
def test_non_smooth_finds_kinks_and_infinite_slopes(text: str, where: str) -> None:
    found = interval.non_smooth(text, _KINK_BOX, _AWAY)
    assert len(found) == 1 and where in found[0], found


@pytest.mark.parametrize("text", [
    "1 + z1norm + z1norm**2",          # a kink at z1 = 0 alone
    "abs(z1norm) + z1norm**1.5 + max(z1norm, 0)",   # at z1 = 0 alone
    "abs(de1)**(c + 1) + max(0, e1)**c",   # exponents of constants >= 2 (review)
    "1 / (1 + e1**2) + log(2 + de1**2) + tan(0.4 * e1)",   # no singularity in the box
    "sqrt(1 + e1**2 + de1**2)",        # argument >= 1
    "abs(de1)**2 + max(0, e1)**2",     # kinks smoothed by a square
    "abs(e1 + 4) + min(e1, 5) + max(de1, -3.5)",   # never switch in the box
    "e1**3 + de1**c + exp(e1) * tanh(de1)",
])
def test_non_smooth_passes_smooth_forms(text: str) -> None:
    assert interval.non_smooth(text, _KINK_BOX, _AWAY) == []


def test_non_smooth_agrees_with_the_sampled_second_difference() -> None:
    """Where non_smooth finds nothing, the second difference of the expression stays bounded
    on a fine grid; where it finds a kink, it grows like 1/h there."""
    grid = np.linspace(-3.0, 3.0, 6001)
    h = grid[1] - grid[0]
    for text, smooth in (("1 + abs(de1 - 0.3)", False), ("sqrt(de1**2 + 0.01)", True),
                         ("max(0, de1)**2", True), ("max(0.5, de1)", False)):
        assert (interval.non_smooth(text, _KINK_BOX, _AWAY) == []) is smooth
        f = expr.parse(text)({"de1": grid, "e1": 0.0, "z1norm": 1.0, "c": 2.0})
        second = np.abs(np.diff(np.asarray(f, dtype=float), 2)) / h**2
        # a kink's slope jump j shows as j / h = 1000 j; the smooth ones stay below 20
        assert bool(second.max() < 200) is smooth, (text, second.max())


def test_non_smooth_walks_long_expressions() -> None:
    """A long chain (450 terms inside a sqrt) is walked without recursion: a smooth one
    passes, and what cannot be enclosed is listed, never waived (review: RecursionError)."""
    body = "+".join(["0*e1"] * 450)
    assert interval.non_smooth(f"1.3 + 0.25*z1norm + sqrt(1 + {body})", _KINK_BOX,
                               _AWAY) == []
    kinks = interval.non_smooth("+".join(["abs(e1)"] * 450), _KINK_BOX, _AWAY)
    assert len(kinks) == 450
