"""The merge gate (fjm_verify/gate.py): baseline comparison and exit codes.

The certificates are small hand-built dicts of schema fjm-verify/certificate/1; the numbers in
them are arbitrary test inputs, chosen so that each relative change is easy to compute by hand.
"""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest
from certs import check as _check
from certs import make_cert
from certs import set_margin as _set_margin

from fjm_verify import gate
from fjm_verify.errors import EXIT_INVALID, FjmError, UsageError
from fjm_verify.gate import BaselineError, compare, exit_code, load_certificate


@pytest.fixture
def base() -> dict[str, Any]:
    return make_cert()




def _metrics(changes) -> set[str]:
    return {c.metric for c in changes}


# ---------------------------------------------------------------- no baseline and exit codes


def test_no_baseline_exit_code_follows_verdict():
    assert exit_code("certified", None) == 0
    assert exit_code("not-certified", None) == 1
    # anything unknown never passes the gate
    assert exit_code("inaccurate", None) == 1


def test_exit_code_with_decision(base):
    same = compare(base, copy.deepcopy(base))
    assert exit_code("certified", same) == 0
    worse = copy.deepcopy(base)
    worse["lyapunov"]["d_z"] = 0.3
    decision = compare(base, worse)
    assert exit_code("certified", decision) == 1
    assert exit_code("not-certified", same) == 1


# ---------------------------------------------------------------- errors (exit 2)


def test_baseline_error_is_a_usage_error_with_exit_code_2():
    assert issubclass(BaselineError, UsageError)
    assert issubclass(BaselineError, FjmError)
    assert BaselineError.exit_code == EXIT_INVALID == 2


def test_schema_mismatch_is_an_error(base):
    old = make_cert(schema="fjm-verify/certificate/0")
    with pytest.raises(BaselineError, match=r"base\.json.*fjm-verify/certificate/0"):
        compare(old, base, old_label="base.json")
    no_schema = make_cert()
    del no_schema["schema"]
    with pytest.raises(BaselineError, match="no schema field"):
        compare(no_schema, base)


def test_new_certificate_schema_is_checked_too(base):
    with pytest.raises(BaselineError, match="new.json"):
        compare(base, make_cert(schema="fjm-verify/certificate/3"), new_label="new.json")


def test_version_1_baselines_are_still_read(base):
    """Schema 2 adds evidence levels; a version-1 baseline compares with a version-2 run."""
    new = make_cert(schema="fjm-verify/certificate/2")
    new["evidence"] = "proven"
    for chk in new["checks"]:
        chk["evidence"] = "proven"
    assert compare(base, new).passed


def test_an_unknown_evidence_level_is_malformed(base):
    new = make_cert(schema="fjm-verify/certificate/2")
    new["checks"][0]["evidence"] = "certain"
    with pytest.raises(BaselineError, match=r"checks\[0\]\.evidence"):
        compare(base, new)


def test_other_spec_is_an_error(base):
    other = make_cert(spec={"path": "specs/other.yaml", "name": "other", "sha256": "b" * 64})
    with pytest.raises(BaselineError, match=r"'arm'.*'other'"):
        compare(base, other)


def test_other_sha256_of_the_same_spec_is_the_change_under_test(base):
    new = make_cert(spec={"path": "specs/arm.yaml", "name": "arm", "sha256": "c" * 64})
    decision = compare(base, new)
    assert decision.passed
    assert not any("unchanged (same sha256)" in n for n in decision.notes)
    assert any("same sha256" in n for n in compare(base, make_cert()).notes)


def test_malformed_certificate_is_an_error(base):
    bad = make_cert()
    bad["checks"][1]["holds"] = "yes"
    with pytest.raises(BaselineError, match=r"checks\[1\]\.holds"):
        compare(bad, base)
    dup = make_cert()
    dup["checks"].append(dict(dup["checks"][0]))
    with pytest.raises(BaselineError, match="appears twice"):
        compare(base, dup)


