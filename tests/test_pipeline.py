"""The pipeline's own rules: the evidence a sampled check needs before it can hold."""

from __future__ import annotations

from pathlib import Path

import pytest

from fjm_verify import limits
from fjm_verify.checks import evidence_floor
from fjm_verify.errors import SpecError
from fjm_verify.pipeline import RunOptions, verify
from fjm_verify.results import Check, check
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parent.parent


def _check(holds: bool = True) -> Check:
    return check("assumption-4", "alpha > 0", "(38)", holds, 0.3, 0.0, ">", "sampled", "found")


def test_a_check_on_too_few_samples_cannot_hold():
    low = evidence_floor(_check(), 10, limits.MIN_SAMPLES_CONSTANTS, "samples per constant")
    assert not low.holds and "too few samples" in low.message and "found" in low.message
    assert evidence_floor(_check(), limits.MIN_SAMPLES_CONSTANTS, limits.MIN_SAMPLES_CONSTANTS,
                          "samples") == _check()
    failing = _check(holds=False)
    assert evidence_floor(failing, 10, 1000, "samples") == failing


def test_ten_samples_do_not_certify_what_twenty_thousand_do():
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text().replace(
        "  horizon: 10.0", "  horizon: 10.0\n  samples: {constants: 10, bounding: 10}")
    spec = load_spec_text(text, "few.yaml")
    cert = verify(spec, RunOptions(simulate=False))
    assert cert.verdict == "not-certified"
    failed = {c.id for c in cert.checks if not c.holds}
    # the constants are proven by branch and bound, so their ten samples do not matter; the
    # bounding functions rest on their samples, and ten are too few
    assert {"bounding-rho1", "bounding-rho2"} <= failed
    assert not {"assumption-2", "assumption-4"} & failed
    assert all(c.evidence == "proven" for c in cert.checks if c.id.startswith("assumption"))
    assert "too few samples" in cert.reason
    # without the proof the constants rest on their ten samples too, and fail for it
    unproven = load_spec_text(text.replace(
        "samples: {constants: 10, bounding: 10}",
        "samples: {constants: 10, bounding: 10}\n  brackets: {boxes: 0}"), "few.yaml")
    cert = verify(unproven, RunOptions(simulate=False))
    failed = {c.id for c in cert.checks if not c.holds}
    assert {"assumption-2", "assumption-4", "bounding-rho1", "bounding-rho2"} <= failed
    bound = cert.coverage.scenario_bound
    assert bound.constants.samples == 10 and bound.constants.eps > 1


def test_gains_beyond_floating_point_are_refused_at_load():
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text().replace(
        "L12: [25.0]", "L12: [1.0e11]").replace(
        "  horizon: 10.0", "  horizon: 10.0\n  samples: {constants: 1000, bounding: 1000}")
    # the solution P2 of (37) is not positive definite in floating point: refused at load,
    # naming the gain (it was a not-certified run whose every later stage solved with it)
    with pytest.raises(SpecError, match=r"stiff\.yaml:\d+: controller\.L12: the solution P2 "
                                        r"of \(37\) .* not positive definite in floating point"):
        load_spec_text(text, "stiff.yaml")


def test_the_operating_region_states_the_eps_of_what_it_rests_on():
    """One exact initial point and a probabilistic (54): the check's eps is (54)'s, not the
    scenario bound of a single sample (ln(1e6) = 13.8, which would claim nothing)."""
    from fjm_verify.checks import operating_region_check

    one = operating_region_check(1.0, "rule", 2.0, True, 1, 1000, "probabilistic", 0.002)
    assert one.holds and one.evidence == "probabilistic" and one.eps == 0.002
    exact = operating_region_check(1.0, "rule", 2.0, True, 1, 1000, "proven", None)
    assert exact.evidence == "proven" and exact.eps is None
    sampled = operating_region_check(1.0, "rule", 2.0, True, 5000, 4000, "probabilistic", 0.002)
    # the eps of r0 counts the 4000 i.i.d. samples, not the 1000 deterministic vertices
    assert sampled.eps == max(limits.scenario_eps(4000), 0.002)
    none = operating_region_check(float("inf"), "", 2.0, False, 5000, 4000, "proven", None)
    assert not none.holds and none.evidence == "proven" and none.eps is None


