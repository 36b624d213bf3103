"""Proven brackets of the assumption constants alpha, beta = max ||D^-1 K|| and rho_E1.

Each constant is an extreme over the configuration set x the parameter box. The sampled and
optimised value of :mod:`fjm_verify.assumption_constants` is a real value attained at its
witness, so it is one end of the bracket; this module proves the other end by branch and
bound over boxes of (q, sigma) (docs/proof.md):

1. **Enclosure of D on a box**: :func:`fjm_verify.interval_model.inertia_enclosure`
   (interval arithmetic on the chain computation, outward rounded), giving a midpoint Dm and
   an entrywise radius R with D - Dm in [-R, R] for every point of the box.
2. **A matrix bound on the box**:

   * alpha (a minimum): Weyl's inequality, lambda_min(D) >= lambda_min(Dm) - ||R||, with
     ||D - Dm||_2 <= rho(R) <= ||R||_inf (R is symmetric and non-negative);
   * beta and rho_E1 (maxima, through D^-1): with M = Dm^-1 computed in floating point and
     |I - M D| <= Fr entrywise over the box (the computed residual, its rounding and |M| R),
     D^-1 = sum_k (I - M D)^k M, so |D^-1 - M| <= (Fr + ||Fr||_inf^2 / (1 - ||Fr||_inf) J) |M|
     when ||Fr||_inf < 1/2 (J: all ones); then midpoint-radius products and, where tighter,
     the slope form (docs/proof.md).
3. **Structure used exactly**: D does not depend on q1 (moving the first joint moves every
   body rigidly about or along an axis fixed in the base); K enters ||D^-1 K|| and
   ||E1|| affinely, so their maxima over the stiffness box lie at its vertices, which are
   enumerated; D is affine in the masses and inertia tensors (for fixed centres of mass and
   geometry), so lambda_min(D), concave in them, has its minimum at their vertices.
4. **Branch and bound**: the box with the largest bound is split along the direction in
   which D moves most (maximal smear) until the bound is within the target gap of the best
   value found (box centres and the sampled estimate) or the box budget is spent; the
   bracket states the gap reached.

Floating-point linear algebra: matrix products are bounded with the classical
gamma_k = k u / (1 - k u) (u = 2^-53) error bound; eigenvalues and 2-norms from LAPACK
(eigvalsh, the SVD) are taken with the backward-error allowance 32 n u ||A||, a generous
constant for LAPACK's p(n) u bound; everything else is widened outward. A box on which the
midpoint is ill-conditioned (cond > :data:`~fjm_verify.limits.MAX_CONDITION_D`) or the inverse
cannot be bounded (delta >= 1/2) gets an infinite bound: nothing is claimed there.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import limits
from .branch_and_bound import Search, maximise, relative_gap
from .interval_matrix import (
    _TINY,
    _U,
    IM,
    _gamma,
    _im,
    _inverse,
    _mid_rad,
    chain,
    lapack_norm_up,
    norm_up,
)
from .interval_model import inertia_enclosure
from .model import RobotModel

if TYPE_CHECKING:
    from .spec import ParameterInfo

Array = NDArray[np.float64]

@dataclass(frozen=True)
class Bracket:
    """A proven bound of one constant, next to the estimate that is attained."""

    lower: float
    """Proven lower end (a minimum) or the attained estimate (a maximum)."""
    upper: float
    """Attained estimate (a minimum) or proven upper end (a maximum)."""
    method: str
    """How the proven end was obtained (one line)."""
    boxes: int
    """Boxes evaluated."""
    gap: float
    """Relative gap |bound - estimate| / |estimate| reached (inf when the bound is inf)."""
    target_gap: float
    """The gap the run aimed for."""
    max_condition: float
    """Largest condition number of D met (box midpoints and centres)."""
    vertices: int = 1
    """Parameter-box vertices enumerated exactly per box."""
    note: str = ""
    """Why the gap was not closed, where it was not."""
    witness: dict[str, Any] | None = None
    """Where the branch and bound found a value beyond the sampled estimate: the point
    {'q': [...], 'sigma': {...}} (the estimate's end of the bracket is then attained there)."""

    @property
    def closed(self) -> bool:
        """Whether the target gap was reached."""
        return self.gap <= self.target_gap

    @property
    def finite(self) -> bool:
        return math.isfinite(self.lower) and math.isfinite(self.upper)


@dataclass(frozen=True)
class Layout:
    """The variables of the branch and bound: joint positions and parameters in boxes,
    parameters enumerated at the vertices of their range."""

    model: RobotModel
    q_lower: Array
    """Lower end of every joint's interval (q1 is held at it: D does not depend on q1)."""
    q_upper: Array
    split_q: tuple[int, ...]
    """Joints whose position is a box variable (all but the first)."""
    box_params: tuple[str, ...]
    """Parameters that are box variables."""
    box_lower: Array
    box_upper: Array
    vertex_params: tuple[str, ...] = ()
    """Parameters enumerated at the ends of their range."""
    vertex_values: Array = field(default_factory=lambda: np.zeros((1, 0)))
    """(V, len(vertex_params)): every vertex."""
    kbar: Array | None = None
    """Nominal stiffness to use instead of the spec's (a suggested repair)."""

    @property
    def variables(self) -> tuple[int | str, ...]:
        """The box variables, as inertia_enclosure names them: joint indices, then names."""
        return (*self.split_q, *self.box_params)

    @property
    def lower(self) -> Array:
        return np.concatenate([self.q_lower[list(self.split_q)], self.box_lower])

    @property
    def upper(self) -> Array:
        return np.concatenate([self.q_upper[list(self.split_q)], self.box_upper])

    def split(self, x: Array) -> tuple[Array, dict[str, Array]]:
        """Points (B, d) -> q (B, n) and the box parameters."""
        q = np.repeat(self.q_lower[None, :], x.shape[0], axis=0)
        k = len(self.split_q)
        if k:
            q[:, list(self.split_q)] = x[:, :k]
        params = {nm: x[:, k + i] for i, nm in enumerate(self.box_params)}
        return q, params

    def boxes(self, lo: Array, hi: Array) -> tuple[tuple[Array, Array], dict[str, Any]]:
        """Boxes (B, d) -> q intervals and parameter intervals.

        Parameters
        ----------
        lo, hi
            Lower and upper corners of the boxes, shape (B, d) (d = len(:attr:`variables`)).

        Returns
        -------
        tuple
            ((q_lo, q_hi), {name: (lo, hi)}): the joint-position intervals, each of shape (B, n)
            [rad or m] (q1 and every joint not split held at its lower end), and each box
            parameter's interval, arrays of shape (B,).
        """
        q_lo, p_lo = self.split(lo)
        q_hi, p_hi = self.split(hi)
        return (q_lo, q_hi), {nm: (p_lo[nm], p_hi[nm]) for nm in self.box_params}


def _vertex_grid(spec: Any, names: Sequence[str]) -> Array:
    if not names:
        return np.zeros((1, 0))
    ends = [(spec.parameter(nm).min, spec.parameter(nm).max) for nm in names]
    return np.array(list(itertools.product(*ends)), dtype=float)


def layout(spec: Any, model: RobotModel, box_names: Sequence[str],
           vertex_names: Sequence[str] = ()) -> Layout:
    """The branch-and-bound variables for ``spec``: q2..qn over the configuration set,
    ``box_names`` over their ranges, ``vertex_names`` enumerated at their ends.

    Parameters
    ----------
    spec
        The validated spec (configuration set, parameter ranges).
    model
        Its dynamics.
    box_names
        Uncertain parameters that become box variables.
    vertex_names
        Those of ``box_names`` enumerated at the ends of their ranges instead.

    Returns
    -------
    Layout
        The variables, with the spec's nominal stiffness (``kbar`` None).
    """
    from .assumption_constants import configuration_set  # bounds imports this module

    cfg = configuration_set(spec)
    box = [nm for nm in box_names if nm not in vertex_names]
    return Layout(
        model=model,
        q_lower=np.array(cfg.lower, dtype=float), q_upper=np.array(cfg.upper, dtype=float),
        split_q=tuple(range(1, spec.n)),
        box_params=tuple(box),
        box_lower=np.array([spec.parameter(nm).min for nm in box], dtype=float),
        box_upper=np.array([spec.parameter(nm).max for nm in box], dtype=float),
        vertex_params=tuple(vertex_names), vertex_values=_vertex_grid(spec, vertex_names),
    )


def _affine_norm_max(fc: IM, c: Array, r: Array, half: Array, top: int = 6) -> Array:
    """Upper bound of max ||f(x)|| over each box from the slope form
    f(x) = f(c) + sum_i G_i (x_i - c_i) with f(c) in ``fc``, |G_i - c_i| <= r_i entrywise and
    |x_i - c_i| <= half_i: the norm of the affine part is convex, so its maximum over the
    ``top`` directions that move it most is at a vertex; the other directions, the slope radii
    and the centre radius add their entrywise bounds."""
    b, d = half.shape
    n = fc.mid.shape[-1]
    if d == 0:
        return fc.norm()
    weight = np.abs(c).sum(axis=(-2, -1)) * half
    order = np.argsort(-weight, axis=1, kind="stable")
    k = min(top, d)
    rows = np.arange(b)[:, None]
    lead, rest = order[:, :k], order[:, k:]
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=k)))        # (V, k)
    cl = c[rows, lead] * half[rows, lead][:, :, None, None]                 # (b, k, n, n)
    mats = fc.mid[:, None] + np.einsum("vk,bkij->bvij", signs, cl)          # (b, V, n, n)
    vert = lapack_norm_up(mats.reshape(-1, n, n)).reshape(b, -1).max(axis=1)
    extra = (fc.rad + np.einsum("bkij,bk->bij", r, half)
             + _gamma(k + 2) * (np.abs(fc.mid) + np.abs(cl).sum(axis=1)))
    if rest.shape[1]:
        extra = extra + np.einsum("bkij,bk->bij", np.abs(c[rows, rest]), half[rows, rest])
    return (vert + norm_up(extra * (1.0 + _gamma(d + 4)))) * (1.0 + 4 * _U)


