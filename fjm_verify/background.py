"""Independent stages in a second process while the pipeline goes on.

The nominal repair (a Nelder-Mead search and its proof) and the section V comparison (its own
integrations) depend on nothing the stages after them compute, so on a machine with two or
more cores they run in a worker process meanwhile. Nothing about the result changes: the
worker runs the same function on the same (pickled) inputs, and any failure of the mechanism
or of the computation in the worker (pickling, a crash, an exception) makes the parent compute
it again in-process, so errors, tracebacks and exit codes are exactly those of a serial run.

A job of the shared worker may take part of its input later, while it runs: the parent
sends it (:meth:`Pending.send`; the PDF's job draws some of the figures itself and takes the
others one by one, which the main process draws meanwhile), the job asks for it with
:func:`receive`. In-process (no worker, or its fallback) :func:`receive` returns what the
parent sent before it asked for the result.

``FJM_VERIFY_JOBS=1`` (or a machine with one core) runs everything in-process; the default is
the number of cores the process may use.

A command line that runs several such stages (``fjm-verify SPEC``) starts **one** worker for
the whole run with :func:`start` (it imports what the stages need while the first stages run)
and every :class:`Pending` goes to it, in the order submitted: one process start instead of
one per stage, and the stages in the worker never compete with each other for the second
core. Without :func:`start` (the library used from Python), each :class:`Pending` starts a
worker of its own.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import queue
import signal
import threading
from collections.abc import Callable, Iterator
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


_RECEIVE_TIMEOUT = 120.0
"""Seconds a job waits in :func:`receive` before it fails (the parent then computes it; the
parent sends right after submitting, so only its own drawing time is waited for)."""

# What the shared worker received for its jobs: (job id, key) -> value, the job it runs, the
# jobs it finished (data arriving for them is dropped) and whether the parent is gone (worker
# side); in-process, the data of the job being computed (parent side).
_received: dict[tuple[int, str], Any] = {}
_received_cond = threading.Condition()
_running: int | None = None
_finished: set[int] = set()
_parent_gone = False
_local = threading.local()
_UNREADABLE = object()
"""Stands for input that did not pickle or unpickle: :func:`receive` fails at once."""


_after: list[tuple[Callable[..., Any], tuple[Any, ...]]] = []
"""What the shared worker calls after the job that queued it (:func:`after_job`)."""


def after_job(fn: Callable[..., Any], *args: Any) -> bool:
    """In a job of the run's shared worker: call ``fn(*args)`` right after the job's result
    is sent, before the next job starts (work for a later job of the same process, which
    would otherwise do it itself; the PDF's figures of the comparison). Its failures are
    ignored. Anywhere else (in-process, a worker of its own) nothing is queued.

    Parameters
    ----------
    fn
        The function.
    *args
        Its arguments.

    Returns
    -------
    bool
        Whether it was queued.
    """
    if _running is None:
        return False
    _after.append((fn, args))
    return True


def receive(key: str) -> Any:
    """The value the parent sent under ``key`` (:meth:`Pending.send`) to the job that calls
    this: waits for it in a worker; in-process, what was sent before the result was asked.

    Parameters
    ----------
    key
        The name the parent sends it under.

    Returns
    -------
    Any
        The value.

    Raises
    ------
    LookupError
        In-process, when nothing was sent under ``key``; in a worker, when nothing arrives
        within :data:`_RECEIVE_TIMEOUT` seconds (the job fails; the parent computes it).
    """
    data = getattr(_local, "data", None)
    if data is not None:
        if key not in data:
            raise LookupError(f"nothing was sent under {key!r}")
        return data[key]
    with _received_cond:
        if _running is None or not _received_cond.wait_for(
                lambda: (_running, key) in _received or _parent_gone,
                timeout=_RECEIVE_TIMEOUT):
            raise LookupError(f"nothing was sent under {key!r}")
        value = _received.get((_running, key), _UNREADABLE)
    if value is _UNREADABLE:
        raise LookupError(f"what was sent under {key!r} did not arrive")
    return value


@contextlib.contextmanager
def _sent(data: dict[str, Any]) -> Iterator[None]:
    """:func:`receive` answers from ``data`` while the block runs (a job computed here)."""
    old = getattr(_local, "data", None)
    _local.data = data
    try:
        yield
    finally:
        _local.data = old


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


#: Set while :func:`sigint_ignored` starts processes; ``fjm_verify/__init__.py`` reads it.
_WORKER_START = "FJM_VERIFY_WORKER_START"


@contextlib.contextmanager
def sigint_ignored(hold: bool = True) -> Iterator[None]:
    """Keep a Ctrl-C from the processes started while the block runs: the terminal's Ctrl-C
    is this process's to handle (it stops its workers itself).

    ``hold`` (the run's own workers, which set SIGINT to ignored when they first import
    fjm_verify, told so by an environment variable): a SIGINT meanwhile is held and raised
    here when the block ends, never lost. Not
    ``hold`` (workers started by a library, Dask's): SIGINT is ignored meanwhile, so that
    they start with it ignored (Python keeps an ignored SIGINT across exec); a Ctrl-C within
    the block is then lost (blocking it in this thread would not keep it: the kernel gives a
    signal that this thread blocks to another thread, numpy's for one, which drops it while
    it is ignored)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def keep(signum: int, frame: Any) -> None:
        held.append(signum)

    old = signal.signal(signal.SIGINT, keep if hold else signal.SIG_IGN)
    if hold:   # the processes started ignore SIGINT from their first import of fjm_verify
        os.environ[_WORKER_START] = "1"
    try:
        yield
    finally:
        os.environ.pop(_WORKER_START, None)
        signal.signal(signal.SIGINT, old)
        if held:
            if callable(old):
                old(signal.SIGINT, None)        # KeyboardInterrupt, as the Ctrl-C would
            elif old == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)


def _serve(conn: Connection, imports: tuple[str, ...], idle: tuple[str, ...] = ()) -> None:
    """The shared worker: import ``imports``, then run each ("run", id, fn, args, kwargs) in
    the order received and answer ("ok", id, value) or ("failed", id, None). A thread
    receives meanwhile, so that the parent's sends never wait for a job to finish. The
    ``idle`` tasks run one at a time whenever no job waits (:func:`start`)."""
    global _running
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent handles the interrupt
    inbox: queue.Queue[Any] = queue.Queue()

    def listen() -> None:
        global _parent_gone
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                msg = ("stop",)
            except Exception:   # noqa: BLE001 - a message that does not unpickle
                continue
            if msg[0] == "data":       # ("data", id, key, payload): input of a job
                try:
                    value = pickle.loads(msg[3])
                except Exception:   # noqa: BLE001 - the job's receive fails at once
                    value = _UNREADABLE
                with _received_cond:
                    if msg[1] not in _finished:
                        _received[(msg[1], msg[2])] = value
                        _received_cond.notify_all()
                continue
            inbox.put(msg)
            if msg[0] == "stop":
                with _received_cond:   # a job waiting for input would wait in vain
                    _parent_gone = True
                    _received_cond.notify_all()
                return

    threading.Thread(target=listen, daemon=True).start()
    for name in imports:
        _idle_task(name)
    later = list(idle)
    while True:
        if later and inbox.empty():
            _idle_task(later.pop(0))
            continue
        msg = inbox.get()
        if msg[0] != "run":
            break
        _, jid, payload = msg
        with _received_cond:
            _running = jid
        try:
            fn, args, kwargs = pickle.loads(payload)   # a job that does not unpickle fails
            reply: tuple[Any, ...] = ("ok", jid, fn(*args, **kwargs))
        except BaseException:   # noqa: BLE001 - every failure means: parent, do it yourself
            reply = ("failed", jid, None)
        with _received_cond:
            _running = None
            _finished.add(jid)
            for stale in [k for k in _received if k[0] == jid]:
                del _received[stale]
        try:
            conn.send(reply)
        except Exception:   # noqa: BLE001 - an unpicklable value: the parent computes it
            try:
                conn.send(("failed", jid, None))
            except (OSError, ValueError):
                break
        while _after:
            after, after_args = _after.pop(0)
            try:
                after(*after_args)
            except Exception:   # noqa: BLE001 - see after_job
                pass
    conn.close()


def _idle_task(task: str) -> None:
    """Import a module (``"pkg.mod"``) or call a function of one (``"pkg.mod:fn"``); any
    failure is ignored (the job that needs it meets it again, or the parent does)."""
    import importlib

    name, _, fn = task.partition(":")
    try:
        module = importlib.import_module(name)
        if fn:
            getattr(module, fn)()
    except Exception:   # noqa: BLE001 - see above
        pass


class _Shared:
    """One worker process for a whole run (see the module docstring): jobs by id, results
    collected by a reader thread, so neither side ever waits on the other's pipe."""

    def __init__(self, imports: tuple[str, ...], idle: tuple[str, ...] = ()) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_serve, args=(child, imports, idle), daemon=True,
                                 name="fjm-verify worker")
        with sigint_ignored():     # a Ctrl-C while it imports must not reach it
            self._proc.start()
        child.close()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._results: dict[int, tuple[str, Any]] = {}
        self._dropped: set[int] = set()
        self._next = 0
        self.alive = True
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            try:
                status, jid, value = self._conn.recv()
            except Exception:   # noqa: BLE001 - gone, or a reply that does not unpickle
                break
            with self._cond:
                if jid in self._dropped:
                    self._dropped.discard(jid)
                else:
                    self._results[jid] = (status, value)
                self._cond.notify_all()
        with self._cond:
            self.alive = False
            self._cond.notify_all()

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...],
               kwargs: dict[str, Any]) -> int | None:
        """Send a job; its id, or None when it cannot be sent (compute it in-process)."""
        with self._cond:
            if not self.alive:
                return None
            jid = self._next
            self._next += 1
        try:
            payload = pickle.dumps((fn, args, kwargs))
            with self._send_lock:
                self._conn.send(("run", jid, payload))
        except Exception:   # noqa: BLE001 - unpicklable (nothing was sent) or gone
            return None
        return jid

    def send(self, jid: int, key: str, value: Any) -> None:
        """Send input of a job while it runs (:func:`receive`); nothing when it cannot be
        sent (the job then fails, and the parent computes it)."""
        try:
            payload = pickle.dumps(value)
        except Exception:   # noqa: BLE001 - unpicklable: the job's receive fails at once
            payload = b""
        try:
            with self._send_lock:
                self._conn.send(("data", jid, key, payload))
        except Exception:   # noqa: BLE001 - gone: the parent computes the job itself
            pass

    def wait(self, jid: int) -> tuple[str, Any]:
        """The job's (status, value); ("failed", None) when the worker is gone."""
        with self._cond:
            while jid not in self._results and self.alive:
                self._cond.wait()
            return self._results.pop(jid, ("failed", None))

    def drop(self, jid: int) -> None:
        """Forget a job's result (it is not needed)."""
        with self._cond:
            if self._results.pop(jid, None) is None:
                self._dropped.add(jid)

    def close(self) -> None:
        """Stop the worker (at once: a job still running is not needed any more)."""
        with self._cond:
            self.alive = False
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join(timeout=5.0)
        self._conn.close()


