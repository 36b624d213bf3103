"""The worst-case search's batches in chunks, on a Dask cluster when one is given
(``fjm-verify SPEC --scheduler`` / ``--dask-workers``).

A batch of more than :data:`CHUNK` scenarios is integrated as consecutive chunks of
:data:`CHUNK` scenarios, with or without a cluster: the chunks depend only on the scenario
count, so the certificate is the same byte for byte whatever the number of workers, or none
(the batched integrator gives each scenario its own step, but numpy's vectorised reductions
may round a row differently at another position in a larger batch, so the chunks are fixed,
not chosen per cluster). With a Dask client set (:func:`using`) the chunks run on the cluster
and are joined in order. The default search (batches of 192 and 64 scenarios) is one chunk
each.
"""

from __future__ import annotations

import contextlib
import dataclasses
import pickle
from collections.abc import Iterator
from typing import Any

import numpy as np

from .core import IntegratorInfo, Scenarios, Trajectories
from .core import simulate as _simulate

#: Scenarios per chunk (and per task on a cluster): larger than the default search's batches,
#: large enough that a task's integration outweighs its transport.
CHUNK = 256

_client: Any = None


@contextlib.contextmanager
def using(client: Any) -> Iterator[None]:
    """Within the block, :func:`simulate` sends large batches to ``client`` (a
    ``distributed.Client``).

    Parameters
    ----------
    client
        The Dask client, or None (everything in this process).

    Yields
    ------
    None
    """
    global _client
    saved, _client = _client, client
    try:
        yield
    finally:
        _client = saved


def _concat(parts: list[Trajectories], scenarios: Scenarios) -> Trajectories:
    """The trajectories of consecutive chunks as one batch (the work summed, the lock-step
    iterations the longest chunk's, the wall time the chunks' sum)."""
    first = parts[0]

    def cat(name: str) -> Any:
        vals = [getattr(p, name) for p in parts]
        return None if vals[0] is None else np.concatenate(vals)

    info = first.integrator
    return Trajectories(
        t=first.t, q=cat("q"), dq=cat("dq"), theta=cat("theta"), dtheta=cat("dtheta"),
        u=cat("u"), ddq=cat("ddq"), z=cat("z"), V=cat("V"),
        status=tuple(s for p in parts for s in p.status), t_end=cat("t_end"),
        steps=cat("steps"), rejected=cat("rejected"),
        integrator=IntegratorInfo(info.method, info.options, info.outputs,
                                  sum(p.integrator.wall for p in parts),
                                  sum(p.integrator.rhs_rows for p in parts),
                                  max(p.integrator.iterations for p in parts)),
        controllers=tuple(c for p in parts for c in p.controllers),
        information=first.information, scenarios=scenarios)


def simulate(spec: Any, scenarios: Scenarios, controller: Any, **kwargs: Any) -> Trajectories:
    """:func:`fjm_verify.simulate.core.simulate` in chunks of :data:`CHUNK` scenarios, on the
    cluster when one is set (same arguments; the same result with or without a cluster).

    Parameters
    ----------
    spec, scenarios, controller
        As for :func:`fjm_verify.simulate.core.simulate`.
    **kwargs
        Its keyword arguments (``progress`` is dropped on the cluster). With ``pilot``, the
        first chunk (which holds the pilot) runs first, and the others only if no scenario
        of it ended ``stopped``: else they are ``stopped`` too, never started.

    Returns
    -------
    Trajectories
        In the order of ``scenarios``.
    """
    client = _client
    if scenarios.count <= CHUNK:
        return _simulate(spec, scenarios, controller, **kwargs)
    spans = [np.arange(a, min(a + CHUNK, scenarios.count))
             for a in range(0, scenarios.count, CHUNK)]
    chunks = [scenarios.take(r) for r in spans]
    assign = kwargs.pop("assign", None)
    pilot = int(kwargs.pop("pilot", 0))
    if pilot > 0:
        # the pilot is in the first chunk: the others start only if it was resolved
        if assign is not None:
            raise ValueError("simulate: a pilot is for one controller's batch, not with assign")
        head = simulate(spec, chunks[0], controller, **kwargs, pilot=pilot)
        if "stopped" in head.status:
            return _concat([head, *(_stopped(head, c) for c in chunks[1:])], scenarios)
        opts = kwargs.get("options")
        if opts is not None and opts.time_limit is not None:   # one budget for the batch
            kwargs["options"] = dataclasses.replace(
                opts, time_limit=max(0.0, opts.time_limit - head.integrator.wall))
        rest = simulate(spec, scenarios.take(np.arange(CHUNK, scenarios.count)), controller,
                        **kwargs)
        return _concat([head, rest], scenarios)

    def part(r: Any) -> dict[str, Any]:   # a mixed batch's controller per scenario, sliced
        return {} if assign is None else {"assign": np.asarray(assign)[r]}

    if client is None:
        return _concat([_simulate(spec, c, controller, **kwargs, **part(r))
                        for c, r in zip(chunks, spans, strict=True)], scenarios)
    kwargs = {k: v for k, v in kwargs.items() if k != "progress"}
    # one pickle: the controller's model stays the plant's model on the worker (the compiled
    # closed loop checks that they share their chain; Dask would pickle a tuple's items apart)
    shared = client.scatter([pickle.dumps((spec, controller, kwargs.get("model")))],
                            broadcast=True)[0]
    kw = {k: v for k, v in kwargs.items() if k != "model"}
    futures = [client.submit(_chunk, shared, c, {**kw, **part(r)}, pure=False, retries=2)
               for c, r in zip(chunks, spans, strict=True)]
    try:
        parts = client.gather(futures)
    except BaseException:      # an interrupt: nothing of the search is needed any more
        client.cancel(futures)
        raise
    return _concat(list(parts), scenarios)


def _stopped(like: Trajectories, scenarios: Scenarios) -> Trajectories:
    """Trajectories of ``scenarios`` that were never started (status ``stopped``: held back
    behind an unresolved pilot), shaped like ``like``'s: NaN after the initial state."""
    s_count, t_count = scenarios.count, like.t.size

    def nan(a: Any) -> Any:
        return None if a is None else np.full((s_count, t_count, *a.shape[2:]), np.nan)

    n = like.q.shape[2]
    x0 = scenarios.x0
    q, dq, theta, dtheta = (nan(like.q) for _ in range(4))
    for arr, k in ((q, 0), (dq, 1), (theta, 2), (dtheta, 3)):
        arr[:, 0] = x0[:, k * n:(k + 1) * n]
    return Trajectories(
        t=like.t, q=q, dq=dq, theta=theta, dtheta=dtheta, u=nan(like.u), ddq=nan(like.ddq),
        z=nan(like.z), V=nan(like.V), status=("stopped",) * s_count,
        t_end=np.full(s_count, like.t[0]), steps=np.zeros(s_count, dtype=np.int64),
        rejected=np.zeros(s_count, dtype=np.int64),
        integrator=dataclasses.replace(like.integrator, wall=0.0, rhs_rows=0, iterations=0),
        controllers=(like.controllers[0],) * s_count, information=like.information,
        scenarios=scenarios)


def _chunk(shared: bytes, scenarios: Scenarios, kwargs: dict[str, Any]) -> Trajectories:
    """One chunk, on a worker: ``shared`` is the pickle of (spec, controller, model)."""
    spec, controller, model = pickle.loads(shared)
    return _simulate(spec, scenarios, controller, model=model, **kwargs)
