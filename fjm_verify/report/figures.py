"""Figures of the HTML/PDF certificate: a :class:`~fjm_verify.results.Certificate` -> inline
SVG (matplotlib).

The figures draw only what the certificate carries: :attr:`Certificate.figures
<fjm_verify.results.Certificate.figures>` (docs/certificate.md, "figures") and the
reaching-time curve of the Lyapunov sections. Nothing is simulated or recomputed here; the
drawings themselves are :mod:`fjm_verify.report.plots` (series longer than its
``MAX_POINTS`` are thinned for drawing only); this module names, captions and renders them.

Output is deterministic: a fixed ``svg.hashsalt``, no date in the metadata (the metadata block
is dropped altogether), glyphs as paths (``svg.fonttype = 'path'``, so the drawing does not
depend on the fonts of the viewer), and every ``id`` prefixed with the figure's key so that
several SVGs can live in one HTML document without their clip paths and glyphs colliding.

matplotlib is used through its object-oriented API (``matplotlib.figure.Figure``), never
pyplot: no global backend, no global figure registry, rcParams only inside a
``matplotlib.rc_context``.
"""

from __future__ import annotations

import html
import io
import math
import re
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..results import (
        Certificate,
        ComparisonFigure,
        DesignSearch,
        Figures,
    )

from .plots import (  # noqa: F401 - WIDTH and FigureDataError: part of this module's API
    WIDTH,
    FigureDataError,
    _comparison,
    _curve_data,
    _design_pareto,
    _lambda_min_d,
    _legend_below,
    _lyapunov_v,
    _new_figure,
    _reaching_time,
    _violation,
    _worst_z,
)

_RC: dict[str, Any] = {
    "svg.hashsalt": "fjm-verify",
    "svg.fonttype": "path",
    "font.family": "DejaVu Sans",
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "legend.fontsize": 7.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "axes.grid": True,
    "grid.color": "#d0d0d0",
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.1,
    "axes.linewidth": 0.6,
    "mathtext.fontset": "dejavusans",
    "figure.dpi": 72.0,
}

@dataclass(frozen=True)
class RenderedFigure:
    """One figure of the report, drawn or skipped."""

    key: str
    """Stable identifier, e.g. 'comparison-link' (also the prefix of the SVG's ids)."""
    title: str
    """Short title, plain text (no markup)."""
    caption: str
    """What the figure shows and what to look at, as trusted HTML (a constant of this
    module, never certificate text); empty when skipped."""
    svg: str | None
    """The inline SVG element (no XML declaration), or None when not drawn ("" when drawn
    for the PDF only)."""
    note: str | None
    """Why the figure is not drawn ('not computed: ...'), or None when it is."""
    source: str
    """Which certificate field the figure draws, e.g. 'figures.worst_z'."""
    png: bytes | None = None
    """The same figure rasterised at :data:`PRINT_DPI`, a PNG file's bytes (the PDF's figure:
    paging inline SVG costs WeasyPrint seconds), or None when not drawn or not asked for."""
    width_in: float = 0.0
    """Printed width [in] of the figure."""
    pending: bool = False
    """A figure still to be drawn, whose PNG the PDF fetches when WeasyPrint asks for it
    (:func:`promised`); ``png`` is None meanwhile."""


# ---- SVG output ---------------------------------------------------------------------------

_ID = re.compile(r'\bid="([^"]+)"')
_URL = re.compile(r"url\(#([^)]+)\)")
_HREF = re.compile(r'href="#([^"]+)"')


#: Resolution of the PDF's figures [dots per inch]: print quality for line plots.
PRINT_DPI = 150


