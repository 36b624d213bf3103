"""The certificate as PDF: the HTML of :mod:`.html`, paged by WeasyPrint.

The page layout lives in the template's CSS (``@page`` header and footer with the spec name,
the verdict and the page number; ``break-inside: avoid`` on figures, tables and check rows);
this module only runs the engine. WeasyPrint is given a URL fetcher that refuses every
request but the document's own figures (``fjm-figure:KEY``, whose PNGs it hands over from
memory), so rendering never touches the network or the file system even if a certificate
string looked like a URL.
"""

from __future__ import annotations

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


#: How the PDF's HTML refers to a figure: ``fjm-figure:`` and the figure's key.
FIGURE_URL = "fjm-figure:"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: The PNG of a figure by its key, or None when there is none.
Images = Callable[[str], "bytes | None"]


def _refuse(url: str, *args: Any, **kwargs: Any) -> Any:
    raise ValueError(f"the certificate must be self-contained; refused to fetch {url!r}")


def _figure_png(url: str, images: Images | None) -> bytes | None:
    """The PNG of the document's figure ``url`` (``fjm-figure:KEY``), else None."""
    if images is None or not url.startswith(FIGURE_URL):
        return None
    data = images(url[len(FIGURE_URL):])
    return data if data is not None and data.startswith(_PNG_SIGNATURE) else None


def _fetcher(weasyprint: Any, images: Images | None = None) -> Any:
    """A URL fetcher that fetches nothing: the only resources it returns are the document's
    figures, ``images`` of their keys. A subclass of ``weasyprint.urls.URLFetcher`` where it
    exists (WeasyPrint >= 68 requires one), the plain function before."""
    base = getattr(getattr(weasyprint, "urls", None), "URLFetcher", None)
    if base is None:
        def fetch(url: str, *args: Any, **kwargs: Any) -> Any:
            data = _figure_png(url, images)
            if data is None:
                return _refuse(url)
            return {"string": data, "mime_type": "image/png"}

        return fetch
    response = weasyprint.urls.URLFetcherResponse

    class Refuse(base):  # type: ignore[misc, valid-type]
        def fetch(self, url: str, headers: Any = None) -> Any:
            data = _figure_png(url, images)
            if data is None:
                return _refuse(url)
            return response(url, body=data, headers={"Content-Type": "image/png"})

    return Refuse(allowed_protocols=())


def _pngs(figures: Sequence[RenderedFigure]) -> Images:
    """The PNGs of drawn ``figures`` by key."""
    drawn = {f.key: f.png for f in figures if f.png}
    return drawn.get


def _on_demand(cert: Certificate) -> Images:
    """The PNG of each figure of ``cert`` drawn when asked for (an HTML given as it is)."""
    from .figures import render_figures

    def draw(key: str) -> bytes | None:   # an unknown key draws nothing: None
        return next((f.png for f in render_figures(cert, png=True, svg=False, keys=[key])),
                    None)

    return draw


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


def layout(html: str, images: Images | None = None) -> Any:
    """Lay the certificate's HTML out in pages (a ``weasyprint.Document``).

    ``render_pdf`` is ``layout(html, images).write_pdf()``; the tests inspect the pages
    (which element landed on which page) through it.

    Parameters
    ----------
    html
        The document.
    images
        The PNG of each figure it refers to (``fjm-figure:KEY``), by key; WeasyPrint asks for
        them in document order once the HTML is parsed and styled, before the layout.

    Returns
    -------
    weasyprint.Document
        The laid-out pages.
    """
    weasyprint = _weasyprint()
    with _quiet_svg_warnings():
        return weasyprint.HTML(string=html, url_fetcher=_fetcher(weasyprint, images),
                               media_type="print").render()


