"""The SDP synthesis of P1, P2 under an explicit gain budget.

The problem (``docs/lyapunov.md``, section 4) is compiled once with cvxpy, the gains and the
1-D search variable as DPP parameters, and solved with Clarabel; P_i is restricted to the
per-joint 2 x 2 blocks (each LMI a second-order cone) or kept dense. It minimises d_z of (59)
under lambda_max(P_i) <= c_i (THEORY.md pitfall 1): for the paper's certificate it maximises
geo_mean(gamma1, gamma3) of (55) at a level t of lambda_max(P_i), with (54) at the best tau1
as an LMI; for the joint certificate it maximises gamma1 at a rate kappa. The 1-D search is a
log-spaced grid refined by bounded Brent (``scipy.optimize.minimize_scalar``), each point
scored by the d_z numpy recomputes; solver statuses are mapped by
:func:`~fjm_verify.lyapunov.status.map_status` and the best answer is re-checked
(:func:`~fjm_verify.lyapunov.verification.recheck`).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import scipy.optimize

from ..errors import SolverError
from .analysis import LyapunovResult, _assemble
from .condition54 import best_tau1
from .design import BoundaryLayers, CouplingBound, GainBudget, Gains
from .equations import lyapunov_from_p
from .errors import LyapunovError
from .status import SolverStatus, map_status
from .tolerances import FloatArray
from .ultimate import _ultimate_bounds
from .verification import SolverInfo, recheck


@dataclass(frozen=True)
class _Candidate:
    """One solve of the synthesis SDP at a fixed value of the 1-D search variable."""

    param: float
    raw: str
    status: SolverStatus
    vals: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None
    claimed: dict[str, float]
    solve_time: float | None
    iterations: int | None


class _SynthesisSDP:
    """The synthesis problem, compiled once (gains and the 1-D search variable are cvxpy
    Parameters, DPP) and re-solved.

    ``per-joint`` structure: P_i restricted to joint j's (e_j, de_j) block, 2 x 2 each; exact
    by symmetry (docs/lyapunov.md, section 5), every 2 x 2 LMI written as a second-order
    cone. ``dense``: full 2n x 2n P_i, Q_i with PSD constraints (reference, slower).

    young-46, at a level t in [min c_i, max c_i]: maximise geo_mean(gamma1, gamma3) subject to
    lambda_max(P_i) <= min(t, c_i) and [[l1 - gamma3, -r], [-r, l2 - gamma3]] >= 0.
    joint, at a rate kappa: maximise gamma1 subject to lambda_max(P_i) <= t_i <= c_i and
    [[l1 - kappa t1, -r], [-r, l2 - kappa t2]] >= 0.
    """

    def __init__(
        self,
        n: int,
        coupling: CouplingBound,
        budget: GainBudget,
        objective: Literal["young-46", "joint"],
        structure: Literal["per-joint", "dense"],
    ) -> None:
        import cvxpy as cp

        if objective not in ("young-46", "joint"):
            raise ValueError(f"objective must be 'young-46' or 'joint', got {objective!r}")
        if structure not in ("per-joint", "dense"):
            raise ValueError(f"structure must be 'per-joint' or 'dense', got {structure!r}")
        self.n, self.structure, self.objective = n, structure, objective
        self.coupling, self.budget = coupling, budget
        self.c = np.array([budget.lam_max_P1, budget.lam_max_P2])
        g1 = cp.Variable(name="gamma1")
        lq = cp.Variable(2, name="lam_min_Q")
        r = cp.Variable(nonneg=True, name="rho_k")
        cons: list[Any] = []
        if objective == "young-46":
            self.level = cp.Parameter(2, pos=True, name="lam_max_P_bound")
            ub: list[Any] = [self.level[0], self.level[1]]
        else:
            self.level = cp.Parameter(nonneg=True, name="kappa")
            t = cp.Variable(2, name="lam_max_P")
            cons.append(t <= self.c)
            ub = [t[0], t[1]]
        if structure == "per-joint":
            self.L = {k: cp.Parameter(n, pos=True, name=k) for k in ("L11", "L21", "L12", "L22")}
            self.p = [cp.Variable((n, 3), name=f"P{i}") for i in (1, 2)]  # p11, p12, p22
            self.q = [cp.Variable((n, 3), name=f"Q{i}") for i in (1, 2)]
            pairs = (("L11", "L21"), ("L12", "L22"))
            for i in range(2):
                p, q = self.p[i], self.q[i]
                lp, lv = self.L[pairs[i][0]], self.L[pairs[i][1]]
                # A^T P + P A = -Q for one joint's [[0, 1], [-lp, -lv]] (docs, section 1).
                cons += [
                    q[:, 0] == 2 * cp.multiply(lp, p[:, 1]),
                    q[:, 1] == cp.multiply(lp, p[:, 2]) + cp.multiply(lv, p[:, 1]) - p[:, 0],
                    q[:, 2] == 2 * cp.multiply(lv, p[:, 2]) - 2 * p[:, 1],
                ]
                cons += [
                    _soc2(cp, p[:, 0] - g1, p[:, 1], p[:, 2] - g1),  # P >= gamma1 I
                    _soc2(cp, ub[i] - p[:, 0], -p[:, 1], ub[i] - p[:, 2]),  # P <= ub I
                    _soc2(cp, q[:, 0] - lq[i], q[:, 1], q[:, 2] - lq[i]),  # Q >= lam I
                ]
            p1 = self.p[0]
            if coupling.form == "tight":
                # ||P1 [0; I]|| = max_j ||(p12_j, p22_j)|| <= rho_k / beta
                cons.append(
                    cp.SOC(
                        cp.hstack([r / coupling.scale] * n),
                        cp.vstack([p1[:, 1], p1[:, 2]]),
                        axis=0,
                    )
                )
            else:
                # ||P1|| = lam_max(P1) <= rho_k alpha / k_max
                s = r / coupling.scale
                cons.append(_soc2(cp, s - p1[:, 0], -p1[:, 1], s - p1[:, 2]))
        else:
            self.A = [cp.Parameter((2 * n, 2 * n), name=f"A{i}") for i in (1, 2)]
            self.P = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"P{i}") for i in (1, 2)]
            self.Q = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"Q{i}") for i in (1, 2)]
            eye = np.eye(2 * n)
            for i in range(2):
                A, P, Q = self.A[i], self.P[i], self.Q[i]
                cons += [
                    Q == -(A.T @ P + P @ A),
                    P - g1 * eye >> 0,
                    ub[i] * eye - P >> 0,
                    Q - lq[i] * eye >> 0,
                ]
            if coupling.form == "tight":
                cons.append(cp.sigma_max(self.P[0][:, n:]) <= r / coupling.scale)
            else:
                cons.append((r / coupling.scale) * eye - self.P[0] >> 0)
        if objective == "young-46":
            g3 = cp.Variable(name="gamma3")
            # [[l1 - g3, -r], [-r, l2 - g3]] >= 0  <=>  some tau1 gives (54) with margin g3.
            cons.append(_soc2(cp, lq[0] - g3, -r, lq[1] - g3))
            goal = cp.geo_mean(cp.hstack([g1, g3]))
            self.g3 = g3
        else:
            cons.append(_soc2(cp, lq[0] - self.level * ub[0], -r, lq[1] - self.level * ub[1]))
            goal = g1
        self.g1 = g1
        self.problem = cp.Problem(cp.Maximize(goal), cons)

    def set_gains(self, gains: Gains) -> None:
        if gains.n != self.n:
            raise ValueError(f"expected gains for {self.n} joints, got {gains.n}")
        if self.structure == "dense":
            self.A[0].value = gains.A1()
            self.A[1].value = gains.A2()
        else:
            gains.A1(), gains.A2()  # Hurwitz check with a clear message
            for k, par in self.L.items():
                par.value = np.asarray(getattr(gains, k), dtype=float)

    def param_range(self, gains: Gains) -> tuple[float, float]:
        """Interval of the 1-D search variable (docs/lyapunov.md, section 4)."""
        if self.objective == "young-46":
            return float(self.c.min()), float(self.c.max())
        # kappa <= lam_min(Q_i)/lam_max(P_i) <= 2 min |Re lambda(A_i)|.
        a1 = -np.linalg.eigvals(gains.A1()).real.max()
        a2 = -np.linalg.eigvals(gains.A2()).real.max()
        return 0.0, float(2.0 * min(a1, a2))

    def solve_at(self, value: float, **solver_opts: Any) -> _Candidate:
        import cvxpy as cp

        if self.objective == "young-46":
            self.level.value = np.minimum(value, self.c)
        else:
            self.level.value = float(value)
        try:
            with warnings.catch_warnings():
                # The status is mapped and acted on below; the warning would only be noise.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self.problem.solve(solver="CLARABEL", **solver_opts)
            raw = str(self.problem.status)
            status = map_status(self.problem)
        except cp.error.SolverError as exc:
            raw, status = f"solver_error: {exc}", "error"
        vals = self._extract() if status in ("optimal", "inaccurate") else None
        claimed: dict[str, float] = {}
        g1_val = self.g1.value
        if vals is not None and g1_val is not None:
            claimed["gamma1"] = float(np.asarray(g1_val))
            if self.objective == "young-46":
                claimed["gamma3"] = float(np.asarray(self.g3.value))
            else:
                claimed["kappa"] = float(value)
        stats = getattr(self.problem, "solver_stats", None)
        return _Candidate(
            param=float(value),
            raw=raw,
            status=status,
            vals=vals,
            claimed=claimed,
            solve_time=getattr(stats, "solve_time", None),
            iterations=getattr(stats, "num_iters", None),
        )

    def _extract(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
        """P1, P2 and the solver's Q1, Q2 as full matrices, or None if there is no value."""
        n = self.n
        if self.structure == "dense":
            vals = [v.value for v in (*self.P, *self.Q)]
            if any(v is None for v in vals):
                return None
            a, b, c, d = (np.asarray(v, dtype=float) for v in vals)
            return a, b, c, d
        out = []
        idx = np.arange(n)
        for var in (*self.p, *self.q):
            if var.value is None:
                return None
            v = np.asarray(var.value, dtype=float)
            M = np.zeros((2 * n, 2 * n))
            M[idx, idx] = v[:, 0]
            M[idx, n + idx] = v[:, 1]
            M[n + idx, idx] = v[:, 1]
            M[n + idx, n + idx] = v[:, 2]
            out.append(M)
        return out[0], out[1], out[2], out[3]


