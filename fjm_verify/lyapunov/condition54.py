"""Condition (54) in floating point: the best tau1, the margins, their round-off, the repair.

(54) asks lambda_min(Q1) - tau1 rho_k > 0 and lambda_min(Q2) - rho_k / tau1 > 0. The best
tau1 is in closed form (:func:`best_tau1`); the best gamma3 of (55) is lambda_min of
[[l1, -rho_k], [-rho_k, l2]], evaluated without cancellation. :func:`condition_54` gives both
margins with round-off bounds and decides each as holds, fails or undecided
(:func:`decide`), with a sentence a person can act on and, when (54) does not hold, what would
repair it (:class:`Repair`). A design within round-off of the boundary raises
:class:`Condition54Undecided` (exit 3) in the pipeline. The derivation is in
``docs/lyapunov.md``, section 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

from ..errors import UndecidedError
from .errors import LyapunovError
from .tolerances import EPS

#: lam_min(Q1), lam_min(Q2) and rho_k are results of floating-point computations, each known
#: at best to a few units in its last place; the round-off bounds of (54) charge this many
#: epsilons of every term that enters a difference, beyond the errors the caller states.
ROUNDOFF_ULPS = 4.0
#: Rounding of the closed form of lambda_min of a 2 x 2 matrix (:func:`_lam_min_2x2`), in
#: epsilons of the result (about five unit round-offs, with room to spare).
_LAM2_ULPS = 8.0
#: Absolute floor of every round-off bound: a few subnormal steps (gradual underflow).
_TINY = 8.0 * math.ulp(0.0)

Decision = Literal["holds", "fails", "undecided"]
"""A decision in floating point: holds, fails, or neither can be claimed."""


def decide(value: float, roundoff: float) -> Decision:
    """Whether ``value > 0`` can be claimed, given ``|value - exact| <= roundoff``.

    Parameters
    ----------
    value
        The computed margin.
    roundoff
        Bound on its error (>= 0).

    Returns
    -------
    str
        ``"holds"`` if ``value > roundoff``, ``"fails"`` if ``value < -roundoff`` (or
        ``value <= 0`` with a zero bound), otherwise ``"undecided"`` (also for NaN).
    """
    if value > roundoff:
        return "holds"
    if value < -roundoff or (roundoff == 0.0 and value <= 0.0):
        return "fails"
    return "undecided"


def _lam_min_2x2(a: float, b: float, c: float) -> float:
    """lambda_min([[a, -c], [-c, b]]) for c >= 0, without cancellation.

    ``mean - root`` (mean = (a + b)/2, root = hypot((a - b)/2, c)) cancels when a b is close
    to c^2 and a, b > 0. The same number as (a b - c^2) / (mean + root) does not: the
    numerator is evaluated exactly in rationals and rounded once, the denominator is a sum of
    positive terms. For mean <= 0, mean - root is a sum of two non-positive terms. Either way
    the result is within ``_LAM2_ULPS`` epsilons of its magnitude.
    """
    mean = (a + b) / 2.0
    root = math.hypot((a - b) / 2.0, c)
    if not (mean > 0 and math.isfinite(mean + root)):
        return mean - root
    num = Fraction(a) * Fraction(b) - Fraction(c) * Fraction(c)
    return float(num / Fraction(mean + root))


def _lam2_arith(value: float) -> float:
    return _LAM2_ULPS * EPS * abs(value) + _TINY


def _check_inputs(l1: float, l2: float, r: float) -> None:
    if not all(math.isfinite(x) for x in (l1, l2, r)):
        raise LyapunovError(
            f"condition (54): lam_min(Q1), lam_min(Q2), rho_k must be finite, got {l1}, {l2}, "
            f"{r}"
        )
    if r < 0:
        raise LyapunovError(f"rho_k must be >= 0, got {r}")


def best_tau1(lam_q1: float, lam_q2: float, rho_k: float) -> tuple[float, float]:
    """The tau1 > 0 that maximises gamma3 = min(lam_q1 - tau1 rho_k, lam_q2 - rho_k / tau1).

    The first term falls and the second rises with tau1, so the maximum of the minimum is
    where they are equal: rho_k tau^2 + (lam_q2 - lam_q1) tau - rho_k = 0. The optimal value
    equals lambda_min([[lam_q1, -rho_k], [-rho_k, lam_q2]]) (see docs/lyapunov.md), computed
    as (l1 l2 - rho_k^2) / (mean + root) with the numerator exact, so that it keeps its
    relative accuracy however close l1 l2 is to rho_k^2.

    Parameters
    ----------
    lam_q1, lam_q2
        lambda_min(Q1), lambda_min(Q2).
    rho_k
        Coupling bound (47) or its tight form (>= 0).

    Returns
    -------
    (tau1, gamma3)
        gamma3 may be <= 0: then no tau1 satisfies (54). With rho_k = 0 any tau1 is optimal
        and 1.0 is returned. tau1 is the optimum rounded to a float; gamma3 is the value at
        the exact optimum (both margins of (54) equal it there).
    """
    l1, l2, r = float(lam_q1), float(lam_q2), float(rho_k)
    _check_inputs(l1, l2, r)
    if r == 0.0:
        return 1.0, min(l1, l2)
    h = (l1 - l2) / 2.0
    root = math.hypot(h, r)
    # tau = (h + root) / r, written without cancellation for h < 0.
    tau = (h + root) / r if h >= 0 else r / (root - h)
    # a coupling far below the diagonal (rho_k subnormal against l1 - l2) puts the optimum
    # beyond the float range: 2^(+-1000) is as good to round-off (tau1 rho_k, rho_k / tau1
    # are then below 1e-7 of the margins) and keeps every product finite
    tau = min(max(tau, _TAU_MIN), _TAU_MAX) if math.isfinite(tau) else _TAU_MAX
    return tau, _lam_min_2x2(l1, l2, r)


#: The range of tau1 that best_tau1 returns (the optimum itself may lie beyond it).
_TAU_MIN, _TAU_MAX = 2.0 ** -1000, 2.0 ** 1000


def _gamma3_best_bound(l1: float, l2: float, r: float, e1: float, e2: float,
                       er: float) -> tuple[float, float]:
    """gamma3 at the best tau1 and a bound on its error.

    lambda_min([[l1, -r], [-r, l2]]) rises with l1 and l2 and falls with r >= 0 (Loewner
    order), so with the inputs known to within e1, e2, er the exact value lies between the
    closed form at (l1 - e1, l2 - e2, r + er) and at (l1 + e1, l2 + e2, r - er); each of the
    three evaluations adds its own rounding.
    """
    g = _lam_min_2x2(l1, l2, r)
    lo = _lam_min_2x2(l1 - e1, l2 - e2, r + er)
    hi = _lam_min_2x2(l1 + e1, l2 + e2, max(r - er, 0.0))
    bound = max(g - lo + _lam2_arith(lo), hi - g + _lam2_arith(hi), 0.0) + _lam2_arith(g)
    return g, bound * (1.0 + 16.0 * EPS)


def _apart(x: float, *others: float) -> str:
    """``x`` with the fewest significant digits (at least 6) that tell it apart from each of
    ``others`` it differs from, so that printed numbers never seem to contradict a claim."""
    for digits in range(6, 18):
        s = f"{x:.{digits}g}"
        if all(s != f"{o:.{digits}g}" for o in others if o != x):
            return s
    return repr(x)


@dataclass(frozen=True)
class Repair:
    """What would make (54) hold, each change taken alone (docs/lyapunov.md, section 3)."""

    rho_k_max: float
    """Largest rho_k for which some tau1 satisfies (54): sqrt(lam_min(Q1) lam_min(Q2))."""
    lam_min_Q2_needed: float
    """Smallest lam_min(Q2) that would do at the given Q1 (rho_k does not depend on Q2):
    rho_k^2 / lam_min(Q1)."""
    lam_min_Q1_needed: float
    """Smallest lam_min(Q1) that would do if rho_k stayed fixed: rho_k^2 / lam_min(Q2). Note
    rho_k grows with P1, i.e. with Q1: scaling Q1 up does not help, see Q1_scale_max."""
    Q2_scale_min: float
    """Scaling Q2 (hence P2) by any factor > this makes (54) feasible: rho_k^2/(l1 l2)."""
    Q1_scale_max: float
    """Scaling Q1 (hence P1 and rho_k) by any factor < this makes (54) feasible: l1 l2/rho_k^2.
    Either scaling changes the controller (mu1, mu2 contain P1, P2; pitfall 1)."""
    tau1_interval: tuple[float, float] | None
    """Open interval (rho_k / lam_min(Q2), lam_min(Q1) / rho_k) of admissible tau1, when it is
    not empty (i.e. when only the chosen tau1 is at fault)."""

    def describe(self) -> str:
        """One line for the certificate."""
        if self.tau1_interval is not None:
            lo, hi = self.tau1_interval
            return f"choose tau1 in ({lo:.6g}, {hi:.6g}), e.g. the optimal one"
        return (
            f"need rho_k < {self.rho_k_max:.6g}, or lam_min(Q2) > {self.lam_min_Q2_needed:.6g} "
            f"at this Q1 (scale Q2 by > {self.Q2_scale_min:.6g}), or scale Q1 by "
            f"< {self.Q1_scale_max:.6g} (rho_k scales with P1); each rescaling changes mu1/mu2"
            f" and so the boundary layers (pitfall 1): the synthesis does this under a budget"
        )


@dataclass(frozen=True)
class Condition54:
    """Condition (54): lam_min(Q1) - tau1 rho_k > 0 and lam_min(Q2) - rho_k / tau1 > 0.

    Every margin carries a round-off bound and is decided in three ways (:func:`decide`): a
    margin within its bound is ``undecided``, never ``holds``.
    """

    lam_min_Q1: float
    """lambda_min(Q1)."""
    lam_min_Q2: float
    """lambda_min(Q2)."""
    rho_k: float
    """The coupling bound rho_k >= ||P1 B1|| used."""
    tau1: float
    """The tau1 used (the optimal one unless given; then the optimum rounded to a float)."""
    tau1_rule: Literal["optimal", "given"]
    """Whether tau1 is the closed-form optimum or was given."""
    margin1: float
    """lam_min(Q1) - tau1 rho_k (at the exact optimum both margins equal gamma3_best)."""
    margin2: float
    """lam_min(Q2) - rho_k / tau1."""
    gamma3: float
    """min(margin1, margin2), eq. (55); > 0 iff (54) holds."""
    gamma3_best: float
    """The best gamma3 over all tau1 = lambda_min([[l1, -rho_k], [-rho_k, l2]])."""
    holds: bool
    """Whether (54) holds at tau1: ``status == "holds"``."""
    failed: tuple[str, ...]
    """Which inequalities fail beyond round-off, with the amount; empty when (54) holds."""
    explanation: str
    """A sentence a person can act on."""
    repair: Repair | None
    """What would repair it; None when (54) holds."""
    status: Decision
    """(54) at tau1: ``holds`` (both margins above their round-off bounds), ``fails`` (one
    below minus its bound, or no tau1 at all satisfies (54)) or ``undecided``."""
    status_best: Decision
    """Whether some tau1 satisfies (54): gamma3_best decided against its round-off bound."""
    margin1_roundoff: float
    """Bound on |margin1 - exact margin1|."""
    margin2_roundoff: float
    """Bound on |margin2 - exact margin2|."""
    gamma3_roundoff: float
    """Bound on |gamma3 - exact gamma3|."""
    gamma3_best_roundoff: float
    """Bound on |gamma3_best - exact gamma3_best|."""
    input_errors: tuple[float, float, float]
    """The errors of lam_min(Q1), lam_min(Q2), rho_k stated by the caller (eigvalsh, the
    Lyapunov residual, the norm), before the ``ROUNDOFF_ULPS`` of each."""
    undecided: tuple[str, ...]
    """Which inequalities are within their round-off bound, in words."""

    @property
    def roundoff(self) -> dict[str, float]:
        """The round-off bounds by name, for the certificate."""
        return {
            "margin1": self.margin1_roundoff,
            "margin2": self.margin2_roundoff,
            "gamma3": self.gamma3_roundoff,
            "gamma3_best": self.gamma3_best_roundoff,
        }


def _given_margins(l1: float, l2: float, r: float, tau: float, e1: float, e2: float,
                   er: float) -> tuple[float, float, float, float]:
    """Both margins of (54) at a given tau1, exactly rounded, and their bounds.

    Each margin is affine in the inputs, so its exact range is its value plus or minus
    e_i + (tau or 1/tau) er; the rational evaluation rounds once.
    """
    m1 = float(Fraction(l1) - Fraction(tau) * Fraction(r))
    m2 = float(Fraction(l2) - Fraction(r) / Fraction(tau))
    b1 = (e1 + tau * er + EPS * abs(m1)) * (1.0 + 8.0 * EPS) + _TINY
    b2 = (e2 + er / tau + EPS * abs(m2)) * (1.0 + 8.0 * EPS) + _TINY
    return m1, m2, b1, b2


def condition_54(
    lam_q1: float,
    lam_q2: float,
    rho_k: float,
    tau1: float | None = None,
    *,
    lam_err: tuple[float, float] = (0.0, 0.0),
    rho_err: float = 0.0,
) -> Condition54:
    """Check condition (54) at the given tau1, or at the optimal one (closed form).

    Each margin is computed in a form without cancellation (at the optimum both equal
    gamma3_best, evaluated by :func:`_lam_min_2x2`; at a given tau1 they are evaluated in
    rationals and rounded once) and carries a round-off bound: the stated input errors plus
    ``ROUNDOFF_ULPS`` epsilons of every term that enters the difference. A margin within its
    bound is undecided (docs/lyapunov.md, section 3).

    Parameters
    ----------
    lam_q1, lam_q2
        lambda_min(Q1), lambda_min(Q2).
    rho_k
        Coupling bound (47) or its tight form.
    tau1
        The Young-inequality weight of (46); None chooses the optimal one.
    lam_err
        Bounds on the errors of lam_q1, lam_q2 (e.g. :func:`lam_min_error`); 0 treats the
        floats as exact up to their last places.
    rho_err
        Bound on the error of rho_k (e.g. :func:`rho_k_error`).

    Returns
    -------
    Condition54
        Both margins with their round-off bounds, gamma3 at tau1 and at the best tau1, the
        status ('holds', 'fails', 'undecided'), the explanation and a repair (None when none
        is needed or found).
    """
    l1, l2, r = float(lam_q1), float(lam_q2), float(rho_k)
    errs = (float(lam_err[0]), float(lam_err[1]), float(rho_err))
    if not all(e >= 0 and math.isfinite(e) for e in errs):
        raise LyapunovError(f"condition (54): input errors must be finite and >= 0, got {errs}")
    tau_opt, _ = best_tau1(l1, l2, r)
    u = ROUNDOFF_ULPS * EPS
    e1, e2, er = errs[0] + u * abs(l1), errs[1] + u * abs(l2), errs[2] + u * r
    g_best, b_best = _gamma3_best_bound(l1, l2, r, e1, e2, er)
    status_best = decide(g_best, b_best)
    if tau1 is None:
        tau, rule = tau_opt, "optimal"
        if r > 0:
            # At the exact optimum both margins equal gamma3_best; tau is its rounding.
            m1 = m2 = g_best
            b1 = b2 = b_best
        else:
            m1, m2, b1, b2 = _given_margins(l1, l2, r, tau, e1, e2, er)
    else:
        if not (tau1 > 0 and math.isfinite(tau1)):
            raise LyapunovError(f"tau1 must be > 0, got {tau1}")
        tau, rule = float(tau1), "given"
        m1, m2, b1, b2 = _given_margins(l1, l2, r, tau, e1, e2, er)
    g3 = min(m1, m2)
    lo, hi = min(m1 - b1, m2 - b2), min(m1 + b1, m2 + b2)
    b3 = max(g3 - lo, hi - g3)
    d1, d2 = decide(m1, b1), decide(m2, b2)
    if d1 == d2 == "holds":
        status: Decision = "holds"
    elif "fails" in (d1, d2) or status_best == "fails":
        # gamma3_best is the maximum over tau1: if it fails, every tau1 fails.
        status = "fails"
    else:
        status = "undecided"
    if rule == "optimal" and r == 0.0:
        # Any tau1 is optimal: the best gamma3 is min(l1, l2), decided as the margins are.
        g_best, b_best, status_best = g3, b3, status

    terms = (
        ("lam_min(Q1) - tau1 rho_k", f"{l1:.6g} - {tau:.6g}*{r:.6g}", m1, b1, d1),
        ("lam_min(Q2) - rho_k/tau1", f"{l2:.6g} - {r:.6g}/{tau:.6g}", m2, b2, d2),
    )
    failed = tuple(
        f"{name} = {expr} = {m:.6g} <= 0 (short by {-m:.6g}, round-off bound {b:.2g})"
        for name, expr, m, b, d in terms if d == "fails"
    )
    undecided = tuple(
        f"{name} = {expr} = {m:.6g} is within its round-off bound {b:.2g}"
        for name, expr, m, b, d in terms if d == "undecided"
    )
    repair: Repair | None = None
    if status != "holds":
        inf = math.inf
        interval = (r / l2, l1 / r) if status_best == "holds" and r > 0 else None
        repair = Repair(
            rho_k_max=math.sqrt(max(l1, 0.0) * max(l2, 0.0)),
            lam_min_Q2_needed=r * r / l1 if l1 > 0 else inf,
            lam_min_Q1_needed=r * r / l2 if l2 > 0 else inf,
            Q2_scale_min=r * r / (l1 * l2) if l1 > 0 and l2 > 0 else inf,
            Q1_scale_max=l1 * l2 / (r * r) if r * r > 0 else inf,   # r*r may underflow
            tau1_interval=interval,
        )
    explanation = _explain54(
        l1, l2, r, tau, rule, tau_opt, g3, b3, g_best, b_best, status, status_best,
        failed, undecided, repair,
    )
    if rule == "optimal" and status == "holds" and r > 0:
        f1, f2, c1, c2 = _given_margins(l1, l2, r, tau, e1, e2, er)
        if not decide(f1, c1) == decide(f2, c2) == "holds":
            explanation += (
                f"; at its float rounding tau1 = {tau!r} a margin is within its round-off "
                f"bound (the optimum lies within round-off of an end of the interval "
                f"({r / l2:.6g}, {l1 / r:.6g}) of tau1 for which (54) holds), so (54) is "
                "claimed at the exact optimum"
            )
    return Condition54(
        lam_min_Q1=l1,
        lam_min_Q2=l2,
        rho_k=r,
        tau1=tau,
        tau1_rule=rule,  # type: ignore[arg-type]
        margin1=m1,
        margin2=m2,
        gamma3=g3,
        gamma3_best=g_best,
        holds=status == "holds",
        failed=failed,
        explanation=explanation,
        repair=repair,
        status=status,
        status_best=status_best,
        margin1_roundoff=b1,
        margin2_roundoff=b2,
        gamma3_roundoff=b3,
        gamma3_best_roundoff=b_best,
        input_errors=errs,
        undecided=undecided,
    )


def _explain54(
    l1: float, l2: float, r: float, tau: float, rule: str, tau_opt: float, g3: float,
    b3: float, g_best: float, b_best: float, status: Decision, status_best: Decision,
    failed: tuple[str, ...], undecided: tuple[str, ...], repair: Repair | None,
) -> str:
    """The one sentence of :class:`Condition54`; every claim in it agrees with its status."""
    if status == "holds":
        return (f"(54) holds with tau1 = {tau:.6g} ({rule}): gamma3 = {g3:.6g} "
                f"(round-off bound {b3:.2g})")
    assert repair is not None
    best = (f"the best tau1 = {tau_opt:.6g} gives gamma3 = {g_best:.6g} "
            + (f"(round-off bound {b_best:.2g})" if status_best != "undecided"
               else f"within its round-off bound {b_best:.2g}"))
    if status_best == "fails":
        if not (l1 > 0 and l2 > 0):
            need = (f"it needs lam_min(Q1) > 0 and lam_min(Q2) > 0, got {l1:.6g} and "
                    f"{l2:.6g}")
        else:
            p, s = l1 * l2, r * r
            need = (f"it needs lam_min(Q1) lam_min(Q2) > rho_k^2, but {l1:.6g} * {l2:.6g} = "
                    f"{_apart(p, s)} <= {r:.6g}^2 = {_apart(s, p)}")
        return (f"no tau1 > 0 satisfies (54): {need} ({best}); at tau1 = {tau:.6g}: "
                + "; ".join(failed + undecided) + "; " + repair.describe())
    if rule == "optimal":
        # status_best is "undecided" here (status == status_best for the optimal rule).
        return (
            f"(54) is undecided in floating point: at the optimal tau1 = {tau:.6g} both "
            f"margins equal gamma3 = lambda_min([[l1, -rho_k], [-rho_k, l2]]) = {g_best:.6g}, "
            f"which is within its round-off bound {b_best:.2g} (lam_min(Q1) = {l1:.6g}, "
            f"lam_min(Q2) = {l2:.6g}, rho_k = {r:.6g}), so (54) can be claimed neither to "
            f"hold nor to fail: the design sits on the boundary lam_min(Q1) lam_min(Q2) = "
            f"rho_k^2 to within round-off; move it clear of it: " + repair.describe()
        )
    items = "; ".join(failed + undecided)
    verb = "fails" if status == "fails" else "is undecided"
    head = f"(54) {verb} at the given tau1 = "
    if status_best == "holds":
        lo, hi = r / l2, l1 / r
        where = ("outside" if status == "fails" else
                 "to within round-off at an end of")
        return (
            f"{head}{_apart(tau, lo, hi)}: {items}; the given tau1 is {where} the interval "
            f"({_apart(lo, tau)}, {_apart(hi, tau)}) of tau1 for which (54) holds (away from "
            f"its ends by more than round-off): {best}"
        )
    return (f"{head}{tau:.6g}: {items}; whether any tau1 satisfies (54) is undecided in "
            f"floating point: {best}")


class Condition54Undecided(UndecidedError):
    """Condition (54) is within its round-off bound: it neither holds nor fails (exit 3).

    Parameters
    ----------
    condition
        The undecided condition; its explanation is the message.
    what
        Whose condition it is, for the message.
    """

    def __init__(self, condition: Condition54,
                 what: str = "the controller as specified") -> None:
        self.condition = condition
        super().__init__(f"condition (54) for {what}: {condition.explanation}")
