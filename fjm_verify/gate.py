"""The merge gate: compare a certificate with a baseline certificate and decide pass or fail.

Everything here except :func:`load_certificate` is pure: it reads mappings (certificate.json
documents, schema ``fjm-verify/certificate/1``) and returns frozen results, so the decision can
be unit-tested without running the verification and repeated from two stored files
(``fjm-verify diff OLD.json NEW.json``).

What counts as a weaker guarantee (a *regression*):

* the verdict went from ``certified`` to ``not-certified``;
* the ultimate bound d̄_z (57) or the radius R_z = δ_z (59) grew (``lyapunov.d_z``,
  ``lyapunov.R_z``);
* a check's signed margin shrank, relative to ``|old margin|``;
* a check that held now fails, or a check of the baseline is missing from the new certificate;
* the worst simulated ratio ``||z||/d̄_z`` grew (``simulation.worst.ratio_to_d_z``);
* a quantity the baseline had (a Lyapunov section, a simulation section) is gone.

Relative changes within ``max_regression_pct`` percent are *tolerated* (reported, not failing).
A flipped check, a lost check, a lost section and a verdict that fell are regressions whatever
the tolerance: no percentage describes them.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from . import limits
from .errors import EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, UsageError

#: The certificate schema this version writes (report/certificate.py imports it).
SCHEMA = "fjm-verify/certificate/2"

#: Every schema the gate reads: version 1 has no evidence levels (its checks count as
#: 'estimate'), version 2 adds them (docs/certificate.md).
READABLE_SCHEMAS = ("fjm-verify/certificate/1", SCHEMA)

#: Evidence levels, strongest first (docs/proof.md).
EVIDENCE_LEVELS = ("proven", "probabilistic", "estimate")
CHECK_EVIDENCE = (*EVIDENCE_LEVELS, "simulated", "not-run")

#: Two values this close are the same number: floating-point noise (a different BLAS, another
#: summation order) must not fail a merge. Relative and absolute parts, as in ``math.isclose``.
NOISE_RTOL = 1e-9
NOISE_ATOL = 1e-12

Status = Literal["regressed", "within tolerance", "improved", "unchanged"]
Value = float | bool | str | None

# Lower is better for every tracked scalar except margins, where higher is better.
_SCALARS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("lyapunov.d_z", ("lyapunov", "d_z"), "ultimate bound d̄_z (57)"),
    ("lyapunov.R_z", ("lyapunov", "R_z"), "radius R_z = δ_z (59)"),
)
_SIMULATION = (
    "simulation.worst.ratio_to_d_z",
    ("simulation", "worst", "ratio_to_d_z"),
    "worst simulated ||z||/d̄_z",
)


class BaselineError(UsageError):
    """A baseline (or compared) certificate cannot be used: unreadable, other schema, other spec.

    Exit code 2, like every unusable input.
    """


@dataclass(frozen=True)
class Change:
    """One compared quantity: a row of the diff table."""

    metric: str
    """Dotted name of the quantity, e.g. ``lyapunov.d_z`` or ``checks.assumption-2.margin``."""
    old: Value
    """Value in the baseline (``None`` when the baseline does not have it)."""
    new: Value
    """Value in the new certificate (``None`` when it does not have it)."""
    change_pct: float | None
    """Signed relative change ``100 (new - old) / |old|``; ``±inf`` from zero; ``None`` for
    quantities without a percentage (a verdict, a flipped or missing check)."""
    status: Status
    """``regressed``, ``within tolerance``, ``improved`` or ``unchanged``."""
    message: str
    """One line a reviewer can act on, naming old and new values."""


@dataclass(frozen=True)
class GateDecision:
    """Outcome of comparing a certificate with its baseline (:func:`compare`)."""

    passed: bool
    """True when there is no regression beyond the tolerance."""
    regressions: tuple[Change, ...]
    """Changes that weaken the guarantee beyond the tolerance (they fail the gate)."""
    improvements: tuple[Change, ...]
    """Changes that strengthen the guarantee."""
    tolerated: tuple[Change, ...]
    """Changes that weaken it, but by at most ``max_regression_pct`` percent."""
    unchanged: tuple[Change, ...]
    """Quantities equal up to floating-point noise (``NOISE_RTOL``, ``NOISE_ATOL``)."""
    notes: tuple[str, ...]
    """Context a reviewer needs: quick against full, other seed, other tool version, ..."""
    changes: tuple[Change, ...]
    """Every compared quantity in table order (verdict, guarantee, checks, simulation)."""
    max_regression_pct: float
    """The tolerance the decision was made with, in percent."""
    spec_name: str
    """Name of the spec both certificates belong to."""


# --------------------------------------------------------------------------------------------
# loading


def load_certificate(path: str | Path) -> dict[str, Any]:
    """Read a certificate.json file.

    Parameters
    ----------
    path
        The file to read.

    Returns
    -------
    dict
        The parsed JSON object (not yet checked against the schema; :func:`compare` does that).

    Raises
    ------
    BaselineError
        With one message naming the file, when it is missing, unreadable, not UTF-8, not JSON
        or not a JSON object.
    """
    p = Path(path)
    raw = limits.read_limited(p, limits.MAX_CERTIFICATE_BYTES, "certificate",
                              lambda msg: BaselineError(f"{p}: {msg}"))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BaselineError(f"{p}: not a certificate: not UTF-8 text ({exc.reason})") from None
    depth = _json_depth(text)
    if depth > limits.MAX_CERTIFICATE_DEPTH:
        raise BaselineError(f"{p}: not a certificate: JSON nested {depth} levels deep, more "
                            f"than the limit of {limits.MAX_CERTIFICATE_DEPTH}")
    try:
        data = json.loads(text, parse_int=_json_int, parse_constant=_json_constant,
                          object_pairs_hook=_json_object)
    except json.JSONDecodeError as exc:
        raise BaselineError(
            f"{p}: not a certificate: invalid JSON at line {exc.lineno}, column {exc.colno}: "
            f"{exc.msg}"
        ) from None
    except (ValueError, RecursionError) as exc:
        raise BaselineError(f"{p}: not a certificate: {exc}") from None
    if not isinstance(data, dict):
        raise BaselineError(
            f"{p}: not a certificate: expected a JSON object, got {type(data).__name__}"
        )
    bad = _first_non_finite(data)
    if bad is not None:
        raise BaselineError(f"{p}: not a certificate: {bad} is a number beyond the range of "
                            "floating point")
    return data


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_JSON_BRACKET = re.compile(r"[\[\]{}]")


def _json_depth(text: str) -> int:
    """Deepest bracket nesting of a JSON text (strings skipped), without recursion."""
    depth = deepest = 0
    for m in _JSON_BRACKET.finditer(_JSON_STRING.sub("", text)):
        if m.group() in "[{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def _first_non_finite(tree: Any) -> str | None:
    """The path of the first number in ``tree`` that is not finite (1e999 parses as inf)."""
    stack: list[tuple[str, Any]] = [("", tree)]
    while stack:
        where, v = stack.pop()
        if isinstance(v, float) and not math.isfinite(v):
            return where or "(top level)"
        if isinstance(v, dict):
            stack.extend((f"{where}.{k}" if where else str(k), x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((f"{where}[{i}]", x) for i, x in enumerate(v))
    return None


def _json_int(text: str) -> int | float:
    """A JSON integer; one of more than 18 digits becomes a float (inf beyond its range,
    which the checks then refuse), never a huge integer that overflows later arithmetic."""
    return int(text) if len(text) <= 18 else float(text)


def _json_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"the key {key!r} appears twice in one object")
        out[key] = value
    return out


def _json_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (a certificate writes non-finite numbers as null)")


def validate_certificate(cert: Mapping[str, Any], label: str = "certificate") -> None:
    """Check the parts of a certificate that the gate and the reports rely on.

    Parameters
    ----------
    cert
        A certificate.json document.
    label
        How to name it in messages (the file path, or ``baseline``).

    Raises
    ------
    BaselineError
        Naming ``label``, when the schema is not :data:`SCHEMA` or a required part is malformed.
    """
    if not isinstance(cert, Mapping):
        raise BaselineError(f"{label}: expected a certificate object, got {type(cert).__name__}")
    schema = cert.get("schema")
    if schema not in READABLE_SCHEMAS:
        got = "no schema field" if schema is None else f"schema {_short_json(schema)}"
        raise BaselineError(
            f"{label}: expected a certificate of schema "
            f"{' or '.join(repr(s) for s in READABLE_SCHEMAS)}, got {got}; "
            "regenerate it with this version of fjm-verify"
        )
    problems: list[str] = []
    spec = cert.get("spec")
    if not isinstance(spec, Mapping) or not isinstance(spec.get("name"), str):
        problems.append("spec.name: expected a string")
    if isinstance(spec, Mapping) and "sha256" in spec and not (
            isinstance(spec["sha256"], str) and re.fullmatch(r"[0-9a-f]{64}", spec["sha256"])):
        problems.append(f"spec.sha256: expected 64 hexadecimal digits, got "
                        f"{_short_json(spec['sha256'])}")
    if "quick" in cert and not isinstance(cert["quick"], bool):
        problems.append(f"quick: expected true or false, got {_short_json(cert['quick'])}")
    if "evidence" in cert and cert["evidence"] not in (*EVIDENCE_LEVELS, None):
        problems.append(f"evidence: expected one of {', '.join(EVIDENCE_LEVELS)} or null, got "
                        f"{_short_json(cert['evidence'])}")
    if cert.get("verdict") not in ("certified", "not-certified"):
        problems.append(
            f"verdict: expected 'certified' or 'not-certified', got {cert.get('verdict')!r}"
        )
    checks = cert.get("checks", [])
    if not isinstance(checks, Sequence) or isinstance(checks, str):
        problems.append("checks: expected a list")
    else:
        seen: set[str] = set()
        for i, chk in enumerate(checks):
            if not isinstance(chk, Mapping) or not isinstance(chk.get("id"), str):
                problems.append(f"checks[{i}].id: expected a string")
                continue
            if not isinstance(chk.get("holds"), bool):
                problems.append(f"checks[{i}].holds ({chk['id']}): expected true or false")
            if chk["id"] in seen:
                problems.append(f"checks[{i}].id: {chk['id']!r} appears twice")
            seen.add(chk["id"])
            if "evidence" in chk and chk["evidence"] not in CHECK_EVIDENCE:
                problems.append(f"checks[{i}].evidence ({chk['id']}): expected one of "
                                f"{', '.join(CHECK_EVIDENCE)}, got {_short_json(chk['evidence'])}")
            for key in ("value", "limit", "margin"):
                if key in chk and not _number_or_null(chk[key]):
                    problems.append(f"checks[{i}].{key} ({chk['id']}): expected a number or "
                                    f"null, got {_short_json(chk[key])}")
    if cert.get("verdict") == "certified" and isinstance(checks, Sequence):
        failing = [c.get("id") for c in checks if isinstance(c, Mapping) and
                   c.get("holds") is False]
        if failing:
            problems.append(f"verdict: 'certified' while check(s) {', '.join(map(str, failing))} "
                            "fail: a certificate the tool did not write")
    for section, keys in (("lyapunov", ("d_z", "R_z", "T_z")), ("simulation", ())):
        if section in cert and not isinstance(cert[section], Mapping):
            problems.append(f"{section}: expected an object, got {_short_json(cert[section])}")
            continue
        part = cert.get(section) or {}
        for key in keys:
            if key in part and not _number_or_null(part[key], nonneg=True):
                problems.append(f"{section}.{key}: expected a number >= 0 or null, got "
                                f"{_short_json(part[key])}")
    worst = (cert.get("simulation") or {}).get("worst") if isinstance(
        cert.get("simulation"), Mapping) else None
    if worst is not None:
        if not isinstance(worst, Mapping):
            problems.append(f"simulation.worst: expected an object, got {_short_json(worst)}")
        elif "ratio_to_d_z" in worst and not _number_or_null(worst["ratio_to_d_z"],
                                                               nonneg=True):
            problems.append("simulation.worst.ratio_to_d_z: expected a number >= 0 or null, "
                            f"got {_short_json(worst['ratio_to_d_z'])}")
    if problems:
        raise BaselineError(f"{label}: malformed certificate: " + "; ".join(problems))


def _number_or_null(v: Any, nonneg: bool = False) -> bool:
    if v is None:
        return True
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return False
    return not (nonneg and v < 0)


def _short_json(v: Any) -> str:
    text = json.dumps(v)
    return text if len(text) <= 40 else text[:37] + "..."


def check_baseline(old: Mapping[str, Any], spec_name: str, label: str = "baseline") -> None:
    """Check, before the verification runs, that ``old`` can serve as the baseline of a spec.

    The CLI calls this right after :func:`load_certificate`, so that an unusable baseline
    fails in a second (exit 2) instead of after the whole verification.

    Parameters
    ----------
    old
        The baseline certificate.
    spec_name
        ``RobotSpec.name`` of the spec about to be verified.
    label
        How to name the baseline in messages (its path).

    Raises
    ------
    BaselineError
        When ``old`` is not a valid certificate of schema :data:`SCHEMA` or belongs to another
        spec.
    """
    validate_certificate(old, label)
    name = old["spec"]["name"]
    if name != spec_name:
        raise BaselineError(
            f"{label}: the baseline is a certificate of spec {name!r}, the spec being verified "
            f"is {spec_name!r}; compare certificates of the same spec"
        )


# --------------------------------------------------------------------------------------------
# helpers


def _number(x: Any) -> float | None:
    """``x`` as a float, or None when it is absent, not a number or NaN."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    f = float(x)
    return None if math.isnan(f) else f


