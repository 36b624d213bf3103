"""Benchmark of the closed loop's accuracy floor: how many right-hand-side evaluations an
explicit high-order integrator needs as its tolerance tightens.

A right-hand side with rounding noise (u̇1 as a central difference of u1, as before the exact
rate) makes the local error estimate of any integrator stall at the noise level, and the
step count explodes below it; an exact u̇1 lets the count grow like tol^(-1/8) for DOP853.
Runs one scenario of specs/seed_2link.yaml (the spec's gains, P1 and P2 from the Lyapunov
equations with Q = I, the seed's rho1 (65)-(67), a constant rho2 = 60, smooth random sigma(t))
for 1 s with ``scipy.integrate.solve_ivp(method="DOP853")`` at rtol = atol = 1e-9, 1e-11 and
1e-12 over the one-row right-hand side (``ClosedLoop.rhs``), compiled and numpy, and prints
the evaluation counts and the wall times.

Figures only; nothing is asserted. Run: ``python benchmarks/bench_floor.py [--horizon T]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify import build_model, load_spec  # noqa: E402
from fjm_verify.control import RhoFunction, build_controller, rho_from_spec  # noqa: E402
from fjm_verify.simulate import ClosedLoop, initial_box, param_box  # noqa: E402
from fjm_verify.simulate import signals as sg  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--horizon", type=float, default=1.0)
    args = parser.parse_args()
    spec = load_spec(ROOT / "specs" / "seed_2link.yaml")
    model = build_model(spec)
    n = spec.n
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.eye(n), -1.5 * np.eye(n)]])
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -np.eye(2 * n))
    ctrl = build_controller(spec, model, p, 2 * p, rho_from_spec(spec, 1),
                            RhoFunction("norm2-polynomial", 2, (60.0,), n))
    rng = np.random.default_rng(0)
    ini = initial_box(spec, model)
    x0 = ini.state(ini.random(1, rng))[0]
    bank = sg.smooth(param_box(spec), 1, rng)
    idx = np.array([0])
    print(f"one seed scenario, {args.horizon:g} s, DOP853, rtol = atol")
    for compiled in (True, False):
        loop = dataclasses.replace(ClosedLoop(model, (ctrl,), bank, "measured"),
                                   compiled=compiled)

        def f(t: float, x: np.ndarray, loop: ClosedLoop = loop) -> np.ndarray:
            return loop.rhs(np.array([t]), x[None, :], idx)[0]

        f(0.0, x0)                       # the kernels' first call (cache load)
        for tol in (1e-9, 1e-11, 1e-12):
            t0 = time.perf_counter()
            sol = solve_ivp(f, (0.0, args.horizon), x0, method="DOP853", rtol=tol, atol=tol)
            wall = time.perf_counter() - t0
            print(f"  {'compiled' if compiled else 'numpy   '} tol {tol:.0e}: {sol.nfev:7d} "
                  f"evaluations, {wall:6.2f} s, status {sol.status}")


if __name__ == "__main__":
    main()
