"""Shared fixtures: the example specs and their models (built once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fjm_verify import build_model, load_spec

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"


@pytest.fixture(scope="session")
def seed_spec():
    return load_spec(SPECS / "seed_2link.yaml")


@pytest.fixture(scope="session")
def seed_model(seed_spec):
    return build_model(seed_spec)


@pytest.fixture(scope="session")
def link_spec():
    return load_spec(SPECS / "single_link.yaml")


@pytest.fixture(scope="session")
def link_model(link_spec):
    return build_model(link_spec)


@pytest.fixture(scope="session", autouse=True)
def every_written_certificate_matches_its_schema(tmp_path_factory):
    """After the session: every complete certificate set the tests wrote (a certificate.json
    that its manifest.json lists with its hash, as the CLI writes them) validates against the
    JSON Schema that ``fjm-verify schema --certificate`` publishes. Hand-made files of the
    gate and bundle tests (no manifest, or one that does not match) are not checked here."""
    yield
    import json

    import jsonschema

    from fjm_verify.report.bundle import IncompleteSetError, check_set
    from fjm_verify.results import certificate_schema

    validator = jsonschema.Draft202012Validator(certificate_schema())
    base = tmp_path_factory.getbasetemp()
    problems = []
    for manifest in sorted(base.rglob("manifest.json")):
        cert = manifest.with_name("certificate.json")
        try:
            listed = "certificate.json" in check_set(manifest.parent).get("files", {})
        except (IncompleteSetError, AttributeError, TypeError):
            listed = False
        if not listed:
            continue
        try:
            doc = json.loads(cert.read_text(encoding="utf-8"))
        except ValueError:
            doc = None
        if not (isinstance(doc, dict) and str(doc.get("schema", "")).startswith(
                "fjm-verify/certificate/")):
            continue   # a stand-in file of the bundle tests, not a certificate
        for err in validator.iter_errors(doc):
            where = "/".join(str(p) for p in err.absolute_path)
            problems.append(f"{cert.relative_to(base)}: {where}: {err.message[:200]}")
    assert not problems, "certificates that do not match their schema:\n" + "\n".join(problems)