def _soc2(cp: Any, a: Any, b: Any, c: Any) -> Any:
    """[[a, b], [b, c]] >= 0 as a second-order cone: a + c >= ||(a - c, 2 b)||."""
    if getattr(a, "ndim", 0) == 0:
        return cp.SOC(a + c, cp.hstack([a - c, 2 * b]))
    return cp.SOC(a + c, cp.vstack([a - c, 2 * b]), axis=0)


def _solver_name() -> str:
    import clarabel
    import cvxpy as cp

    return f"CLARABEL {clarabel.__version__} via cvxpy {cp.__version__}"


def _d_numpy(
    A1: FloatArray,
    A2: FloatArray,
    P1: FloatArray,
    P2: FloatArray,
    coupling: CouplingBound,
    eps_bar: float,
    objective: Literal["young-46", "joint"],
) -> float:
    """The objective's d_z recomputed from P1, P2 alone (inf if anything is not positive)."""
    P1, P2 = (P1 + P1.T) / 2.0, (P2 + P2.T) / 2.0
    ep1, ep2 = np.linalg.eigvalsh(P1), np.linalg.eigvalsh(P2)
    lq1 = float(np.linalg.eigvalsh(-(A1.T @ P1 + P1 @ A1))[0])
    lq2 = float(np.linalg.eigvalsh(-(A2.T @ P2 + P2 @ A2))[0])
    if not min(ep1[0], ep2[0], lq1, lq2) > 0:
        return math.inf
    rho = coupling.rho_k(P1)
    _, g3 = best_tau1(lq1, lq2, rho)
    young, joint = _ultimate_bounds(ep1, ep2, lq1, lq2, rho, g3, eps_bar)
    return (young if objective == "young-46" else joint).d_z


