"""Benchmark of the proof of the assumption constants (fjm_verify/brackets.py).

For n = 1 (specs/single_link_ct.yaml), 2 (specs/seed_2link.yaml), 6 (specs/puma560.yaml) and
7 (the made-up arm of bench_model.py), prints per constant (alpha, beta = max ||D^-1 K||,
rho_E1): the sampled estimate, the proven bracket, the boxes evaluated, the wall time and the
relative gap reached. The peer is the sampled estimate itself (what the tool had before):
its time is printed on the same line. Figures only; nothing is asserted.

Run: ``python benchmarks/bench_bounds.py [--boxes N] [--gap G] [--samples S]``
(default: each spec's own budget, 20000 boxes up to 3 links and 200 beyond).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_model import _arm7_yaml  # noqa: E402

from fjm_verify import brackets as br  # noqa: E402
from fjm_verify import build_model, load_spec  # noqa: E402
from fjm_verify.assumption_constants import _d_k_names, compute_constants  # noqa: E402
from fjm_verify.spec import RobotSpec, load_spec_text  # noqa: E402


def _specs() -> list[tuple[str, RobotSpec]]:
    return [
        ("n=1 single_link_ct", load_spec(ROOT / "specs" / "single_link_ct.yaml")),
        ("n=2 seed_2link", load_spec(ROOT / "specs" / "seed_2link.yaml")),
        ("n=6 puma560", load_spec(ROOT / "specs" / "puma560.yaml")),
        ("n=7 made-up arm", load_spec_text(_arm7_yaml(), "arm7.yaml")),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--boxes", type=int, default=None, help="boxes per constant")
    ap.add_argument("--gap", type=float, default=0.01, help="target relative gap")
    ap.add_argument("--samples", type=int, default=20000, help="samples per estimate")
    args = ap.parse_args()
    print(f"fjm-verify proof of the constants; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"target gap {args.gap:g}; samples per estimate {args.samples}")
    for label, spec in _specs():
        model = build_model(spec)
        boxes = args.boxes if args.boxes is not None else \
            spec.doc.verification.brackets.budget(spec.n)
        t0 = time.perf_counter()
        c = compute_constants(spec, model, samples=args.samples, starts=4, seed=0, boxes=0)
        t_est = time.perf_counter() - t0
        names = _d_k_names(spec)
        print(f"\n{label}: {len(names)} uncertain parameters in D or K; box budget {boxes}; "
              f"sampled estimates of all three in {t_est:.2f} s")
        print(f"  {'constant':<8} {'estimate':>12} {'proven bracket':>30} {'boxes':>7} "
              f"{'seconds':>8} {'gap':>9}")
        for name, est in (("alpha", c.alpha.value), ("beta", c.beta.value),
                          ("rho_E1", c.rho_E1.value)):
            t0 = time.perf_counter()
            if name == "alpha":
                b = br.prove_alpha(spec, model, names, est, None, gap=args.gap,
                                   max_boxes=boxes)
            else:
                b = br.prove_max(name, spec, model, names, est, gap=args.gap, max_boxes=boxes)
            dt = time.perf_counter() - t0
            bracket = f"[{b.lower:.6g}, {b.upper:.6g}]"
            print(f"  {name:<8} {est:>12.6g} {bracket:>30} {b.boxes:>7} {dt:>8.2f} "
                  f"{b.gap:>9.3g}" + (f"  ({b.note})" if b.note else ""))


if __name__ == "__main__":
    main()