@pytest.mark.parametrize("tol", [-1.0, math.inf, math.nan, "5"])
def test_invalid_tolerance_is_an_error(base, tol):
    with pytest.raises(BaselineError, match="--max-regression"):
        compare(base, base, tol)


def test_load_certificate_reads_json(tmp_path, base):
    p = tmp_path / "certificate.json"
    p.write_text(json.dumps(base), encoding="utf-8")
    assert load_certificate(p) == base


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        (None, "not found"),
        (b"{ not json", "invalid JSON at line 1"),
        (b"[1, 2]", "expected a JSON object, got list"),
        (b"\xff\xfe\x00garbage", "not UTF-8"),
    ],
)
def test_load_certificate_errors_name_the_file(tmp_path, content, pattern):
    p = tmp_path / "old" / "certificate.json"
    if content is not None:
        p.parent.mkdir()
        p.write_bytes(content)
    with pytest.raises(BaselineError, match=pattern) as info:
        load_certificate(p)
    assert str(p) in str(info.value)
    assert "\n" not in str(info.value)


def test_load_certificate_of_a_directory(tmp_path):
    with pytest.raises(BaselineError, match="directory"):
        load_certificate(tmp_path)


# ---------------------------------------------------------------- comparisons


def test_identical_passes_with_everything_unchanged(base):
    decision = compare(base, copy.deepcopy(base))
    assert decision.passed
    assert decision.regressions == () and decision.improvements == ()
    assert decision.tolerated == ()
    assert _metrics(decision.unchanged) == {
        "verdict", "lyapunov.d_z", "lyapunov.R_z", "checks.assumption-2.margin",
        "checks.assumption-3.margin", "checks.assumption-4.margin",
        "simulation.worst.ratio_to_d_z",
    }
    assert [c.metric for c in decision.changes][0] == "verdict"
    assert decision.spec_name == "arm"


def test_floating_point_noise_is_unchanged(base):
    new = copy.deepcopy(base)
    new["lyapunov"]["d_z"] = 0.2 * (1 + 1e-12)
    decision = compare(base, new)
    assert decision.passed
    assert "lyapunov.d_z" in _metrics(decision.unchanged)


def test_improved(base):
    new = copy.deepcopy(base)
    new["lyapunov"]["d_z"] = 0.1           # -50 %
    new["lyapunov"]["R_z"] = 0.05
    _set_margin(new, "assumption-2", 0.75)  # +50 %
    new["simulation"]["worst"]["ratio_to_d_z"] = 0.4
    decision = compare(base, new)
    assert decision.passed
    assert _metrics(decision.improvements) == {
        "lyapunov.d_z", "lyapunov.R_z", "checks.assumption-2.margin",
        "simulation.worst.ratio_to_d_z",
    }
    dz = next(c for c in decision.improvements if c.metric == "lyapunov.d_z")
    assert dz.old == 0.2 and dz.new == 0.1
    assert dz.change_pct == pytest.approx(-50.0, rel=1e-12)


@pytest.mark.parametrize(
    ("metric", "mutate", "pct"),
    [
        ("lyapunov.d_z", lambda c: c["lyapunov"].update(d_z=0.21), 5.0),
        ("lyapunov.R_z", lambda c: c["lyapunov"].update(R_z=0.105), 5.0),
        ("checks.assumption-4.margin", lambda c: _set_margin(c, "assumption-4", 1.9), -5.0),
        ("simulation.worst.ratio_to_d_z",
         lambda c: c["simulation"]["worst"].update(ratio_to_d_z=0.525), 5.0),
    ],
)
def test_regressed_within_and_beyond_the_tolerance(base, metric, mutate, pct):
    new = copy.deepcopy(base)
    mutate(new)
    # 5 % worse: a regression with the default tolerance 0 and with 4.9 %, tolerated with 5.1 %
    for tol in (0.0, 4.9):
        decision = compare(base, new, tol)
        assert not decision.passed
        assert _metrics(decision.regressions) == {metric}
        (reg,) = decision.regressions
        assert reg.change_pct == pytest.approx(pct, rel=1e-9)
        assert reg.status == "regressed"
        assert f"{reg.old:.6g}" in reg.message and f"{reg.new:.6g}" in reg.message
    decision = compare(base, new, 5.1)
    assert decision.passed
    assert _metrics(decision.tolerated) == {metric}
    assert decision.max_regression_pct == 5.1