@pytest.mark.parametrize("rho1", ["1 + exp(80*z1norm) - exp(80*z1norm)", "exp(100*z1norm)"])
def test_a_rho1_undefined_away_from_the_setpoint_is_a_verdict_not_a_crash(rho1):
    """The seed with a rho1 defined at z = 0 (the spec reader's check) but NaN (inf - inf for
    ||z1|| > 8.9) or overflowing (||z1|| > 7.1) inside the operating set. Its factor already fails
    (Assumption 2), and the soundness of rho1 is still checked, so rho2 is not evaluated
    through an undefined u1; the monitors count the points where u1 is undefined as
    violations instead of stopping the run; the comparison, whose robust runs stop as
    non-finite (or that is skipped), still gives figures or says why not."""
    from fjm_verify.report.figures import render_figures

    text = (ROOT / "specs" / "seed_2link.yaml").read_text()
    i, j = text.index("  rho1:"), text.index("  rho2:")
    text = text[:i] + f'  rho1: {{expression: "{rho1}"}}\n' + text[j:]
    cert = verify(load_spec_text(text, "nanfar.yaml"), RunOptions(quick=True))
    assert cert.verdict == "not-certified"
    by_id = {c.id: c for c in cert.checks}
    assert "not finite" in by_id["bounding-rho1"].message
    assert "rho2 is not verified" in by_id["bounding-rho2"].message
    for f in render_figures(cert):      # each figure drawn, or saying why not
        assert (f.svg is not None) != (f.note is not None), f.key


def test_an_uncertainty_that_overflows_at_a_large_rate_is_a_verdict_not_a_crash():
    """A time-varying mass with rate 1e7 (valid: the box and the rate are finite) makes h2
    overflow at some sampled states and rates (the model then meets non-finite values): the
    run used to stop with exit 3 ('dq: expected finite values'); now bounding-rho2 fails at
    that witness, NOT CERTIFIED, and the repair says what would change it."""
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    old = "mass: {nominal: 1.0, min: 0.9, max: 1.1}"
    assert old in text
    text = text.replace(old, "mass: {nominal: 1.0, min: 0.9, max: 1.1, rate: 1e7}")
    cert = verify(load_spec_text(text, "fast.yaml"), RunOptions(quick=True, simulate=False))
    assert cert.verdict == "not-certified"
    rho2 = {c.id: c for c in cert.checks}["bounding-rho2"]
    assert not rho2.holds and "is not finite there" in rho2.message
    assert any(r.startswith("rho2: no bounding function can dominate") for r in cert.repairs)


def test_the_coverage_lists_every_sampled_check_and_the_kernels_that_ran():
    """coverage.sampled_not_proven names each check whose evidence is a sample, the
    operating-region's r0 included (it listed only the bounding functions, while the verdict
    line named operating-region as probabilistic); provenance says which kernels ran."""
    from fjm_verify import dynamics_kernel

    spec = load_spec_text((ROOT / "specs" / "single_link_ct.yaml").read_text(), "ct.yaml")
    cert = verify(spec, RunOptions(quick=True, simulate=False))
    sampled = [c.id for c in cert.checks if c.evidence == "probabilistic"]
    assert "operating-region" in sampled
    listed = cert.coverage.sampled_not_proven
    for name in sampled:
        if name not in ("bounding-rho1", "bounding-rho2"):
            assert any(line.startswith(f"{name}: ") for line in listed), (name, listed)
    assert any("rho1 and rho2" in line for line in listed)
    assert cert.provenance.compiled is bool(dynamics_kernel.AVAILABLE)
    assert "numba" in cert.provenance.packages


def test_the_provenance_says_which_kernels_ran(monkeypatch):
    from fjm_verify import dynamics_kernel
    from fjm_verify.results import Provenance

    for available in (True, False):
        monkeypatch.setattr(dynamics_kernel, "AVAILABLE", available)
        assert Provenance.collect(version="x", seed=1, command="c").compiled is available


def drawn_ahead_here() -> tuple[int, dict]:
    """(this process, the figures drawn ahead in it: key -> the data's JSON)."""
    import os

    from fjm_verify.report import figures as figs

    return os.getpid(), dict(figs._AHEAD)


def test_the_worker_draws_the_certificates_figures_ahead(monkeypatch):
    """With a PDF to follow, the run's worker draws the comparison's and lambda_min(D)'s PDF
    figures after its comparison job (simulate.stage._comparisons_ahead,
    background.after_job); the PDF takes them only where their data is the certificate's,
    so the data the worker drew must be what the certificate holds."""
    import os

    from fjm_verify import background
    from fjm_verify.background import Pending
    from fjm_verify.report import figures as figs

    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    spec = load_spec_text((ROOT / "specs" / "single_link_ct.yaml").read_text(),
                          "single_link_ct.yaml")
    try:
        assert background.start()
        cert = verify(spec, RunOptions(quick=True, pdf_ahead=True))
        pid, drawn = Pending(drawn_ahead_here).result()    # the worker's next job
    finally:
        background.stop()
    assert pid != os.getpid() and cert.figures is not None
    sources = {s.key: s.source for s in figs._specs()}
    assert sorted(k for k, _ in drawn) == sorted(figs.ahead_keys())
    for (key, data), figure in drawn.items():
        value = getattr(cert.figures, sources[key].split(".", 1)[1])
        assert data == value.model_dump_json() and figure.png, key
