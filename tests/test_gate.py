"""The merge gate (fjm_verify/gate.py): reading certificates, baseline comparison, exit codes.

The certificates are real ones (tests/data, see tests/certs.py) with the fields a test is about
set to round numbers, so that each relative change is easy to compute by hand.
"""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
from certs import (
    CT_QUICK,
    SEED_QUICK,
    ct_quick,
    make_cert,
    not_certified,
    raw,
    revalidated,
    seed_quick,
    with_check,
    with_checks,
    with_evidence,
    with_guarantee,
    with_ratio,
    without_check,
)

from fjm_verify import gate, results
from fjm_verify.errors import EXIT_INVALID, FjmError, UsageError
from fjm_verify.gate import BaselineError, compare, exit_code, load_certificate, parse_certificate
from fjm_verify.results import Certificate, check


@pytest.fixture
def base() -> Certificate:
    return make_cert()


def _metrics(changes) -> set[str]:
    return {c.metric for c in changes}


def _margins(cert: Certificate) -> set[str]:
    """The margin rows of a comparison of ``cert`` with itself: one per check with a margin."""
    return {f"checks.{c.id}.margin" for c in cert.checks if c.margin is not None}


def _write(tmp_path, data: Any, name: str = "certificate.json"):
    p = tmp_path / name
    p.write_text(json.dumps(data), encoding="utf-8")
    return p


# ---------------------------------------------------------------- no baseline and exit codes


def test_no_baseline_exit_code_follows_verdict():
    assert exit_code("certified", None) == 0
    assert exit_code("not-certified", None) == 1
    # anything unknown never passes the gate
    assert exit_code("inaccurate", None) == 1


def test_exit_code_with_decision(base):
    same = compare(base, base)
    assert exit_code("certified", same) == 0
    decision = compare(base, with_guarantee(base, d_z=0.3))
    assert exit_code("certified", decision) == 1
    assert exit_code("not-certified", same) == 1


# ---------------------------------------------------------------- errors (exit 2)


def test_baseline_error_is_a_usage_error_with_exit_code_2():
    assert issubclass(BaselineError, UsageError)
    assert issubclass(BaselineError, FjmError)
    assert BaselineError.exit_code == EXIT_INVALID == 2


def test_the_schema_is_the_one_the_writer_writes():
    assert gate.READABLE_SCHEMAS == (results.SCHEMA, results.PREVIOUS_SCHEMA)
    assert not hasattr(gate, "SCHEMA") or gate.SCHEMA is results.SCHEMA
    assert ct_quick().schema_ == results.SCHEMA == "fjm-verify/certificate/3"


def test_a_schema_1_certificate_is_refused_with_what_to_do(tmp_path):
    data = raw()
    data["schema"] = "fjm-verify/certificate/1"
    p = _write(tmp_path, data, "base.json")
    with pytest.raises(BaselineError) as info:
        load_certificate(p)
    text = str(info.value)
    assert text.startswith(f"{p}: ")
    assert "'fjm-verify/certificate/1', written by an older fjm-verify" in text
    assert "regenerate the baseline with this version" in text
    assert "\n" not in text


@pytest.mark.parametrize(("schema", "pattern"), [
    ("fjm-verify/certificate/0", "written by an older fjm-verify"),
    ("fjm-verify/certificate/4", "written by a newer fjm-verify"),
    ("x", r'not an fjm-verify certificate: schema "x"'),
    (3, "not an fjm-verify certificate: schema 3"),
    (None, "no schema field"),
])
def test_other_schemas_are_refused(schema, pattern):
    data = raw()
    if schema is None:
        del data["schema"]
    else:
        data["schema"] = schema
    with pytest.raises(BaselineError, match=pattern) as info:
        parse_certificate(data, "base.json")
    assert str(info.value).startswith("base.json: ")
    assert "this version reads 'fjm-verify/certificate/3' and 'fjm-verify/certificate/2'" in \
        str(info.value)