def _optimise(
    sdp: _SynthesisSDP,
    gains: Gains,
    eps_bar: float,
    *,
    grid: int = 9,
    coarse: bool = False,
    solver_opts: dict[str, Any] | None = None,
) -> tuple[_Candidate | None, float, int]:
    """Best candidate over the 1-D search variable: log-spaced grid, then bounded Brent.

    ``coarse`` (the gain search's inner loop, which only ranks gains): Brent to 1e-2 in
    log(x) instead of 1e-4, and only when the grid's best point is interior (a best point
    at an end of the grid is exact there; refining between it and its neighbour would only
    confirm it). The synthesis of the chosen gains runs the full search again.

    Returns (best candidate or None, its numpy-recomputed d_z, number of solves).
    """
    sdp.set_gains(gains)
    A1, A2 = gains.A1(), gains.A2()
    lo, hi = sdp.param_range(gains)
    opts = solver_opts or {}
    seen: dict[float, tuple[float, _Candidate]] = {}

    def value(x: float) -> float:
        if x in seen:
            return seen[x][0]
        cand = sdp.solve_at(x, **opts)
        if cand.status == "optimal" and cand.vals is not None:
            d = _d_numpy(A1, A2, cand.vals[0], cand.vals[1], sdp.coupling, eps_bar,
                         sdp.objective)
        else:
            d = math.inf
        seen[x] = (d, cand)
        return d

    if sdp.objective == "young-46" and hi <= lo * (1.0 + 1e-12):
        value(hi)
    else:
        if sdp.objective == "young-46":
            xs = np.geomspace(lo, hi, grid)
        else:
            xs = hi * np.geomspace(1e-3, 1.0 - 1e-6, grid)
        ds = [value(float(x)) for x in xs]
        k = int(np.argmin(ds))
        interior = 0 < k < len(xs) - 1
        if math.isfinite(ds[k]) and (interior or not coarse):
            a = math.log(xs[max(k - 1, 0)])
            b = math.log(xs[min(k + 1, len(xs) - 1)])
            if b > a:

                def score(s: float) -> float:
                    d = value(math.exp(s))
                    return math.log(d) if math.isfinite(d) else 1e6

                scipy.optimize.minimize_scalar(
                    score, bounds=(a, b), method="bounded",
                    options={"xatol": 1e-2 if coarse else 1e-4, "maxiter": 30},
                )
    best_d, best = min(seen.values(), key=lambda dc: dc[0])
    if not math.isfinite(best_d):
        # Report the most informative failure: a candidate with values if there is one.
        with_vals = [c for _, c in seen.values() if c.vals is not None]
        return (with_vals[0] if with_vals else best), math.inf, len(seen)
    return best, best_d, len(seen)


