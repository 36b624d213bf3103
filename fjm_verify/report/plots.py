"""The drawings of the certificate's figures: one function per figure, from the part of the
certificate it shows to a matplotlib ``Figure`` (object-oriented API, never pyplot), and the
data access they share (series checked, per-joint rows, thinning to :data:`MAX_POINTS`).

What the report makes of them (titles and captions, PNG and SVG, which process draws which,
the PDF's promises) is :mod:`fjm_verify.report.figures`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..results import (
        Certificate,
        ComparisonFigure,
        Design,
        DesignSearch,
        LambdaMinD,
        ReachingCurve,
        Trace,
        VFigure,
        ViolationFigure,
        WorstZ,
    )

#: Longest series drawn; longer ones are thinned by a constant stride (drawing only).
MAX_POINTS = 1500

#: Most cases drawn in one ||z|| or V panel (the largest-peak ones are kept).
MAX_CASES = 12

#: Full text width of an A4 page with 18 mm margins, in inches (the HTML scales it down).
WIDTH = 6.7

_JOINT_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
                  "#8c564b", "#e377c2")


class FigureDataError(ValueError):
    """The figure data cannot be drawn (series of different lengths, nothing finite): the
    figure is skipped with a note."""


# ---- data access --------------------------------------------------------------------------

def _series(values: Sequence[float | None], where: str) -> NDArray[np.float64]:
    """A 1-D float array (a None sample, one that does not exist, becomes NaN)."""
    if not values:
        raise FigureDataError(f"{where}: no values")
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _per_joint(rows: Sequence[Sequence[float | None]], where: str, length: int
               ) -> NDArray[np.float64]:
    """A (joints, length) array from one series per joint (a null sample becomes NaN: not
    drawn)."""
    if not rows:
        raise FigureDataError(f"{where}: no joint")
    bad = [len(r) for r in rows if len(r) != length]
    if bad:
        raise FigureDataError(f"{where}: {bad[0]} values per joint for {length} times")
    return np.array([[np.nan if v is None else v for v in r] for r in rows], dtype=float)


def _finite(x: float | None) -> float | None:
    """``x`` when it is a finite number to draw (a line at an infinite bound is not)."""
    return x if x is not None and math.isfinite(x) else None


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


def _comparison(data: ComparisonFigure, keys: Sequence[str], key: str) -> Any:
    from matplotlib.ticker import MaxNLocator

    t = _series(data.t, "figures.comparison.t")
    ctrls: list[tuple[str, Trace]] = [("baseline", data.baseline), ("robust", data.robust)]
    rows = len(keys)
    fig, axes = _new_figure(1.9 * rows + 0.5, cols=len(ctrls), rows=rows, sharey="row")
    for col, (name, trace) in enumerate(ctrls):
        for row, q in enumerate(keys):
            ax = axes[row][col]
            y = _per_joint(getattr(trace, q), f"figures.comparison.{name}.{q}", t.size)
            tt, yy = _thin(t, y)
            for j in range(yy.shape[0]):
                ax.plot(tt, yy[j], color=_JOINT_COLOURS[j % len(_JOINT_COLOURS)],
                        label=f"joint {j + 1}")
            ax.axhline(0.0, color="black", linewidth=0.5)
            if row == 0:
                ax.set_title(trace.label)
            if col == 0:
                unit = data.units.get(q, _COMPARISON[q][1])
                ax.set_ylabel(f"{_COMPARISON[q][0]} [{unit}]")
            if row == rows - 1:
                ax.set_xlabel("time t [s]")
            ax.set_xlim(float(tt[0]), float(tt[-1]))
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    handles, labels = axes[0][-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6),
               frameon=False)
    return fig


def _cases(cases: Sequence[tuple[str, Sequence[float | None]]], where: str,
           t: NDArray[np.float64]) -> list[tuple[str, NDArray[np.float64]]]:
    """(label, series) of each case, every series as long as ``t``; the MAX_CASES with the
    largest peaks when there are more."""
    if not cases:
        raise FigureDataError(f"{where}.cases: no case")
    out = []
    for i, (label, values) in enumerate(cases):
        y = _series(values, f"{where}.cases[{i}]")
        if y.size != t.size:
            raise FigureDataError(f"{where}.cases[{i}]: {y.size} values for {t.size} times")
        out.append((label or f"case {i + 1}", y))
    if len(out) > MAX_CASES:  # keep the cases with the largest peaks
        order = np.argsort([-np.nanmax(y) for _, y in out], kind="stable")[:MAX_CASES]
        out = [out[k] for k in sorted(order)]
    return out


def _case_colour(i: int) -> str:
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a")
    return palette[i % len(palette)]


def _worst_z(data: WorstZ, key: str) -> Any:
    where = "figures.worst_z"
    t = _series(data.t, f"{where}.t")
    cases = _cases([(c.label, c.z_norm) for c in data.cases], where, t)
    d_z, r_z, t_z = _finite(data.d_z), _finite(data.R_z), _finite(data.T_z)
    fig, axes = _new_figure(3.3)
    ax = axes[0][0]
    peak = max(float(np.nanmax(y)) for _, y in cases)
    floor = max(peak, d_z or 0.0) * 1e-6
    for i, (label, y) in enumerate(cases):
        tt, yy = _thin(t, y)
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
    return fig


def _lyapunov_v(data: VFigure, key: str) -> Any:
    where = "figures.V"
    t = _series(data.t, f"{where}.t")
    cases = _cases([(c.label, c.V) for c in data.cases], where, t)
    v_inf = _finite(data.V_inf)
    fig, axes = _new_figure(3.0)
    ax = axes[0][0]
    peak = max(float(np.nanmax(y)) for _, y in cases)
    floor = max(peak, v_inf or 0.0) * 1e-8
    for i, (label, y) in enumerate(cases):
        tt, yy = _thin(t, y)
        ax.plot(tt, np.maximum(yy, floor), color=_case_colour(i), label=label)
    if v_inf is not None:
        ax.axhline(v_inf, color="black", linestyle="--", linewidth=1.2,
                   label=f"$V_\\infty = \\bar\\varepsilon\\gamma_2/\\gamma_3$ = {v_inf:.4g}")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("$V(t) = z_1^T P_1 z_1 + z_2^T P_2 z_2$ [-]")
    _legend_below(fig, ax)
    return fig


def _violation(data: ViolationFigure, key: str) -> Any:
    where = "figures.violation"
    values = _series(data.values, f"{where}.values")
    methods = data.methods
    if methods and len(methods) != values.size:
        raise FigureDataError(f"{where}: {len(methods)} methods for {values.size} values")
    ok = np.isfinite(values)
    finite = values[ok]
    if finite.size == 0:
        raise FigureDataError(f"{where}.values: no finite value (every scenario diverged?)")
    limit = _finite(data.limit)
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    lo, top = min(float(finite.min()), 0.0), float(finite.max())
    # The limit is drawn when it is within reach of the data; when every value is far below
    # it (a conservative bound) the axis shows the data and says where the limit is.
    limit_on_axis = limit is not None and top >= 0.2 * limit
    hi = max(top, limit) * 1.05 if limit_on_axis and limit is not None else top * 1.05
    bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 41)
    if methods:
        labels = np.array(methods)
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
                      f"largest value {top:.3g}" if top > 0 else
                      f"the limit {limit:.4g} is off the axis: every value is {top:.3g} or "
                      "less")
    dropped = int(values.size - finite.size)
    if dropped:
        titles.append(f"{dropped} scenario(s) diverged (no finite value): not drawn, each one "
                      "is a violation")
    if titles:
        ax.set_title("\n".join(titles), color="#b00020" if dropped else "black")
    ax.set_xlabel((data.label or "violation measure") + " [-]")
    ax.set_ylabel("scenarios [count]")
    _legend_below(fig, ax)
    return fig


def _lambda_min_d(data: LambdaMinD, key: str) -> Any:
    where = "figures.lambda_min_D"
    alpha = _finite(data.alpha)
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    unit = data.unit or "rad"
    if data.q is not None:
        q = _series(data.q, f"{where}.q")
        if data.min is None:
            raise FigureDataError(f"{where}: q without min")
        lo = _series(data.min, f"{where}.min")
        hi = _series(data.max, f"{where}.max") if data.max is not None else lo
        if lo.size != q.size or hi.size != q.size:
            raise FigureDataError(f"{where}: q, min and max must have the same length "
                                  f"({q.size}, {lo.size}, {hi.size})")
        q, lo, hi = _thin(q, lo, hi)
        ax.fill_between(q, lo, hi, color="#9ecae1", alpha=0.8,
                        label="range over the other coordinates and the parameter box")
        ax.plot(q, lo, color="#08519c", label="$\\min\\,\\lambda_{min}(D)$")
        ax.set_xlabel(f"{data.axis or 'q'} [{unit}]")
        ax.set_xlim(float(q[0]), float(q[-1]))
        ax.set_ylabel("$\\lambda_{min}(D)$ [kg m$^2$]")
        if alpha is not None:
            ax.axhline(alpha, color="#b00020", linestyle="--", linewidth=1.2,
                       label=f"$\\alpha$ = {alpha:.4g} (Assumption 4)")
    elif data.samples is not None:
        s = _series(data.samples, f"{where}.samples")
        s = s[np.isfinite(s)]
        ax.hist(s, bins=40, color="#9ecae1", edgecolor="#08519c", linewidth=0.4,
                label=f"{s.size} sampled configurations and parameters")
        ax.set_xlabel("$\\lambda_{min}(D(q, \\sigma))$ [kg m$^2$]")
        ax.set_ylabel("samples [count]")
        if alpha is not None:
            ax.axvline(alpha, color="#b00020", linestyle="--", linewidth=1.2,
                       label=f"$\\alpha$ = {alpha:.4g} (Assumption 4)")
    else:
        raise FigureDataError(f"{where}: needs either q/min/max or samples")
    _legend_below(fig, ax)
    return fig


def _curve_data(cert: Certificate) -> tuple[str, Design, ReachingCurve] | None:
    """The reaching-time curve to draw: the first design whose curve is non-trivial."""
    from ..results import Design

    for name in ("lyapunov", "synthesis"):
        sec = getattr(cert, name)
        if isinstance(sec, Design) and sec.curve.d:
            return name, sec, sec.curve
    return None


def _reaching_time(cert: Certificate, key: str) -> Any:
    found = _curve_data(cert)
    if found is None:
        raise FigureDataError("no design has a reaching-time curve")
    name, design, curve = found
    where = f"{name}.curve"
    d = _series(curve.d, f"{where}.d")
    fig, axes = _new_figure(2.8)
    ax = axes[0][0]
    styles = (("T_58", "(58) corrected", "-"), ("T_comparison", "comparison lemma", "--"),
              ("T_joint", "joint certificate", ":"))
    drawn = 0
    for field, label, ls in styles:
        values = getattr(curve, field)
        if values:
            y = _series(values, f"{where}.{field}")
            if y.size != d.size:
                raise FigureDataError(f"{where}.{field}: {y.size} values for {d.size} radii")
            ax.plot(d, y, linestyle=ls, label=label)
            drawn += 1
    if not drawn:
        raise FigureDataError(f"{where}: no reaching-time series")
    d_z = _finite(design.d_z)
    if d_z is not None:
        ax.axvline(d_z, color="black", linestyle="--", linewidth=1.0,
                   label=f"$\\bar d_z$ = {d_z:.4g}")
        if float(np.nanmin(d)) < d_z:
            ax.axvspan(float(np.nanmin(d)), d_z, color="#bbbbbb", alpha=0.3, linewidth=0,
                       label="$d \\leq \\bar d_z$: no guarantee from (58), T = ∞")
    ax.set_xlabel("target radius d of the ball $\\|z\\| \\leq d$ [-]")
    ax.set_ylabel("guaranteed reaching time T(d) [s]")
    _legend_below(fig, ax)
    return fig

def _design_pareto(data: DesignSearch, key: str) -> Any:
    """The design search: d̄_z against the simulated peak torque (left), against eps_bar
    (right); the Pareto front joined, the chosen design starred, u_max and the target
    radius dashed."""
    sims = [c for c in data.candidates if c.simulated and c.peak_torque
            and all(v is not None for v in c.peak_torque) and c.d_z is not None]
    rated = [c for c in data.candidates if c.d_z is not None and c.eps_bar is not None]
    if not rated:
        raise FigureDataError("design_search.candidates: no candidate with a finite d_z")
    fig, axes = _new_figure(3.0, cols=2)
    left, right = axes[0][0], axes[0][1]

    def peak(c: Any) -> float:
        return max(float(v) for v in c.peak_torque)

    for held in (True, False):
        pts = [c for c in sims if bool(c.uub) is held]
        if pts:
            left.scatter([peak(c) for c in pts], [c.d_z for c in pts], s=22,
                         color=_case_colour(0) if held else "#b00020",
                         marker="o" if held else "x",
                         label="quick search held" if held else "quick search failed")
    front = sorted((c for c in sims if c.pareto), key=peak)
    if len(front) > 1:
        left.plot([peak(c) for c in front], [c.d_z for c in front], color=_case_colour(0),
                  linewidth=1.0, label="Pareto front")
    chosen = [c for c in data.candidates if c.chosen]
    for c in chosen:
        if c in sims:
            left.scatter([peak(c)], [c.d_z], s=120, marker="*", color="#e6a100", zorder=5,
                         label="chosen")
    limits = [v for v in (data.u_max or []) if v is not None]
    if limits:
        left.axvline(min(limits), color="#b00020", linestyle="--", linewidth=1.2,
                     label=f"smallest u_max {min(limits):.4g}")
    if data.target_radius is not None:
        left.axhline(data.target_radius, color="#555555", linestyle=":", linewidth=1.2,
                     label=f"target radius {data.target_radius:.4g}")
    if sims:
        left.set_xscale("log")
    left.set_xlabel("simulated peak torque max$_i$ |u$_i$| [N m]")
    left.set_ylabel("$\\bar d_z$")
    for ok in (True, False):
        pts = [c for c in rated if c.analytic is ok]
        if pts:
            right.scatter([c.eps_bar for c in pts], [c.d_z for c in pts], s=16,
                          color=_case_colour(0) if ok else "#999999",
                          marker="o" if ok else ".",
                          label="analytic checks hold" if ok else "an analytic check fails")
    for c in chosen:
        if c.eps_bar is not None and c.d_z is not None:
            right.scatter([c.eps_bar], [c.d_z], s=120, marker="*", color="#e6a100", zorder=5)
    right.set_xscale("log")
    right.set_yscale("log")
    right.set_xlabel("$\\bar\\varepsilon$ of (56)")
    right.set_ylabel("$\\bar d_z$")
    handles, labels = [], []
    for ax in (left, right):
        h, lab = ax.get_legend_handles_labels()
        for hh, ll in zip(h, lab, strict=True):
            if ll not in labels:
                handles.append(hh)
                labels.append(ll)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", frameon=False, ncols=3)
    return fig
