"""The certificate's ``simulation`` section, the check 'simulation-uub' and figure data.

Only assembles what :func:`~fjm_verify.simulate.search.search` and
:func:`~fjm_verify.simulate.compare.compare_with_baseline` computed; the layout follows
docs/certificate.md ("simulation" and "figures").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .compare import Comparison
from .search import SearchResult


def simulation_section(result: SearchResult, comparison: Comparison | None = None
                       ) -> dict[str, Any]:
    """``simulation``: scenarios, integrator, methods, worst, baseline, monitors, ...

    Parameters
    ----------
    result
        The worst-case search.
    comparison
        The comparison with the baseline; None when it was not run.

    Returns
    -------
    dict
        The certificate's ``simulation`` part (``baseline`` None without a comparison).
    """
    d = result.as_dict()
    w = result.worst
    worst = {"sigma": dict(w.sigma), "x0": dict(w.x0),
             "max_z_after_T_z": d["worst"]["max_z_after_T_z"],
             "ratio_to_d_z": d["worst"]["ratio_to_d_z"], "t_entry": d["worst"]["t_entry"]}
    worst |= {k: v for k, v in d["worst"].items() if k not in worst}
    out: dict[str, Any] = {
        "scenarios": d["scenarios"],
        "horizon": d["horizon"],
        "integrated": d["integrated"],
        "steps": d["steps"],
        "integrator": d["integrator"],
        "methods": d["methods"],
        "worst": worst,
        "worst_peak": d["worst_peak"],
        "baseline": None if comparison is None else comparison.as_dict(),
        "monitors": d["monitors"],
    }
    for k in ("guarantee", "t_ref", "t_ref_rule", "observed_ultimate_bound",
              "conservatism_ratio", "t_entry_max", "T_z", "d_z", "statuses", "uub", "seed",
              "budget", "wall_s", "peak_torque"):
        out[k] = d[k]
    return out


def uub_check(result: SearchResult) -> dict[str, Any]:
    """The check 'simulation-uub' as the fields of ``fjm_verify.results.Check``.

    value: the largest max ||z|| after T_z relative to d̄_z over all scenarios (None when no
    finite d̄_z); limit 1; relation '<='.
    """
    ratio = result.worst.ratio_to_d_z
    return {
        "id": "simulation-uub",
        "title": "simulated trajectories stay in the guaranteed ball after T_z, monitors hold",
        "equation": "(55)-(59)",
        "holds": bool(result.uub_holds),
        "value": float(ratio) if isinstance(ratio, float) and math.isfinite(ratio) else None,
        "limit": 1.0,
        "relation": "<=",
        "method": "simulated",
        "message": result.uub_reason,
    }


def torque_check(result: SearchResult, u_max: np.ndarray) -> dict[str, Any]:
    """The check 'torque-limit' as the fields of ``fjm_verify.results.Check``: the peak
    |u_i| seen in the search against the spec's u_max per joint.

    value: the largest peak/u_max over the joints (None when no scenario completed);
    limit 1; relation '<='. The peak is sampled (scenarios, output times): the check can
    refute a design, and holds only on the simulated evidence.

    Parameters
    ----------
    result
        The worst-case search (its peak torque per joint).
    u_max
        The limit per joint (inf where the spec states none).

    Returns
    -------
    dict
        The check's fields.
    """
    peak = np.asarray(result.peak_torque, dtype=float)
    limited = np.isfinite(u_max)
    ratios = np.where(limited, peak / np.where(limited, u_max, 1.0), 0.0)
    title = "simulated peak motor torque within u_max"
    base = {"id": "torque-limit", "title": title, "equation": "u_max", "limit": 1.0,
            "relation": "<=", "method": "simulated"}
    if peak.size == 0 or not np.isfinite(peak[limited]).all():
        return {**base, "holds": False, "value": None,
                "message": "no peak torque is known for every limited joint: scenarios did "
                           "not complete the horizon (see simulation-uub)"}
    j = int(np.argmax(ratios))
    worst = float(ratios[j])
    scen = result.peak_torque_scenario[j]
    detail = ", ".join(f"joint {i + 1}: {peak[i]:.4g} / {u_max[i]:.4g}"
                       for i in range(peak.size) if limited[i])
    sampled = (f"over {result.scenarios} simulated scenarios at the output times (a sampled "
               "lower estimate of the peak)")
    if worst <= 1.0:
        return {**base, "holds": True, "value": worst,
                "message": f"peak |u| / u_max = {worst:.4g} <= 1 ({detail}) {sampled}"}
    return {**base, "holds": False, "value": worst,
            "message": f"joint {j + 1} needs |u| = {peak[j]:.4g} > u_max = {u_max[j]:.4g} "
                       f"(scenario {scen}; {detail}) {sampled}: the motors cannot apply this "
                       "controller; lower the gains or widen the boundary layers "
                       "('fjm-verify design' searches within u_max)"}


def figures(result: SearchResult, comparison: Comparison | None = None) -> dict[str, Any]:
    """``figures.worst_z``, ``figures.V``, ``figures.violation`` and (with a comparison)
    ``figures.comparison``.

    Parameters
    ----------
    result
        The worst-case search.
    comparison
        The comparison with the baseline; None: no ``comparison`` figure.

    Returns
    -------
    dict
        The figure data by name.
    """
    g = result.guarantee
    t = [float(v) for v in result.series_t]

    def series(a: np.ndarray) -> list[float | None]:
        return [float(v) if math.isfinite(v) else None for v in a]

    out: dict[str, Any] = {
        "worst_z": {"t": t, "cases": [{"label": c["label"], "z_norm": series(c["z_norm"])}
                                      for c in result.cases],
                    "d_z": g.d_z, "R_z": g.R_z, "T_z": g.T_z},
        "V": {"t": t, "cases": [{"label": c["label"], "V": series(c["V"])}
                                for c in result.cases],
              "V_inf": float(g.eps_bar * g.gamma2 / g.gamma3)
              if g.gamma3 > 0 and math.isfinite(g.gamma2) else None},
        "violation": {
            "values": [None if v >= 1e6 else float(v) for v in result.scores],
            "methods": list(result.scenario_methods),
            "limit": 1.0 if math.isfinite(g.d_z) else None,
            "label": ("max_{t >= T_z} ||z(t)|| / d_z" if math.isfinite(g.d_z) else
                      "max ||z(t)|| over the last quarter of the horizon"),
        },
    }
    if comparison is not None:
        out["comparison"] = comparison.figure()
    return out
