"""Benchmark of the Lyapunov synthesis (fjm_verify.lyapunov), n = 2 and n = 6.

Prints figures; it is not a timed test. The constants are made up but plausible (the lead
will wire the script to the seed and 6-DOF specs once the bounds stage computes them):
gains with critically damped closed loops, Q1 = Q2 = I, and a tight coupling constant beta
for which the design as specified satisfies (54) with a modest margin.

Run: ``cd /work/main && python benchmarks/bench_synthesis.py [--repeat 3] [--no-gain-search]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# Runnable from a checkout without installing the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fjm_verify.lyapunov import (  # noqa: E402
    BoundaryLayers,
    CouplingBound,
    GainBudget,
    Gains,
    analyse,
    search_gains,
    synthesise,
)

CASES: dict[str, dict[str, Any]] = {
    "n=2 (seed-like)": {
        "gains": Gains((1.0, 1.0), (2.0, 2.0), (1.0, 1.0), (2.0, 2.0)),
        "coupling": CouplingBound("tight", beta=0.5, method="made up"),
        "layers": BoundaryLayers(eps1=150.0, eps2=150.0, lambda_E2=1.0),
        "r0": 2.0,
    },
    "n=6 (made up)": {
        "gains": Gains(
            (4.0, 4.0, 4.0, 9.0, 9.0, 9.0),
            (4.0, 4.0, 4.0, 6.0, 6.0, 6.0),
            (25.0,) * 6,
            (10.0,) * 6,
        ),
        "coupling": CouplingBound("tight", beta=2.0, method="made up"),
        "layers": BoundaryLayers(eps1=0.5, eps2=2.0, lambda_E2=-0.2),
        "r0": 1.0,
    },
}


def timed(fn: Callable[[], Any], repeat: int) -> tuple[Any, float, float]:
    """Result of the last call, time of the first call, median of the others."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    rest = times[1:] or times
    return out, times[0], statistics.median(rest)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-gain-search", action="store_true")
    args = ap.parse_args()
    print(f"{'case':18} {'what':34} {'first[s]':>9} {'median[s]':>9} {'solves':>6} "
          f"{'d_z young':>10} {'d_z joint':>10} {'ok':>3}")
    for name, c in CASES.items():
        n = c["gains"].n
        spec = analyse(c["gains"], c["coupling"], c["layers"], Q1=np.eye(2 * n),
                       Q2=np.eye(2 * n), r0=c["r0"])
        print(f"{name:18} {'as specified (Q = I)':34} {'':>9} {'':>9} {'':>6} "
              f"{spec.d_z:10.4g} {spec.joint.d_z:10.4g} {'yes' if spec.passed else 'no':>3}")
        budget = GainBudget.from_design(spec.P1, spec.P2)
        for objective in ("young-46", "joint"):
            for structure in ("per-joint", "dense"):
                res, first, med = timed(
                    lambda objective=objective, structure=structure, c=c, budget=budget:
                    synthesise(c["gains"], c["coupling"], c["layers"], budget,
                               objective=objective, structure=structure, r0=c["r0"]),
                    args.repeat,
                )
                what = f"synthesis {objective}, {structure}"
                print(f"{name:18} {what:34} {first:9.3f} {med:9.3f} {res.solver.solves:6d} "
                      f"{res.d_z:10.4g} {res.joint.d_z:10.4g} "
                      f"{'yes' if res.passed else 'no':>3}")
        if not args.no_gain_search:
            gs, first, _ = timed(
                lambda c=c, budget=budget: search_gains(
                    c["gains"], c["coupling"], c["layers"], budget, max_evals=150,
                    starts=3, seed=0, time_limit=120.0, r0=c["r0"],
                ),
                1,
            )
            d = gs.design
            print(f"{name:18} {'gain search young-46 (150 evals)':34} {first:9.3f} {'':>9} "
                  f"{gs.evaluations:6d} {d.d_z:10.4g} {d.joint.d_z:10.4g} "
                  f"{'yes' if d.passed else 'no':>3}")
            g = gs.gains
            print(f"{'':18}   improvement x{gs.improvement:.4f} over the spec's gains "
                  f"(synthesised, same budget); L11={g.L11[0]:.4g} L21={g.L21[0]:.4g} "
                  f"L12={g.L12[0]:.4g} L22={g.L22[0]:.4g}; stopped by {gs.stopped_by}")


if __name__ == "__main__":
    main()
