"""A branch-and-bound maximiser over boxes (the driver of the proven brackets,
:mod:`fjm_verify.brackets`): split the box with the largest proven bound along its widest
smear until the bound is within half the target gap of the best value found, or the box budget
is spent; a NaN bound claims nothing. Independent of what is bounded: the caller gives the
bound and the value functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .interval import bisect

Array = NDArray[np.float64]


BoundFn = Callable[[Array, Array], tuple[Array, Array, Array]]
ValueFn = Callable[[Array], Array]


@dataclass(frozen=True)
class Search:
    """Outcome of :func:`maximise`: the best value found, the proven upper bound."""

    best: float
    best_x: Array | None
    upper: float
    boxes: int
    max_condition: float


def maximise(bound: BoundFn, value: ValueFn, lower: Array, upper: Array, *, gap: float,
             max_boxes: int, start: float = -math.inf, start_x: Array | None = None,
             per_round: int = 1024) -> Search:
    """Branch and bound for max f over the box [lower, upper].

    Parameters
    ----------
    bound
        (box lows (B, d), box highs (B, d)) -> (proven upper bound of f on each box,
        a condition number per box).
    value
        Points (B, d) -> f, for the best value found (box centres).
    lower, upper
        The box (d,).
    gap
        Stop when the largest bound is within ``gap`` (relative) of the best value.
    max_boxes
        Box budget (at least the first box is evaluated).
    start, start_x
        A value already found (the sampled estimate) and its point.
    per_round
        Boxes split per round (vectorisation).

    Returns
    -------
    Search
        The best value found and its point (``start``, ``start_x`` when no centre beats
        them), the proven upper bound (the largest bound of the boxes left), the boxes
        evaluated and the largest condition number met.
    """
    lo0 = np.asarray(lower, dtype=float)
    hi0 = np.asarray(upper, dtype=float)
    scale = np.where(hi0 > lo0, hi0 - lo0, 1.0)
    lo, hi = lo0[None, :], hi0[None, :]
    ub, cond, smear = _clean(*bound(lo, hi))
    boxes = 1
    max_cond = float(np.max(cond))
    best, best_x = start, start_x
    fc = value(0.5 * (lo + hi))
    if np.isfinite(fc[0]) and fc[0] > best:
        best, best_x = float(fc[0]), 0.5 * (lo[0] + hi[0])
    while True:
        tol = gap * abs(best) if math.isfinite(best) else math.inf
        open_ = np.flatnonzero(ub > best + 0.5 * tol) if math.isfinite(best) else \
            np.arange(ub.size)
        if open_.size == 0 or lo.shape[1] == 0:
            break
        take = open_[np.argsort(-ub[open_], kind="stable")[:per_round]]
        # few boxes open: cut each along its two most promising sides at once (4 pieces), so
        # one bound call (whose cost is mostly fixed at this size) does two rounds' work
        cuts = 1
        while (cuts < min(2, lo.shape[1]) and take.size * 2 ** (cuts + 1) <= per_round // 4
               and boxes + take.size * 2 ** (cuts + 1) <= max_boxes):
            cuts += 1
        if boxes + 2 * take.size > max_boxes:
            take = take[: max(0, (max_boxes - boxes) // 2)]
            if take.size == 0:
                break
        plo, phi_ = lo[take], hi[take]
        sm = smear[take]
        by_width = (phi_ - plo) / scale
        crit = np.where(np.any(sm > 0, axis=1)[:, None], sm, by_width)
        clo, chi = plo, phi_
        rows = np.arange(take.size)
        for _ in range(cuts):
            k = np.argmax(crit, axis=1)
            crit[rows, k] = -np.inf
            reps = clo.shape[0] // take.size
            clo, chi = bisect(clo, chi, np.tile(k, reps))
        cub, ccond, csmear = _clean(*bound(clo, chi))
        boxes += clo.shape[0]
        max_cond = max(max_cond, float(np.max(ccond)))
        cx = 0.5 * (clo + chi)
        cf = value(cx)
        good = np.isfinite(cf)
        if np.any(good):
            i = int(np.argmax(np.where(good, cf, -np.inf)))
            if cf[i] > best:
                best, best_x = float(cf[i]), cx[i]
        keep = np.ones(ub.size, dtype=bool)
        keep[take] = False
        lo = np.concatenate([lo[keep], clo])
        hi = np.concatenate([hi[keep], chi])
        ub = np.concatenate([ub[keep], cub])
        smear = np.concatenate([smear[keep], csmear])
    return Search(best=best, best_x=best_x, upper=float(np.max(ub)), boxes=boxes,
                  max_condition=max_cond)


def _clean(ub: Array, cond: Array, smear: Array) -> tuple[Array, Array, Array]:
    """A NaN bound (0 * inf inside a box that could not be bounded) claims nothing: inf."""
    return (np.where(np.isnan(ub), np.inf, ub), np.where(np.isnan(cond), np.inf, cond),
            np.where(np.isnan(smear), np.inf, smear))


def relative_gap(bound: float, estimate: float) -> float:
    """|bound - estimate| / |estimate| (0 when both are equal, inf when the bound is not
    finite or the estimate is 0 and the bound is not).

    Parameters
    ----------
    bound
        A proven end.
    estimate
        The attained value it brackets.

    Returns
    -------
    float
        The relative gap (>= 0, possibly inf).
    """
    if not math.isfinite(bound) or not math.isfinite(estimate):
        return math.inf
    if bound == estimate:
        return 0.0
    if estimate == 0.0:
        return math.inf
    return abs(bound - estimate) / abs(estimate)


__all__ = ["BoundFn", "Search", "ValueFn", "maximise", "relative_gap"]
