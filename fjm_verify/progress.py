"""The command line's progress reporter: what each stage is doing on stderr (a redrawn status
line on a terminal, plain ``fjm-verify: ...`` lines otherwise, nothing with --quiet), and the
wall time of each stage for ``--timings`` (never in the certificate).
"""

from __future__ import annotations

import shutil
import signal
import sys
import time

import click

#: Progress prefixes of steps inside a stage (the integrator reports within the search and
#: the comparison): they neither start a stage nor take its time.
_SUBSTAGES = frozenset({"integrate"})


undelivered: list[int] = []
"""Signals (SIGINT, SIGTERM) the command line's handlers raised as an interrupt that has not
been seen to stop the run. An exception raised inside a C callback is printed and dropped
(llvmlite's, while numba loads a cached kernel: "Exception ignored on calling ctypes callback
function"), and the run would go on to its end; the next stage raises it again
(:meth:`Progress.__call__`), and the handling of the interrupt (``cli._run_guarded``) clears
it. Only stage messages raise, and no cleanup path sends one."""


def interrupt_raised(signum: int) -> None:
    """Note that the handler of ``signum`` raises its interrupt now (see :data:`undelivered`).

    Parameters
    ----------
    signum
        The signal.
    """
    undelivered.append(signum)


class Progress:
    """Progress on stderr: a redrawn status line on a terminal, plain lines otherwise
    (CI logs, pipes), nothing with --quiet."""

    def __init__(self, quiet: bool) -> None:
        from .report.github import progress_enabled

        self.quiet = quiet
        self.live = not quiet and progress_enabled(sys.stderr)
        self.start = time.perf_counter()
        self.drawn = False
        self.stage = "start"
        """The stage of the last message (its text before ':'), named by an internal error."""
        self.seconds: dict[str, float] = {}
        """Wall time per stage (--timings; never in the certificate)."""
        self.since = self.start

    def __call__(self, msg: str) -> None:
        head, sep, _ = msg.partition(":")
        if sep and len(head) <= 40 and head not in _SUBSTAGES:
            if undelivered:     # an interrupt that a C callback swallowed: raised here again
                from .errors import Terminated

                signum = undelivered.pop()
                undelivered.clear()
                raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
            self.enter(head)
        if self.quiet:
            return
        try:
            if self.live:
                width = shutil.get_terminal_size((100, 20)).columns
                line = f"[{time.perf_counter() - self.start:6.1f} s] {msg}"[: max(width - 1, 20)]
                sys.stderr.write("\r\033[K" + line)
                sys.stderr.flush()
                self.drawn = True
            else:
                click.echo(f"fjm-verify: {msg}", err=True)
        except (OSError, ValueError):   # stderr closed (a pipe whose reader left): go quiet
            self.quiet, self.drawn = True, False

    def enter(self, stage: str) -> None:
        """Start ``stage``, charging the time since the last change to the one before."""
        now = time.perf_counter()
        self.seconds[self.stage] = self.seconds.get(self.stage, 0.0) + now - self.since
        self.stage, self.since = stage, now

    def timings(self) -> str:
        """The per-stage wall-time table (--timings), stages in the order first entered."""
        self.enter(self.stage)
        total = sum(self.seconds.values()) or 1.0
        width = max([len(k) for k in self.seconds] + [5])
        lines = [f"{'stage':<{width}}  {'seconds':>8}  {'share':>6}"]
        lines += [f"{k:<{width}}  {v:8.2f}  {v / total:6.1%}" for k, v in self.seconds.items()
                  if v >= 0.005]
        lines.append(f"{'total':<{width}}  {total:8.2f}")
        return "\n".join(lines)

    def done(self) -> None:
        if self.drawn:
            self.drawn = False
            try:
                sys.stderr.write("\r\033[K")
                sys.stderr.flush()
            except (OSError, ValueError):
                self.quiet = True


__all__ = ["Progress"]
