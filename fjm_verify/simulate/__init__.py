"""Simulate stage: closed loop, batched stiff integration, worst-case search, monitors and the
seed paper's comparison with feedback linearisation.

Public API:

* :func:`simulate` -- batched closed-loop simulation of :class:`Scenarios`, returning
  :class:`Trajectories` (t, q, q̇, θ, θ̇, u, z, V and a status per scenario);
* :class:`ClosedLoop` -- the closed-loop right-hand side, ``rhs(t, x, idx)`` or
  ``rhs_params(t, x, params)``;
* :func:`search` -- the worst-case search over σ(t) and initial states (:class:`SearchResult`);
* :func:`monitor` -- the monitors along trajectories (:class:`MonitorReport`);
* :func:`compare_with_baseline` -- robust control against feedback linearisation (§V).

See docs/simulation.md.
"""

from __future__ import annotations

from .closedloop import ClosedLoop, error_coordinates, lyapunov_value
from .compare import (
    Comparison,
    ControllerPerformance,
    Rho2Choice,
    compare_with_baseline,
    trajectory_rho2,
)
from .core import (
    InitialBox,
    IntegratorInfo,
    Scenarios,
    Trajectories,
    combine,
    initial_box,
    output_times,
    settle_metrics,
    simulate,
)
from .integrator import IntegrationResult, IntegratorOptions, integrate
from .monitors import (
    Finding,
    Guarantee,
    MonitorReport,
    MonitorResult,
    lyapunov_derivative,
    monitor,
)
from .search import (
    UNRESOLVED_STATUSES,
    SearchBudget,
    SearchResult,
    WorstCase,
    measure,
    search,
)
from .section import figures, simulation_section, uub_check
from .signals import ParamBox, SignalBank, param_box

__all__ = [
    "ClosedLoop", "Comparison", "ControllerPerformance", "Finding", "Guarantee",
    "InitialBox", "IntegrationResult", "IntegratorInfo", "IntegratorOptions", "MonitorReport",
    "MonitorResult", "ParamBox", "Scenarios", "SearchBudget", "SearchResult", "SignalBank",
    "Trajectories", "WorstCase", "combine", "compare_with_baseline", "error_coordinates",
    "initial_box", "integrate", "lyapunov_value", "measure", "monitor", "output_times",
    "param_box", "search", "settle_metrics", "simulate", "simulation_section", "uub_check",
    "figures", "lyapunov_derivative", "Rho2Choice", "trajectory_rho2", "UNRESOLVED_STATUSES",
]

