"""The merge gate: compare a certificate with a baseline certificate and decide pass or fail.

:func:`load_certificate` reads a certificate.json file into a typed
:class:`~fjm_verify.results.Certificate` (schema ``fjm-verify/certificate/3``, or 2 through
:func:`~fjm_verify.results.upgrade`); everything else here is pure: it reads certificates and
returns frozen results, so the decision can be unit-tested without running the verification
and repeated from two stored files (``fjm-verify diff OLD.json NEW.json``).

What counts as a weaker guarantee (a *regression*):

* the verdict went from ``certified`` to ``not-certified``;
* the ultimate bound d̄_z (57) or the radius R_z = δ_z (59) grew (``lyapunov.d_z``,
  ``lyapunov.R_z``);
* a check's signed margin shrank, relative to ``|old margin|``;
* a check that held now fails, or a check of the baseline is missing from the new certificate;
* the verdict or a check that holds rests on weaker evidence (proven -> probabilistic ->
  estimate), or on a probabilistic claim with a larger eps (fewer samples: the sampled
  margin of such a check looks better only because fewer points were tried);
* the worst simulated ratio ``||z||/d̄_z`` grew (``simulation.worst.ratio_to_d_z``);
* a quantity the baseline had (a Lyapunov section, a simulation section) is gone.

Relative changes within ``max_regression_pct`` percent are *tolerated* (reported, not failing).
A flipped check, a lost check, a lost section, weaker evidence and a verdict that fell are
regressions whatever the tolerance: no percentage describes them.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError

from . import limits, results
from .errors import EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, UsageError
from .results import (
    EVIDENCE_LEVELS,
    PREVIOUS_SCHEMA,
    SCHEMA,
    Certificate,
    Check,
    Constant,
    RhoK,
    upgrade,
)

#: Every schema the gate reads: this version's, and the previous one (read through
#: :func:`~fjm_verify.results.upgrade`). Older ones are refused with a message.
READABLE_SCHEMAS = (SCHEMA, PREVIOUS_SCHEMA)

#: Two values this close are the same number: floating-point noise (a different BLAS, another
#: summation order) must not fail a merge. Relative and absolute parts, as in ``math.isclose``.
NOISE_RTOL = 1e-9
NOISE_ATOL = 1e-12

Status = Literal["regressed", "within tolerance", "improved", "unchanged"]
Value = float | bool | str | None

_Reading = tuple[bool, float | None]
"""A compared scalar: whether the section holding it exists, and its value (None: none)."""


def _number(x: float | None) -> float | None:
    """``x``, or None when it is absent or NaN (NaN compares with nothing)."""
    return None if x is None or math.isnan(x) else float(x)


def _lyapunov(cert: Certificate, pick: Callable[[results.SpecifiedDesign], float | None]
              ) -> _Reading:
    if cert.lyapunov is None:
        return False, None
    return True, _number(pick(cert.lyapunov))


def _worst_ratio(cert: Certificate) -> _Reading:
    if cert.simulation is None:
        return False, None
    return True, _number(cert.simulation.worst.ratio_to_d_z)


# Lower is better for every tracked scalar except margins, where higher is better.
_SCALARS: tuple[tuple[str, Callable[[Certificate], _Reading], str], ...] = (
    ("lyapunov.d_z", lambda c: _lyapunov(c, lambda d: d.d_z), "ultimate bound d̄_z (57)"),
    ("lyapunov.R_z", lambda c: _lyapunov(c, lambda d: d.R_z), "radius R_z = δ_z (59)"),
)
_SIMULATION: tuple[str, Callable[[Certificate], _Reading], str] = (
    "simulation.worst.ratio_to_d_z", _worst_ratio, "worst simulated ||z||/d̄_z")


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


def load_certificate(path: str | Path) -> Certificate:
    """Read a certificate.json file into a :class:`~fjm_verify.results.Certificate`.

    The file is read defensively (a size limit, a nesting limit, no ``NaN``/``Infinity``
    constants, no number beyond floating point, no key twice in one object), then validated
    by :func:`parse_certificate`.

    Parameters
    ----------
    path
        The file to read.

    Returns
    -------
    Certificate
        Schema ``fjm-verify/certificate/3`` (a schema-2 file is upgraded).

    Raises
    ------
    BaselineError
        With one message naming the file, when it is missing, unreadable, not UTF-8, not JSON,
        not a JSON object, of a schema this version does not read, or not a certificate
        (the first few fields that fail the schema, by path).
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
    return parse_certificate(data, str(p))


