"""The certificate as PDF: the HTML of :mod:`.html`, paged by WeasyPrint.

The page layout lives in the template's CSS (``@page`` header and footer with the spec name,
the verdict and the page number; ``break-inside: avoid`` on figures, tables and check rows);
this module only runs the engine. WeasyPrint is given a URL fetcher that refuses every
request, so rendering never touches the network or the file system even if a certificate
string looked like a URL: the HTML is self-contained by construction, and this makes it so by
force.
"""

from __future__ import annotations

import base64
import binascii
import logging
import re
from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .bundle import write_atomically
from .figures import ahead_keys, figure_keys
from .html import render_html

if TYPE_CHECKING:
    from ..results import Certificate
    from . import ReportContext
    from .figures import RenderedFigure


_PNG_URI = "data:image/png;base64,"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _refuse(url: str, *args: Any, **kwargs: Any) -> Any:
    raise ValueError(f"the certificate must be self-contained; refused to fetch {url!r}")


def _embedded_png(url: str) -> bytes | None:
    """The bytes of a figure the report embedded (a base64 PNG data URI), else None."""
    if not url.startswith(_PNG_URI):
        return None
    try:
        data = base64.b64decode(url[len(_PNG_URI):], validate=True)
    except (ValueError, binascii.Error):
        return None
    return data if data.startswith(_PNG_SIGNATURE) else None


def _fetcher(weasyprint: Any) -> Any:
    """A URL fetcher that fetches nothing: the only resources it returns are the PNG figures
    embedded in the document itself (decoded here, never through urllib). A subclass of
    ``weasyprint.urls.URLFetcher`` where it exists (WeasyPrint >= 68 requires one), the plain
    function before."""
    base = getattr(getattr(weasyprint, "urls", None), "URLFetcher", None)
    if base is None:
        def fetch(url: str, *args: Any, **kwargs: Any) -> Any:
            data = _embedded_png(url)
            if data is None:
                return _refuse(url)
            return {"string": data, "mime_type": "image/png"}

        return fetch
    response = weasyprint.urls.URLFetcherResponse

    class Refuse(base):  # type: ignore[misc, valid-type]
        def fetch(self, url: str, headers: Any = None) -> Any:
            data = _embedded_png(url)
            if data is None:
                return _refuse(url)
            return response(url, body=data, headers={"Content-Type": "image/png"})

    return Refuse(allowed_protocols=())


# WeasyPrint reads the style attributes of inline SVG elements with its HTML CSS parser too,
# and warns once per SVG property it does not know there ("Ignored `stroke: #1f77b4` ...,
# unknown property"); its SVG renderer applies them all the same. Those warnings only are
# dropped; every other message passes.
_SVG_PROPERTY_WARNING = re.compile(
    r"Ignored `(?:fill|stroke|clip|font|opacity|stop|marker|paint|text-anchor|dominant)"
    r"[^`]*`.*unknown property")


