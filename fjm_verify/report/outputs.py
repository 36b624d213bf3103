"""Every output of one verification, written once the certificate is complete: the
certificate set (JSON, HTML, PDF and the manifest, all or nothing), the terminal's table
and paths, the ``--baseline`` gate's table, ``--junit``, ``--summary`` and GitHub's step
summary and annotations.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..console import stdout as _stdout
from .bundle import write_atomically

if TYPE_CHECKING:
    from ..background import Pending
    from ..progress import Progress
    from ..results import Certificate
    from ..spec import RobotSpec
    from .figures import RenderedFigure


def write_outputs(spec: RobotSpec, cert: Certificate, out: Path, o: Any,
                  old: Certificate | None, say: Progress, pdf_job: Pending[bytes] | None
                  ) -> int:
    """Render and write every output of one run (the PDF by ``pdf_job``'s worker when it
    has one); the exit code.

    Parameters
    ----------
    spec, cert
        The spec and its certificate.
    out
        The folder of the certificate set.
    o
        The command line's output options (``fjm_verify.cli._Outputs``: formats, baseline
        and its tolerance, ``--junit``, ``--summary``).
    old
        The ``--baseline`` certificate, or None.
    say
        The progress reporter.
    pdf_job
        The worker's PDF job (:func:`fjm_verify.report.pdf.pdf_document`), or None.

    Returns
    -------
    int
        The exit code of the verdict and the baseline's gate.
    """
    from .. import gate
    from . import ReportContext, bundle, github, markdown, reporter
    from .github import colour_enabled

    ctx = ReportContext(spec_path=Path(spec.path).as_posix(), progress=say,
                        colour=colour_enabled(sys.stdout))
    # every format is rendered in memory first; the set is written all at once, or not at all
    files = {bundle.FILES["json"]: _bytes(reporter("json")(cert, ctx))}
    in_worker = pdf_job is not None and pdf_job.in_worker
    drawn: list[RenderedFigure] = []
    if pdf_job is not None and in_worker:
        from .figures import render_figures
        from .pdf import pdf_share

        # the worker pages the PDF; the figures it has not drawn ahead are drawn here, and
        # each PNG is sent as soon as it exists (the worker parses the document meanwhile)
        say("report: paging the PDF in a second process")
        share = pdf_share(cert)
        pdf_job.submit(cert, share)
        job = pdf_job
        drawn = render_figures(cert, png=True, svg="html" in o.formats, keys=share,
                               on_png=lambda f: job.send(f"figure:{f.key}", f))
    if "html" in o.formats or ("pdf" in o.formats and not in_worker):
        from .figures import figure_keys, in_report_order, render_figures

        say("report: drawing figures")
        done = {f.key for f in drawn}
        ctx = dataclasses.replace(ctx, figures=tuple(in_report_order([*drawn, *render_figures(
            cert, png="pdf" in o.formats and not in_worker,
            keys=[k for k in figure_keys() if k not in done])])))
    if "html" in o.formats:
        files[bundle.FILES["html"]] = _bytes(reporter("html")(cert, ctx))
    if "pdf" in o.formats:
        if in_worker:
            assert pdf_job is not None
            say("report: collecting the PDF from the second process")
            files[bundle.FILES["pdf"]] = pdf_job.result()
        else:
            say("report: laying out the PDF")
            files[bundle.FILES["pdf"]] = _bytes(reporter("pdf")(cert, ctx))
    say("report: writing the certificate set")
    written = bundle.write_set(out, files, cert.spec.model_dump(), cert.provenance.seed,
                               say=say)
    say.done()
    path = written[0]
    _stdout(reporter("table")(cert, ctx))
    for item in written[:-1]:
        _stdout(f"certificate: {item}")
    _stdout(f"manifest: {written[-1]} (the SHA-256 of every file of this run)")
    if old is not None:
        decision = gate.compare(old, cert, o.max_regression, old_label=str(o.baseline),
                                new_label=str(path))
        ctx = dataclasses.replace(ctx, decision=decision)
        _stdout("")
        _stdout(markdown.diff_table(decision))
    if o.junit_path is not None:
        _write_text(o.junit_path, str(reporter("junit")(cert, ctx)))
    md = str(reporter("markdown")(cert, ctx))
    if o.summary_path is not None:
        _write_text(o.summary_path, md)
    github.append_step_summary(md)
    if os.environ.get("GITHUB_ACTIONS") == "true":
        annotations = str(reporter("annotations")(cert, ctx))
        if annotations:
            _stdout(annotations)
    return gate.exit_code(cert.verdict, ctx.decision)


def _bytes(text: str | bytes) -> bytes:
    return text.encode("utf-8") if isinstance(text, str) else text


def _write_text(path: Path, text: str) -> None:
    write_atomically(path, text.encode("utf-8"))
