"""The Lyapunov guarantee of one design, and its analysis for the controller as specified.

:class:`LyapunovResult` holds everything Theorem 1 rests on for one pair P1, P2: the
Lyapunov equations (25), (37), rho_k of (47), condition (54), gamma1..gamma3 of (55), eps_bar
of (56), the bounds d(r0) of (57), R_z and d_z of (59), the reaching time T_z of (58) for both
certificates, the provenance and the re-check; its ``to_dict`` is the certificate's
``lyapunov`` / ``synthesis`` block. ``_assemble`` builds it from two solved Lyapunov
equations (for the design as specified and for a synthesised one alike), and :func:`analyse`
does so for the spec's gains with its Q_i or P_i.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .condition54 import Condition54, condition_54
from .design import BoundaryLayers, CouplingBound, GainBudget, Gains
from .equations import (
    LyapunovSolution,
    lam_min_error,
    lyapunov_from_p,
    rho_k_error,
    solve_lyapunov,
)
from .errors import LyapunovError
from .tolerances import RESIDUAL_TOL, FloatArray
from .ultimate import ReachingCurve, UltimateBound, _curve, _ultimate_bounds
from .verification import Recheck, SolverInfo, recheck


@dataclass(frozen=True)
class LyapunovResult:
    """The Lyapunov part of the guarantee for one design (as specified, or synthesised)."""

    method: Literal["as-specified", "sdp-synthesis"]
    """How P1, P2 were obtained."""
    gains: Gains
    """The controller gains of A1, A2."""
    lyap1: LyapunovSolution
    """Eq. (25): A1, P1, Q1 with eigenvalues and residual."""
    lyap2: LyapunovSolution
    """Eq. (37): A2, P2, Q2."""
    coupling: CouplingBound
    """How rho_k was obtained."""
    rho_k: float
    """rho_k >= ||P1 B1|| for this P1."""
    condition: Condition54
    """Condition (54) with its tau1, margins, and the repair when it fails."""
    eps_bar: float
    """eps_bar of (56)."""
    young: UltimateBound
    """The paper's certificate, (46) and (55)."""
    joint: UltimateBound
    """The joint certificate (cross term kept, block-wise bounds on V)."""
    r0: float
    """Initial radius ||z(0)|| <= r0 the reaching times are for."""
    d_target: float
    """Target radius d at which T_z is reported."""
    d_target_rule: str
    """How d_target was chosen ('given' or 'ratio x d_z')."""
    T_z: float
    """Reaching time of the corrected (58) at d_target (young-46); inf if d_target <= d_z."""
    T_z_comparison: float
    """Comparison-lemma reaching time at d_target (young-46); <= T_z."""
    T_z_joint: float
    """Comparison-lemma reaching time at d_target for the joint certificate."""
    curve: ReachingCurve
    """T as a function of d."""
    solver: SolverInfo
    """Provenance of P1, P2 and the outcome of the re-check."""
    recheck: Recheck
    """The independent re-check itself."""
    budget: GainBudget | None = None
    """The normalisation of a synthesis; None for the design as specified."""
    objective: Literal["young-46", "joint"] | None = None
    """Which certificate the synthesis optimised; None for the design as specified."""
    notes: tuple[str, ...] = field(default_factory=tuple)
    """Remarks for the certificate (departures from the paper, limits)."""

    # Convenience views with the paper's names --------------------------------------------
    @property
    def P1(self) -> FloatArray:
        """P1 of (25)."""
        return self.lyap1.P

    @property
    def P2(self) -> FloatArray:
        """P2 of (37)."""
        return self.lyap2.P

    @property
    def Q1(self) -> FloatArray:
        """Q1 of (25)."""
        return self.lyap1.Q

    @property
    def Q2(self) -> FloatArray:
        """Q2 of (37)."""
        return self.lyap2.Q

    @property
    def tau1(self) -> float:
        """tau1 of (46)."""
        return self.condition.tau1

    @property
    def gamma1(self) -> float:
        """min lambda_min(P1, P2)."""
        return self.young.gamma1

    @property
    def gamma2(self) -> float:
        """max lambda_max(P1, P2)."""
        return self.young.gamma2

    @property
    def gamma3(self) -> float:
        """gamma3 of (55) at tau1 (<= 0 when (54) fails)."""
        return self.condition.gamma3

    @property
    def R_z(self) -> float:
        """R_z = sqrt(eps_bar / gamma3) of (59); inf when (54) fails."""
        g3 = self.condition.gamma3
        return math.sqrt(self.eps_bar / g3) if self.condition.holds and g3 > 0 else math.inf

    @property
    def d_z(self) -> float:
        """d_z = R_z sqrt(gamma2 / gamma1) of (59) (young-46 at tau1)."""
        if not self.condition.holds or not self.gamma1 > 0:
            return math.inf  # no bound: (54) fails, or P1/P2 are not numerically definite
        return self.R_z * math.sqrt(self.gamma2 / self.gamma1)

    @property
    def d_uniform(self) -> float:
        """d(r0) of (57): bound on ||z(t)|| for all t >= 0 when ||z(0)|| <= r0, i.e.
        :meth:`uniform_bound` with V0 = gamma2 r0^2.

        The bounding functions rho1, rho2 and the constants must hold on this ball (pitfall
        4): the trajectory is only known to stay inside it.
        """
        return self.uniform_bound(self.gamma2 * self.r0**2)[0]

    def initial_level(self, z0: ArrayLike) -> float:
        """V0 = max V(z(0)) = max z1' P1 z1 + z2' P2 z2 over the rows of ``z0``."""
        z = np.atleast_2d(np.asarray(z0, dtype=float))
        n2 = z.shape[1] // 2
        a, b = z[:, :n2], z[:, n2:]
        return float(np.max(np.einsum("bi,ij,bj->b", a, self.P1, a)
                            + np.einsum("bi,ij,bj->b", b, self.P2, b)))

    def uniform_bound(self, v0: float) -> tuple[float, str]:
        """sup_t ||z(t)|| for initial states with V(z(0)) <= v0, and the rule that gave it.

        The one rule of the certificate: V never exceeds max(V0, its ultimate level), so
        ||z(t)||^2 <= max(V0, level) / gamma1. Young (55): V' < 0 outside ||z|| <= R_z, so the
        level is gamma2 R_z^2; the joint certificate V' <= -kappa V + eps_bar gives eps_bar /
        kappa. The smaller bound is returned; inf when neither certificate holds.
        """
        g1 = float(self.gamma1)
        if not (self.condition.holds and g1 > 0):
            return math.inf, "no bound: condition (54) does not hold"
        best = math.sqrt(max(v0, float(self.gamma2) * float(self.R_z) ** 2) / g1)
        how = "Young (55): V(t) <= max(V0, gamma2 R_z^2)"
        kappa = float(self.joint.rate) if self.joint.holds else 0.0
        if kappa > 0:
            joint = math.sqrt(max(v0, float(self.eps_bar) / kappa) / g1)
            if joint < best:
                best, how = joint, "joint certificate: V(t) <= max(V0, eps_bar/kappa)"
        return best, how + f", V0 = {v0:.6g}"

    @property
    def d_z_best(self) -> float:
        """The smaller of the two certificates' ultimate bounds."""
        return min(self.d_z, self.joint.d_z)

    @property
    def passed(self) -> bool:
        """Solver optimal, re-check passed, and (54) holds."""
        return self.solver.status == "optimal" and self.solver.verified and self.condition.holds

    def to_dict(self) -> dict[str, Any]:
        """The certificate's ``lyapunov`` / ``synthesis`` part, as the fields of
        :class:`fjm_verify.results.Design` (nested stage objects are read by attribute)."""
        c = self.condition
        out: dict[str, Any] = {
            "method": self.method,
            "gains": self.gains,
            "P1": (self.P1),
            "P2": (self.P2),
            "Q1": (self.Q1),
            "Q2": (self.Q2),
            "given": {"1": self.lyap1.given, "2": self.lyap2.given},
            "tau1": c.tau1,
            "tau1_rule": c.tau1_rule,
            "rho_k": self.rho_k,
            "coupling": self.coupling,
            "condition_54": {
                "holds": c.holds,
                "status": c.status,
                "status_best": c.status_best,
                "lam_min_Q1": c.lam_min_Q1,
                "lam_min_Q2": c.lam_min_Q2,
                "margins": [c.margin1, c.margin2],
                "gamma3_best": c.gamma3_best,
                "roundoff": c.roundoff,
                "input_errors": list(c.input_errors),
                "failed": list(c.failed),
                "undecided": list(c.undecided),
                "explanation": c.explanation,
                "repair": None if c.repair is None else {
                    "rho_k_max": (c.repair.rho_k_max),
                    "lam_min_Q1_needed": (c.repair.lam_min_Q1_needed),
                    "lam_min_Q2_needed": (c.repair.lam_min_Q2_needed),
                    "Q1_scale_max": (c.repair.Q1_scale_max),
                    "Q2_scale_min": (c.repair.Q2_scale_min),
                    "tau1_interval": (c.repair.tau1_interval),
                    "text": c.repair.describe(),
                },
            },
            "gamma1": self.gamma1,
            "gamma2": self.gamma2,
            "gamma3": (self.gamma3),
            "eps_bar": self.eps_bar,
            "R_z": (self.R_z),
            "d_z": (self.d_z),
            "r0": self.r0,
            "d_target": (self.d_target),
            "d_target_rule": self.d_target_rule,
            "T_z": (self.T_z),
            "T_z_comparison": (self.T_z_comparison),
            "d_uniform": (self.d_uniform),
            "joint": {
                "holds": self.joint.holds,
                "kappa": self.joint.rate,
                "d_z": (self.joint.d_z),
                "T_z": (self.T_z_joint),
                "d_uniform": (self.joint.uniform_bound(self.r0)),
            },
            "solver": self.solver,
            "recheck": {
                "passed": self.recheck.passed,
                "problems": list(self.recheck.problems),
                "residual": list(self.recheck.residual),
                "resolve_gap": list(self.recheck.resolve_gap),
                "margins": list(self.recheck.margins),
                "margins_roundoff": list(self.recheck.margins_roundoff),
                "condition_status": self.recheck.condition_status,
                "claim_gap": self.recheck.claim_gap,
            },
            "curve": self.curve,
            "notes": list(self.notes),
        }
        if self.budget is not None:
            out["budget"] = {
                "lam_max_P1": self.budget.lam_max_P1,
                "lam_max_P2": self.budget.lam_max_P2,
                "source": self.budget.source,
            }
            out["objective"] = self.objective
        return (out)


