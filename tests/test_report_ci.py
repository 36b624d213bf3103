"""CI outputs: JUnit XML, markdown summary and diff table, GitHub annotations, colour rules."""

from __future__ import annotations

import io
import re
import shlex
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from certs import (
    make_cert,
    not_certified,
    seed_quick,
    with_check,
    with_guarantee,
    without_check,
)

from fjm_verify.gate import compare
from fjm_verify.report import FORMATS, ReportContext, github, junit, markdown, render
from fjm_verify.results import Certificate


@pytest.fixture
def certified() -> Certificate:
    """The certified single-link arm, --quick (tests/certs.py: margins 0.5 / 1.0 / 2.0)."""
    return make_cert()


@pytest.fixture
def full() -> Certificate:
    """The same, as if run without --quick."""
    return make_cert(quick=False)


@pytest.fixture
def failing() -> Certificate:
    """assumption-3 fails (margin -0.25), quick run, a message with characters to escape."""
    cert = with_check(make_cert(), "assumption-3", margin=-0.25,
                      message="lambda_E2 = -1.25, needs > -1: 100% off, a: b\nrepair it")
    cert = not_certified(cert, "assumption-3 (33) fails")
    return cert.model_copy(update={
        "repairs": ["raise the nominal rotor inertia J̄ to within 20 % of J"]})


# ---------------------------------------------------------------- JUnit


def _parse(text: str) -> ET.Element:
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    return ET.fromstring(text.encode("utf-8"))


def test_junit_all_pass_counts(certified):
    root = _parse(junit.junit_xml(certified))
    assert root.tag == "testsuites"
    (suite,) = root.findall("testsuite")
    assert suite.get("name") == "single_link_ct"
    cases = suite.findall("testcase")
    # every check plus the verdict
    ids = [c.id for c in certified.checks]
    assert [c.get("name") for c in cases] == [*ids, "verdict"]
    assert ids[:3] == ["assumption-2", "assumption-3", "assumption-4"]
    assert {c.get("classname") for c in cases} == {"fjm-verify.single_link_ct"}
    n = str(len(ids) + 1)
    assert suite.get("tests") == n and suite.get("failures") == "0"
    assert root.get("tests") == n and root.get("failures") == "0"
    assert suite.findall(".//failure") == []
    assert suite.get("timestamp") == certified.provenance.timestamp


def test_junit_failing_check(failing):
    suite = _parse(junit.junit_xml(failing)).find("testsuite")
    assert suite is not None
    assert suite.get("tests") == str(len(failing.checks) + 1) and suite.get("failures") == "2"
    fails = {c.get("name"): c.find("failure") for c in suite.findall("testcase")
             if c.find("failure") is not None}
    assert set(fails) == {"assumption-3", "verdict"}
    f = fails["assumption-3"]
    assert f.get("message") == failing.find("assumption-3").message
    text = f.text or ""
    for needle in ("(33)", "-1.25", "-1.0", "-0.25", "limit:", "value:", "evidence: proven"):
        assert needle in text
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["quick"] == "true" and props["verdict"] == "not-certified"
    assert props["schema"] == "fjm-verify/certificate/3"
    assert props["simulation_skipped"] == "false"
    verdict = fails["verdict"]
    assert verdict.get("message") == "[quick run: reduced samples] assumption-3 (33) fails"


def test_junit_regressions_become_testcases(certified):
    new = with_check(with_guarantee(certified, d_z=0.3), "assumption-2", margin=0.4)
    decision = compare(certified, new)
    suite = _parse(junit.junit_xml(new, decision)).find("testsuite")
    assert suite is not None
    names = [c.get("name") for c in suite.findall("testcase")]
    assert "regression:lyapunov.d_z" in names
    assert "regression:checks.assumption-2.margin" in names
    assert suite.get("tests") == str(len(names)) == str(len(new.checks) + 1 + 2)
    assert suite.get("failures") == "2"


def test_junit_survives_control_characters(certified):
    cert = not_certified(with_check(certified, "assumption-2", holds=False,
                                    message="bad\x00byte\x1b[31m & <tag>"))
    root = _parse(junit.junit_xml(cert))
    msg = root.find(".//failure").get("message")  # type: ignore[union-attr]
    assert "<tag>" in msg and "&" in msg and "\x00" not in msg


