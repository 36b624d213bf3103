"""Reporters: every output format of a certificate, each reading one
:class:`~fjm_verify.results.Certificate` through the same interface.

A reporter is a function ``render(cert, context) -> str | bytes``; :data:`REPORTERS` maps each
format name to its module's ``render``. Modules are imported only when their format is asked
for (WeasyPrint and matplotlib are slow to import).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from ..gate import GateDecision
    from ..results import Certificate
    from .figures import RenderedFigure


@dataclass(frozen=True)
class ReportContext:
    """What a reporter may need besides the certificate."""

    decision: GateDecision | None = None
    """The gate's comparison with a baseline (--baseline), if any."""
    spec_path: str = ""
    """The spec file as the user named it (annotations point at it)."""
    colour: bool = False
    """Whether the terminal wants colour (the table)."""
    html: str | None = None
    """HTML for the PDF to lay out as it is (None: the PDF renders its own, with the figures
    as print-resolution images)."""
    figures: tuple[RenderedFigure, ...] | None = None
    """The figures already drawn for this certificate (the HTML and the PDF share one
    drawing; with PNGs when the PDF is wanted); None: each reporter draws its own."""
    progress: Callable[[str], None] | None = None
    """Where long reporters say what they are doing."""


class Reporter(Protocol):
    """The one interface of every output format."""

    def __call__(self, cert: Certificate, context: ReportContext) -> str | bytes: ...


#: format name -> module whose ``render`` produces it
_MODULES = {
    "json": "json_report",
    "html": "html",
    "pdf": "pdf",
    "table": "table",
    "junit": "junit",
    "markdown": "markdown",
    "annotations": "github",
}

FORMATS = tuple(_MODULES)


def reporter(name: str) -> Reporter:
    """The ``render`` function of format ``name`` (one of :data:`FORMATS`)."""
    module = importlib.import_module(f"{__name__}.{_MODULES[name]}")
    render: Reporter = module.render
    return render


def render(name: str, cert: Certificate, context: ReportContext | None = None) -> str | bytes:
    """Render ``cert`` in format ``name``.

    Parameters
    ----------
    name
        A format name, one of :data:`FORMATS` (``json``, ``html``, ``pdf``, ``table``,
        ``junit``, ``markdown``, ``annotations``); any other name raises ``KeyError``.
    cert
        The certificate.
    context
        What the reporter may need besides the certificate; an empty
        :class:`ReportContext` (no baseline decision, no spec path, no colour, no
        pre-rendered HTML, no progress) when None.

    Returns
    -------
    str or bytes
        What the format's ``render`` returns: bytes for ``pdf``, text for every other format.
    """
    return reporter(name)(cert, context or ReportContext())
