"""The certificate: data assembled by the pipeline, serialised to JSON here.

The JSON contract is versioned (:data:`SCHEMA`); docs/certificate.md describes every field.
Serialisation is deterministic: keys in a fixed order, floats as Python reprs, non-finite
floats as null, so that the same spec and seed give a byte-identical file apart from
``provenance.timestamp``.
"""

from __future__ import annotations

import json
import math
import platform
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA = "fjm-verify/certificate/2"

#: Packages whose versions go into the provenance.
PROVENANCE_PACKAGES = ("numpy", "scipy", "cvxpy", "clarabel", "pydantic", "pyyaml", "click",
                       "jinja2")


@dataclass(frozen=True)
class Check:
    """One assumption or condition, as the certificate reports it."""

    id: str
    """Stable identifier, e.g. 'assumption-2'."""
    title: str
    """Human-readable name."""
    equation: str
    """The paper's equation number, e.g. '(18)'."""
    holds: bool
    """Whether the check passed."""
    value: float | None
    """The quantity checked."""
    limit: float | None
    """Its limit."""
    relation: str
    """How value must relate to limit: '<', '>', '<=' or '>='."""
    method: str
    """'rigorous', 'sampled', 'optimised', 'solver+recheck', ..."""
    message: str
    """One sentence: what was found, and for a failure why and what would repair it."""
    evidence: str = "estimate"
    """How the outcome was shown (docs/proof.md): 'proven' (a sound bound, or for a failure
    an attained counterexample), 'probabilistic' (a clean sample with its scenario bound),
    'estimate' (a sampled or optimised extreme without either), 'simulated' (trajectories:
    can refute, never raises the verdict's level) or 'not-run'."""
    eps: float | None = None
    """For a 'probabilistic' check: the scenario bound eps = ln(1/beta)/N of its clean
    sample (beta: limits.SCENARIO_BETA)."""

    @property
    def margin(self) -> float | None:
        """Signed slack in the value's units, > 0 when the check holds."""
        if self.value is None or self.limit is None:
            return None
        if self.relation in ("<", "<="):
            return self.limit - self.value
        return self.value - self.limit

    def as_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "title": self.title,
            "equation": self.equation,
            "holds": self.holds,
            "value": self.value,
            "limit": self.limit,
            "relation": self.relation,
            "margin": self.margin,
            "method": self.method,
            "evidence": self.evidence,
            "eps": self.eps,
            "message": self.message,
        }


@dataclass(frozen=True)
class Certificate:
    """Everything a certificate says, before it is rendered."""

    verdict: str
    """'certified' or 'not-certified'."""
    reason: str
    """One line explaining the verdict."""
    spec: Mapping[str, Any]
    """{path, name, sha256}."""
    constants: Mapping[str, Any]
    """Assumption constants, each {value, method, estimate, witness, samples, ...}."""
    checks: Sequence[Check]
    """Every check, in order."""
    provenance: Mapping[str, Any]
    """{version, seed, python, platform, packages, command, timestamp}."""
    quick: bool = False
    """True when run with reduced sample counts (--quick)."""
    coverage: Mapping[str, Any] = field(default_factory=dict)
    """The region the certificate covers: configuration set, parameter box, initial and
    operating sets, and what is sampled rather than proven."""
    sections: Mapping[str, Any] = field(default_factory=dict)
    """Further sections by name (lyapunov, synthesis, bounding, simulation, ...)."""
    repairs: Sequence[str] = ()
    """What would repair a failing check."""
    evidence: str | None = None
    """The weakest evidence among the checks the verdict rests on (the simulation excluded);
    None when no check holds."""
    evidence_detail: str = ""
    """The evidence in words, as the verdict line shows it, e.g. 'probabilistic: eps = 0.0007,
    beta = 1e-06 on bounding-rho2'."""
    required: str = "probabilistic"
    """The evidence the run required (--require); a weaker one is not certified."""

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "verdict": self.verdict,
            "reason": self.reason,
            "evidence": self.evidence,
            "evidence_detail": self.evidence_detail,
            "required": self.required,
            "quick": self.quick,
            "spec": dict(self.spec),
            "coverage": dict(self.coverage),
            "constants": dict(self.constants),
            "checks": [c.as_dict() for c in self.checks],
        }
        for name, section in self.sections.items():
            out[name] = section
        out["repairs"] = list(self.repairs)
        out["provenance"] = dict(self.provenance)
        return out


def to_jsonable(value: Any) -> Any:
    """Plain JSON types: numpy scalars/arrays to floats/lists, non-finite floats to None."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot put {type(value).__name__} into a certificate")


def dumps(cert: Certificate) -> str:
    """The certificate as JSON text (deterministic)."""
    return json.dumps(to_jsonable(cert.as_dict()), indent=2, allow_nan=False) + "\n"


def write_json(cert: Certificate, path: Path) -> Path:
    """Write certificate.json atomically (a partial file is never left behind)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(dumps(cert), encoding="utf-8")
    tmp.replace(path)
    return path


def provenance(*, version: str, seed: int, command: str) -> dict[str, Any]:
    """Tool, interpreter and dependency versions, the command line and the time."""
    packages: dict[str, str | None] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {
        "version": version,
        "seed": seed,
        "command": command,
        "python": sys.version.split()[0],
        "platform": platform.platform(terse=True),
        "packages": packages,
        "timestamp": datetime.now(UTC).replace(microsecond=0).isoformat(),
    }
