"""Plain-text table of a certificate, printed by the CLI."""

from __future__ import annotations

import math
from typing import Any

from ..results import Bracket, Certificate, Constant, RhoK, Witness
from . import ReportContext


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


def _witness(w: Witness | dict[str, Witness]) -> str:
    if not isinstance(w, Witness):
        return "-"
    parts = []
    if w.q is not None:
        parts.append("q=(" + ", ".join(f"{v:.4g}" for v in w.q) + ")")
    if w.sigma:
        parts.append(", ".join(f"{k}={v:.4g}" for k, v in w.sigma.items()))
    return "; ".join(parts) or "-"


def _bracket(b: Bracket | None) -> str:
    """[lower, upper] (gap) of a proven bracket, '-' when none was attempted."""
    if b is None:
        return "-"
    text = f"[{_fmt(b.lower)}, {_fmt(b.upper)}]"
    if b.gap is not None and math.isfinite(b.gap) and b.boxes:
        text += f" gap {b.gap:.2g}"
    elif b.boxes:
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
    terminal that wants it).

    Parameters
    ----------
    cert
        The certificate.
    colour
        Wrap the headline in ANSI escapes: bold green when certified, bold red otherwise.

    Returns
    -------
    str
        The headline ``fjm-verify <spec name>: <VERDICT>`` (with the evidence detail when
        certified) and the reason line; a table of the constants (value, proven bracket,
        how the value was obtained, samples, witness; entries that are not constants are
        left out); a table of the checks; the repair suggestions when there are any. No
        trailing newline.
    """
    head = f"fjm-verify {cert.spec.name}: {cert.verdict.upper()}"
    if cert.verdict == "certified" and cert.evidence_detail:
        head += f" ({cert.evidence_detail})"
    if colour:
        code = "32" if cert.verdict == "certified" else "31"
        head = f"\033[1;{code}m{head}\033[0m"
    lines = [head, f"  {cert.reason_line()}", ""]
    rows = []
    for name, c in cert.constants:
        if not isinstance(c, Constant | RhoK):
            continue
        kind = c.method + (" (estimate)" if c.estimate else "")
        rows.append([name, _fmt(c.value),
                     _bracket(c.bound) if isinstance(c, Constant) else "-", kind,
                     str(c.samples), _witness(c.witness)])
    # "value from": how the value column was obtained (a sampled or optimised estimate, or a
    # closed form); the proof is the bracket's, whose column says "proven".
    lines += _grid(["constant", "value", "proven bracket", "value from", "samples", "witness"],
                   rows)
    lines.append("")
    rows = [[c.id, c.equation, _fmt(c.value), f"{c.relation} {_fmt(c.limit)}", _fmt(c.margin),
             c.evidence, c.method, _fmt(c.holds)] for c in cert.checks]
    lines += _grid(["check", "eq.", "value", "limit", "margin", "evidence", "method", "holds"],
                   rows)
    if cert.repairs:
        lines += ["", "What would repair it:"] + [f"  - {r}" for r in cert.repairs]
    return "\n".join(lines)


def render(cert: Certificate, context: ReportContext) -> str:
    """The reporter interface: the table, in colour when ``context.colour``.

    Parameters
    ----------
    cert
        The certificate.
    context
        Only ``context.colour`` is read.

    Returns
    -------
    str
        :func:`render_table` of ``cert``.
    """
    return render_table(cert, colour=context.colour)
