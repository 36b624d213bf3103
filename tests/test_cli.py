"""The command line: exit codes, messages, the certificate contract, determinism."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from fjm_verify.cli import main

ROOT = Path(__file__).resolve().parent.parent
SEED = ROOT / "specs" / "seed_2link.yaml"
INVALID = ROOT / "tests" / "data" / "invalid"


def _run(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed")
    result = _run([SEED, "--quick", "--quiet", "--out", out])
    return result, out


def test_seed_is_not_certified_and_says_why(seed_run):
    result, out = seed_run
    assert result.exit_code == 1
    assert "NOT-CERTIFIED" in result.output and "assumption-2" in result.output
    assert "What would repair it" in result.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["schema"] == "fjm-verify/certificate/3"
    assert cert["verdict"] == "not-certified" and cert["quick"] is True
    assert cert["simulation_skipped"] is False
    assert cert["reason"].startswith("fails: ")        # the quick run is a field, not a prefix
    assert "[quick run: reduced samples] fails: " in result.output
    ids = [c["id"] for c in cert["checks"]]
    for cid in ("assumption-2", "assumption-3", "assumption-4", "condition-54",
                "bounding-rho1", "bounding-rho2"):
        assert cid in ids
    for name in ("alpha", "rho_E1", "rho_E1_known_D", "lambda_E2", "rho_k"):
        entry = cert["constants"][name]
        assert {"value", "method", "witness", "samples"} <= set(entry)
    assert cert["spec"]["sha256"] and cert["provenance"]["seed"] == 1
    for key in ("lyapunov", "synthesis", "bounding"):
        assert key in cert
    lyap = cert["lyapunov"]
    for key in ("P1", "P2", "Q1", "Q2", "tau1", "rho_k", "gamma1", "gamma2", "gamma3",
                "eps_bar", "R_z", "d_z", "T_z", "solver"):
        assert key in lyap
    assert cert["repairs"]


def test_default_run_simulates_and_reports_the_search(seed_run):
    """The simulation stage is part of the default run: section, check, figures."""
    _, out = seed_run
    cert = json.loads((out / "certificate.json").read_text())
    sim = cert["simulation"]
    for key in ("scenarios", "integrator", "methods", "worst", "baseline", "monitors"):
        assert key in sim
    assert {"sigma", "x0", "max_z_after_T_z", "ratio_to_d_z", "t_entry"} <= set(sim["worst"])
    counted = sum(m["count"] for m in sim["methods"].values())
    assert sim["scenarios"] == counted >= 32
    assert sim["statuses"] == {"ok": sim["scenarios"]}
    assert sim["integrator"]["options"]["time_limit"] is None       # no clock in the result
    check = next(c for c in cert["checks"] if c["id"] == "simulation-uub")
    # the seed has no finite guarantee (condition (54) fails): there is no ball to test
    assert check["holds"] is False and "no finite ultimate bound" in check["message"]
    assert sim["baseline"]["reproduces"] is False and "NOT reproduce" in sim["baseline"]["verdict"]
    # the computed-torque variant of the same design does reproduce section V's claim
    (var,) = sim["baseline_variants"]
    assert var["structure"] == "computed-torque+robust" and var["reproduces"] is True
    assert var["robust"]["steady_state_error"] < var["baseline"]["steady_state_error"]
    for fig in ("comparison", "worst_z", "V", "violation"):
        assert fig in cert["figures"]
    assert "wall_s" not in json.dumps(sim)


def test_no_simulate_leaves_the_certificate_analytic(tmp_path):
    result = _run([SEED, "--quick", "--quiet", "--no-simulate", "--format", "json", "--out",
                   tmp_path])
    assert result.exit_code == 1
    cert = json.loads((tmp_path / "certificate.json").read_text())
    assert cert["simulation"] is None        # schema 3: null, not absent
    assert all(c["id"] != "simulation-uub" for c in cert["checks"])
    assert cert["simulation_skipped"] is True
    assert "simulation not run (--no-simulate)" in result.output


def test_same_spec_and_seed_give_the_same_certificate(seed_run, tmp_path):
    _, out = seed_run
    again = _run([SEED, "--quick", "--quiet", "--out", tmp_path])
    assert again.exit_code == 1
    a = json.loads((out / "certificate.json").read_text())
    b = json.loads((tmp_path / "certificate.json").read_text())
    for cert in (a, b):
        del cert["provenance"]["timestamp"]
        del cert["provenance"]["command"]
    assert a == b


def test_invalid_spec_exit_2_with_file_and_field_no_traceback(tmp_path):
    bad = INVALID / "problems_in_every_section.yaml"
    result = CliRunner().invoke(main, [str(bad), "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert str(bad) in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "certificate.json").exists()


def test_missing_file_is_a_clear_error(tmp_path):
    result = CliRunner().invoke(main, [str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2 and "cannot read" in result.output


def test_schema_command_prints_json():
    result = _run(["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert "properties" in schema and "robot" in schema["properties"]


def test_schema_of_the_certificate_validates_real_certificates():
    import jsonschema
    from certs import CT_QUICK, SEED_QUICK, raw

    result = _run(["schema", "--certificate"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert schema["$id"] == "fjm-verify/certificate/3"
    assert "verdict" in schema["required"] and "checks" in schema["properties"]
    validator = jsonschema.Draft202012Validator(schema)
    validator.check_schema(schema)
    for path in (CT_QUICK, SEED_QUICK):
        errors = list(validator.iter_errors(raw(path)))
        assert errors == [], (path, errors[:3])
    # and it refuses what the gate refuses
    for edit in (lambda d: d.update(verdict="maybe"), lambda d: d.update(extra=1),
                 lambda d: d["checks"][0].update(holds="yes"),
                 lambda d: d["lyapunov"].update(d_z="huge")):
        data = raw(CT_QUICK)
        edit(data)
        assert not validator.is_valid(data)
    help_text = _run(["schema", "--help"]).output
    assert "--certificate" in help_text and "certificate.json" in help_text


def test_help_documents_exit_codes():
    result = _run(["verify", "--help"])
    assert result.exit_code == 0
    for code in ("0", "1", "2", "3"):
        assert f"  {code}  " in result.output


def test_injection_in_a_spec_runs_nothing(tmp_path, monkeypatch):
    spec = tmp_path / "evil.yaml"
    text = SEED.read_text().replace("variation: 1 + 0.2*sin(t), rate: 0.2, biased",
                                    "variation: \"__import__('os').system('touch pwned')\", "
                                    "rate: 0.2, biased", 1)
    spec.write_text(text)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, [str(spec)])
    assert result.exit_code == 2
    assert not (tmp_path / "pwned").exists()


def test_baseline_of_another_spec_is_rejected(seed_run, tmp_path):
    _, out = seed_run
    other = json.loads((out / "certificate.json").read_text())
    other["spec"]["name"] = "another_robot"
    path = tmp_path / "base.json"
    path.write_text(json.dumps(other))
    result = CliRunner().invoke(main, [str(SEED), "--quick", "-q", "--out", str(tmp_path),
                                       "--baseline", str(path)])
    assert result.exit_code == 2 and "another_robot" in result.output


def test_diff_of_identical_certificates_passes_gate_but_keeps_verdict(seed_run):
    _, out = seed_run
    cert = out / "certificate.json"
    result = _run(["diff", cert, cert])
    assert "| metric" in result.output.lower() or "|" in result.output
    assert result.exit_code == 1  # the seed is not certified, whatever the comparison


def test_diff_reads_a_schema_2_certificate(tmp_path):
    from certs import SEED_QUICK, raw

    data = raw(SEED_QUICK)
    data.update(schema="fjm-verify/certificate/2", reason="[quick run: reduced samples] "
                + data["reason"])
    del data["simulation_skipped"]
    old = tmp_path / "v2.json"
    old.write_text(json.dumps(data).replace('"Infinity"', '"inf"'))
    result = _invoke(["diff", old, SEED_QUICK])
    assert result.exit_code == 1, result.output    # the seed is not certified
    assert "Gate passed" in result.output and "REGRESSED" not in result.output


@pytest.mark.parametrize(("content", "message"), [
    ('{"schema": "fjm-verify/certificate/1", "verdict": "certified"}',
     "written by an older fjm-verify; regenerate the baseline with this version"),
    ("{", "not a certificate: invalid JSON at line 1"),
    ('{"schema": "fjm-verify/certificate/3", "x": 1e999}', "beyond the range of floating"),
    ("[" * 5000, "nested 5000 levels deep"),
    (None, r"malformed certificate: checks[0] (assumption-2).holds: expected true or false"),
    ("", "not a certificate"),
])
def test_diff_of_a_broken_certificate_is_exit_2_naming_it(tmp_path, content, message):
    from certs import CT_QUICK, raw

    broken = tmp_path / "broken.json"
    if content is None:
        data = raw(CT_QUICK)
        data["checks"][0]["holds"] = "yes"
        content = json.dumps(data)
    broken.write_text(content)
    for args in ([broken, CT_QUICK], [CT_QUICK, broken]):
        result = _invoke(["diff", *args])
        assert result.exit_code == 2, result.output
        assert f"fjm-verify: error: {broken}: " in result.output
        assert message in result.output
        assert "Traceback" not in result.output and len(result.output.splitlines()) == 1


def test_baseline_regression_through_the_cli(fake_verify, tmp_path):
    """--baseline compares the stand-in certificate with a better baseline: exit 1, a diff
    table, the regression in the JUnit file and the summary."""
    from certs import CT_QUICK, raw

    data = raw(CT_QUICK)
    data["lyapunov"]["d_z"] /= 2             # the baseline had half the ultimate bound
    base = tmp_path / "base.json"
    base.write_text(json.dumps(data))
    junit, summary = tmp_path / "j.xml", tmp_path / "s.md"
    result = _invoke([LINK_CT, "--out", tmp_path / "o", "--format", "json", "-q",
                      "--baseline", base, "--junit", junit, "--summary", summary])
    assert result.exit_code == 1, result.output
    assert "| `lyapunov.d_z` |" in result.output and "+100 %" in result.output
    assert "regression:lyapunov.d_z" in junit.read_text()
    assert "Gate failed" in summary.read_text()


def test_reports_folder_default(tmp_path, monkeypatch):
    shutil.copy(SEED, tmp_path / "s.yaml")
    monkeypatch.chdir(tmp_path)
    # where the files go does not depend on the simulation; skip it to keep the suite fast
    result = CliRunner().invoke(main, ["s.yaml", "--quick", "-q", "--no-simulate"])
    assert result.exit_code == 1
    assert (tmp_path / "reports" / "seed_2link" / "certificate.json").exists()


# --------------------------------------------------------------------------------------------
# Exit codes that mean one thing each; every input checked before the work
# --------------------------------------------------------------------------------------------

LINK_CT = ROOT / "specs" / "single_link_ct.yaml"


def _fake_certificate(spec):
    """The real certified certificate (tests/data), as if of ``spec``: a stand-in result."""
    from certs import ct_quick

    cert = ct_quick()
    return cert.model_copy(update={
        "spec": cert.spec.model_copy(update={"path": str(spec.path), "name": spec.name,
                                             "sha256": spec.sha256}),
        "reason": "stand-in certificate of a CLI test"})


@pytest.fixture
def fake_verify(monkeypatch):
    """Replace the pipeline by a stand-in that records its calls (the CLI is under test)."""
    import fjm_verify.pipeline as pipeline

    calls = []

    def verify(spec, options, progress=None):
        calls.append(spec.name)
        if progress:
            progress("lyapunov: stand-in stage")
        return _fake_certificate(spec)

    monkeypatch.setattr(pipeline, "verify", verify)
    return calls


def _invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_an_internal_error_is_exit_3_naming_the_stage(monkeypatch, tmp_path):
    import fjm_verify.pipeline as pipeline

    def broken(spec, options, progress=None):
        progress("rho1: fitting")
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(pipeline, "verify", broken)
    result = _invoke([LINK_CT, "--out", tmp_path, "-q"])
    assert result.exit_code == 3
    assert "internal error in stage 'rho1': ZeroDivisionError: float division by zero" in \
        result.output
    assert "Traceback" not in result.output
    debug = _invoke([LINK_CT, "--out", tmp_path, "-q", "--debug"])
    assert debug.exit_code == 3 and "Traceback" in debug.output


@pytest.mark.parametrize("extra", [
    ["--out", "{file}/sub"],
    ["--summary", "{file}/s.md"],
    ["--junit", "{file}/j.xml"],
    ["--max-regression", "nan"],
    ["--baseline", "{deep}"],
])
def test_unusable_options_are_exit_2_before_any_work(fake_verify, tmp_path, extra):
    regular = tmp_path / "a-file"
    regular.write_text("x")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 5000)
    args = [a.format(file=regular, deep=deep) for a in extra]
    result = _invoke([LINK_CT, "-q", *(["--out", tmp_path / "o"] if "--out" not in args else []),
                      *args])
    assert result.exit_code == 2, result.output
    assert extra[0] in result.output or "not a certificate" in result.output
    assert fake_verify == []  # refused before the verification started
    assert "Traceback" not in result.output


def test_two_specs_of_one_name_into_one_folder_is_exit_2(fake_verify, tmp_path):
    twin = tmp_path / "twin.yaml"
    twin.write_text(LINK_CT.read_text())
    result = _invoke([LINK_CT, twin, "--out", tmp_path / "o", "-q"])
    assert result.exit_code == 2 and "both named 'single_link_ct'" in result.output
    assert fake_verify == []


def test_one_bad_spec_among_several_stops_before_any_work(fake_verify, tmp_path):
    bad = INVALID / "yaml_tag_bool.yaml"
    result = _invoke([LINK_CT, bad, "--out", tmp_path / "o", "-q"])
    assert result.exit_code == 2 and "yaml_tag_bool.yaml" in result.output
    assert fake_verify == []


def test_nan_tolerance_of_diff_is_exit_2(seed_run):
    _, out = seed_run
    cert = out / "certificate.json"
    result = _invoke(["diff", cert, cert, "--max-regression", "nan"])
    assert result.exit_code == 2 and "--max-regression" in result.output


def test_a_set_of_formats_replaces_the_earlier_set_whole(fake_verify, tmp_path):
    from fjm_verify.report import bundle

    out = tmp_path / "o"
    out.mkdir()
    for name in ("certificate.json", "certificate.html", "certificate.pdf"):
        (out / name).write_text("an earlier run")
    result = _invoke([LINK_CT, "--out", out, "--format", "json", "-q"])
    assert result.exit_code == 0, result.output
    assert not (out / "certificate.html").exists() and not (out / "certificate.pdf").exists()
    man = bundle.check_set(out)
    assert man["formats"] == ["json"] and man["spec"]["name"] == "single_link_ct"
    assert sorted(p.name for p in out.iterdir()) == ["certificate.json", "manifest.json"]


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_an_interrupt_while_rendering_leaves_the_earlier_set_intact(fake_verify, monkeypatch,
                                                                   tmp_path, signal_name):
    import os
    import signal

    import fjm_verify.report.html as html

    if signal_name == "SIGINT" and signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        pytest.skip("SIGINT is ignored in this process (started as a background job), so "
                    "Ctrl-C cannot reach it; the tool keeps that choice")
    out = tmp_path / "o"
    first = _invoke([LINK_CT, "--out", out, "--format", "json", "-q"])
    assert first.exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(cert, *args, **kwargs):
        os.kill(os.getpid(), getattr(signal, signal_name))
        raise AssertionError("the signal did not stop the run")

    monkeypatch.setattr(html, "render_html", interrupted)
    result = _invoke([LINK_CT, "--out", out, "--format", "json", "--format", "html", "-q"])
    assert result.exit_code == 3, result.output
    assert ("terminated" if signal_name == "SIGTERM" else "interrupted") in result.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.skipif(not Path("/dev/null").is_char_device(), reason="needs /dev/null")
def test_a_device_as_summary_or_junit_is_refused_and_left_alone(fake_verify, tmp_path):
    for option in ("--summary", "--junit"):
        result = _invoke([LINK_CT, "--out", tmp_path / "o", option, "/dev/null", "-q"])
        assert result.exit_code == 2 and "not a regular file" in result.output
        assert Path("/dev/null").is_char_device()
    assert fake_verify == []


def test_summary_through_a_symlink_writes_its_target(fake_verify, tmp_path):
    target = tmp_path / "target.md"
    link = tmp_path / "link.md"
    link.symlink_to(target)
    result = _invoke([LINK_CT, "--out", tmp_path / "o", "--format", "json", "--summary", link,
                      "-q"])
    assert result.exit_code == 0, result.output
    assert link.is_symlink() and target.read_text().startswith("#")


@pytest.mark.parametrize("name", ["certificate.json", "manifest.json"])
def test_summary_onto_the_certificate_set_is_refused(fake_verify, tmp_path, name):
    out = tmp_path / "o"
    result = _invoke([LINK_CT, "--out", out, "--summary", out / name, "-q"])
    assert result.exit_code == 2 and "certificate set" in result.output
    assert fake_verify == []


@pytest.mark.parametrize("option", ["--summary", "--junit"])
def test_an_output_file_onto_the_spec_or_the_baseline_is_refused(fake_verify, tmp_path,
                                                                  option):
    """--summary or --junit naming the spec being verified, or the --baseline, would
    overwrite an input: exit 2 before any work, both inputs unchanged."""
    spec = tmp_path / "s.yaml"
    shutil.copy(LINK_CT, spec)
    before = spec.read_bytes()
    result = _invoke([spec, "--out", tmp_path / "o", option, spec, "-q"])
    assert result.exit_code == 2 and "an input of this run" in result.output, result.output
    assert spec.read_bytes() == before and fake_verify == []
    first = _invoke([spec, "--out", tmp_path / "o", "--format", "json", "-q"])
    assert first.exit_code == 0, first.output
    base = tmp_path / "base.json"
    shutil.copy(tmp_path / "o" / "certificate.json", base)
    kept = base.read_bytes()
    result = _invoke([spec, "--out", tmp_path / "o2", "--baseline", base, option, base, "-q"])
    assert result.exit_code == 2 and "the --baseline" in result.output, result.output
    assert base.read_bytes() == kept and fake_verify == ["single_link_ct"]


def test_a_spec_among_the_files_of_its_certificate_set_is_refused(fake_verify, tmp_path):
    """A spec saved as DIR/certificate.html, verified with --out DIR --format json, was
    removed as a stale file of an earlier run."""
    out = tmp_path / "o"
    out.mkdir()
    spec = out / "certificate.html"
    shutil.copy(LINK_CT, spec)
    result = _invoke([spec, "--out", out, "--format", "json", "-q"])
    assert result.exit_code == 2 and "which this run writes or removes" in result.output
    assert spec.read_bytes() == LINK_CT.read_bytes() and fake_verify == []


def test_another_specs_certificate_set_in_the_folder_is_not_replaced(fake_verify, tmp_path):
    """--out DIR holding the set of another spec (its manifest names it) is refused, as two
    specs of one name in one run are; the same spec again replaces its own set."""
    out = tmp_path / "o"
    assert _invoke([LINK_CT, "--out", out, "--format", "json", "-q"]).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    result = _invoke([SEED, "--out", out, "--format", "json", "-q"])
    assert result.exit_code == 2, result.output
    assert "holds the certificate set of spec 'single_link_ct'" in result.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _invoke([LINK_CT, "--out", out, "--format", "json", "-q"]).exit_code == 0
    assert fake_verify == ["single_link_ct", "single_link_ct"]


def test_an_empty_path_is_a_usage_error(fake_verify):
    result = _invoke([LINK_CT, "--out", "", "-q"])
    assert result.exit_code == 2 and "empty string" in result.output
    assert fake_verify == []


def test_timings_go_to_stderr_and_not_into_the_certificate(fake_verify, tmp_path):
    out = tmp_path / "o"
    result = _invoke([LINK_CT, "--out", out, "--format", "json", "-q", "--timings"])
    assert result.exit_code == 0, result.output
    table = result.stderr
    assert table.splitlines()[-1].startswith("total") and "seconds" in table
    assert "seconds" not in (out / "certificate.json").read_text()


def test_python_m_with_worker_processes_runs_the_verification_once(tmp_path):
    """``python -m fjm_verify`` with worker processes (spawn): the run happens once (a worker
    that ran the command line again would verify twice and write twice)."""
    import os
    import subprocess
    import sys

    out = tmp_path / "o"
    env = dict(os.environ, FJM_VERIFY_JOBS="2")
    proc = subprocess.run([sys.executable, "-m", "fjm_verify", str(SEED), "--quick",
                           "--no-simulate", "--out", str(out)], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert proc.stderr.count("model: building the dynamics") == 1, proc.stderr[-2000:]
    assert "in a second process" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["certificate.html", "certificate.json",
                                                     "certificate.pdf", "manifest.json"]


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_an_interrupt_during_the_imports_is_exit_3_without_a_traceback(signal_name):
    """Ctrl-C or SIGTERM before the run's own handling is in place (the console script
    imports the command line, about a second) is exit 3 with one line, not a traceback and
    130 or 143; the signal is sent when the command line imports click."""
    import subprocess
    import sys

    code = (f"import builtins, os, signal, sys\n"
            f"sys.argv = ['fjm-verify', 'specs/seed_2link.yaml', '--out', 'unused']\n"
            f"real = builtins.__import__\n"
            f"def hook(name, *a, **k):\n"
            f"    if name == 'click':\n"
            f"        builtins.__import__ = real\n"
            f"        os.kill(os.getpid(), signal.{signal_name})\n"
            f"    return real(name, *a, **k)\n"
            f"builtins.__import__ = hook\n"
            f"from fjm_verify.__main__ import run; run()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 3, done.stderr
    assert "Traceback" not in done.stderr and "interrupted" in done.stderr


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_an_interrupt_a_c_callback_drops_stops_the_run_at_the_next_stage(signal_name,
                                                                         tmp_path):
    """A signal whose interrupt is raised inside a C callback (llvmlite's, while numba loads
    a cached kernel) is printed and dropped there ("Exception ignored on calling ctypes
    callback function"); the run used to go on to its end and write its set. It stops at the
    next stage instead: exit 3, no certificate set. Here the signal arrives inside a ctypes
    callback that the dynamics' model building calls."""
    import os
    import subprocess
    import sys

    code = (f"import ctypes, os, signal, sys\n"
            f"sys.argv = ['fjm-verify', 'specs/seed_2link.yaml', '--quick', '--format', "
            f"'json', '--out', {str(tmp_path / 'out')!r}]\n"
            f"import fjm_verify.pipeline as p\n"
            f"real = p.build_model\n"
            f"def in_callback():\n"
            f"    os.kill(os.getpid(), signal.{signal_name})\n"
            f"callback = ctypes.CFUNCTYPE(None)(in_callback)\n"
            f"def build(spec):\n"
            f"    callback()\n"
            f"    return real(spec)\n"
            f"p.build_model = build\n"
            f"from fjm_verify.__main__ import run; run()\n")
    env = dict(os.environ, FJM_VERIFY_JOBS="1")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300)
    assert "Exception ignored" in done.stderr, done.stderr[-2000:]   # dropped in the callback
    assert done.returncode == 3, done.stderr[-2000:]
    assert "interrupted" in done.stderr or "terminated" in done.stderr
    assert "alpha:" not in done.stderr, done.stderr[-2000:]      # stopped at the next stage
    assert not (tmp_path / "out" / "certificate.json").exists()


