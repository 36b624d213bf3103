"""The sweep's summary as markdown (CI step summaries) and as an HTML page with a plot.

Both read only the summary data of :func:`fjm_verify.sweep.summary`; every value from the
spec or a message is escaped.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

_STATUS_COLOUR = {"certified": "#2ca02c", "not-certified": "#d62728", "invalid": "#7f7f7f",
                  "failed": "#ff7f0e"}


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return "—" if value is None else str(value)


def _cell(text: str, terminal: bool = False) -> str:
    """A markdown table cell: no table break, no markup, no control characters (the text may
    come from a spec); for a terminal, no HTML entities either (nothing renders them)."""
    text = "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)
    if not terminal:
        text = html.escape(text, quote=False).replace("`", "&#96;")
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(data: Mapping[str, Any], terminal: bool = False) -> str:
    """The summary as a markdown table (one row per variant).

    Parameters
    ----------
    data
        :func:`fjm_verify.sweep.summary`.
    terminal
        For a terminal (the table the sweep prints): the spec's text with its control
        characters escaped instead of HTML-escaped (``>=`` printed as itself, not
        ``&gt;=``).

    Returns
    -------
    str
        Markdown, ending with a newline.
    """
    fields = list(data.get("fields", []))
    counts = ", ".join(f"{v} {k}" for k, v in data.get("counts", {}).items())
    def cell(text: str) -> str:
        return _cell(text, terminal)

    lines = [f"## fjm-verify sweep of {cell(str(data.get('spec', '?')))}", "",
             f"{data.get('done', 0)} of {data.get('planned', 0)} variants: {counts or 'none'}",
             "", "| variant | " + " | ".join(cell(f) for f in fields)
             + " | status | d̄_z | failing checks |",
             "|---|" + "---|" * len(fields) + "---|---|---|"]
    for row in data.get("variants", []):
        vals = [cell(_fmt(row["values"].get(f))) for f in fields]
        fail = ", ".join(row.get("failing", [])) or (cell(row.get("error", ""))[:120])
        lines.append(f"| `{row['id']}` | " + " | ".join(vals)
                     + f" | {row['status']} | {_fmt(row.get('d_z'))} | {fail} |")
    return "\n".join(lines) + "\n"


def _plot(data: Mapping[str, Any]) -> str:
    """An SVG plot of the grid: d̄_z against the value (one numeric field), or the status
    over the plane (two numeric fields); '' otherwise."""
    fields = list(data.get("fields", []))
    rows = data.get("variants", [])
    numeric = [f for f in fields
               if rows and all(isinstance(r["values"].get(f), (int, float)) for r in rows)]
    if not rows or len(numeric) not in (1, 2) or len(fields) != len(numeric):
        return ""
    import matplotlib

    from .report.figures import _RC, _to_svg
    from .report.plots import _new_figure

    with matplotlib.rc_context(_RC):  # type: ignore[arg-type]
        fig, axes = _new_figure(3.0)
        ax = axes[0][0]
        if len(numeric) == 1:
            f = numeric[0]
            pts = sorted((float(r["values"][f]), r) for r in rows)
            xs = [x for x, _ in pts]
            ys = [float(r["d_z"]) if isinstance(r.get("d_z"), (int, float)) else math.nan
                  for _, r in pts]
            ax.plot(xs, ys, color="#555555", linewidth=0.8)
            for x, y, (_, r) in zip(xs, ys, pts, strict=True):
                ax.plot([x], [y if math.isfinite(y) else 0.0], "o",
                        color=_STATUS_COLOUR.get(r["status"], "black"))
            ax.set_xlabel(f)
            ax.set_ylabel("guaranteed ultimate bound $\\bar d_z$ [-]")
            if all(y > 0 for y in ys if math.isfinite(y)) and any(math.isfinite(y) for y in ys):
                ax.set_yscale("log")
        else:
            fx, fy = numeric
            for r in rows:
                ax.plot([float(r["values"][fx])], [float(r["values"][fy])], "s", markersize=12,
                        color=_STATUS_COLOUR.get(r["status"], "black"))
            ax.set_xlabel(fx)
            ax.set_ylabel(fy)
        handles = [matplotlib.lines.Line2D([], [], marker="o", linestyle="", color=c,
                                           label=k) for k, c in _STATUS_COLOUR.items()]
        fig.legend(handles=handles, loc="outside lower center", ncols=4, frameon=False)
        return _to_svg(fig, "sweep")


def html_page(data: Mapping[str, Any]) -> str:
    """The summary as a self-contained HTML page: counts, a plot of the grid, the table.

    Parameters
    ----------
    data
        :func:`fjm_verify.sweep.summary`.

    Returns
    -------
    str
        The page.
    """
    e = html.escape
    fields: Sequence[str] = list(data.get("fields", []))
    counts = ", ".join(f"{v} {e(k)}" for k, v in data.get("counts", {}).items())
    head = "".join(f"<th>{e(f)}</th>" for f in fields)
    body = []
    for row in data.get("variants", []):
        colour = _STATUS_COLOUR.get(row["status"], "black")
        vals = "".join(f"<td>{e(_fmt(row['values'].get(f)))}</td>" for f in fields)
        note = ", ".join(row.get("failing", [])) or row.get("error", "")
        target = "certificate.html" if "html" in data.get("formats", ["html"]) else \
            "certificate.json"
        link = (f'<a href="{e(row["id"])}/{target}">{e(row["id"])}</a>'
                if row["status"] in ("certified", "not-certified") else e(row["id"]))
        body.append(f"<tr><td><code>{link}</code></td>{vals}"
                    f'<td style="color:{colour}">{e(row["status"])}</td>'
                    f"<td>{e(_fmt(row.get('d_z')))}</td><td>{e(note[:300])}</td></tr>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>fjm-verify sweep: {e(str(data.get('spec', '')))}</title><style>"
            "body{font-family:sans-serif;margin:2em;max-width:70em}"
            "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.3em .6em;"
            "text-align:left;vertical-align:top}svg{max-width:100%;height:auto}</style>"
            f"</head><body><h1>Sweep of {e(str(data.get('spec', '')))}</h1>"
            f"<p>{data.get('done', 0)} of {data.get('planned', 0)} variants done: "
            f"{counts or 'none'}. Each certified or not-certified variant links to its "
            "certificate.</p>" + _plot(data)
            + f"<table><thead><tr><th>variant</th>{head}<th>status</th><th>d̄_z</th>"
            "<th>failing checks / error</th></tr></thead><tbody>" + "".join(body)
            + "</tbody></table></body></html>\n")
