"""Benchmark of the model stage: build time and evaluation time of D, C, G.

Prints, for n = 2 (specs/seed_2link.yaml), n = 6 (specs/puma560.yaml) and n = 7 (a made-up
spatial arm defined below), the time to build the model and to evaluate D, C and G for 10^5
configurations, with nominal parameters and with every uncertain parameter sampled per
configuration. D and C q̇ + G run in the compiled kernel where numba is there (then their
numpy reference is timed too); C and G alone are numpy. Figures only; nothing is asserted.

Run: ``python benchmarks/bench_model.py [--samples N] [--repeat R]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify import build_model, load_spec  # noqa: E402
from fjm_verify.model import CHUNK, RobotModel  # noqa: E402
from fjm_verify.spec import RobotSpec, load_spec_text  # noqa: E402

# A made-up 7-DOF spatial arm (standard DH, anthropomorphic layout with alternating twists,
# dimensions of the order of a 1 m collaborative arm). The numbers are illustrative only.
_ARM7_LINKS = [
    # a, alpha, d, mass, com, (Ixx, Iyy, Izz)
    (0.0, +1.5707963267948966, 0.34, 4.0, (0.0, -0.03, 0.12), (0.10, 0.09, 0.02)),
    (0.0, -1.5707963267948966, 0.00, 4.0, (0.0, 0.04, 0.05), (0.05, 0.02, 0.05)),
    (0.0, +1.5707963267948966, 0.40, 3.0, (0.0, -0.02, 0.13), (0.08, 0.075, 0.01)),
    (0.0, -1.5707963267948966, 0.00, 2.7, (0.0, 0.03, 0.04), (0.03, 0.01, 0.03)),
    (0.0, +1.5707963267948966, 0.40, 1.7, (0.0, -0.02, 0.10), (0.02, 0.018, 0.005)),
    (0.0, -1.5707963267948966, 0.00, 1.8, (0.0, 0.01, 0.01), (0.005, 0.0036, 0.0047)),
    (0.0, 0.0, 0.126, {"nominal": 0.3, "min": 0.3, "max": 1.3}, (0.0, 0.0, 0.03),
     (0.001, 0.001, 0.001)),
]


def _arm7_yaml() -> str:
    lines = [
        "format: fjm-verify/spec/1",
        "name: arm7_benchmark",
        "robot:",
        "  name: made-up 7-DOF arm",
        "  convention: dh",
        "  gravity: [0.0, 0.0, -9.81]",
        "  links:",
    ]
    for a, alpha, d, mass, com, inertia in _ARM7_LINKS:
        mass_text = (f"{{nominal: {mass['nominal']}, min: {mass['min']}, max: {mass['max']}}}"
                     if isinstance(mass, dict) else f"{mass}")
        lines += [
            "    - joint:",
            "        type: revolute",
            f"        dh: {{a: {a}, alpha: {alpha}, d: {d}}}",
            "        stiffness: {nominal: 2000.0, min: 1800.0, max: 2200.0}",
            "        rotor_inertia: 0.2",
            f"      mass: {mass_text}",
            f"      com: [{com[0]}, {com[1]}, {com[2]}]",
            f"      inertia: {{xx: {inertia[0]}, yy: {inertia[1]}, zz: {inertia[2]}}}",
        ]
    ones, zeros = [1.0] * 7, [0.0] * 7
    lines += [
        "controller:",
        f"  L11: {ones}", f"  L21: {ones}", f"  L12: {ones}", f"  L22: {ones}",
        "  eps1: 1.0", "  eps2: 1.0", "  Q1: identity", "  Q2: identity",
        f"  setpoint: {zeros}",
        "  region: {operating: {z_radius: 1.0}}",
    ]
    return "\n".join(lines) + "\n"


def _best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _sampled_params(spec: RobotSpec, rng: np.random.Generator, size: int
                    ) -> dict[str, np.ndarray]:
    return {p.name: rng.uniform(p.param.min, p.param.max, size) for p in spec.uncertain}


def _bench(label: str, load: Callable[[], RobotSpec], samples: int, repeat: int) -> None:
    t0 = time.perf_counter()
    spec = load()
    t1 = time.perf_counter()
    model: RobotModel = build_model(spec)
    t2 = time.perf_counter()
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (samples, model.n))
    dq = rng.uniform(-2.0, 2.0, (samples, model.n))
    print(f"\n{label}: n = {model.n}, {len(spec.uncertain)} uncertain parameters")
    print(f"  load spec      {1e3 * (t1 - t0):8.1f} ms")
    print(f"  build model    {1e3 * (t2 - t1):8.1f} ms")
    for case, params in (("nominal", None),
                         ("sampled sigma", _sampled_params(spec, rng, samples))):
        td = _best(lambda p=params: model.inertia(q, p), repeat)
        tc = _best(lambda p=params: model.coriolis(q, dq, p), repeat)
        tg = _best(lambda p=params: model.gravity(q, p), repeat)
        tb = _best(lambda p=params: model.bias(q, dq, p), repeat)
        print(f"  {case:14s} D {td:6.3f} s   C {tc:6.3f} s   G {tg:6.3f} s   "
              f"D+C+G {td + tc + tg:6.3f} s   (bias C q'+G {tb:6.3f} s)")
        if model.compiled:      # D and C q' + G ran compiled: the numpy reference beside
            ref = dataclasses.replace(model, compiled=False)
            rd = _best(lambda p=params, m=ref: m.inertia(q, p), repeat)
            rb = _best(lambda p=params, m=ref: m.bias(q, dq, p), repeat)
            print(f"  {'':14s} numpy reference: D {rd:6.3f} s, bias {rb:6.3f} s "
                  "(C and G above are numpy in both)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3, help="best of R runs")
    args = parser.parse_args()
    print(f"fjm-verify model benchmark: {args.samples} configurations, best of {args.repeat}, "
          f"chunk {CHUNK}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{os.cpu_count()} CPU(s), {platform.machine()}")
    _bench("seed_2link", lambda: load_spec(ROOT / "specs" / "seed_2link.yaml"),
           args.samples, args.repeat)
    _bench("puma560", lambda: load_spec(ROOT / "specs" / "puma560.yaml"),
           args.samples, args.repeat)
    _bench("arm7 (made-up 7-DOF)", lambda: load_spec_text(_arm7_yaml(), "<arm7>"),
           args.samples, args.repeat)


if __name__ == "__main__":
    main()
