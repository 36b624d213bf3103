"""The second process (fjm_verify.background): the same values as in-process, in both modes
(one shared worker for a run, one worker per job), and every failure of the mechanism or of
the job computed again in the parent, where its error is raised as a serial run raises it."""

from __future__ import annotations

import os
import threading

import pytest

from fjm_verify import background
from fjm_verify.background import Pending


def square(x: int) -> int:
    return x * x


def where(_: int) -> int:
    return os.getpid()


def fails(x: int) -> int:
    if os.environ.get("FJM_TEST_IN_PARENT") == str(os.getpid()):
        raise ValueError(f"failed in the parent with {x}")
    raise RuntimeError("failed in the worker")


def dies(_: int) -> int:
    if os.environ.get("FJM_TEST_IN_PARENT") != str(os.getpid()):
        os._exit(7)       # the worker process disappears mid-job
    return 42


def big(n: int) -> bytes:
    return b"x" * n


def takes_more(x: int) -> tuple[int, int]:
    """A job that takes part of its input while it runs."""
    return x + background.receive("more"), os.getpid()


def kind_of_more() -> tuple[str, int]:
    return type(background.receive("more")).__name__, os.getpid()


def takes_more_then_dies(x: int) -> int:
    more = background.receive("more")
    if os.environ.get("FJM_TEST_IN_PARENT") != str(os.getpid()):
        os._exit(7)
    return x + more


