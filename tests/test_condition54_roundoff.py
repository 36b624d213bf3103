"""Condition (54) in floating point: stable margins, round-off bounds, "undecided".

The exact reference throughout is rational arithmetic on the float inputs (``Fraction``), and,
for the square root in gamma3 at the best tau1, ``decimal`` at 80 digits.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import example, given, settings
from hypothesis import strategies as st

import fjm_verify.lyapunov as lyap
from fjm_verify.cli import main
from fjm_verify.errors import EXIT_INCOMPLETE, UndecidedError
from fjm_verify.lyapunov import (
    BoundaryLayers,
    CouplingBound,
    Gains,
    analyse,
    best_tau1,
    condition_54,
    decide,
    recheck,
)

SEED_GAINS = Gains((1.0, 1.0), (2.0, 2.0), (1.0, 1.0), (2.0, 2.0))
SEED_LAYERS = BoundaryLayers(eps1=150.0, eps2=150.0, lambda_E2=1.0)
HARD = CouplingBound("tight", beta=1.79)


# --------------------------------------------------------------------------------------------
# Exact references
# --------------------------------------------------------------------------------------------


def exact_margins(l1: float, l2: float, r: float, tau: float) -> tuple[Fraction, Fraction]:
    """Both left-hand sides of (54) at tau, exactly, for the float inputs."""
    F = Fraction
    return F(l1) - F(tau) * F(r), F(l2) - F(r) / F(tau)


def exactly_feasible(l1: float, l2: float, r: float) -> bool:
    """Some tau1 > 0 satisfies (54) iff l1 > 0, l2 > 0 and l1 l2 > r^2 (docs/lyapunov.md)."""
    F = Fraction
    return l1 > 0 and l2 > 0 and F(l1) * F(l2) > F(r) * F(r)


def exact_gamma3_best(l1: float, l2: float, r: float) -> Decimal:
    """lambda_min([[l1, -r], [-r, l2]]) = mean - sqrt(h^2 + r^2), at 80 digits."""
    with localcontext() as ctx:
        ctx.prec = 80
        a, b, c = Decimal(l1), Decimal(l2), Decimal(r)
        mean, h = (a + b) / 2, (a - b) / 2
        root = (h * h + c * c).sqrt()
        return +(mean - root)


def claims_to_hold(c: lyap.Condition54) -> bool:
    """Whether the sentence claims that (54) holds, at tau1 or on an interval of tau1."""
    return c.explanation.startswith("(54) holds") or "for which (54) holds" in c.explanation


# --------------------------------------------------------------------------------------------
# The cases of the issue
# --------------------------------------------------------------------------------------------


def test_ratio_1e16_with_a_round_off_margin_is_undecided_never_holds():
    """lam_min(Q2)/lam_min(Q1) = 1e16 and rho_k = sqrt(l1 l2) rounded: the exact gamma3 is
    about 1e-24, far below what the inputs determine (the naive mean - root is 0 or worse)."""
    l1, l2 = 1e-8, 1e8
    for r in (math.sqrt(l1 * l2), math.nextafter(1.0, 0.0), math.nextafter(1.0, 2.0)):
        exact = exact_gamma3_best(l1, l2, r)
        assert abs(exact) < Decimal("1e-23")  # the true margin: ~1e-16 of l1, ~1e-32 of l2
        c = condition_54(l1, l2, r)
        assert c.status == "undecided" and c.status_best == "undecided" and not c.holds
        assert abs(c.gamma3_best) <= c.gamma3_best_roundoff
        # the number is still the right one (cancellation-free), the bound says it is noise
        assert abs(Decimal(c.gamma3_best) - exact) <= Decimal(c.gamma3_best_roundoff)
        assert c.margin1 == c.margin2 == c.gamma3_best and c.failed == ()
        assert len(c.undecided) == 2 and "undecided" in c.explanation
        assert not claims_to_hold(c) and "no tau1 > 0 satisfies" not in c.explanation
        assert c.repair is not None
        # ... and at the rounded optimal tau1 given back, the same: undecided, not "fails at
        # the given tau1 ... holds for tau1 in (...)".
        tau, _ = best_tau1(l1, l2, r)
        g = condition_54(l1, l2, r, tau1=tau)
        assert g.status == "undecided" and not g.holds
        assert "fails" not in g.explanation and not claims_to_hold(g)


def test_ratio_1e16_with_a_clear_margin_holds_at_the_optimum_not_at_its_rounding():
    """rho_k = 0.5: gamma3 = 7.5e-9 exactly up to rounding, and it holds with a round-off
    bound of 1e-22. At the float tau1 itself, rho_k/tau1 ~ 1e8 cancels against l2 = 1e8 to
    within 2e-7: the given-tau1 margin is undecided, and the message says that the optimum
    holds."""
    l1, l2, r = 1e-8, 1e8, 0.5
    c = condition_54(l1, l2, r)
    assert c.status == "holds" and c.holds
    assert c.gamma3_best == pytest.approx(0.75e-8, rel=1e-12)
    assert c.gamma3_best_roundoff < 1e-21
    assert "so (54) is claimed at the exact optimum" in c.explanation
    assert "claimed at the exact optimum" not in condition_54(2.0, 1.0, 0.5).explanation
    tau = c.tau1
    g = condition_54(l1, l2, r, tau1=tau)
    assert g.status == "undecided" and g.status_best == "holds"
    assert g.margin2_roundoff > 1e-8 > g.margin1_roundoff  # the 1e8 terms, the 1e-8 terms
    assert "undecided at the given tau1" in g.explanation and "gives gamma3 = 7.5e-09" in \
        g.explanation
    assert "fails" not in g.explanation


def test_given_tau1_at_the_end_of_the_interval_is_undecided_and_the_message_agrees():
    # tau1 = l1/rho_k rounded: lam_min(Q1) - tau1 rho_k rounds to 0 (exactly -7.4e-18).
    l1, l2, r = 1.0, 2.0, 0.3
    tau = l1 / r
    m1, _ = exact_margins(l1, l2, r, tau)
    assert m1 != 0 and abs(m1) < 1e-16
    c = condition_54(l1, l2, r, tau1=tau)
    assert c.status == "undecided" and c.status_best == "holds" and not c.holds
    assert c.failed == () and len(c.undecided) == 1
    assert "(54) is undecided at the given tau1" in c.explanation
    assert "fails" not in c.explanation and "short by" not in c.explanation
    assert "at an end of the interval" in c.explanation
    assert c.repair is not None and c.repair.tau1_interval is not None


def test_well_conditioned_design_holds_with_a_clear_margin():
    c = condition_54(2.0, 1.0, 0.5)
    assert c.status == c.status_best == "holds" and c.holds
    assert c.gamma3 == pytest.approx(1.5 - math.sqrt(0.5), rel=1e-15)
    assert 0 < c.gamma3_roundoff < 1e-13 and c.gamma3 > 1e12 * c.gamma3_roundoff
    assert c.failed == () and c.undecided == () and c.repair is None
    assert c.explanation.startswith("(54) holds with tau1 = ")
    given_ok = condition_54(2.0, 1.0, 0.5, tau1=1.0)  # margins 1.5 and 0.5
    assert given_ok.status == "holds"
    assert (given_ok.margin1, given_ok.margin2) == (1.5, 0.5)
    assert 0 < given_ok.margin1_roundoff < 1e-14 and 0 < given_ok.margin2_roundoff < 1e-14


def test_clear_failures_fail_and_say_so_consistently():
    none = condition_54(1.0, 1.0, 1.5)
    assert none.status == none.status_best == "fails" and not none.holds
    assert len(none.failed) == 2 and "no tau1 > 0 satisfies (54)" in none.explanation
    assert none.gamma3_best == pytest.approx(-0.5, rel=1e-15)
    bad_tau = condition_54(2.0, 1.0, 0.5, tau1=0.1)
    assert bad_tau.status == "fails" and bad_tau.status_best == "holds"
    assert "fails at the given tau1 = 0.1" in bad_tau.explanation
    assert "outside the interval (0.5, 4)" in bad_tau.explanation
    assert "gives gamma3 = 0.792893" in bad_tau.explanation


def test_a_given_tau1_fails_whenever_no_tau1_can_hold():
    """If gamma3 at the best tau1 fails beyond round-off, every tau1 fails, even one whose
    own margins are within their (larger) bounds."""
    l1, l2 = 1e-8, 1e8
    r = 1.0 + 1e-6  # l1 l2 < r^2 by 2e-6: clear
    tau = l1 / r
    c = condition_54(l1, l2, r, tau1=tau)
    assert c.status_best == "fails" and c.status == "fails"
    assert "no tau1 > 0 satisfies (54)" in c.explanation


def test_printed_numbers_tell_tau1_apart_from_the_ends_of_the_interval():
    # tau1 outside (rho/l2, l1/rho) by 1e-9 relative: six digits would print it as the end.
    l1, l2, r = 1.0, 2.0, 0.3
    tau = (l1 / r) * (1 + 1e-9)
    c = condition_54(l1, l2, r, tau1=tau)
    assert c.status == "fails"
    head = c.explanation.split(":", 1)[0]
    printed_tau = head.rsplit("= ", 1)[1]
    printed_hi = c.explanation.split("interval (", 1)[1].split(")", 1)[0].split(", ")[1]
    assert printed_tau != printed_hi and float(printed_tau) > float(printed_hi)


def test_decide_is_three_way():
    assert decide(1.0, 0.5) == "holds"
    assert decide(-1.0, 0.5) == "fails"
    assert decide(0.4, 0.5) == decide(-0.5, 0.5) == decide(math.nan, 0.1) == "undecided"
    assert decide(0.0, 0.0) == "fails"  # 0 > 0 is false exactly


def test_input_errors_widen_the_bound():
    clean = condition_54(1.0, 1.0, 0.999999)
    assert clean.status == "holds"  # gamma3 = 1e-6 against ~1e-15
    noisy = condition_54(1.0, 1.0, 0.999999, lam_err=(1e-5, 1e-5))
    assert noisy.status == "undecided" and noisy.gamma3_best_roundoff > 1e-5
    assert noisy.input_errors == (1e-5, 1e-5, 0.0)
    with pytest.raises(lyap.LyapunovError):
        condition_54(1.0, 1.0, 0.5, lam_err=(-1.0, 0.0))


# --------------------------------------------------------------------------------------------
# Property: "holds" and "fails" are true in exact arithmetic
# --------------------------------------------------------------------------------------------

POS = st.floats(1e-12, 1e12)


@st.composite
def inputs(draw: st.DrawFn) -> tuple[float, float, float, float | None]:
    """(l1, l2, rho_k, tau1 or None), biased towards the boundary of (54)."""
    l1, l2 = draw(POS), draw(POS)
    if draw(st.booleans()):
        r = math.sqrt(l1 * l2)  # on the boundary, then a few ulps either way
        for _ in range(draw(st.integers(0, 4))):
            r = math.nextafter(r, draw(st.sampled_from([0.0, math.inf])))
    else:
        r = draw(st.floats(0.0, 1e12))
    kind = draw(st.sampled_from(["optimal", "free", "end1", "end2", "rounded-opt"]))
    if kind == "optimal":
        tau = None
    elif kind == "free":
        tau = draw(POS)
    else:
        if r == 0:
            tau = 1.0
        else:
            tau = {"end1": l1 / r, "end2": r / l2, "rounded-opt": best_tau1(l1, l2, r)[0]}[kind]
        for _ in range(draw(st.integers(0, 3))):
            tau = math.nextafter(tau, draw(st.sampled_from([0.0, math.inf])))
        if not (tau > 0 and math.isfinite(tau)):
            tau = 1.0
    return l1, l2, r, tau


@settings(max_examples=600, derandomize=True, deadline=None)
@given(inputs())
@example(case=(2.0, 1.0, 2.225073858507203e-309, None))   # the optimal tau1 overflowed
@example(case=(1.0, 2.0, 5e-324, None))                   # ... and underflowed
def test_holds_and_fails_are_true_in_exact_arithmetic(case):
    l1, l2, r, tau = case
    c = condition_54(l1, l2, r, tau)
    feasible = exactly_feasible(l1, l2, r)
    # gamma3 at the best tau1: decided only when the exact value has that sign, and the
    # number itself is within its bound of the exact value.
    if c.status_best == "holds":
        assert feasible, case
    if c.status_best == "fails":
        assert not feasible, case
    exact_best = exact_gamma3_best(l1, l2, r)
    assert abs(Decimal(c.gamma3_best) - exact_best) <= Decimal(c.gamma3_best_roundoff), case
    if tau is None:
        assert c.status == c.status_best
    else:
        m1, m2 = exact_margins(l1, l2, r, tau)
        assert abs(Fraction(c.margin1) - m1) <= Fraction(c.margin1_roundoff), case
        assert abs(Fraction(c.margin2) - m2) <= Fraction(c.margin2_roundoff), case
        if c.status == "holds":
            assert m1 > 0 and m2 > 0, case
        if c.status == "fails":
            assert min(m1, m2) <= 0, case
    assert c.holds is (c.status == "holds")
    # the sentence never claims more than the status
    if c.status != "holds":
        assert not c.explanation.startswith("(54) holds"), case
    if c.status_best != "holds":
        assert "for which (54) holds" not in c.explanation, case
    if c.status_best != "fails":
        assert "no tau1 > 0 satisfies" not in c.explanation, case


# --------------------------------------------------------------------------------------------
# The stage: analyse, the re-check, the pipeline
# --------------------------------------------------------------------------------------------


def test_analyse_on_the_boundary_is_undecided_and_claims_no_bound():
    base = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4))
    l1, rho = base.condition.lam_min_Q1, base.rho_k
    s = rho * rho / l1  # lam_min(Q2) = rho_k^2 / lam_min(Q1): exactly on the boundary
    at = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=s * np.eye(4))
    c = at.condition
    assert c.status == "undecided" and not c.holds and not at.passed
    assert all(e > 0 for e in c.input_errors)  # eigvalsh, the residual, the norm
    assert math.isinf(at.d_z) and not at.joint.holds and math.isinf(at.joint.d_z)
    d = at.to_dict()["condition_54"]
    assert d["status"] == "undecided" and d["holds"] is False
    assert set(d["roundoff"]) == {"margin1", "margin2", "gamma3", "gamma3_best"}
    assert d["undecided"] and len(d["input_errors"]) == 3
    for factor, status in ((1.01, "holds"), (0.99, "fails")):  # clear of it: decided
        res = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=factor * s * np.eye(4))
        assert res.condition.status == status


def test_recheck_does_not_verify_a_margin_within_round_off():
    base = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4))
    s = base.rho_k**2 / base.condition.lam_min_Q1
    on = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=s * np.eye(4))
    rc = recheck(SEED_GAINS.A1(), SEED_GAINS.A2(), on.P1, on.P2, HARD)
    assert rc.condition_status == "undecided" and not rc.passed
    assert any("(54) is undecided when recomputed" in p for p in rc.problems)
    assert all(b > 0 for b in rc.margins_roundoff)
    clear = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=1.01 * s * np.eye(4))
    ok = recheck(SEED_GAINS.A1(), SEED_GAINS.A2(), clear.P1, clear.P2, HARD)
    assert ok.condition_status == "holds" and ok.passed, ok.problems
    bad = recheck(SEED_GAINS.A1(), SEED_GAINS.A2(), base.P1, base.P2, HARD)
    assert bad.condition_status == "fails"
    assert any("(54) does not hold when recomputed" in p for p in bad.problems)


def test_an_undecided_condition_is_exit_3_naming_the_stage(monkeypatch, tmp_path):
    """The spec certifies (54) clearly; put its design on the boundary rho_k^2 = l1 l2 and
    the run must end with exit 3 and one line naming the stage, neither certified nor
    failed, with no certificate written."""
    original = lyap.condition_54

    def on_the_boundary(l1, l2, rho_k, tau1=None, **kw):
        return original(l1, l2, math.sqrt(l1 * l2), tau1, **kw)

    # condition_54 is looked up where it is called: the analysis and the re-check.
    monkeypatch.setattr("fjm_verify.lyapunov.analysis.condition_54", on_the_boundary)
    monkeypatch.setattr("fjm_verify.lyapunov.verification.condition_54", on_the_boundary)
    spec = str(Path(__file__).resolve().parent.parent / "specs" / "single_link_ct.yaml")
    result = CliRunner().invoke(main, [spec, "--quick", "-q", "--no-simulate",
                                       "--out", str(tmp_path)])
    assert result.exit_code == EXIT_INCOMPLETE, result.output
    lines = [ln for ln in result.output.splitlines() if ln.startswith("fjm-verify:")]
    assert len(lines) == 1, result.output
    assert lines[0].startswith("fjm-verify: error in stage 'lyapunov': condition (54) for "
                               "the controller as specified: (54) is undecided")
    assert "Traceback" not in result.output
    assert not (tmp_path / "certificate.json").exists()
    assert issubclass(lyap.Condition54Undecided, UndecidedError)
    assert lyap.Condition54Undecided.exit_code == EXIT_INCOMPLETE