# a string, or an unterminated one to the end of the text: every match consumes what it tried,
# so the scan is linear (an unterminated string of escaped quotes made the plain pattern
# retry from every quote: quadratic)
_JSON_STRING = re.compile(r'"(?>[^"\\]+|\\.)*+(?:"|\Z)', re.S)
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
    raise ValueError(f"{name} is not JSON (a certificate writes non-finite numbers as the "
                     'strings "Infinity", "-Infinity" and "NaN")')


_SCHEMA_NUMBER = re.compile(r"fjm-verify/certificate/(\d{1,6})")


def parse_certificate(data: object, label: str = "certificate") -> Certificate:
    """A parsed certificate.json document as a :class:`~fjm_verify.results.Certificate`.

    Parameters
    ----------
    data
        The JSON document (schema 3, or schema 2, which :func:`~fjm_verify.results.upgrade`
        turns into schema 3).
    label
        How to name it in messages (the file path).

    Returns
    -------
    Certificate
        The document validated strictly (no coercion: ``true``, not ``"yes"``; ``0.5``, not
        ``"0.5"``), in schema ``fjm-verify/certificate/3`` (a schema-2 document is upgraded
        first).

    Raises
    ------
    BaselineError
        One line naming ``label``: for a schema this version does not read (what to do about
        it), or for a document that is not a certificate (the first few fields that fail the
        schema, by path, e.g. ``checks[2].holds (assumption-4): expected true or false``).
    """
    if not isinstance(data, Mapping):
        raise BaselineError(f"{label}: not a certificate: expected a JSON object, got "
                            f"{type(data).__name__}")
    _check_schema(data.get("schema"), label)
    try:
        # strict: a certificate says true, not "yes"; 0.5, not "0.5" (the strings 'Infinity',
        # '-Infinity', 'NaN' of a Real are the one exception, results.NON_FINITE)
        return Certificate.model_validate(upgrade(dict(data)), strict=True)
    except ValidationError as exc:
        raise BaselineError(f"{label}: malformed certificate: {_problems(exc, data)}") from None


def _check_schema(schema: object, label: str) -> None:
    if schema in READABLE_SCHEMAS:
        return
    reads = f"this version reads {SCHEMA!r} and {PREVIOUS_SCHEMA!r}"
    m = _SCHEMA_NUMBER.fullmatch(schema) if isinstance(schema, str) else None
    if m and int(m.group(1)) < 3:
        raise BaselineError(f"{label}: a certificate of schema {schema!r}, written by an older "
                            f"fjm-verify; regenerate the baseline with this version ({reads})")
    if m:
        raise BaselineError(f"{label}: a certificate of schema {schema!r}, written by a newer "
                            f"fjm-verify; regenerate the baseline with this version ({reads})")
    got = "no schema field" if schema is None else f"schema {_short_json(schema)}"
    raise BaselineError(f"{label}: not an fjm-verify certificate: {got} ({reads})")


#: How many failing fields a malformed-certificate message names.
MAX_PROBLEMS = 3

_EXPECTED = {
    "bool_type": "expected true or false",
    "bool_parsing": "expected true or false",
    "float_type": "expected a number",
    "float_parsing": "expected a number",
    "int_type": "expected an integer",
    "int_parsing": "expected an integer",
    "int_from_float": "expected an integer",
    "string_type": "expected a string",
    "list_type": "expected a list",
    "dict_type": "expected an object",
    "model_type": "expected an object",
    "model_attributes_type": "expected an object",
    "missing": "missing (a required key)",
    "extra_forbidden": f"unknown key (not a field of schema {SCHEMA!r})",
}

