"""Plain-text table of a certificate, printed by the CLI."""

from __future__ import annotations

import math
from typing import Any

from .certificate import Certificate


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        return f"{x:.6g}"
    return str(x)


def _witness(w: Any) -> str:
    if not isinstance(w, dict):
        return "-"
    parts = []
    if w.get("q") is not None:
        parts.append("q=(" + ", ".join(f"{v:.4g}" for v in w["q"]) + ")")
    sigma = w.get("sigma") or {}
    if sigma:
        parts.append(", ".join(f"{k}={v:.4g}" for k, v in sigma.items()))
    return "; ".join(parts) or "-"


def _bracket(b: Any) -> str:
    """[lower, upper] (gap) of a proven bracket, '-' when none was attempted."""
    if not isinstance(b, dict):
        return "-"
    lo, hi = b.get("lower"), b.get("upper")
    gap = b.get("gap")
    text = f"[{_fmt(lo)}, {_fmt(hi)}]"
    if isinstance(gap, float) and math.isfinite(gap) and b.get("boxes"):
        text += f" gap {gap:.2g}"
    elif b.get("boxes"):
        text += " not closed"
    return text


def _grid(headers: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return out


def render_table(cert: Certificate, colour: bool = False) -> str:
    """Verdict, constants with witnesses, and one row per check (verdict in colour on a
    terminal that wants it)."""
    head = f"fjm-verify {cert.spec['name']}: {cert.verdict.upper()}"
    if cert.verdict == "certified" and cert.evidence_detail:
        head += f" ({cert.evidence_detail})"
    if colour:
        code = "32" if cert.verdict == "certified" else "31"
        head = f"\033[1;{code}m{head}\033[0m"
    lines = [head, f"  {cert.reason}", ""]
    rows = []
    for name, c in cert.constants.items():
        if not isinstance(c, dict):
            continue
        kind = c["method"] + (" (estimate)" if c.get("estimate") else "")
        rows.append([name, _fmt(c["value"]), _bracket(c.get("bound")), kind,
                     str(c.get("samples", "")), _witness(c.get("witness"))])
    lines += _grid(["constant", "value", "proven bracket", "method", "samples", "witness"], rows)
    lines.append("")
    rows = [[c.id, c.equation, _fmt(c.value), f"{c.relation} {_fmt(c.limit)}", _fmt(c.margin),
             c.evidence, c.method, _fmt(c.holds)] for c in cert.checks]
    lines += _grid(["check", "eq.", "value", "limit", "margin", "evidence", "method", "holds"],
                   rows)
    if cert.repairs:
        lines += ["", "What would repair it:"] + [f"  - {r}" for r in cert.repairs]
    return "\n".join(lines)
