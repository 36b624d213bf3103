"""Benchmark of the Lyapunov synthesis (fjm_verify.lyapunov) on the seed and 6-DOF specs.

Prints figures; it is not a timed test. The constants (alpha, beta, k_max, lambda_E2) are
computed from each spec by the bounds stage (sampled, --samples points); the design as
specified uses the spec's gains and Q1 = Q2 = I.

Run: ``python benchmarks/bench_synthesis.py [--repeat 3] [--no-gain-search] [SPEC ...]``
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
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify import build_model, load_spec  # noqa: E402
from fjm_verify.assumption_constants import compute_constants  # noqa: E402
from fjm_verify.errors import FjmError  # noqa: E402
from fjm_verify.lyapunov import (  # noqa: E402
    BoundaryLayers,
    CouplingBound,
    GainBudget,
    Gains,
    analyse,
    search_gains,
    synthesise,
)

DEFAULT_SPECS = ("specs/seed_2link.yaml", "specs/puma560.yaml")


def case_from_spec(path: str, samples: int) -> dict[str, Any]:
    """Gains, coupling and boundary layers of a spec, constants sampled with ``samples``."""
    spec = load_spec(ROOT / path)
    model = build_model(spec)
    c = compute_constants(spec, model, samples=samples, starts=2, seed=spec.doc.verification.seed)
    ctl = spec.doc.controller
    return {
        "name": f"{spec.name} (n={spec.n})",
        "gains": Gains(ctl.L11, ctl.L21, ctl.L12, ctl.L22),
        "coupling": CouplingBound("tight", k_max=c.k_max.value, alpha=c.alpha.value,
                                  beta=c.beta.value, method=f"sampled, {samples} points"),
        "layers": BoundaryLayers(eps1=ctl.eps1, eps2=ctl.eps2, lambda_E2=c.lambda_E2.value),
        "r0": 1.0,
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
    ap.add_argument("--samples", type=int, default=5000, help="samples of the constants")
    ap.add_argument("specs", nargs="*", default=list(DEFAULT_SPECS))
    args = ap.parse_args()
    print(f"{'case':18} {'what':34} {'first[s]':>9} {'median[s]':>9} {'solves':>6} "
          f"{'d_z young':>10} {'d_z joint':>10} {'ok':>3}")
    for path in args.specs:
        c = case_from_spec(path, args.samples)
        name = c["name"]
        n = c["gains"].n
        spec = analyse(c["gains"], c["coupling"], c["layers"], Q1=np.eye(2 * n),
                       Q2=np.eye(2 * n), r0=c["r0"])
        print(f"{name:18} {'as specified (Q = I)':34} {'':>9} {'':>9} {'':>6} "
              f"{spec.d_z:10.4g} {spec.joint.d_z:10.4g} {'yes' if spec.passed else 'no':>3}")
        budget = GainBudget.from_design(spec.P1, spec.P2)
        for objective in ("young-46", "joint"):
            for structure in ("per-joint", "dense"):
                what = f"synthesis {objective}, {structure}"
                try:
                    res, first, med = timed(
                        lambda objective=objective, structure=structure, c=c, budget=budget:
                        synthesise(c["gains"], c["coupling"], c["layers"], budget,
                                   objective=objective, structure=structure, r0=c["r0"]),
                        args.repeat,
                    )
                except FjmError as exc:
                    print(f"{name:18} {what:34} failed: {str(exc)[:90]}")
                    continue
                print(f"{name:18} {what:34} {first:9.3f} {med:9.3f} {res.solver.solves:6d} "
                      f"{res.d_z:10.4g} {res.joint.d_z:10.4g} "
                      f"{'yes' if res.passed else 'no':>3}")
        if not args.no_gain_search:
            try:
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
            except FjmError as exc:
                print(f"{name:18} {'gain search':34} failed: {str(exc)[:90]}")


if __name__ == "__main__":
    main()