def _as_schema_2(data: dict[str, Any], *, skipped: bool = False) -> dict[str, Any]:
    """A schema-3 document as schema 2 wrote it: the modifiers in the reason, no
    ``simulation_skipped`` field, infinities as "inf"."""
    out = dict(data, schema="fjm-verify/certificate/2")
    reason = out["reason"]
    if skipped:
        reason += " [simulation not run (--no-simulate): the guarantee was not tested]"
    if out["quick"]:
        reason = "[quick run: reduced samples] " + reason
    out["reason"] = reason
    del out["simulation_skipped"]
    return json.loads(json.dumps(out).replace('"Infinity"', '"inf"'))


def test_a_schema_2_certificate_is_read_and_compared(tmp_path):
    data = raw(SEED_QUICK)
    assert data["simulation"]["d_z"] == "Infinity"       # condition (54) fails: no finite bound
    old = load_certificate(_write(tmp_path, _as_schema_2(data), "v2.json"))
    new = seed_quick()
    # read as schema 3: the modifiers are fields again, "inf" is infinity
    assert old.schema_ == results.SCHEMA
    assert old.reason == new.reason and not old.reason.startswith("[quick")
    assert old.quick is True and old.simulation_skipped is False
    assert old.reason_line() == new.reason_line()
    assert old.simulation is not None and old.simulation.d_z == math.inf
    assert old == new
    decision = compare(old, new)
    assert decision.passed and decision.regressions == ()
    assert {c.status for c in decision.changes} == {"unchanged"}


def test_a_schema_2_certificate_without_simulation_says_so(tmp_path):
    data = raw(SEED_QUICK)
    data["simulation"] = None
    data["checks"] = [c for c in data["checks"] if c["id"] != "simulation-uub"]
    old = load_certificate(_write(tmp_path, _as_schema_2(data, skipped=True)))
    assert old.simulation_skipped is True and old.quick is True
    assert old.reason == seed_quick().reason
    assert old.reason_line().endswith("[simulation not run (--no-simulate): the guarantee "
                                      "was not tested]")


def test_other_spec_is_an_error(base):
    other = base.model_copy(update={"spec": base.spec.model_copy(update={"name": "other"})})
    with pytest.raises(BaselineError, match=r"'single_link_ct'.*'other'"):
        compare(base, other)


def test_other_sha256_of_the_same_spec_is_the_change_under_test(base):
    new = base.model_copy(update={"spec": base.spec.model_copy(update={"sha256": "c" * 64})})
    decision = compare(base, new)
    assert decision.passed
    assert not any("unchanged (same sha256)" in n for n in decision.notes)
    assert any("same sha256" in n for n in compare(base, make_cert()).notes)


@pytest.mark.parametrize(("edit", "pattern"), [
    # the message names the field by path (and a check by its id), says what was expected
    (lambda d: d["checks"][2].update(holds="yes"),
     r'^c\.json: malformed certificate: checks\[2\] \(assumption-4\)\.holds: expected true or '
     r'false, got "yes"$'),
    (lambda d: d["checks"][0].update(evidence="certain"),
     r"checks\[0\] \(assumption-2\)\.evidence: expected 'proven', 'probabilistic', "),
    (lambda d: d["checks"][0].update(value="abc"), r"checks\[0\].*\.value: expected a number"),
    (lambda d: d["checks"][0].update(value="0.5"), r"\.value: expected a number, got \"0.5\""),
    (lambda d: d["checks"][0].update(limit=[1]), r"\.limit: expected a number, got \[1\]"),
    (lambda d: d.update(lyapunov=[]), r"lyapunov: expected an object, got \[\]"),
    (lambda d: d["lyapunov"].update(d_z="huge"), r"lyapunov\.d_z: expected a number"),
    (lambda d: d["lyapunov"].update(d_z=-5), r"lyapunov\.d_z: expected a number >= 0"),
    (lambda d: d["simulation"]["worst"].update(ratio_to_d_z="NaN"),
     r"simulation\.worst\.ratio_to_d_z: expected a number >= 0"),
    (lambda d: d.update(simulation=[1]), r"simulation: expected an object"),
    (lambda d: d.update(quick="yes"), r"quick: expected true or false"),
    (lambda d: d["provenance"].update(seed=1.5), r"provenance\.seed: expected an integer"),
    (lambda d: d["spec"].update(sha256="x"), r"spec\.sha256: expected 64 hexadecimal digits"),
    (lambda d: d.update(synthesis={"status": "gone"}),
     r"synthesis: matches none of its forms \(closest, NotRun: synthesis\.status: expected "
     r"'not run' or 'failed', got \"gone\"\)"),
])
def test_hand_edited_certificates_are_malformed_not_read(edit, pattern):
    data = raw()
    edit(data)
    with pytest.raises(BaselineError, match=pattern) as info:
        parse_certificate(data, "c.json")
    assert "\n" not in str(info.value)


