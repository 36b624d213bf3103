"""JUnit XML output (``--junit FILE``): one testcase per check, so that CI systems show them.

The layout is the common denominator that Jenkins, GitLab, Azure Pipelines and the GitHub
JUnit-report actions read: ``<testsuites>`` holding one ``<testsuite>`` named after the spec,
``<testcase classname=... name=...>`` with an optional ``<failure message=...>text</failure>``,
and ``tests``/``failures``/``errors``/``skipped`` counts on both levels.

Besides the checks there is one ``verdict`` testcase (it fails when the certificate is not
certified, so that a red run always shows a failing test, also when the cause is not a check)
and, when a baseline decision is given, one failing ``regression:<metric>`` testcase per
regression.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

from ..gate import GateDecision

# Characters XML 1.0 does not allow at all; ElementTree would write them and produce a file
# that no parser reads.
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _clean(text: object) -> str:
    return _XML_INVALID.sub("\ufffd", str(text))


def _num(x: Any) -> str:
    if x is None or isinstance(x, bool) or not isinstance(x, int | float):
        return "n/a" if x is None else str(x)
    f = float(x)
    return "n/a" if math.isnan(f) else repr(f)


def _failure_text(check: Mapping[str, Any]) -> str:
    parts = [
        str(check.get("message", "")),
        "",
        f"check:    {check.get('id')} {check.get('title', '')}".rstrip(),
        f"equation: {check.get('equation', 'n/a')}",
        f"value:    {_num(check.get('value'))}",
        f"limit:    value {check.get('relation', '?')} {_num(check.get('limit'))}",
        f"margin:   {_num(check.get('margin'))}",
        f"method:   {check.get('method', 'n/a')}",
        f"evidence: {check.get('evidence', 'n/a')}",
    ]
    return "\n".join(parts) + "\n"


def junit_xml(certificate: Mapping[str, Any], decision: GateDecision | None = None) -> str:
    """The certificate's checks as a JUnit XML document.

    Parameters
    ----------
    certificate
        A certificate.json document.
    decision
        The baseline comparison; each regression becomes a failing ``regression:<metric>``
        testcase.

    Returns
    -------
    str
        The XML document, with declaration, UTF-8, ending with a newline.
    """
    spec = certificate.get("spec") or {}
    name = str(spec.get("name", "spec"))
    classname = f"fjm-verify.{name}"

    suites = ET.Element("testsuites", name="fjm-verify")
    suite = ET.SubElement(suites, "testsuite", name=_clean(name))
    props = ET.SubElement(suite, "properties")
    prov = certificate.get("provenance") or {}
    for key, value in (
        ("schema", certificate.get("schema")),
        ("verdict", certificate.get("verdict")),
        ("quick", str(bool(certificate.get("quick", False))).lower()),
        ("spec.path", spec.get("path")),
        ("spec.sha256", spec.get("sha256")),
        ("seed", prov.get("seed")),
        ("version", prov.get("version")),
    ):
        if value is not None:
            ET.SubElement(props, "property", name=key, value=_clean(value))

    tests = failures = 0

    def case(case_name: str, failure: tuple[str, str, str] | None) -> None:
        nonlocal tests, failures
        tc = ET.SubElement(suite, "testcase", classname=_clean(classname),
                           name=_clean(case_name), time="0")
        tests += 1
        if failure is not None:
            message, kind, text = failure
            el = ET.SubElement(tc, "failure", message=_clean(message), type=kind)
            el.text = _clean(text)
            failures += 1

    for chk in certificate.get("checks") or []:
        failed = None
        if not chk.get("holds"):
            failed = (str(chk.get("message", "check failed")), "check-failed",
                      _failure_text(chk))
        case(str(chk.get("id")), failed)

    verdict = certificate.get("verdict")
    if verdict == "certified":
        case("verdict", None)
    else:
        reason = str(certificate.get("reason") or "not certified")
        quick = " (quick run)" if certificate.get("quick") else ""
        case("verdict", (reason, "not-certified", f"verdict: {verdict}{quick}\n{reason}\n"))

    if decision is not None:
        for reg in decision.regressions:
            text = (f"{reg.message}\nold: {reg.old}\nnew: {reg.new}\n"
                    f"change: {'n/a' if reg.change_pct is None else f'{reg.change_pct:+g} %'}\n"
                    f"tolerance: {decision.max_regression_pct:g} %\n")
            case(f"regression:{reg.metric}", (reg.message, "regression", text))

    for el in (suites, suite):
        el.set("tests", str(tests))
        el.set("failures", str(failures))
        el.set("errors", "0")
        el.set("skipped", "0")
    suite.set("time", "0")
    stamp = prov.get("timestamp")
    if isinstance(stamp, str):
        suite.set("timestamp", _clean(stamp))

    ET.indent(suites, space="  ")
    body = ET.tostring(suites, encoding="unicode")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + body + "\n"
