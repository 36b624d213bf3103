"""Where a spec's rho2 must be large: ||w2|| (the uncertainty rho2 dominates, h2 with ü1 and
dσ/dt) sampled on balls ||z|| <= r of growing radius, and the terms of h2 at the worst state
of each ball (the link acceleration q̈, its jerk q⃛, u̇1, ü1, and μ1/ε1: where u1's boundary
layer is, |μ1/ε1| <= 1 inside).

docs/design.md uses it to say why the seed robot's designs are too stiff to simulate. Figures
only; nothing is asserted.

Run: ``python benchmarks/probe_rho2.py SPEC [--samples N] [--radii R ...]``
(default: 20000 samples per ball, radii from 1 % of the operating radius to all of it), or
``python benchmarks/probe_rho2.py --design DIR/design_search.json --candidate K``: candidate
K of a ``fjm-verify design`` run (its robot with the searched nominal model, gains, layers
and operating radius, rho1 and rho2 'auto').
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify import bounding_functions as bf  # noqa: E402
from fjm_verify import build_model, load_spec  # noqa: E402
from fjm_verify.assumption_constants import compute_constants  # noqa: E402
from fjm_verify.control import state_from_z  # noqa: E402
from fjm_verify.design.run import _apply_nominal, read_partial  # noqa: E402
from fjm_verify.design.space import Candidate, controller_data  # noqa: E402
from fjm_verify.pipeline import analyse_controller  # noqa: E402
from fjm_verify.profile import RunProfile  # noqa: E402


def candidate_spec(search: Path, index: int) -> Path:
    """A spec file of candidate ``index`` of a design search (a temporary file)."""
    d = json.loads(search.read_text(encoding="utf-8"))
    data, _, _ = read_partial(d["source"])
    _apply_nominal(data, d["nominal"])
    row = next(c for c in d["candidates"] if c["index"] == index)
    c = Candidate(index, row["z_radius"], row["eps1"], row["eps2"], row["q2_scale"])
    ctl = data.get("controller") or {}
    keep = {k: ctl[k] for k in ("setpoint", "region", "link_acceleration") if k in ctl}
    data["controller"] = keep
    full = controller_data(data, len(data["robot"]["links"]), d["structure"], d["gains"], c)
    out = Path(tempfile.mkdtemp()) / "candidate.yaml"
    out.write_text(yaml.safe_dump(full, sort_keys=False), encoding="utf-8")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    ap.add_argument("spec", nargs="?")
    ap.add_argument("--design", help="a design_search.json of fjm-verify design")
    ap.add_argument("--candidate", type=int, default=0, help="its candidate's index")
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--radii", type=float, nargs="*", default=None)
    args = ap.parse_args()
    if args.design:
        spec = load_spec(candidate_spec(Path(args.design), args.candidate))
        args.spec = f"{args.design} candidate {args.candidate}"
    else:
        spec = load_spec(args.spec)
    model = build_model(spec)
    p = RunProfile.of(spec, quick=True, seed=None, scenarios=None)
    constants = compute_constants(spec, model, samples=p.constants_samples,
                                  starts=p.optimizer_starts, seed=p.seed, boxes=0)
    an = analyse_controller(spec, model, constants, p, lambda msg: None)
    ctrl, n = an.ctrl, spec.n
    sp = bf._space(spec, 4 * n, with_rates=True)
    radii = args.radii or [sp.radius * f for f in (0.01, 0.03, 0.1, 0.3, 1.0)]
    print(f"{args.spec}: structure {ctrl.structure}, eps1 = {ctrl.eps1:g}, "
          f"eps2 = {ctrl.eps2:g}, operating radius {sp.radius:g}; rho1 = "
          f"{an.bound1.rho['text']}, rho2 = {an.bound2.rho['text']} (fitted at --quick's "
          "counts when 'auto')")
    print(f"{'r':>8} {'max ||w2||':>11} {'median':>9} {'99 %':>9}   worst state: "
          "q̈, q⃛, u̇1, ü1, mu1/eps1 (per joint)")
    rng = np.random.default_rng(0)
    for r in radii:
        x = bf._draw(rng, sp, args.samples)
        z = x[:, : sp.dim_z]
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        z *= r * rng.random((len(z), 1)) ** (1.0 / sp.dim_z)    # uniform in the ball
        x[:, : sp.dim_z] = z
        zz, params, rates = bf._unpack(sp, x)
        w = bf.w2_norm(ctrl, zz, params, rates)
        k = int(np.nanargmax(w))
        one = {a: b[k:k + 1] for a, b in params.items()}
        s = state_from_z(ctrl, zz[k:k + 1, : 2 * n], zz[k:k + 1, 2 * n:], one,
                         {a: b[k:k + 1] for a, b in rates.items()})
        mu = ctrl.alpha1(s.q, s.dq) * ctrl.rho1(ctrl.z1(s.q, s.dq))[:, None]

        def g(v: np.ndarray) -> str:
            return "(" + ", ".join(f"{t:.3g}" for t in v[0]) + ")"

        print(f"{r:8.3g} {w[k]:11.3g} {np.nanmedian(w):9.3g} {np.nanpercentile(w, 99):9.3g}"
              f"   {g(s.ddq)}, {g(s.dddq)}, {g(s.u1_dot)}, {g(s.u1_ddot)}, "
              f"{g(mu / ctrl.eps1)}")


if __name__ == "__main__":
    main()