@dataclass(frozen=True)
class _Enclosed:
    """Enclosures on a batch of boxes and at their centres."""

    lo: Array
    hi: Array
    dlo: Array
    dhi: Array
    c_lo: Array
    c_hi: Array
    half: Array


def _enclose(lay: Layout, lo: Array, hi: Array, params: dict[str, Any] | None = None, *,
             nominal: bool = False) -> _Enclosed:
    """D on the boxes (with derivatives in every box variable) and at the box centres;
    ``params`` adds fixed parameter intervals, ``nominal`` holds every box parameter at its
    nominal value (Dbar: its derivatives in them are then 0)."""
    q, p = lay.boxes(lo, hi)
    c = 0.5 * (lo + hi)
    qc, pc = lay.boxes(c, c)
    if nominal:
        p, pc = {}, {}
    p.update(params or {})
    pc.update(params or {})
    d_lo, d_hi, g_lo, g_hi = inertia_enclosure(lay.model, q, p, lay.variables)
    c_lo, c_hi, _, _ = inertia_enclosure(lay.model, qc, pc)
    # x - c lies within half = max(hi - c, c - lo), rounded up
    half = np.maximum(hi - c, c - lo) * (1.0 + 4 * _U)
    # the mean-value form D(c) + sum_i dD/dx_i (x_i - c_i) encloses D as well: intersect
    with np.errstate(all="ignore"):
        spread = np.einsum("bkij,bk->bij", np.maximum(np.abs(g_lo), np.abs(g_hi)), half)
        spread = spread * (1.0 + (half.shape[1] + 4) * _U) + _TINY
        mv_lo, mv_hi = c_lo - spread, c_hi + spread
        mv_lo = mv_lo - np.abs(mv_lo) * 4 * _U
        mv_hi = mv_hi + np.abs(mv_hi) * 4 * _U
    ok = np.isfinite(mv_lo) & np.isfinite(mv_hi)
    d_lo = np.where(ok, np.maximum(d_lo, mv_lo), d_lo)
    d_hi = np.where(ok, np.minimum(d_hi, mv_hi), d_hi)
    return _Enclosed(d_lo, d_hi, g_lo, g_hi, c_lo, c_hi, half)


