"""Markdown outputs: the run summary (``--summary``, GitHub step summary) and the diff table.

Both render certificate data and a :class:`~fjm_verify.gate.GateDecision`; they compute
nothing. GitHub-flavoured markdown: pipe tables, no HTML.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ..gate import Change, GateDecision

_STATUS_MARK = {
    "regressed": "REGRESSED",
    "within tolerance": "within tolerance",
    "improved": "improved",
    "unchanged": "unchanged",
}


def _cell(text: object) -> str:
    """Text safe inside a table cell: one line, pipes escaped."""
    s = str(text).replace("\r\n", " ").replace("\n", " ").replace("\r", " ")
    return s.replace("|", "\\|")


def _num(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "holds" if x else "fails"
    if isinstance(x, int | float):
        f = float(x)
        if math.isnan(f):
            return "—"
        return f"{f:.6g}"
    return str(x)


def _pct(p: float | None) -> str:
    if p is None:
        return "—"
    if p == 0:
        return "0 %"
    if math.isinf(p):
        return "+inf %" if p > 0 else "-inf %"
    return f"{p:+.3g} %"


def _table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out.extend("| " + " | ".join(_cell(c) for c in row) + " |" for row in rows)
    return out


def _row(change: Change) -> tuple[str, str, str, str, str]:
    old = _num(change.old) if change.old is not None else "absent"
    new = _num(change.new) if change.new is not None else "absent"
    status = _STATUS_MARK[change.status]
    return (f"`{change.metric}`", old, new, _pct(change.change_pct), status)


def gate_line(decision: GateDecision) -> str:
    """One line: whether the baseline comparison passed, and with what tolerance."""
    tol = f"tolerance {decision.max_regression_pct:g} %"
    if decision.passed:
        return f"**Gate passed** against the baseline ({tol})."
    n = len(decision.regressions)
    return f"**Gate failed**: {n} regression(s) against the baseline ({tol})."


def diff_table(decision: GateDecision) -> str:
    """The baseline comparison as markdown: a table (metric, old, new, change, status).

    Parameters
    ----------
    decision
        From :func:`fjm_verify.gate.compare`.

    Returns
    -------
    str
        The table, then one line per regression and per note, then the gate line; ends with
        a newline. This is what ``fjm-verify diff OLD.json NEW.json`` prints.
    """
    lines = [f"### Baseline comparison: {_cell(decision.spec_name)}", ""]
    lines += _table(("Metric", "Old", "New", "Change", "Status"),
                    (_row(c) for c in decision.changes))
    if decision.regressions:
        lines += ["", "Regressions:", ""]
        lines += [f"- {_cell(r.message)}" for r in decision.regressions]
    if decision.notes:
        lines += ["", "Notes:", ""]
        lines += [f"- {_cell(n)}" for n in decision.notes]
    lines += ["", gate_line(decision)]
    return "\n".join(lines) + "\n"


_QUICK = "quick run: fewer samples and scenarios; not a release certificate"


def _quick_shown(certificate: Mapping[str, Any]) -> bool:
    """Whether the reason already says it was a quick run (the pipeline may prefix it)."""
    return "quick" in str(certificate.get("reason") or "").lower()


def _headline(certificate: Mapping[str, Any]) -> str:
    name = (certificate.get("spec") or {}).get("name", "?")
    word = "CERTIFIED" if certificate.get("verdict") == "certified" else "NOT CERTIFIED"
    if word == "CERTIFIED" and certificate.get("evidence_detail"):
        word += f" ({certificate['evidence_detail']})"
    line = f"{name}: {word}"
    return f"{line} ({_QUICK})" if certificate.get("quick") else line


def verdict_line(certificate: Mapping[str, Any]) -> str:
    """The verdict in one line, with ``--quick`` shown whenever it applies (never silent).

    Plain text that is also valid markdown; the CLI may print it on the terminal. The quick
    notice is not repeated when the reason already mentions the quick run.
    """
    line = _headline({**certificate, "quick": certificate.get("quick")
                      and not _quick_shown(certificate)})
    reason = certificate.get("reason")
    return f"{line}: {reason}" if reason else line


def summary(certificate: Mapping[str, Any], decision: GateDecision | None = None) -> str:
    """The markdown summary of a run (``--summary FILE`` and the GitHub step summary).

    Parameters
    ----------
    certificate
        A certificate.json document.
    decision
        The baseline comparison, or None when the run had no baseline.

    Returns
    -------
    str
        Verdict line; a table of every check (equation, value, relation, limit, margin, holds,
        method); the guarantee (R_z, d̄_z, T_z) and the worst simulated case when present;
        the baseline comparison; the repair suggestions. Ends with a newline.
    """
    cert = certificate
    spec = cert.get("spec") or {}
    lines = [f"## fjm-verify: {_cell(_headline(cert))}", ""]
    if cert.get("reason"):
        lines += [_cell(cert["reason"]), ""]
    if spec.get("path") or spec.get("sha256"):
        sha = str(spec.get("sha256") or "")[:12]
        lines += [f"Spec `{_cell(spec.get('path', '?'))}` (sha256 `{sha}`)", ""]

    checks = cert.get("checks") or []
    if checks:
        lines += _table(
            ("Check", "Eq.", "Value", "Rel.", "Limit", "Margin", "Holds", "Method"),
            (
                (
                    f"`{c.get('id')}` {c.get('title', '')}".rstrip(),
                    c.get("equation", ""),
                    _num(c.get("value")),
                    c.get("relation", ""),
                    _num(c.get("limit")),
                    _num(c.get("margin")),
                    "yes" if c.get("holds") else "**NO**",
                    c.get("method", ""),
                )
                for c in checks
            ),
        )
        failing = [c for c in checks if not c.get("holds")]
        if failing:
            lines += [""]
            lines += [f"- `{c.get('id')}`: {_cell(c.get('message', ''))}" for c in failing]
    else:
        lines += ["No checks in this certificate."]

    guarantee = []
    for section in ("lyapunov", "synthesis"):
        data = cert.get(section)
        if isinstance(data, Mapping):
            guarantee.append((section, _num(data.get("R_z")), _num(data.get("d_z")),
                              _num(data.get("T_z"))))
    if guarantee:
        lines += ["", "### Guarantee", ""]
        lines += _table(("Design", "R_z", "d̄_z", "T_z"), guarantee)
    sim = cert.get("simulation")
    if isinstance(sim, Mapping) and isinstance(sim.get("worst"), Mapping):
        ratio = _num(sim["worst"].get("ratio_to_d_z"))
        lines += ["", f"Worst simulated case: max ||z|| / d̄_z = {ratio}."]

    if decision is not None:
        lines += ["", diff_table(decision).rstrip("\n")]

    repairs = cert.get("repairs") or []
    if repairs:
        lines += ["", "### What would repair it", ""]
        lines += [f"- {_cell(r)}" for r in repairs]
    return "\n".join(lines) + "\n"
