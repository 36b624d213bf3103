"""Independent stages in a second process while the pipeline goes on.

The nominal repair (a Nelder-Mead search and its proof) and the section V comparison (its own
integrations) depend on nothing the stages after them compute, so on a machine with two or
more cores they run in a worker process meanwhile. Nothing about the result changes: the
worker runs the same function on the same (pickled) inputs, and any failure of the mechanism
or of the computation in the worker (pickling, a crash, an exception) makes the parent compute
it again in-process, so errors, tracebacks and exit codes are exactly those of a serial run.

``FJM_VERIFY_JOBS=1`` (or a machine with one core) runs everything in-process; the default is
the number of cores the process may use.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any, Generic, TypeVar

T = TypeVar("T")

_ENV = "FJM_VERIFY_JOBS"


def jobs() -> int:
    """How many processes a run may use: ``FJM_VERIFY_JOBS`` when set to a positive integer,
    else the cores this process may run on."""
    raw = os.environ.get(_ENV, "").strip()
    if raw.isdigit() and int(raw) >= 1:
        return int(raw)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _work(conn: Connection, fn: Callable[..., Any], args: tuple[Any, ...],
          kwargs: dict[str, Any]) -> None:
    """The worker: compute, send ("ok", value), or ("failed", None) on any exception (the
    parent then computes it itself and meets the error there)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent handles the interrupt
    try:
        value = fn(*args, **kwargs)
        conn.send(("ok", value))
    except BaseException:   # noqa: BLE001 - every failure means: parent, do it yourself
        try:
            conn.send(("failed", None))
        except (OSError, ValueError):
            pass
    finally:
        conn.close()


def _work_later(conn: Connection, fn: Callable[..., Any], imports: tuple[str, ...]) -> None:
    """A worker started ahead of its input: import what ``fn`` needs while the parent works,
    then wait for ("run", args, kwargs) and answer as :func:`_work` does."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import importlib

        for name in imports:
            try:
                importlib.import_module(name)
            except Exception:   # noqa: BLE001 - fn meets it again, or the parent does
                pass
        msg = conn.recv()
    except (EOFError, OSError):
        conn.close()
        return
    if msg[0] == "run":
        _work(conn, fn, msg[1], msg[2])
    else:
        conn.close()


class Pending(Generic[T]):
    """``fn(*args, **kwargs)``, started in a worker process when the run may use two, else
    computed when :meth:`result` is first asked for."""

    def __init__(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> None:
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self._conn: Connection | None = None
        self._proc: Any = None
        self.in_worker = False
        """Whether a worker process computes it."""
        self._start(_work, (fn, args, kwargs), duplex=False)

    def _start(self, target: Callable[..., None], args: tuple[Any, ...], duplex: bool) -> None:
        """A spawned daemon worker running ``target(connection, *args)``, when the run may
        use two processes; nothing (the value is computed in-process later) otherwise or
        when it cannot start."""
        if jobs() < 2:
            return
        try:
            ctx = multiprocessing.get_context("spawn")
            parent, child = ctx.Pipe(duplex=duplex)
            proc = ctx.Process(target=target, args=(child, *args), daemon=True,
                               name=f"fjm-verify {getattr(self._fn, '__name__', 'stage')}")
            proc.start()
            child.close()
        except Exception:   # noqa: BLE001 - no worker: compute in-process later
            return
        self._conn, self._proc, self.in_worker = parent, proc, True

    @classmethod
    def later(cls, fn: Callable[..., T], imports: tuple[str, ...] = ()) -> Pending[T]:
        """A worker started now for ``fn``, its arguments given later by :meth:`submit`; it
        imports ``imports`` meanwhile (so their start-up is off the critical path).

        Parameters
        ----------
        fn
            A module-level function (the worker imports it by name).
        imports
            Modules the worker imports while it waits.

        Returns
        -------
        Pending
            Submit its arguments with :meth:`submit`; :meth:`cancel` when not needed.
        """
        self: Pending[T] = cls.__new__(cls)
        self._fn, self._args, self._kwargs = fn, (), {}
        self._conn, self._proc, self.in_worker = None, None, False
        self._start(_work_later, (fn, imports), duplex=True)
        return self

    def submit(self, *args: Any, **kwargs: Any) -> None:
        """The arguments of a :meth:`later` worker's function (sent to the worker; kept for
        the in-process fallback)."""
        self._args, self._kwargs = args, kwargs
        if self._conn is not None:
            try:
                self._conn.send(("run", args, kwargs))
            except Exception:   # noqa: BLE001 - unpicklable or gone: compute in-process
                self.cancel()

    def result(self) -> T:
        """The value: the worker's when it delivered one, else computed here."""
        if self._conn is not None:
            conn, self._conn = self._conn, None
            try:
                status, value = conn.recv()
            except (EOFError, OSError):
                status, value = "failed", None
            finally:
                conn.close()
                self._proc.join(timeout=5.0)
                if self._proc.is_alive():
                    self._proc.terminate()
            if status == "ok":
                return value
        return self._fn(*self._args, **self._kwargs)

    def cancel(self) -> None:
        """Stop the worker, if any (its result is not needed)."""
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5.0)
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self.in_worker = False
