"""``python -m fjm_verify`` and the ``fjm-verify`` console script run the command line.

:func:`run` is the process's entry point: :func:`fjm_verify.cli.main`, then an exit that
skips the interpreter's teardown of its modules (about 0.5 s after a run: mostly the numba
kernels' compiled code being freed one object at a time; nothing of it is needed once the
process ends). What a normal exit does that matters still happens first: the standard
streams are flushed and the ``atexit`` handlers run (logging's among them). Everything the
run writes is written and closed before :func:`~fjm_verify.cli.main` returns; the worker
process is stopped by then too.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
from types import FrameType


def _code(exc: SystemExit) -> int:
    """The exit status ``sys.exit`` would give for ``exc`` (a message is printed)."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code & 0xFF
    print(exc.code, file=sys.stderr)
    return 1


def _flushed() -> bool:
    """Flush stdout and stderr (a stream that is closed, None, is skipped); whether every
    open one took its output."""
    ok = True
    for stream in (sys.stdout, sys.stderr):
        if stream is None:
            continue
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe, a closed file
            ok = False
    return ok


#: Signals received by this process (SIGINT, SIGTERM), whoever handled them.
_received: list[int] = []


def _record(signum: int, frame: FrameType | None) -> None:
    """Record the signal (the run ends with exit 3)."""
    _received.append(signum)


def _on_signal(signum: int, frame: FrameType | None) -> None:
    """Record the signal and interrupt: a KeyboardInterrupt, the exception the run's own
    handling (``fjm_verify.cli``) turns into exit 3 and cleans up after."""
    _record(signum, frame)
    progress = sys.modules.get("fjm_verify.progress")
    if progress is not None:     # raised again at the next stage if a C callback drops it
        progress.interrupt_raised(signum)
    raise KeyboardInterrupt


def _output_lost(code: int) -> int:
    """3 when stdout's reader left before the run's output was delivered and the status
    would have been 0; click's own answer to a broken pipe (exit 1, the code of NOT
    CERTIFIED, with stdout swapped for a wrapper that swallows the rest) is 3 whatever the
    run was: no verdict was delivered."""
    console = sys.modules.get("fjm_verify.console")   # imported by then, unless that failed
    # by its name (click 8.5 calls it _PacifyFlushWrapper and warns on any use of the old
    # public name, which would print a DeprecationWarning on every run); a test holds it
    if type(sys.stdout).__name__.lstrip("_") == "PacifyFlushWrapper":
        return 3
    if getattr(console, "stdout_lost", False):
        return code or 3
    return code


def run() -> None:
    """Run the command line, then end the process at once with its exit status.

    A run whose output could not be delivered at the end (a pipe closed before its last
    line) exits with 3, the status of an output error, where it would have exited with 0;
    another status stands. Ctrl-C and SIGTERM give 3 (interrupted) wherever they arrive:
    the handlers are set before anything heavy is imported, an interrupt during the imports
    or Click's parsing (Click says "Aborted!" and exits with 1) is mapped to 3 too."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    try:
        from .cli import main

        main()
        code = _output_lost(0)
    except SystemExit as exc:
        code = _output_lost(_code(exc))
    except KeyboardInterrupt:
        print("fjm-verify: interrupted; the run did not complete (exit 3)", file=sys.stderr)
        code = 3
    # The run is over: a signal from here on is recorded (exit 3), not raised into the
    # atexit handlers (which would skip the rest of one) or the final flush.
    signal.signal(signal.SIGINT, _record)
    signal.signal(signal.SIGTERM, _record)
    atexit._run_exitfuncs()         # what the interpreter would run at exit
    if _received and code != 3:     # Click's "Aborted!" (exit 1) on an early Ctrl-C
        print("fjm-verify: interrupted; the run did not complete (exit 3)", file=sys.stderr)
    if _received:
        code = 3                    # interrupted: never a verdict
    if not _flushed():
        code = code or 3
    os._exit(code)


if __name__ == "__main__":  # only when run, never when imported
    run()