# ---------------------------------------------------------------- markdown


def test_summary_contains_every_check_and_the_verdict(failing):
    text = markdown.summary(failing)
    for chk in failing.checks:
        assert f"`{chk.id}`" in text
    assert "NOT CERTIFIED" in text
    assert "quick run" in text
    assert "d̄_z" in text and "| lyapunov | 0.1 | 0.2 |" in text
    assert "Worst simulated case: max ||z|| / d̄_z = 0.5." in text
    assert failing.repairs[0] in text
    # a failing check's message is listed, flattened onto one line
    assert "needs > -1: 100% off, a: b repair it" in text
    # table rows: header + separator + one per check
    rows = [ln for ln in text.splitlines() if ln.startswith("| `")]
    assert len(rows) == len(failing.checks)


def test_summary_of_the_real_seed_certificate():
    cert = seed_quick()
    text = markdown.summary(cert)
    assert text.startswith("## fjm-verify: seed_2link: NOT CERTIFIED (quick run: fewer samples")
    assert f"\n{cert.reason_line()}\n" in text
    assert "Spec `specs/seed_2link.yaml` (sha256 `1e5c5bf4cd83`)" in text
    for chk in cert.failing:
        assert f"- `{chk.id}`: " in text
    # condition (54) fails: no finite bound, shown as a dash, never as a number
    assert "| lyapunov | — | — | — |" in text
    assert "max ||z|| / d̄_z = —." in text


def test_summary_with_decision_includes_the_diff(certified):
    new = with_guarantee(certified, d_z=0.3)
    text = markdown.summary(new, compare(certified, new))
    assert "Gate failed" in text and "`lyapunov.d_z`" in text and "+50 %" in text


def test_verdict_line_never_hides_quick(full):
    assert "quick" not in markdown.verdict_line(full)
    quick = full.model_copy(update={"quick": True})
    assert "quick run" in markdown.verdict_line(quick)
    assert markdown.verdict_line(full).startswith("single_link_ct: CERTIFIED (probabilistic")


def test_verdict_line_says_the_simulation_was_not_run(full):
    skipped = full.model_copy(update={"simulation_skipped": True})
    assert markdown.verdict_line(skipped).endswith(
        "[simulation not run (--no-simulate): the guarantee was not tested]")
    assert "simulation not run" not in markdown.verdict_line(full)


def test_diff_table(certified):
    new = with_guarantee(certified, d_z=0.3, R_z=0.09)   # d_z +50 %: regression; R_z -10 %
    new = with_check(new, "assumption-2", margin=0.49)    # -2 %: tolerated with 5 %
    decision = compare(certified, new, 5.0)
    text = markdown.diff_table(decision)
    lines = text.splitlines()
    header = next(i for i, ln in enumerate(lines) if ln.startswith("| Metric"))
    assert lines[header] == "| Metric | Old | New | Change | Status |"
    body = [ln for ln in lines[header + 2:] if ln.startswith("|")]
    assert len(body) == len(decision.changes)
    by_metric = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]]
                 for ln in body}
    assert by_metric["`lyapunov.d_z`"] == ["0.2", "0.3", "+50 %", "REGRESSED"]
    assert by_metric["`lyapunov.R_z`"] == ["0.1", "0.09", "-10 %", "improved"]
    assert by_metric["`checks.assumption-2.margin`"][3] == "within tolerance"
    assert by_metric["`verdict`"] == ["certified", "certified", "—", "unchanged"]
    assert "Gate failed" in lines[-1] and "tolerance 5 %" in lines[-1]


def test_diff_table_flip_and_missing(certified):
    new = not_certified(with_check(certified, "assumption-2", margin=-0.1))
    new = without_check(new, "assumption-4")
    text = markdown.diff_table(compare(certified, new))
    assert "| `checks.assumption-2.holds` | holds | fails | — | REGRESSED |" in text
    assert "| `checks.assumption-4` | holds | absent | — | REGRESSED |" in text


def test_diff_table_passed(certified):
    text = markdown.diff_table(compare(certified, make_cert()))
    assert "Gate passed" in text and "REGRESSED" not in text


# ---------------------------------------------------------------- GitHub annotations


