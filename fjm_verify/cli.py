"""Command line: parse arguments, call the stages, map errors to exit codes.

    fjm-verify SPEC... [--out DIR] [--seed N] [--quick] [--no-simulate] [--require LEVEL]
                       [--format FMT] [--baseline OLD.json] [--junit F] [--summary F] ...
    fjm-verify diff OLD.json NEW.json [--max-regression PCT]
    fjm-verify schema [--certificate]

``fjm-verify --help`` lists every option; docs/ci.md the exit codes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import shlex
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from . import __version__, limits
from .console import stderr as _stderr
from .console import stdout as _stdout
from .errors import (
    EXIT_CERTIFIED,
    EXIT_INCOMPLETE,
    EXIT_INVALID,
    EXIT_NOT_CERTIFIED,
    FjmError,
    SpecError,
    Terminated,
    UsageError,
)
from .output_paths import check_set_folder, probe_file, probe_folder
from .progress import Progress

if TYPE_CHECKING:
    from .results import Certificate
    from .spec import RobotSpec

EXIT_CODES_HELP = f"""
\b
Exit codes:
  {EXIT_CERTIFIED}  certified: every assumption and condition holds
  {EXIT_NOT_CERTIFIED}  not certified: a check fails (the report says why and what would repair it),
     or the certificate regressed against --baseline
  {EXIT_INVALID}  invalid spec or usage (every problem is listed, with file, line and field)
  {EXIT_INCOMPLETE}  could not complete: a solver failed or its answer did not re-check, a condition
     is inside its round-off bound (undecided), the run was interrupted (Ctrl-C, SIGTERM),
     or an internal error (a bug; --debug shows it)
"""

#: Largest seed on the command line: the spec's verification.seed takes numbers up to
#: limits.MAX_MAGNITUDE, and a design writes --seed into its design.yaml.
_MAX_SEED = int(limits.MAX_MAGNITUDE)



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
    fjm-verify sweep SPEC --vary FIELD=VALUES ...
                                one verification per variant of SPEC, on Dask (see
                                'sweep --help')
    fjm-verify design SPEC      search a controller the theorem certifies, with its
                                trade-offs (see 'design --help')
    fjm-verify schema           print the JSON Schema of the spec format
                                (--certificate: of certificate.json)
    """
    _check_environment()


def _check_environment() -> None:
    """The environment variables of ENVIRONMENT_HELP, when set, hold values they take (a
    typo used to be ignored without a word); a usage error (exit 2) otherwise."""
    jobs = os.environ.get("FJM_VERIFY_JOBS", "").strip()
    if jobs and not (jobs.isdigit() and int(jobs) >= 1):
        raise click.UsageError(f"FJM_VERIFY_JOBS={jobs!r}: expected a whole number >= 1 (the "
                               "processes a run may use), or unset it")
    compiled = os.environ.get("FJM_VERIFY_COMPILED", "").strip().lower()
    if compiled and compiled not in ("0", "1", "false", "true", "no", "yes", "off", "on"):
        raise click.UsageError(f"FJM_VERIFY_COMPILED={compiled!r}: expected 0 (the numpy "
                               "kernels) or 1 (compiled, the default), or unset it")


class _PathArg(click.Path):
    """click.Path that refuses an empty string (which would silently mean '.')."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None
                ) -> Any:
        if isinstance(value, str) and not value.strip():
            self.fail("expected a path, got an empty string", param, ctx)
        return super().convert(value, param, ctx)


_DEBUG_HELP = ("On an internal error (a bug, exit 3), print the Python traceback as well as "
               "the one-line message.")


ENVIRONMENT_HELP = """
\b
Environment:
  FJM_VERIFY_JOBS=N      processes a run may use (default: the cores it may run on); with 2
                         or more, the nominal repair and the comparison run in a second
                         process meanwhile; 1 keeps everything in one (same certificate)
  FJM_VERIFY_COMPILED=0  use the numpy dynamics kernels instead of the compiled (numba) one
                         (docs/performance.md)
