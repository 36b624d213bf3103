"""The initial set: its radius r0 = max ||z(0)|| over the initial box x the parameter box."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from . import limits
from .control import RobustController, initial_states, link_acceleration
from .errors import BoundsError, SpecError
from .spec import RobotSpec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class InitialRadius:
    """r0 = max ||z(0)|| over the initial box x the parameter box, and where."""

    radius: float
    """The largest ||z(0)|| found."""
    initial_state: list[float]
    """The initial offsets (q_error, dq, deflection, dtheta) of the worst point."""
    parameters: dict[str, float]
    """The parameter values of the worst point."""
    z0: np.ndarray
    """Every z(0), one row per point (V0 of the uniform bound is their maximum)."""

    @property
    def points(self) -> int:
        """How many points were evaluated (1: the initial set is one point, exact)."""
        return int(self.z0.shape[0])


def initial_radius(spec: RobotSpec, ctrl: RobustController, *, seed: int = 0,
                   samples: int = limits.MIN_SAMPLES_BOUNDING) -> InitialRadius:
    """max ||z(0)|| over the initial box and the parameter box.

    z(0) = (q0 - q_d, dq0, theta0 - u1, dtheta0 - du1/dt): u1 is the controller's (nominal
    model), but du1/dt contains the TRUE link acceleration q''(0) = D^-1 (K (theta - q) - C dq
    - G) of the true parameters, which is not 0 when the springs, pre-deflected for the
    nominal model (:func:`~fjm_verify.control.initial_states`), do not hold the true arm. So
    the points are the vertices and the centre of the initial box, each at every vertex of the
    parameter box (at most 64, random ones beyond) and at the nominal values, plus ``samples``
    uniform initial states each with a random parameter point (half uniform in the box, half
    at a vertex). ||z(0)|| is not convex in either box, so the maximum is a sample maximum
    (probabilistic).

    Parameters
    ----------
    spec
        The validated spec (initial box, parameter box).
    ctrl
        The controller (its u1, u̇1 and nominal model).
    seed
        Seed of the random points.
    samples
        Uniform initial states besides the vertices and centre.

    Returns
    -------
    InitialRadius
        r0 (the largest ||z(0)||), where it is attained and every z(0), shape (points, 4n).
    """
    n = spec.n
    init = spec.doc.controller.region.initial
    half = np.concatenate([np.asarray(getattr(init, f) or [0.0] * n, dtype=float)
                           for f in ("q_error", "dq", "deflection", "dtheta")])
    free = np.flatnonzero(half > 0)
    vert = free[:12]  # at most 4096 vertices
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=vert.size))) \
        if vert.size else np.zeros((1, 0))
    x = np.zeros((corners.shape[0] + 1, 4 * n))
    x[1:, vert] = corners * half[vert]
    rng = np.random.default_rng([seed, 7])
    # every parameter whose true value may differ from the nominal one, a point range too
    # (min = max away from a biased nominal: the plant is at that point, not at the nominal)
    box = list(spec.uncertain)
    lo = np.array([p.param.min for p in box], dtype=float)
    hi = np.array([p.param.max for p in box], dtype=float)
    nominal = np.array([p.param.nominal for p in box], dtype=float)
    ranged = np.flatnonzero(hi > lo)      # the others are at their one true value, lo
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=ranged.size))) \
        if ranged.size <= 6 else (rng.random((64, ranged.size)) < 0.5).astype(float)
    pick = np.zeros((corners.shape[0], len(box)))
    pick[:, ranged] = corners
    sig_vertices = np.concatenate([nominal[None, :], lo + pick * (hi - lo)])
    xs = np.repeat(x, sig_vertices.shape[0], axis=0)
    sig = np.tile(sig_vertices, (x.shape[0], 1))
    if free.size or box:
        extra = np.zeros((samples, 4 * n))
        extra[:, free] = (2 * rng.random((samples, free.size)) - 1) * half[free]
        s_uniform = lo + (hi - lo) * rng.random((samples, len(box)))
        s_vertex = lo + (hi - lo) * (rng.random((samples, len(box))) < 0.5)
        s_extra = np.where((np.arange(samples) % 2 == 1)[:, None], s_vertex, s_uniform)
        xs = np.concatenate([xs, extra])
        sig = np.concatenate([sig, s_extra])
    params = {p.name: sig[:, k] for k, p in enumerate(box)} or None
    q, dq, theta, dtheta = initial_states(spec, ctrl.model, xs)
    ddq = link_acceleration(ctrl.model, q, dq, theta, params)
    z = np.concatenate([ctrl.z1(q, dq), ctrl.z2(q, dq, theta, dtheta, ddq)], axis=1)
    norms = np.linalg.norm(z, axis=1)
    if not np.all(np.isfinite(norms)):
        _not_finite(spec, ctrl, xs, q, dq, z, int(np.flatnonzero(~np.isfinite(norms))[0]))
    k = int(np.argmax(norms))
    return InitialRadius(radius=float(norms[k]), initial_state=[float(v) for v in xs[k]],
                         parameters={p.name: float(sig[k, j]) for j, p in enumerate(box)},
                         z0=z)


def _not_finite(spec: RobotSpec, ctrl: RobustController, xs: Array, q: Array, dq: Array,
                z: Array, k: int) -> NoReturn:
    """Stop with what is not finite at initial state ``k``: ρ1 (a spec error naming
    ``controller.rho1``: a bounding function is finite on the operating set), or else u1,
    its rate or the model there."""
    state = ", ".join(f"{v:.6g}" for v in xs[k])
    rho = float(ctrl.rho1(ctrl.z1(q[k:k + 1], dq[k:k + 1]))[0])
    if not np.isfinite(rho):
        raise SpecError(spec.path, [
            f"controller.rho1: not finite at an initial state (offsets q - q_d, dq, deflection, "
            f"dtheta = {state}): rho1 = {rho}; a bounding function must be finite (and >= 0) "
            "on the whole operating set, the initial set included"])
    raise BoundsError(
        f"z(0) is not finite at an initial state (offsets q - q_d, dq, deflection, dtheta = "
        f"{state}): z(0) = ({', '.join(f'{v:.6g}' for v in z[k])}); u1, its rate or the "
        "model's acceleration is not defined there")