def test_escaping_rules():
    assert github.escape_data("100%\r\nnext: a,b") == "100%25%0D%0Anext: a,b"
    assert github.escape_property("100%\r\nnext: a,b") == "100%25%0D%0Anext%3A a%2Cb"
    # % first, so an escape sequence in the text is not unescaped by the runner
    assert github.escape_data("%0A") == "%250A"


def test_annotations_for_failing_checks(failing):
    lines = github.annotations(failing, "specs/arm.yaml")
    assert len(lines) == 1
    (line,) = lines
    assert line.startswith("::error file=specs/arm.yaml,title=assumption-3::")
    message = line.split("::", 2)[2]
    assert "\n" not in line and "\r" not in line
    assert "100%25 off, a: b%0Arepair it" in message
    assert "(33)" in message and "[quick run]" in message


def test_annotations_of_the_real_seed_certificate():
    cert = seed_quick()
    lines = github.annotations(cert, "specs/seed_2link.yaml")
    assert [ln.split("title=")[1].split("::")[0] for ln in lines] == [c.id for c in cert.failing]
    assert all(ln.endswith("[quick run]") for ln in lines)


def test_annotation_properties_are_escaped(failing):
    cert = with_check(failing, "assumption-3", id="odd:id,x")
    (line,) = github.annotations(cert, "specs\\odd,name.yaml")
    assert line.startswith("::error file=specs/odd%2Cname.yaml,title=odd%3Aid%2Cx::")


def test_annotations_certified_is_silent_and_verdict_explained(full):
    assert github.annotations(full, "specs/arm.yaml") == []
    cert = not_certified(full, "SDP solver status inaccurate")
    (line,) = github.annotations(cert, "specs/arm.yaml")
    assert line == "::error file=specs/arm.yaml,title=verdict::SDP solver status inaccurate"
    # the verdict line of a quick run says it once, through the reason line
    quick = cert.model_copy(update={"quick": True})
    (line,) = github.annotations(quick, "specs/arm.yaml")
    assert line.endswith("::[quick run: reduced samples] SDP solver status inaccurate")


def test_annotations_for_regressions(certified):
    new = with_guarantee(certified, R_z=0.2)
    lines = github.annotations(new, "specs/arm.yaml", compare(certified, new))
    (line,) = lines
    assert line.startswith("::error file=specs/arm.yaml,title=regression lyapunov.R_z::")
    assert "0.1" in line and "0.2" in line


# ---------------------------------------------------------------- the reporter interface


def test_each_ci_reporter_renders_through_the_interface(certified, failing):
    new = with_guarantee(certified, R_z=0.2)
    decision = compare(certified, new)
    context = ReportContext(decision=decision, spec_path="specs/arm.yaml")
    assert {"table", "junit", "markdown", "annotations"} <= set(FORMATS)
    assert render("markdown", new, context) == markdown.summary(new, decision)
    assert render("junit", new, context) == junit.junit_xml(new, decision)
    assert render("annotations", new, context) == "\n".join(
        github.annotations(new, "specs/arm.yaml", decision))
    # without a spec path the annotations point at the certificate's spec
    lines = str(render("annotations", failing)).splitlines()
    assert lines and all(ln.startswith("::error file=specs/single_link_ct.yaml,") for ln in lines)
    assert render("annotations", certified) == ""


def test_the_table_renders_through_the_interface(certified):
    from fjm_verify.report.table import render_table

    plain = render("table", certified, ReportContext())
    assert plain == render_table(certified) and "\033[" not in plain
    coloured = render("table", certified, ReportContext(colour=True))
    assert coloured == render_table(certified, colour=True)
    assert coloured.startswith("\033[1;32mfjm-verify single_link_ct: CERTIFIED")


def test_append_step_summary(tmp_path):
    target = tmp_path / "summary.md"
    target.write_text("previous step\n", encoding="utf-8")
    env = {"GITHUB_STEP_SUMMARY": str(target)}
    assert github.append_step_summary("## one", env) == target
    assert github.append_step_summary("## two\n", env) == target
    text = target.read_text(encoding="utf-8")
    assert text.startswith("previous step\n")
    assert text.index("## one") < text.index("## two")


def test_append_step_summary_unset_does_nothing(tmp_path):
    assert github.append_step_summary("x", {}) is None
    assert github.append_step_summary("x", {"GITHUB_STEP_SUMMARY": ""}) is None
    assert list(tmp_path.iterdir()) == []


