"""Command line: parse arguments, call the stages, map errors to exit codes.

    fjm-verify SPEC [--out DIR] [--seed N] [--quick] [--quiet]
    fjm-verify schema
"""

from __future__ import annotations

import json
import shlex
import sys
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
    fjm-verify schema           print the JSON Schema of the spec format
    """


def _progress(quiet: bool) -> Any:
    def say(msg: str) -> None:
        if not quiet:
            click.echo(f"fjm-verify: {msg}", err=True)

    return say


@main.command("verify", epilog=EXIT_CODES_HELP)
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the certificate [default: reports/<spec name>/].")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of every random draw [default: the spec's verification.seed].")
@click.option("--quick", is_flag=True,
              help="Reduced sample counts (for CI); recorded in the certificate and its verdict.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
def verify_cmd(spec_path: Path, out_dir: Path | None, seed: int | None, quick: bool,
               quiet: bool) -> None:
    """Verify SPEC: constants, checks, certificate.json; print a table of every check."""
    say = _progress(quiet)
    code = _run_guarded(lambda: _verify(spec_path, out_dir, seed, quick, say))
    sys.exit(code)


def _verify(spec_path: Path, out_dir: Path | None, seed: int | None, quick: bool,
            say: Any) -> int:
    from .pipeline import RunOptions, verify
    from .report.certificate import write_json
    from .report.table import render_table
    from .spec import load_spec

    spec = load_spec(spec_path)
    command = "fjm-verify " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    cert = verify(spec, RunOptions(seed=seed, quick=quick, command=command), progress=say)
    out = out_dir if out_dir is not None else Path("reports") / spec.name
    path = write_json(cert, out / "certificate.json")
    click.echo(render_table(cert))
    click.echo(f"certificate: {path}")
    return EXIT_CERTIFIED if cert.verdict == "certified" else EXIT_NOT_CERTIFIED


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

