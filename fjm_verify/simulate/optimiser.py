"""The optimiser of the worst-case search (method 5, ``optimiser``).

Differential evolution, best/1/bin with dither (F ~ U(0.5, 1) per generation, crossover
probability :data:`DE_CR`) and deferred updating, vectorised: every generation is one batched
evaluation of the whole population. The search (:mod:`fjm_verify.simulate.search`) runs it
over the decision vectors of :class:`~fjm_verify.simulate.scenarios.Layout` (piecewise signals
and the initial state, in [0, 1]^dim), maximising the violation measure.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Crossover probability of the differential evolution.
DE_CR = 0.7


def evolve(rng: np.random.Generator, pop_x: Array, pop_f: Array, generations: int,
           evaluate: Callable[[Array, int], Array], remaining: Callable[[], float | None]
           ) -> tuple[Array, Array, int, int]:
    """Up to ``generations`` generations of best/1/bin from the population ``pop_x`` (P, dim)
    with scores ``pop_f`` (P,), maximising.

    ``evaluate(trial, g)`` scores the trial vectors of generation ``g`` (0-based) in one batch;
    ``remaining()`` is the time left [s] (None: no limit): a generation starts only while at
    least the last one's wall time (and 1 s) remains. A trial replaces its member when it
    scores at least as high. Returns the final population, its scores, the generations run
    and the trial vectors evaluated.

    Parameters
    ----------
    rng
        Generator of the mutations and crossovers.
    pop_x
        The population in [0, 1]^dim, shape (P, dim).
    pop_f
        Its scores, shape (P,).
    generations
        Most generations to run.
    evaluate
        Scores a batch of trial vectors (trial (P, dim), generation) -> (P,).
    remaining
        Time left [s]; None: no limit.

    Returns
    -------
    tuple
        The final population (P, dim), its scores (P,), the generations run and the trial
        vectors evaluated.
    """
    gens_done = 0
    evaluated = 0
    last_wall = 0.0
    for g in range(generations):
        lim = remaining()
        if lim is not None and lim < max(last_wall, 1.0):
            break
        trial = de_trials(rng, pop_x, pop_f)
        t0 = time.perf_counter()
        score = evaluate(trial, g)
        last_wall = time.perf_counter() - t0
        evaluated += trial.shape[0]
        better = score >= pop_f
        pop_x = np.where(better[:, None], trial, pop_x)
        pop_f = np.where(better, score, pop_f)
        gens_done += 1
    return pop_x, pop_f, gens_done, evaluated


def de_trials(rng: np.random.Generator, x: Array, f: Array) -> Array:
    """Trial vectors of one generation of best/1/bin: x_best + F (x_r1 − x_r2), binomial
    crossover with probability DE_CR (one coordinate always from the mutant), clipped to
    [0, 1].

    Parameters
    ----------
    rng
        Generator of the random choices.
    x
        The population in [0, 1]^dim, shape (P, dim).
    f
        Its scores, shape (P,).

    Returns
    -------
    ndarray
        The trial vectors, shape (P, dim).
    """
    p, d = x.shape
    best = x[int(np.argmax(f))]
    r = rng.random((p, p))
    r[np.arange(p), np.arange(p)] = np.inf        # r1, r2 distinct and != i
    pick = np.argsort(r, axis=1)[:, :2]
    scale = rng.uniform(0.5, 1.0)
    mutant = best[None, :] + scale * (x[pick[:, 0]] - x[pick[:, 1]])
    cross = rng.random((p, d)) < DE_CR
    cross[np.arange(p), rng.integers(0, d, size=p)] = True
    return np.clip(np.where(cross, mutant, x), 0.0, 1.0)
