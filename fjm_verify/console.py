"""The command line's own lines on stdout and stderr, kept going when a stream is closed.

A pipe whose reader left (``fjm-verify SPEC | head``) must not end a run half-way: its files
are still written and the exit code says what happened (``fjm_verify.__main__``).
"""

from __future__ import annotations

import click

#: Set when a line for stdout could not be written (a pipe whose reader left): the run
#: goes on, writes its files, and ``fjm_verify.__main__`` exits 3 where it would exit 0.
stdout_lost = False


def stdout(text: object) -> None:
    """A line on stdout; none once stdout is closed (recorded in :data:`stdout_lost`, so
    that the CI outputs after it are still written and the exit code says so)."""
    global stdout_lost
    if stdout_lost:
        return
    try:
        click.echo(text)
    except (OSError, ValueError):
        stdout_lost = True


def stderr(text: str) -> None:
    """A line on stderr; none when stderr is closed (a pipe whose reader left): the exit
    code still says what happened (click would make any failed write exit 1)."""
    try:
        click.echo(text, err=True)
    except (OSError, ValueError):
        pass