_shared: _Shared | None = None


def start(imports: tuple[str, ...] = (), idle: tuple[str, ...] = ()) -> bool:
    """Start the run's shared worker (when the run may use two processes); it imports
    ``imports`` meanwhile. Every later :class:`Pending` goes to it until :func:`stop`.

    Parameters
    ----------
    imports
        Modules the jobs will need (their import is then off the critical path).
    idle
        Tasks for the worker's idle time, in order: a module to import (``"pkg.mod"``) or a
        function of no argument to call (``"pkg.mod:fn"``, a warm-up). They run one at a
        time, each only when no job waits (a job that arrives during one waits for it to
        end, never longer), so the jobs wait less than behind ``imports``. Their failures
        are ignored.

    Returns
    -------
    bool
        Whether a worker runs.
    """
    global _shared
    if _shared is None and jobs() >= 2:
        try:
            _shared = _Shared(imports, idle)
        except Exception:   # noqa: BLE001 - no worker: everything in-process
            _shared = None
    return _shared is not None


def stop() -> None:
    """Stop the shared worker, if any (a job still running in it is abandoned)."""
    global _shared
    worker, _shared = _shared, None
    if worker is not None:
        worker.close()


class Pending(Generic[T]):
    """``fn(*args, **kwargs)``, started in a worker process when the run may use two, else
    computed when :meth:`result` is first asked for."""

    def __init__(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> None:
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self._data: dict[str, Any] = {}
        self._conn: Connection | None = None
        self._proc: Any = None
        self._job: tuple[_Shared, int] | None = None
        self.in_worker = False
        """Whether a worker process computes it."""
        if _shared is not None:
            self._send(_shared)
        else:
            self._start(_work, (fn, args, kwargs))

    def _send(self, worker: _Shared) -> None:
        jid = worker.submit(self._fn, self._args, self._kwargs)
        if jid is not None:
            self._job, self.in_worker = (worker, jid), True

    def _start(self, target: Callable[..., None], args: tuple[Any, ...]) -> None:
        """A spawned daemon worker running ``target(connection, *args)``, when the run may
        use two processes; nothing (the value is computed in-process later) otherwise or
        when it cannot start."""
        if jobs() < 2:
            return
        try:
            ctx = multiprocessing.get_context("spawn")
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=target, args=(child, *args), daemon=True,
                               name=f"fjm-verify {getattr(self._fn, '__name__', 'stage')}")
            with sigint_ignored():
                proc.start()
            child.close()
        except Exception:   # noqa: BLE001 - no worker: compute in-process later
            return
        self._conn, self._proc, self.in_worker = parent, proc, True

    @classmethod
    def later(cls, fn: Callable[..., T], imports: tuple[str, ...] = ()) -> Pending[T]:
        """``fn``, its arguments given later by :meth:`submit`, for the run's shared worker
        (:func:`start`, which imports what ``fn`` needs meanwhile); without one it is
        computed in-process when :meth:`result` is asked for.

        Parameters
        ----------
        fn
            A module-level function (the worker imports it by name).
        imports
            Unused (kept for callers: the shared worker's :func:`start` takes the imports).

        Returns
        -------
        Pending
            Submit its arguments with :meth:`submit`; :meth:`cancel` when not needed.
        """
        self: Pending[T] = cls.__new__(cls)
        self._fn, self._args, self._kwargs, self._data = fn, (), {}, {}
        self._conn, self._proc, self._job, self.in_worker = None, None, None, False
        self.in_worker = _shared is not None    # sent to the shared worker by submit
        return self

    def submit(self, *args: Any, **kwargs: Any) -> None:
        """The arguments of a :meth:`later` worker's function (sent to the worker; kept for
        the in-process fallback)."""
        self._args, self._kwargs = args, kwargs
        if self.in_worker:
            self.in_worker = False
            if _shared is not None:
                self._send(_shared)

    def send(self, key: str, value: Any) -> None:
        """Input that the job takes while it runs, by ``receive(key)``: sent to the worker
        computing it, and kept for the in-process fallback. Only for a job of the shared
        worker (:meth:`later`) or one computed in-process.

        Parameters
        ----------
        key
            The name the job asks for it by.
        value
            The input (picklable).
        """
        if self._conn is not None:
            raise TypeError("send: a job with a worker of its own takes no input later")
        self._data[key] = value
        if self._job is not None:
            worker, jid = self._job
            worker.send(jid, key, value)

    def _here(self) -> T:
        with _sent(self._data):
            return self._fn(*self._args, **self._kwargs)

    def result(self) -> T:
        """The value: the worker's when it delivered one, else computed here."""
        if self._job is not None:
            (worker, jid), self._job = self._job, None
            status, value = worker.wait(jid)
            if status == "ok":
                return value
            return self._here()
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
        return self._here()

    def cancel(self) -> None:
        """Stop the worker, if any (its result is not needed)."""
        if self._job is not None:
            (worker, jid), self._job = self._job, None
            worker.drop(jid)
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5.0)
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self.in_worker = False