def test_append_step_summary_unwritable(tmp_path):
    env = {"GITHUB_STEP_SUMMARY": str(tmp_path / "missing-dir" / "summary.md")}
    with pytest.raises(github.OutputError, match="missing-dir") as info:
        github.append_step_summary("x", env)
    assert info.value.exit_code == 3


# ---------------------------------------------------------------- colour and progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Closed:
    def isatty(self) -> bool:
        raise ValueError("I/O operation on closed file")


@pytest.mark.parametrize(
    ("tty", "env", "colour", "progress"),
    [
        (True, {}, True, True),
        (False, {}, False, False),
        (True, {"CI": "true"}, False, False),
        (True, {"CI": "1"}, False, False),
        (True, {"GITHUB_ACTIONS": "true"}, False, False),
        (True, {"NO_COLOR": "1"}, False, True),
        (True, {"NO_COLOR": ""}, True, True),     # no-color.org: empty means unset
        (True, {"CI": "false"}, True, True),
        (True, {"TERM": "dumb"}, False, False),
    ],
)
def test_colour_and_progress_rules(tty, env, colour, progress):
    stream = _Tty() if tty else io.StringIO()
    assert github.colour_enabled(stream, env) is colour
    assert github.progress_enabled(stream, env) is progress


def test_colour_off_for_odd_streams():
    assert github.colour_enabled(_Closed(), {}) is False
    assert github.colour_enabled(object(), {}) is False


# ---------------------------------------------------------------- workflow and pre-commit hook

ROOT = Path(__file__).resolve().parents[1]
WORKFLOW = ROOT / ".github" / "workflows" / "fjm-verify.yml"
HOOKS = ROOT / ".pre-commit-hooks.yaml"
#: The options the CLI contract promises (docs/ci.md).
CLI_OPTIONS = {"--baseline", "--max-regression", "--junit", "--summary", "--quick", "--out",
               "--seed", "--format", "--quiet"}


def _verify_script() -> str:
    wf = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    steps = wf["jobs"]["verify"]["steps"]
    (step,) = [s for s in steps if "fjm-verify" in s.get("run", "") and "for spec" in s["run"]]
    return str(step["run"])


def test_precommit_hook():
    (hook,) = yaml.safe_load(HOOKS.read_text(encoding="utf-8"))
    assert hook["id"] == "fjm-verify" and hook["language"] == "python"
    entry = shlex.split(hook["entry"])
    assert entry[0] == "fjm-verify" and "--quick" in entry
    assert {o for o in entry if o.startswith("--")} <= CLI_OPTIONS
    files = re.compile(hook["files"])
    assert files.search("specs/arm.yaml") and files.search("specs/arm.yml")
    assert not files.search("docs/arm.yaml") and not files.search("specs/arm.json")