def _smear(e: _Enclosed) -> Array:
    """How much D can move along each box variable: sum over entries of |dD/dx_i| half_i
    (the direction to split first, Kearfott's maximal smear)."""
    with np.errstate(all="ignore"):
        g = np.maximum(np.abs(e.dlo), np.abs(e.dhi)).sum(axis=(-2, -1))
        out = g * e.half
    return np.where(np.isfinite(out), out, np.inf)


def _centre_condition(e: _Enclosed) -> Array:
    """Condition number of D at the box centres (what a solve there would lose)."""
    dm = 0.5 * (e.c_lo + e.c_hi)
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(dm), axis=(-2, -1))
        cond = np.linalg.cond(np.where(ok[:, None, None], dm, np.eye(dm.shape[-1])))
    return np.where(ok & np.isfinite(cond), cond, np.inf)


def alpha_lower(lay: Layout, lo: Array, hi: Array) -> tuple[Array, Array, Array]:
    """Proven lower bound of lambda_min(D) on each box (min over the vertex parameters),
    and the condition number of the midpoints.

    Two valid bounds, the larger is kept: Weyl on the natural enclosure, and the slope
    form D(x) = D(c) + sum_i G_i (x_i - c_i) with G_i in the enclosure of dD/dx_i: the
    affine part's lambda_min is concave, so its minimum is at a vertex of the box, and the
    rest is a symmetric perturbation bounded by Weyl.

    Parameters
    ----------
    lay
        The branch-and-bound variables.
    lo, hi
        Lower and upper corners of the boxes, shape (B, d).

    Returns
    -------
    tuple of ndarray
        The proven lower bound of lambda_min(D) (-inf where an enclosure is not finite), the
        condition number of D at the box centres and the smear per variable, shapes (B,),
        (B,) and (B, d).
    """
    b = lo.shape[0]
    out = np.full(b, np.inf)
    cond = np.zeros(b)
    smear: Array | None = None
    for vert in lay.vertex_values:
        pv = {nm: (np.full(b, vert[k]), np.full(b, vert[k]))
              for k, nm in enumerate(lay.vertex_params)}
        e = _enclose(lay, lo, hi, pv)
        dm, r = _mid_rad(e.lo, e.hi)
        n = dm.shape[-1]
        finite = np.all(np.isfinite(e.lo) & np.isfinite(e.hi), axis=(-2, -1)) & \
            np.all(np.isfinite(e.dlo) & np.isfinite(e.dhi), axis=(-3, -2, -1))
        dm = np.where(finite[:, None, None], dm, np.eye(n))
        ev = np.linalg.eigvalsh(dm)
        scale = np.abs(dm).sum(axis=-1).max(axis=-1)
        weyl = ev[:, 0] - 32 * n * _U * scale - r.sum(axis=-1).max(axis=-1) * (1 + 2 * n * _U)
        slope = _alpha_slope(e)
        low = np.where(finite, np.maximum(weyl, slope), -np.inf)
        out = np.minimum(out, low)
        cond = np.maximum(cond, _centre_condition(e))
        smear = _smear(e) if smear is None else np.maximum(smear, _smear(e))
    assert smear is not None
    return out, cond, smear


