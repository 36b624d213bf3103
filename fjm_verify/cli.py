"""Command line: parse arguments, call the stages, map errors to exit codes.

    fjm-verify SPEC [--out DIR] [--seed N] [--quick] [--quiet]
    fjm-verify schema
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from . import __version__
from .errors import (
    EXIT_CERTIFIED,
    EXIT_INCOMPLETE,
    EXIT_INVALID,
    EXIT_NOT_CERTIFIED,
    FjmError,
)

EXIT_CODES_HELP = f"""
\b
Exit codes:
  {EXIT_CERTIFIED}  certified: every assumption and condition holds
  {EXIT_NOT_CERTIFIED}  not certified: a check fails (the report says why and what would repair it)
  {EXIT_INVALID}  invalid spec or usage (every problem is listed, with file, line and field)
  {EXIT_INCOMPLETE}  could not complete (e.g. a solver failed or its answer did not re-check)
"""


class _DefaultGroup(click.Group):
    """A group whose unknown first argument is taken as the SPEC of the 'verify' command."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h",
                                                                      "--version"):
            args = ["verify", *args]
        return super().parse_args(ctx, args)


@click.group(cls=_DefaultGroup, context_settings={"help_option_names": ["-h", "--help"]},
             epilog=EXIT_CODES_HELP)
@click.version_option(__version__, prog_name="fjm-verify")
def main() -> None:
    """Verify the robust controller of a flexible-joint manipulator described by a YAML spec.

    \b
    fjm-verify SPEC [options]   verify SPEC and write its certificate (see 'verify --help')
    fjm-verify diff OLD NEW     compare two certificates (markdown table, gate exit code)
    fjm-verify schema           print the JSON Schema of the spec format
    """


class _Progress:
    """Progress on stderr: a redrawn status line on a terminal, plain lines otherwise
    (CI logs, pipes), nothing with --quiet."""

    def __init__(self, quiet: bool) -> None:
        from .report.github import progress_enabled

        self.quiet = quiet
        self.live = not quiet and progress_enabled(sys.stderr)
        self.start = time.perf_counter()
        self.drawn = False

    def __call__(self, msg: str) -> None:
        if self.quiet:
            return
        if self.live:
            width = shutil.get_terminal_size((100, 20)).columns
            line = f"[{time.perf_counter() - self.start:6.1f} s] {msg}"[: max(width - 1, 20)]
            sys.stderr.write("\r\033[K" + line)
            sys.stderr.flush()
            self.drawn = True
        else:
            click.echo(f"fjm-verify: {msg}", err=True)

    def done(self) -> None:
        if self.drawn:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
            self.drawn = False


def _progress(quiet: bool) -> _Progress:
    return _Progress(quiet)


