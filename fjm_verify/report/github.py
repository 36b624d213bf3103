"""GitHub Actions outputs and the terminal rules that CI depends on.

* :func:`annotations`: ``::error file=...,title=...::message`` workflow commands, one per
  failing check and per regression, pointing at the spec so the pull request shows them on the
  changed file (:func:`render`, the reporter interface, joins them into lines).
* :func:`append_step_summary`: append markdown to the file named by ``GITHUB_STEP_SUMMARY``.
* :func:`colour_enabled`, :func:`progress_enabled`: colour and progress bars only on an
  interactive terminal outside CI.

Escaping follows the workflow-command rules of GitHub's runner (the same as ``@actions/core``):
in the message ``%``, CR and LF become ``%25``, ``%0D``, ``%0A``; in a property value ``:`` and
``,`` also become ``%3A`` and ``%2C``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from ..errors import EXIT_INCOMPLETE, FjmError
from ..gate import GateDecision
from ..results import Certificate
from . import ReportContext


class OutputError(FjmError):
    """A report could not be written (exit code 3: the run's outputs are incomplete)."""

    exit_code = EXIT_INCOMPLETE


def escape_data(text: str) -> str:
    """Escape the message part of a workflow command."""
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def escape_property(text: str) -> str:
    """Escape a property value (``file=``, ``title=``) of a workflow command."""
    return escape_data(text).replace(":", "%3A").replace(",", "%2C")


def _command(kind: str, props: Mapping[str, str], message: str) -> str:
    inner = ",".join(f"{k}={escape_property(v)}" for k, v in props.items())
    return f"::{kind} {inner}::{escape_data(message)}"


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.6g}"


def error_annotations(
    cert: Certificate,
    spec_path: str | os.PathLike[str],
    decision: GateDecision | None = None,
) -> list[str]:
    """Workflow-command lines that annotate the spec with every failure.

    Parameters
    ----------
    cert
        The certificate.
    spec_path
        The spec as a path relative to the repository root (what GitHub matches against the
        changed files); backslashes are turned into slashes.
    decision
        The baseline comparison; each regression becomes an annotation too.

    Returns
    -------
    list of str
        One ``::error file=<spec>,title=<check id>::<message>`` line per failing check, one
        ``title=regression <metric>`` line per regression, and one ``title=verdict`` line when
        the certificate is not certified although no check failed (so a red run is always
        explained). Print them to stdout, each on its own line. Under ``--quick`` every line
        says so.
    """
    file = os.fspath(spec_path).replace("\\", "/")
    quick = " [quick run]" if cert.quick else ""
    lines: list[str] = []
    for chk in cert.failing:
        eq = f" {chk.equation}" if chk.equation else ""
        detail = (f"needs value {chk.relation} {_fmt(chk.limit)}, got {_fmt(chk.value)} "
                  f"(margin {_fmt(chk.margin)}), eq.{eq or ' n/a'}")
        message = f"{chk.message}\n{detail}{quick}".lstrip("\n")
        lines.append(_command("error", {"file": file, "title": chk.id}, message))
    if not cert.certified and not cert.failing:
        # the reason line states the quick run and a skipped simulation itself
        reason = cert.reason_line() or "not certified"
        lines.append(_command("error", {"file": file, "title": "verdict"}, reason))
    if decision is not None:
        for reg in decision.regressions:
            lines.append(_command("error", {"file": file, "title": f"regression {reg.metric}"},
                                  reg.message + quick))
    return lines


def spec_annotations(path: str, problems: list[str]) -> list[str]:
    """Workflow-command lines that annotate an invalid spec, one per problem.

    Parameters
    ----------
    path
        The spec file the problems belong to.
    problems
        The problems (:class:`fjm_verify.errors.SpecError`), each ``FILE:LINE: field: ...``
        where the line is known.

    Returns
    -------
    list of str
        One ``::error file=<file>,line=<line>,title=invalid spec::<problem>`` line per
        problem (without ``line=`` where the problem names none).
    """
    import re

    lines = []
    for problem in problems:
        m = re.match(r"^(.+?):(\d+): (.*)$", problem, flags=re.S)
        props = ({"file": m.group(1).replace("\\", "/"), "line": m.group(2)} if m else
                 {"file": path.replace("\\", "/")})
        lines.append(_command("error", {**props, "title": "invalid spec"},
                              m.group(3) if m else problem))
    return lines