def _get(cert: Mapping[str, Any], path: tuple[str, ...]) -> tuple[bool, float | None]:
    """Whether the section holding ``path`` exists, and the number at ``path``."""
    node: Any = cert
    for key in path[:-1]:
        if not isinstance(node, Mapping) or key not in node:
            return False, None
        node = node[key]
    if not isinstance(node, Mapping):
        return False, None
    return True, _number(node.get(path[-1]))


def _pct(old: float, new: float) -> float:
    """Signed relative change in percent; ``±inf`` when ``old`` is zero or infinite."""
    if new == old:
        return 0.0
    if old == 0.0 or math.isinf(old):
        return math.inf if new > old else -math.inf
    return 100.0 * (new - old) / abs(old)


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.6g}"


def _fmt_pct(p: float) -> str:
    return f"{p:+.3g} %" if math.isfinite(p) else ("+inf %" if p > 0 else "-inf %")


def _compare_number(
    metric: str,
    what: str,
    old: float,
    new: float,
    *,
    higher_is_better: bool,
    tol_pct: float,
) -> Change:
    pct = _pct(old, new)
    if math.isclose(new, old, rel_tol=NOISE_RTOL, abs_tol=NOISE_ATOL):
        return Change(metric, old, new, 0.0 if new == old else pct, "unchanged",
                      f"{what}: unchanged at {_fmt(new)}")
    worsening = -pct if higher_is_better else pct
    verb = "grew" if new > old else "shrank"
    text = f"{what} {verb} from {_fmt(old)} to {_fmt(new)} ({_fmt_pct(pct)})"
    if worsening <= 0:
        return Change(metric, old, new, pct, "improved", text)
    if worsening <= tol_pct:
        return Change(metric, old, new, pct, "within tolerance",
                      f"{text}, within the tolerance of {tol_pct:g} %")
    tail = f", beyond the tolerance of {tol_pct:g} %" if tol_pct > 0 else ""
    return Change(metric, old, new, pct, "regressed", text + tail)