def _assemble(
    method: Literal["as-specified", "sdp-synthesis"],
    gains: Gains,
    lyap1: LyapunovSolution,
    lyap2: LyapunovSolution,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    solver: SolverInfo,
    rc: Recheck,
    *,
    tau1: float | None,
    r0: float,
    d_target: float | None,
    target_ratio: float,
    curve_points: int,
    budget: GainBudget | None = None,
    objective: Literal["young-46", "joint"] | None = None,
    notes: Sequence[str] = (),
) -> LyapunovResult:
    if not (r0 >= 0 and math.isfinite(r0)):
        raise LyapunovError(f"r0 must be a finite radius >= 0, got {r0}")
    if not target_ratio > 1:
        raise LyapunovError(f"target_ratio must be > 1 (T_z diverges at d_z), got {target_ratio}")
    rho = coupling.rho_k(lyap1.P)
    lam_err = tuple(lam_min_error(s.A, s.P, s.Q, s.residual) for s in (lyap1, lyap2))
    cond = condition_54(float(lyap1.eig_Q[0]), float(lyap2.eig_Q[0]), rho, tau1,
                        lam_err=(lam_err[0], lam_err[1]),
                        rho_err=rho_k_error(rho, lyap1.P.shape[0]))
    ebar = layers.eps_bar(gains.n)
    young, joint = _ultimate_bounds(
        lyap1.eig_P, lyap2.eig_P, cond.lam_min_Q1, cond.lam_min_Q2, rho, cond.gamma3, ebar
    )
    if not cond.holds:
        # At a given tau1 that fails (or is undecided), the young-46 certificate proves nothing.
        young = replace(young, holds=False, V_inf=math.inf, d_z=math.inf)
    if joint.holds and cond.status_best != "holds":
        # The joint rate is positive iff M > 0, iff some tau1 satisfies (54): the same
        # question, so it cannot be claimed when that one is not decided.
        joint = replace(joint, holds=False, V_inf=math.inf, d_z=math.inf)
    if d_target is None:
        base = young.d_z if young.holds else joint.d_z
        d_t = target_ratio * base
        rule = f"{target_ratio:g} x d_z"
    else:
        if not d_target > 0:
            raise LyapunovError(f"d_target must be > 0, got {d_target}")
        d_t, rule = float(d_target), "given"
    T58 = float(young.T(d_t, r0, "linear")) if young.holds else math.inf
    Tcmp = float(young.T(d_t, r0, "comparison")) if young.holds else math.inf
    Tj = float(joint.T(d_t, r0, "comparison")) if joint.holds else math.inf
    all_notes = list(notes)
    if young.holds and math.isfinite(d_t) and d_t <= young.d_z:
        all_notes.append(
            f"d_target = {d_t:.6g} <= d_z = {young.d_z:.6g}: no finite T_z is guaranteed"
        )
    return LyapunovResult(
        method=method,
        gains=gains,
        lyap1=lyap1,
        lyap2=lyap2,
        coupling=coupling,
        rho_k=rho,
        condition=cond,
        eps_bar=ebar,
        young=young,
        joint=joint,
        r0=float(r0),
        d_target=d_t,
        d_target_rule=rule,
        T_z=T58,
        T_z_comparison=Tcmp,
        T_z_joint=Tj,
        curve=_curve(young, joint, float(r0), curve_points),
        solver=solver,
        recheck=rc,
        budget=budget,
        objective=objective,
        notes=tuple(all_notes),
    )