def synthesise(
    gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    budget: GainBudget,
    *,
    objective: Literal["young-46", "joint"] = "young-46",
    structure: Literal["per-joint", "dense"] = "per-joint",
    r0: float = 0.0,
    d_target: float | None = None,
    target_ratio: float = 1.5,
    curve_points: int = 64,
    solver_opts: dict[str, Any] | None = None,
) -> LyapunovResult:
    """Search P1, P2 (equivalently Q1, Q2) and tau1 minimising d_z under ``budget``.

    The SDP (docs/lyapunov.md, section 4), with Q_i = -(A_i^T P_i + P_i A_i),
    gamma1 I <= P_i, Q_i >= l_i I and rho_k(P1) <= r:

    * ``young-46`` minimises the paper's d_z^2 = eps_bar gamma2 / (gamma1 gamma3): for a level
      t, lambda_max(P_i) <= min(t, c_i) and maximise geo_mean(gamma1, gamma3) with
      [[l1 - gamma3, -r], [-r, l2 - gamma3]] >= 0 (i.e. (54) at the best tau1); a 1-D search
      over t in [min c_i, max c_i] (a single solve when c1 = c2);
    * ``joint`` minimises d_z^2 = eps_bar / (kappa gamma1): for a rate kappa, maximise gamma1
      with lambda_max(P_i) <= t_i <= c_i and [[l1 - kappa t1, -r], [-r, l2 - kappa t2]] >= 0;
      a 1-D search over kappa in (0, 2 min |Re lambda(A_i)|).

    Every candidate's d_z is recomputed with numpy; the best one is re-checked
    (:func:`recheck`) and the certificate's numbers are the recomputed ones, never the
    solver's.

    Parameters
    ----------
    gains
        L11, L21, L12, L22 (fixed: A1, A2 follow from them).
    coupling
        How rho_k follows from P1.
    layers
        eps1, eps2, lambda_E2 (for eps_bar of (56)).
    budget
        Upper bounds of lambda_max(P1), lambda_max(P2) (the normalisation).
    objective
        Which d_z to minimise: ``young-46`` (the paper's) or ``joint``.
    structure
        ``per-joint`` (P_i built from 2x2 blocks per joint) or ``dense``.
    r0
        Initial radius ||z(0)|| <= r0 for T_z.
    d_target
        Target radius for T_z; None takes ``target_ratio * d_z``.
    target_ratio
        See ``d_target``.
    curve_points
        Points of the T(d) curve.
    solver_opts
        Extra options passed to the solver; None: the defaults.

    Returns
    -------
    LyapunovResult
        The synthesised design ('sdp-synthesis'), its numbers recomputed with numpy and its
        re-check; ``passed`` needs the solver's 'optimal', the re-check and (54).

    Raises
    ------
    SolverError
        If the solver returns no usable point at all.
    """
    n = gains.n
    A1, A2 = gains.A1(), gains.A2()
    sdp = _SynthesisSDP(n, coupling, budget, objective, structure)
    ebar = layers.eps_bar(n)
    t0 = time.perf_counter()
    best, _, solves = _optimise(sdp, gains, ebar, solver_opts=solver_opts)
    wall = time.perf_counter() - t0
    if best is None or best.vals is None:
        raw = best.raw if best is not None else "no solve"
        named = {f: list(getattr(gains, f)) for f in ("L11", "L21", "L12", "L22")}
        raise SolverError(
            f"synthesis SDP: {_solver_name()} returned status "
            f"{best.status if best else 'error'!r} (raw {raw!r}) and no solution for gains "
            f"{named} and budget lam_max(P) <= ({budget.lam_max_P1:.6g}, "
            f"{budget.lam_max_P2:.6g})"
        )
    P1, P2, Q1s, Q2s = best.vals
    rc = recheck(A1, A2, P1, P2, coupling, Q1=Q1s, Q2=Q2s, claimed=best.claimed)
    solver = SolverInfo(
        name=_solver_name(),
        status=best.status,
        raw_status=best.raw,
        verified=rc.passed,
        residual=rc.max_residual,
        solve_time=wall,
        iterations=best.iterations,
        solves=solves,
    )
    # The design is P (it enters mu1, mu2); Q is recomputed from it exactly.
    P1s, P2s = (P1 + P1.T) / 2.0, (P2 + P2.T) / 2.0
    try:
        l1 = lyapunov_from_p(A1, P1s, "1")
        l2 = lyapunov_from_p(A2, P2s, "2")
    except LyapunovError as exc:
        raise SolverError(f"synthesis SDP answer is not a Lyapunov pair: {exc}") from None
    method = f"SDP ({solver.name}); Q = -(A^T P + P A) by numpy"
    l1, l2 = replace(l1, method=method), replace(l2, method=method)
    var = "level t of lam_max(P)" if objective == "young-46" else "rate kappa"
    notes = [
        f"normalisation: lam_max(P1) <= {budget.lam_max_P1:.6g}, lam_max(P2) <= "
        f"{budget.lam_max_P2:.6g} ({budget.source})",
        f"structure {structure}, objective {objective}, 1-D search over the {var}: "
        f"{best.param:.6g} after {solves} solve(s)",
    ]
    if best.status != "optimal":
        notes.append(f"solver status {best.status!r}: the result is reported but never passes")
    return _assemble(
        "sdp-synthesis", gains, l1, l2, coupling, layers, solver, rc,
        tau1=None, r0=r0, d_target=d_target, target_ratio=target_ratio,
        curve_points=curve_points, budget=budget, objective=objective, notes=notes,
    )
