"""Parameter signals σ(t) for a batch of scenarios, evaluated without a loop over scenarios.

Every scenario s and uncertain parameter j has one signal of the common form

    σ_sj(t) = c_sj + Σ_m ΔL_sjm r((t − τ_sjm) / d_sjm) + Σ_k a_sjk sin(ω_sjk t + φ_sjk)
              + [use_expr_sj] x_j(t)

with the C¹ ramp r(s) = (1 − cos π s)/2 on [0, 1] (0 before, 1 after). This covers

* constants (only c),
* the spec's own ``variation`` expressions x_j(t) (use_expr, c = 0),
* piecewise-constant levels joined by cosine ramps whose duration puts the peak slope exactly
  at the rate bound, |σ̇| = π|ΔL|/(2d) <= rate (a jump would violate the rate bound, pitfall 2),
* smooth random signals (sums of sinusoids, Σ|a| ω <= rate),

so one vectorised formula evaluates any mixture. Generators below keep every signal inside
[min, max] and within its rate bound by construction; tests check both on dense grids.
Parameters that are uncertain but not time-varying get constants only.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import expr
from ..dynamics_kernel import kernel_array
from ..spec import RobotSpec
from . import signals_kernel as sk

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Highest angular frequency [rad/s] of the smooth random signals (and of the DE signals'
#: knot spacing, see :func:`piecewise_from_unit`): fast enough to excite the closed loop of
#: the examples (bandwidth about 1-20 rad/s), slow enough to stay a parameter variation.
OMEGA_MAX = 10.0
_FD_T = 1e-6


@dataclass(frozen=True)
class ParamBox:
    """The uncertain parameters σ: names, ranges, rate bounds, spec variations."""

    names: tuple[str, ...]
    """Spec paths of the uncertain parameters, in spec order."""
    lower: Array
    """min per parameter."""
    upper: Array
    """max per parameter."""
    nominal: Array
    """Nominal (controller) value per parameter."""
    rate: Array
    """|dσ/dt| bound per parameter; 0 for a parameter that is constant in time."""
    variation: tuple[str | None, ...]
    """The spec's variation expression per parameter (None if none)."""
    constants: Mapping[str, float]
    """Spec constants an expression may use."""

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def varying(self) -> NDArray[np.bool_]:
        """Parameters that may change in time (rate > 0)."""
        return self.rate > 0

    @property
    def free(self) -> NDArray[np.bool_]:
        """Parameters whose range is not a single value."""
        return self.upper > self.lower

    @property
    def midpoint(self) -> Array:
        return 0.5 * (self.lower + self.upper)


def param_box(spec: RobotSpec) -> ParamBox:
    """The uncertain parameters of ``spec`` (Assumption 1's box Σ with its rate bounds)."""
    unc = spec.uncertain
    return ParamBox(
        names=tuple(p.name for p in unc),
        lower=np.array([p.param.min for p in unc], dtype=float),
        upper=np.array([p.param.max for p in unc], dtype=float),
        nominal=np.array([p.param.nominal for p in unc], dtype=float),
        rate=np.array([(p.param.rate or 0.0) if p.param.is_time_varying else 0.0 for p in unc],
                      dtype=float),
        variation=tuple(p.param.variation if p.param.is_time_varying else None for p in unc),
        constants=dict(spec.constants),
    )


