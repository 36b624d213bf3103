"""Scenario generation of the worst-case search (:mod:`fjm_verify.simulate.search`).

Scenarios, all seeded from one numpy Generator (the spec's seed):

1. ``vertex``: every vertex of the parameter box held constant (random distinct vertices
   beyond a cap, said so), each with every vertex of the initial box (capped likewise);
2. ``spec-variation``: the spec's own σ(t) expressions, from every initial vertex (capped);
3. ``piecewise``: random levels joined by cosine ramps at the rate bound, random initial
   states;
4. ``smooth``: random sums of sinusoids within the range and the rate bound.

:func:`initial_scenarios` builds these (methods 1-4). :class:`Layout` is the decision vector
of the optimiser (method 5, :mod:`fjm_verify.simulate.optimiser`): piecewise signals (levels at
fixed knots, ramps at the rate bound) and the initial state, in [0, 1]^dim; :func:`latin`
draws its random initial members.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..spec import RobotSpec
from . import signals as sg
from .core import InitialBox, Scenarios, combine, initial_box

if TYPE_CHECKING:
    from .search import SearchBudget

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Layout:
    """The optimiser's decision vector: σ levels at the knots, then initial coordinates."""

    box: sg.ParamBox
    ini: InitialBox
    knots: int
    horizon: float

    @property
    def sigma_slots(self) -> list[tuple[int, int]]:
        """(parameter, knot) pairs that are decision variables."""
        out: list[tuple[int, int]] = []
        for j in range(self.box.size):
            if self.box.varying[j] and self.box.free[j]:
                out.extend((j, k) for k in range(self.knots + 1))
            elif self.box.free[j]:
                out.append((j, 0))
        return out

    @property
    def x_slots(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self.ini.free)]

    @property
    def dim(self) -> int:
        return len(self.sigma_slots) + len(self.x_slots)

    def scenarios(self, v: Array) -> Scenarios:
        """Scenarios of decision vectors ``v`` (S, dim) in [0, 1]."""
        v = np.clip(np.atleast_2d(v), 0.0, 1.0)
        s = v.shape[0]
        u = np.zeros((s, self.box.size, self.knots + 1))
        col = 0
        for j, k in self.sigma_slots:
            if self.box.varying[j]:
                u[:, j, k] = v[:, col]
            else:
                u[:, j, :] = v[:, col][:, None]
            col += 1
        bank = sg.piecewise_from_unit(self.box, u, self.horizon, self.knots, "optimiser")
        xu = np.zeros((s, self.ini.half.size))
        for i in self.x_slots:
            xu[:, i] = 2.0 * v[:, col] - 1.0
            col += 1
        return Scenarios(self.ini.state(xu), bank, ("optimiser",) * s)

    def encode_constant(self, sigma: Array, x0: Array) -> Array:
        """Decision vectors of constant-σ scenarios (σ (S, P), x0 (S, 4n)).

        Parameters
        ----------
        sigma
            Parameter values, shape (S, P).
        x0
            Initial states (q, q̇, θ, θ̇), shape (S, 4n).

        Returns
        -------
        ndarray
            Decision vectors in [0, 1], one row per scenario.
        """
        span = np.where(self.box.free, self.box.upper - self.box.lower, 1.0)
        frac = np.clip((sigma - self.box.lower) / span, 0.0, 1.0)
        cols = [frac[:, j] for j, _ in self.sigma_slots]
        xu = self.ini.unit(x0)
        cols += [0.5 * (xu[:, i] + 1.0) for i in self.x_slots]
        return np.stack(cols, axis=1) if cols else np.zeros((sigma.shape[0], 0))