def test_a_renamed_or_extra_key_is_refused_naming_the_key():
    data = raw()
    data["verdikt"] = data.pop("verdict")
    with pytest.raises(BaselineError) as info:
        parse_certificate(data, "c.json")
    text = str(info.value)
    assert "verdict: missing" in text
    assert "verdikt: unknown key (not a field of schema 'fjm-verify/certificate/3')" in text
    data = raw()
    data["checks"][1]["note"] = "added by hand"
    with pytest.raises(BaselineError, match=r"checks\[1\] \(assumption-3\)\.note: unknown key"):
        parse_certificate(data, "c.json")


def test_a_long_list_of_problems_names_the_first_few():
    data = raw()
    for chk in data["checks"]:
        chk["holds"] = "yes"
    with pytest.raises(BaselineError) as info:
        parse_certificate(data, "c.json")
    text = str(info.value)
    assert text.count("expected true or false") == gate.MAX_PROBLEMS
    assert text.endswith(f"and {len(data['checks']) - gate.MAX_PROBLEMS} more field(s)")


@pytest.mark.parametrize(("edit", "pattern"), [
    (lambda d: d["checks"].append(dict(d["checks"][0])), "assumption-2 appear twice"),
    (lambda d: d["checks"][0].update(holds=False), "'certified' while check.* assumption-2 fail"),
])
def test_certificates_the_tool_could_not_have_written_are_refused(edit, pattern):
    data = raw()
    edit(data)
    with pytest.raises(BaselineError, match=f"c.json: malformed certificate: .*{pattern}"):
        parse_certificate(data, "c.json")


@pytest.mark.parametrize("tol", [-1.0, math.inf, math.nan, "5"])
def test_invalid_tolerance_is_an_error(base, tol):
    with pytest.raises(BaselineError, match="--max-regression"):
        compare(base, base, tol)


def test_load_certificate_reads_what_the_tool_wrote():
    for path in (CT_QUICK, SEED_QUICK):
        cert = load_certificate(path)
        assert isinstance(cert, Certificate)
        assert cert.to_json() == path.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        (None, "not found"),
        (b"{ not json", "invalid JSON at line 1"),
        (b"[1, 2]", "expected a JSON object, got list"),
        (b"\xff\xfe\x00garbage", "not UTF-8"),
        (b'{"schema": NaN}', "NaN is not JSON"),
        (b'{"schema": "fjm-verify/certificate/3", "x": 1e999}', "x is a number beyond"),
        (b"[" * 5000 + b"]" * 5000, "nested 5000 levels deep"),
        (b'{"a": 1, "a": 2}', "the key 'a' appears twice"),
        (b'{"schema": "fjm-verify/certificate/3"}', "malformed certificate: verdict: missing"),
    ],
)
def test_load_certificate_errors_name_the_file(tmp_path, content, pattern):
    p = tmp_path / "old" / "certificate.json"
    if content is not None:
        p.parent.mkdir()
        p.write_bytes(content)
    with pytest.raises(BaselineError, match=pattern) as info:
        load_certificate(p)
    assert str(info.value).startswith(f"{p}: ")
    assert "\n" not in str(info.value)


def test_load_certificate_of_a_directory(tmp_path):
    with pytest.raises(BaselineError, match="directory"):
        load_certificate(tmp_path)


def test_a_duplicate_key_in_a_certificate_is_refused(tmp_path):
    text = CT_QUICK.read_text(encoding="utf-8")
    p = tmp_path / "c.json"
    p.write_text(text.replace('"verdict": "certified"',
                              '"verdict": "certified", "verdict": "not-certified"', 1))
    with pytest.raises(BaselineError, match="'verdict' appears twice"):
        load_certificate(p)