@dataclass(frozen=True, eq=False)
class SignalBank:
    """σ(t) of S scenarios over the P parameters of a :class:`ParamBox` (see module doc)."""

    box: ParamBox
    const: Array
    """c, (S, P)."""
    ramp_t: Array
    """Ramp start times τ, (S, P, M)."""
    ramp_d: Array
    """Ramp durations d > 0, (S, P, M)."""
    ramp_dl: Array
    """Level changes ΔL, (S, P, M); 0 for unused ramps."""
    sin_a: Array
    """Sinusoid amplitudes, (S, P, K)."""
    sin_w: Array
    """Angular frequencies, (S, P, K)."""
    sin_p: Array
    """Phases, (S, P, K)."""
    use_expr: NDArray[np.bool_]
    """Whether the spec's variation expression is added, (S, P)."""
    kind: tuple[str, ...]
    """Per scenario a label: 'constant', 'spec-variation', 'piecewise', 'smooth', 'optimiser'."""

    @property
    def count(self) -> int:
        return int(self.const.shape[0])

    # ---- evaluation ------------------------------------------------------------------------

    def _expr_values(self, t: Array, shift: float = 0.0) -> Array | None:
        cols = []
        any_expr = False
        done: dict[str, Array] = {}       # parameters often share one expression text
        for j, text in enumerate(self.box.variation):
            if text is None or not self.use_expr[:, j].any():
                cols.append(np.zeros_like(t))
                continue
            any_expr = True
            if text not in done:
                env: dict[str, Any] = dict(self.box.constants)
                env["t"] = t + shift
                done[text] = np.broadcast_to(np.asarray(_parsed(text)(env), dtype=float),
                                             t.shape)
            cols.append(done[text])
        return np.stack(cols, axis=-1) if any_expr else None

    def values(self, t: Array, idx: IntArray) -> Array:
        """σ at times ``t`` (b,) for scenarios ``idx`` (b,): shape (b, P).

        Parameters
        ----------
        t
            Times [s], shape (b,).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        ndarray
            σ, shape (b, P).
        """
        compiled = self._compiled
        t, idx = np.asarray(t, dtype=float), np.asarray(idx)
        if compiled is None or t.ndim != 1 or t.shape != idx.shape:
            return self.values_numpy(t, idx)     # (and numpy's broadcasting of the two)
        t = kernel_array(t)
        out = np.empty((t.shape[0], self.box.size))
        sk.values(t, kernel_array(idx, np.int64), *compiled, out)
        return out

    @functools.cached_property
    def _compiled(self) -> tuple[Array, ...] | None:
        """The bank as :func:`fjm_verify.simulate.signals_kernel.values` reads it, or None
        where numpy evaluates it (no numba, ``FJM_VERIFY_COMPILED=0``, or an expression
        without a program)."""
        if not sk.AVAILABLE:
            return None
        found = sk.programs(self.box.variation, dict(self.box.constants))
        if found is None:
            return None
        f = kernel_array
        return (f(self.const), f(self.ramp_t), f(self.ramp_d), f(self.ramp_dl), f(self.sin_a),
                f(self.sin_w), f(self.sin_p), f(self.use_expr, np.int64), *found)

    def values_numpy(self, t: Array, idx: IntArray) -> Array:
        """:meth:`values` in numpy (the reference, and the fallback of the compiled one).

        Parameters
        ----------
        t
            Times [s], shape (b,).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        ndarray
            σ, shape (b, P).
        """
        t = np.asarray(t, dtype=float)
        out = self.const[idx].copy()
        if self.ramp_dl.shape[-1]:
            s = (t[:, None, None] - self.ramp_t[idx]) / self.ramp_d[idx]
            r = 0.5 * (1.0 - np.cos(np.pi * np.clip(s, 0.0, 1.0)))
            out += np.einsum("bpm,bpm->bp", self.ramp_dl[idx], r)
        if self.sin_a.shape[-1]:
            out += np.einsum("bpk,bpk->bp", self.sin_a[idx],
                             np.sin(self.sin_w[idx] * t[:, None, None] + self.sin_p[idx]))
        ex = self._expr_values(t)
        if ex is not None:
            out += np.where(self.use_expr[idx], ex, 0.0)
        return out

    def rates(self, t: Array, idx: IntArray) -> Array:
        """dσ/dt at ``t`` for scenarios ``idx``: shape (b, P) (expressions by central
        difference, the rest exactly).

        Parameters
        ----------
        t
            Times [s], shape (b,).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        ndarray
            dσ/dt [per s], shape (b, P).
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, self.box.size))
        if self.ramp_dl.shape[-1]:
            d = self.ramp_d[idx]
            s = (t[:, None, None] - self.ramp_t[idx]) / d
            inside = (s >= 0.0) & (s <= 1.0)
            dr = np.where(inside, 0.5 * np.pi * np.sin(np.pi * np.clip(s, 0.0, 1.0)) / d, 0.0)
            out += np.einsum("bpm,bpm->bp", self.ramp_dl[idx], dr)
        if self.sin_a.shape[-1]:
            w = self.sin_w[idx]
            out += np.einsum("bpk,bpk->bp", self.sin_a[idx] * w,
                             np.cos(w * t[:, None, None] + self.sin_p[idx]))
        hi = self._expr_values(t, _FD_T)
        if hi is not None:
            lo = self._expr_values(t, -_FD_T)
            assert lo is not None
            out += np.where(self.use_expr[idx], (hi - lo) / (2 * _FD_T), 0.0)
        return out

    def params(self, t: Array, idx: IntArray) -> dict[str, Array]:
        """The model's ``params`` mapping at ``t`` for scenarios ``idx``.

        Parameters
        ----------
        t
            Times [s], shape (b,).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        dict
            Every parameter of the box by name, arrays of shape (b,).
        """
        v = self.values(t, idx)
        return {name: v[:, j] for j, name in enumerate(self.box.names)}

    def param_rates(self, t: Array, idx: IntArray) -> dict[str, Array]:
        """dσ/dt of the time-varying parameters as a mapping (the ``rates`` of the control
        stage's link_jerk / w2_norm).

        Parameters
        ----------
        t
            Times [s], shape (b,).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        dict
            dσ/dt of each time-varying parameter by name, arrays of shape (b,) [per s].
        """
        r = self.rates(t, idx)
        return {name: r[:, j] for j, name in enumerate(self.box.names) if self.box.varying[j]}

    # ---- description -----------------------------------------------------------------------

    def describe(self, s: int) -> dict[str, Any]:
        """JSON-able description of scenario ``s``'s σ(t), per parameter."""
        out: dict[str, Any] = {}
        for j, name in enumerate(self.box.names):
            parts: dict[str, Any] = {}
            if self.use_expr[s, j]:
                parts["expression"] = self.box.variation[j]
            c = float(self.const[s, j])
            used = np.flatnonzero(self.ramp_dl[s, j] != 0.0)
            if used.size:
                levels = c + np.concatenate([[0.0], np.cumsum(self.ramp_dl[s, j, used])])
                parts["piecewise"] = {
                    "levels": [float(v) for v in levels],
                    "ramp_start": [float(v) for v in self.ramp_t[s, j, used]],
                    "ramp_duration": [float(v) for v in self.ramp_d[s, j, used]],
                }
            amp = self.sin_a[s, j]
            if np.any(amp != 0.0):
                k = np.flatnonzero(amp != 0.0)
                parts["sinusoids"] = {"centre": c,
                                      "amplitude": [float(v) for v in amp[k]],
                                      "omega": [float(v) for v in self.sin_w[s, j, k]],
                                      "phase": [float(v) for v in self.sin_p[s, j, k]]}
            if not parts:
                parts["constant"] = c
            elif "piecewise" not in parts and "sinusoids" not in parts and c != 0.0:
                parts["offset"] = c
            out[name] = parts
        return out

    def take(self, idx: Sequence[int] | IntArray) -> SignalBank:
        """The sub-bank of scenarios ``idx``."""
        ii = np.asarray(idx, dtype=np.int64)
        return SignalBank(self.box, self.const[ii], self.ramp_t[ii], self.ramp_d[ii],
                          self.ramp_dl[ii], self.sin_a[ii], self.sin_w[ii], self.sin_p[ii],
                          self.use_expr[ii], tuple(self.kind[i] for i in ii))


_PARSED: dict[str, expr.Expression] = {}


def _parsed(text: str) -> expr.Expression:
    """Parse once per text: the right-hand side evaluates the variation at every stage."""
    e = _PARSED.get(text)
    if e is None:
        e = expr.parse(text)
        _PARSED[text] = e
    return e


def rows_of(values: Mapping[str, Any], sel: NDArray[np.intp], size: int) -> dict[str, Any]:
    """A ``params`` (or rates) mapping of a batch of ``size`` rows restricted to rows ``sel``;
    floats (the same for every row) stay as they are.

    Parameters
    ----------
    values
        Name -> float or array of shape (size,).
    sel
        The rows to keep.
    size
        The batch size of ``values``.

    Returns
    -------
    dict
        Name -> float or array of shape (len(sel),).
    """
    return {k: v[sel] if isinstance(v, np.ndarray) and v.ndim == 1 and v.shape[0] == size
            else v for k, v in values.items()}


def concat(banks: Sequence[SignalBank]) -> SignalBank:
    """Scenarios of several banks (same box) in one bank; ramp/sinusoid axes padded."""
    if not banks:
        raise ValueError("concat: no banks")
    box = banks[0].box
    m = max(b.ramp_dl.shape[-1] for b in banks)
    k = max(b.sin_a.shape[-1] for b in banks)

    def pad(a: Array, width: int, fill: float) -> Array:
        extra = width - a.shape[-1]
        if extra == 0:
            return a
        return np.concatenate([a, np.full(a.shape[:-1] + (extra,), fill)], axis=-1)

    return SignalBank(
        box=box,
        const=np.concatenate([b.const for b in banks]),
        ramp_t=np.concatenate([pad(b.ramp_t, m, 0.0) for b in banks]),
        ramp_d=np.concatenate([pad(b.ramp_d, m, 1.0) for b in banks]),
        ramp_dl=np.concatenate([pad(b.ramp_dl, m, 0.0) for b in banks]),
        sin_a=np.concatenate([pad(b.sin_a, k, 0.0) for b in banks]),
        sin_w=np.concatenate([pad(b.sin_w, k, 0.0) for b in banks]),
        sin_p=np.concatenate([pad(b.sin_p, k, 0.0) for b in banks]),
        use_expr=np.concatenate([b.use_expr for b in banks]),
        kind=tuple(kd for b in banks for kd in b.kind),
    )


# --------------------------------------------------------------------------------------------
# Generators
# --------------------------------------------------------------------------------------------


def constant(box: ParamBox, values: Array, kind: str = "constant", *,
             clip: bool = True) -> SignalBank:
    """Constant σ per scenario, ``values`` (S, P), clipped into the box unless ``clip`` is
    False (e.g. to run the plant at the nominal values of a biased nominal model).

    Parameters
    ----------
    box
        The parameter box.
    values
        σ per scenario, shape (S, P) (or (P,) for one).
    kind
        Label of every scenario.
    clip
        Whether to clip ``values`` into the box.

    Returns
    -------
    SignalBank
        S constant signals.
    """
    v = np.atleast_2d(np.asarray(values, dtype=float))
    if clip:
        v = np.clip(v, box.lower, box.upper)
    s, p = v.shape
    z3 = np.zeros((s, p, 0))
    return SignalBank(box, v, z3, np.ones((s, p, 0)), z3, z3, z3, z3,
                      np.zeros((s, p), dtype=bool), (kind,) * s)


def vertices(box: ParamBox, cap: int, rng: np.random.Generator) -> tuple[Array, bool]:
    """Vertices of the box over the parameters with min < max (others at their value).

    Returns (values (V, P), complete): all 2^k vertices when 2^k <= cap, else ``cap``
    distinct vertices drawn at random (complete = False), the all-min and all-max ones
    included.

    Parameters
    ----------
    box
        The parameter box.
    cap
        Largest number of vertices.
    rng
        Generator of the random vertices.

    Returns
    -------
    tuple
        The vertices' values, shape (V, P), and whether every vertex is listed.
    """
    free = np.flatnonzero(box.free)
    k = free.size
    base = box.lower.copy()
    if k == 0:
        return base[None, :], True
    if k <= 30 and 2**k <= cap:
        codes = np.arange(2**k)
        bits = (codes[:, None] >> np.arange(k)[None, :]) & 1
        complete = True
    else:
        bits_list = [np.zeros(k, dtype=np.int64), np.ones(k, dtype=np.int64)]
        seen = {bits_list[0].tobytes(), bits_list[1].tobytes()}
        while len(bits_list) < cap:
            cand = rng.integers(0, 2, size=(2 * cap, k))
            for row in cand:
                key = row.tobytes()
                if key not in seen:
                    seen.add(key)
                    bits_list.append(row)
                    if len(bits_list) >= cap:
                        break
        bits = np.array(bits_list[:cap])
        complete = False
    vals = np.repeat(base[None, :], bits.shape[0], axis=0)
    vals[:, free] = np.where(bits == 1, box.upper[free], box.lower[free])
    return vals, complete


def spec_variation(box: ParamBox) -> SignalBank:
    """The spec's own time variation: each parameter with a ``variation`` follows it, every
    other uncertain parameter sits at the midpoint of its range."""
    use = np.array([v is not None for v in box.variation], dtype=bool)
    bank = constant(box, box.midpoint[None, :], "spec-variation")
    const = np.where(use[None, :], 0.0, bank.const)
    return SignalBank(box, const, bank.ramp_t, bank.ramp_d, bank.ramp_dl, bank.sin_a,
                      bank.sin_w, bank.sin_p, use[None, :], ("spec-variation",))


def _levels(box: ParamBox, rng: np.random.Generator, shape: tuple[int, ...]) -> Array:
    """Random levels in the box, half of them at a bound (worst cases sit at vertices)."""
    u = rng.random(shape + (box.size,))
    at_bound = rng.random(shape + (box.size,)) < 0.5
    u = np.where(at_bound, np.round(u), u)
    return box.lower + u * (box.upper - box.lower)


def piecewise(box: ParamBox, count: int, horizon: float, rng: np.random.Generator,
              knots: int = 4) -> SignalBank:
    """Random piecewise-constant σ with cosine ramps at the rate bound.

    Each time-varying parameter gets ``knots`` level changes at random times; a change
    ΔL takes d = π|ΔL| / (2 rate) seconds, and the next change starts only after it ends (the
    slopes never add up). Changes that would not end within the horizon are dropped.
    Parameters that do not vary in time get a random constant level.

    Parameters
    ----------
    box
        The parameter box (ranges, rate bounds).
    count
        Number of signals.
    horizon
        Simulated horizon [s].
    rng
        The generator.
    knots
        Level changes per parameter.

    Returns
    -------
    SignalBank
        ``count`` signals.
    """
    lv = _levels(box, rng, (count, knots + 1))                     # (S, M+1, P)
    const = lv[:, 0, :]
    m = knots
    ramp_t = np.zeros((count, box.size, m))
    ramp_d = np.ones((count, box.size, m))
    ramp_dl = np.zeros((count, box.size, m))
    rate = np.where(box.varying, box.rate, 1.0)
    gaps = rng.random((count, box.size, m + 1))
    gaps = gaps / gaps.sum(axis=-1, keepdims=True)                 # random spacing
    t_free = np.zeros((count, box.size))
    cur = const.copy()
    for i in range(m):                                             # loop over knots only
        target = lv[:, i + 1, :]
        dl = target - cur
        d = np.maximum(math.pi * np.abs(dl) / (2.0 * rate), 1e-9)
        start = t_free + gaps[:, :, i] * horizon
        fits = box.varying[None, :] & (start + d <= horizon)
        ramp_t[:, :, i] = start
        ramp_d[:, :, i] = d
        ramp_dl[:, :, i] = np.where(fits, dl, 0.0)
        cur = np.where(fits, target, cur)
        t_free = np.where(fits, start + d, t_free)
    return SignalBank(box, const, ramp_t, ramp_d, ramp_dl, np.zeros((count, box.size, 0)),
                      np.zeros((count, box.size, 0)), np.zeros((count, box.size, 0)),
                      np.zeros((count, box.size), dtype=bool), ("piecewise",) * count)


def smooth(box: ParamBox, count: int, rng: np.random.Generator, terms: int = 3,
           omega_max: float = OMEGA_MAX) -> SignalBank:
    """Random smooth σ: a centre plus ``terms`` sinusoids, inside the box, |σ̇| <= rate.

    Amplitude A = half-range · U(0.5, 1), split by random weights; frequencies are scaled so
    that Σ a_k ω_k <= rate (the largest possible slope), capped at ``omega_max``.

    Parameters
    ----------
    box
        The parameter box (ranges, rate bounds).
    count
        Number of signals.
    rng
        The generator.
    terms
        Sinusoids per parameter.
    omega_max
        Largest angular frequency [rad/s].

    Returns
    -------
    SignalBank
        ``count`` signals.
    """
    half = 0.5 * (box.upper - box.lower)
    amp = half * rng.uniform(0.5, 1.0, size=(count, box.size))
    amp = np.where(box.varying, amp, 0.0)
    lo = box.lower + amp
    hi = box.upper - amp
    centre = lo + rng.random((count, box.size)) * (hi - lo)
    const = np.where(box.varying, centre, _levels(box, rng, (count,)))
    w = rng.random((count, box.size, terms)) + 0.05
    w = w / w.sum(axis=-1, keepdims=True)
    a = amp[:, :, None] * w
    v = rng.uniform(0.2, 1.0, size=(count, box.size, terms))
    slope = np.einsum("spk,spk->sp", a, v)                          # per unit omega_cap
    cap = np.where(slope > 0, box.rate / np.maximum(slope, 1e-300), 0.0)
    cap = np.minimum(cap, omega_max)
    omega = v * cap[:, :, None]
    phase = rng.uniform(0.0, 2 * math.pi, size=(count, box.size, terms))
    # the sinusoids are centred: σ = centre + Σ a sin(.), so |σ - centre| <= amp
    z3 = np.zeros((count, box.size, 0))
    return SignalBank(box, const, z3, np.ones((count, box.size, 0)), z3, a, omega, phase,
                      np.zeros((count, box.size), dtype=bool), ("smooth",) * count)


def piecewise_from_unit(box: ParamBox, u: Array, horizon: float, knots: int,
                        kind: str = "optimiser") -> SignalBank:
    """σ from decision variables in [0, 1] (the optimiser's parametrisation).

    ``u`` has shape (S, P, knots + 1): the initial level and ``knots`` further levels, as
    fractions of [min, max]. Level changes start at t_i = i · horizon / (knots + 1); a change
    is shortened (towards the previous level) when the ramp at the rate bound would not end
    before the next knot, so the rate bound always holds. Parameters constant in time use only
    the first level.

    Parameters
    ----------
    box
        The parameter box (ranges, rate bounds).
    u
        Decision variables, shape (S, P, knots + 1), clipped to [0, 1].
    horizon
        Simulated horizon [s].
    knots
        Level changes per parameter.
    kind
        Label of every scenario.

    Returns
    -------
    SignalBank
        S signals.
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    count = u.shape[0]
    span = box.upper - box.lower
    lv = box.lower[None, None, :] + u.transpose(0, 2, 1) * span[None, None, :]   # (S, M+1, P)
    const = lv[:, 0, :]
    m = knots
    spacing = horizon / (m + 1)
    rate = np.where(box.varying, box.rate, 0.0)
    max_dl = 2.0 * rate * spacing / math.pi
    ramp_t = np.zeros((count, box.size, m))
    ramp_d = np.ones((count, box.size, m))
    ramp_dl = np.zeros((count, box.size, m))
    cur = const.copy()
    for i in range(m):
        dl = np.clip(lv[:, i + 1, :] - cur, -max_dl, max_dl)
        dl = np.where(box.varying[None, :], dl, 0.0)
        ramp_t[:, :, i] = (i + 1) * spacing
        ramp_d[:, :, i] = np.where(np.abs(dl) > 0,
                                   math.pi * np.abs(dl) / (2.0 * np.maximum(rate, 1e-300)), 1.0)
        ramp_dl[:, :, i] = dl
        cur = cur + dl
    return SignalBank(box, const, ramp_t, ramp_d, ramp_dl, np.zeros((count, box.size, 0)),
                      np.zeros((count, box.size, 0)), np.zeros((count, box.size, 0)),
                      np.zeros((count, box.size), dtype=bool), (kind,) * count)