def _alpha_slope(e: _Enclosed, top: int = 6) -> Array:
    b, d = e.half.shape
    fc, rc = _mid_rad(e.c_lo, e.c_hi)
    n = fc.shape[-1]
    gm, gr = _mid_rad(e.dlo, e.dhi)
    if not np.all(np.isfinite(fc)) or not np.all(np.isfinite(gm)):
        return np.full(b, -np.inf)
    weight = np.abs(gm).sum(axis=(-2, -1)) * e.half
    order = np.argsort(-weight, axis=1, kind="stable")
    k = min(top, d)
    rows = np.arange(b)[:, None]
    lead, rest = order[:, :k], order[:, k:]
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=k)))
    cl = gm[rows, lead] * e.half[rows, lead][:, :, None, None]
    mats = fc[:, None] + np.einsum("vk,bkij->bvij", signs, cl)
    ev = np.linalg.eigvalsh(mats.reshape(-1, n, n))[:, 0].reshape(b, -1).min(axis=1)
    absum = np.abs(fc) + np.abs(cl).sum(axis=1)
    pert = rc + np.einsum("bkij,bk->bij", gr, e.half) + _gamma(k + 2) * absum
    if rest.shape[1]:
        pert = pert + np.einsum("bkij,bk->bij", np.abs(gm[rows, rest]), e.half[rows, rest])
    scale = absum.sum(axis=-1).max(axis=-1)
    return ev - 32 * n * _U * scale - pert.sum(axis=-1).max(axis=-1) * (1 + 2 * n * _U)


#: Most stiffness vertices the proofs of beta and rho_E1 enumerate (2^8: eight uncertain
#: stiffnesses); beyond it the proof is not attempted (:func:`stiffness_vertices`).
MAX_STIFFNESS_VERTICES = 256


def stiffness_vertices(spec: Any) -> int:
    """How many vertices the stiffness box has: 2^m for m stiffnesses with min < max (a
    known stiffness is one value, not two ends)."""
    ranges = [spec.parameter(f"links[{i}].joint.stiffness") for i in range(spec.n)]
    return 2 ** sum(1 for p in ranges if p.min < p.max)


def stiffness_proof_refused(spec: Any) -> str | None:
    """Why the proofs of beta and rho_E1 are not attempted for ``spec`` (more stiffness
    vertices than :data:`MAX_STIFFNESS_VERTICES`), or None when they are."""
    count = stiffness_vertices(spec)
    if count <= MAX_STIFFNESS_VERTICES:
        return None
    return (f"not proven: the proof enumerates the stiffness at the {count} vertices of its "
            f"box, more than its limit {MAX_STIFFNESS_VERTICES} (at most 8 uncertain "
            "stiffnesses); the value is the sampled estimate")


