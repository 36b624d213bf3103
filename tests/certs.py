"""Small hand-built certificates (schema fjm-verify/certificate/1) shared by the gate and CI
output tests. The numbers are arbitrary test inputs, chosen so that each relative change is
easy to compute by hand. Imported as ``from certs import ...`` (pytest puts tests/ on the
path: it is not a package)."""

from __future__ import annotations

from typing import Any


def check(cid: str, value: float, limit: float, relation: str = "<", eq: str = "(18)"
          ) -> dict[str, Any]:
    """One check entry with its margin (positive when it holds)."""
    margin = limit - value if relation in ("<", "<=") else value - limit
    return {
        "id": cid, "title": cid.replace("-", " ").title(), "equation": eq,
        "holds": margin > 0, "value": value, "limit": limit, "relation": relation,
        "margin": margin, "method": "sampled", "message": f"{cid}: value {value} vs {limit}",
    }


def make_cert(**over: Any) -> dict[str, Any]:
    """A certified certificate: margins 0.5 / 1.0 / 2.0, d_z = 0.2, R_z = 0.1, ratio 0.5."""
    cert: dict[str, Any] = {
        "schema": "fjm-verify/certificate/1",
        "verdict": "certified",
        "reason": "all assumptions and condition (54) hold",
        "quick": False,
        "spec": {"path": "specs/arm.yaml", "name": "arm", "sha256": "a" * 64},
        "constants": {"alpha": {"value": 0.3, "method": "sampled", "estimate": True,
                                "witness": {}, "samples": 1000, "seed": 7}},
        "checks": [
            check("assumption-2", 0.5, 1.0, "<", "(18)"),      # margin 0.5
            check("assumption-3", 0.0, -1.0, ">", "(33)"),     # margin 1.0
            check("assumption-4", 2.3, 0.3, ">", "(38)"),      # margin 2.0
        ],
        "lyapunov": {"R_z": 0.1, "d_z": 0.2, "T_z": 5.0},
        "simulation": {"worst": {"ratio_to_d_z": 0.5}},
        "repairs": [],
        "provenance": {"version": "0.1.0", "seed": 7, "python": "3.11", "packages": {},
                       "timestamp": "2024-01-01T00:00:00+00:00", "command": "fjm-verify"},
    }
    cert.update(over)
    return cert


def set_margin(cert: dict[str, Any], cid: str, margin: float) -> None:
    """Give check ``cid`` this margin (and the matching holds)."""
    for c in cert["checks"]:
        if c["id"] == cid:
            c["margin"] = margin
            c["holds"] = margin > 0
