"""Benchmark of the PDF: WeasyPrint's parse and layout, and its write, for given certificates.

For each certificate.json given (default: the two gold certificates of tests/gold), draws the
PDF's figures once, renders the print HTML, warms WeasyPrint up (``report.pdf.warm_up``, as
the run's worker does while it waits) and then times ``report.pdf.layout`` (parse, style,
layout) and ``write_pdf`` separately, in CPU seconds, the best of ``--repeat`` rounds. The
figures' drawing is not counted. Issue 12's target for the seed's certificate is 2 s for the
two together.

Figures only; nothing is asserted. Run: ``python benchmarks/bench_pdf.py [CERT.json ...]
[--repeat N]``; a seed certificate comes from ``fjm-verify specs/seed_2link.yaml --format
json --out DIR`` (DIR/certificate.json).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify.report import pdf  # noqa: E402
from fjm_verify.report.figures import render_figures  # noqa: E402
from fjm_verify.report.html import render_html  # noqa: E402
from fjm_verify.results import Certificate  # noqa: E402

GOLD = ROOT / "tests" / "gold"


def _measure(path: Path, repeat: int) -> tuple[int, float, float]:
    """(pages, layout CPU seconds, write CPU seconds) of the certificate at ``path``."""
    cert = Certificate.model_validate_json(path.read_text(encoding="utf-8"))
    figures = render_figures(cert, png=True, svg=False)
    html = render_html(cert, figures, raster=True)
    images = pdf._pngs(figures)
    best_layout = best_write = float("inf")
    pages = 0
    for _ in range(repeat):
        t0 = time.process_time()
        doc = pdf.layout(html, images)
        t1 = time.process_time()
        doc.write_pdf(pdf_identifier=b"fjm-verify-certificate")
        t2 = time.process_time()
        best_layout, best_write = min(best_layout, t1 - t0), min(best_write, t2 - t1)
        pages = len(doc.pages)
    return pages, best_layout, best_write


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("certificates", nargs="*", type=Path,
                    help="certificate.json files (default: tests/gold/*.json)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds per certificate (best kept)")
    args = ap.parse_args()
    paths = args.certificates or sorted(GOLD.glob("*.json"))
    print(f"fjm-verify PDF benchmark; python {platform.python_version()}, "
          f"{platform.machine()}, best of {args.repeat}, CPU seconds")
    pdf.warm_up()
    print(f"{'certificate':<48} {'pages':>5} {'layout':>7} {'write':>6} {'total':>6}")
    for path in paths:
        pages, lay, write = _measure(path, max(1, args.repeat))
        print(f"{str(path)[-48:]:<48} {pages:>5} {lay:>7.2f} {write:>6.2f} {lay + write:>6.2f}")


if __name__ == "__main__":
    main()
