"""The certificate as PDF: the HTML of :mod:`.html`, paged by WeasyPrint.

The page layout lives in the template's CSS (``@page`` header and footer with the spec name,
the verdict and the page number; ``break-inside: avoid`` on figures, tables and check rows);
this module only runs the engine. WeasyPrint is given a URL fetcher that refuses every
request, so rendering never touches the network or the file system even if a certificate
string looked like a URL: the HTML is self-contained by construction, and this makes it so by
force.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .html import _write, render_html


def _refuse(url: str, *args: Any, **kwargs: Any) -> Any:
    raise ValueError(f"the certificate must be self-contained; refused to fetch {url!r}")


def render_pdf(cert: Mapping[str, Any], html: str | None = None,
               progress: Callable[[str], None] | None = None) -> bytes:
    """The certificate as a PDF document.

    Parameters
    ----------
    cert
        A certificate.json document (the parsed JSON).
    html
        Its HTML, when already rendered by :func:`~fjm_verify.report.html.render_html`
        (saves drawing the figures twice); rendered from ``cert`` when None.
    progress
        Called with one line before each long step (the CLI's stderr reporter).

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
    try:
        import weasyprint
    except (ImportError, OSError) as exc:  # OSError: its native libraries (pango) missing
        raise OutputError(f"PDF output needs WeasyPrint and its system libraries (pip install "
                          f"weasyprint; https://doc.courtbouillon.org/weasyprint): {exc}"
                          ) from None
    if html is None:
        say("report: rendering the HTML certificate")
        html = render_html(cert)
    say("report: paging the certificate to PDF (WeasyPrint)")
    document = weasyprint.HTML(string=html, url_fetcher=_refuse, media_type="print")
    data = document.write_pdf(pdf_identifier=b"fjm-verify-certificate", uncompressed_pdf=False)
    if not isinstance(data, bytes):
        raise OutputError("WeasyPrint returned no PDF")
    return data


def write_pdf(cert: Mapping[str, Any], path: Path, html: str | None = None,
              progress: Callable[[str], None] | None = None) -> Path:
    """Write certificate.pdf atomically (see :func:`render_pdf`).

    Raises
    ------
    OutputError
        When WeasyPrint is missing or the file cannot be written.
    """
    return _write(path, render_pdf(cert, html=html, progress=progress))