"""


@main.command("verify", epilog=EXIT_CODES_HELP + ENVIRONMENT_HELP)
@click.argument("spec_paths", metavar="SPEC...", nargs=-1, required=True,
                type=_PathArg(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=_PathArg(file_okay=False, path_type=Path), default=None,
              help="Folder for the certificate [default: reports/<spec name>/; with several "
                   "specs, DIR/<spec name>/].")
@click.option("--seed", type=click.IntRange(min=0, max=_MAX_SEED), default=None,
              help="Seed of every random draw, 0 to 10^12 (as the spec's "
                   "verification.seed) [default: the spec's verification.seed].")
@click.option("--quick", is_flag=True,
              help="Reduced sample counts (for CI); recorded in the certificate and its verdict.")
@click.option("--simulate/--no-simulate", "simulate", default=True, show_default=True,
              help="Run the worst-case simulation search, the monitors and the comparison "
                   "with feedback linearisation (check 'simulation-uub'); --no-simulate leaves "
                   "the certificate analytic only and says so.")
@click.option("--format", "formats", type=click.Choice(["json", "html", "pdf"]), multiple=True,
              default=("json", "html", "pdf"), show_default=True,
              help="Certificate formats to write (repeat the option for several); formats of "
                   "an earlier run in the folder that this run does not write are removed.")
@click.option("--baseline", type=_PathArg(dir_okay=False, path_type=Path), default=None,
              help="A previous certificate.json of the same spec: exit 1 when the guarantee "
                   "regressed beyond --max-regression.")
@click.option("--max-regression", "max_regression", type=click.FloatRange(min=0.0),
              default=0.0, show_default=True,
              help="Tolerated regression in percent (flipped checks always count).")
@click.option("--junit", "junit_path", type=_PathArg(dir_okay=False, path_type=Path),
              default=None, help="Write JUnit XML, one testcase per check.")
@click.option("--summary", "summary_path", type=_PathArg(dir_okay=False, path_type=Path),
              default=None, help="Write a markdown summary (also appended to "
                                 "$GITHUB_STEP_SUMMARY when set).")
@click.option("--require", type=click.Choice(["proven", "probabilistic", "estimate"]),
              default="probabilistic", show_default=True,
              help="The weakest evidence a certificate may rest on (docs/proof.md): with "
                   "'proven' a check that holds only on samples makes the run NOT CERTIFIED "
                   "(exit 1), with the reason.")
@click.option("--scenarios", type=click.IntRange(min=1, max=limits.MAX_SCENARIOS),
              default=None, help="Scenarios of the worst-case search [default: the spec's "
                                 "verification.samples.scenarios, 256].")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Integrate the worst-case search's large batches on the Dask cluster at "
                   "ADDRESS (tcp://host:8786), in chunks; the certificate is the same "
                   "(docs/sweep.md).")
@click.option("--dask-workers", "dask_workers", type=click.IntRange(min=1, max=1024),
              default=None, help="Like --scheduler, on a local Dask cluster of this many "
                                 "worker processes.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
@click.option("--debug", is_flag=True, help=_DEBUG_HELP)
@click.option("--timings", is_flag=True,
              help="Print the wall time of every stage on stderr at the end (never written "
                   "into the certificate, which stays deterministic).")
def verify_cmd(spec_paths: tuple[Path, ...], out_dir: Path | None, seed: int | None,
               quick: bool, simulate: bool, formats: tuple[str, ...], baseline: Path | None,
               max_regression: float, junit_path: Path | None, summary_path: Path | None,
               require: str, scenarios: int | None, scheduler: str | None,
               dask_workers: int | None, quiet: bool, debug: bool, timings: bool) -> None:
    """Verify each SPEC: constants, checks, certificate; print a table of every check.

    Every input is checked before any work starts: the specs, the output folders and files
    (created and written to once), the baseline and the option values. With several specs
    the exit code is the worst of them.
    \f

    (click shows the help text above the form feed only.)

    Parameters
    ----------
    spec_paths
        The spec files, at least one (``SPEC...``).
    out_dir
        ``--out``: the folder of the certificate set with one spec, the parent of the
        ``<spec name>/`` folders with several; None: under ``reports/``.
    seed
        ``--seed``; None: each spec's ``verification.seed``.
    quick
        ``--quick``: the reduced sample counts.
    simulate
        ``--simulate/--no-simulate``: whether to run the worst-case simulation stage.
    formats
        ``--format``: the certificate formats (json, html, pdf) to write; a repeated one is
        written once.
    baseline
        ``--baseline``: a certificate.json to compare with (one spec only); None: no gate.
    max_regression
        ``--max-regression``: the tolerated regression in percent (>= 0, finite).
    junit_path, summary_path
        ``--junit``, ``--summary``: where to write the JUnit XML and the markdown summary
        (one spec only); None: not written.
    require
        ``--require``: the weakest evidence (proven, probabilistic, estimate) a certified
        verdict may rest on.
    scenarios
        ``--scenarios``: the worst-case search's scenario count; None: the spec's.
    scheduler, dask_workers
        ``--scheduler``, ``--dask-workers``: run the search's large batches on Dask.
    quiet
        ``--quiet``: no progress on stderr.
    debug
        ``--debug``: print the traceback of an internal error, and keep numpy's
        RuntimeWarnings (silenced otherwise).
    timings
        ``--timings``: print the wall time of every stage on stderr at the end.

    Raises
    ------
    SystemExit
        Always, with the exit code: 0 certified (and the gate passed), 1 not certified or
        regressed, 2 invalid spec or usage, 3 incomplete; the worst over the specs.
    """
    say = Progress(quiet)
    if not debug:  # numpy's overflow warnings on hostile inputs: the checks say what matters
        warnings.filterwarnings("ignore", category=RuntimeWarning)
    formats = tuple(dict.fromkeys(formats))
    opts = _Outputs(out_dir, formats, baseline, max_regression, junit_path, summary_path,
                    require, scenarios, scheduler, dask_workers)
    with _signals_as_interrupts():
        code = _run_guarded(lambda: _verify_all(spec_paths, opts, seed, quick, simulate,
                                                say, debug), say, debug)
    if timings:
        _stderr(say.timings())
    sys.exit(code)


@dataclass(frozen=True)
class _Outputs:
    out_dir: Path | None
    formats: tuple[str, ...]
    baseline: Path | None
    max_regression: float
    junit_path: Path | None
    summary_path: Path | None
    require: str = "probabilistic"
    scenarios: int | None = None
    scheduler: str | None = None
    dask_workers: int | None = None


@contextlib.contextmanager
def _signals_as_interrupts() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` while the block runs (SIGINT already raises
    KeyboardInterrupt), so that both stop the run the same way."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum: int, frame: Any) -> None:
        from .progress import interrupt_raised

        interrupt_raised(signum)
        raise Terminated()

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _out_folder(spec: Any, o: _Outputs, several: bool) -> Path:
    if o.out_dir is not None and not several:
        return o.out_dir
    return (o.out_dir or Path("reports")) / spec.name


def _verify_all(spec_paths: tuple[Path, ...], o: _Outputs, seed: int | None, quick: bool,
                simulate: bool, say: Progress, debug: bool) -> int:
    """Check every input, then verify each spec in turn."""
    say.enter("command line")
    several = len(spec_paths) > 1
    if several and (o.baseline or o.junit_path or o.summary_path):
        raise UsageError("--baseline, --junit and --summary take a single SPEC")
    if not math.isfinite(o.max_regression):
        raise UsageError(f"--max-regression: expected a finite percentage, got "
                         f"{o.max_regression}")
    formats = [p for p in spec_paths if str(p) in ("json", "html", "pdf") and not p.exists()]
    if formats:
        raise UsageError(f"{formats[0]}: no such spec file; for several formats repeat the "
                         "option: --format json --format html --format pdf")
    for path in spec_paths:   # 'fjm-verify desing SPEC': a mistyped command, not a spec
        name = str(path)
        if not path.exists() and "." not in name and "/" not in name:
            import difflib

            close = (["--version"] if name == "version" else difflib.get_close_matches(
                name, ["design", "diff", "sweep", "schema", "verify"], n=1, cutoff=0.75))
            if close:
                raise UsageError(f"{name}: no such spec file, nor a command; did you mean "
                                 f"'fjm-verify {close[0]}'?")
    # the first spec's worker starts now: its imports overlap the reading of the specs
    _start_worker("pdf" in o.formats)
    try:
        return _verify_specs(spec_paths, o, seed, quick, simulate, say, debug)
    finally:
        from . import background

        background.stop()     # an invalid spec or option: the worker is not needed


def _verify_specs(spec_paths: tuple[Path, ...], o: _Outputs, seed: int | None, quick: bool,
                  simulate: bool, say: Progress, debug: bool) -> int:
    """:func:`_verify_all` once the command line is checked."""
    from . import gate
    from .report import bundle
    from .spec import load_spec

    several = len(spec_paths) > 1
    say.enter("spec")
    specs, errors = [], []
    for path in spec_paths:
        try:
            specs.append(load_spec(path))
        except SpecError as problem:
            errors.append(problem)
    if errors:
        for failure in errors:
            _stderr(f"fjm-verify: error: {failure}")
        if os.environ.get("GITHUB_ACTIONS") == "true":   # annotate the spec's lines too
            from .report import github

            for failure in errors:
                for line in github.spec_annotations(failure.path, failure.problems):
                    _stdout(line)
        return EXIT_INVALID
    say.enter("outputs")
    folders = [_out_folder(spec, o, several) for spec in specs]
    seen: dict[Path, Any] = {}
    for spec, folder in zip(specs, folders, strict=True):
        key = Path(os.path.abspath(folder))
        if key in seen:
            raise UsageError(f"{seen[key].path} and {spec.path} are both named "
                             f"{spec.name!r}: their certificates would overwrite each other in "
                             f"{folder}; rename one (its 'name' field) or verify them apart")
        seen[key] = spec
    old = None
    if o.baseline is not None:
        say.enter("baseline")
        old = gate.load_certificate(o.baseline)
        gate.check_baseline(old, specs[0].name, str(o.baseline))
    taken = {Path(os.path.realpath(folder)) / name: f"the certificate set in {folder}"
             for folder in folders for name in (*bundle.FILES.values(), bundle.MANIFEST)}
    for spec in specs:   # the set's files are written or removed: never an input among them
        real = Path(os.path.realpath(spec.path))
        if real in taken:
            raise UsageError(f"{spec.path}: is {real.name} of {taken[real]}, which this run "
                             "writes or removes; move the spec or choose another --out")
    for folder, spec in zip(folders, specs, strict=True):
        check_set_folder(folder, spec.name)
    inputs = {Path(os.path.realpath(spec.path)): f"the spec {spec.path}" for spec in specs}
    if o.baseline is not None:
        inputs[Path(os.path.realpath(o.baseline))] = f"the --baseline {o.baseline}"
    step_summary = os.environ.get("GITHUB_STEP_SUMMARY", "")
    resolved: dict[str, Path | None] = {}
    for target, option in ((o.junit_path, "--junit"), (o.summary_path, "--summary"),
                           (Path(step_summary) if step_summary else None,
                            "$GITHUB_STEP_SUMMARY")):
        if target is None:
            continue
        real = probe_file(target, option)
        if real in taken:
            raise UsageError(f"{option} {target}: is a file of {taken[real]}; write it "
                             "elsewhere")
        if real in inputs:
            raise UsageError(f"{option} {target}: is {inputs[real]}, an input of this run; "
                             "write it elsewhere")
        taken[real] = option
        resolved[option] = real
    o = dataclasses.replace(o, junit_path=resolved.get("--junit"),
                            summary_path=resolved.get("--summary"))
    # last, as it creates the folders: a refused option above leaves nothing behind
    for folder in folders:
        probe_folder(folder, "--out")
    codes = []
    for spec, folder in zip(specs, folders, strict=True):
        codes.append(_run_guarded(
            lambda s=spec, f=folder: _verify(s, f, o, old, seed, quick, simulate, say),
            say, debug, reraise_interrupt=True))
    return max(codes)


def _start_worker(pdf: bool) -> None:
    """The run's one worker (unless it runs already): it imports what its jobs need now, then
    takes the nominal repair, the section V comparison and the PDF (paged while this process
    draws the HTML's figures), in that order; meanwhile, the PDF's libraries and caches."""
    from . import background

    background.start(
        imports=("fjm_verify.pipeline", "fjm_verify.assumption_constants",
                 "fjm_verify.simulate.stage"),
        idle=("matplotlib.figure", "matplotlib.backends.backend_agg", "weasyprint",
              "fjm_verify.report.pdf", "fjm_verify.report.pdf:warm_up") if pdf else ())


def _verify(spec: RobotSpec, out: Path, o: _Outputs, old: Certificate | None,
            seed: int | None, quick: bool, simulate: bool, say: Progress,
            amend: Any = None) -> int | None:
    """Verify one spec and write its certificate set and the CI outputs asked for.

    ``amend(cert)`` (``fjm-verify design``) returns the certificate to write, or None to
    write nothing (the function then returns None)."""
    from . import background
    from .pipeline import RunOptions, verify

    command = "fjm-verify " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    pdf = "pdf" in o.formats
    _start_worker(pdf)      # started already by _verify_all for its first spec
    pdf_job = None
    if pdf:
        from .report.pdf import pdf_document

        pdf_job = background.Pending.later(pdf_document)
    try:
        try:
            with _dask(o, say) as client:
                from .simulate.distribute import using

                with using(client):
                    cert = verify(spec, RunOptions(seed=seed, quick=quick, command=command,
                                                   simulate=simulate, require=o.require,
                                                   scenarios=o.scenarios,
                                                   pdf_ahead=pdf_job is not None
                                                   and pdf_job.in_worker), progress=say)
        finally:
            say.done()
        if amend is not None:
            cert = amend(cert)
            if cert is None:
                return None
        from .report.outputs import write_outputs

        return write_outputs(spec, cert, out, o, old, say, pdf_job)
    finally:
        if pdf_job is not None:
            pdf_job.cancel()
        background.stop()


@contextlib.contextmanager
def _dask(o: _Outputs, say: Progress) -> Iterator[Any]:
    """A Dask client for the search's batches (--scheduler, --dask-workers), or None."""
    if o.scheduler is None and o.dask_workers is None:
        yield None
        return
    if o.scheduler is not None and o.dask_workers is not None:
        raise UsageError("--dask-workers starts a local cluster: it excludes --scheduler")
    from .cluster import client

    with client(o.scheduler, o.dask_workers, say, "search") as cl:
        yield cl


DIFF_EXIT_HELP = f"""
\b
Exit codes:
  {EXIT_CERTIFIED}  NEW is certified and no weaker than OLD (within --max-regression)
  {EXIT_NOT_CERTIFIED}  NEW is not certified, or regressed against OLD (a check that held fails, a
     bound grew beyond --max-regression, a quantity is missing): the table says which
  {EXIT_INVALID}  a file is missing or not a certificate of the same spec, or bad usage
  {EXIT_INCOMPLETE}  an internal error (a bug; --debug shows it)
"""


@main.command("diff", epilog=DIFF_EXIT_HELP)
@click.argument("old", type=_PathArg(dir_okay=False, path_type=Path))
@click.argument("new", type=_PathArg(dir_okay=False, path_type=Path))
@click.option("--max-regression", "max_regression", type=click.FloatRange(min=0.0),
              default=0.0, show_default=True, help="Tolerated regression in percent.")
@click.option("--debug", is_flag=True, help=_DEBUG_HELP)
def diff_cmd(old: Path, new: Path, max_regression: float, debug: bool) -> None:
    """Compare two certificates of the same spec; print a markdown table.

    Exit 1 when NEW is not certified or regressed relative to OLD.
    \f

    (click shows the help text above the form feed only.)

    Parameters
    ----------
    old
        The baseline certificate.json (``OLD``).
    new
        The certificate.json under test (``NEW``).
    max_regression
        ``--max-regression``: the tolerated regression in percent (>= 0, finite).
    debug
        ``--debug``: print the traceback of an internal error.

    Raises
    ------
    SystemExit
        Always, with the exit code: 0 when NEW is certified and did not regress, 1 when it
        is not certified or regressed, 2 when a certificate is unusable (unreadable, of
        another schema or spec) or the tolerance is invalid, 3 on an interruption or an
        internal error.
    """
    say = Progress(True)

    def run() -> int:
        from . import gate
        from .report import markdown

        if not math.isfinite(max_regression):
            raise UsageError(f"--max-regression: expected a finite percentage, got "
                             f"{max_regression}")
        say.enter("reading the certificates")
        a = gate.load_certificate(old)
        b = gate.load_certificate(new)
        say.enter("comparing")
        decision = gate.compare(a, b, max_regression, old_label=str(old), new_label=str(new))
        click.echo(markdown.diff_table(decision))
        return gate.exit_code(b.verdict, decision)

    with _signals_as_interrupts():
        sys.exit(_run_guarded(run, say, debug))


def _run_guarded(fn: Any, say: Progress, debug: bool, reraise_interrupt: bool = False) -> int:
    """Run ``fn``; every way it can end becomes one message on stderr and an exit code.

    A FjmError: its message and code. An interrupt (Ctrl-C, SIGTERM): exit 3, and nothing of
    the run is written (the certificate set is swapped in only when complete). Any other
    exception is a bug in the tool, never a verdict: exit 3, one line naming the stage, and
    the traceback with --debug.
    """
    try:
        return int(fn())
    except FjmError as exc:
        say.done()
        where = (f" in stage '{say.stage}'" if exc.exit_code == EXIT_INCOMPLETE
                 and say.stage not in ("start", "spec", "outputs", "command line") else "")
        _stderr(f"fjm-verify: error{where}: {exc}")
        return exc.exit_code
    except KeyboardInterrupt as exc:
        from .progress import undelivered

        undelivered.clear()         # it stops the run: delivered
        if reraise_interrupt:
            raise
        say.done()
        what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        _stderr(f"fjm-verify: {what}: no certificate set was left half-written (an "
                "unfinished one is never swapped in; the earlier set stays as it was)")
        return EXIT_INCOMPLETE
    except Exception as exc:  # noqa: BLE001 - the last line of defence: a bug, not a verdict
        say.done()
        if debug:
            try:
                traceback.print_exc(file=sys.stderr)
            except (OSError, ValueError):
                pass
        text = str(exc).splitlines()[0] if str(exc) else ""
        _stderr(f"fjm-verify: internal error in stage '{say.stage}': "
                f"{type(exc).__name__}{': ' + text[:300] if text else ''} (a bug in "
                "fjm-verify, not a verdict on the design; "
                + ("traceback above)" if debug else "--debug prints the traceback)"))
        return EXIT_INCOMPLETE


SWEEP_EXIT_HELP = """
\b
Exit codes:
  0  every variant certified (or at least --require-fraction of them)
  1  a variant not certified, invalid or failed (the summary says which and why)
  2  invalid base spec or usage, before any work
  3  could not complete (interrupted: every completed variant's certificate and the summary
     of them stay consistent; rerun the same command to resume)
"""


@main.command("sweep", epilog=SWEEP_EXIT_HELP)
@click.argument("spec_path", metavar="SPEC", type=_PathArg(dir_okay=False, path_type=Path))
@click.option("--vary", "vary", multiple=True, required=True, metavar="FIELD=VALUES",
              help="A spec field and its values: a list 'controller.eps1=0.5,1,2', a grid "
                   "'robot.links[1].joint.stiffness.nominal=0.8:1.2:5' (5 values), or a range "
                   "'controller.eps2=0.5:2' for --samples. Repeat for a grid over several "
                   "fields (docs/sweep.md).")
@click.option("--samples", type=click.IntRange(min=1, max=10_000), default=None,
              help="A seeded random design of this many variants instead of the grid "
                   "(ranges drawn uniformly, lists among their values).")
@click.option("--design-seed", "design_seed", type=click.IntRange(min=0, max=_MAX_SEED),
              default=0, show_default=True, help="Seed of the --samples design.")
@click.option("--out", "out_dir", type=_PathArg(file_okay=False, path_type=Path), default=None,
              help="Folder of the sweep [default: reports/<spec name>-sweep/]; each variant's "
                   "certificate set in DIR/<variant id>/, the summary in DIR/sweep.json, "
                   "sweep.html and sweep.md.")
@click.option("--workers", type=click.IntRange(min=1, max=1024), default=None,
              help="Worker processes of the local Dask cluster [default: the cores].")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Submit to the Dask scheduler at ADDRESS (e.g. tcp://10.0.0.5:8786) "
                   "instead of starting a local cluster.")
@click.option("--serial", is_flag=True, help="Run every variant in this process (no Dask).")
@click.option("--quick", is_flag=True, help="Each variant with --quick's sample counts.")
@click.option("--simulate/--no-simulate", "simulate", default=True, show_default=True,
              help="Run each variant's worst-case simulation.")
@click.option("--format", "formats", type=click.Choice(["json", "html"]), multiple=True,
              default=("json", "html"), show_default=True,
              help="Formats of each variant's certificate.")
@click.option("--require-fraction", "require_fraction", type=click.FloatRange(0.0, 1.0),
              default=1.0, show_default=True,
              help="Exit 0 when at least this fraction of the variants is certified "
                   "(1: every one, the default; --require-all).")
@click.option("--require-all", "require_all", is_flag=True,
              help="Exit 0 only when every variant is certified (the default).")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
@click.option("--debug", is_flag=True, help=_DEBUG_HELP)
def sweep_cmd(spec_path: Path, vary: tuple[str, ...], samples: int | None, design_seed: int,
              out_dir: Path | None, workers: int | None, scheduler: str | None, serial: bool,
              quick: bool, simulate: bool, formats: tuple[str, ...], require_fraction: float,
              require_all: bool, quiet: bool, debug: bool) -> None:
    """Verify SPEC for every combination of the --vary values; summarise the verdicts.

    Each variant's certificate is written under DIR/<variant id>/ as it completes (the id is a
    hash of the variant's spec); a rerun skips the variants already complete. A variant whose
    spec becomes invalid is recorded as invalid, not an error of the sweep.
    \f

    (click shows the help text above the form feed only.)

    Parameters
    ----------
    spec_path
        The base spec (``SPEC``).
    vary
        ``--vary``: FIELD=VALUES, one per field (docs/sweep.md).
    samples, design_seed
        ``--samples``, ``--design-seed``: a random design instead of the grid.
    out_dir
        ``--out``: the sweep's folder; None: ``reports/<spec name>-sweep/``.
    workers, scheduler, serial
        Where the variants run: a LocalCluster of ``workers`` (None: the cores), the Dask
        scheduler at ``scheduler``, or this process (``serial``).
    quick, simulate
        ``--quick``, ``--simulate/--no-simulate`` for every variant.
    formats
        ``--format``: each variant's certificate formats (json always).
    require_fraction, require_all
        The exit code's rule: the fraction of variants that must be certified.
    quiet
        ``--quiet``: no progress on stderr.
    debug
        ``--debug``: the traceback of an internal error.
    """
    say = Progress(quiet)

    def run() -> int:
        from datetime import UTC, datetime

        from . import sweep as sw
        from .spec import load_spec
        from .spec.yaml_reader import _compose

        if serial and (workers is not None or scheduler is not None):
            raise UsageError("--serial runs in this process: it excludes --workers and "
                             "--scheduler")
        if workers is not None and scheduler is not None:
            raise UsageError("--workers starts a local cluster: it excludes --scheduler")
        if require_all and require_fraction != 1.0:
            raise UsageError("--require-all and --require-fraction contradict each other")
        if not math.isfinite(require_fraction):
            raise UsageError(f"--require-fraction: expected a number in [0, 1], got "
                             f"{require_fraction}")
        say("spec: reading the base spec")
        base_spec = load_spec(spec_path)
        varies = [sw.parse_vary(v) for v in vary]
        data, _ = _compose(spec_path.read_text(encoding="utf-8-sig"), str(spec_path))
        todo = sw.variants(data, varies, samples, design_seed,
                           run={"quick": quick, "simulate": simulate})
        absolute = str(spec_path.resolve())        # a URDF is found from any worker's cwd
        sw.check_fields(todo, absolute, varies)
        out = out_dir or Path("reports") / f"{base_spec.name}-sweep"
        probe_folder(out, "--out")
        options = sw.SweepOptions(quick=quick, simulate=simulate,
                                  formats=tuple(dict.fromkeys(("json", *formats))),
                                  workers=workers or 0, scheduler=scheduler, serial=serial)
        header = {"spec": str(spec_path), "spec_sha256": base_spec.sha256,
                  "fields": [v.field for v in varies],
                  "vary": [{"field": v.field, "values": list(v.values)} for v in varies],
                  "samples": samples, "design_seed": design_seed if samples else None,
                  "quick": quick, "simulate": simulate, "formats": list(options.formats)}
        say(f"sweep: {len(todo)} variant(s) of {spec_path} into {out}")
        stamp = datetime.now(UTC).replace(microsecond=0).isoformat()
        outcomes = sw.run_sweep(absolute, data, todo, out, options, stamp, say, header)
        say.done()
        certified = sum(o.status == "certified" for o in outcomes)
        from .sweep_report import markdown

        click.echo(markdown(json.loads((out / "sweep.json").read_text(encoding="utf-8")),
                            terminal=True))
        click.echo(f"sweep: {certified} of {len(todo)} variants certified; summary "
                   f"{out / 'sweep.json'}, {out / 'sweep.html'}")
        need = 1.0 if require_all else require_fraction
        return 0 if todo and certified >= need * len(todo) - 1e-12 else 1

    with _signals_as_interrupts():
        sys.exit(_run_guarded(run, say, debug))


DESIGN_EXIT_HELP = """
\b
Exit codes:
  0  the chosen design is certified (DIR/design.yaml and its certificate set)
  1  no design: proven impossible (Assumption 2 as checked), or none found within the
     budgets (the reason names the binding condition and its number;
     DIR/design_search.json), or the chosen design's full verification did not
     certify it
  2  invalid spec or usage, before any work
  3  could not complete (interrupted, internal error)
"""


@main.command("design", epilog=DESIGN_EXIT_HELP)
@click.argument("spec_path", metavar="SPEC", type=_PathArg(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=_PathArg(file_okay=False, path_type=Path), default=None,
              help="Folder of the design [default: reports/<spec file's stem>-design/]: "
                   "design.yaml and its certificate set.")
@click.option("--target-radius", "target_radius", type=click.FloatRange(min=0.0, min_open=True),
              default=None, help="Choose the design with the smallest simulated peak torque "
                                 "whose d_z is at most this [default: the smallest d_z].")
@click.option("--structure", type=click.Choice(["computed-torque+robust", "robust-only"]),
              default=None, help="The controller structure to design [default: the spec's "
                                 "controller.structure, else computed-torque+robust].")
@click.option("--seed", type=click.IntRange(min=0, max=_MAX_SEED), default=None,
              help="Seed of every random draw, 0 to 10^12 (as the spec's "
                   "verification.seed) [default: the spec's verification.seed].")
@click.option("--quick", is_flag=True,
              help="The chosen design's full verification at --quick's sample counts.")
@click.option("--format", "formats", type=click.Choice(["json", "html", "pdf"]), multiple=True,
              default=("json", "html", "pdf"), show_default=True,
              help="Certificate formats of the chosen design (repeatable).")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
@click.option("--debug", is_flag=True, help=_DEBUG_HELP)
def design_cmd(spec_path: Path, out_dir: Path | None, target_radius: float | None,
               structure: str | None, seed: int | None, quick: bool,
               formats: tuple[str, ...],
               quiet: bool, debug: bool) -> None:
    """Search a controller the theorem certifies for SPEC's robot, uncertainty and sets.

    SPEC's controller section may be partial or absent (setpoint and
    region.operating.z_radius are needed; the gains it gives are used, none: searched).
    The search (docs/design.md): the nominal model minimising rho_E1, Q2, the operating
    radius and the boundary layers, each candidate through the analytic stages and a quick
    worst-case search; the chosen design is written as DIR/design.yaml and verified by the
    full pipeline, its certificate holding the whole search.
    \f

    Parameters
    ----------
    spec_path, out_dir, target_radius, structure, seed, quick, formats, quiet, debug
        SPEC and the options of the same names (``--out`` None:
        ``reports/<spec file's stem>-design/``).
    """
    say = Progress(quiet)
    if not debug:
        warnings.filterwarnings("ignore", category=RuntimeWarning)

    def run() -> int:
        from .design import DesignOptions
        from .design.command import run as run_design

        out = out_dir or Path("reports") / f"{spec_path.stem}-design"
        return run_design(spec_path, out, DesignOptions(structure=structure,
                                                        target_radius=target_radius,
                                                        seed=seed),
                          quick, tuple(dict.fromkeys(("json", *formats))), say)

    with _signals_as_interrupts():
        sys.exit(_run_guarded(run, say, debug))


@main.command("schema")
@click.option("--certificate", "certificate", is_flag=True,
              help="Print the JSON Schema of certificate.json instead (schema "
                   "fjm-verify/certificate/3, docs/certificate.md).")
def schema_cmd(certificate: bool) -> None:
    """Print the JSON Schema of the spec format, or of certificate.json (--certificate).

    The spec's schema is for editors (completion and type checks while writing a spec); the
    certificate's, for tools that read certificate.json.
    """
    if certificate:
        from .results import certificate_schema

        click.echo(json.dumps(certificate_schema(), indent=2))
        return
    from .spec import json_schema

    click.echo(json.dumps(json_schema(), indent=2))

