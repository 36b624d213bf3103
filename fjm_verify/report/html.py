"""The certificate a design review reads: certificate data -> one self-contained HTML file.

:func:`render_html` turns a certificate.json document (the dict, nothing else) into a view
of display strings and hands it to the jinja2 template ``templates/certificate.html.j2``,
which only lays it out. Nothing is computed here beyond formatting, the signed margin a check
already carries, and which numbers are estimates (from the ``method`` and ``estimate`` fields
the stages record). docs/certificate.md describes every field read.

The file is self-contained: CSS inline, figures inline as SVG (:mod:`.figures`), no script,
no external reference of any kind, so it opens offline and prints as it looks. The PDF
(:mod:`.pdf`) is made from the same HTML.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .figures import RenderedFigure, render_figures

#: Top-level keys the report renders in a section of its own; any other key goes to
#: "Further data" so that nothing in a certificate is hidden from the reviewer.
KNOWN_KEYS = frozenset({
    "schema", "verdict", "reason", "quick", "spec", "coverage", "constants", "checks",
    "repair_nominal", "bounding", "evidence", "evidence_detail", "required", "lyapunov",
    "synthesis", "gain_search", "simulation", "figures", "repairs", "provenance", "controller",
    "robot",
})

#: Printed in the report: what the symbols mean, for a reviewer who has not read the paper.
GLOSSARY = (
    ("z = (z1, z2)", "error state: z1 = (q − q_d, q̇) of the links, z2 = (θ − u1, θ̇ − u̇1) "
                     "of the motors relative to the implanted control u1 (11), (23)"),
    ("ρ_E1", "largest norm of E1 = K̄⁻¹D̄D⁻¹K − I over the parameter box (16), (18): how far "
             "the nominal link model is from the true one; must be < 1/√n (< 1 if D is "
             "known)"),
    ("λ_E2", "smallest eigenvalue of E2 = J̄J⁻¹ − I (33): the rotor-inertia mismatch; must "
             "be > −1"),
    ("α", "lower bound on the link inertia matrix, D(q, σ) ≥ αI (38)"),
    ("ρ_k", "bound on the coupling ‖P1 B1‖ between the two subsystems (46), (47)"),
    ("γ1, γ2", "smallest and largest eigenvalue of P1, P2: γ1‖z‖² ≤ V ≤ γ2‖z‖² (42)"),
    ("γ3", "decay rate in V̇ ≤ −γ3‖z‖² + ε̄ (54), (55); condition (54) is γ3 > 0"),
    ("ε̄", "the boundary layers' contribution, nε1/2 + ε2(1 + λ_E2)/2 (56)"),
    ("R_z, d̄_z", "R_z = √(ε̄/γ3); d̄_z = R_z√(γ2/γ1) is the guaranteed ultimate bound on "
                 "‖z(t)‖ (57), (59)"),
    ("T_z", "time after which ‖z(t)‖ ≤ d is guaranteed, at the stated target d > d̄_z (58), "
            "corrected"),
)

_DESIGNS = (
    ("lyapunov", "As specified", "the spec's gains and Q1, Q2 (or P1, P2)"),
    ("synthesis", "Synthesised P1, P2", "SDP under the spec's gain budget, spec's gains"),
    ("gain_search", "Searched gains", "gain search under the spec's pole budget, with its "
                                      "own synthesis"),
)


# ---- formatting -----------------------------------------------------------------------------

def num(x: Any, digits: int = 6) -> str:
    """A number for display: 6 significant digits, '—' for absent, yes/no for booleans."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "—"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        if x == 0.0:
            return "0"  # also -0.0
        text = f"{x:.{digits}g}"
        return text.replace("-", "−")
    return str(x)


def _vector(values: Any, digits: int = 4) -> str:
    if not isinstance(values, Sequence) or isinstance(values, str):
        return num(values)
    return "(" + ", ".join(num(v, digits) for v in values) + ")"


def _assignments(values: Any, digits: int = 4) -> str:
    if not isinstance(values, Mapping) or not values:
        return ""
    return ", ".join(f"{k} = {num(v, digits)}" for k, v in values.items())


def witness_text(w: Any) -> str:
    """A witness (the point where an extreme was found) as one line, '—' when there is none.

    Reads the keys the stages write: ``q`` (configuration), ``sigma`` (parameter values),
    ``sigma_rate``, ``z`` (error state), ``nominal`` and, for a derived constant, one witness
    per ingredient (e.g. ``alpha``, ``beta``).
    """
    if not isinstance(w, Mapping) or not w:
        return "—"
    parts = []
    if isinstance(w.get("q"), Sequence):
        parts.append("q = " + _vector(w["q"]))
    if isinstance(w.get("z"), Sequence):
        parts.append("z = " + _vector(w["z"], 3))
    if w.get("sigma"):
        parts.append("σ: " + _assignments(w["sigma"]))
    if w.get("sigma_rate"):
        parts.append("dσ/dt: " + _assignments(w["sigma_rate"]))
    if w.get("nominal"):
        parts.append("nominal: " + _assignments(w["nominal"]))
    for key, sub in w.items():
        if key in ("q", "z", "sigma", "sigma_rate", "nominal"):
            continue
        if isinstance(sub, Mapping):
            parts.append(f"{key} at " + witness_text(sub))
        elif sub is not None:
            parts.append(f"{key} = {num(sub) if not isinstance(sub, list) else _vector(sub)}")
    return "; ".join(parts) or "—"


