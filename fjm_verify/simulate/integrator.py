"""Batched stiff integrator: the L-stable Rosenbrock method ROS34PW2, vectorised over scenarios.

Why this method (measured, docs/simulation.md): the paper's robust-only design on the seed
example has closed-loop Jacobian eigenvalues from about 1 rad/s (the link motion) to 10⁴-10⁶
rad/s inside the boundary layer of u (36) (the layer gain is ρ2²/ε2), and far more with an
'auto' ρ2 that grows like ||z||⁴; the PUMA 560 spec has a 3500 rad/s spring mode. An explicit
method would need steps below 1/|λ_max| for 20 s; an L-stable implicit method damps the fast
modes and steps with the slow dynamics. Among implicit methods a Rosenbrock method suits
batching best: it is linearly implicit (no Newton iteration whose convergence differs per
scenario), every stage costs one right-hand side and one small linear solve per scenario, and
all scenarios advance in lock-step arrays.

ROS34PW2 (J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3 for partial
differential algebraic equations of index 1", BIT 45 (2005) 761-787): 4 stages, order 3 with
an embedded order-2 solution for the error estimate, L-stable (R(∞) = 0) and stiffly accurate,
so a fast component that has relaxed onto its quasi-steady state (the sliding regime of a
thin layer) is reproduced without the order reduction of non-stiffly-accurate schemes. It is
a W-method: it keeps order 2 with an inexact Jacobian, so the finite-difference Jacobian used
here costs no robustness. The coefficients below are the published ones; the order
conditions and L-stability are re-checked in tests/test_simulate.py.

Each scenario has its own adaptive step (a scenario that switches or chatters does not slow
the others down beyond the lock-step iteration count): per iteration every running scenario
attempts one step of its own size. Steps are clipped to land exactly on the output times, so
outputs need no interpolation. The Jacobian is a batched forward difference: the (d + 2)
perturbed copies of every running scenario (d states, the time, the base point) go through
ONE right-hand-side call; after a rejected step it is reused (the state has not moved).

A scenario ends with a status instead of raising: ``ok``, ``diverged`` (the state left the
divergence limit), ``non-finite`` (NaN/inf that no step reduction cured), ``step-underflow``,
``max-steps``, ``time-limit``, or ``stopped`` (held back behind a pilot that could not be
resolved, never started; :func:`integrate`'s ``pilot``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import FjmError

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: rhs(t (b,), y (b, d), idx (b,) scenario indices) -> dy/dt (b, d)
BatchRHS = Callable[[Array, Array, IntArray], Array]
Progress = Callable[[str], None]

# ---- ROS34PW2 (Rang & Angermann 2005), Hairer-Wanner form ----------------------------------
#   (I - h γ J) k_i = h f(t + α_i h, y + Σ_j a_ij k_j) + h J Σ_j g_ij k_j + γ_i h² f_t
#   y_1 = y + Σ b_i k_i,   error estimate Σ (b_i - b̂_i) k_i
GAMMA = 0.435866521508459
A = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [0.87173304301691801, 0.0, 0.0, 0.0],
    [0.84457060015369423, -0.11299064236484185, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
])
G = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [-0.87173304301691801, 0.0, 0.0, 0.0],
    [-0.90338057013044082, 0.054180672388095326, 0.0, 0.0],
    [0.24212380706095346, -1.2232505839045147, 0.54526025533510214, 0.0],
])
B = np.array([0.24212380706095346, -1.2232505839045147, 1.5452602553351020, GAMMA])
B_HAT = np.array([0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295])
ALPHA = A.sum(axis=1)
GAMMA_I = G.sum(axis=1) + GAMMA
ORDER = 3
"""Order of the solution; the step controller uses the embedded order 2 (exponent 1/3)."""

#: Status codes per scenario (WAITING: held back behind the pilot, only while integrating).
RUNNING, OK, DIVERGED, NON_FINITE, UNDERFLOW, MAX_STEPS, TIME_LIMIT, STOPPED, WAITING = range(9)
STATUS_NAMES = ("running", "ok", "diverged", "non-finite", "step-underflow", "max-steps",
                "time-limit", "stopped")
#: Statuses of a scenario the integrator could not resolve (not a failure of the loop).
UNRESOLVED = (UNDERFLOW, MAX_STEPS, TIME_LIMIT)
#: Fraction of the time span a pilot scenario covers before the others start (``pilot``).
PILOT_RELEASE = 0.1

_SAFETY = 0.9
_FAC_MIN = 0.2
_FAC_MAX = 5.0
_FD_REL = math.sqrt(np.finfo(float).eps)


@dataclass(frozen=True)
class IntegratorOptions:
    """Accuracy and safety limits of :func:`integrate`."""

    rtol: float = 1e-5
    """Relative tolerance of the local error (per component, RMS over components)."""
    atol: float = 1e-7
    """Absolute tolerance of the local error."""
    max_steps: int = 200_000
    """Attempted steps per scenario before it stops with ``max-steps``."""
    divergence_limit: float = 1e6
    """A state component beyond this magnitude ends the scenario as ``diverged``."""
    h_min_rel: float = 1e-12
    """Steps below h_min_rel (1 + |t|) end the scenario as ``step-underflow``."""
    jacobian_reuse: int = 1
    """Accepted steps a finite-difference Jacobian is reused for (1: a fresh one every step;
    ROS34PW2 is a W-method, so a reused Jacobian keeps the order 2 of the error estimate and
    the step control stays valid; a rejected step with a reused Jacobian refreshes it)."""
    time_limit: float | None = None
    """Wall-clock limit [s] of the whole batch; unfinished scenarios end as ``time-limit``."""


@dataclass(frozen=True)
class IntegrationResult:
    """States of a batch of scenarios at the output times."""

    t: Array
    """Output times (T,)."""
    y: Array
    """States (S, T, d); NaN after a scenario stopped early."""
    status: IntArray
    """Per scenario one of the status codes (:data:`STATUS_NAMES`)."""
    t_end: Array
    """Time each scenario reached (S,)."""
    steps: IntArray
    """Accepted steps per scenario."""
    rejected: IntArray
    """Rejected steps per scenario."""
    rhs_rows: int
    """Rows evaluated by the right-hand side in total (work measure)."""
    iterations: int
    """Lock-step iterations (each one batched step attempt)."""
    wall: float
    """Wall time [s]."""

    @property
    def status_names(self) -> list[str]:
        return [STATUS_NAMES[int(s)] for s in self.status]


def _sanitize(y: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Rows with a non-finite entry replaced by zeros (the model refuses NaN), and the mask."""
    bad: NDArray[np.bool_] = np.asarray(~np.isfinite(y).all(axis=1))
    if bad.any():
        y = y.copy()
        y[bad] = 0.0
    return y, bad