#: The names pydantic gives the alternatives of a union in an error's location.
_MODEL_NAMES = frozenset(name for name, obj in vars(results).items()
                         if isinstance(obj, type) and issubclass(obj, results.Model))


def _is_tag(part: object, node: object) -> bool:
    """Whether a location part names a union alternative rather than a key of ``node``."""
    if not isinstance(part, str) or (isinstance(node, Mapping) and part in node):
        return False
    return part in _MODEL_NAMES or "[" in part or part in ("str", "float", "int", "bool", "none")


def _tag_name(part: str) -> str:
    """A union alternative in words: a model's name, 'a list', 'a string', ..."""
    if part in _MODEL_NAMES:
        return part
    for key, words in (("list[", "a list"), ("dict[", "an object"), ("str", "a string"),
                       ("float", "a number"), ("int", "an integer")):
        if key in part:
            return words
    return part.split("[")[0]


def _locate(loc: Sequence[int | str], data: object) -> tuple[str, str | None, str]:
    """An error location as a path (``checks[2].holds (assumption-4)``: the check's id added),
    and, when it passes through a union (e.g. ``synthesis``: a design or a stage that did not
    run), the path of the union and the alternative (else None and "")."""
    path, union, tag, node = "", None, "", data
    for i, part in enumerate(loc):
        if _is_tag(part, node):
            if union is None:
                union, tag = path, _tag_name(str(part))
            continue
        if isinstance(part, int):
            path += f"[{part}]"
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            if i == 1 and loc[0] == "checks" and isinstance(node, Mapping) \
                    and isinstance(node.get("id"), str):
                path += f" ({_short(node['id'], 30)})"
        else:
            path += f".{part}" if path else str(part)
            node = node.get(part) if isinstance(node, Mapping) else None
    return path, union, tag


def _explain(error: Mapping[str, Any]) -> str:
    kind = error["type"]
    if kind in _EXPECTED:
        text = _EXPECTED[kind]
    else:
        text = str(error["msg"]).removeprefix("Value error, ")
        text = re.sub(r"^Input should be ", "expected ", text)
    if kind not in ("missing", "extra_forbidden") and error["loc"]:
        text += f", got {_short_json(error['input'])}"
    return text


def _problems(exc: ValidationError, data: object) -> str:
    """The first :data:`MAX_PROBLEMS` failing fields of a validation, one clause each.

    A union whose every alternative failed is one clause, with the first failure of the
    alternative that came closest (fewest failures)."""
    clauses: dict[str, str] = {}
    unions: dict[str, dict[str, list[str]]] = {}
    for error in exc.errors(include_url=False):
        path, union, tag = _locate(error["loc"], data)
        clause = f"{path}: {_explain(error)}" if path else _explain(error)
        if union is None:
            clauses.setdefault(path, clause)
        else:
            clauses.setdefault(union, "")      # its place in the order; filled in below
            unions.setdefault(union, {}).setdefault(tag, []).append(clause)
    for union, alternatives in unions.items():
        tag, failures = min(alternatives.items(), key=lambda item: len(item[1]))
        clauses[union] = (f"{union or '(top level)'}: matches none of its forms (closest, "
                          f"{tag}: {failures[0]})")
    shown = list(clauses.values())[:MAX_PROBLEMS]
    more = len(clauses) - len(shown)
    return "; ".join(shown) + (f"; and {more} more field(s)" if more else "")