def _section(cert: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    """``cert[name]`` when it is an object, else an empty one (absent or malformed)."""
    v = cert.get(name)
    return v if isinstance(v, Mapping) else {}


# ---- evidence: which numbers are estimates ----------------------------------------------------

#: Evidence classes shown next to each check and constant.
EVIDENCE = {
    "proven": "proven: a sound bound over the whole set (closed form, interval arithmetic with "
              "outward rounding, branch and bound), or for a failure a point where it fails",
    "probabilistic": "probabilistic: a clean sample of N points from the stated distribution: "
                     "the set where it fails has probability at most eps with confidence "
                     "1 - beta (the scenario approach); not a worst case",
    "exact": "exact: closed form, a monotonicity argument or interval arithmetic over the whole "
             "box or set",
    "estimate": "estimate: sampled or sampled then locally optimised; a sampled maximum can "
                "only underestimate the true maximum (a minimum, overestimate)",
    "derived": "computed exactly from constants that are themselves estimates",
    "simulated": "found by simulating sampled scenarios: it can refute the guarantee, never "
                 "prove it",
    "not run": "not evaluated (a prerequisite failed)",
}


def evidence(method: Any, estimate: Any = None, rests_on_estimates: bool = True) -> str:
    """The evidence class of a number from its recorded ``method`` and ``estimate`` flag."""
    m = str(method or "").lower()
    if m.startswith("not run") or m == "skipped":
        return "not run"
    if m == "simulated":
        return "simulated"
    if estimate is True and ("sampled" in m or "optimised" in m or "optimized" in m):
        return "estimate"
    if m == "rigorous" or estimate is False:
        return "exact"
    if "sampled" in m or "optimised" in m or "optimized" in m or estimate is True:
        return "estimate"
    return "derived" if rests_on_estimates else "exact"


# Where the witness of a check lives when the check itself carries none (certificates of
# schema 1 before checks carried ``witness``).
_WITNESS_SOURCE = {
    "assumption-2": ("constants", "rho_E1"),
    "assumption-3": ("constants", "lambda_E2"),
    "assumption-4": ("constants", "alpha"),
    "bounding-rho1": ("bounding", "rho1"),
    "bounding-rho2": ("bounding", "rho2"),
}


def _check_witness(cert: Mapping[str, Any], chk: Mapping[str, Any]) -> str:
    if "witness" in chk:
        return witness_text(chk.get("witness"))
    cid = str(chk.get("id"))
    if cid == "assumption-2" and _section(cert, "constants").get("d_known"):
        source: tuple[str, str] | None = ("constants", "rho_E1_known_D")
    else:
        source = _WITNESS_SOURCE.get(cid)
    if source is not None:
        sec = _section(cert, source[0]).get(source[1])
        if isinstance(sec, Mapping):
            return witness_text(sec.get("witness"))
    if cid == "operating-region":
        x0 = _section(cert, "lyapunov").get("initial_state_of_r0")
        if isinstance(x0, Sequence) and x0:
            return "initial state of r0 (q − q_d, q̇, θ − q, θ̇) = " + _vector(x0, 3)
    if cid == "condition-54":
        lyap = _section(cert, "lyapunov")
        if lyap.get("tau1") is not None:
            return f"τ1 = {num(lyap.get('tau1'))} ({lyap.get('tau1_rule', 'rule not stated')})"
    return "—"


def _any_estimate(cert: Mapping[str, Any]) -> bool:
    return any(isinstance(c, Mapping) and c.get("estimate") is True
               for c in _section(cert, "constants").values())


# ---- the view ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Row:
    """One labelled value in a two-column table."""

    label: str
    """The label; symbols with '_' are typeset as subscripts when ``math``."""
    value: str
    """The value, plain text."""
    note: str = ""
    """A smaller line under the value."""
    cls: str = ""
    """An evidence class (see :data:`EVIDENCE`) shown as a badge, or ''."""
    math: bool = True
    """False for labels taken from the certificate (spec keys such as 'link_acceleration')."""


def _check_rows(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    rests = _any_estimate(cert)
    rows = []
    for chk in cert.get("checks") or []:
        if not isinstance(chk, Mapping):
            continue
        # schema 2 states the evidence; schema 1 certificates get it from the method
        ev = str(chk["evidence"]).replace("not-run", "not run") \
            if isinstance(chk.get("evidence"), str) else \
            evidence(chk.get("method"), chk.get("estimate"), rests)
        if ev not in EVIDENCE:
            ev = "estimate"
        value = num(chk.get("value"))
        if ev == "estimate" and chk.get("value") is not None:
            value = "≈ " + value
        relation = str(chk.get("relation") or "")
        rows.append({
            "id": str(chk.get("id", "?")),
            "title": str(chk.get("title", "")),
            "equation": str(chk.get("equation") or "—"),
            "value": value,
            "limit": f"{relation} {num(chk.get('limit'))}".strip(),
            "margin": num(chk.get("margin")),
            "margin_negative": isinstance(chk.get("margin"), int | float)
                               and not isinstance(chk.get("margin"), bool)
                               and chk["margin"] < 0,
            "method": str(chk.get("method") or "—"),
            "evidence": ev,
            "witness": _check_witness(cert, chk),
            "holds": bool(chk.get("holds")),
            "message": str(chk.get("message") or ""),
        })
    return rows


def _constant_rows(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    labels = {
        "alpha": ("α", "min λ_min(D) over q and σ, Assumption 4 (38)"),
        "rho_E1": ("ρ_E1", "max ‖E1‖, D uncertain, Assumption 2 (18)"),
        "rho_E1_known_D": ("ρ_E1 (D known)", "max ‖K̄⁻¹ΔK‖, Remark after (18)"),
        "lambda_E2": ("λ_E2", "min λ_min(E2), Assumption 3 (33)"),
        "rho_k": ("ρ_k", "coupling bound ‖P1 B1‖, (46), (47)"),
        "k_max": ("k_max", "max ‖K‖ over the box"),
        "beta_DinvK": ("β", "max ‖D⁻¹K‖ over q and σ (tight ρ_k)"),
    }
    for name, c in _section(cert, "constants").items():
        if not isinstance(c, Mapping):
            continue
        symbol, meaning = labels.get(name, (name, ""))
        ev = evidence(c.get("method"), c.get("estimate"), True)
        value = num(c.get("value"))
        extra = []
        bracket = c.get("bound")
        if isinstance(bracket, Mapping):
            lo, hi = bracket.get("lower"), bracket.get("upper")
            if isinstance(lo, int | float) and isinstance(hi, int | float):
                ev = "proven"
                gap = bracket.get("gap")
                gap_text = (f", gap {100 * gap:.2g} %" if isinstance(gap, int | float)
                            and not isinstance(gap, bool) and bracket.get("boxes") else "")
                extra.append(f"proven bracket [{num(lo)}, {num(hi)}]"
                             + (f" by {bracket.get('method')}" if bracket.get("boxes") else "")
                             + (f", {num(bracket.get('boxes'))} boxes" if bracket.get("boxes")
                                else "") + gap_text)
            else:
                extra.append("not proven: " + str(bracket.get("note") or "no finite bound"))
        if ev == "estimate":
            value = "≈ " + value
        if c.get("note"):
            extra.append(str(c["note"]))
        if name == "rho_k":
            if c.get("paper_47") is not None:
                extra.append(f"paper's (47): {num(c.get('paper_47'))}; tight: "
                             f"{num(c.get('tight'))}; used: {c.get('form', '?')}")
        if c.get("best_sample") is not None and c.get("best_sample") != c.get("value"):
            extra.append(f"best sample before local optimisation: {num(c.get('best_sample'))}")
        rows.append({
            "name": name, "symbol": symbol, "meaning": meaning, "value": value,
            "method": str(c.get("method") or "—"), "evidence": ev,
            "samples": num(c.get("samples")),
            "starts": num(c.get("optimizer_starts")) if "optimizer_starts" in c else "—",
            "seed": num(c.get("seed")) if "seed" in c else "—",
            "witness": witness_text(c.get("witness")),
            "note": "; ".join(extra),
        })
    return rows


def _parameter_rows(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    params = _section(cert, "coverage").get("parameters")
    if not isinstance(params, Mapping):
        return rows
    for name, p in params.items():
        if not isinstance(p, Mapping):
            continue
        lo, hi, nominal = p.get("min"), p.get("max"), p.get("nominal")
        outside = (isinstance(lo, int | float) and isinstance(hi, int | float)
                   and isinstance(nominal, int | float) and not lo <= nominal <= hi)
        if p.get("time_varying"):
            variation = str(p.get("variation") or "time-varying (any signal in the range)")
            rate = num(p.get("rate")) if p.get("rate") is not None else "not stated"
        else:
            variation, rate = "constant (unknown)", "—"
        rows.append({
            "name": str(name), "nominal": num(nominal), "min": num(lo), "max": num(hi),
            "unit": str(p.get("unit") or ""), "variation": variation, "rate": rate,
            "outside": outside,
        })
    return rows


def _initial_rows(coverage: Mapping[str, Any]) -> list[Row]:
    labels = {"q_error": "|q − q_d| ≤", "dq": "|q̇| ≤", "deflection": "|θ − q| ≤",
              "dtheta": "|θ̇| ≤"}
    init = coverage.get("initial_set")
    rows: list[Row] = []
    if isinstance(init, Mapping):
        for key, value in init.items():
            rows.append(Row(labels.get(key, str(key)), _vector(value, 6) if value is not None
                            else "0 (at rest)", math=key in labels))
    return rows


def _controller_rows(cert: Mapping[str, Any]) -> list[Row]:
    """Structure and gains: from ``controller`` when the pipeline records it, else from the
    sections that carry parts of it."""
    rows: list[Row] = []
    ctl = cert.get("controller")
    bounding = _section(cert, "bounding")
    lyap = _section(cert, "lyapunov")
    if isinstance(ctl, Mapping):
        for key, value in ctl.items():
            if isinstance(value, Mapping):
                value = _assignments(value, 6) or "—"
            elif isinstance(value, list):
                value = _vector(value, 6)
            else:
                value = num(value)
            rows.append(Row(str(key), str(value), math=False))
        return rows
    if bounding.get("structure"):
        rows.append(Row("structure", str(bounding["structure"]),
                        "robust-only: the paper's u1 (23) and u (36) as printed; "
                        "computed-torque+robust: nominal compensation plus robust terms"))
    gains = lyap.get("gains")
    if isinstance(gains, Mapping):
        for key, value in gains.items():
            rows.append(Row(f"gain {key}", _vector(value, 6), "per joint"))
    given = lyap.get("given")
    if isinstance(given, Mapping):
        rows.append(Row("weighting given as",
                        ", ".join(f"subsystem {k}: {v}" for k, v in given.items())))
    for key in ("rho1", "rho2"):
        b = bounding.get(key)
        if isinstance(b, Mapping) and isinstance(b.get("rho"), Mapping):
            rows.append(Row(f"bounding function {key}", str(b["rho"].get("text") or "—"),
                            f"source: {b.get('source', '?')}"))
    if lyap.get("eps_bar") is not None:
        rows.append(Row("ε̄ (boundary layers, (56))", num(lyap.get("eps_bar"))))
    return rows


#: Matrix entries below this fraction of the largest entry are shown as '≈0' (solver round-off;
#: the exact values are in certificate.json).
TINY = 1e-6


def _matrix(m: Any) -> list[list[dict[str, Any]]] | None:
    if not isinstance(m, Sequence) or not m or not all(isinstance(r, Sequence) for r in m):
        return None
    flat = [abs(v) for r in m for v in r if isinstance(v, int | float)]
    scale = max(flat) if flat else 0.0
    out = []
    for r in m:
        row = []
        for v in r:
            tiny = (isinstance(v, int | float) and v != 0 and scale > 0
                    and abs(v) < TINY * scale)
            row.append({"text": "≈0" if tiny else num(v, 4), "tiny": tiny,
                        "faint": tiny or v == 0})
        out.append(row)
    return out


def _design(name: str, data: Mapping[str, Any]) -> dict[str, Any]:
    """One Lyapunov/SDP result as display values (section lyapunov, synthesis, or the design of
    gain_search)."""
    matrices = [(k, m) for k in ("P1", "P2", "Q1", "Q2")
                if (m := _matrix(data.get(k))) is not None]
    cond = _section(data, "condition_54")
    joint = _section(data, "joint")
    solver = _section(data, "solver")
    recheck = _section(data, "recheck")
    tau = num(data.get("tau1"))
    if data.get("tau1_rule"):
        tau += f" ({data['tau1_rule']})"
    dt = data.get("d_target")
    t_z = num(data.get("T_z"))
    if data.get("T_z") is not None and dt is not None:
        t_z += f" at d = {num(dt)}"
        if data.get("d_target_rule"):
            t_z += f" ({data['d_target_rule']})"
    return {
        "holds54": cond.get("holds"),
        "values": {
            "condition (54) holds": num(cond.get("holds")),
            "τ1": tau,
            "ρ_k": num(data.get("rho_k")),
            "λ_min(Q1), λ_min(Q2)": f"{num(cond.get('lam_min_Q1'))}, "
                                    f"{num(cond.get('lam_min_Q2'))}",
            "γ1": num(data.get("gamma1")),
            "γ2": num(data.get("gamma2")),
            "γ3": num(data.get("gamma3")),
            "ε̄": num(data.get("eps_bar")),
            "R_z": num(data.get("R_z")),
            "d̄_z (ultimate bound)": num(data.get("d_z")),
            "r0 = max ‖z(0)‖": num(data.get("r0")),
            "d(r0): bound for all t": num(data.get("d_uniform")),
            "T_z": t_z,
            "T_z, comparison lemma": num(data.get("T_z_comparison")),
            "joint certificate: holds, κ, d̄_z": (
                f"{num(joint.get('holds'))}, {num(joint.get('kappa'))}, "
                f"{num(joint.get('d_z'))}" if joint else "—"),
            "solver status (see Reproducibility)": (
                f"{solver.get('status', '?')}, "
                f"{'verified' if solver.get('verified') else 'NOT verified'}"
                if solver else "—"),
            "independent re-check": (("passed" if recheck.get("passed") else "FAILED: "
                                      + "; ".join(str(p) for p in recheck.get("problems")
                                                  or []))
                                     if recheck else "—"),
        },
        "explanation": str(cond.get("explanation") or ""),
        "matrices": matrices,
        "tiny_entries": any(c["tiny"] for _, m in matrices for row in m for c in row),
        "gains": [(k, _vector(v, 6)) for k, v in (data.get("gains") or {}).items()]
                 if isinstance(data.get("gains"), Mapping) else [],
        "notes": [str(n) for n in data.get("notes") or []],
        "coupling": (str(data["coupling"].get("method"))
                     if isinstance(data.get("coupling"), Mapping)
                     and data["coupling"].get("method") else ""),
        "failed": data.get("status") == "failed",
        "message": str(data.get("message") or ""),
        "budget": "",
        "search": [],
        "search_note": "",
    }


def _designs(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    out = []
    for key, title, what in _DESIGNS:
        sec = cert.get(key)
        if not isinstance(sec, Mapping):
            continue
        data = _section(sec, "design") if key == "gain_search" and _section(sec, "design") \
            else sec
        d = _design(key, data)
        d.update({"key": key, "title": title, "what": what})
        if key == "gain_search":
            d["search"] = [
                Row("improvement of d̄_z over the synthesis", num(sec.get("improvement"))),
                Row("objective", str(sec.get("objective") or "—")),
                Row("evaluations, starts, seed",
                    f"{num(sec.get('evaluations'))}, {num(sec.get('starts'))}, "
                    f"{num(sec.get('seed'))}"),
                Row("stopped by", str(sec.get("stopped_by") or "—")),
            ]
            d["search_note"] = str(sec.get("note") or "")
            if sec.get("status") == "failed":
                d["failed"], d["message"] = True, str(sec.get("message") or "")
        if key == "synthesis" and isinstance(sec.get("budget"), Mapping):
            b = sec["budget"]
            d["budget"] = (f"λ_max(P1) ≤ {num(b.get('lam_max_P1'))}, λ_max(P2) ≤ "
                           f"{num(b.get('lam_max_P2'))} ({b.get('source', '?')})")
        out.append(d)
    return out


def _soundness_rows(sound: Any) -> list[Row]:
    """Whether ρ itself is finite and >= 0 on the operating set (docs/limits.md)."""
    if not isinstance(sound, Mapping):
        return []
    status = str(sound.get("status", "?"))
    ev = "exact" if status == "proven" else ""
    text = {"proven": f"proven: ρ in [{num(sound.get('lower'))}, {num(sound.get('upper'))}] "
                      f"({num(sound.get('boxes'))} interval boxes)",
            "refuted": "REFUTED: see the witness", "undecided": "UNDECIDED: not proven"
            }.get(status, status)
    return [Row("ρ finite and ≥ 0 on the operating set", text,
                str(sound.get("message") or ""), ev)]


def _bounding(cert: Mapping[str, Any]) -> list[dict[str, Any]]:
    out = []
    for key, sec in _section(cert, "bounding").items():
        if not isinstance(sec, Mapping):
            continue
        rho = _section(sec, "rho")
        ev = evidence(sec.get("method"), sec.get("estimate"), True)
        ratio = num(sec.get("ratio"))
        if ev == "estimate" and sec.get("ratio") is not None:
            ratio = "≈ " + ratio
        out.append({
            "name": str(sec.get("name") or key),
            "holds": bool(sec.get("holds")),
            "rows": [
                Row("bounding function", str(rho.get("text") or "—"),
                    f"source: {sec.get('source', '?')}; subsystem {rho.get('subsystem', '?')}"),
                Row("division factor (1 − √n ρ_E1 or 1 + λ_E2)", num(sec.get("factor"))),
                *_soundness_rows(sec.get("soundness")),
                Row("max ‖w‖ / (factor · |ρ|), must be ≤ 1", ratio),
                Row("region", str(sec.get("region") or "—")),
                Row("method, samples, seed", f"{sec.get('method', '?')}, "
                    f"{num(sec.get('samples'))}, {num(sec.get('seed'))}", "", ev),
                Row("witness (largest ratio found)", witness_text(sec.get("witness"))),
            ],
            "message": str(sec.get("message") or ""),
        })
    return out


def _signal_text(sig: Any) -> str:
    """One parameter signal of a scenario (search.py's description) as text."""
    if not isinstance(sig, Mapping) or len(sig) != 1:
        return num(sig) if not isinstance(sig, Mapping) else _assignments(sig)
    kind, data = next(iter(sig.items()))
    if kind == "constant":
        return f"constant {num(data)}"
    if kind == "piecewise" and isinstance(data, Mapping):
        levels = " → ".join(num(v) for v in data.get("levels", []))
        starts = ", ".join(num(v) for v in data.get("ramp_start", []))
        return f"piecewise {levels} (ramps from t = {starts} s, at the rate bound)"
    if isinstance(data, Mapping):
        return f"{kind}: {_assignments(data)}"
    return f"{kind}: {num(data) if not isinstance(data, Sequence) else _vector(data)}"


def tree(value: Any, depth: int = 0) -> dict[str, Any]:
    """A nested value as a display tree: {'kind': 'scalar'|'list'|'map', ...}.

    Long numeric lists are summarised (first values and the count), so that a section the
    report does not know in advance (e.g. a new ``simulation`` field) is still shown whole in
    structure, and readable.
    """
    if isinstance(value, Mapping):
        return {"kind": "map", "items": [(str(k), tree(v, depth + 1)) for k, v in value.items()]}
    if isinstance(value, Sequence) and not isinstance(value, str):
        if all(not isinstance(v, Mapping | list | tuple) for v in value):
            head = ", ".join(num(v) for v in value[:8])
            more = f", … ({len(value)} values)" if len(value) > 8 else ""
            return {"kind": "scalar", "text": f"[{head}{more}]"}
        if all(isinstance(v, Sequence) and not isinstance(v, str) for v in value) \
                and len(value) > 8:
            return {"kind": "scalar", "text": f"[{len(value)} lists]"}
        return {"kind": "list", "items": [tree(v, depth + 1) for v in value]}
    return {"kind": "scalar", "text": num(value)}


def _scenario_bound_lines(coverage: Mapping[str, Any]) -> list[str]:
    """What a clean sample shows, one line per sampled family (docs/limits.md)."""
    bound = coverage.get("scenario_bound")
    if not isinstance(bound, Mapping):
        return []
    out = []
    for key, what in (("constants", "the assumption constants"),
                      ("bounding", "the bounding functions")):
        part = bound.get(key)
        if isinstance(part, Mapping):
            out.append(f"{what}: a check that holds on its {num(part.get('samples'))} "
                       f"samples leaves, with confidence 1 − {num(bound.get('beta'))}, a "
                       f"violating set of probability at most {num(part.get('eps'))} under the "
                       f"sampling distribution ({part.get('distribution', '')}): not a "
                       "worst-case bound")
    return out


def _simulation(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    sim = cert.get("simulation")
    if not isinstance(sim, Mapping):
        return None
    worst = _section(sim, "worst")
    rows = []
    if sim.get("scenarios") is not None:
        rows.append(Row("scenarios simulated", num(sim.get("scenarios"))))
    if sim.get("horizon") is not None:
        rows.append(Row("horizon [s] (scenarios integrated to its end)",
                        f"{num(sim.get('horizon'))} ({num(sim.get('integrated'))})"))
    steps = sim.get("steps")
    if isinstance(steps, Mapping):
        rows.append(Row("integrator steps (accepted, rejected; fewest–most per scenario)",
                        f"{num(steps.get('accepted'))}, {num(steps.get('rejected'))}; "
                        f"{num(steps.get('fewest_per_scenario'))}–"
                        f"{num(steps.get('most_per_scenario'))}"))
    methods = sim.get("methods")
    if isinstance(methods, Mapping):
        counts = {k: (v.get("count") if isinstance(v, Mapping) else v)
                  for k, v in methods.items()}
        rows.append(Row("scenarios by method", _assignments(counts, 6)))
    elif isinstance(methods, Sequence) and not isinstance(methods, str):
        rows.append(Row("methods", ", ".join(str(m) for m in methods)))
    for key, label in (("ratio_to_d_z", "worst max ‖z(t)‖ after T_z / d̄_z (must be ≤ 1)"),
                       ("max_z_after_T_z", "worst max ‖z(t)‖ after T_z"),
                       ("t_entry", "latest entry time into the ball ‖z‖ ≤ d̄_z [s]")):
        if key in worst:
            rows.append(Row(label, num(worst.get(key))))
    if worst.get("sigma") is not None:
        sigma = worst["sigma"]
        rows.append(Row("worst scenario σ(t)", "; ".join(
            f"{k}: {_signal_text(v)}" for k, v in sigma.items())
            if isinstance(sigma, Mapping) else str(sigma)))
    x0 = worst.get("x0")
    if isinstance(x0, Mapping):
        rows.append(Row("worst scenario x0", ", ".join(
            f"{k} = {_vector(v) if isinstance(v, Sequence) else num(v)}"
            for k, v in x0.items())))
    for key, label in (("observed_ultimate_bound", "observed ultimate bound (largest tail "
                        "‖z‖; a sampled value, a lower estimate)"),
                       ("conservatism_ratio", "conservatism: observed bound / d̄_z")):
        if key in sim:
            rows.append(Row(label, num(sim.get(key))))
    statuses = sim.get("statuses")
    if isinstance(statuses, Mapping):
        rows.append(Row("integration statuses", _assignments(statuses)))
    mons = _section(sim, "monitors").get("monitors")
    if isinstance(mons, Mapping):
        for name, m in mons.items():
            if isinstance(m, Mapping):
                state = "holds" if m.get("holds") else (
                    f"FAILS ({num(m.get('violations'))} of {num(m.get('points'))} points)")
                rows.append(Row(f"monitor {name}: {m.get('inequality', '')}",
                                f"{state}; {m.get('note', '')}"))
    base = sim.get("baseline")
    if isinstance(base, Mapping):
        for who in ("robust", "baseline"):
            perf = base.get(who)
            if isinstance(perf, Mapping):
                rows.append(Row(f"§V comparison, {perf.get('label', who)}",
                                f"steady-state error {num(perf.get('steady_state_error'))} rad, "
                                f"settling time {num(perf.get('settling_time'))} s, peak torque "
                                f"{num(perf.get('peak_torque'))}"))
        if base.get("verdict"):
            rows.append(Row("§V comparison: does the paper's claim reproduce?",
                            str(base.get("verdict"))))
        if isinstance(base.get("assumptions"), Sequence):
            rows.append(Row("§V comparison: assumptions chosen here",
                            "; ".join(str(a) for a in base["assumptions"])))
    for var in sim.get("baseline_variants") or []:
        if isinstance(var, Mapping) and var.get("verdict"):
            rows.append(Row(f"§V comparison, variant {var.get('structure', '')} (not the "
                            "design under test)", str(var.get("verdict"))))
    uub = sim.get("uub")
    if isinstance(uub, Mapping) and uub.get("reason"):
        rows.append(Row("simulation-uub", str(uub.get("reason"))))
    return {"rows": rows, "tree": tree(sim)}


def _solver_rows(cert: Mapping[str, Any]) -> list[dict[str, str]]:
    rows = []
    for key, title, _ in _DESIGNS:
        sec = cert.get(key)
        if not isinstance(sec, Mapping):
            continue
        data = _section(sec, "design") if key == "gain_search" and _section(sec, "design") \
            else sec
        s: Mapping[str, Any] | None = _section(data, "solver") or None
        r = _section(data, "recheck")
        if s is None:
            if sec.get("status") == "failed":
                rows.append({"design": title, "solver": "—", "status": "failed",
                             "raw": "—", "verified": "—", "residual": "—", "recheck": "—",
                             "solves": "—"})
            continue
        rows.append({
            "design": title, "solver": str(s.get("name") or "?"),
            "status": str(s.get("status") or "?"), "raw": str(s.get("raw_status") or "—"),
            "verified": num(s.get("verified")), "residual": num(s.get("residual"), 3),
            "recheck": "passed" if r.get("passed") else ("failed" if r else "—"),
            "solves": num(s.get("solves")),
        })
    return rows


def _decision(cert: Mapping[str, Any], checks: list[dict[str, Any]]) -> dict[str, Any]:
    certified = cert.get("verdict") == "certified"
    failing = [c["id"] for c in checks if not c["holds"]]
    estimates = [c["id"] for c in checks if c["evidence"] in ("estimate", "derived")]
    probabilistic = [c["id"] for c in checks if c["evidence"] == "probabilistic" and c["holds"]]
    if certified:
        line = (f"All {len(checks)} checks hold. The controller as specified meets the "
                "assumptions and conditions of the guarantee over the region covered below.")
    elif failing:
        line = (f"{len(failing)} of {len(checks)} checks fail ({', '.join(failing)}). The "
                "controller as specified is not shown to meet its guarantee: do not ship it "
                "on the strength of this certificate.")
    else:
        line = ("The certificate is not certified although no check failed: see the reason. "
                "Do not ship on the strength of this certificate.")
    return {"certified": certified, "line": line, "failing": failing,
            "estimates": estimates, "probabilistic": probabilistic}


def _split_reason(text: str) -> tuple[str, str]:
    """The reason as (headline, detail): split at the first ' - ' the pipeline writes
    between the list of failing checks and the first failure's message."""
    head, _, rest = text.partition(" - ")
    return head, rest


def build_view(cert: Mapping[str, Any]) -> dict[str, Any]:
    """Everything the template shows, as display strings (no computation beyond formatting).

    Parameters
    ----------
    cert
        A certificate.json document.

    Returns
    -------
    dict
        The template's context; see templates/certificate.html.j2 for its use.
    """
    if not isinstance(cert, Mapping):
        raise TypeError(f"expected the certificate as a mapping (the JSON document), got "
                        f"{type(cert).__name__}")
    spec = _section(cert, "spec")
    coverage = _section(cert, "coverage")
    prov = _section(cert, "provenance")
    checks = _check_rows(cert)
    figures: list[RenderedFigure] = render_figures(cert)
    reason = str(cert.get("reason") or "")
    packages = _section(prov, "packages")
    other = {k: v for k, v in cert.items() if k not in KNOWN_KEYS}
    repair_nominal = _section(cert, "repair_nominal")
    return {
        "schema": str(cert.get("schema") or "—"),
        "spec_name": str(spec.get("name") or "unnamed spec"),
        "spec_path": str(spec.get("path") or "—"),
        "spec_sha256": str(spec.get("sha256") or "—"),
        "robot_name": str(spec.get("robot") or _section(cert, "robot").get("name") or ""),
        "description": str(spec.get("description") or ""),
        "verdict": str(cert.get("verdict") or "unknown"),
        "verdict_word": ("CERTIFIED" if cert.get("verdict") == "certified"
                         else "NOT CERTIFIED"),
        "verdict_evidence": (str(cert.get("evidence_detail") or "")
                             if cert.get("verdict") == "certified" else ""),
        "reason": reason,
        "reason_head": _split_reason(reason)[0],
        "reason_rest": _split_reason(reason)[1],
        "quick": bool(cert.get("quick")),
        "decision": _decision(cert, checks),
        "checks": checks,
        "evidence_legend": EVIDENCE,
        "constants": _constant_rows(cert),
        "d_known": _section(cert, "constants").get("d_known"),
        "parameters": _parameter_rows(cert),
        "controller": _controller_rows(cert),
        "configuration": [str(c) for c in coverage.get("configuration") or []],
        "prismatic_note": str(coverage.get("prismatic_note") or ""),
        "initial_set": _initial_rows(coverage),
        "operating_set": (_assignments(coverage.get("operating_set"), 6)
                          if isinstance(coverage.get("operating_set"), Mapping) else ""),
        "sampled_not_proven": [str(s) for s in coverage.get("sampled_not_proven") or []]
        + _scenario_bound_lines(coverage),
        "designs": _designs(cert),
        "bounding": _bounding(cert),
        "simulation": _simulation(cert),
        "figures": figures,
        "repairs": [str(r) for r in cert.get("repairs") or []],
        "failing_checks": [c for c in checks if not c["holds"]],
        "repair_nominal": {
            "values": _assignments(repair_nominal.get("nominal"), 6),
            "rho_E1": num(repair_nominal.get("rho_E1")),
            "limit": num(repair_nominal.get("limit")),
            "holds": repair_nominal.get("holds"),
            "rule": str(repair_nominal.get("rule") or ""),
        } if repair_nominal else None,
        "provenance": [
            Row("spec file", str(spec.get("path") or "—")),
            Row("spec sha256", str(spec.get("sha256") or "—")),
            Row("command line", str(prov.get("command") or "—")),
            Row("seed", num(prov.get("seed"))),
            Row("quick run", num(bool(cert.get("quick")))),
            Row("fjm-verify", str(prov.get("version") or "—")),
            Row("certificate schema", str(cert.get("schema") or "—")),
            Row("python", str(prov.get("python") or "—")),
            Row("platform", str(prov.get("platform") or "—")),
            Row("date (UTC)", str(prov.get("timestamp") or "—")),
        ],
        "packages": [(str(k), str(v) if v is not None else "not installed")
                     for k, v in packages.items()],
        "solvers": _solver_rows(cert),
        "timestamp": str(prov.get("timestamp") or ""),
        "version": str(prov.get("version") or ""),
        "glossary": GLOSSARY,
        "other": [(k, tree(v)) for k, v in other.items()],
    }


# ---- rendering --------------------------------------------------------------------------------

def _environment() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("fjm_verify", "templates"),
        autoescape=jinja2.select_autoescape(("html", "j2")),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["sym"] = symbols
    return env


_SUB = re.compile(r"([A-Za-zα-ωεγλρτκ̄]+)_([A-Za-z0-9]+)")


def symbols(text: str) -> Any:
    """Escape ``text`` and typeset the subscripts of symbols: 'd̄_z' -> 'd̄<sub>z</sub>'."""
    from markupsafe import Markup, escape

    escaped = str(escape(text))
    return Markup(_SUB.sub(lambda m: f"{m.group(1)}<sub>{m.group(2)}</sub>", escaped))


def render_html(cert: Mapping[str, Any]) -> str:
    """The certificate as one self-contained HTML document.

    Parameters
    ----------
    cert
        A certificate.json document (the parsed JSON, not the dataclass).

    Returns
    -------
    str
        HTML5 with inline CSS and inline SVG figures; no script, no external reference.
    """
    view = build_view(cert)
    return str(_environment().get_template("certificate.html.j2").render(**view))


def write_html(cert: Mapping[str, Any], path: Path, html: str | None = None) -> Path:
    """Write certificate.html atomically.

    Parameters
    ----------
    cert
        A certificate.json document.
    path
        The file to write (its folder is created).
    html
        The document when already rendered by :func:`render_html` (the CLI renders once for
        both HTML and PDF); rendered from ``cert`` when None.

    Raises
    ------
    OutputError
        When the file cannot be written (exit code 3).
    """
    text = render_html(cert) if html is None else html
    return _write(path, text.encode("utf-8"))


def _write(path: Path, data: bytes) -> Path:
    from .github import OutputError

    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from None
    return path
