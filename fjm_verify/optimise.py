"""Local maximisation of a vectorised objective inside a box, for many starts at once.

Shared by the constants (bounds) and the bounding-function checks (bounding): every
objective there is a numpy function of a batch of points, and a call costs far more
than a row. So all starts move together: each iteration evaluates every start's central-
difference gradient in ONE batched call (S (2d + 1) rows), then a trial step along the
normalised gradient (S rows); a start whose trial improves moves and lengthens its step,
the others shorten theirs. Deterministic, no Python loop over starts or samples.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
BatchObjective = Callable[[Array], Array]

#: Central-difference step, in box-scaled coordinates (the box is [0, 1]^d).
GRAD_STEP = 1e-6
#: First trial step, in box-scaled coordinates.
FIRST_STEP = 0.05
#: Steps below this end a start's search.
MIN_STEP = 1e-7


def maximise_batch(fun: BatchObjective, starts: Array, lower: Array, upper: Array, *,
                   iters: int = 40) -> tuple[Array, Array]:
    """Maximise ``fun`` from each row of ``starts`` within [lower, upper].

    Parameters
    ----------
    fun
        Maps points (B, d) to values (B,); non-finite values count as -inf.
    starts
        Start points (S, d), inside the box.
    lower, upper
        The box (d,); coordinates with lower == upper stay fixed.
    iters
        Iterations (each one gradient batch and one trial batch).

    Returns
    -------
    (values, points)
        Per start the best value found (never worse than at the start) and its point.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    x0 = np.atleast_2d(np.asarray(starts, dtype=float))
    s, d = x0.shape
    span = upper - lower
    free = span > 0
    scale = np.where(free, span, 1.0)

    def f(y: Array) -> Array:
        v = np.asarray(fun(lower + y * scale), dtype=float)
        return np.where(np.isfinite(v), v, -np.inf)

    y = np.clip((x0 - lower) / scale, 0.0, 1.0)
    val = f(y)
    step = np.full(s, FIRST_STEP)
    eye = np.eye(d)[free] * GRAD_STEP  # (k, d), k free coordinates
    k = eye.shape[0]
    if k == 0 or s == 0:
        return val, lower + y * scale
    for _ in range(iters):
        active = step > MIN_STEP
        if not active.any():
            break
        yp = np.clip(y[:, None, :] + eye[None], 0.0, 1.0)  # (s, k, d)
        ym = np.clip(y[:, None, :] - eye[None], 0.0, 1.0)
        vals = f(np.concatenate([yp, ym], axis=1).reshape(-1, d)).reshape(s, 2 * k)
        h = np.einsum("skd,kd->sk", yp - ym, eye != 0)
        g = np.zeros((s, d))
        with np.errstate(invalid="ignore", divide="ignore"):
            g[:, free] = np.where(h > 0, (vals[:, :k] - vals[:, k:]) / np.where(h > 0, h, 1), 0)
        g = np.nan_to_num(g, nan=0.0, posinf=0.0, neginf=0.0)
        norm = np.linalg.norm(g, axis=1)
        move = active & (norm > 0)
        direction = g / np.where(norm > 0, norm, 1.0)[:, None]
        trial = np.clip(y + step[:, None] * direction, 0.0, 1.0)
        tv = f(trial)
        better = move & (tv > val)
        y = np.where(better[:, None], trial, y)
        val = np.where(better, tv, val)
        step = np.where(better, step * 1.5, step * 0.3)
    return val, lower + y * scale
