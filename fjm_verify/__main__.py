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
import sys

from .cli import main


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


def run() -> None:
    """Run the command line, then end the process at once with its exit status.

    A run whose output could not be delivered at the end (a pipe closed before its last
    line) exits with 3, the status of an output error, where it would have exited with 0;
    another status stands."""
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = _code(exc)
    try:
        atexit._run_exitfuncs()     # what the interpreter would run at exit
    except KeyboardInterrupt:       # during the handlers: the run is over all the same
        code = code or 3
    if not _flushed():
        code = code or 3
    os._exit(code)


if __name__ == "__main__":  # only when run, never when imported
    run()
