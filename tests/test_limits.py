"""Every documented limit refuses its input before the work (docs/limits.md), and the
evidence minimums below which a sampled check cannot hold."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fjm_verify import limits
from fjm_verify.errors import SpecError
from fjm_verify.gate import BaselineError, load_certificate
from fjm_verify.spec import load_spec, load_spec_text
from fjm_verify.variation import instants as variation_instants

ROOT = Path(__file__).resolve().parent.parent
MINIMAL = ROOT / "tests" / "data" / "valid" / "minimal_1link.yaml"


def test_a_spec_over_the_size_limit_is_refused_unread(tmp_path):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: the size is there, the bytes are not written
        fh.truncate(limits.MAX_SPEC_BYTES + 1)
    with pytest.raises(SpecError, match=f"more than the limit of {limits.MAX_SPEC_BYTES}"):
        load_spec(big)


def test_a_spec_text_over_the_size_limit_is_refused():
    with pytest.raises(SpecError, match="more than the limit"):
        load_spec_text("#" * (limits.MAX_SPEC_BYTES + 1))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "spec.yaml"
    os.mkfifo(fifo)
    # in a child process: a regression would block on open() forever
    code = ("import sys\nfrom fjm_verify.spec import load_spec\nfrom fjm_verify.errors import "
            "SpecError\ntry:\n    load_spec(sys.argv[1])\nexcept SpecError as e:\n"
            "    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True,
                         text=True, timeout=60)
    assert "special file" in out.stdout


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_a_device_is_refused():
    with pytest.raises(SpecError, match="special file"):
        load_spec("/dev/zero")


def test_the_node_limit_applies_while_composing():
    text = "format: fjm-verify/spec/1\nx: [" + ", ".join(["0"] * (limits.MAX_YAML_NODES + 10)) \
        + "]\n"
    with pytest.raises(SpecError, match=f"more than {limits.MAX_YAML_NODES} YAML nodes"):
        load_spec_text(text)


def test_an_alias_bomb_is_refused():
    lines = ["a0: &a0 [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]"]
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    with pytest.raises(SpecError, match="once aliases are expanded"):
        load_spec_text("\n".join(lines) + "\n")


def test_an_axis_normalises_to_its_direction_and_a_huge_one_is_refused():
    text = MINIMAL.read_text().replace("convention: dh", "convention: origin-axis")
    spec = load_spec_text(text.replace("dh: {a: 0.5}", "axis: [0.0, 0.0, 1.0e11]"))
    assert spec.doc.robot.links[0].joint.axis == [0.0, 0.0, 1.0]
    with pytest.raises(SpecError, match="beyond the largest magnitude"):
        load_spec_text(text.replace("dh: {a: 0.5}", "axis: [0.0, 0.0, 1.0e308]"))


@pytest.mark.parametrize("horizon", [1e-3, 20.0, 9999.0])
def test_variation_instants_cover_the_whole_horizon_densely(horizon):
    t = variation_instants(horizon)
    assert t[0] == 0.0 and t[-1] == horizon
    assert np.all(np.diff(t) > 0)
    assert t.size >= min(limits.VARIATION_MAX_POINTS,
                         max(limits.VARIATION_MIN_POINTS, limits.VARIATION_DENSITY * horizon))


def test_a_variation_out_of_range_late_in_a_long_horizon_is_caught():
    text = MINIMAL.read_text().replace(
        "      mass: 1.0",
        '      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: "1 + 0.3*tanh(t - 4000)", '
        "rate: 0.5}") + "verification: {horizon: 5000}\n"
    with pytest.raises(SpecError, match="outside"):
        load_spec_text(text)


def test_scenario_eps_matches_the_scenario_bound():
    # (1 - eps)^N <= beta for eps = ln(1/beta)/N (shared/PROOF.md)
    for n in (limits.MIN_SAMPLES_CONSTANTS, 20000):
        eps = limits.scenario_eps(n)
        assert (1 - eps) ** n <= limits.SCENARIO_BETA
    assert limits.scenario_eps(limits.MIN_SAMPLES_BOUNDING) <= limits.SCENARIO_EPS_MAX
    assert math.isinf(limits.scenario_eps(0))


@pytest.mark.parametrize(("content", "pattern"), [
    ("[" * (limits.MAX_CERTIFICATE_DEPTH + 1) + "]" * (limits.MAX_CERTIFICATE_DEPTH + 1),
     "nested"),
    ('{"a": 1' + "0" * 5000 + "}", "beyond the range"),
    ('{"a": 1e999}', "beyond the range"),
    ('{"a": NaN}', "NaN is not JSON"),
    # brackets inside a string are not nesting: read, then refused for what it is
    ('{"a": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["}',
     "not an fjm-verify certificate: no schema field"),
])
def test_hostile_certificates_are_refused_as_input_errors(tmp_path, content, pattern):
    p = tmp_path / "c.json"
    p.write_text(content)
    with pytest.raises(BaselineError, match=pattern):
        load_certificate(p)


def test_a_certificate_over_the_size_limit_is_refused_unread(tmp_path):
    big = tmp_path / "c.json"
    with open(big, "wb") as fh:
        fh.truncate(limits.MAX_CERTIFICATE_BYTES + 1)
    with pytest.raises(BaselineError, match="more than the limit"):
        load_certificate(big)


# ---- the proven rate of a time variation --------------------------------------------------------

@pytest.mark.parametrize(("text", "rate", "horizon", "verdict"), [
    ("1 + 0.2*sin(t)", 0.2, 20.0, None),              # the rate is the exact maximum
    ("1 + 0.1*sin(400*pi*t)", 126.0, 20.0, None),      # fast, but truly within its rate
    ("1 + 0.1*sin(400*pi*t)", 0.1, 20.0, "faster"),    # aliases a rate of 0.1 on a grid
    ("1 + 0.1*tanh(50*(t - 3))", 5.0, 20.0, None),     # a steep step of slope exactly 5
    ("1 + 0.1*tanh(50*(t - 3))", 4.9, 20.0, "faster"),
    ("1 + 0.2*sin(t)*cos(t)", 0.2, 1.0e4, None),       # dependency effect over a long horizon
])
def test_rate_is_proven_or_refuted_from_the_derivative(text, rate, horizon, verdict) -> None:
    from fjm_verify import variation

    problem = variation.prove_rate(text, {}, horizon, rate)
    if verdict is None:
        assert problem is None
    else:
        assert problem is not None and verdict in problem and f"rate {rate:g}" in problem


def test_a_wiggle_between_the_instants_is_caught_by_the_proof(monkeypatch) -> None:
    """A micro-amplitude oscillation (slope up to about 10 per second) in a window of 1e-4 s
    between two checked instants: its range is tiny, so neither the sampled slopes nor the
    range search see it; the proof from the derivative does."""
    from fjm_verify import variation

    t = variation.instants(20.0)
    mid = float(0.5 * (t[1000] + t[1001]))
    text = f"1 + 1.0e-6*sin(1.0e7*t)*exp(-(1.0e4*(t - {mid!r}))**2)"
    problem = variation.check(text, {}, 20.0, 0.8, 1.2, 0.2, "variation")
    assert problem and "proven from its derivative" in problem[0]
    assert "faster than rate 0.2" in problem[0]
    monkeypatch.setattr(variation, "prove_rate", lambda *a, **k: None)
    assert variation.check(text, {}, 20.0, 0.8, 1.2, 0.2, "variation") == []


def test_integer_powers_of_a_signed_base_are_proven() -> None:
    """The derivative of sin(t)**2 is written 2*sin(t)**1.0*cos(t): an integer power that
    interval arithmetic evaluates for a negative base (x**(2-1) would enclose nothing)."""
    from fjm_verify import variation

    assert variation.prove_rate("1 + 0.1*sin(t)**2", {}, 10.0, 0.1) is None
    assert variation.prove_rate("1 + 0.001*(t - 5)**2", {}, 10.0, 0.01) is None
    problem = variation.prove_rate("1 + 0.1*sin(t)**3", {}, 10.0, 0.1)
    assert problem is not None and "faster than rate 0.1" in problem   # true max 0.1155


def test_a_variation_with_sign_is_refused_when_it_has_a_rate() -> None:
    from fjm_verify import variation

    text = "1 + 0.25*(sign(t - 3.0000123) - sign(t - 3.0000123000001))"
    problem = variation.check(text, {}, 10.0, 0.9, 1.6, 0.01, "variation")
    assert problem and "sign()" in problem[0]


def test_the_range_of_a_variation_is_proven_or_refuted_at_a_point() -> None:
    """variation.prove_range: a variation touching its bounds is proven; an excursion of
    1e-10 s, between any two checked instants, is refuted at a point (the end values of the
    interval search's narrowest boxes missed it); where the budget does not decide (fast
    oscillations summed over a long horizon, whose enclosures stay loose) the variation is
    not refused: the sampled check and the search stand, as before."""
    from fjm_verify import variation

    assert variation.prove_range("1 + 0.2*sin(t)", {}, 20.0, 0.8, 1.2, 1.2e-9) is None
    assert variation.prove_range("1 + 0.1*sin(3*t)*cos(2*t)", {}, 20.0, 0.8, 1.2) is None
    spike = variation.prove_range("1 + 0.09*sin(t) - 1.5*exp(-((t - 3)/1e-10)**2)", {}, 10.0,
                                  0.9, 1.1)
    assert spike is not None and spike.startswith("leaves [min, max] = [0.9, 1.1] at t = 2.9999")
    assert variation.check("100 + 10*sin(50*t) + 10*cos(50*t)", {}, 1e4, 85.0, 115.0, 1500.0,
                           "X") == []
    assert variation.check("1 + 0.2*sin(50*t)*cos(50*t)", {}, 1.0, 0.9, 1.1, 10.0, "X") == []