#: Exceptions a right-hand side may raise at a pathological state (a singular matrix, the
#: model refusing an overflowed value); the rows responsible get NaN instead.
_ROW_ERRORS: tuple[type[BaseException], ...] = (np.linalg.LinAlgError, FloatingPointError,
                                                 OverflowError, ZeroDivisionError, FjmError)


def _isolate(rhs: BatchRHS, t: Array, y: Array, idx: IntArray) -> Array:
    """rhs row-block by row-block (bisection), NaN for the rows whose evaluation raises."""
    try:
        with np.errstate(all="ignore"):
            return np.asarray(rhs(t, y, idx), dtype=float)
    except _ROW_ERRORS:
        if y.shape[0] == 1:
            return np.full(y.shape, np.nan)
        h = y.shape[0] // 2
        return np.concatenate([_isolate(rhs, t[:h], y[:h], idx[:h]),
                               _isolate(rhs, t[h:], y[h:], idx[h:])])


def _eval(rhs: BatchRHS, t: Array, y: Array, idx: IntArray) -> Array:
    """rhs with non-finite rows kept out of the model and returned as NaN.

    A row whose evaluation raises one of :data:`_ROW_ERRORS` gives NaN (its scenario then
    fails with a status); when every row raises, the error is systematic and propagates.
    """
    ys, bad = _sanitize(y)
    try:
        with np.errstate(all="ignore"):
            f = np.asarray(rhs(t, ys, idx), dtype=float)
    except _ROW_ERRORS:
        f = _isolate(rhs, t, ys, idx)
        if not np.isfinite(f).any():
            raise
    if bad.any():
        f = f.copy()
        f[bad] = np.nan
    return f