def analyse(
    gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    *,
    Q1: ArrayLike | None = None,
    Q2: ArrayLike | None = None,
    P1: ArrayLike | None = None,
    P2: ArrayLike | None = None,
    tau1: float | None = None,
    r0: float = 0.0,
    d_target: float | None = None,
    target_ratio: float = 1.5,
    curve_points: int = 64,
) -> LyapunovResult:
    """The guarantee of (54)-(59) for the controller as specified.

    Parameters
    ----------
    gains
        L11, L21, L12, L22.
    coupling
        How rho_k follows from P1.
    layers
        eps1, eps2, lambda_E2.
    Q1, Q2, P1, P2
        Exactly one of Q_i, P_i per subsystem; the other is computed from (25)/(37).
    tau1
        The spec's tau1 of (46); None chooses the optimal one.
    r0
        Initial radius ||z(0)|| <= r0 for T_z.
    d_target
        Target radius for T_z; None takes ``target_ratio * d_z``.
    target_ratio
        See ``d_target``.
    curve_points
        Points of the T(d) curve.

    Returns
    -------
    LyapunovResult
        Condition (54), the ultimate bounds (young-46 and joint), reaching times and the T(d)
        curve, with the numpy re-check ('as-specified').

    Raises
    ------
    LyapunovError
        A_i not Hurwitz, Q_i not positive definite, P_i not a Lyapunov matrix, or inputs
        missing/duplicated.
    """
    A1, A2 = gains.A1(), gains.A2()
    sols = []
    for tag, A, Q, P in (("1", A1, Q1, P1), ("2", A2, Q2, P2)):
        if (Q is None) == (P is None):
            raise LyapunovError(f"subsystem {tag}: give exactly one of Q{tag} and P{tag}")
        if Q is not None:
            sols.append(solve_lyapunov(A, Q, tag))
        else:
            assert P is not None
            sols.append(lyapunov_from_p(A, P, tag))
    l1, l2 = sols
    rc = recheck(
        A1, A2, l1.P, l2.P, coupling, tau1=tau1, Q1=l1.Q, Q2=l2.Q,
        require_condition=False, residual_tol=RESIDUAL_TOL,
    )
    methods = {s.method for s in sols}
    solver = SolverInfo(
        name=" + ".join(sorted(methods)),
        status="optimal" if rc.passed else "inaccurate",
        raw_status="solved" if rc.passed else "re-check failed",
        verified=rc.passed,
        residual=rc.max_residual,
    )
    return _assemble(
        "as-specified", gains, l1, l2, coupling, layers, solver, rc,
        tau1=tau1, r0=r0, d_target=d_target, target_ratio=target_ratio,
        curve_points=curve_points,
    )
