"""JUnit XML output (``--junit FILE``): one testcase per check, so that CI systems show them.

The layout is the common denominator that Jenkins, GitLab, Azure Pipelines and the GitHub
JUnit-report actions read: ``<testsuites>`` holding one ``<testsuite>`` named after the spec,
``<testcase classname=... name=...>`` with an optional ``<failure message=...>text</failure>``,
and ``tests``/``failures``/``errors``/``skipped`` counts on both levels.

Besides the checks there is one ``verdict`` testcase (it fails when the certificate is not
certified, so that a red run always shows a failing test, also when the cause is not a check)
and, when a baseline decision is given, one failing ``regression:<metric>`` testcase per
regression. :func:`render` is the reporter interface.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

from ..gate import GateDecision
from ..results import Certificate, Check
from . import ReportContext

# Characters XML 1.0 does not allow at all; ElementTree would write them and produce a file
# that no parser reads.
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _clean(text: object) -> str:
    return _XML_INVALID.sub("\ufffd", str(text))


def _num(x: float | None) -> str:
    return "n/a" if x is None or math.isnan(x) else repr(x)


def _failure_text(check: Check) -> str:
    parts = [
        check.message,
        "",
        f"check:    {check.id} {check.title}".rstrip(),
        f"equation: {check.equation or 'n/a'}",
        f"value:    {_num(check.value)}",
        f"limit:    value {check.relation} {_num(check.limit)}",
        f"margin:   {_num(check.margin)}",
        f"method:   {check.method}",
        f"evidence: {check.evidence}",
    ]
    return "\n".join(parts) + "\n"


def junit_xml(cert: Certificate, decision: GateDecision | None = None) -> str:
    """The certificate's checks as a JUnit XML document.

    Parameters
    ----------
    cert
        The certificate.
    decision
        The baseline comparison; each regression becomes a failing ``regression:<metric>``
        testcase.

    Returns
    -------
    str
        The XML document, with declaration, UTF-8, ending with a newline.
    """
    spec, prov = cert.spec, cert.provenance
    classname = f"fjm-verify.{spec.name}"

    suites = ET.Element("testsuites", name="fjm-verify")
    suite = ET.SubElement(suites, "testsuite", name=_clean(spec.name))
    props = ET.SubElement(suite, "properties")
    for key, value in (
        ("schema", cert.schema_),
        ("verdict", cert.verdict),
        ("quick", str(cert.quick).lower()),
        ("simulation_skipped", str(cert.simulation_skipped).lower()),
        ("evidence", cert.evidence),
        ("spec.path", spec.path),
        ("spec.sha256", spec.sha256),
        ("seed", prov.seed),
        ("version", prov.version),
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

    for chk in cert.checks:
        failed = None
        if not chk.holds:
            failed = (chk.message or "check failed", "check-failed", _failure_text(chk))
        case(chk.id, failed)

    if cert.certified:
        case("verdict", None)
    else:
        reason = cert.reason_line() or "not certified"
        quick = " (quick run)" if cert.quick else ""
        case("verdict", (reason, "not-certified", f"verdict: {cert.verdict}{quick}\n{reason}\n"))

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
    suite.set("timestamp", _clean(prov.timestamp))

    ET.indent(suites, space="  ")
    body = ET.tostring(suites, encoding="unicode")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + body + "\n"


def render(cert: Certificate, context: ReportContext) -> str:
    """The reporter interface: the JUnit XML, with the regressions of context.decision.

    Parameters
    ----------
    cert
        The certificate.
    context
        Only ``context.decision`` is read: each of its regressions (when not None) becomes a
        failing testcase.

    Returns
    -------
    str
        :func:`junit_xml` of ``cert`` and ``context.decision``.
    """
    return junit_xml(cert, context.decision)