def test_huge_integers_are_refused_not_computed_with(tmp_path):
    data = raw()
    data["provenance"]["seed"] = 10 ** 30
    with pytest.raises(BaselineError, match=r"provenance\.seed: expected an integer"):
        load_certificate(_write(tmp_path, data))


# ---------------------------------------------------------------- comparisons


def test_identical_passes_with_everything_unchanged(base):
    decision = compare(base, make_cert())
    assert decision.passed
    assert decision.regressions == () and decision.improvements == ()
    assert decision.tolerated == ()
    assert _metrics(decision.unchanged) == {
        "verdict", "lyapunov.d_z", "lyapunov.R_z", "simulation.worst.ratio_to_d_z",
    } | _margins(base)
    assert "checks.assumption-2.margin" in _margins(base)
    assert [c.metric for c in decision.changes][0] == "verdict"
    assert decision.spec_name == "single_link_ct"


def test_floating_point_noise_is_unchanged(base):
    decision = compare(base, with_guarantee(base, d_z=0.2 * (1 + 1e-12)))
    assert decision.passed
    assert "lyapunov.d_z" in _metrics(decision.unchanged)


def test_improved(base):
    new = with_guarantee(base, d_z=0.1, R_z=0.05)           # -50 %
    new = with_check(new, "assumption-2", margin=0.75)      # +50 %
    new = with_ratio(new, 0.4)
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
        ("lyapunov.d_z", lambda c: with_guarantee(c, d_z=0.21), 5.0),
        ("lyapunov.R_z", lambda c: with_guarantee(c, R_z=0.105), 5.0),
        ("checks.assumption-4.margin", lambda c: with_check(c, "assumption-4", margin=1.9),
         -5.0),
        ("simulation.worst.ratio_to_d_z", lambda c: with_ratio(c, 0.525), 5.0),
    ],
)
def test_regressed_within_and_beyond_the_tolerance(base, metric, mutate, pct):
    new = mutate(base)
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


def test_margin_shrinking_is_relative_to_the_absolute_old_margin(base):
    # A check that fails in both, by more now: margin -0.2 -> -0.3 is 50 % worse.
    old = not_certified(with_check(base, "assumption-2", margin=-0.2))
    new = with_check(old, "assumption-2", margin=-0.3)
    decision = compare(old, new, 40.0)
    (reg,) = decision.regressions
    assert reg.metric == "checks.assumption-2.margin"
    assert reg.change_pct == pytest.approx(-50.0, rel=1e-9)
    assert compare(old, new, 60.0).passed


def test_flipped_check_is_a_regression_whatever_the_tolerance(base):
    new = not_certified(with_check(base, "assumption-3", margin=-0.01), "assumption-3 fails")
    decision = compare(base, new, 1e6)
    assert not decision.passed
    assert _metrics(decision.regressions) == {"verdict", "checks.assumption-3.holds"}
    flip = next(r for r in decision.regressions if r.metric == "checks.assumption-3.holds")
    assert (flip.old, flip.new, flip.change_pct) == (True, False, None)
    assert "held in the baseline and fails now" in flip.message
    assert "(33)" in flip.message
    verdict = next(r for r in decision.regressions if r.metric == "verdict")
    assert verdict.message == ("verdict fell: certified -> not-certified: "
                               "[quick run: reduced samples] assumption-3 fails")
    assert exit_code(new.verdict, decision) == 1


def test_check_that_now_holds_is_an_improvement(base):
    old = not_certified(with_check(base, "assumption-2", margin=-0.1))
    decision = compare(old, base)
    assert decision.passed
    assert {"verdict", "checks.assumption-2.margin"} <= _metrics(decision.improvements)


def test_disappeared_check_is_a_regression(base):
    decision = compare(base, without_check(base, "assumption-4"), 50.0)
    assert not decision.passed
    (reg,) = decision.regressions
    assert reg.metric == "checks.assumption-4"
    assert "missing" in reg.message


def test_new_check_is_a_note_not_a_regression(base):
    extra = check("extra-check", "an added check", "(99)", True, 0.2, 1.0, "<", "exact", "ok")
    decision = compare(base, with_checks(base, extra))
    assert decision.passed
    assert any("extra-check" in n and "new" in n for n in decision.notes)