def test_margin_shrinking_is_relative_to_the_absolute_old_margin():
    # A check that fails in both, by more now: margin -0.2 -> -0.3 is 50 % worse.
    old = make_cert(verdict="not-certified")
    _set_margin(old, "assumption-2", -0.2)
    new = copy.deepcopy(old)
    _set_margin(new, "assumption-2", -0.3)
    decision = compare(old, new, 40.0)
    (reg,) = decision.regressions
    assert reg.metric == "checks.assumption-2.margin"
    assert reg.change_pct == pytest.approx(-50.0, rel=1e-9)
    assert compare(old, new, 60.0).passed


def test_flipped_check_is_a_regression_whatever_the_tolerance(base):
    new = copy.deepcopy(base)
    _set_margin(new, "assumption-3", -0.01)
    new["verdict"] = "not-certified"
    new["reason"] = "assumption-3 fails"
    decision = compare(base, new, 1e6)
    assert not decision.passed
    assert _metrics(decision.regressions) == {"verdict", "checks.assumption-3.holds"}
    flip = next(r for r in decision.regressions if r.metric == "checks.assumption-3.holds")
    assert (flip.old, flip.new, flip.change_pct) == (True, False, None)
    assert "held in the baseline and fails now" in flip.message
    assert "(33)" in flip.message
    assert exit_code(new["verdict"], decision) == 1


def test_check_that_now_holds_is_an_improvement():
    old = make_cert(verdict="not-certified")
    _set_margin(old, "assumption-2", -0.1)
    decision = compare(old, make_cert())
    assert decision.passed
    assert {"verdict", "checks.assumption-2.margin"} <= _metrics(decision.improvements)


def test_disappeared_check_is_a_regression(base):
    new = copy.deepcopy(base)
    new["checks"] = [c for c in new["checks"] if c["id"] != "assumption-4"]
    decision = compare(base, new, 50.0)
    assert not decision.passed
    (reg,) = decision.regressions
    assert reg.metric == "checks.assumption-4"
    assert "missing" in reg.message


def test_new_check_is_a_note_not_a_regression(base):
    new = copy.deepcopy(base)
    new["checks"].append(_check("condition-54", 0.2, 1.0, "<", "(54)"))
    decision = compare(base, new)
    assert decision.passed
    assert any("condition-54" in n and "new" in n for n in decision.notes)


def test_lost_lyapunov_and_simulation_sections_are_regressions(base):
    new = copy.deepcopy(base)
    del new["lyapunov"]
    del new["simulation"]
    decision = compare(base, new, 99.0)
    assert _metrics(decision.regressions) == {
        "lyapunov.d_z", "lyapunov.R_z", "simulation.worst.ratio_to_d_z"}
    # and a d_z that became null (non-finite in the writer) is lost as well
    new = copy.deepcopy(base)
    new["lyapunov"]["d_z"] = None
    assert _metrics(compare(base, new).regressions) == {"lyapunov.d_z"}
    # the other way round is an improvement
    assert "lyapunov.d_z" in _metrics(compare(new, base).improvements)


def test_growth_from_zero_is_an_infinite_change():
    old = make_cert()
    old["simulation"]["worst"]["ratio_to_d_z"] = 0.0
    new = copy.deepcopy(old)
    new["simulation"]["worst"]["ratio_to_d_z"] = 0.1
    (reg,) = compare(old, new, 1000.0).regressions
    assert reg.change_pct == math.inf


