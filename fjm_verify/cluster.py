"""The Dask cluster of a command: a local one of N worker processes, or an existing one.

Used by ``fjm-verify sweep`` (its variants) and ``fjm-verify SPEC --scheduler`` /
``--dask-workers`` (the search's chunks). A local cluster listens on 127.0.0.1 only (its
dashboard on a free local port); its workers start with SIGINT ignored, so a Ctrl-C at the
terminal reaches the command alone, which stops them, and their warnings (a task cancelled by
that interrupt) are not printed. A Ctrl-C during the cluster's start (a few seconds) is lost.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator
from typing import Any

from .errors import UsageError


@contextlib.contextmanager
def client(scheduler: str | None, workers: int | None, say: Callable[[str], None],
           stage: str) -> Iterator[Any]:
    """A ``distributed.Client``: to the scheduler at ``scheduler``, else of a local cluster of
    ``workers`` processes (None: the cores); closed at the end.

    Parameters
    ----------
    scheduler
        Address of an existing scheduler, or None.
    workers
        Worker processes of the local cluster (one thread each).
    say
        Progress messages.
    stage
        The stage the messages belong to ('sweep', 'search').

    Returns
    -------
    context manager
        Entering it gives the ``distributed.Client``.

    Raises
    ------
    UsageError
        Dask is not installed, or the scheduler cannot be reached within 10 s.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("Dask's 'distributed' package is not installed (pip install "
                         "distributed)") from None
    from .background import sigint_ignored

    cluster = None
    cl = None
    try:
        if scheduler is not None:
            say(f"{stage}: connecting to the Dask scheduler at {scheduler}")
            try:
                cl = Client(scheduler, timeout=10)
            except Exception as exc:  # noqa: BLE001 - any bad address: a usage error
                raise UsageError(f"--scheduler {scheduler}: cannot reach the Dask scheduler: "
                                 f"{type(exc).__name__}: {exc}") from None
        else:
            n = workers or max(1, len(os.sched_getaffinity(0)))
            say(f"{stage}: starting a local Dask cluster of {n} worker process(es)")
            os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
            with sigint_ignored(hold=False):   # the workers start with it ignored
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address="127.0.0.1:0", host="127.0.0.1")
            cl = Client(cluster)
        yield cl
    finally:
        for name in ("distributed", "asyncio", "tornado"):   # no shutdown chatter
            logging.getLogger(name).setLevel(logging.CRITICAL)
        if cl is not None:
            with contextlib.suppress(Exception):
                cl.close(timeout=10)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)