def test_lost_lyapunov_and_simulation_sections_are_regressions(base):
    new = base.model_copy(update={"lyapunov": None, "simulation": None})
    decision = compare(base, new, 99.0)
    assert _metrics(decision.regressions) == {
        "lyapunov.d_z", "lyapunov.R_z", "simulation.worst.ratio_to_d_z"}
    assert any("it has no Lyapunov result now" in r.message for r in decision.regressions)
    # and a d_z that became null (no finite bound) is lost as well
    new = with_guarantee(base, d_z=None)
    (reg,) = compare(base, new).regressions
    assert reg.metric == "lyapunov.d_z" and "the new certificate has no value" in reg.message
    # the other way round is an improvement
    assert "lyapunov.d_z" in _metrics(compare(new, base).improvements)


def test_an_infinite_bound_that_becomes_finite_is_an_improvement(base):
    old = with_guarantee(base, d_z=math.inf)
    decision = compare(old, base)
    (dz,) = [c for c in decision.changes if c.metric == "lyapunov.d_z"]
    assert (dz.status, dz.old, dz.new, dz.change_pct) == ("improved", math.inf, 0.2, -math.inf)
    assert compare(old, old).passed


def test_growth_from_zero_is_an_infinite_change(base):
    old = with_ratio(base, 0.0)
    (reg,) = compare(old, with_ratio(old, 0.1), 1000.0).regressions
    assert reg.change_pct == math.inf


def test_quick_against_full_gives_a_note(base):
    full = make_cert(quick=False)
    decision = compare(full, base)
    assert any("--quick" in n and "full" in n for n in decision.notes)
    assert not any("--quick" in n for n in compare(full, full).notes)


def test_other_seed_and_method_give_notes(base):
    alpha = base.constants.alpha.model_copy(update={"method": "rigorous"})
    new = base.model_copy(update={
        "provenance": base.provenance.model_copy(update={"seed": 8}),
        "constants": base.constants.model_copy(update={"alpha": alpha})})
    notes = compare(base, new).notes
    assert any("seeds differ (baseline 1, new 8)" in n for n in notes)
    assert any("alpha" in n and "rigorous" in n for n in notes)


def test_compare_is_pure(base):
    new = with_guarantee(base, d_z=0.3)
    snap_old, snap_new = base.to_json(), new.to_json()
    first = compare(base, new)
    assert compare(base, new) == first
    assert base.to_json() == snap_old and new.to_json() == snap_new


def test_check_baseline_before_the_run(base):
    gate.check_baseline(base, "single_link_ct", "old.json")
    with pytest.raises(BaselineError, match=r"old\.json.*'single_link_ct'.*'other'"):
        gate.check_baseline(base, "other", "old.json")


def test_weaker_evidence_is_a_regression():
    """The same numbers on weaker evidence (proven -> probabilistic) do not pass the gate."""
    old = with_evidence(make_cert(), "proven")
    new = with_evidence(make_cert(), "probabilistic")
    decision = compare(old, new)
    assert not decision.passed
    assert "evidence" in _metrics(decision.regressions)
    assert "checks.assumption-2.evidence" in _metrics(decision.regressions)
    (row,) = [r for r in decision.regressions if r.metric == "evidence"]
    assert row.message == "evidence: weakened from proven to probabilistic"
    assert compare(new, old).passed   # stronger evidence is an improvement


def test_the_real_certificates_compare_as_expected():
    """The seed against the certified single-link arm: other specs; each with itself: equal."""
    with pytest.raises(BaselineError, match="'seed_2link'.*'single_link_ct'"):
        compare(seed_quick(), ct_quick())
    for cert in (seed_quick(), ct_quick()):
        decision = compare(cert, cert)
        assert decision.passed and {c.status for c in decision.changes} == {"unchanged"}
    # the seed has no finite bound (condition (54) fails): d_z is infinite on both sides,
    # unchanged; the ratio to it is not applicable (null): no ratio row
    changes = compare(seed_quick(), seed_quick()).changes
    (dz,) = [c for c in changes if c.metric == "lyapunov.d_z"]
    assert dz.status == "unchanged" and dz.old == dz.new == math.inf
    assert "simulation.worst.ratio_to_d_z" not in _metrics(changes)