@pytest.fixture(params=["shared", "per-job"])
def mode(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    monkeypatch.setenv("FJM_TEST_IN_PARENT", str(os.getpid()))
    if request.param == "shared":
        assert background.start()
    yield request.param
    background.stop()


def test_values_come_from_a_worker_in_order(mode: str) -> None:
    jobs = [Pending(square, k) for k in range(5)]
    assert all(j.in_worker for j in jobs)
    assert [j.result() for j in jobs] == [0, 1, 4, 9, 16]
    pids = {Pending(where, 0).result() for _ in range(3)}
    assert os.getpid() not in pids
    assert len(pids) == (1 if mode == "shared" else 3)


def test_a_failing_job_is_computed_again_in_the_parent(mode: str) -> None:
    job = Pending(fails, 3)
    with pytest.raises(ValueError, match="failed in the parent with 3"):
        job.result()
    assert Pending(square, 4).result() == 16      # the worker goes on


def test_a_worker_that_dies_mid_job_falls_back_in_process(mode: str) -> None:
    assert Pending(dies, 0).result() == 42
    assert Pending(square, 5).result() == 25      # in-process (shared) or a new worker


def test_unpicklable_arguments_are_computed_in_process(mode: str) -> None:
    lock = threading.Lock()       # cannot be pickled
    job = Pending(where, lock)  # type: ignore[arg-type]
    assert not job.in_worker
    assert job.result() == os.getpid()


def test_large_values_and_arguments_pass_without_deadlock(mode: str) -> None:
    jobs = [Pending(big, 3_000_000) for _ in range(3)]
    blob = b"y" * 5_000_000
    more = Pending(len, blob)
    assert [len(j.result()) for j in jobs] == [3_000_000] * 3
    assert more.result() == 5_000_000


def test_later_and_cancel(mode: str) -> None:
    job = Pending.later(square)
    job.submit(7)
    assert job.result() == 49
    dropped = Pending(square, 8)
    dropped.cancel()
    assert not dropped.in_worker
    assert Pending(square, 9).result() == 81


def test_one_process_computes_everything_in_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FJM_VERIFY_JOBS", "1")
    assert not background.start()
    job = Pending(where, 0)
    assert not job.in_worker and job.result() == os.getpid()


def _boom() -> None:
    raise RuntimeError("cannot be rebuilt here")


class Unloadable:
    """Pickles, but does not unpickle (in the worker or anywhere)."""

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (_boom, ())


def ident(x: object) -> str:
    return type(x).__name__


def test_a_job_that_does_not_unpickle_in_the_worker_is_computed_here(mode: str) -> None:
    job = Pending(ident, Unloadable())
    assert job.result() == "Unloadable"          # not a hang: the worker answers 'failed'
    assert Pending(square, 3).result() == 9


def loaded(name: str) -> bool:
    import sys

    return name in sys.modules


def test_idle_tasks_run_when_no_job_waits_and_their_failures_are_ignored(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """background.start(idle=...): imports and warm-up calls run in the worker between jobs;
    a task that fails (a missing module, a missing or raising function) changes nothing."""
    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    try:
        assert background.start(idle=("no_such_module_here", "colorsys:no_such_function",
                                      "wave", "fractions:Fraction"))
        import time

        assert Pending(square, 2).result() == 4      # the worker is up
        time.sleep(2.0)                    # and idle: its (small) tasks run meanwhile
        assert Pending(loaded, "wave").result() is True
        assert Pending(loaded, "colorsys").result() is True    # imported, its call failed
        assert Pending(loaded, "no_such_module_here").result() is False
        assert Pending(square, 6).result() == 36
    finally:
        background.stop()


_LOG: list[str] = []


def note(what: str) -> None:
    _LOG.append(what)
    if what == "raise":
        raise RuntimeError("an after-job task that fails")


def queues_after(x: int) -> bool:
    """A job that queues work for after itself (two tasks, the first of which fails)."""
    return background.after_job(note, "raise") and background.after_job(note, f"after {x}")


def log() -> list[str]:
    return list(_LOG)


def test_after_job_runs_after_the_reply_and_before_the_next_job(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """background.after_job: in a job of the shared worker, the task runs after the job's
    result is sent and before the next job starts, a failing task changes nothing; in-process
    (and in a worker of its own) nothing is queued."""
    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    try:
        assert background.start()
        first = Pending(queues_after, 1)
        then = Pending(log)
        assert first.result() is True
        assert then.result() == ["raise", "after 1"]
        assert Pending(log).result() == ["raise", "after 1"]     # run once
    finally:
        background.stop()
    assert Pending(queues_after, 2).result() is False          # a worker of its own
    monkeypatch.setenv("FJM_VERIFY_JOBS", "1")
    assert Pending(queues_after, 3).result() is False          # in-process
    assert _LOG == []


def test_a_job_takes_input_sent_while_it_runs(mode: str) -> None:
    """Pending.send / background.receive: in the shared worker the job waits for what the
    parent sends after submitting it; without one (per-job mode has no shared worker for
    ``later``) the job is computed here, from what was sent before the result was asked."""
    job = Pending.later(takes_more)
    job.submit(1)
    job.send("more", 41)
    value, pid = job.result()
    assert value == 42
    assert (pid != os.getpid()) == (mode == "shared")
    again = Pending.later(takes_more)     # the worker goes on; an earlier job's data is gone
    again.submit(2)
    again.send("more", 5)
    assert again.result()[0] == 7


def test_input_sent_to_a_job_reaches_its_fallback(mode: str) -> None:
    job = Pending.later(takes_more_then_dies)
    job.submit(10)
    job.send("more", 5)
    assert job.result() == 15


def test_input_that_cannot_be_sent_makes_the_parent_compute_the_job(mode: str) -> None:
    """An unpicklable input fails the worker's receive at once (not after its timeout), and
    the parent computes the job with the input it kept."""
    import time

    job = Pending.later(kind_of_more)
    job.submit()
    start = time.monotonic()
    job.send("more", threading.Lock())
    kind, pid = job.result()
    assert kind == "lock" and pid == os.getpid()
    assert time.monotonic() - start < 60.0


def test_receive_outside_a_job_or_for_a_key_never_sent_raises() -> None:
    with pytest.raises(LookupError, match="more"):
        background.receive("more")
    job = Pending.later(takes_more)
    job.submit(1)
    with pytest.raises(LookupError, match="nothing was sent under 'more'"):
        job.result()


def test_a_job_with_a_worker_of_its_own_takes_no_input_later(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    job = Pending(square, 3)
    assert job.in_worker
    with pytest.raises(TypeError, match="takes no input later"):
        job.send("more", 1)
    assert job.result() == 9


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
def test_a_worker_waiting_for_input_ends_when_its_parent_is_killed() -> None:
    """A job blocked in receive() (the PDF's, while the parent draws its share) must not
    outlive a parent killed hard (SIGKILL, the OOM killer, a CI timeout): once the pipe
    closes the wait ends and the worker exits (it used to wait out the receive timeout)."""
    import subprocess
    import sys
    import time

    script = ("import os, signal, sys, time\n"
              "from fjm_verify import background\n"
              "assert background.start()\n"
              "job = background.Pending.later(background.receive)\n"
              "job.submit('never sent')\n"
              "print(background._shared._proc.pid, flush=True)\n"
              "time.sleep(1.5)\n"
              "os.kill(os.getpid(), signal.SIGKILL)\n")
    env = dict(os.environ, FJM_VERIFY_JOBS="2")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == -9, proc.stderr[-2000:]
    worker = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 20.0
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(worker), "the worker outlived its killed parent"


@pytest.mark.skipif(os.name != "posix", reason="os.kill with SIGINT ends the process elsewhere")
def test_a_ctrl_c_while_a_worker_starts_is_held_not_lost() -> None:
    """A SIGINT that arrives while a worker is being started is raised when the block ends:
    the run then stops with exit 3 instead of running on (it was lost: the signal went to
    one of numpy's threads while SIGINT was ignored)."""
    import signal
    import time

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        reached = False
        with pytest.raises(KeyboardInterrupt):
            with background.sigint_ignored():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                reached = True        # not interrupted inside the block
        assert reached
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        with background.sigint_ignored():       # nothing held: nothing raised
            pass
    finally:
        signal.signal(signal.SIGINT, old)


def test_a_worker_ignores_sigint_from_its_first_import_of_the_package() -> None:
    """The processes started in the block are told (environment) to ignore SIGINT as soon as
    they import fjm_verify, before their job's modules load; the variable is gone after the
    block and from the worker's own environment."""
    import subprocess
    import sys

    probe = ("import os, signal, fjm_verify; "
             "print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN, "
             "'FJM_VERIFY_WORKER_START' in os.environ)")
    with background.sigint_ignored():
        assert os.environ.get("FJM_VERIFY_WORKER_START") == "1"
        started = subprocess.run([sys.executable, "-c", probe], capture_output=True,
                                 text=True, timeout=60)
    assert "FJM_VERIFY_WORKER_START" not in os.environ
    assert started.stdout.split() == ["True", "False"], started.stderr
    plain = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                           timeout=60)
    import signal

    inherited = str(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)  # a background job's
    assert plain.stdout.split() == [inherited, "False"], plain.stderr