def _pairs(a: int, b: int, cap: int, rng: np.random.Generator) -> tuple[IntArray, bool]:
    """Index pairs (i < a, j < b): all when a b <= cap, else ``cap`` distinct random ones."""
    if a * b <= cap:
        ii, jj = np.meshgrid(np.arange(a), np.arange(b), indexing="ij")
        return np.stack([ii.ravel(), jj.ravel()], axis=1), True
    flat = rng.choice(a * b, size=cap, replace=False)
    flat.sort()
    return np.stack([flat // b, flat % b], axis=1), False


def initial_scenarios(spec: RobotSpec, budget: SearchBudget, rng: np.random.Generator
                      ) -> tuple[Scenarios, dict[str, dict[str, Any]]]:
    """The non-optimiser scenarios (methods 1-4) and their bookkeeping.

    Parameters
    ----------
    spec
        The validated spec.
    budget
        The search budget (vertex caps, piecewise and smooth counts, knots).
    rng
        Generator of every random draw.

    Returns
    -------
    tuple
        The scenarios (vertex, spec-variation, piecewise, smooth, in that order) and per
        method its count and a note.
    """
    box = sg.param_box(spec)
    ini = initial_box(spec)
    horizon = float(spec.doc.verification.horizon)
    methods: dict[str, dict[str, Any]] = {}
    parts: list[Scenarios] = []
    pv, p_complete = sg.vertices(box, max(2, budget.vertex_cap), rng)
    iv, i_complete = ini.vertices(max(1, budget.initial_vertex_cap), rng)
    pairs, pair_complete = _pairs(pv.shape[0], iv.shape[0], budget.vertex_cap, rng)
    if pairs.size:
        bank = sg.constant(box, pv[pairs[:, 0]], "vertex")
        parts.append(Scenarios(ini.state(iv[pairs[:, 1]]), bank, ("vertex",) * len(pairs)))
    k_free = int(box.free.sum())
    methods["vertex"] = {
        "count": int(len(pairs)),
        "parameter_vertices": int(pv.shape[0]), "parameter_vertices_total": 2**k_free,
        "initial_vertices": int(iv.shape[0]),
        "initial_vertices_total": 2 ** int(ini.free.sum()),
        "complete": bool(p_complete and i_complete and pair_complete),
        "note": ("every (parameter vertex, initial vertex) pair" if
                 p_complete and i_complete and pair_complete else
                 f"random distinct pairs: the cap is {budget.vertex_cap}"),
    }
    if any(v is not None for v in box.variation):
        nv = min(iv.shape[0], budget.initial_vertex_cap)
        sv = sg.spec_variation(box)
        bank = sg.concat([sv] * nv)
        parts.append(Scenarios(ini.state(iv[:nv]), bank, ("spec-variation",) * nv))
        methods["spec-variation"] = {"count": nv,
                                     "note": "the spec's variation expressions from initial "
                                             "vertices; other uncertain parameters at mid-range"}
    else:
        methods["spec-variation"] = {"count": 0, "note": "the spec has no variation"}
    varying = bool(np.any(box.varying & box.free))
    if budget.piecewise > 0:
        bank = sg.piecewise(box, budget.piecewise, horizon, rng, budget.knots)
        parts.append(Scenarios(ini.state(ini.random(budget.piecewise, rng)), bank,
                               ("piecewise",) * budget.piecewise))
        methods["piecewise"] = {"count": budget.piecewise, "knots": budget.knots,
                                "note": ("random levels, cosine ramps at the rate bound" if varying
                                         else "no time-varying parameter: random constants")}
    if budget.smooth > 0:
        bank = sg.smooth(box, budget.smooth, rng)
        parts.append(Scenarios(ini.state(ini.random(budget.smooth, rng)), bank,
                               ("smooth",) * budget.smooth))
        methods["smooth"] = {"count": budget.smooth,
                             "note": (f"3 sinusoids, |dsigma/dt| <= rate, omega <= "
                                      f"{sg.OMEGA_MAX:g} rad/s" if varying else
                                      "no time-varying parameter: random constants")}
    return combine(parts), methods


def latin(rng: np.random.Generator, count: int, dim: int) -> Array:
    """A Latin-hypercube sample of ``count`` points in [0, 1]^dim.

    Parameters
    ----------
    rng
        The generator.
    count
        Number of points.
    dim
        Dimension.

    Returns
    -------
    ndarray
        The points, shape (count, dim).
    """
    cells = np.argsort(rng.random((count, dim)), axis=0)
    return (cells + rng.random((count, dim))) / count
