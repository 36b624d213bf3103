"""Figures of the HTML/PDF certificate: certificate data -> inline SVG (matplotlib).

The figures draw only what the certificate carries: the ``figures`` section the pipeline fills
(docs/certificate.md, "figures") and the reaching-time curve of the Lyapunov sections. Nothing
is simulated or recomputed here; series longer than :data:`MAX_POINTS` are thinned for
drawing only.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Longest series drawn; longer ones are thinned by a constant stride (drawing only).
MAX_POINTS = 1500

#: Most cases drawn in one ||z|| or V panel (the largest-peak ones are kept).
MAX_CASES = 12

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

#: Full text width of an A4 page with 18 mm margins, in inches (the HTML scales it down).
WIDTH = 6.7

_JOINT_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
                  "#8c564b", "#e377c2")


class FigureDataError(ValueError):
    """The figure data in a certificate is malformed (the figure is skipped with a note)."""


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
    """The inline SVG element (no XML declaration), or None when not drawn."""
    note: str | None
    """Why the figure is not drawn ('not computed: ...'), or None when it is."""
    source: str
    """Which certificate field the figure draws, e.g. 'figures.worst_z'."""


# ---- data access --------------------------------------------------------------------------

def _series(data: Mapping[str, Any], key: str, where: str) -> NDArray[np.float64]:
    """A 1-D float array from ``data[key]`` (None entries become NaN)."""
    if key not in data or data[key] is None:
        raise FigureDataError(f"{where}.{key} is missing")
    try:
        arr = np.array([np.nan if v is None else v for v in data[key]], dtype=float)
    except (TypeError, ValueError):
        raise FigureDataError(f"{where}.{key}: expected a list of numbers") from None
    if arr.ndim != 1 or arr.size == 0:
        raise FigureDataError(f"{where}.{key}: expected a non-empty list of numbers")
    return arr


def _per_joint(data: Mapping[str, Any], key: str, where: str, length: int
               ) -> NDArray[np.float64]:
    """A (joints, length) array from ``data[key]``, a list with one series per joint."""
    raw = data.get(key)
    if raw is None:
        raise FigureDataError(f"{where}.{key} is missing")
    try:
        arr = np.array([[np.nan if v is None else v for v in row] for row in raw], dtype=float)
    except (TypeError, ValueError):
        raise FigureDataError(f"{where}.{key}: expected one list of numbers per joint") from None
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise FigureDataError(f"{where}.{key}: expected one list of numbers per joint")
    if arr.shape[1] != length:
        raise FigureDataError(f"{where}.{key}: {arr.shape[1]} values per joint for "
                              f"{length} times")
    return arr


def _number(data: Mapping[str, Any], key: str) -> float | None:
    v = data.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _stride(length: int) -> int:
    return max(1, math.ceil(length / MAX_POINTS))


def _thin(t: NDArray[np.float64], *ys: NDArray[np.float64]
          ) -> tuple[NDArray[np.float64], ...]:
    """Every k-th point (the last one kept) so that at most MAX_POINTS remain."""
    k = _stride(t.size)
    if k == 1:
        return (t, *ys)
    idx = np.unique(np.r_[np.arange(0, t.size, k), t.size - 1])
    return (t[idx], *(y[..., idx] for y in ys))


# ---- SVG output ---------------------------------------------------------------------------

_ID = re.compile(r'\bid="([^"]+)"')
_URL = re.compile(r"url\(#([^)]+)\)")
_HREF = re.compile(r'href="#([^"]+)"')


def _to_svg(fig: Any, key: str) -> str:
    """The figure as an inline SVG element, ids prefixed with ``key``."""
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


def _legend_below(fig: Any, ax: Any) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", frameon=False,
                   ncols=min(3, len(labels)))


def _new_figure(height: float, cols: int = 1, rows: int = 1, sharey: Any = False
                ) -> tuple[Any, Any]:
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    fig = Figure(figsize=(WIDTH, height),
                 layout=ConstrainedLayoutEngine(w_pad=0.06, h_pad=0.06))
    axes = fig.subplots(rows, cols, squeeze=False, sharey=sharey)
    return fig, axes


# ---- the figures --------------------------------------------------------------------------

#: Quantities of figures.comparison: key -> (axis label, default unit, paper figures).
_COMPARISON = {
    "q_err": ("link angle error $q - q_d$", "rad"),
    "dq": ("link velocity $\\dot q$", "rad/s"),
    "theta_err": ("motor angle error $\\theta - \\theta_d$", "rad"),
    "dtheta": ("motor velocity $\\dot\\theta$", "rad/s"),
    "u": ("input torque $u$", "N m"),
}


def _unit(data: Mapping[str, Any], key: str) -> str:
    units = data.get("units")
    if isinstance(units, Mapping) and isinstance(units.get(key), str):
        return str(units[key])
    return _COMPARISON[key][1]


def _controllers(data: Mapping[str, Any]) -> list[tuple[str, str, Mapping[str, Any]]]:
    """(key, label, data) of the baseline then the robust controller, those present."""
    out = []
    defaults = {"baseline": "feedback linearisation (nominal model)",
                "robust": "robust control (23), (36)"}
    for name in ("baseline", "robust"):
        d = data.get(name)
        if isinstance(d, Mapping):
            out.append((name, str(d.get("label") or defaults[name]), d))
    if not any(name == "robust" for name, _, _ in out):
        raise FigureDataError("figures.comparison.robust is missing")
    return out


def _comparison(data: Mapping[str, Any], keys: Sequence[str], key: str) -> str:
    from matplotlib.ticker import MaxNLocator

    t = _series(data, "t", "figures.comparison")
    ctrls = _controllers(data)
    rows = len(keys)
    fig, axes = _new_figure(1.9 * rows + 0.5, cols=len(ctrls), rows=rows, sharey="row")
    for col, (name, label, d) in enumerate(ctrls):
        for row, q in enumerate(keys):
            ax = axes[row][col]
            y = _per_joint(d, q, f"figures.comparison.{name}", t.size)
            tt, yy = _thin(t, y)
            for j in range(yy.shape[0]):
                ax.plot(tt, yy[j], color=_JOINT_COLOURS[j % len(_JOINT_COLOURS)],
                        label=f"joint {j + 1}")
            ax.axhline(0.0, color="black", linewidth=0.5)
            if row == 0:
                ax.set_title(label)
            if col == 0:
                ax.set_ylabel(f"{_COMPARISON[q][0]} [{_unit(data, q)}]")
            if row == rows - 1:
                ax.set_xlabel("time t [s]")
            ax.set_xlim(float(tt[0]), float(tt[-1]))
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    handles, labels = axes[0][-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6),
               frameon=False)
    return _to_svg(fig, key)


def _cases(data: Mapping[str, Any], field: str, where: str, t: NDArray[np.float64]
           ) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    raw = data.get("cases")
    if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
        raise FigureDataError(f"{where}.cases: expected a non-empty list of cases")
    out = []
    for i, case in enumerate(raw):
        if not isinstance(case, Mapping):
            raise FigureDataError(f"{where}.cases[{i}]: expected an object")
        tc = _series(case, "t", f"{where}.cases[{i}]") if case.get("t") is not None else t
        y = _series(case, field, f"{where}.cases[{i}]")
        if y.size != tc.size:
            raise FigureDataError(f"{where}.cases[{i}].{field}: {y.size} values for "
                                  f"{tc.size} times")
        out.append((str(case.get("label") or f"case {i + 1}"), tc, y))
    if len(out) > MAX_CASES:  # keep the cases with the largest peaks
        order = np.argsort([-np.nanmax(y) for _, _, y in out], kind="stable")[:MAX_CASES]
        out = [out[k] for k in sorted(order)]
    return out


def _case_colour(i: int) -> str:
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a")
    return palette[i % len(palette)]


def _worst_z(data: Mapping[str, Any], key: str) -> str:
    where = "figures.worst_z"
    t = _series(data, "t", where) if data.get("t") is not None else np.zeros(0)
    cases = _cases(data, "z_norm", where, t)
    d_z, r_z, t_z = _number(data, "d_z"), _number(data, "R_z"), _number(data, "T_z")
    fig, axes = _new_figure(3.3)
    ax = axes[0][0]
    peak = max(float(np.nanmax(y)) for _, _, y in cases)
    floor = max(peak, d_z or 0.0) * 1e-6
    for i, (label, tc, y) in enumerate(cases):
        tt, yy = _thin(tc, y)
        ax.plot(tt, np.maximum(yy, floor), color=_case_colour(i), label=label)
    if d_z is not None:
        ax.axhline(d_z, color="black", linestyle="--", linewidth=1.2,
                   label=f"$\\bar d_z$ = {d_z:.4g} (guaranteed ultimate bound)")
    if r_z is not None:
        ax.axhline(r_z, color="#555555", linestyle=":", linewidth=1.2,
                   label=f"$R_z$ = {r_z:.4g}")
    if t_z is not None and t_z > 0:
        ax.axvline(t_z, color="#555555", linestyle="-.", linewidth=0.9,
                   label=f"$T_z$ = {t_z:.4g} s")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("$\\|z(t)\\|$ [rad, rad/s mixed]")
    _legend_below(fig, ax)
    return _to_svg(fig, key)


def _lyapunov_v(data: Mapping[str, Any], key: str) -> str:
    where = "figures.V"
    t = _series(data, "t", where) if data.get("t") is not None else np.zeros(0)
    cases = _cases(data, "V", where, t)
    v_inf = _number(data, "V_inf")
    fig, axes = _new_figure(3.0)
    ax = axes[0][0]
    peak = max(float(np.nanmax(y)) for _, _, y in cases)
    floor = max(peak, v_inf or 0.0) * 1e-8
    for i, (label, tc, y) in enumerate(cases):
        tt, yy = _thin(tc, y)
        ax.plot(tt, np.maximum(yy, floor), color=_case_colour(i), label=label)
    if v_inf is not None:
        ax.axhline(v_inf, color="black", linestyle="--", linewidth=1.2,
                   label=f"$V_\\infty = \\bar\\varepsilon\\gamma_2/\\gamma_3$ = {v_inf:.4g}")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("$V(t) = z_1^T P_1 z_1 + z_2^T P_2 z_2$ [-]")
    _legend_below(fig, ax)
    return _to_svg(fig, key)


def _violation(data: Mapping[str, Any], key: str) -> str:
    where = "figures.violation"
    values = _series(data, "values", where)
    ok = np.isfinite(values)
    finite = values[ok]
    if finite.size == 0:
        raise FigureDataError(f"{where}.values: no finite value (every scenario diverged?)")
    limit = _number(data, "limit")
    methods = data.get("methods")
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    lo, top = min(float(finite.min()), 0.0), float(finite.max())
    # The limit is drawn when it is within reach of the data; when every value is far below
    # it (a conservative bound) the axis shows the data and says where the limit is.
    limit_on_axis = limit is not None and top >= 0.2 * limit
    hi = max(top, limit) * 1.05 if limit_on_axis and limit is not None else top * 1.05
    bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 41)
    if isinstance(methods, Sequence) and not isinstance(methods, str) \
            and len(methods) == values.size:
        labels = np.array([str(m) for m in methods])
        groups = sorted(set(labels[ok].tolist()))
        stacks = [values[(labels == g) & ok] for g in groups]
        ax.hist(stacks, bins=bins, stacked=True,
                label=[f"{g} ({v.size})" for g, v in zip(groups, stacks, strict=True)],
                color=[_case_colour(i) for i in range(len(groups))])
    else:
        ax.hist(finite, bins=bins, color=_case_colour(0), label=f"{finite.size} scenarios")
    if limit is not None and limit_on_axis:
        ax.axvline(limit, color="#b00020", linestyle="--", linewidth=1.4,
                   label=f"limit {limit:.4g} (guarantee broken beyond)")
    titles = []
    if limit is not None and not limit_on_axis:
        titles.append(f"the limit {limit:.4g} is off the axis: {limit / top:.3g} times the "
                      f"largest value {top:.3g}")
    dropped = int(values.size - finite.size)
    if dropped:
        titles.append(f"{dropped} scenario(s) diverged (no finite value): not drawn, each one "
                      "is a violation")
    if titles:
        ax.set_title("\n".join(titles), color="#b00020" if dropped else "black")
    ax.set_xlabel(str(data.get("label") or "violation measure") + " [-]")
    ax.set_ylabel("scenarios [count]")
    _legend_below(fig, ax)
    return _to_svg(fig, key)


def _lambda_min_d(data: Mapping[str, Any], key: str) -> str:
    where = "figures.lambda_min_D"
    alpha = _number(data, "alpha")
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    unit = str(data.get("unit") or "rad")
    if data.get("q") is not None:
        q = _series(data, "q", where)
        lo = _series(data, "min", where)
        hi = _series(data, "max", where) if data.get("max") is not None else lo
        if lo.size != q.size or hi.size != q.size:
            raise FigureDataError(f"{where}: q, min and max must have the same length")
        q, lo, hi = _thin(q, lo, hi)
        ax.fill_between(q, lo, hi, color="#9ecae1", alpha=0.8,
                        label="range over the other coordinates and the parameter box")
        ax.plot(q, lo, color="#08519c", label="$\\min\\,\\lambda_{min}(D)$")
        ax.set_xlabel(f"{data.get('axis') or 'q'} [{unit}]")
        ax.set_xlim(float(q[0]), float(q[-1]))
    elif data.get("samples") is not None:
        s = _series(data, "samples", where)
        s = s[np.isfinite(s)]
        ax.hist(s, bins=40, color="#9ecae1", edgecolor="#08519c", linewidth=0.4,
                label=f"{s.size} sampled configurations and parameters")
        ax.set_xlabel("$\\lambda_{min}(D(q, \\sigma))$ [kg m$^2$]")
        ax.set_ylabel("samples [count]")
    else:
        raise FigureDataError(f"{where}: needs either q/min/max or samples")
    if alpha is not None:
        if data.get("q") is not None:
            ax.axhline(alpha, color="#b00020", linestyle="--", linewidth=1.2,
                       label=f"$\\alpha$ = {alpha:.4g} (Assumption 4)")
        else:
            ax.axvline(alpha, color="#b00020", linestyle="--", linewidth=1.2,
                       label=f"$\\alpha$ = {alpha:.4g} (Assumption 4)")
    if data.get("q") is not None:
        ax.set_ylabel("$\\lambda_{min}(D)$ [kg m$^2$]")
    _legend_below(fig, ax)
    return _to_svg(fig, key)


def _curve_data(cert: Mapping[str, Any]) -> tuple[str, Mapping[str, Any]] | None:
    """The reaching-time curve to draw: the first design whose curve is non-trivial."""
    for name in ("lyapunov", "synthesis"):
        sec = cert.get(name)
        curve = sec.get("curve") if isinstance(sec, Mapping) else None
        if isinstance(curve, Mapping) and curve.get("d"):
            return name, curve
    return None


def _reaching_time(cert: Mapping[str, Any], key: str) -> str:
    found = _curve_data(cert)
    if found is None:
        raise FigureDataError("no design has a reaching-time curve")
    name, curve = found
    where = f"{name}.curve"
    d = _series(curve, "d", where)
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    styles = (("T_58", "(58) corrected", "-"), ("T_comparison", "comparison lemma", "--"),
              ("T_joint", "joint certificate", ":"))
    drawn = 0
    for field, label, ls in styles:
        if curve.get(field):
            y = _series(curve, field, where)
            if y.size == d.size:
                ax.plot(d, y, linestyle=ls, label=label)
                drawn += 1
    if not drawn:
        raise FigureDataError(f"{where}: no reaching-time series")
    sec = cert[name]
    d_z = _number(sec, "d_z")
    if d_z is not None:
        ax.axvline(d_z, color="black", linestyle="--", linewidth=1.0,
                   label=f"$\\bar d_z$ = {d_z:.4g}")
        if float(np.nanmin(d)) < d_z:
            ax.axvspan(float(np.nanmin(d)), d_z, color="#bbbbbb", alpha=0.3, linewidth=0,
                       label="$d \\leq \\bar d_z$: no guarantee from (58), T = ∞")
    ax.set_xlabel("target radius d of the ball $\\|z\\| \\leq d$ [-]")
    ax.set_ylabel("guaranteed reaching time T(d) [s]")
    _legend_below(fig, ax)
    return _to_svg(fig, key)


# ---- assembly -----------------------------------------------------------------------------

@dataclass(frozen=True)
class _Spec:
    key: str
    source: str
    title: str
    caption: str
    absent: str
    draw: Callable[[Mapping[str, Any], str], str]
    from_figures: bool = True


def _specs() -> list[_Spec]:
    def comp(keys: Sequence[str]) -> Callable[[Mapping[str, Any], str], str]:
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


def _trivial_curve(cert: Mapping[str, Any]) -> str | None:
    """A note when the reaching-time curve is identically zero (nothing to draw)."""
    found = _curve_data(cert)
    if found is None:
        return None
    name, curve = found
    values = [v for f in ("T_58", "T_comparison", "T_joint") for v in curve.get(f) or []]
    if values and all(isinstance(v, int | float) and v == 0 for v in values):
        r0 = _number(curve, "r0")
        r0_text = f" (r0 = {r0:.4g})" if r0 is not None else ""
        design = {"lyapunov": "specified", "synthesis": "synthesised"}.get(name, name)
        return (f"not drawn: the reaching time of the {design} design is 0 for every target "
                f"radius computed: the initial set{r0_text} already lies inside every ball "
                "considered")
    return None


def render_figures(cert: Mapping[str, Any]) -> list[RenderedFigure]:
    """Draw every figure whose data the certificate carries.

    Parameters
    ----------
    cert
        A certificate.json document.

    Returns
    -------
    list of RenderedFigure
        In report order; a figure without data, or with malformed data, is returned with
        ``svg=None`` and a ``note`` saying why (the report shows the note instead).
    """
    try:
        import matplotlib
    except ImportError:
        return [RenderedFigure(s.key, s.title, "", None,
                               "not drawn: matplotlib is not installed", s.source)
                for s in _specs()]
    figures = cert.get("figures")
    figures = figures if isinstance(figures, Mapping) else {}
    out = []
    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        for s in _specs():
            if s.from_figures:
                name = s.source.split(".", 1)[1]
                data = figures.get(name)
                if not isinstance(data, Mapping):
                    out.append(RenderedFigure(s.key, s.title, "", None,
                                              s.absent, s.source))
                    continue
                arg: Mapping[str, Any] = data
            else:
                trivial = _trivial_curve(cert)
                if _curve_data(cert) is None or trivial is not None:
                    out.append(RenderedFigure(s.key, s.title, "", None,
                                              trivial or s.absent, s.source))
                    continue
                arg = cert
            try:
                svg = s.draw(arg, s.key)
            except FigureDataError as exc:
                out.append(RenderedFigure(s.key, s.title, "", None,
                                          f"not drawn: malformed data: {exc}", s.source))
                continue
            label = html.escape(re.sub(r"<[^>]+>", "", s.title), quote=True)
            svg = svg.replace('<svg role="img" ', f'<svg role="img" aria-label="{label}" ', 1)
            out.append(RenderedFigure(s.key, s.title, s.caption, svg, None, s.source))
    return out