def render_pdf(cert: Certificate, html: str | None = None,
               progress: Callable[[str], None] | None = None,
               figures: Sequence[RenderedFigure] | None = None,
               images: Images | None = None) -> bytes:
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
        The figures already drawn, with their PNGs (drawn here when None), or promised
        (:func:`~fjm_verify.report.figures.promised`) when ``images`` delivers them.
    images
        The PNGs of the figures by key; None: those of ``figures``.

    Returns
    -------
    bytes
        The PDF file's content.

    Raises
    ------
    OutputError
        When WeasyPrint is not installed (exit code 3: the run's outputs are incomplete).
    """
    from .figures import render_figures
    from .github import OutputError

    say = progress or (lambda msg: None)
    _weasyprint()
    if html is None:
        say("report: rendering the HTML certificate")
        if figures is None:
            figures = render_figures(cert, png=True, svg=False)
        html = render_html(cert, figures, raster=True)
    if images is None:
        images = _pngs(figures) if figures is not None else _on_demand(cert)
    say("report: paging the certificate to PDF (WeasyPrint)")
    with _quiet_svg_warnings():
        data = layout(html, images).write_pdf(
            pdf_identifier=b"fjm-verify-certificate")
    if not isinstance(data, bytes):
        raise OutputError("WeasyPrint returned no PDF")
    return data


def pdf_document(cert: Certificate, theirs: Collection[str] = ()) -> bytes:
    """The certificate's PDF with its own figures drawn as PNG only: what a worker process
    renders while the main one writes the HTML (fjm_verify.background).

    WeasyPrint parses and styles the document while the parent draws its figures: the
    HTML refers to them, and the URL fetcher waits for each as WeasyPrint asks for it.

    Parameters
    ----------
    cert
        The certificate.
    theirs
        Keys of figures the parent draws meanwhile and sends, each as ``"figure:KEY"`` (a
        :class:`~fjm_verify.report.figures.RenderedFigure` with its PNG, or its note,
        :func:`fjm_verify.background.receive`); the rest are drawn here.

    Returns
    -------
    bytes
        The PDF file's content, the same as :func:`render_pdf` gives.
    """
    from ..background import receive
    from .figures import in_report_order, promised, render_figures

    own = render_figures(cert, png=True, svg=False,
                         keys=[k for k in figure_keys() if k not in theirs])
    waited = {f.key: f for f in promised(cert, theirs)}
    sent: dict[str, RenderedFigure | Exception] = {}

    def arrived(key: str) -> RenderedFigure:
        """The parent's figure ``key``; a failure to receive it is kept and raised again
        (the job fails, and the parent computes the PDF itself), never waited for twice."""
        if key not in sent:
            try:
                sent[key] = receive(f"figure:{key}")
            except Exception as exc:   # noqa: BLE001 - raised again below, outside WeasyPrint
                sent[key] = exc
        got = sent[key]
        if isinstance(got, Exception):
            raise got
        return got

    def as_promised(key: str) -> bool:
        got, want = arrived(key), waited[key]
        return (got.key, got.note, got.width_in) == (key, want.note, want.width_in) and (
            bool(got.png) == want.pending)

    mine = _pngs(own)

    def images(key: str) -> bytes | None:
        if key not in waited:
            return mine(key)
        # not as promised, or not received (WeasyPrint would only log the error): a blank
        # stands in, and the document is redone below, or the failure raised
        try:
            return arrived(key).png if as_promised(key) else _blank()
        except Exception:   # noqa: BLE001 - kept by arrived(), raised after the layout
            return _blank()

    planned = in_report_order([*own, *waited.values()])
    data = render_pdf(cert, figures=planned, images=images)
    if all(as_promised(k) for k in waited):   # raises what was not received
        return data
    # a figure the parent could not draw after all (malformed data): the document changes
    return render_pdf(cert, figures=in_report_order([*own, *(arrived(k) for k in waited)]))


def _blank() -> bytes:
    """A one-pixel white PNG."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (1, 1), "white").save(buf, format="PNG")
    return buf.getvalue()


def pdf_share(cert: Certificate) -> list[str]:
    """The figures the main process draws for the PDF while a worker pages it
    (:func:`pdf_document`'s ``theirs``): of those the worker has not drawn ahead
    (:func:`fjm_verify.report.figures.draw_ahead`: the comparison's and lambda_min(D)'s),
    all but the last third (rounded down: two of three, all of one or two). The worker
    draws the others, then parses and styles the document, which takes about as long as
    the main process's drawing of its part (its matplotlib cold in the first figure) before
    WeasyPrint asks for them.

    Parameters
    ----------
    cert
        The certificate.

    Returns
    -------
    list of str
        The figures' keys.
    """
    from .figures import promised

    ahead = set(ahead_keys())
    drawn = [f.key for f in promised(cert, [k for k in figure_keys() if k not in ahead])
             if f.pending]
    return drawn[:-(len(drawn) // 3) or None]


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