def test_workflow_shape():
    wf = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    triggers = wf[True]  # YAML 1.1 reads the key `on` as true
    assert "pull_request" in triggers
    steps = wf["jobs"]["verify"]["steps"]
    uses = [s.get("uses", "") for s in steps]
    python = next(s for s in steps if s.get("uses", "").startswith("actions/setup-python"))
    assert str(python["with"]["python-version"]) == "3.11"
    base = [s for s in steps if s.get("uses", "").startswith("actions/checkout")
            and s.get("with", {}).get("path") == "base-src"]
    assert base and "base.sha" in base[0]["with"]["ref"]
    upload = next(s for s in steps if s.get("uses", "").startswith("actions/upload-artifact"))
    assert upload["if"] == "always()" and "reports/" in upload["with"]["path"]
    assert any(u.startswith("actions/checkout") for u in uses)
    script = _verify_script()
    options = set(re.findall(r"(?<![\w-])--[a-z][a-z-]+", script))
    assert options <= CLI_OPTIONS, options - CLI_OPTIONS


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_workflow_script_logic(tmp_path):
    """Run the workflow's shell step against a stand-in fjm-verify that logs its calls."""
    for d in ("specs", "base-src/specs", "bin"):
        (tmp_path / d).mkdir(parents=True)
    for f in ("specs/kept.yaml", "specs/worse.yml", "specs/added.yaml",
              "base-src/specs/kept.yaml", "base-src/specs/worse.yml",
              "base-src/specs/removed.yaml"):
        (tmp_path / f).write_text("name: x\n", encoding="utf-8")
    fake = tmp_path / "bin" / "fjm-verify"
    fake.write_text(
        "#!/usr/bin/env bash\n"
        'echo "$* GHA=${GITHUB_ACTIONS-unset}" >> "$FAKE_LOG"\n'
        'out=; prev=; for a in "$@"; do [[ $prev == --out ]] && out=$a; prev=$a; done\n'
        'mkdir -p "$out" && echo "{}" > "$out/certificate.json"\n'
        'case "$1" in specs/worse.yml) exit 1;; esac\n'
        "exit 0\n",
        encoding="utf-8",
    )
    fake.chmod(0o755)
    log = tmp_path / "calls.log"
    env = {"PATH": f"{fake.parent}:/usr/bin:/bin", "FAKE_LOG": str(log),
           "GITHUB_ACTIONS": "true", "FJM_MAX_REGRESSION": "0"}
    # GitHub runs `shell: bash` steps as `bash --noprofile --norc -eo pipefail`
    proc = subprocess.run(["bash", "--noprofile", "--norc", "-eo", "pipefail", "-c",
                           _verify_script()], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 1, proc.stderr     # the worst code over all specs
    calls = log.read_text(encoding="utf-8").splitlines()
    by_spec = {c.split()[0]: c for c in calls}
    assert set(by_spec) == {"base-src/specs/kept.yaml", "base-src/specs/worse.yml",
                            "specs/kept.yaml", "specs/worse.yml", "specs/added.yaml"}
    for name in ("kept.yaml", "worse.yml"):
        stem = name.split(".")[0]
        assert "--quick" in by_spec[f"base-src/specs/{name}"]
        assert by_spec[f"base-src/specs/{name}"].endswith("GHA=unset")
        run = by_spec[f"specs/{name}"]
        assert f"--baseline base/{stem}/certificate.json" in run and "--quick" in run
        assert f"--junit reports/{stem}/junit.xml" in run
        assert f"--summary reports/{stem}/summary.md" in run and run.endswith("GHA=true")
    assert "--baseline" not in by_spec["specs/added.yaml"]
    assert "removed.yaml is removed" in proc.stdout
    assert "added.yaml is new" in proc.stdout


def test_cli_accepts_the_ci_options():
    from fjm_verify.cli import main

    verify = main.commands["verify"]
    names = {opt for p in verify.params for opt in getattr(p, "opts", ())}
    assert CLI_OPTIONS <= names
    assert "diff" in main.commands
    # pre-commit passes every changed spec to one call
    (spec_arg,) = [p for p in verify.params if p.param_type_name == "argument"]
    assert spec_arg.nargs == -1


def test_quick_notice_is_not_repeated(certified):
    """The reason line states the quick run; the verdict line does not say it twice."""
    assert markdown.verdict_line(certified).count("quick") == 1
    # the summary heading always says it, whatever the reason
    heading = markdown.summary(certified).splitlines()[0]
    assert heading.startswith("## fjm-verify: single_link_ct: CERTIFIED (probabilistic")
    assert "(quick run: fewer samples and scenarios; not a release certificate)" in heading


def test_an_invalid_spec_is_annotated_under_github_actions(tmp_path, monkeypatch):
    """Exit 2 on an invalid spec prints one ::error per problem with its file and line (the
    spec's problems were only on stderr, so a pull request showed none of them)."""
    from click.testing import CliRunner

    from fjm_verify.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("format: fjm-verify/spec/1\nname: x\nrobot: 3\n")
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    result = CliRunner().invoke(main, [str(bad), "-q"])
    assert result.exit_code == 2
    lines = [x for x in result.stdout.splitlines() if x.startswith("::error")]
    file = str(bad).replace(":", "%3A").replace(",", "%2C")
    assert f"::error file={file},line=3,title=invalid spec::robot: expected a mapping of " \
           "fields, got 3" in lines
    assert len(lines) == 2 and all(",line=" in x for x in lines)
    monkeypatch.delenv("GITHUB_ACTIONS")
    assert "::error" not in CliRunner().invoke(main, [str(bad), "-q"]).stdout
