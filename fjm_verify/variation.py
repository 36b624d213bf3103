"""Time variations of uncertain parameters: checked against their range and rate bound.

A spec's ``variation`` (an expression in ``t``) is what the simulation plays back as the true
parameter. It must stay within [min, max] and change no faster than ``rate`` over the whole
horizon (docs/limits.md):

- its values at dense, jittered instants (:func:`instants`) against [min, max];
- its slope twice, both lower estimates of the largest |dσ/dt|: the difference quotient
  between neighbouring instants, and the exact derivative at every instant
  (:func:`fjm_verify.expr.slope`), which a fast oscillation cannot alias away;
- between the instants, an interval search for poles, excursions and jumps (:func:`_hunt`);
- then a branch and bound that min <= σ(t) <= max on the whole horizon (:func:`prove_range`),
  with interval enclosures of σ on boxes of t: an excursion narrower than any sample (a
  spike of 1e-10 s) is refuted at a point; where the budget does not decide (fast
  oscillations summed over a long horizon), the sampled check and the search stand;
- then a proof that |dσ/dt| <= rate on the whole horizon (:func:`prove_rate`): branch and
  bound with interval enclosures of the symbolic derivative (:func:`fjm_verify.expr.derivative`)
  on boxes of t. A declared rate below the proven one is refuted with both numbers; one that
  cannot be proven within the budget is refused too, since the certificate rests on it.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping

import numpy as np

from . import expr, interval, limits

#: Budget of the interval search for what hides between the instants.
HUNT_BOXES = 200_000

#: Budget of the proof of the rate bound (boxes of t).
RATE_BOXES = 400_000

#: Budget of the proof of the range (boxes of t).
RANGE_BOXES = 400_000

#: Relative tolerance of the rate bound, the same as the sampled check's: the proof shows
#: |dσ/dt| <= rate (1 + RATE_TOLERANCE).
RATE_TOLERANCE = 1e-3


def instants(horizon: float) -> np.ndarray:
    """Instants at which a time variation is checked on [0, horizon] (both ends included).

    At least :data:`~fjm_verify.limits.VARIATION_MIN_POINTS`, and
    :data:`~fjm_verify.limits.VARIATION_DENSITY` per second over the whole horizon. The
    interior instants are jittered (a fixed seed) by up to a third of the spacing, so that a
    variation whose period divides the spacing cannot hide its range or its slope.
    """
    horizon = max(float(horizon), 1e-9)
    count = int(min(limits.VARIATION_MAX_POINTS,
                    max(limits.VARIATION_MIN_POINTS,
                        math.ceil(limits.VARIATION_DENSITY * horizon) + 1)))
    t = np.linspace(0.0, horizon, count)
    step = horizon / (count - 1)
    jitter = np.random.default_rng(20261215).random(count - 2) - 0.5
    t[1:-1] += jitter * (2.0 / 3.0) * step
    return t


def check(text: str, consts: Mapping[str, float], horizon: float, low: float, high: float,
          rate: float | None, label: str) -> list[str]:
    """Problems of variation ``text`` on [0, horizon] (empty when none is found).

    Parameters
    ----------
    text
        The expression in ``t`` (already parsed once by the spec's whitelist).
    consts
        The spec's constants.
    horizon
        The simulated horizon [s].
    low, high, rate
        The parameter's [min, max] and rate bound (None: no rate check).
    label
        How to name the variation in messages.

    Returns
    -------
    list of str
        One line per problem: not finite, outside [min, max], faster than the rate (sampled,
        found between the instants, or by the proof), or a rate the proof could not establish.
    """
    e = expr.parse(text)
    if rate is not None and any(isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                                and node.func.id == "sign"
                                for node in ast.walk(ast.parse(text.strip(), mode="eval"))):
        return [f"{label} uses sign(), which jumps: a time-varying parameter with a rate "
                "bound must vary continuously (write the step as a steep tanh, whose slope "
                "the rate then bounds)"]

    def at(times: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(e({"t": times, **consts}), dtype=float), times.shape)

    t = instants(horizon)
    values = at(t)
    if not np.all(np.isfinite(values)):
        bad = float(t[int(np.flatnonzero(~np.isfinite(values))[0])])
        return [f"{label} is not finite on [0, {horizon:g}] s (at t = {bad:.6g} s)"]
    out = []
    tol = 1e-9 * max(1.0, abs(high), abs(low))
    if values.min() < low - tol or values.max() > high + tol:
        out.append(
            f"{label} takes values in [{values.min():.6g}, {values.max():.6g}] on "
            f"[0, {horizon:g}] s, outside [min, max] = [{low:g}, {high:g}]"
        )
    if rate is not None:
        with np.errstate(all="ignore"):
            quotient = np.abs(np.diff(values) / np.diff(t))
            exact = np.abs(np.broadcast_to(expr.slope(text, "t", {"t": t, **consts}),
                                           t.shape))
        slopes = np.concatenate([quotient, np.where(np.isfinite(exact), exact, np.inf)])
        k = int(np.argmax(slopes))
        slope = float(slopes[k])
        if slope > rate * (1 + 1e-3) + tol:
            where = float(t[k] if k < quotient.size else t[k - quotient.size])
            out.append(f"{label} changes at {slope:.6g} per second or faster (the fastest "
                       f"change sampled, near t = {where:.6g} s), faster than rate {rate:g}")
    if not out:
        hidden = _hunt(text, consts, t, low, high, rate, tol)
        if hidden:
            out.append(f"{label} {hidden}")
    if not out:
        problem = prove_range(text, consts, horizon, low, high, tol)
        if problem:
            out.append(f"{label} {problem}")
    if not out and rate is not None:
        problem = prove_rate(text, consts, horizon, rate, tol)
        if problem:
            out.append(f"{label} {problem}")
    return out


def _on_horizon(enclosure: Callable[[np.ndarray, np.ndarray], interval.Interval],
                value: Callable[[np.ndarray], np.ndarray], horizon: float, boxes: int
                ) -> interval.Proof:
    """Branch and bound of f >= 0 on boxes of t covering [0, horizon] (every box is in the
    set), at most ``boxes`` boxes."""
    def everywhere(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return np.ones(lo.shape[0], dtype=bool)

    return interval.branch_and_bound_lower(
        enclosure, value, np.array([0.0]), np.array([float(horizon)]), everywhere,
        lambda x: np.ones(x.shape[0], dtype=bool), max_boxes=boxes, max_active=65536)


def prove_range(text: str, consts: Mapping[str, float], horizon: float, low: float,
                high: float, tol: float = 0.0) -> str | None:
    """Prove low - tol <= σ(t) <= high + tol on [0, horizon], or say why not.

    Branch and bound (:func:`fjm_verify.interval.branch_and_bound_lower`) on
    min(σ − low, high − σ) + tol with interval enclosures of σ on boxes of t; every box's
    centre is evaluated, so an excursion is refuted at a point once a box is as narrow as it.
    A variation that touches a bound (``1 + 0.2*sin(t)`` with max 1.2) is proven, the
    enclosures shrinking onto it within ``tol``.

    Parameters
    ----------
    text
        The expression in ``t``.
    consts
        The spec's constants.
    horizon
        The simulated horizon [s].
    low, high
        The parameter's [min, max].
    tol
        Absolute slack on both bounds.

    Returns
    -------
    str or None
        The problem, to follow the variation's label in a message (a point outside
        [min, max], with its value), or None: proven, or undecided within the budget, where
        the sampled check and the interval search of :func:`check` stand.
    """
    e = expr.parse(text)
    lo_limit, hi_limit = low - tol, high + tol

    def enclosure(lo: np.ndarray, hi: np.ndarray) -> interval.Interval:
        a, b = interval.enclose(text, {"t": (lo[:, 0], hi[:, 0]), **consts}, lo.shape[0])
        return np.minimum(a - lo_limit, hi_limit - b), np.minimum(b - lo_limit, hi_limit - a)

    def sigma(x: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(e({"t": x[:, 0], **consts}), dtype=float),
                                   x.shape[:1])

    def value(x: np.ndarray) -> np.ndarray:
        v = sigma(x)
        return np.minimum(v - lo_limit, hi_limit - v)

    proof = _on_horizon(enclosure, value, horizon, RANGE_BOXES)
    if proof.status == "proven":
        return None
    if proof.status == "refuted":
        assert proof.witness is not None
        at = float(sigma(proof.witness[None, :])[0])
        return (f"leaves [min, max] = [{low:g}, {high:g}] at t = "
                f"{float(proof.witness[0]):.12g} s (it is {at:.6g} there)")
    # undecided within the budget: the enclosures of a sum or product of fast oscillations
    # over a long horizon stay loose on every box (1 + 0.1 sin(50t) + 0.1 cos(50t) over
    # 1e4 s); the sampled check and the interval search above stand, as they did before
    return None


def prove_rate(text: str, consts: Mapping[str, float], horizon: float, rate: float,
               tol: float = 0.0) -> str | None:
    """Prove |dσ/dt| <= rate (1 + RATE_TOLERANCE) + tol on [0, horizon], or say why not.

    The derivative is the symbolic one of the whitelisted tree; its interval enclosure on a
    box of t bounds |dσ/dt| there (:func:`fjm_verify.interval.branch_and_bound_lower` on
    rate' - |dσ/dt|). Returns None when proven, else the problem: a point where the slope
    exceeds the rate (both numbers), or the budget that ran out.

    Parameters
    ----------
    text
        The expression in ``t``.
    consts
        The spec's constants.
    horizon
        The simulated horizon [s].
    rate
        The rate bound [parameter unit per s].
    tol
        Absolute slack added to the limit.

    Returns
    -------
    str or None
        None when proven (or the variation is constant), else the problem, to follow the
        variation's label in a message.
    """
    d = expr.derivative(text, "t")
    if d is None:
        return None
    limit = rate * (1.0 + RATE_TOLERANCE) + tol
    slope_at = expr.parse(d)

    def enclosure(lo: np.ndarray, hi: np.ndarray) -> interval.Interval:
        a, b = interval.enclose(d, {"t": (lo[:, 0], hi[:, 0]), **consts}, lo.shape[0])
        big = np.maximum(np.abs(a), np.abs(b))
        small = np.where((a <= 0) & (b >= 0), 0.0, np.minimum(np.abs(a), np.abs(b)))
        return limit - big, limit - small

    def value(x: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            v = np.broadcast_to(np.asarray(slope_at({"t": x[:, 0], **consts}), dtype=float),
                                x.shape[:1])
        return limit - np.abs(v)

    proof = _on_horizon(enclosure, value, horizon, RATE_BOXES)
    if proof.status == "proven":
        return None
    if proof.status == "refuted":
        assert proof.witness is not None
        found = limit - proof.value
        return (f"changes at {found:.6g} per second at t = {float(proof.witness[0]):.9g} s "
                f"(proven from its derivative), faster than rate {rate:g}")
    return (f"has a rate bound {rate:g} that could not be proven on [0, {horizon:g}] s within "
            f"{RATE_BOXES} interval boxes of t (the derivative {d[:60]}"
            f"{'...' if len(d) > 60 else ''} is too fast or too entangled there): state a "
            "slightly larger rate, a simpler variation, or a shorter verification.horizon")


def _hunt(text: str, consts: Mapping[str, float], t: np.ndarray, low: float, high: float,
          rate: float | None, tol: float) -> str | None:
    """Look between the instants for a jump, a pole or an excursion that sampling missed.

    Interval enclosures (:mod:`fjm_verify.interval`) on the intervals between neighbouring
    instants; one whose enclosure leaves [min, max], or is wider than ``rate`` times its
    length, is bisected, down to 1e-9 of the horizon, where its end values are compared:
    a difference quotient above the rate, a value outside [min, max] or not finite is a real
    violation (the mean value theorem). Nothing is claimed when the search ends undecided
    (the dependency problem of intervals, or the budget): the sampled check stands.
    """
    a, b = t[:-1].copy(), t[1:].copy()
    floor = 1e-9 * max(1.0, float(t[-1]))
    evaluated = 0
    expression = expr.parse(text)

    def at(times: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(expression({"t": times, **consts}), dtype=float),
                               times.shape)

    while a.size and evaluated < HUNT_BOXES:
        lo, hi = interval.enclose(text, {"t": (a, b), **consts}, a.size)
        evaluated += a.size
        ok = (lo >= low - tol) & (hi <= high + tol)
        if rate is not None:
            ok &= (hi - lo) <= rate * (b - a) * (1 + 1e-3) + tol
        a, b = a[~ok], b[~ok]
        small = (b - a) <= floor
        if np.any(small):
            fa, fb = at(a[small]), at(b[small])
            with np.errstate(all="ignore"):
                slope = np.abs(fb - fa) / (b[small] - a[small])
            where = a[small]
            for f in (fa, fb):
                bad = ~np.isfinite(f)
                if np.any(bad):
                    return f"is not finite near t = {float(where[bad][0]):.9g} s"
                bad = (f < low - tol) | (f > high + tol)
                if np.any(bad):
                    return (f"leaves [min, max] = [{low:g}, {high:g}] near t = "
                            f"{float(where[bad][0]):.9g} s (it is {float(f[bad][0]):.6g} there)")
            if rate is not None:
                bad = slope > rate * (1 + 1e-3) + tol
                if np.any(bad):
                    return (f"changes at {float(slope[bad][0]):.6g} per second near t = "
                            f"{float(where[bad][0]):.9g} s (a jump between the checked "
                            f"instants), faster than rate {rate:g}")
            a, b = a[~small], b[~small]
        mid = 0.5 * (a + b)
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
    return None