def test_quick_against_full_gives_a_note(base):
    decision = compare(base, make_cert(quick=True))
    assert any("--quick" in n and "full" in n for n in decision.notes)
    assert not any("--quick" in n for n in compare(base, make_cert()).notes)


def test_other_seed_and_method_give_notes(base):
    new = make_cert()
    new["provenance"]["seed"] = 8
    new["constants"]["alpha"]["method"] = "rigorous"
    notes = compare(base, new).notes
    assert any("seeds differ" in n for n in notes)
    assert any("alpha" in n and "rigorous" in n for n in notes)


def test_compare_is_pure(base):
    new = copy.deepcopy(base)
    new["lyapunov"]["d_z"] = 0.3
    snap_old, snap_new = copy.deepcopy(base), copy.deepcopy(new)
    first = compare(base, new)
    assert compare(base, new) == first
    assert base == snap_old and new == snap_new


def test_schema_matches_the_certificate_writer():
    from fjm_verify.report import certificate

    assert gate.SCHEMA == certificate.SCHEMA


def test_check_baseline_before_the_run(base):
    gate.check_baseline(base, "arm", "old.json")
    with pytest.raises(BaselineError, match=r"old\.json.*'arm'.*'other'"):
        gate.check_baseline(base, "other", "old.json")
    with pytest.raises(BaselineError, match="schema"):
        gate.check_baseline(make_cert(schema="x"), "arm")


@pytest.mark.parametrize("edit", [
    lambda c: [chk.update(margin="x") for chk in c["checks"]],
    lambda c: c["checks"][0].update(value="abc"),
    lambda c: c["checks"][0].update(limit=[1]),
    lambda c: c.update(lyapunov=[]),
    lambda c: c.update(lyapunov="x"),
    lambda c: c["lyapunov"].update(d_z="huge"),
    lambda c: c["lyapunov"].update(d_z=-5),
    lambda c: c["simulation"]["worst"].update(ratio_to_d_z="x"),
    lambda c: c.update(simulation=[1]),
])
def test_hand_edited_certificates_are_malformed_not_compared(base, edit):
    bad = copy.deepcopy(base)
    edit(bad)
    for old, new in ((base, bad), (bad, base)):
        with pytest.raises(BaselineError, match="malformed certificate"):
            compare(old, new)


def test_a_duplicate_key_in_a_certificate_is_refused(tmp_path, base):
    text = json.dumps(base)
    p = tmp_path / "c.json"
    p.write_text(text.replace('"verdict": "certified"',
                              '"verdict": "certified", "verdict": "not-certified"', 1))
    with pytest.raises(BaselineError, match="appears twice"):
        load_certificate(p)


@pytest.mark.parametrize(("edit", "pattern"), [
    (lambda c: c["checks"].append(_check("zzz", 2.0, 1.0, "<")), "'certified' while"),
    (lambda c: c["spec"].update(sha256="x"), "64 hexadecimal"),
    (lambda c: c.update(quick="yes"), "quick"),
])
def test_certificates_the_tool_could_not_have_written_are_refused(base, edit, pattern):
    bad = copy.deepcopy(base)
    edit(bad)
    with pytest.raises(BaselineError, match=pattern):
        compare(base, bad)


def test_weaker_evidence_is_a_regression(base):
    """The same numbers on weaker evidence (proven -> probabilistic) do not pass the gate."""
    old = make_cert(schema="fjm-verify/certificate/2")
    new = make_cert(schema="fjm-verify/certificate/2")
    old["evidence"], new["evidence"] = "proven", "probabilistic"
    for chk in old["checks"]:
        chk["evidence"] = "proven"
    for chk in new["checks"]:
        chk["evidence"] = "probabilistic"
    decision = compare(old, new)
    assert not decision.passed
    assert any(r.metric == "evidence" for r in decision.regressions)
    assert compare(new, old).passed   # stronger evidence is an improvement
