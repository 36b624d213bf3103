"""The view of a certificate: every number and text the HTML report shows, as display
strings (no computation beyond formatting and which numbers are estimates, read from the
``method`` and ``estimate`` fields the stages record). :mod:`.html` hands it to the template;
docs/certificate.md describes every field read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .figures import RenderedFigure, render_figures

if TYPE_CHECKING:
    from ..results import (
        BoundingCheck,
        Certificate,
        Check,
        Constant,
        Coverage,
        Design,
        DesignSearch,
        GainSearch,
        NotRun,
        RhoK,
        Signal,
        Simulation,
        Soundness,
        Witness,
    )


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


# ---- formatting -----------------------------------------------------------------------------

def num(x: Any, digits: int = 6) -> str:
    """A number for display: ``digits`` (6) significant digits, '—' for absent, yes/no for
    booleans.

    Parameters
    ----------
    x
        The value: None, a bool, an int, a float, or anything else (shown as ``str(x)``).
    digits
        Significant digits of a finite, non-zero float.

    Returns
    -------
    str
        '—' for None and NaN; 'yes'/'no' for a bool; ``str(x)`` for an int; for a float '∞'
        or '−∞', '0' for zero (also -0.0), else ``digits`` significant digits (``g``
        format) with every '-' written as the minus sign '−'; ``str(x)`` for anything else.
    """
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


def _vector(values: Sequence[float | None], digits: int = 4) -> str:
    return "(" + ", ".join(num(v, digits) for v in values) + ")"


def _assignments(values: Mapping[str, Any], digits: int = 4) -> str:
    return ", ".join(f"{k} = {num(v, digits)}" for k, v in values.items())


def witness_text(w: Witness | Mapping[str, Witness] | None) -> str:
    """A witness (the point where an extreme was found) as one line, '—' when there is none.

    A derived constant (rho_k) has one witness per ingredient, e.g. ``alpha`` and ``beta``.
    """
    if w is None:
        return "—"
    if isinstance(w, Mapping):
        return "; ".join(f"{key} at {witness_text(sub)}" for key, sub in w.items()) or "—"
    parts = []
    if w.q is not None:
        parts.append("q = " + _vector(w.q))
    if w.z is not None:
        parts.append("z = " + _vector(w.z, 3))
    if w.sigma:
        parts.append("σ: " + _assignments(w.sigma))
    if w.sigma_rate:
        parts.append("dσ/dt: " + _assignments(w.sigma_rate))
    if w.nominal:
        parts.append("nominal: " + _assignments(w.nominal))
    return "; ".join(parts) or "—"


def _finite(x: float | None) -> bool:
    return x is not None and math.isfinite(x)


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


def evidence(method: str, estimate: bool | None = None, rests_on_estimates: bool = True
             ) -> str:
    """The evidence class of a constant or bounding function from its recorded ``method`` and
    ``estimate`` flag (checks state theirs: :attr:`~fjm_verify.results.Check.evidence`).

    Parameters
    ----------
    method
        The recorded method, compared case-insensitively: it starts with 'not run' or is
        'skipped', is 'simulated' or 'rigorous', or names 'sampled', 'optimised' or
        'optimized' (e.g. 'sampled+optimised').
    estimate
        The recorded estimate flag; None when the stage recorded none.
    rests_on_estimates
        For a method the rules below do not classify: whether it is computed from estimated
        constants ('derived') or not ('exact').

    Returns
    -------
    str
        A key of :data:`EVIDENCE`, by the first rule that applies: 'not run'; 'simulated';
        'estimate' when ``estimate`` is True and the method is sampled or optimised; 'exact'
        when the method is 'rigorous' or ``estimate`` is False (even for a sampled method);
        'estimate' when the method is sampled or optimised or ``estimate`` is True; else
        'derived' or 'exact' by ``rests_on_estimates``.
    """
    m = method.lower()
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


def _check_witness(cert: Certificate, chk: Check) -> str:
    """Where the value of a check was attained: the witness of the constant or bounding
    function it checks, the initial state of r0, or the tau1 of (54)."""
    const, bounding, lyap = cert.constants, cert.bounding, cert.lyapunov
    witnessed: dict[str, Constant | BoundingCheck | None] = {
        "assumption-2": const.rho_E1_known_D if const.d_known else const.rho_E1,
        "assumption-3": const.lambda_E2,
        "assumption-4": const.alpha,
        "bounding-rho1": bounding.rho1 if bounding is not None else None,
        "bounding-rho2": bounding.rho2 if bounding is not None else None,
    }
    source = witnessed.get(chk.id)
    if source is not None:
        return witness_text(source.witness)
    if chk.id == "operating-region" and lyap is not None and lyap.initial_state_of_r0:
        return "initial state of r0 (q − q_d, q̇, θ − q, θ̇) = " + _vector(
            lyap.initial_state_of_r0, 3)
    if chk.id == "condition-54" and lyap is not None:
        return f"τ1 = {num(lyap.tau1)} ({lyap.tau1_rule})"
    return "—"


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


def _check_rows(cert: Certificate) -> list[dict[str, Any]]:
    rows = []
    for chk in cert.checks:
        ev = chk.evidence.replace("not-run", "not run")
        value = num(chk.value)
        if ev == "estimate" and chk.value is not None:
            value = "≈ " + value
        rows.append({
            "id": chk.id,
            "title": chk.title,
            "equation": chk.equation or "—",
            "value": value,
            "limit": f"{chk.relation} {num(chk.limit)}".strip(),
            "margin": num(chk.margin),
            "margin_negative": chk.margin is not None and chk.margin < 0,
            "method": chk.method or "—",
            "evidence": ev,
            "witness": _check_witness(cert, chk),
            "holds": chk.holds,
            "message": chk.message,
        })
    return rows


#: Constant -> (symbol, meaning), in the order of the table.
_CONSTANTS = {
    "alpha": ("α", "min λ_min(D) over q and σ, Assumption 4 (38)"),
    "rho_E1": ("ρ_E1", "max ‖E1‖, D uncertain, Assumption 2 (18)"),
    "rho_E1_known_D": ("ρ_E1 (D known)", "max ‖K̄⁻¹ΔK‖, Remark after (18)"),
    "lambda_E2": ("λ_E2", "min λ_min(E2), Assumption 3 (33)"),
    "rho_k": ("ρ_k", "coupling bound ‖P1 B1‖, (46), (47)"),
    "k_max": ("k_max", "max ‖K‖ over the box"),
    "beta_DinvK": ("β", "max ‖D⁻¹K‖ over q and σ (tight ρ_k)"),
}


def _constant_row(name: str, c: Constant) -> dict[str, Any]:
    symbol, meaning = _CONSTANTS[name]
    ev = evidence(c.method, c.estimate, True)
    value = num(c.value)
    extra = []
    bracket = c.bound
    if bracket is not None:
        if _finite(bracket.lower) and _finite(bracket.upper):
            ev = "proven"
            gap_text = (f", gap {100 * bracket.gap:.2g} %"
                        if bracket.gap is not None and _finite(bracket.gap) and bracket.boxes
                        else "")
            extra.append(f"proven bracket [{num(bracket.lower)}, {num(bracket.upper)}]"
                         + (f" by {bracket.method}, {num(bracket.boxes)} boxes"
                            if bracket.boxes else "") + gap_text)
        else:
            extra.append("not proven: " + (bracket.note or "no finite bound"))
    if ev == "estimate":
        value = "≈ " + value
    if c.note:
        extra.append(c.note)
    if c.best_sample is not None and c.best_sample != c.value:
        extra.append(f"best sample before local optimisation: {num(c.best_sample)}")
    return {
        "name": name, "symbol": symbol, "meaning": meaning, "value": value,
        "method": c.method or "—", "evidence": ev, "samples": num(c.samples),
        "starts": num(c.optimizer_starts), "seed": num(c.seed),
        "witness": witness_text(c.witness), "note": "; ".join(extra),
    }


def _rho_k_row(c: RhoK) -> dict[str, Any]:
    symbol, meaning = _CONSTANTS["rho_k"]
    ev = evidence(c.method, c.estimate, True)
    value = num(c.value)
    if ev == "estimate":
        value = "≈ " + value
    note = (f"paper's (47): {num(c.paper_47)}; tight: {num(c.tight)}; used: {c.form}"
            if c.paper_47 is not None else "")
    return {
        "name": "rho_k", "symbol": symbol, "meaning": meaning, "value": value,
        "method": c.method or "—", "evidence": ev, "samples": num(c.samples),
        "starts": "—", "seed": "—", "witness": witness_text(c.witness), "note": note,
    }


def _constant_rows(cert: Certificate) -> list[dict[str, Any]]:
    const = cert.constants
    rows = [_constant_row(name, getattr(const, name))
            for name in ("alpha", "rho_E1", "rho_E1_known_D", "lambda_E2")]
    if const.rho_k is not None:
        rows.append(_rho_k_row(const.rho_k))
    rows += [_constant_row(name, getattr(const, name)) for name in ("k_max", "beta_DinvK")]
    return rows


def _parameter_rows(coverage: Coverage) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for name, p in coverage.parameters.items():
        if p.time_varying:
            variation = p.variation or "time-varying (any signal in the range)"
            if p.variation and p.variation_checked_until is not None:
                variation += (f" (shown in [min, max] and within the rate on "
                              f"[0, {num(p.variation_checked_until)}] s; not checked beyond)")
            rate = num(p.rate) if p.rate is not None else "not stated"
        else:
            variation, rate = "constant (unknown)", "—"
        rows.append({
            "name": name, "nominal": num(p.nominal), "min": num(p.min), "max": num(p.max),
            "variation": variation, "rate": rate,
            "outside": not p.min <= p.nominal <= p.max,
        })
    return rows


def _initial_rows(coverage: Coverage) -> list[Row]:
    init = coverage.initial_set
    return [Row(label, _vector(value, 6) if value is not None else "0 (at rest)")
            for label, value in (("|q − q_d| ≤", init.q_error), ("|q̇| ≤", init.dq),
                                 ("|θ − q| ≤", init.deflection), ("|θ̇| ≤", init.dtheta))]


def _gains(design: Design) -> list[tuple[str, str]]:
    g = design.gains
    return [(name, _vector(v, 6)) for name, v in
            (("L11", g.L11), ("L21", g.L21), ("L12", g.L12), ("L22", g.L22))]


def _controller_rows(cert: Certificate) -> list[Row]:
    """Structure, gains, weighting and bounding functions of the controller as specified."""
    rows: list[Row] = []
    bounding, lyap = cert.bounding, cert.lyapunov
    if bounding is not None and bounding.structure:
        rows.append(Row("structure", bounding.structure,
                        "robust-only: the paper's u1 (23) and u (36) as printed; "
                        "computed-torque+robust: nominal compensation plus robust terms"))
    if lyap is not None:
        rows += [Row(f"gain {key}", value, "per joint") for key, value in _gains(lyap)]
        rows.append(Row("weighting given as",
                        ", ".join(f"subsystem {k}: {v}" for k, v in lyap.given.items())))
    if bounding is not None:
        for b in (bounding.rho1, bounding.rho2):
            rows.append(Row(f"bounding function {b.name}", b.rho.text or "—",
                            f"source: {b.source}"))
    if lyap is not None:
        rows.append(Row("ε̄ (boundary layers, (56))", num(lyap.eps_bar)))
    return rows


#: Matrix entries below this fraction of the largest entry are shown as '≈0' (solver round-off;
#: the exact values are in certificate.json).
TINY = 1e-6


def _matrix(m: Sequence[Sequence[float]]) -> list[list[dict[str, Any]]] | None:
    if not m:
        return None
    flat = [abs(v) for r in m for v in r]
    scale = max(flat) if flat else 0.0
    out = []
    for r in m:
        row = []
        for v in r:
            tiny = v != 0 and scale > 0 and abs(v) < TINY * scale
            row.append({"text": "≈0" if tiny else num(v, 4), "tiny": tiny,
                        "faint": tiny or v == 0})
        out.append(row)
    return out


#: The Lyapunov sections, in the order of the table: (field, title, what it is).
_DESIGNS = (
    ("lyapunov", "As specified", "the spec's gains and Q1, Q2 (or P1, P2)"),
    ("synthesis", "Synthesised P1, P2", "SDP under the spec's gain budget, spec's gains"),
    ("gain_search", "Searched gains", "gain search under the spec's pole budget, with its "
                                      "own synthesis"),
)


def _design(data: Design) -> dict[str, Any]:
    """One Lyapunov/SDP result as display values (section lyapunov, synthesis, or the design of
    gain_search)."""
    matrices = [(k, m) for k, mat in (("P1", data.P1), ("P2", data.P2), ("Q1", data.Q1),
                                      ("Q2", data.Q2))
                if (m := _matrix(mat)) is not None]
    cond, joint, solver, recheck = data.condition_54, data.joint, data.solver, data.recheck
    tau = num(data.tau1)
    if data.tau1_rule:
        tau += f" ({data.tau1_rule})"
    t_z = num(data.T_z)
    if data.T_z is not None and data.d_target is not None:
        t_z += f" at d = {num(data.d_target)}"
        if data.d_target_rule:
            t_z += f" ({data.d_target_rule})"
    return {
        "values": {
            "condition (54) holds": num(cond.holds),
            "τ1": tau,
            "ρ_k": num(data.rho_k),
            "λ_min(Q1), λ_min(Q2)": f"{num(cond.lam_min_Q1)}, {num(cond.lam_min_Q2)}",
            "γ1": num(data.gamma1),
            "γ2": num(data.gamma2),
            "γ3": num(data.gamma3),
            "ε̄": num(data.eps_bar),
            "R_z": num(data.R_z),
            "d̄_z (ultimate bound)": num(data.d_z),
            "r0 = max ‖z(0)‖": num(data.r0),
            "d(r0): bound for all t": num(data.d_uniform),
            "T_z": t_z,
            "T_z, comparison lemma": num(data.T_z_comparison),
            "joint certificate: holds, κ, d̄_z":
                f"{num(joint.holds)}, {num(joint.kappa)}, {num(joint.d_z)}",
            "solver status (see Reproducibility)":
                f"{solver.status}, {'verified' if solver.verified else 'NOT verified'}",
            "independent re-check": ("passed" if recheck.passed else
                                     "FAILED: " + "; ".join(recheck.problems)),
        },
        "explanation": cond.explanation,
        "matrices": matrices,
        "tiny_entries": any(c["tiny"] for _, m in matrices for row in m for c in row),
        "gains": _gains(data),
        "notes": list(data.notes),
        "coupling": data.coupling.method,
        "failed": False,
        "message": "",
        "budget": "",
        "search": [],
        "search_note": "",
    }


def _not_run(section: NotRun) -> dict[str, Any]:
    """A design stage that did not run or failed: its column is empty, its text says why."""
    return {"values": {}, "explanation": "", "matrices": [], "tiny_entries": False,
            "gains": [], "notes": [], "coupling": "", "failed": True,
            "message": section.message, "budget": "", "search": [], "search_note": ""}


def _search_rows(sec: GainSearch) -> list[Row]:
    return [
        Row("improvement of d̄_z over the synthesis", num(sec.improvement)),
        Row("objective", sec.objective or "—"),
        Row("evaluations, starts, seed",
            f"{num(sec.evaluations)}, {num(sec.starts)}, {num(sec.seed)}"),
        Row("stopped by", sec.stopped_by or "—"),
    ]


def _designs(cert: Certificate) -> list[dict[str, Any]]:
    from ..results import GainSearch, NotRun, SynthesisedDesign

    out = []
    for key, title, what in _DESIGNS:
        sec = getattr(cert, key)
        if sec is None:
            continue
        if isinstance(sec, NotRun):
            d = _not_run(sec)
        elif isinstance(sec, GainSearch):
            d = _design(sec.design)
            d["search"] = _search_rows(sec)
            d["search_note"] = sec.note
        else:
            d = _design(sec)
            if isinstance(sec, SynthesisedDesign):
                b = sec.budget
                d["budget"] = (f"λ_max(P1) ≤ {num(b.lam_max_P1)}, λ_max(P2) ≤ "
                               f"{num(b.lam_max_P2)} ({b.source})")
        d.update({"key": key, "title": title, "what": what})
        out.append(d)
    return out


def _soundness_rows(sound: Soundness | None) -> list[Row]:
    """Whether ρ itself is finite and >= 0 on the operating set (docs/limits.md)."""
    if sound is None:
        return []
    ev = "exact" if sound.status == "proven" else ""
    text = {"proven": f"proven: ρ in [{num(sound.lower)}, {num(sound.upper)}] "
                      f"({num(sound.boxes)} interval boxes)",
            "refuted": "REFUTED: see the witness", "undecided": "UNDECIDED: not proven"
            }.get(sound.status, sound.status)
    return [Row("ρ finite and ≥ 0 on the operating set", text, sound.message, ev)]


def _bounding(cert: Certificate) -> list[dict[str, Any]]:
    if cert.bounding is None:
        return []
    out = []
    for sec in (cert.bounding.rho1, cert.bounding.rho2):
        ev = evidence(sec.method, sec.estimate, True)
        ratio = num(sec.ratio)
        if ev == "estimate" and sec.ratio is not None:
            ratio = "≈ " + ratio
        out.append({
            "name": sec.name,
            "holds": sec.holds,
            "rows": [
                Row("bounding function", sec.rho.text or "—",
                    f"source: {sec.source}; subsystem {sec.rho.subsystem}"),
                Row("division factor (1 − √n ρ_E1 or 1 + λ_E2)", num(sec.factor)),
                *_soundness_rows(sec.soundness),
                Row("max ‖w‖ / (factor · |ρ|), must be ≤ 1", ratio),
                Row("region", sec.region or "—"),
                Row("method, samples, seed", f"{sec.method}, "
                    f"{num(sec.samples)}, {num(sec.seed)}", "", ev),
                Row("witness (largest ratio found)", witness_text(sec.witness)),
            ],
            "message": sec.message,
        })
    return out


def _signal_text(sig: Signal) -> str:
    """One parameter signal of a scenario (search.py's description) as text: its parts (an
    expression, ramps, sinusoids, a constant or offset), joined by '+'."""
    parts = []
    if sig.expression is not None:
        parts.append(f"expression: {sig.expression}")
    if sig.piecewise is not None:
        levels = " → ".join(num(v) for v in sig.piecewise.levels)
        starts = ", ".join(num(v) for v in sig.piecewise.ramp_start)
        parts.append(f"piecewise {levels} (ramps from t = {starts} s, at the rate bound)")
    if sig.sinusoids is not None:
        s = sig.sinusoids
        parts.append(f"sinusoids: centre = {num(s.centre, 4)}, amplitude = "
                     f"{_vector(s.amplitude)}, omega = {_vector(s.omega)}, phase = "
                     f"{_vector(s.phase)}")
    if sig.constant is not None:
        parts.append(f"constant {num(sig.constant)}")
    if sig.offset is not None:
        parts.append(f"offset {num(sig.offset)}")
    return " + ".join(parts) or "—"


def tree(value: Any, depth: int = 0) -> dict[str, Any]:
    """A JSON value (a section's ``model_dump(mode="json")``) as a display tree:
    {'kind': 'scalar'|'list'|'map', ...}.

    Long numeric lists are summarised (first values and the count), so that a whole section is
    shown in structure, and readable.

    Parameters
    ----------
    value
        A JSON value: a mapping, a list (or other non-string sequence), or a scalar.
    depth
        Nesting level of ``value`` (0 at the top); passed on, one deeper, to the children,
        and not otherwise used.

    Returns
    -------
    dict
        ``{'kind': 'map', 'items': [(key, subtree), ...]}`` for a mapping (keys as strings,
        in order); ``{'kind': 'scalar', 'text': ...}`` for a scalar (:func:`num`), for a
        list of scalars (any length: ``[v1, ..., v8, … (N values)]``, the first eight and,
        beyond eight, the count) and for more than eight lists (``[N lists]``);
        ``{'kind': 'list', 'items': [subtree, ...]}`` for any other list.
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


def _scenario_bound_lines(coverage: Coverage) -> list[str]:
    """What a clean sample shows, one line per sampled family (docs/limits.md)."""
    bound = coverage.scenario_bound
    out = []
    for part, what in ((bound.constants, "the sampled estimates of the assumption constants "
                                         "(a check on a proven bracket does not rest on them)"),
                       (bound.bounding, "the bounding functions")):
        if part is not None:
            out.append(f"{what}: a check that holds on its {num(part.samples)} "
                       f"samples leaves, with confidence 1 − {num(bound.beta)}, a "
                       f"violating set of probability at most {num(part.eps)} under the "
                       f"sampling distribution ({part.distribution}): not a "
                       "worst-case bound")
    return out


def _simulation(sim: Simulation | None) -> dict[str, Any] | None:
    if sim is None:
        return None
    worst, steps = sim.worst, sim.steps
    rows = [
        Row("scenarios simulated", num(sim.scenarios)),
        Row("horizon [s] (scenarios integrated to its end)",
            f"{num(sim.horizon)} ({num(sim.integrated)})"),
        Row("integrator steps (accepted, rejected; fewest–most per scenario)",
            f"{num(steps.accepted)}, {num(steps.rejected)}; "
            f"{num(steps.fewest_per_scenario)}–{num(steps.most_per_scenario)}"),
        Row("scenarios by method",
            _assignments({k: m.count for k, m in sim.methods.items()}, 6)),
        Row("worst max ‖z(t)‖ after T_z / d̄_z (must be ≤ 1)", num(worst.ratio_to_d_z)),
        Row("worst max ‖z(t)‖ after T_z", num(worst.max_z_after_T_z)),
        Row("latest entry time into the ball ‖z‖ ≤ d̄_z [s]", num(worst.t_entry)),
        Row("worst scenario σ(t)", "; ".join(f"{k}: {_signal_text(v)}"
                                               for k, v in worst.sigma.items())),
        Row("worst scenario x0", ", ".join(f"{k} = {_vector(v)}" for k, v in (
            ("q", worst.x0.q), ("dq", worst.x0.dq), ("theta", worst.x0.theta),
            ("dtheta", worst.x0.dtheta)))),
        Row("observed ultimate bound (largest tail ‖z‖; a sampled value, a lower estimate)",
            num(sim.observed_ultimate_bound)),
        Row("conservatism: observed bound / d̄_z", num(sim.conservatism_ratio)),
        Row("integration statuses", _assignments(sim.statuses)),
    ]
    for name, m in sim.monitors.monitors.items():
        state = "holds" if m.holds else f"FAILS ({num(m.violations)} of {num(m.points)} points)"
        rows.append(Row(f"monitor {name}: {m.inequality}", f"{state}; {m.note}"))
    base = sim.baseline
    if base is not None:
        for perf in (base.robust, base.baseline):
            rows.append(Row(f"§V comparison, {perf.label}",
                            f"steady-state error {num(perf.steady_state_error)} rad, "
                            f"settling time {num(perf.settling_time)} s, peak torque "
                            f"{num(perf.peak_torque)}"))
        if base.verdict:
            rows.append(Row("§V comparison: does the paper's claim reproduce?", base.verdict))
        rows.append(Row("§V comparison: assumptions chosen here", "; ".join(base.assumptions)))
    for var in sim.baseline_variants:
        if var.verdict:
            rows.append(Row(f"§V comparison, variant {var.structure} (not the design under "
                            "test)", var.verdict))
    if sim.uub.reason:
        rows.append(Row("simulation-uub", sim.uub.reason))
    return {"rows": rows, "tree": tree(sim.model_dump(mode="json"))}


def design_search_view(ds: DesignSearch | None) -> dict[str, Any] | None:
    """The section 'Design search' of a certificate ``fjm-verify design`` wrote (or of its
    page when no design was found: ``standalone`` is then set by the caller).

    Parameters
    ----------
    ds
        The certificate's ``design_search``, or None.

    Returns
    -------
    dict or None
        rows (labelled values), candidates (display strings), standalone (False).
    """
    if ds is None:
        return None
    rows = [Row("started from", ds.source, math=False),
            Row("structure", ds.structure, math=False),
            Row("gains", ", ".join(f"{k} = {_vector(v)}" for k, v in ds.gains.items()),
                ds.gains_source),
            Row("nominal model", _assignments(ds.nominal, 6) if ds.nominal else "as specified",
                ds.nominal_rule),
            Row("rho_E1", f"{num(ds.rho_E1_before, 4)} -> {num(ds.rho_E1_after, 4)}",
                f"no nominal model can give less than {num(ds.assumption2_lower_bound, 4)} "
                "(stiffness ranges, docs/design.md)"),
            Row("Q1, Q2", ds.q2_rule),
            Row("operating radius", f"at most {num(ds.operating_limit)}"),
            Row("target radius", num(ds.target_radius) if ds.target_radius is not None
                else "none (the smallest d_z)"),
            Row("u_max", _vector(ds.u_max) if ds.u_max is not None else "none stated"),
            Row("choice", ds.choice, math=False)]
    rows += [Row("not certified by the full run", text, math=False) for text in ds.full_runs]
    if ds.impossible:
        rows.append(Row("proven impossible" if ds.proven_impossible else "no design found",
                        ds.impossible, math=False))
    cands = [{"index": c.index + 1, "z": num(c.z_radius, 4), "eps1": num(c.eps1, 3),
              "eps2": num(c.eps2, 3), "eps_bar": num(c.eps_bar, 3), "d_z": num(c.d_z, 4),
              "bound": num(c.uniform_bound, 4), "r0": num(c.r0, 4),
              "analytic": "yes" if c.analytic else (c.fails or "no"),
              "peak": ", ".join(num(v, 4) for v in c.peak_torque)
              if c.peak_torque is not None else "-",
              "uub": "-" if c.uub is None else ("yes" if c.uub else "no"),
              "mark": ", ".join(w for w, on in (("chosen", c.chosen), ("Pareto", c.pareto),
                                                ("refused by the full run", c.refused)) if on),
              "chosen": c.chosen} for c in ds.candidates]
    return {"rows": rows, "candidates": cands, "standalone": False}


def _solver_rows(cert: Certificate) -> list[dict[str, str]]:
    from ..results import GainSearch, NotRun

    rows = []
    for key, title, _ in _DESIGNS:
        sec = getattr(cert, key)
        if sec is None:
            continue
        if isinstance(sec, NotRun):
            if sec.status == "failed":
                rows.append({"design": title, "solver": "—", "status": "failed",
                             "raw": "—", "verified": "—", "residual": "—", "recheck": "—",
                             "solves": "—"})
            continue
        data = sec.design if isinstance(sec, GainSearch) else sec
        s, r = data.solver, data.recheck
        rows.append({
            "design": title, "solver": s.name or "?", "status": s.status or "?",
            "raw": s.raw_status or "—", "verified": num(s.verified),
            "residual": num(s.residual, 3), "recheck": "passed" if r.passed else "failed",
            "solves": num(s.solves),
        })
    return rows


def _decision(cert: Certificate, checks: list[dict[str, Any]]) -> dict[str, Any]:
    failing = [c.id for c in cert.failing]
    estimates = [c["id"] for c in checks if c["evidence"] in ("estimate", "derived")]
    probabilistic = [c["id"] for c in checks if c["evidence"] == "probabilistic" and c["holds"]]
    if cert.certified:
        line = (f"All {len(checks)} checks hold. The controller as specified meets the "
                "assumptions and conditions of the guarantee over the region covered below.")
    elif failing:
        line = (f"{len(failing)} of {len(checks)} checks fail ({', '.join(failing)}). The "
                "controller as specified is not shown to meet its guarantee: do not ship it "
                "on the strength of this certificate.")
    else:
        line = ("The certificate is not certified although no check failed: see the reason. "
                "Do not ship on the strength of this certificate.")
    return {"certified": cert.certified, "line": line, "failing": failing,
            "estimates": estimates, "probabilistic": probabilistic}


def _headline(cert: Certificate) -> tuple[str, str]:
    """The verdict line as (headline, detail): the failing checks and the first failure's
    message, or the reason whole when no check fails."""
    failing = cert.failing
    if failing:
        return "fails: " + ", ".join(c.id for c in failing), failing[0].message
    return cert.reason, ""


def build_view(cert: Certificate, figures: Sequence[RenderedFigure] | None = None,
               raster: bool = False) -> dict[str, Any]:
    """Everything the template shows, as display strings (no computation beyond formatting).

    Parameters
    ----------
    cert
        The certificate.
    figures
        Its figures when already drawn (:func:`~fjm_verify.report.figures.render_figures`);
        drawn here when None.
    raster
        Show the figures as their PNGs (the PDF) instead of inline SVG (drawn with PNGs here
        when ``figures`` is None).

    Returns
    -------
    dict
        The template's context; see templates/certificate.html.j2 for its use.
    """
    spec, coverage, prov, rn = cert.spec, cert.coverage, cert.provenance, cert.repair_nominal
    checks = _check_rows(cert)
    drawn = list(figures) if figures is not None else render_figures(cert, png=raster)
    head, rest = _headline(cert)
    designs = _designs(cert)
    verdict_word = "CERTIFIED" if cert.certified else "NOT CERTIFIED"
    return {
        "schema": cert.schema_,
        "spec_name": spec.name or "unnamed spec",
        "spec_path": spec.path or "—",
        "robot_name": spec.robot,
        "spec_sha256": spec.sha256,
        "verdict": cert.verdict,
        "verdict_word": verdict_word,
        "verdict_evidence": cert.evidence_detail if cert.certified else "",
        "reason": cert.reason,
        "reason_head": head,
        "reason_rest": rest,
        "quick": cert.quick,
        "simulation_skipped": cert.simulation_skipped,
        "decision": _decision(cert, checks),
        "checks": checks,
        "evidence_legend": EVIDENCE,
        "constants": _constant_rows(cert),
        "d_known": cert.constants.d_known,
        "parameters": _parameter_rows(coverage),
        "controller": _controller_rows(cert),
        "configuration": list(coverage.configuration),
        "prismatic_note": coverage.prismatic_note or "",
        "initial_set": _initial_rows(coverage),
        "operating_set": f"z_radius = {num(coverage.operating_set.z_radius)}",
        "sampled_not_proven": [*coverage.sampled_not_proven, *_scenario_bound_lines(coverage)],
        "designs": designs,
        "design_labels": next((list(d["values"]) for d in designs if not d["failed"]), []),
        "bounding": _bounding(cert),
        "simulation": _simulation(cert.simulation),
        "design_search": design_search_view(cert.design_search),
        "figures": drawn,
        "raster": raster,
        "repairs": list(cert.repairs),
        "failing_checks": [c for c in checks if not c["holds"]],
        "repair_nominal": {
            "values": _assignments(rn.nominal, 6),
            "rho_E1": num(rn.rho_E1),
            "limit": num(rn.limit),
            "holds": rn.holds,
            "rule": rn.rule,
        } if rn is not None else None,
        "provenance": [
            Row("spec file", spec.path or "—"),
            Row("spec sha256", spec.sha256),
            *([Row("URDF", spec.urdf.path), Row("URDF sha256", spec.urdf.sha256),
               Row("URDF joints (the spec's links[i])",
                   ", ".join(f"links[{i}] = {j}" for i, j in enumerate(spec.urdf.chain)))]
              if spec.urdf is not None else []),
            Row("command line", prov.command or "—"),
            Row("seed", num(prov.seed)),
            Row("quick run", num(cert.quick)),
            Row("simulation run", "no (--no-simulate)" if cert.simulation_skipped else "yes"),
            Row("fjm-verify", prov.version or "—"),
            Row("certificate schema", cert.schema_),
            Row("python", prov.python or "—"),
            Row("platform", prov.platform or "—"),
            *([Row("kernels", "compiled (numba)" if prov.compiled else
                   "numpy reference (FJM_VERIFY_COMPILED=0 or no numba)")]
              if prov.compiled is not None else []),
            Row("date (UTC)", prov.timestamp or "—"),
        ],
        "packages": [(k, v if v is not None else "not installed")
                     for k, v in prov.packages.items()],
        "solvers": _solver_rows(cert),
        "timestamp": prov.timestamp,
        "version": prov.version,
        "glossary": GLOSSARY,
    }