class _DropSvgPropertyWarnings(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not _SVG_PROPERTY_WARNING.search(record.getMessage())


@contextmanager
def _quiet_svg_warnings() -> Iterator[None]:
    logger = logging.getLogger("weasyprint")
    flt = _DropSvgPropertyWarnings()
    logger.addFilter(flt)
    try:
        yield
    finally:
        logger.removeFilter(flt)


def _weasyprint() -> Any:
    from .github import OutputError

    try:
        import weasyprint
    except (ImportError, OSError) as exc:  # OSError: its native libraries (pango) missing
        raise OutputError(f"PDF output needs WeasyPrint and its system libraries (pip install "
                          f"weasyprint; https://doc.courtbouillon.org/weasyprint): {exc}"
                          ) from None
    return weasyprint


def layout(html: str) -> Any:
    """Lay the certificate's HTML out in pages (a ``weasyprint.Document``).

    ``render_pdf`` is ``layout(html).write_pdf()``; the tests inspect the pages (which element
    landed on which page) through it.
    """
    weasyprint = _weasyprint()
    with _quiet_svg_warnings():
        return weasyprint.HTML(string=html, url_fetcher=_fetcher(weasyprint),
                               media_type="print").render()


def render_pdf(cert: Certificate, html: str | None = None,
               progress: Callable[[str], None] | None = None,
               figures: Sequence[RenderedFigure] | None = None) -> bytes:
    """The certificate as a PDF document.

    Parameters
    ----------
    cert
        The certificate.
    html
        HTML to lay out as it is; None: the certificate's HTML with its figures as
        print-resolution PNG images (WeasyPrint pages inline SVG slowly).
    progress
        Called with one line before each long step (the CLI's stderr reporter).
    figures
        The figures already drawn, with their PNGs (drawn here when None).

    Returns
    -------
    bytes
        The PDF file's content.

    Raises
    ------
    OutputError
        When WeasyPrint is not installed (exit code 3: the run's outputs are incomplete).
    """
    from .github import OutputError

    say = progress or (lambda msg: None)
    _weasyprint()
    if html is None:
        say("report: rendering the HTML certificate")
        html = render_html(cert, figures, raster=True)
    say("report: paging the certificate to PDF (WeasyPrint)")
    with _quiet_svg_warnings():
        data = layout(html).write_pdf(pdf_identifier=b"fjm-verify-certificate")
    if not isinstance(data, bytes):
        raise OutputError("WeasyPrint returned no PDF")
    return data


def pdf_document(cert: Certificate, theirs: Collection[str] = ()) -> bytes:
    """The certificate's PDF with its own figures drawn as PNG only: what a worker process
    renders while the main one writes the HTML (fjm_verify.background).

    Parameters
    ----------
    cert
        The certificate.
    theirs
        Keys of figures the parent draws meanwhile and sends as ``"figures"`` (a list of
        :class:`~fjm_verify.report.figures.RenderedFigure` with their PNGs,
        :func:`fjm_verify.background.receive`); the rest are drawn here.

    Returns
    -------
    bytes
        The PDF file's content, the same as :func:`render_pdf` gives.
    """
    from ..background import receive
    from .figures import in_report_order, render_figures

    own = render_figures(cert, png=True, svg=False,
                         keys=[k for k in figure_keys() if k not in theirs])
    sent = receive("figures") if theirs else []
    keys = [f.key for f in sent]
    if len(set(keys)) != len(keys) or not set(keys) <= set(theirs):
        raise ValueError("pdf_document: the parent sent figures it was not to draw")
    return render_pdf(cert, figures=in_report_order([*own, *sent]))


def pdf_share() -> list[str]:
    """The figures the main process draws for the PDF while a worker pages it
    (:func:`pdf_document`'s ``theirs``): every third one of those the worker has not drawn
    ahead (:func:`fjm_verify.report.figures.draw_ahead`: the comparison's and
    lambda_min(D)'s), so that both processes have their PNGs at about the same time: each
    figure costs about the same to draw, and the main process's first costs about twice as
    much (its matplotlib is cold: fonts, the mathtext parser)."""
    ahead = set(ahead_keys())
    return [k for k in figure_keys() if k not in ahead][0::3]


def warm_up() -> None:
    """Fill the caches a first PDF pays for (matplotlib's fonts and mathtext parser, the
    certificate's templates, WeasyPrint's stylesheets and Pango's fonts) by drawing a small
    figure and paging a small document with the certificate's stylesheet; nothing is kept.

    The run's worker calls it while it waits for the certificate (``background.start``'s
    idle tasks): a cold first PDF took 4.2 s against 3.5 s warm on the seed. Outputs do not
    change: a cache holds what the same inputs compute anyway (the PDF's bytes are the same
    with and without it: ``tests/test_background.py``).
    """
    from .figures import warm_up as warm_figures
    from .html import _environment

    warm_figures()
    weasyprint = _weasyprint()
    css = _environment().get_template("certificate.css").render()
    html = (f"<!DOCTYPE html><html><head><style>{css}</style></head><body><h1>fjm-verify</h1>"
            "<p>warm-up <b>bold</b> <code>code</code> ρ₁ ≤ ε̄</p><table><tr><th>a</th>"
            "<td>1.0</td></tr></table></body></html>")
    with _quiet_svg_warnings():
        weasyprint.HTML(string=html, media_type="print").render().write_pdf()


def write_pdf(cert: Certificate, path: Path, html: str | None = None,
              progress: Callable[[str], None] | None = None) -> Path:
    """Write certificate.pdf atomically (see :func:`render_pdf`).

    Parameters
    ----------
    cert
        The certificate.
    path
        The file to write (its folder is created); written to ``<path>.tmp`` first, then
        renamed into place.
    html
        The certificate's HTML when already rendered; rendered from ``cert`` when None.
    progress
        Called with one line before each long step; nothing is reported when None.

    Returns
    -------
    Path
        ``path``, as a :class:`~pathlib.Path`.

    Raises
    ------
    OutputError
        When WeasyPrint is missing or the file cannot be written.
    """
    return write_atomically(path, render_pdf(cert, html=html, progress=progress))


def render(cert: Certificate, context: ReportContext) -> bytes:
    """The reporter interface (:mod:`fjm_verify.report`): :func:`render_pdf` of
    ``context.html`` when the HTML is already rendered, reporting to ``context.progress``.

    Parameters
    ----------
    cert
        The certificate.
    context
        ``html``: the HTML to page (None: rendered from ``cert``); ``figures``: the figures
        already drawn with their PNGs (None: drawn here); ``progress``: where the long steps
        are reported (None: nowhere). Nothing else is read.

    Returns
    -------
    bytes
        The PDF file's content.

    Raises
    ------
    OutputError
        When WeasyPrint is not installed or returns no PDF.
    """
    return render_pdf(cert, html=context.html, progress=context.progress,
                      figures=context.figures)
