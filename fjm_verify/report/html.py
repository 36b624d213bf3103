"""The certificate a design review reads: a :class:`~fjm_verify.results.Certificate` -> one
self-contained HTML file.

:func:`render_html` turns the certificate (the typed object, nothing else) into a view of
display strings (:mod:`.view`) and hands it to the jinja2 template
``templates/certificate.html.j2``, which only lays it out.

The file is self-contained: CSS inline, figures inline as SVG (:mod:`.figures`), no script,
no external reference of any kind, so it opens offline and prints as it looks. The PDF
(:mod:`.pdf`) is made from the same HTML.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .bundle import write_atomically
from .view import build_view

if TYPE_CHECKING:
    from ..results import Certificate, DesignSearch
    from . import ReportContext
    from .figures import RenderedFigure


# ---- rendering --------------------------------------------------------------------------------

def _environment() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("fjm_verify", "templates"),
        autoescape=jinja2.select_autoescape(("html", "j2")),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["sym"] = symbols
    return env


_SUB = re.compile(r"([A-Za-zα-ωεγλρτκ̄]+)_([A-Za-z0-9]+)")


def symbols(text: str) -> Any:
    """Escape ``text`` and typeset the subscripts of symbols: 'd̄_z' -> 'd̄<sub>z</sub>'."""
    from markupsafe import Markup, escape

    escaped = str(escape(text))
    return Markup(_SUB.sub(lambda m: f"{m.group(1)}<sub>{m.group(2)}</sub>", escaped))


def render_html(cert: Certificate, figures: Sequence[RenderedFigure] | None = None,
                raster: bool = False) -> str:
    """The certificate as one self-contained HTML document (or, ``raster``, the PDF's).

    Parameters
    ----------
    cert
        The certificate.
    figures
        Its figures when already drawn; drawn here when None.
    raster
        The PDF's HTML: figures as references to their PNGs (``<img src="fjm-figure:KEY">``,
        which only the PDF's URL fetcher resolves: :func:`fjm_verify.report.pdf.layout`)
        instead of inline SVG.

    Returns
    -------
    str
        HTML5 with inline CSS and inline SVG figures; no script, no external reference (with
        ``raster``, no reference but its figures').
    """
    view = build_view(cert, figures, raster)
    return str(_environment().get_template("certificate.html.j2").render(**view))


def render_design_search(search: DesignSearch) -> str:
    """The page of a design search that found no design: its statement, candidates, figure.

    Parameters
    ----------
    search
        The search (``DIR/design_search.json``).

    Returns
    -------
    str
        A self-contained HTML document (inline CSS and SVG, no script).
    """
    from .. import __version__
    from .figures import FigureDataError, design_pareto_svg
    from .view import EVIDENCE, design_search_view

    view = design_search_view(search)
    assert view is not None
    view["standalone"] = True
    try:
        figure, caption = design_pareto_svg(search)
    except FigureDataError:
        figure, caption = "", ""
    return str(_environment().get_template("design_search_page.html.j2").render(
        design_search=view, evidence_legend=EVIDENCE, version=__version__,
        source=search.source, figure=figure, caption=caption,
        outcome="PROVEN IMPOSSIBLE" if search.proven_impossible else "NO DESIGN FOUND",
        statement=search.impossible or ""))


def render(cert: Certificate, context: ReportContext) -> str:
    """The reporter interface (:mod:`fjm_verify.report`): :func:`render_html`.

    Parameters
    ----------
    cert
        The certificate.
    context
        ``figures``: the figures when already drawn (None: drawn here); nothing else is read.

    Returns
    -------
    str
        :func:`render_html` of ``cert``.
    """
    return render_html(cert, context.figures)


def write_html(cert: Certificate, path: Path, html: str | None = None) -> Path:
    """Write certificate.html atomically.

    Parameters
    ----------
    cert
        The certificate.
    path
        The file to write (its folder is created).
    html
        The document when already rendered by :func:`render_html` (the CLI renders once for
        both HTML and PDF); rendered from ``cert`` when None.

    Returns
    -------
    Path
        ``path``, as a :class:`~pathlib.Path`; written as UTF-8 to a temporary file beside it first,
        then renamed into place.

    Raises
    ------
    OutputError
        When the file cannot be written (exit code 3).
    """
    text = render_html(cert) if html is None else html
    return write_atomically(path, text.encode("utf-8"))