@main.command("verify", epilog=EXIT_CODES_HELP)
@click.argument("spec_paths", metavar="SPEC...", nargs=-1, required=True,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the certificate [default: reports/<spec name>/; with several "
                   "specs, DIR/<spec name>/].")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of every random draw [default: the spec's verification.seed].")
@click.option("--quick", is_flag=True,
              help="Reduced sample counts (for CI); recorded in the certificate and its verdict.")
@click.option("--simulate/--no-simulate", "simulate", default=True, show_default=True,
              help="Run the worst-case simulation search, the monitors and the comparison "
                   "with feedback linearisation (check 'simulation-uub'); --no-simulate leaves "
                   "the certificate analytic only and says so.")
@click.option("--format", "formats", type=click.Choice(["json", "html", "pdf"]), multiple=True,
              default=("json", "html", "pdf"), show_default=True,
              help="Certificate formats to write (repeat the option for several).")
@click.option("--baseline", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A previous certificate.json of the same spec: exit 1 when the guarantee "
                   "regressed beyond --max-regression.")
@click.option("--max-regression", "max_regression", type=click.FloatRange(min=0.0),
              default=0.0, show_default=True,
              help="Tolerated regression in percent (flipped checks always count).")
@click.option("--junit", "junit_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Write JUnit XML, one testcase per check.")
@click.option("--summary", "summary_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Write a markdown summary (also appended to "
                                 "$GITHUB_STEP_SUMMARY when set).")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
def verify_cmd(spec_paths: tuple[Path, ...], out_dir: Path | None, seed: int | None,
               quick: bool, simulate: bool, formats: tuple[str, ...], baseline: Path | None,
               max_regression: float, junit_path: Path | None, summary_path: Path | None,
               quiet: bool) -> None:
    """Verify each SPEC: constants, checks, certificate; print a table of every check.

    With several specs the exit code is the worst of them.
    """
    say = _progress(quiet)
    if len(spec_paths) > 1 and (baseline or junit_path or summary_path):
        click.echo("fjm-verify: error: --baseline, --junit and --summary take a single SPEC",
                   err=True)
        sys.exit(EXIT_INVALID)
    codes = []
    for spec_path in spec_paths:
        several = len(spec_paths) > 1
        opts = _Outputs(None if several else out_dir, out_dir if several else None, formats,
                        baseline, max_regression, junit_path, summary_path)
        codes.append(_run_guarded(
            lambda p=spec_path, o=opts: _verify(p, o, seed, quick, simulate, say)))
    sys.exit(max(codes))


@dataclass(frozen=True)
class _Outputs:
    out_dir: Path | None
    parent_dir: Path | None
    formats: tuple[str, ...]
    baseline: Path | None
    max_regression: float
    junit_path: Path | None
    summary_path: Path | None


def _write_text(path: Path, text: str) -> None:
    from .report.github import OutputError

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from None


def _verify(spec_path: Path, o: _Outputs, seed: int | None, quick: bool, simulate: bool,
            say: Any) -> int:
    from . import gate
    from .pipeline import RunOptions, verify
    from .report import github, junit, markdown
    from .report.certificate import to_jsonable, write_json
    from .report.github import colour_enabled
    from .report.table import render_table
    from .spec import load_spec

    spec = load_spec(spec_path)
    old = None
    if o.baseline is not None:
        old = gate.load_certificate(o.baseline)
        gate.check_baseline(old, spec.name, str(o.baseline))
    command = "fjm-verify " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    try:
        cert = verify(spec, RunOptions(seed=seed, quick=quick, command=command,
                                         simulate=simulate), progress=say)
    finally:
        say.done()
    if o.out_dir is not None:
        out = o.out_dir
    else:
        out = (o.parent_dir or Path("reports")) / spec.name
    data = to_jsonable(cert.as_dict())
    # JSON first, always: a report that fails to render loses no work.
    written = [write_json(cert, out / "certificate.json")]
    if {"html", "pdf"} & set(o.formats):
        from .report.html import render_html, write_html

        say("report: drawing figures")
        html = render_html(data)
        if "html" in o.formats:
            written.append(write_html(data, out / "certificate.html", html=html))
        if "pdf" in o.formats:
            from .report.pdf import write_pdf

            say("report: laying out the PDF")
            written.append(write_pdf(data, out / "certificate.pdf", html=html, progress=say))
        say.done()
    path = written[0]
    click.echo(render_table(cert, colour=colour_enabled(sys.stdout)))
    for item in written:
        click.echo(f"certificate: {item}")
    decision = None
    if old is not None:
        decision = gate.compare(old, data, o.max_regression, old_label=str(o.baseline),
                                new_label=str(path))
        click.echo("")
        click.echo(markdown.diff_table(decision))
    if o.junit_path is not None:
        _write_text(o.junit_path, junit.junit_xml(data, decision))
    md = markdown.summary(data, decision)
    if o.summary_path is not None:
        _write_text(o.summary_path, md)
    github.append_step_summary(md)
    if os.environ.get("GITHUB_ACTIONS") == "true":
        for line in github.error_annotations(data, spec_path.as_posix(), decision):
            click.echo(line)
    return gate.exit_code(data["verdict"], decision)


@main.command("diff", epilog=EXIT_CODES_HELP)
@click.argument("old", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("new", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--max-regression", "max_regression", type=click.FloatRange(min=0.0),
              default=0.0, show_default=True, help="Tolerated regression in percent.")
def diff_cmd(old: Path, new: Path, max_regression: float) -> None:
    """Compare two certificates of the same spec; print a markdown table.

    Exit 1 when NEW is not certified or regressed relative to OLD.
    """

    def run() -> int:
        from . import gate
        from .report import markdown

        a = gate.load_certificate(old)
        b = gate.load_certificate(new)
        decision = gate.compare(a, b, max_regression, old_label=str(old), new_label=str(new))
        click.echo(markdown.diff_table(decision))
        return gate.exit_code(b["verdict"], decision)

    sys.exit(_run_guarded(run))


def _run_guarded(fn: Any) -> int:
    """Run ``fn``; a FjmError becomes one message on stderr and its exit code."""
    try:
        return int(fn())
    except FjmError as exc:
        click.echo(f"fjm-verify: error: {exc}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("fjm-verify: interrupted", err=True)
        return EXIT_INCOMPLETE


@main.command("schema")
def schema_cmd() -> None:
    """Print the JSON Schema of the spec format (for editors)."""
    from .spec import json_schema

    click.echo(json.dumps(json_schema(), indent=2))

