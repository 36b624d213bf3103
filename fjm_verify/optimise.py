"""Local maximisation of a vectorised objective inside a box.

Shared by the constants (bounds), the bounding-function checks and the worst-case search:
every objective there is a numpy function of a batch of points, so the gradient is taken by
central differences evaluated in ONE batched call (2d + 1 rows) instead of d + 1 scalar calls.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

Array = NDArray[np.float64]
BatchObjective = Callable[[Array], Array]

#: Relative step of the central-difference gradient, in the box-scaled coordinates.
GRAD_STEP = 1e-6


def maximise_in_box(fun: BatchObjective, x0: Array, lower: Array, upper: Array, *,
                    maxiter: int = 100) -> tuple[float, Array]:
    """Maximise ``fun`` from ``x0`` within [lower, upper] by L-BFGS-B.

    Parameters
    ----------
    fun
        Maps points of shape (B, d) to values of shape (B,).
    x0, lower, upper
        Start and box, shape (d,). Coordinates with lower == upper are held fixed.

    Returns
    -------
    (value, x)
        The best value found (never worse than at ``x0``) and its point.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    span = np.where(upper > lower, upper - lower, 0.0)
    free = span > 0
    d = int(free.sum())
    start_val = float(fun(np.asarray(x0, dtype=float)[None, :])[0])
    if d == 0:
        return start_val, np.asarray(x0, dtype=float)
    base = np.asarray(x0, dtype=float).copy()
    idx = np.flatnonzero(free)

    def point(y: Array) -> Array:
        x = np.repeat(base[None, :], y.shape[0], axis=0)
        x[:, idx] = lower[idx] + y * span[idx]
        return x

    eye = np.eye(d) * GRAD_STEP

    def fg(y: Array) -> tuple[float, Array]:
        yp = np.clip(y + eye, 0.0, 1.0)
        ym = np.clip(y - eye, 0.0, 1.0)
        vals = fun(point(np.vstack([y[None, :], yp, ym])))
        f = float(vals[0])
        diff = np.diagonal(yp - ym)
        grad = (vals[1 : d + 1] - vals[d + 1 :]) / np.where(diff > 0, diff, 1.0)
        if not np.isfinite(f):
            return np.inf, np.zeros(d)
        return -f, -np.nan_to_num(grad)

    y0 = np.clip((base[idx] - lower[idx]) / span[idx], 0.0, 1.0)
    res = minimize(fg, y0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                   options={"maxiter": maxiter})
    x_best = point(np.clip(res.x, 0.0, 1.0)[None, :])[0]
    val = float(fun(x_best[None, :])[0])
    if not np.isfinite(val) or val < start_val:
        return start_val, np.asarray(x0, dtype=float)
    return val, x_best