def _jacobian(rhs: BatchRHS, t: Array, y: Array, idx: IntArray) -> tuple[Array, Array, Array]:
    """f(t, y), ∂f/∂y (b, d, d) and ∂f/∂t (b, d) by forward differences, in one batched call."""
    b, d = y.shape
    dy = _FD_REL * np.maximum(np.abs(y), 1.0)                      # (b, d)
    dt = _FD_REL * np.maximum(np.abs(t), 1.0)                      # (b,)
    ys = np.repeat(y[:, None, :], d + 2, axis=1)                   # (b, d+2, d)
    ar = np.arange(d)
    ys[:, 1 + ar, ar] += dy
    ts = np.repeat(t[:, None], d + 2, axis=1)
    ts[:, d + 1] += dt
    f = _eval(rhs, ts.reshape(-1), ys.reshape(-1, d), np.repeat(idx, d + 2)).reshape(b, d + 2, d)
    f0 = f[:, 0]
    jac = ((f[:, 1:d + 1] - f0[:, None, :]) / dy[:, :, None]).transpose(0, 2, 1)
    ft = (f[:, d + 1] - f0) / dt[:, None]
    return f0, jac, ft


def integrate(rhs: BatchRHS, y0: Array, t_out: Array, options: IntegratorOptions | None = None,
              *, progress: Progress | None = None, h0: float | None = None, pilot: int = 0
              ) -> IntegrationResult:
    """Integrate dy/dt = rhs(t, y) for a batch of scenarios, outputs at ``t_out``.

    Parameters
    ----------
    rhs
        Batched right-hand side ``rhs(t, y, idx)``: times (b,), states (b, d) and the index of
        the scenario of each row (b,) (rows of one scenario may repeat: the Jacobian passes
        perturbed copies). Must not raise on finite input; may return NaN/inf.
    y0
        Initial states (S, d) at ``t_out[0]``.
    t_out
        Increasing output times (T,), T >= 2.
    options
        Tolerances and limits.
    progress
        Called with a short message about every five seconds of wall time.
    h0
        First step; None estimates it per scenario from the scaled size of y and f.
    pilot
        The first ``pilot`` scenarios go first: the others wait until every pilot scenario
        has ended or covered :data:`PILOT_RELEASE` of the time span, and end as ``stopped``,
        without a step, if a pilot scenario ends unresolved (step-underflow, max-steps,
        time-limit) before that, or the time limit comes first. A closed loop too stiff to
        resolve from its start then costs the step budget of the pilot alone (one that
        becomes so only after the release costs the batch's, as without a pilot), and a
        resolvable one a few iterations of the pilot more than one batch (each scenario has
        its own steps, whenever it starts). 0: all at once.

    Returns
    -------
    IntegrationResult
        States at the output times and a status per scenario.
    """
    opt = options or IntegratorOptions()
    say = progress or (lambda msg: None)
    t_out = np.asarray(t_out, dtype=float)
    y = np.array(y0, dtype=float, copy=True)
    s_count, d = y.shape
    n_out = t_out.size
    if n_out < 2 or np.any(np.diff(t_out) <= 0):
        raise ValueError("t_out: expected at least two increasing times")
    start = time.perf_counter()
    last_say = start
    out = np.full((s_count, n_out, d), np.nan)
    out[:, 0] = y
    t = np.full(s_count, t_out[0])
    status = np.where(np.isfinite(y).all(axis=1), RUNNING, NON_FINITE).astype(np.int64)
    lead = np.arange(min(max(pilot, 0), s_count))
    if 0 < lead.size < s_count:
        status[lead.size:][status[lead.size:] == RUNNING] = WAITING
    release_at = t_out[0] + PILOT_RELEASE * (t_out[-1] - t_out[0])
    nxt = np.ones(s_count, dtype=np.int64)
    steps = np.zeros(s_count, dtype=np.int64)
    rejected = np.zeros(s_count, dtype=np.int64)
    attempts = np.zeros(s_count, dtype=np.int64)
    h = np.full(s_count, np.nan)
    # cached Jacobian data of rows whose state did not change (after a rejection)
    cache_f0 = np.zeros((s_count, d))
    cache_j = np.zeros((s_count, d, d))
    cache_ft = np.zeros((s_count, d))
    f_valid = np.zeros(s_count, dtype=bool)      # cache_f0 is f(t, y) of the current state
    j_age = np.full(s_count, -1, dtype=np.int64)  # accepted steps since the Jacobian; -1: none
    last_nonfinite = np.zeros(s_count, dtype=bool)
    was_rejected = np.zeros(s_count, dtype=bool)
    rows = 0
    iterations = 0
    eye = np.eye(d)

    while True:
        waiting = status == WAITING
        if waiting.any():
            ahead = status[lead]
            if np.isin(ahead, UNRESOLVED).any():
                status[waiting] = STOPPED
            elif ((ahead != RUNNING) | (t[lead] >= release_at)).all():
                status[waiting] = RUNNING
        run = np.flatnonzero(status == RUNNING)
        if run.size == 0:
            break
        now = time.perf_counter()
        if opt.time_limit is not None and now - start > opt.time_limit:
            status[run] = TIME_LIMIT
            status[status == WAITING] = STOPPED    # never started
            break
        if now - last_say > 5.0:
            last_say = now
            say(f"integrate: {run.size}/{s_count} scenarios running, slowest at "
                f"t = {t[run].min():.4g} of {t_out[-1]:.4g} s")
        iterations += 1
        tt = t[run]
        yy = y[run]
        need = run[(j_age[run] < 0) | (j_age[run] >= opt.jacobian_reuse)]
        if need.size:
            f0, jac, ft = _jacobian(rhs, t[need], y[need], need)
            rows += need.size * (d + 2)
            cache_f0[need], cache_j[need], cache_ft[need] = f0, jac, ft
            f_valid[need] = True
            j_age[need] = 0
        need_f = run[~f_valid[run]]
        if need_f.size:
            cache_f0[need_f] = _eval(rhs, t[need_f], y[need_f], need_f)
            rows += need_f.size
            f_valid[need_f] = True
        f0, jac, ft = cache_f0[run], cache_j[run], cache_ft[run]
        atol, rtol = opt.atol, opt.rtol
        # first step: Hairer-Wanner's estimate 0.01 ||y|| / ||f|| in the scaled norm
        first = np.isnan(h[run])
        if first.any():
            fr = run[first]
            sc = atol + rtol * np.abs(y[fr])
            d0 = np.sqrt(np.mean((y[fr] / sc) ** 2, axis=1))
            d1 = np.sqrt(np.mean((np.nan_to_num(cache_f0[fr], nan=1e300) / sc) ** 2, axis=1))
            guess = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
            span = t_out[-1] - t_out[0]
            h[fr] = np.clip(guess if h0 is None else h0, 1e-10 * span, 0.1 * span)
        t_next = t_out[nxt[run]]
        h_want = h[run]
        hh = np.minimum(h_want, t_next - tt)
        clipped = hh < h_want
        # stages
        w = eye[None] - (hh * GAMMA)[:, None, None] * jac
        ks = np.zeros((4, run.size, d))
        with np.errstate(all="ignore"):
            for i in range(4):
                if i == 0:
                    fi = f0
                else:
                    yi = yy + np.einsum("j,jbd->bd", A[i, :i], ks[:i])
                    fi = _eval(rhs, tt + ALPHA[i] * hh, yi, run)
                    rows += run.size
                r = hh[:, None] * fi + (hh**2 * GAMMA_I[i])[:, None] * ft
                if i > 0:
                    gk = np.einsum("j,jbd->bd", G[i, :i], ks[:i])
                    r = r + hh[:, None] * np.einsum("bij,bj->bi", jac, gk)
                ok_rows = np.isfinite(r).all(axis=1) & np.isfinite(w).all(axis=(1, 2))
                ki = np.full((run.size, d), np.nan)
                if ok_rows.any():
                    try:
                        ki[ok_rows] = np.linalg.solve(w[ok_rows], r[ok_rows][..., None])[..., 0]
                    except np.linalg.LinAlgError:
                        ki[ok_rows] = _solve_rows(w[ok_rows], r[ok_rows])
                ks[i] = ki
            y1 = yy + np.einsum("i,ibd->bd", B, ks)
            e = np.einsum("i,ibd->bd", B - B_HAT, ks)
            # Filter the estimate through W⁻¹ (Shampine's device, as in RADAU5): a stiff
            # component off its quasi-steady state makes the non-L-stable embedded solution
            # differ by O(1) whatever h, although the L-stable solution y1 damps it at once.
            fe = np.isfinite(e).all(axis=1) & np.isfinite(w).all(axis=(1, 2))
            if fe.any():
                try:
                    e[fe] = np.linalg.solve(w[fe], e[fe][..., None])[..., 0]
                except np.linalg.LinAlgError:
                    e[fe] = _solve_rows(w[fe], e[fe])
            sc = atol + rtol * np.maximum(np.abs(yy), np.abs(y1))
            err = np.sqrt(np.mean((e / sc) ** 2, axis=1))
        finite = np.isfinite(y1).all(axis=1) & np.isfinite(err)
        accept = finite & (err <= 1.0)
        attempts[run] += 1
        with np.errstate(all="ignore"):
            fac = np.where(finite, _SAFETY * np.maximum(err, 1e-10) ** (-1.0 / ORDER), 0.25)
        fac = np.clip(fac, _FAC_MIN, _FAC_MAX)
        fac = np.where(accept, fac, np.minimum(fac, 0.9))
        # no growth right after a rejection (Hairer & Wanner's rule): a kink of the
        # right-hand side (a boundary layer being crossed) otherwise costs a rejection per
        # step as the controller alternates between too long and too short
        fac = np.where(accept & was_rejected[run], np.minimum(fac, 1.0), fac)
        was_rejected[run] = ~accept
        h_new = hh * fac
        h_new = np.where(accept & clipped, np.maximum(h_new, np.minimum(h_want, h_new * 5)),
                         h_new)
        h[run] = h_new
        last_nonfinite[run] = ~finite
        # accepted rows move
        acc = run[accept]
        if acc.size:
            t[acc] = tt[accept] + hh[accept]
            y[acc] = y1[accept]
            f_valid[acc] = False
            j_age[acc] += 1
            steps[acc] += 1
            hit = np.isclose(t[acc], t_out[nxt[acc]], rtol=0.0,
                             atol=1e-12 * max(1.0, abs(t_out[-1])))
            hit |= t[acc] >= t_out[nxt[acc]]
            hr = acc[hit]
            t[hr] = t_out[nxt[hr]]          # no drift from accumulated rounding
            out[hr, nxt[hr]] = y[hr]
            nxt[hr] += 1
            status[hr[nxt[hr] >= n_out]] = OK
            big = np.abs(y[acc]).max(axis=1) > opt.divergence_limit
            status[acc[big & (status[acc] == RUNNING)]] = DIVERGED
        rej = run[~accept]
        rejected[rej] += 1
        j_age[rej[j_age[rej] > 0]] = -1      # a rejection with a reused Jacobian: refresh it
        # limits
        run_now = run[status[run] == RUNNING]
        tiny = h[run_now] < opt.h_min_rel * (1.0 + np.abs(t[run_now]))
        bad = run_now[tiny]
        status[bad] = np.where(last_nonfinite[bad], NON_FINITE, UNDERFLOW)
        many = run_now[attempts[run_now] >= opt.max_steps]
        status[many[status[many] == RUNNING]] = MAX_STEPS

    return IntegrationResult(t=t_out, y=out, status=status, t_end=t, steps=steps,
                             rejected=rejected, rhs_rows=rows, iterations=iterations,
                             wall=time.perf_counter() - start)


def _solve_rows(w: Array, r: Array) -> Array:
    """Row-by-row fallback when a batched solve meets a singular matrix (rare)."""
    out = np.full(r.shape, np.nan)
    for i in range(w.shape[0]):
        try:
            out[i] = np.linalg.solve(w[i], r[i])
        except np.linalg.LinAlgError:
            pass
    return out