def _to_png(fig: Any) -> bytes:
    """The figure as a PNG at :data:`PRINT_DPI`, RGB without an alpha channel (no
    metadata: deterministic). The figure's layout is fixed first (:func:`_fix_layout`), so
    that its pixels do not depend on whether an SVG was written before: the PDF is the same
    whichever process draws it.

    The figures are opaque, so the alpha channel matplotlib renders carries nothing; a PNG
    with one costs WeasyPrint a second decode and encode per figure (it stores the alpha as
    a separate mask). The pixels are Agg's, as ``savefig(format="png")`` would write them.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    _fix_layout(fig)
    canvas = FigureCanvasAgg(fig)
    dpi = fig.dpi
    fig.dpi = PRINT_DPI
    try:
        rgba, size = canvas.print_to_buffer()
    finally:
        fig.dpi = dpi
    buf = io.BytesIO()
    Image.frombuffer("RGBA", size, rgba, "raw", "RGBA", 0, 1).convert("RGB").save(
        buf, format="PNG")
    return buf.getvalue()


def _fix_layout(fig: Any) -> None:
    """Run the figure's layout engine once, at :data:`PRINT_DPI` (as a PNG's own savefig
    would), and keep the axes where it put them: later drawings (PNG, SVG, in any order)
    then share one layout instead of each computing its own, which costs a text-extent pass
    of every label (about a third of a figure's drawing time). Idempotent."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    engine = fig.get_layout_engine()
    if engine is None or isinstance(engine, PlaceHolderLayoutEngine):   # fixed already
        return
    dpi = fig.dpi
    fig.dpi = PRINT_DPI
    try:
        engine.execute(fig)
    finally:
        fig.dpi = dpi
    fig.set_layout_engine("none")


def _to_svg(fig: Any, key: str) -> str:
    """The figure as an inline SVG element, ids prefixed with ``key`` (its layout fixed
    first, :func:`_fix_layout`)."""
    _fix_layout(fig)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    text = re.sub(r"\s*<metadata>.*?</metadata>", "", text, count=1, flags=re.S)
    # matplotlib repeats every label in a comment; labels come from the certificate, and a
    # comment is no place for them inside an HTML document.
    text = re.sub(r"\s*<!--.*?-->", "", text, flags=re.S)
    prefix = f"fig-{key}-"
    text = _ID.sub(lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = _URL.sub(lambda m: f"url(#{prefix}{m.group(1)})", text)
    text = _HREF.sub(lambda m: f'href="#{prefix}{m.group(1)}"', text)
    # The intrinsic size stays (it is the print size); CSS scales it down on small screens.
    text = text.replace("<svg ", '<svg role="img" ', 1)
    return text.strip() + "\n"



# ---- assembly -----------------------------------------------------------------------------

@dataclass(frozen=True)
class _Spec:
    key: str
    source: str
    title: str
    caption: str
    absent: str
    draw: Callable[[Any, str], Any]
    """Draws the part of ``Certificate.figures`` named by ``source`` (or, when not
    ``from_figures``, the certificate)."""
    from_figures: bool = True


def _specs() -> list[_Spec]:
    def comp(keys: Sequence[str]) -> Callable[[ComparisonFigure, str], str]:
        return lambda data, key: _comparison(data, keys, key)

    absent_sim = ("not computed: no data in the certificate (the closed-loop simulation has "
                  "not run, or did not record it)")
    return [
        _Spec("comparison-link", "figures.comparison",
              "Link angle errors and velocities (paper's Figs 2 and 5)",
              "Left: feedback linearisation on the nominal model; right: the robust "
              "controller, same scenario and the same vertical scale per row. Look at how "
              "far from zero the errors settle (steady-state error) and how long the "
              "transient lasts (settling time).",
              absent_sim, comp(("q_err", "dq"))),
        _Spec("comparison-motor", "figures.comparison",
              "Motor angle errors and velocities (paper's Figs 3 and 6)",
              "The motor side of the same runs. The motor angle must follow the link "
              "through the spring; oscillation here that is absent on the link side is the "
              "joint resonance being excited.",
              absent_sim, comp(("theta_err", "dtheta"))),
        _Spec("comparison-torque", "figures.comparison",
              "Input torques (paper's Figs 4 and 7)",
              "Motor torques of the same runs. Look at the peak torque against the "
              "actuator's rating and at chattering (rapid sign changes): a thin boundary "
              "layer (small ε) trades a smaller bound for a harsher input.",
              absent_sim, comp(("u",))),
        _Spec("worst-z", "figures.worst_z",
              "Error norm ‖z(t)‖ of the worst scenarios against the guarantee",
              "Each curve is one of the worst scenarios the search found. The guarantee "
              "(57), (59) says every curve stays below the dashed line d̄<sub>z</sub> after "
              "T<sub>z</sub>; a curve above it after T<sub>z</sub> breaks the certificate. "
              "The gap between the curves and the dashed line is the conservatism of the "
              "bound. Logarithmic scale.",
              absent_sim, _worst_z),
        _Spec("lyapunov-v", "figures.V",
              "Lyapunov function V(t) along the worst scenarios",
              "V must decrease whenever it lies above V<sub>∞</sub> = "
              "ε̄γ<sub>2</sub>/γ<sub>3</sub> (dashed), by (55); a curve that rises while "
              "above the line contradicts the proof's inequality and is a monitor finding. "
              "Logarithmic scale.",
              absent_sim, _lyapunov_v),
        _Spec("violation", "figures.violation",
              "Distribution of the violation measure over all simulated scenarios",
              "One count per scenario, coloured by how the scenario was generated. Every "
              "scenario must lie left of the limit; mass close to it means the guarantee is "
              "nearly reached, mass far left means the bound is conservative for the "
              "scenarios tried. A diverged scenario has no value and is counted in the "
              "title.",
              "not computed: no data in the certificate (the worst-case search has not run)",
              _violation),
        _Spec("lambda-min-d", "figures.lambda_min_D",
              "Smallest eigenvalue of the inertia matrix D(q, σ) over the configuration set",
              "Assumption 4 needs D(q, σ) ≥ αI with α > 0 everywhere. The dashed line is the "
              "α the certificate uses: the band (or every sample) must lie on or above it, "
              "and the band's lowest point is where α was found. α comes from sampling and "
              "local optimisation: an estimate, not a proof.",
              "not computed: no data in the certificate (the constants stage did not record "
              "the sampled eigenvalues)", _lambda_min_d),
        _Spec("design-pareto", "design_search",
              "Design search: the guaranteed ball against torque and boundary layer",
              "Left: every candidate the quick worst-case search simulated, its ultimate "
              "bound d̄<sub>z</sub> against the largest torque it needed (a sampled lower "
              "estimate); the line joins the Pareto front, the star is the chosen design, "
              "dashed lines are u<sub>max</sub> and the target radius. Right: d̄<sub>z</sub> "
              "of every candidate against its ε̄ (56): the bound grows as the square root "
              "of ε̄, and thin layers ask for large torques.",
              "not computed: the design search simulated no candidate", _design_pareto,
              from_figures=False),
        _Spec("reaching-time", "lyapunov.curve / synthesis.curve",
              "Guaranteed time to reach the ball ‖z‖ ≤ d",
              "From the Lyapunov constants alone (no simulation): the time after which "
              "‖z(t)‖ ≤ d is guaranteed for every start with ‖z(0)‖ ≤ r<sub>0</sub>, "
              "against the target radius d, by (58) corrected and by the comparison lemma. "
              "It is infinite at d̄<sub>z</sub> and falls to 0 once the ball contains the "
              "guaranteed bound of the initial set.",
              "not computed: no design has a finite ultimate bound, so there is no reaching "
              "time", lambda cert, key: _reaching_time(cert, key), from_figures=False),
    ]


def design_pareto_svg(search: DesignSearch) -> tuple[str, str]:
    """The design-search figure alone (the page of a search that found no design).

    Parameters
    ----------
    search
        The design search.

    Returns
    -------
    tuple
        (the inline SVG, its caption as trusted HTML).

    Raises
    ------
    FigureDataError
        When no candidate has a finite d_z (nothing to draw).
    """
    import matplotlib

    spec = next(s for s in _specs() if s.key == "design-pareto")
    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        return _to_svg(_design_pareto(search, spec.key), spec.key), spec.caption


def _trivial_curve(cert: Certificate) -> str | None:
    """A note when the reaching-time curve is identically zero (nothing to draw)."""
    found = _curve_data(cert)
    if found is None:
        return None
    name, _, curve = found
    values = [*curve.T_58, *curve.T_comparison, *curve.T_joint]
    if values and all(v == 0 for v in values):
        r0_text = f" (r0 = {curve.r0:.4g})" if math.isfinite(curve.r0) else ""
        design = {"lyapunov": "specified", "synthesis": "synthesised"}.get(name, name)
        return (f"not drawn: the reaching time of the {design} design is 0 for every target "
                f"radius computed: the initial set{r0_text} already lies inside every ball "
                "considered")
    return None


def _figure_data(figures: Figures | None, source: str) -> Any:
    """The part of ``figures`` a figure draws ('figures.worst_z' -> figures.worst_z)."""
    return getattr(figures, source.split(".", 1)[1]) if figures is not None else None


def warm_up() -> None:
    """Draw a small figure with the report's style, a legend and mathtext, as PNG and SVG,
    and discard it: it loads the fonts and builds the mathtext parser, which the first
    figure of a process otherwise pays for (:func:`fjm_verify.report.pdf.warm_up`)."""
    import matplotlib

    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        fig, axes = _new_figure(1.5)
        ax = axes[0, 0]
        ax.plot([0.0, 1.0], [0.0, 1.0], label="$\\bar d_z$ $\\|z(t)\\|$ $\\dot q$")
        ax.set_ylabel("$\\lambda_{min}(D)$ [kg m$^2$]")
        ax.set_xlabel("t [s]")
        _legend_below(fig, ax)
        _to_png(fig)
        _to_svg(fig, "warm-up")


def figure_keys() -> list[str]:
    """The key of every figure a certificate may have, in report order."""
    return [s.key for s in _specs()]


def ahead_keys() -> list[str]:
    """The keys of the figures the run's worker draws ahead (:data:`AHEAD`)."""
    return [s.key for s in _specs() if s.source in AHEAD]


def render_figures(cert: Certificate, png: bool = False, svg: bool = True,
                   keys: Collection[str] | None = None,
                   on_png: Callable[[RenderedFigure], None] | None = None
                   ) -> list[RenderedFigure]:
    """Draw every figure whose data the certificate carries.

    Parameters
    ----------
    cert
        The certificate.
    png
        Also rasterise each figure (``RenderedFigure.png``, for the PDF).
    svg
        Write each figure as SVG (False: ``RenderedFigure.svg`` is empty; the PDF alone).
    keys
        Only the figures with these keys (:func:`figure_keys`); None: all. Two processes
        may draw disjoint parts, merged by :func:`in_report_order`: a figure is the same
        whichever process draws it.
    on_png
        Called with each figure as the PDF needs it (its PNG, no SVG; or its note when it
        cannot be drawn) as soon as it exists, before its SVG is written: the run's worker
        pages the PDF meanwhile (:func:`fjm_verify.report.pdf.pdf_document`).

    Returns
    -------
    list of RenderedFigure
        In report order; a figure without data, or whose data cannot be drawn (series of
        different lengths), is returned with ``svg=None`` and a ``note`` saying why (the
        report shows the note instead).
    """
    try:
        import matplotlib
    except ImportError:
        out = [RenderedFigure(s.key, s.title, "", None,
                              "not drawn: matplotlib is not installed", s.source)
               for s in _specs() if keys is None or s.key in keys]
        if on_png is not None:
            for f in out:
                on_png(f)
        return out
    parts: list[RenderedFigure | Callable[[], RenderedFigure]] = []
    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        for s, arg, skipped in _planned(cert, keys):
            if skipped is not None:
                parts.append(skipped)
                if on_png is not None:
                    on_png(skipped)
                continue
            ahead = _AHEAD.get((s.key, arg.model_dump_json())) if (
                _AHEAD and png and not svg and s.from_figures) else None
            if ahead is not None:
                parts.append(ahead)
                if on_png is not None:
                    on_png(ahead)
            elif on_png is not None:    # every PNG first; the SVGs once all are sent
                parts.append(_drawn_in_two(s, arg, png, svg, on_png))
            else:
                parts.append(_drawn(s, arg, png, svg))
        return [f if isinstance(f, RenderedFigure) else f() for f in parts]


def promised(cert: Certificate, keys: Collection[str]) -> list[RenderedFigure]:
    """The figures of ``keys`` that :func:`render_figures` would draw, not drawn yet
    (``pending``: what the PDF's HTML needs of them, their title, caption and width; the PNG
    comes later), and those it would skip, with their notes.

    Parameters
    ----------
    cert
        The certificate.
    keys
        The figures' keys (:func:`figure_keys`).

    Returns
    -------
    list of RenderedFigure
        In report order. A drawing that fails on malformed data (a note only the drawing
        finds) is not foreseen: the PDF then checks what arrives against what was promised.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return render_figures(cert, keys=keys)
    return [skipped or RenderedFigure(s.key, s.title, s.caption, "", None, s.source,
                                      None, WIDTH, pending=True)
            for s, _arg, skipped in _planned(cert, keys)]


def _planned(cert: Certificate, keys: Collection[str] | None
             ) -> Iterator[tuple[_Spec, Any, RenderedFigure | None]]:
    """Each figure of ``keys`` (None: all) in report order, with the data it draws, or the
    figure it is without data (a note saying why)."""
    for s in _specs():
        if keys is not None and s.key not in keys:
            continue
        if s.from_figures:
            arg = _figure_data(cert.figures, s.source)
            if arg is None:
                yield s, None, RenderedFigure(s.key, s.title, "", None, s.absent, s.source)
                continue
        elif s.source == "design_search":
            if cert.design_search is None:   # not a design's certificate: no figure
                continue
            arg = cert.design_search
        else:
            trivial = _trivial_curve(cert)
            if _curve_data(cert) is None or trivial is not None:
                yield s, None, RenderedFigure(s.key, s.title, "", None, trivial or s.absent,
                                              s.source)
                continue
            arg = cert
        yield s, arg, None


def _drawn(s: _Spec, arg: Any, png: bool, svg: bool) -> RenderedFigure:
    """Figure ``s`` drawn from its data ``arg``: SVG, PNG or both from one drawing (or a
    note when the data cannot be drawn)."""
    return _drawn_in_two(s, arg, png, svg, None)()


def _drawn_in_two(s: _Spec, arg: Any, png: bool, svg: bool,
                  on_png: Callable[[RenderedFigure], None] | None
                  ) -> Callable[[], RenderedFigure]:
    """:func:`_drawn` in two steps: the drawing and its PNG now (then ``on_png``, see
    :func:`render_figures`), and a function that writes the SVG and returns the figure."""
    try:
        fig = s.draw(arg, s.key)
    except FigureDataError as exc:
        noted = RenderedFigure(s.key, s.title, "", None, f"not drawn: malformed data: {exc}",
                               s.source)
        if on_png is not None:
            on_png(noted)
        return lambda: noted
    raster = _to_png(fig) if png else None
    width = float(fig.get_size_inches()[0])
    if on_png is not None:
        on_png(RenderedFigure(s.key, s.title, s.caption, "", None, s.source, raster, width))

    def finish() -> RenderedFigure:
        text = _to_svg(fig, s.key) if svg else ""
        label = html.escape(re.sub(r"<[^>]+>", "", s.title), quote=True)
        text = text.replace('<svg role="img" ', f'<svg role="img" aria-label="{label}" ', 1)
        return RenderedFigure(s.key, s.title, s.caption, text, None, s.source, raster, width)

    return finish


#: PNG figures drawn in this process before their certificate existed (:func:`draw_ahead`),
#: by (key, their data as JSON); :func:`render_figures` takes one where the certificate
#: holds the same data, and draws it otherwise.
_AHEAD: dict[tuple[str, str], RenderedFigure] = {}

#: The figures the run's worker draws ahead (:func:`draw_ahead`), whose data exist before
#: the search ends: the comparison's (computed by the worker's own comparison job) and
#: lambda_min(D)'s (from the constants).
AHEAD = ("figures.comparison", "figures.lambda_min_D")


def draw_ahead(source: str, data: Mapping[str, Any]) -> None:
    """Draw the PNGs of the figures of ``source`` (one of :data:`AHEAD`) from their data now,
    and keep them for this process's :func:`render_figures` (the PDF's): the run's worker
    does it right after its comparison job, in time it would otherwise wait for the search.
    A figure is a function of its data, so the PDF does not change.

    Parameters
    ----------
    source
        The certificate field, e.g. 'figures.comparison'.
    data
        Its value as the pipeline puts it into the certificate (validated here by the
        certificate's model of that field).
    """
    try:
        import matplotlib
    except ImportError:
        return
    from ..results.figures import ComparisonFigure, LambdaMinD

    if source not in AHEAD:
        raise ValueError(f"draw_ahead: {source!r} is not one of {AHEAD}")
    value = (ComparisonFigure.model_validate(data) if source == "figures.comparison" else
             LambdaMinD.model_validate(data))
    key = value.model_dump_json()
    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        for s in _specs():
            if s.source == source:
                _AHEAD[(s.key, key)] = _drawn(s, value, png=True, svg=False)


def in_report_order(figures: Iterable[RenderedFigure]) -> list[RenderedFigure]:
    """Figures drawn in parts (``render_figures(keys=...)``), merged in report order.

    Parameters
    ----------
    figures
        The parts' figures, each key at most once.

    Returns
    -------
    list of RenderedFigure
        As one :func:`render_figures` call for all the keys would list them.
    """
    rank = {key: i for i, key in enumerate(figure_keys())}
    return sorted(figures, key=lambda f: rank[f.key])