def render(cert: Certificate, context: ReportContext) -> str:
    """The reporter interface: the annotation lines, one per line, pointing at
    ``context.spec_path`` (the certificate's ``spec.path`` when the context names none).

    Parameters
    ----------
    cert
        The certificate.
    context
        ``spec_path`` names the file annotated (empty: ``cert.spec.path``); each regression
        of ``decision`` (when not None) is annotated too.

    Returns
    -------
    str
        The lines of :func:`error_annotations` joined by newlines, without a trailing one;
        the empty string when there is nothing to annotate.
    """
    return "\n".join(error_annotations(cert, context.spec_path or cert.spec.path,
                                        context.decision))


def append_step_summary(markdown: str, env: Mapping[str, str] | None = None) -> Path | None:
    """Append ``markdown`` to the GitHub step summary, when ``GITHUB_STEP_SUMMARY`` names one.

    Parameters
    ----------
    markdown
        The text (e.g. :func:`fjm_verify.report.markdown.summary`).
    env
        The environment; ``os.environ`` when None.

    Returns
    -------
    Path or None
        The file appended to, or None when ``GITHUB_STEP_SUMMARY`` is unset or empty.

    Raises
    ------
    OutputError
        When the file cannot be written.
    """
    environ = os.environ if env is None else env
    target = environ.get("GITHUB_STEP_SUMMARY", "")
    if not target:
        return None
    path = Path(target)
    text = markdown if markdown.endswith("\n") else markdown + "\n"
    try:
        with path.open("a", encoding="utf-8") as fh:
            fh.write(text + "\n")
    except OSError as exc:
        raise OutputError(f"{path}: cannot append the step summary: {exc.strerror}") from None
    return path


def _flag(env: Mapping[str, str], name: str) -> bool:
    """Whether a CI-style variable is set: present, non-empty, and not 0/false/no."""
    value = env.get(name)
    return value is not None and value.strip().lower() not in ("", "0", "false", "no")


def _is_tty(stream: TextIO | Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, closed, or detached
        return False


def progress_enabled(stream: TextIO | Any, env: Mapping[str, str] | None = None) -> bool:
    """Whether to draw progress bars on ``stream``.

    False when ``stream`` is not a terminal, when ``CI`` or ``GITHUB_ACTIONS`` is set (CI logs
    keep every redraw), or on a dumb terminal (``TERM=dumb``). Otherwise plain progress lines
    are the caller's fallback.

    Parameters
    ----------
    stream
        The stream progress would be drawn on (e.g. ``sys.stderr``); one without ``isatty``,
        or closed or detached, counts as not a terminal.
    env
        The environment; ``os.environ`` when None. ``CI`` and ``GITHUB_ACTIONS`` count as set
        when present and not empty, ``0``, ``false`` or ``no`` (in any case).

    Returns
    -------
    bool
        True only on an interactive terminal outside CI that is not ``TERM=dumb``.
    """
    environ = os.environ if env is None else env
    if not _is_tty(stream):
        return False
    if _flag(environ, "CI") or _flag(environ, "GITHUB_ACTIONS"):
        return False
    return environ.get("TERM") != "dumb"


def colour_enabled(stream: TextIO | Any, env: Mapping[str, str] | None = None) -> bool:
    """Whether to colour output on ``stream``.

    The rule of :func:`progress_enabled`, and also False when ``NO_COLOR`` is set to anything
    non-empty (https://no-color.org).

    Parameters
    ----------
    stream
        The stream the output goes to (e.g. ``sys.stdout``).
    env
        The environment; ``os.environ`` when None.

    Returns
    -------
    bool
        True when :func:`progress_enabled` is and ``NO_COLOR`` is unset or empty.
    """
    environ = os.environ if env is None else env
    if environ.get("NO_COLOR", ""):
        return False
    return progress_enabled(stream, environ)


# The public name (the module docstring's; the tests call it). It rebinds the ``__future__``
# feature object, which is harmless at run time (the future import acts at compile time);
# callers inside the package use error_annotations, which type checkers can follow.
annotations = error_annotations  # type: ignore[assignment]
