"""Certificates for the gate and CI-output tests, derived from real ones.

``tests/gold/certified.json`` (certified) and ``tests/gold/not_certified.json`` (not
certified) are certificates the pipeline wrote (tests/gold/README.md says how; the HTML gold
tests render the same two). A test starts
from one of them and changes, with ``model_copy(update=...)``, only the fields it is about,
to round numbers, so that each relative change is easy to compute by hand. Imported as
``from certs import ...`` (pytest puts tests/ on the path: it is not a package).

The certificates are frozen models; the real ones are read once and shared, so a test never
mutates a list inside one (``cert.checks.append``): it builds a new list and copies.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

from fjm_verify.gate import load_certificate
from fjm_verify.results import Certificate, Check

GOLD = Path(__file__).resolve().parent / "gold"
CT_QUICK = GOLD / "certified.json"
"""``fjm-verify specs/single_link_ct.yaml --quick``: certified."""
SEED_QUICK = GOLD / "not_certified.json"
"""``fjm-verify specs/seed_2link.yaml --quick``: not certified (six checks fail)."""


@functools.cache
def _read(path: Path) -> Certificate:
    return load_certificate(path)


def ct_quick() -> Certificate:
    """The real certified certificate (spec ``single_link_ct``)."""
    return _read(CT_QUICK)


def seed_quick() -> Certificate:
    """The real not-certified certificate (spec ``seed_2link``)."""
    return _read(SEED_QUICK)


def raw(path: Path = CT_QUICK) -> dict[str, Any]:
    """A real certificate as the JSON document (a fresh copy, to edit)."""
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


def revalidated(cert: Certificate) -> Certificate:
    """``cert`` through the model's validation again (model_copy does not validate): a test's
    variant is a certificate the tool could have written."""
    return Certificate.model_validate(cert.model_dump(by_alias=True))


def with_check(cert: Certificate, cid: str, *, margin: float | None = None,
               **fields: Any) -> Certificate:
    """``cert`` with check ``cid`` changed: given ``margin``, the value that has it (against
    the check's limit) and ``holds = margin > 0``; other fields as given."""
    old = cert.find(cid)
    assert old is not None, cid
    update = dict(fields)
    if margin is not None:
        assert old.limit is not None, cid
        value = old.limit - margin if old.relation in ("<", "<=") else old.limit + margin
        update = {"value": value, "margin": margin, "holds": margin > 0, **update}
    new = old.model_copy(update=update)
    return cert.model_copy(update={"checks": [new if c.id == cid else c for c in cert.checks]})


def without_check(cert: Certificate, cid: str) -> Certificate:
    return cert.model_copy(update={"checks": [c for c in cert.checks if c.id != cid]})


def with_checks(cert: Certificate, *checks: Check) -> Certificate:
    """``cert`` with more checks at the end."""
    return cert.model_copy(update={"checks": [*cert.checks, *checks]})


def with_guarantee(cert: Certificate, **fields: float | None) -> Certificate:
    """``cert`` with ``lyapunov.d_z``, ``lyapunov.R_z`` (or other fields of the specified
    design) changed."""
    assert cert.lyapunov is not None
    return cert.model_copy(update={"lyapunov": cert.lyapunov.model_copy(update=fields)})


def with_ratio(cert: Certificate, ratio: float | None) -> Certificate:
    """``cert`` with the worst simulated ``||z||/d_z`` changed."""
    sim = cert.simulation
    assert sim is not None
    worst = sim.worst.model_copy(update={"ratio_to_d_z": ratio})
    return cert.model_copy(update={"simulation": sim.model_copy(update={"worst": worst})})


def with_evidence(cert: Certificate, level: str) -> Certificate:
    """``cert`` with the verdict's evidence and that of every check on an evidence level."""
    checks = [c.model_copy(update={"evidence": level})
              if c.evidence in ("proven", "probabilistic", "estimate") else c
              for c in cert.checks]
    return cert.model_copy(update={"evidence": level, "checks": checks})


def make_cert(**update: Any) -> Certificate:
    """The real certified certificate with round numbers where the tests look.

    Margins 0.5 / 1.0 / 2.0 of assumption-2 (value < 1), assumption-3 (value > -1) and
    assumption-4 (value > 0); d_z = 0.2, R_z = 0.1 (lyapunov); worst simulated ratio 0.5. Every
    other field is as fjm-verify wrote it; ``update`` changes top-level fields.
    """
    cert = ct_quick()
    cert = with_check(cert, "assumption-2", margin=0.5)
    cert = with_check(cert, "assumption-3", margin=1.0)
    cert = with_check(cert, "assumption-4", margin=2.0)
    cert = with_ratio(with_guarantee(cert, d_z=0.2, R_z=0.1), 0.5)
    return cert.model_copy(update=update)


def not_certified(cert: Certificate, reason: str | None = None) -> Certificate:
    """``cert`` with the verdict a failing check gives (the reason names the failing checks,
    as the tool writes it, unless given)."""
    if reason is None:
        ids = ", ".join(c.id for c in cert.failing)
        reason = f"fails: {ids} - see the checks" if ids else "see the checks"
    return cert.model_copy(update={"verdict": "not-certified", "reason": reason})