def _short(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _short_json(v: Any) -> str:
    try:
        text = json.dumps(v, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(v)
    return _short(text, 40)


def check_baseline(old: Certificate, spec_name: str, label: str = "baseline") -> None:
    """Check, before the verification runs, that ``old`` can serve as the baseline of a spec.

    The CLI calls this right after :func:`load_certificate` (which validated it), so that a
    baseline of another spec fails in a second (exit 2) instead of after the whole
    verification.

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
        When ``old`` belongs to another spec.
    """
    name = old.spec.name
    if name != spec_name:
        raise BaselineError(
            f"{label}: the baseline is a certificate of spec {name!r}, the spec being verified "
            f"is {spec_name!r}; compare certificates of the same spec"
        )

# --------------------------------------------------------------------------------------------
# helpers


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
    old: _Reading,
    new: _Reading,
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


def _check_name(chk: Check) -> str:
    return f"{chk.id} {chk.equation}" if chk.equation else chk.id


def _compare_check(
    cid: str,
    old: Check | None,
    new: Check | None,
    tol_pct: float,
    notes: list[str],
) -> Change | None:
    if old is None:
        assert new is not None
        state = "holds" if new.holds else "fails"
        notes.append(f"check {_check_name(new)} is new (not in the baseline); it {state}")
        return None
    if new is None:
        return Change(f"checks.{cid}", old.holds, None, None, "regressed",
                      f"check {_check_name(old)} is in the baseline but missing from the new "
                      "certificate")
    om, nm = _number(old.margin), _number(new.margin)
    margins = f" (margin {_fmt(om)} -> {_fmt(nm)})" if om is not None or nm is not None else ""
    if old.holds and not new.holds:
        return Change(f"checks.{cid}.holds", True, False, None, "regressed",
                      f"check {_check_name(new)} held in the baseline and fails now{margins}")
    if not old.holds and new.holds and (om is None or nm is None):
        return Change(f"checks.{cid}.holds", False, True, None, "improved",
                      f"check {_check_name(new)} failed in the baseline and holds now{margins}")
    if om is None or nm is None:
        if om is not None or nm is not None:
            notes.append(f"check {_check_name(new)}: margin not comparable{margins}")
        return None
    change = _compare_number(f"checks.{cid}.margin", f"margin of {_check_name(new)}", om, nm,
                             higher_is_better=True, tol_pct=tol_pct)
    if not old.holds and new.holds:
        change = Change(change.metric, om, nm, change.change_pct, "improved",
                        f"check {_check_name(new)} failed in the baseline and holds now{margins}")
    return change


def _eps_changed(old: Check | None, new: Check | None) -> bool:
    """Whether both are probabilistic claims at the same evidence level with different eps."""
    if old is None or new is None or old.evidence != new.evidence:
        return False
    a, b = _number(old.eps), _number(new.eps)
    return a is not None and b is not None and not math.isclose(
        a, b, rel_tol=NOISE_RTOL, abs_tol=NOISE_ATOL)


def _iter_context_notes(old: Certificate, new: Certificate) -> Iterator[str]:
    oq, nq = old.quick, new.quick
    if oq != nq:
        yield (
            f"the baseline is a {'--quick' if oq else 'full'} certificate and the new one is "
            f"{'--quick' if nq else 'full'}: sampled constants and the worst case differ with "
            "the sample count, so part of every change may be sampling"
        )
    elif oq:
        yield "both certificates are --quick (fewer samples): a full run decides a release"
    op, np_ = old.provenance, new.provenance
    if op.seed != np_.seed:
        yield (f"seeds differ (baseline {op.seed}, new {np_.seed}): sampled quantities are not "
               "drawn from the same points")
    if op.version != np_.version:
        yield f"fjm-verify versions differ (baseline {op.version}, new {np_.version})"
    if old.spec.sha256 == new.spec.sha256:
        yield "the spec file is unchanged (same sha256)"
    oc, nc = dict(old.constants), dict(new.constants)
    for name in sorted(set(oc) & set(nc)):
        a, b = oc[name], nc[name]
        if isinstance(a, Constant | RhoK) and isinstance(b, Constant | RhoK) \
                and a.method != b.method:
            yield f"constant {name}: method {a.method} in the baseline, {b.method} now"


def _tolerance(x: object) -> float:
    if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x >= 0:
        return float(x)
    raise BaselineError(f"--max-regression: expected a finite percentage >= 0, got {x!r}")


# --------------------------------------------------------------------------------------------
# the decision


def compare(
    old: Certificate,
    new: Certificate,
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
        ratio. Flipped or missing checks, weaker evidence and a fallen verdict fail whatever
        the tolerance.
    old_label, new_label
        How to name the two certificates in error messages (their file paths, in the CLI).

    Returns
    -------
    GateDecision

    Raises
    ------
    BaselineError
        When the two belong to different specs (``spec.name``; a different ``spec.sha256`` is
        expected, that is the change under test), or when ``max_regression_pct`` is negative
        or not finite. (Whether each is a certificate at all, :func:`load_certificate`
        decided.)
    """
    tol = _tolerance(max_regression_pct)
    oname, nname = old.spec.name, new.spec.name
    if oname != nname:
        raise BaselineError(
            f"{old_label}: the baseline is a certificate of spec {oname!r}, the new certificate "
            f"is of spec {nname!r}; compare certificates of the same spec"
        )

    notes: list[str] = list(_iter_context_notes(old, new))
    rows: list[Change] = []

    ov, nv = old.verdict, new.verdict
    if ov == nv:
        rows.append(Change("verdict", ov, nv, None, "unchanged", f"verdict unchanged: {nv}"))
    elif nv == "certified":
        rows.append(Change("verdict", ov, nv, None, "improved", f"verdict improved: {ov} -> {nv}"))
    else:
        reason = new.reason_line()
        rows.append(Change("verdict", ov, nv, None, "regressed",
                           f"verdict fell: {ov} -> {nv}" + (f": {reason}" if reason else "")))

    for metric, read, what in _SCALARS:
        row = _compare_optional(metric, what, read(old), read(new),
                                higher_is_better=False, tol_pct=tol,
                                section="Lyapunov result")
        if row is not None:
            rows.append(row)

    oc = {c.id: c for c in old.checks}
    nc = {c.id: c for c in new.checks}
    order = list(nc) + [cid for cid in oc if cid not in nc]
    resampled = {cid for cid in order if _eps_changed(oc.get(cid), nc.get(cid))}
    for cid in order:
        o, n = oc.get(cid), nc.get(cid)
        if cid in resampled and o is not None and n is not None and o.holds and n.holds:
            notes.append(f"check {_check_name(n)}: margin {_fmt(_number(o.margin))} -> "
                         f"{_fmt(_number(n.margin))} not compared: its eps changed (another "
                         f"sample size; see checks.{cid}.eps)")
            continue
        row = _compare_check(cid, o, n, tol, notes)
        if row is not None:
            rows.append(row)

    # evidence: a verdict or a check that holds on weaker evidence than before has regressed
    # ('simulated' and 'not-run' are no levels: nothing to compare)
    rank = {level: i for i, level in enumerate(EVIDENCE_LEVELS)}
    pairs: list[tuple[str, str | None, str | None]] = [
        ("evidence", old.evidence, new.evidence)]
    for cid in order:
        o, n = oc.get(cid), nc.get(cid)
        if o is not None and n is not None and n.holds:
            pairs.append((f"checks.{cid}.evidence", o.evidence, n.evidence))
    for metric, oe, ne in pairs:
        if oe in rank and ne in rank and oe != ne:
            worse = rank[ne] > rank[oe]
            rows.append(Change(metric, oe, ne, None, "regressed" if worse else "improved",
                               f"{metric}: {'weakened' if worse else 'strengthened'} from "
                               f"{oe} to {ne}"))
    # at the same level, a probabilistic claim is weaker when its eps (the probability of the
    # set where it may fail) grew: fewer samples. Its sampled margin then looks better only
    # because fewer points were tried, so the weaker claim is a regression whatever the margin
    for cid in order:
        o, n = oc.get(cid), nc.get(cid)
        if cid not in resampled or o is None or n is None or not n.holds:
            continue
        oe_, ne_ = float(o.eps or 0.0), float(n.eps or 0.0)
        worse = ne_ > oe_
        rows.append(Change(f"checks.{cid}.eps", oe_, ne_, _pct(oe_, ne_),
                           "regressed" if worse else "improved",
                           f"checks.{cid}.eps: the {n.evidence} claim "
                           f"{'weakened' if worse else 'strengthened'} from eps = {_fmt(oe_)} "
                           f"to {_fmt(ne_)} (a {'smaller' if worse else 'larger'} sample: "
                           "its margin is not comparable with the baseline's)"))

    metric, read, what = _SIMULATION
    row = _compare_optional(metric, what, read(old), read(new),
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