def _stiffness(lay: Layout, spec: Any, b: int) -> tuple[Array, Array]:
    """The stiffness vertices (V, n) and the nominal stiffness (n,)."""
    names = [f"links[{i}].joint.stiffness" for i in range(spec.n)]
    refused = stiffness_proof_refused(spec)
    if refused:
        raise ValueError(f"{stiffness_vertices(spec)} stiffness vertices: {refused} (check "
                         "stiffness_proof_refused first)")
    # Each joint's distinct ends only: a known stiffness adds no factor of 2 (a 32-joint
    # arm with known stiffnesses enumerated 2^32 equal tuples before they were deduplicated).
    ends = [sorted({spec.parameter(nm).min, spec.parameter(nm).max}) for nm in names]
    verts = np.array(list(itertools.product(*ends)), dtype=float)
    kbar = lay.kbar if lay.kbar is not None else \
        np.array([spec.parameter(nm).nominal for nm in names], dtype=float)
    return verts, kbar


def _top(vertices: int) -> int:
    """Directions enumerated at vertices in the slope form, fewer when many stiffness
    vertices are enumerated too (about 256 norms per box)."""
    return max(1, min(6, int(math.log2(max(2, 256 // max(1, vertices))))))


def _slopes(e: _Enclosed) -> list[IM]:
    """dD/dx_i over each box, as interval matrices."""
    return [_im(e.dlo[:, i], e.dhi[:, i]) for i in range(e.half.shape[1])]


def beta_upper(lay: Layout, spec: Any, lo: Array, hi: Array
               ) -> tuple[Array, Array, Array]:
    """Proven upper bound of max ||D^-1 K|| on each box (K over its box, exactly at its
    vertices), and the condition numbers at the centres: the smaller of the bound from the
    enclosure of D^-1 and the slope form with d(D^-1 K)/dx_i = -Y dD_i Y K.

    Parameters
    ----------
    lay
        The branch-and-bound variables.
    spec
        The validated spec (stiffness ranges and nominal values).
    lo, hi
        Lower and upper corners of the boxes, shape (B, d).

    Returns
    -------
    tuple of ndarray
        The proven upper bound (inf where D^-1 cannot be enclosed), the condition number of
        D at the box centres and the smear per variable, shapes (B,), (B,) and (B, d).
    """
    b = lo.shape[0]
    e = _enclose(lay, lo, hi)
    inv, cinv = _inverse(e.lo, e.hi), _inverse(e.c_lo, e.c_hi)
    y = inv.y
    dyd = [IM(-t.mid, t.rad) for t in (chain(y, g, y) for g in _slopes(e))]
    verts, _ = _stiffness(lay, spec, b)
    d = e.half.shape[1]
    out = np.full(b, -np.inf)
    for k in verts:
        natural = y.cols(k).norm()
        cs = [t.cols(k) for t in dyd]
        c = np.stack([t.mid for t in cs], axis=1) if d else np.zeros((b, 0) + y.mid.shape[1:])
        r = np.stack([t.rad for t in cs], axis=1) if d else c
        slope = _affine_norm_max(cinv.y.cols(k), c, r, e.half, _top(len(verts)))
        out = np.maximum(out, np.minimum(natural, slope))
    return np.where(inv.ok & cinv.ok, out, np.inf), _centre_condition(e), _smear(e)


def _kbar_inv_rows(x: IM, inv_kbar: Array) -> IM:
    """Kbar^-1 X with inv_kbar = fl(1 / kbar): rows() bounds the rounding of the product for
    the float vector; inv_kbar itself is within u (relative) of 1 / kbar, which moves the
    product by at most u |diag(inv_kbar) X|, widened here. (Before anything is subtracted:
    E1 = Kbar^-1 X - I has diagonal entries near 0 where those of Kbar^-1 X are near 1, so a
    widening relative to E1 would not cover it.)"""
    t = x.rows(inv_kbar)
    return IM(t.mid, t.rad + 4 * _U * (np.abs(t.mid) + t.rad))


def e1_upper(lay: Layout, spec: Any, lo: Array, hi: Array) -> tuple[Array, Array, Array]:
    """Proven upper bound of max ||Kbar^-1 Dbar D^-1 K - I|| on each box (Dbar: D at the
    nominal parameters), and the condition numbers at the centres: the smaller of the
    bound from the enclosures and the slope form with
    dE1/dx_i = Kbar^-1 (dDbar_i - Dbar Y dD_i) Y K.

    Parameters
    ----------
    lay
        The branch-and-bound variables (``lay.kbar``: a suggested nominal stiffness).
    spec
        The validated spec (stiffness ranges and nominal values).
    lo, hi
        Lower and upper corners of the boxes, shape (B, d).

    Returns
    -------
    tuple of ndarray
        The proven upper bound (inf where D^-1 or Dbar cannot be enclosed), the condition
        number of D at the box centres and the smear per variable, shapes (B,), (B,) and
        (B, d).
    """
    b = lo.shape[0]
    n = spec.n
    eye = IM(np.broadcast_to(np.eye(n), (b, n, n)), np.zeros((b, n, n)))
    e = _enclose(lay, lo, hi)
    eb = _enclose(lay, lo, hi, nominal=True)
    inv, cinv = _inverse(e.lo, e.hi), _inverse(e.c_lo, e.c_hi)
    y = inv.y
    dbar, dbar_c = _im(eb.lo, eb.hi), _im(eb.c_lo, eb.c_hi)
    dby = chain(dbar, y)
    slopes = [chain(gb, y) - chain(dbar, y, g, y)
              for gb, g in zip(_slopes(eb), _slopes(e), strict=True)]
    centre = chain(dbar_c, cinv.y)
    verts, kbar = _stiffness(lay, spec, b)
    inv_kbar = 1.0 / kbar       # rounded: _kbar_inv_rows widens for it
    d = e.half.shape[1]
    finite = np.all(np.isfinite(eb.lo) & np.isfinite(eb.hi), axis=(-2, -1))
    out = np.full(b, -np.inf)
    for k in verts:
        natural = (_kbar_inv_rows(dby.cols(k), inv_kbar) - eye).norm()
        fc = _kbar_inv_rows(centre.cols(k), inv_kbar) - eye
        cs = [_kbar_inv_rows(t.cols(k), inv_kbar) for t in slopes]
        c = np.stack([t.mid for t in cs], axis=1) if d else np.zeros((b, 0, n, n))
        r = np.stack([t.rad for t in cs], axis=1) if d else c
        slope = _affine_norm_max(fc, c, r, e.half, _top(len(verts)))
        out = np.maximum(out, np.minimum(natural, slope))
    return (np.where(inv.ok & cinv.ok & finite, out, np.inf), _centre_condition(e),
            _smear(e))


# --------------------------------------------------------------------------------------------
# The constants
# --------------------------------------------------------------------------------------------


def _is_affine_in_d(info: ParameterInfo) -> bool:
    """Masses and inertia-tensor entries: D is affine in them for fixed geometry."""
    return info.role in ("mass", "inertia")


def _points(lay: Layout, x: Array, extra: dict[str, Array] | None = None
            ) -> tuple[Array, dict[str, Array]]:
    q, params = lay.split(x)
    if extra:
        params.update(extra)
    return q, params


def prove_alpha(spec: Any, model: RobotModel, d_names: Sequence[str], estimate: float,
                witness_x: Array | None, *, gap: float, max_boxes: int) -> Bracket:
    """Proven lower bound of alpha = min lambda_min(D) (``d_names``: the uncertain
    parameters that enter D).

    Parameters
    ----------
    spec
        The validated spec.
    model
        Its dynamics.
    d_names
        Uncertain parameters that enter D or K (stiffnesses are dropped here).
    estimate
        The sampled minimum; the bracket's upper end is the smaller of it and any value the
        search attains.
    witness_x
        The point of the estimate (not used).
    gap
        Target relative gap between the ends.
    max_boxes
        Box budget.

    Returns
    -------
    Bracket
        [proven lower bound, attained value] of alpha, with the witness of the attained value
        when the search beat ``estimate`` (else None).
    """
    d_names = [nm for nm in d_names if spec.parameter_info(nm).role != "stiffness"]
    affine = [nm for nm in d_names if _is_affine_in_d(spec.parameter_info(nm))]
    vertex = affine if len(affine) <= 8 else []
    lay = layout(spec, model, d_names, vertex)

    def bound(lo: Array, hi: Array) -> tuple[Array, Array, Array]:
        low, cond, smear = alpha_lower(lay, lo, hi)
        return -low, cond, smear

    def value(x: Array) -> Array:
        out = np.full(x.shape[0], np.inf)
        for vert in lay.vertex_values:
            q, params = _points(lay, x, {nm: np.full(x.shape[0], vert[k])
                                         for k, nm in enumerate(lay.vertex_params)})
            out = np.minimum(out, np.linalg.eigvalsh(model.inertia(q, params or None))[:, 0])
        return -out

    res = maximise(bound, value, lay.lower, lay.upper, gap=gap, max_boxes=max_boxes,
                   start=-estimate)
    lower = -res.upper
    best = -res.best
    witness = None
    if res.best_x is not None:
        x = res.best_x[None, :]
        vals = []
        for vert in lay.vertex_values:
            q, params = _points(lay, x, {nm: np.full(1, vert[k])
                                         for k, nm in enumerate(lay.vertex_params)})
            vals.append(float(np.linalg.eigvalsh(model.inertia(q, params or None))[0, 0]))
        vert = lay.vertex_values[int(np.argmin(vals))]
        witness = _witness(lay, res.best_x, {nm: float(vert[k])
                                             for k, nm in enumerate(lay.vertex_params)})
    return Bracket(
        lower=lower, upper=best,
        method="interval enclosure of D on boxes of (q2..qn, parameters) + Weyl's inequality"
               + (f"; masses and inertias at the {len(lay.vertex_values)} vertices of their "
                  "box (lambda_min is concave in them)" if vertex else ""),
        boxes=res.boxes, gap=relative_gap(lower, best), target_gap=gap,
        max_condition=res.max_condition, vertices=len(lay.vertex_values),
        note=_note(lower, best, gap, res, max_boxes), witness=witness)


def _witness(lay: Layout, x: Array | None, extra: dict[str, float]) -> dict[str, Any] | None:
    if x is None:
        return None
    q, params = lay.split(np.asarray(x, dtype=float)[None, :])
    sigma = {nm: float(v[0]) for nm, v in params.items()}
    sigma.update(extra)
    return {"q": [float(v) for v in q[0]], "sigma": sigma}


def _note(bound: float, best: float, gap: float, res: Search, max_boxes: int) -> str:
    g = relative_gap(bound, best)
    if g <= gap:
        return ""
    if res.max_condition > limits.MAX_CONDITION_D:
        return (f"D is near-singular on part of the set (condition number up to "
                f"{res.max_condition:.3g} > {limits.MAX_CONDITION_D:.0e}): no bound through "
                "D^-1 is trusted there")
    if not math.isfinite(bound):
        return (f"the box budget ({max_boxes}) ran out before every box had a finite bound; "
                "raise verification.brackets.boxes")
    return (f"gap {g:.3g} > {gap:.3g} when the box budget ({max_boxes}) ran out; raise "
            "verification.brackets.boxes")


def _max_over_k(spec: Any, lay: Layout, x: Array,
                fn: Callable[[Array, dict[str, Array]], Array]) -> Array:
    verts, _ = _stiffness(lay, spec, x.shape[0])
    names = [f"links[{i}].joint.stiffness" for i in range(spec.n)]
    out = np.full(x.shape[0], -np.inf)
    for k in verts:
        q, params = _points(lay, x, {nm: np.full(x.shape[0], k[i])
                                     for i, nm in enumerate(names)})
        out = np.maximum(out, fn(q, params))
    return out


def trusted_solve(d: Array, k: Array) -> Array:
    """D^-1 K for a batch, NaN where D is exactly singular in floating point (LAPACK then
    refuses the whole batch) or its condition number exceeds MAX_CONDITION_D: there the float
    solve is not an attained value (a value found there must not become the attained end of
    a bracket), as everywhere else in the tool.

    Parameters
    ----------
    d
        D, shape (B, n, n).
    k
        Right-hand sides (K), shape (B, n, n).

    Returns
    -------
    ndarray
        D^-1 K, shape (B, n, n), NaN in the rows of the batch where D is untrusted.
    """
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(d)
    bad = ~(np.isfinite(cond) & (cond <= limits.MAX_CONDITION_D))
    safe = np.where(bad[:, None, None], np.eye(d.shape[-1]), d)
    out = np.asarray(np.linalg.solve(safe, k), dtype=float)
    out[bad] = np.nan
    return out


def norm2(x: Array) -> Array:
    """||X||_2 per matrix, NaN where X is not finite (the SVD refuses NaN)."""
    out = np.full(x.shape[0], np.nan)
    ok = np.all(np.isfinite(x), axis=(-2, -1))
    if np.any(ok):
        try:
            out[ok] = np.linalg.norm(x[ok], ord=2, axis=(-2, -1))
        except np.linalg.LinAlgError:   # the SVD did not converge: no value there
            pass
    return out


def prove_max(which: str, spec: Any, model: RobotModel, d_names: Sequence[str],
              estimate: float, *, gap: float, max_boxes: int,
              nominal: Mapping[str, float] | None = None) -> Bracket:
    """Proven upper bound of beta = max ||D^-1 K|| (``which='beta'``) or of
    rho_E1 = max ||Kbar^-1 Dbar D^-1 K - I|| (``which='rho_E1'``); ``nominal`` replaces
    nominal values (Kbar and Dbar of a suggested repair).

    Parameters
    ----------
    which
        'beta' or 'rho_E1'.
    spec
        The validated spec.
    model
        Its dynamics.
    d_names
        Uncertain parameters that enter D or K (stiffnesses are enumerated at their vertices,
        the others become box variables).
    estimate
        The sampled maximum; the bracket's lower end is the larger of it and any value the
        search attains.
    gap
        Target relative gap between the ends.
    max_boxes
        Box budget.
    nominal
        Nominal values that replace the spec's by name; None: the spec's.

    Returns
    -------
    Bracket
        [attained value, proven upper bound], with the witness of the attained value when the
        search beat ``estimate`` (else None).
    """
    inertial = [nm for nm in d_names if spec.parameter_info(nm).role != "stiffness"]
    kbar = None
    if nominal:
        model = dataclasses.replace(model, nominal=MappingProxyType({**model.nominal,
                                                                      **nominal}))
        kbar = np.array([model.nominal[f"links[{i}].joint.stiffness"] for i in range(spec.n)],
                        dtype=float)
    lay = dataclasses.replace(layout(spec, model, inertial), kbar=kbar)
    n = spec.n
    kbar = _stiffness(lay, spec, 1)[1]

    def d_inv_k(q: Array, params: dict[str, Array]) -> Array:
        d = model.inertia(q, params)
        k = model.stiffness(params)
        return trusted_solve(d, np.broadcast_to(k, d.shape))

    def beta_value(q: Array, params: dict[str, Array]) -> Array:
        return norm2(d_inv_k(q, params))

    def e1_value(q: Array, params: dict[str, Array]) -> Array:
        dbar = model.inertia(q, None)
        e1 = dbar @ d_inv_k(q, params) / kbar[:, None] - np.eye(n)
        return norm2(e1)

    point = beta_value if which == "beta" else e1_value
    box_fn = beta_upper if which == "beta" else e1_upper

    def bound(lo: Array, hi: Array) -> tuple[Array, Array, Array]:
        return box_fn(lay, spec, lo, hi)

    def value(x: Array) -> Array:
        with np.errstate(all="ignore"):
            return _max_over_k(spec, lay, x, point)

    res = maximise(bound, value, lay.lower, lay.upper, gap=gap, max_boxes=max_boxes,
                   start=estimate)
    verts = _stiffness(lay, spec, 1)[0]
    nk = len(verts)
    witness = None
    if res.best_x is not None:
        names = [f"links[{i}].joint.stiffness" for i in range(spec.n)]
        vals = []
        for k in verts:
            q, params = _points(lay, res.best_x[None, :],
                                {nm: np.full(1, k[i]) for i, nm in enumerate(names)})
            with np.errstate(all="ignore"):
                vals.append(float(point(q, params)[0]))
        kbest = verts[int(np.nanargmax(vals))]
        witness = _witness(lay, res.best_x, {nm: float(kbest[i]) for i, nm in enumerate(names)})
    return Bracket(
        lower=res.best, upper=res.upper,
        method="interval enclosure of D on boxes of (q2..qn, inertial parameters), a "
               "Neumann-series bound of D^-1 around the midpoint inverse"
               + (f"; stiffness at the {nk} vertices of its box (the norm is convex in K)"
                  if nk > 1 else ""),
        boxes=res.boxes, gap=relative_gap(res.upper, res.best), target_gap=gap,
        max_condition=res.max_condition, vertices=nk,
        note=_note(res.upper, res.best, gap, res, max_boxes), witness=witness)


__all__ = ["IM", "MAX_STIFFNESS_VERTICES", "Bracket", "Layout", "Search", "alpha_lower",
           "beta_upper", "chain", "e1_upper", "lapack_norm_up", "layout", "maximise", "norm2",
           "norm_up", "prove_alpha", "prove_max", "relative_gap", "stiffness_proof_refused",
           "stiffness_vertices", "trusted_solve"]