def test_the_test_certificates_are_certificates_the_tool_could_write():
    for cert in (make_cert(), not_certified(with_check(make_cert(), "assumption-2",
                                                      margin=-0.1))):
        assert revalidated(cert) == cert


def _flip_to_holding(d: dict[str, Any], cid: str) -> None:
    chk = next(c for c in d["checks"] if c["id"] == cid)
    chk["holds"] = True


@pytest.mark.parametrize(("path", "edit", "pattern"), [
    # a check that holds while its own margin says it fails
    (SEED_QUICK, lambda d: _flip_to_holding(d, "assumption-2"),
     r"holds while its margin .* says it fails"),
    # a NaN where a check states a number: it would hide a margin from the comparison
    (CT_QUICK, lambda d: d["checks"][0].update(value="NaN", margin="NaN"), r"value is NaN"),
    # the verdict's evidence is the weakest of the checks that hold, not what an editor likes
    (CT_QUICK, lambda d: d.update(evidence="proven"),
     r"evidence 'proven' is not the weakest evidence of the checks that hold"),
    (CT_QUICK, lambda d: d.update(evidence=None), r"is not the weakest evidence"),
    # every part is written (null when not computed): a missing one is not read as absent
    (CT_QUICK, lambda d: d.pop("lyapunov"), r"lyapunov: missing"),
    (CT_QUICK, lambda d: d["checks"][0].pop("evidence"), r"evidence: missing"),
    (SEED_QUICK, lambda d: d.update(reason="fails: nothing much"),
     r"the reason does not name the failing checks"),
    (CT_QUICK, lambda d: d["provenance"].update(seed=-5), r"provenance\.seed"),
    (CT_QUICK, lambda d: d["checks"][4].update(eps=-1.0), r"eps -1\.0 is negative"),
    # a certified verdict has a finite ultimate bound (condition (54) holds): a hand-edited
    # baseline with d_z = Infinity was read, and 'improved' by any finite one (hostile test)
    (CT_QUICK, lambda d: d["lyapunov"].update(d_z="Infinity", R_z="Infinity"),
     r"verdict 'certified' without a finite d_z and R_z"),
])
def test_a_certificate_that_contradicts_itself_is_refused(path, edit, pattern):
    data = raw(path)
    edit(data)
    with pytest.raises(BaselineError, match=pattern):
        parse_certificate(data, "c.json")


def test_an_unterminated_string_of_escaped_quotes_is_refused_promptly(tmp_path):
    """The depth scan before parsing is linear: a string of 200,000 escaped quotes that never
    ends (the pattern that made the old scan quadratic) is refused as invalid JSON."""
    bad = tmp_path / "quotes.json"
    bad.write_text('{"a": "' + '\\"' * 200_000, encoding="utf-8")
    with pytest.raises(BaselineError, match="not a certificate: invalid JSON"):
        load_certificate(bad)


def test_a_larger_eps_is_weaker_evidence_whatever_the_margin():
    """Fewer samples: eps 20x larger and the sampled margin larger (fewer points tried). The
    gate called this 'improved' and passed (hostile test); now the weaker probabilistic claim
    is a regression, its margin is not compared (a note says why), and the reverse (more
    samples, a smaller sampled margin) passes as strengthened evidence."""
    base = ct_quick()
    eps = base.find("bounding-rho1").eps
    few = with_check(base, "bounding-rho1", margin=0.2, eps=20 * eps)
    decision = compare(base, few)
    assert not decision.passed
    assert _metrics(decision.regressions) == {"checks.bounding-rho1.eps"}
    assert "checks.bounding-rho1.margin" not in _metrics(decision.changes)
    assert any("bounding-rho1" in n and "not compared" in n for n in decision.notes)
    back = compare(few, base)
    assert back.passed and "checks.bounding-rho1.eps" in _metrics(back.improvements)
    # the same eps: margins compare as before
    same = compare(base, with_check(base, "bounding-rho1", margin=0.05))
    assert _metrics(same.regressions) == {"checks.bounding-rho1.margin"}