def _compare_optional(
    metric: str,
    what: str,
    old: tuple[bool, float | None],
    new: tuple[bool, float | None],
    *,
    higher_is_better: bool,
    tol_pct: float,
    section: str,
) -> Change | None:
    """Compare a scalar that either certificate may lack (a whole section may be absent)."""
    (_, o), (_, n) = old, new
    if o is None and n is None:
        return None
    if o is not None and n is not None:
        return _compare_number(metric, what, o, n, higher_is_better=higher_is_better,
                               tol_pct=tol_pct)
    if n is None:
        assert o is not None
        why = "the new certificate has no value" if new[0] else f"it has no {section} now"
        return Change(metric, o, None, None, "regressed",
                      f"{what} was {_fmt(o)} in the baseline; {why}")
    return Change(metric, None, n, None, "improved",
                  f"{what} is {_fmt(n)}; the baseline had no value")


def _checks(cert: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    return {c["id"]: c for c in cert.get("checks", [])}


def _check_name(chk: Mapping[str, Any]) -> str:
    eq = chk.get("equation")
    return f"{chk['id']} {eq}" if eq else str(chk["id"])


def _compare_check(
    cid: str,
    old: Mapping[str, Any] | None,
    new: Mapping[str, Any] | None,
    tol_pct: float,
    notes: list[str],
) -> Change | None:
    if old is None:
        assert new is not None
        state = "holds" if new["holds"] else "fails"
        notes.append(f"check {_check_name(new)} is new (not in the baseline); it {state}")
        return None
    if new is None:
        return Change(f"checks.{cid}", bool(old["holds"]), None, None, "regressed",
                      f"check {_check_name(old)} is in the baseline but missing from the new "
                      "certificate")
    om, nm = _number(old.get("margin")), _number(new.get("margin"))
    margins = f" (margin {_fmt(om)} -> {_fmt(nm)})" if om is not None or nm is not None else ""
    if old["holds"] and not new["holds"]:
        return Change(f"checks.{cid}.holds", True, False, None, "regressed",
                      f"check {_check_name(new)} held in the baseline and fails now{margins}")
    if not old["holds"] and new["holds"] and (om is None or nm is None):
        return Change(f"checks.{cid}.holds", False, True, None, "improved",
                      f"check {_check_name(new)} failed in the baseline and holds now{margins}")
    if om is None or nm is None:
        if om is not None or nm is not None:
            notes.append(f"check {_check_name(new)}: margin not comparable{margins}")
        return None
    change = _compare_number(f"checks.{cid}.margin", f"margin of {_check_name(new)}", om, nm,
                             higher_is_better=True, tol_pct=tol_pct)
    if not old["holds"] and new["holds"]:
        change = Change(change.metric, om, nm, change.change_pct, "improved",
                        f"check {_check_name(new)} failed in the baseline and holds now{margins}")
    return change


def _iter_context_notes(old: Mapping[str, Any], new: Mapping[str, Any]) -> Iterator[str]:
    oq, nq = bool(old.get("quick", False)), bool(new.get("quick", False))
    if oq != nq:
        yield (
            f"the baseline is a {'--quick' if oq else 'full'} certificate and the new one is "
            f"{'--quick' if nq else 'full'}: sampled constants and the worst case differ with "
            "the sample count, so part of every change may be sampling"
        )
    elif oq:
        yield "both certificates are --quick (fewer samples): a full run decides a release"
    op, np_ = old.get("provenance") or {}, new.get("provenance") or {}
    if isinstance(op, Mapping) and isinstance(np_, Mapping):
        if op.get("seed") != np_.get("seed"):
            yield (f"seeds differ (baseline {op.get('seed')}, new {np_.get('seed')}): sampled "
                   "quantities are not drawn from the same points")
        if op.get("version") != np_.get("version"):
            yield (f"fjm-verify versions differ (baseline {op.get('version')}, new "
                   f"{np_.get('version')})")
    osha = (old.get("spec") or {}).get("sha256")
    nsha = (new.get("spec") or {}).get("sha256")
    if osha is not None and osha == nsha:
        yield "the spec file is unchanged (same sha256)"
    oc, nc = old.get("constants") or {}, new.get("constants") or {}
    if isinstance(oc, Mapping) and isinstance(nc, Mapping):
        for name in sorted(set(oc) & set(nc)):
            a, b = oc[name], nc[name]
            if isinstance(a, Mapping) and isinstance(b, Mapping):
                if a.get("method") != b.get("method"):
                    yield (f"constant {name}: method {a.get('method')} in the baseline, "
                           f"{b.get('method')} now")


# --------------------------------------------------------------------------------------------
# the decision


def compare(
    old: Mapping[str, Any],
    new: Mapping[str, Any],
    max_regression_pct: float = 0.0,
    *,
    old_label: str = "baseline",
    new_label: str = "new certificate",
) -> GateDecision:
    """Compare a certificate with its baseline; pure, no I/O.

    Parameters
    ----------
    old
        The baseline certificate (e.g. produced from the base branch).
    new
        The certificate under test.
    max_regression_pct
        Tolerance in percent for relative worsening of d̄_z, R_z, margins and the worst-case
        ratio. Flipped or missing checks and a fallen verdict fail whatever the tolerance.
    old_label, new_label
        How to name the two certificates in error messages (their file paths, in the CLI).

    Returns
    -------
    GateDecision

    Raises
    ------
    BaselineError
        When either certificate is not of schema :data:`SCHEMA`, is malformed, or the two
        belong to different specs (``spec.name``; a different ``spec.sha256`` is expected, that
        is the change under test). Also when ``max_regression_pct`` is negative or not finite.
    """
    tol = _number(max_regression_pct)
    if tol is None or not math.isfinite(tol) or tol < 0:
        raise BaselineError(
            f"--max-regression: expected a finite percentage >= 0, got {max_regression_pct!r}"
        )
    validate_certificate(old, old_label)
    validate_certificate(new, new_label)
    oname, nname = old["spec"]["name"], new["spec"]["name"]
    if oname != nname:
        raise BaselineError(
            f"{old_label}: the baseline is a certificate of spec {oname!r}, the new certificate "
            f"is of spec {nname!r}; compare certificates of the same spec"
        )

    notes: list[str] = list(_iter_context_notes(old, new))
    rows: list[Change] = []

    ov, nv = old["verdict"], new["verdict"]
    if ov == nv:
        rows.append(Change("verdict", ov, nv, None, "unchanged", f"verdict unchanged: {nv}"))
    elif nv == "certified":
        rows.append(Change("verdict", ov, nv, None, "improved", f"verdict improved: {ov} -> {nv}"))
    else:
        reason = new.get("reason")
        rows.append(Change("verdict", ov, nv, None, "regressed",
                           f"verdict fell: {ov} -> {nv}" + (f": {reason}" if reason else "")))

    for metric, path, what in _SCALARS:
        row = _compare_optional(metric, what, _get(old, path), _get(new, path),
                                higher_is_better=False, tol_pct=tol,
                                section="Lyapunov result")
        if row is not None:
            rows.append(row)

    oc, nc = _checks(old), _checks(new)
    order = list(nc) + [cid for cid in oc if cid not in nc]
    for cid in order:
        row = _compare_check(cid, oc.get(cid), nc.get(cid), tol, notes)
        if row is not None:
            rows.append(row)

    # evidence: a verdict or a check that holds on weaker evidence than before has regressed
    # (a version-1 baseline states none: nothing to compare)
    rank = {level: i for i, level in enumerate(EVIDENCE_LEVELS)}
    pairs = [("evidence", old.get("evidence"), new.get("evidence"))]
    pairs += [(f"checks.{cid}.evidence", (oc.get(cid) or {}).get("evidence"),
               (nc.get(cid) or {}).get("evidence"))
              for cid in order if (nc.get(cid) or {}).get("holds") is True]
    for metric, oe, ne in pairs:
        if oe in rank and ne in rank and oe != ne:
            worse = rank[ne] > rank[oe]
            rows.append(Change(metric, oe, ne, None, "regressed" if worse else "improved",
                               f"{metric}: {'weakened' if worse else 'strengthened'} from "
                               f"{oe} to {ne}"))

    metric, path, what = _SIMULATION
    row = _compare_optional(metric, what, _get(old, path), _get(new, path),
                            higher_is_better=False, tol_pct=tol, section="simulation result")
    if row is not None:
        rows.append(row)

    def pick(status: Status) -> tuple[Change, ...]:
        return tuple(r for r in rows if r.status == status)

    regressions = pick("regressed")
    return GateDecision(
        passed=not regressions,
        regressions=regressions,
        improvements=pick("improved"),
        tolerated=pick("within tolerance"),
        unchanged=pick("unchanged"),
        notes=tuple(notes),
        changes=tuple(rows),
        max_regression_pct=tol,
        spec_name=nname,
    )


def exit_code(verdict: str, decision: GateDecision | None = None) -> int:
    """Process exit code of a verification run or a ``diff``.

    Parameters
    ----------
    verdict
        The new certificate's verdict. Anything but ``"certified"`` counts as not certified.
    decision
        The baseline comparison, or None when there is no baseline.

    Returns
    -------
    int
        0 (``EXIT_CERTIFIED``) when certified and the gate passed (or there is no baseline);
        1 (``EXIT_NOT_CERTIFIED``) when not certified or regressed.
    """
    if verdict != "certified":
        return EXIT_NOT_CERTIFIED
    if decision is not None and not decision.passed:
        return EXIT_NOT_CERTIFIED
    return EXIT_CERTIFIED