def test_the_process_entry_point_keeps_exit_codes_and_output(tmp_path):
    """``fjm_verify.__main__.run`` (the console script) ends the process without the
    interpreter's teardown: the exit status, stdout and stderr are those of click's main, and
    atexit handlers still run."""
    import subprocess
    import sys

    def entry(*args: str, pre: str = "") -> subprocess.CompletedProcess[str]:
        code = (f"import sys; {pre}sys.argv = ['fjm-verify', *{list(args)!r}]\n"
                "from fjm_verify.__main__ import run; run()")
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              cwd=ROOT, timeout=120)

    version = entry("--version")
    assert version.returncode == 0 and "fjm-verify, version" in version.stdout
    missing = entry(str(tmp_path / "nowhere.yaml"))
    assert missing.returncode == 2
    assert "nowhere.yaml" in missing.stderr and "file not found" in missing.stderr
    assert "Traceback" not in missing.stderr
    bad = entry("--no-such-option")
    assert bad.returncode == 2 and "no-such-option" in bad.stderr
    hook = entry("--version", pre="import atexit; atexit.register(print, 'atexit ran'); ")
    assert hook.returncode == 0 and hook.stdout.endswith("atexit ran\n")
    for closed in ("1", "2"):          # a closed stream is no output error
        code = ("import sys; sys.argv = ['fjm-verify', '--version']\n"
                "from fjm_verify.__main__ import run; run()")
        shut = subprocess.run(["sh", "-c", f'exec "$0" -c "$1" {closed}>&-', sys.executable,
                               code], capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert shut.returncode == 0, (closed, shut.stderr)


def test_a_closed_stderr_is_no_verdict(tmp_path):
    """A progress reader that leaves (``fjm-verify spec 2>&1 | head -1``) closed stderr: click
    turned the next progress line's broken pipe into exit 1, NOT CERTIFIED's code, and no
    certificate was written. The run now goes on quietly, writes its set and exits with its
    verdict's code (single_link_ct without simulation certifies: 0)."""
    import subprocess
    import sys

    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fjm_verify", str(ROOT / "specs" / "single_link_ct.yaml"),
         "--quick", "--no-simulate", "--format", "json", "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None and proc.stdout is not None
    assert proc.stderr.readline().startswith("fjm-verify: ")
    proc.stderr.close()
    stdout = proc.stdout.read()
    assert proc.wait(timeout=300) == 0, stdout
    assert "CERTIFIED" in stdout and (out / "certificate.json").is_file()
    # an invalid spec keeps its exit 2 when its message cannot be delivered
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "specs" / "single_link_ct.yaml").read_text().replace(
        "eps1: 1.0", "eps1: -1.0"))
    proc = subprocess.Popen([sys.executable, "-m", "fjm_verify", str(bad), "--format",
                             "json", "--out", str(tmp_path / "bad")], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    proc.stderr.close()     # before the message is written
    assert proc.wait(timeout=120) == 2


def test_formats_after_one_option_are_told_how_to_write_them(tmp_path, monkeypatch):
    """'--format json html' reads html as a second SPEC: the message says how to write it."""
    monkeypatch.chdir(tmp_path)
    result = _run([ROOT / "specs" / "single_link_ct.yaml", "--format", "json", "html",
                   "--out", tmp_path / "out"])
    assert result.exit_code == 2
    assert "html: no such spec file" in result.output
    assert "--format json --format html" in result.output
    assert not (tmp_path / "out").exists()


def test_a_closed_stdout_still_writes_the_ci_outputs(tmp_path):
    """'fjm-verify SPEC --junit J --summary S | true': the reader of stdout is gone before the
    table. The table's broken pipe was an 'internal error' (exit 3 naming a bug) and the
    JUnit report and the summary were never written; now they are, and the exit is 3 (the
    output was not delivered) where the verdict's would be 0. A command that only prints
    (schema) exits 3 too, not click's 1 (NOT CERTIFIED's code)."""
    import subprocess
    import sys

    def closed(*args):
        proc = subprocess.Popen([sys.executable, "-m", "fjm_verify", *map(str, args)],
                                cwd=tmp_path, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        proc.stdout.close()
        _, err = proc.communicate(timeout=300)
        return proc.returncode, err

    code, err = closed(ROOT / "specs" / "single_link_ct.yaml", "--quick", "--no-simulate",
                       "--format", "json", "--out", tmp_path / "out", "--junit",
                       tmp_path / "j.xml", "--summary", tmp_path / "s.md", "--quiet")
    assert code == 3 and "internal error" not in err and "Warning" not in err, err
    assert (tmp_path / "out" / "certificate.json").is_file()
    assert "CERTIFIED" in (tmp_path / "s.md").read_text()
    assert "<testsuite" in (tmp_path / "j.xml").read_text()
    assert closed("schema")[0] == 3


def test_a_mistyped_command_is_named_as_one(fake_verify):
    result = _invoke(["desing", LINK_CT])
    assert result.exit_code == 2
    assert "did you mean 'fjm-verify design'" in result.output and fake_verify == []
    assert "did you mean 'fjm-verify --version'" in _invoke(["version"]).output
    assert "did you mean" not in _invoke(["seed"]).output       # not 'sweep'


@pytest.mark.parametrize(("name", "value"), [("FJM_VERIFY_JOBS", "abc"),
                                             ("FJM_VERIFY_JOBS", "0"),
                                             ("FJM_VERIFY_COMPILED", "maybe")])
def test_a_malformed_environment_variable_is_a_usage_error(fake_verify, monkeypatch, name,
                                                           value):
    monkeypatch.setenv(name, value)
    result = _invoke([LINK_CT, "-q"])
    assert result.exit_code == 2 and f"{name}={value!r}" in result.output
    assert fake_verify == []


def test_an_out_folder_that_is_a_symlink_loop_is_named_as_one(fake_verify, tmp_path):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    result = _invoke([LINK_CT, "--out", tmp_path / "a", "-q"])
    assert result.exit_code == 2 and "symbolic link that does not resolve" in result.output
    assert fake_verify == []


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="POSIX FIFOs")
def test_set_files_that_cannot_be_replaced_are_refused_before_any_work(fake_verify, tmp_path):
    """A manifest.json that is a FIFO used to block the run forever, one that is a folder
    failed the run at its end; a deeply nested one was an internal error."""
    import os

    fifo = tmp_path / "f"
    fifo.mkdir()
    os.mkfifo(fifo / "manifest.json")
    folder = tmp_path / "d"
    (folder / "certificate.json").mkdir(parents=True)
    try:
        for out in (fifo, folder):
            result = _invoke([LINK_CT, "--out", out, "-q"])
            assert result.exit_code == 2 and "is not a regular file" in result.output
    finally:    # the session's schema check reads every manifest.json the tests left
        os.unlink(fifo / "manifest.json")
    nested = tmp_path / "n"
    nested.mkdir()
    (nested / "manifest.json").write_text("[" * 200000)
    assert _invoke([LINK_CT, "--out", nested, "--format", "json", "-q"]).exit_code == 0
    assert fake_verify == ["single_link_ct"]
