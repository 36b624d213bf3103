"""Benchmark of the simulate stage: the batched integrator against per-scenario solve_ivp
loops, with the compiled dynamics kernel and with the numpy reference.

Prints, for specs/seed_2link.yaml (and specs/puma560.yaml unless --skip-puma), in one run:

* (a) one batched ROS34PW2 integration of N scenarios (default 256, the spec's horizon for the
  seed) with the compiled dynamics kernel (fjm_verify.dynamics_kernel; the controller's own
  arithmetic is numpy in every variant), and the same with the numpy model;
* (b) a per-scenario ``scipy.integrate.solve_ivp`` loop, LSODA and Radau, over the SAME
  right-hand side called one row at a time, with the compiled kernel: the fair peer, a user
  who loops solve_ivp over a compiled model;
* (c) the per-scenario LSODA loop over the numpy-model right-hand side (the old baseline);
* the accuracy each reaches against a tight LSODA reference on a few scenarios that every
  loop ran, and the speed-up at matched accuracy both ways: the batched run tightened until
  its error is no larger than each loop (b)'s, and each loop (b) loosened (timed on those
  scenarios) until its error is no smaller than the batched run's at the base tolerance;
* the peak memory of the batched run (tracemalloc peak of a second run, and the process's
  maximum resident set size);
* for the seed, the wall time of the default worst-case search and of the comparison with
  feedback linearisation (what ``fjm-verify specs/seed_2link.yaml`` spends in this stage).

The design simulated is the spec's gains with P1, P2 from the Lyapunov equations (Q = I),
the seed's rho1 (65)-(67) and the spec's constant rho2 = 60 (--rho2 R to try another
constant). The PUMA 560 spec has rho 'auto'; it is run with constant rho1 = 1, rho2 = 10
(illustrative) and a short horizon (--puma-horizon): its robust-only design with eps = 1
chatters (boundary layers ~1e-8 rad thick in link-error units), so every scenario needs ~1e4
steps per 0.1 s with any integrator. Loops run over --loop (--radau-loop, --puma-loop)
scenarios spread over the N and are extrapolated to N; the output says so.

Figures only; nothing is asserted. Run: ``python benchmarks/bench_simulate.py [--scenarios N]
[--loop K] [--radau-loop K] [--rho2 R] [--skip-puma] [--puma-horizon T] [--puma-loop K]
[--skip-search]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import sys
import time
import tracemalloc
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import scipy
import scipy.linalg
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fjm_verify import load_spec  # noqa: E402
from fjm_verify.control import RhoFunction, build_controller, rho_from_spec  # noqa: E402
from fjm_verify.model import build_model  # noqa: E402
from fjm_verify.simulate import (  # noqa: E402
    ClosedLoop,
    Guarantee,
    IntegratorOptions,
    Scenarios,
    compare_with_baseline,
    initial_box,
    param_box,
    search,
    simulate,
    trajectory_rho2,
)
from fjm_verify.simulate import signals as sg  # noqa: E402
from fjm_verify.spec import RobotSpec  # noqa: E402


def _lyap(lpos: list[float], lvel: list[float]) -> np.ndarray:
    n = len(lpos)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(lpos), -np.diag(lvel)]])
    return scipy.linalg.solve_continuous_lyapunov(a.T, -np.eye(2 * n))


def _design(spec: RobotSpec, model: Any, rho1: float | None, rho2: float | None) -> Any:
    ctl = spec.doc.controller
    r1 = rho_from_spec(spec, 1) if rho1 is None else RhoFunction(
        "norm2-polynomial", 1, (rho1,), spec.n)
    r2 = rho_from_spec(spec, 2) if rho2 is None else RhoFunction(
        "norm2-polynomial", 2, (rho2,), spec.n)
    assert r1 is not None and r2 is not None, "the spec's rho is 'auto': give a constant"
    return build_controller(spec, model, _lyap(ctl.L11, ctl.L21), _lyap(ctl.L12, ctl.L22), r1,
                            r2)


def _scenarios(spec: RobotSpec, count: int, horizon: float, seed: int) -> Scenarios:
    rng = np.random.default_rng(seed)
    box = param_box(spec)
    ini = initial_box(spec)
    half = count // 2
    bank = sg.concat([sg.piecewise(box, half, horizon, rng), sg.smooth(box, count - half, rng)])
    return Scenarios(ini.state(ini.random(count, rng)), bank,
                     ("piecewise",) * half + ("smooth",) * (count - half))


def _loop(loop: ClosedLoop, sc: Scenarios, which: np.ndarray, t_out: np.ndarray, rtol: float,
          atol: float, method: str = "LSODA") -> tuple[float, dict[int, np.ndarray], int]:
    """solve_ivp(method) scenario by scenario; (wall, states by scenario, failures)."""
    out: dict[int, np.ndarray] = {}
    fails = 0
    start = time.perf_counter()
    for i in which:          # the per-scenario loop IS what is being measured
        idx = np.array([i])

        def f(t: float, x: np.ndarray, idx: np.ndarray = idx) -> np.ndarray:
            return loop.rhs(np.array([t]), x[None], idx)[0]

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = solve_ivp(f, (t_out[0], t_out[-1]), sc.x0[i], method=method, rtol=rtol,
                            atol=atol, t_eval=t_out)
        if res.success:
            out[int(i)] = res.y.T
        else:
            fails += 1
    return time.perf_counter() - start, out, fails


def _bench(label: str, spec: RobotSpec, ctrl: Any, model: Any, count: int, horizon: float,
           loop_count: int, radau_count: int, ref_count: int, rtol: float, atol: float,
           outputs: int, ladder: tuple[float, ...] = (1.0, 1.5, 2.0, 3.0, 4.0, 8.0, 16.0, 64.0)
           ) -> None:
    n = spec.n
    print(f"\n{label}: n = {n}, state dimension {4 * n}, {count} scenarios of {horizon:g} s, "
          f"rtol {rtol:g}, atol {atol:g}, {outputs} output points")
    sc = _scenarios(spec, count, horizon, seed=11)
    opts = IntegratorOptions(rtol=rtol, atol=atol)
    slow = dataclasses.replace(model, compiled=False)
    slow_ctrl = dataclasses.replace(ctrl, model=slow)
    simulate(spec, sc.take(np.arange(1)), ctrl, model=model, options=opts, horizon=horizon,
             outputs=outputs)                     # the kernel's first call (cache load)
    t0 = time.perf_counter()
    tr = simulate(spec, sc, ctrl, model=model, options=opts, horizon=horizon, outputs=outputs)
    wall = time.perf_counter() - t0
    info = tr.integrator
    statuses = {s: tr.status.count(s) for s in set(tr.status)}
    print(f"  (a) batched ROS34PW2, compiled kernel {wall:9.2f} s  ({info.iterations} lock-step "
          f"iterations, {info.rhs_rows} rhs rows, median {int(np.median(tr.steps))} steps + "
          f"{int(np.median(tr.rejected))} rejected per scenario; {statuses})")
    t0 = time.perf_counter()
    simulate(spec, sc, slow_ctrl, model=slow, options=opts, horizon=horizon, outputs=outputs)
    wall_np = time.perf_counter() - t0
    print(f"      batched ROS34PW2, numpy model     {wall_np:9.2f} s")
    tracemalloc.start()
    simulate(spec, sc, ctrl, model=model, options=opts, horizon=horizon, outputs=outputs)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"      peak memory {peak / 2**20:.1f} MiB traced (numpy buffers included); process "
          f"max RSS {rss:.0f} MiB")
    info_model = spec.doc.controller.link_acceleration
    loop = ClosedLoop(model, (ctrl,), sc.signals, info_model)
    slow_loop = ClosedLoop(slow, (slow_ctrl,), sc.signals, info_model)
    loops = {}
    # every loop runs scenarios of one evenly spread set (the smaller counts a subset of it),
    # so that the accuracy of each can be measured on the same scenarios
    spread = np.linspace(0, count - 1, min(max(loop_count, radau_count), count)).round()
    for key, lp, method, want in [("(b) LSODA loop, compiled kernel", loop, "LSODA", loop_count),
                                  ("(b) Radau loop, compiled kernel", loop, "Radau", radau_count),
                                  ("(c) LSODA loop, numpy model", slow_loop, "LSODA", loop_count)]:
        k = min(want, count)
        if k <= 0:
            continue
        which = spread[np.linspace(0, spread.size - 1, k).round().astype(int)].astype(int)
        lwall, states, fails = _loop(lp, sc, which, tr.t, rtol, atol, method)
        total = lwall * count / k
        tag = "measured" if k == count else f"extrapolated from {k}"
        loops[key] = (total, states, which)
        print(f"  {key:37s} {total:9.1f} s  ({tag}: {lwall / k:.3f} s per scenario, "
              f"{fails} failed); (a) is {total / wall:.1f}x faster")
    # accuracy against a tight reference, on scenarios that every loop ran (the Radau loop's
    # are spread over the same range as the LSODA loop's, so its ends are among them)
    peers = [k for k in loops if k.startswith("(b)")]
    if not peers:
        print("  no loop (b) ran: nothing to compare the accuracy with")
        return
    common = set.intersection(*({int(i) for i in loops[k][2]} for k in peers))
    pool = np.array(sorted(common))
    r = min(ref_count, pool.size)
    ref_which = pool[np.linspace(0, pool.size - 1, r).round().astype(int)]
    _, ref, _ = _loop(loop, sc, ref_which, tr.t, 1e-8, 1e-10)

    def error(states: dict[int, np.ndarray]) -> float:
        return max((float(np.nanmax(np.abs(states[i] - y))) for i, y in ref.items()
                    if i in states), default=float("nan"))

    eb = error({i: tr.state()[i] for i in ref})
    errors = {k: error(loops[k][1]) for k in peers}
    print(f"  accuracy vs LSODA(rtol 1e-8) on {len(ref)} scenarios: max state error (a) "
          f"{eb:.2e}, " + ", ".join(f"{k.split()[1]} {e:.2e}" for k, e in errors.items()))
    # the same tolerance is not the same accuracy: tighten the batched run step by step until
    # its error is no larger than each loop's, and time it again (the first tolerance that
    # matches: a coarse ladder would tighten, and charge, more than matching needs)
    open_peers = list(peers)
    for shrink in ladder:
        if shrink == 1.0:
            w2, e2 = wall, eb
        else:
            o2 = IntegratorOptions(rtol=rtol / shrink, atol=atol / shrink)
            t0 = time.perf_counter()
            tr2 = simulate(spec, sc, ctrl, model=model, options=o2, horizon=horizon,
                           outputs=outputs)
            w2 = time.perf_counter() - t0
            e2 = error({i: tr2.state()[i] for i in ref})
            print(f"  (a) at rtol {rtol / shrink:.3g}: {w2:8.2f} s, max state error {e2:.2e}")
        for k in list(open_peers):
            if e2 <= errors[k]:
                print(f"  at matched accuracy (a, rtol {rtol / shrink:.3g}) is "
                      f"{loops[k][0] / w2:.1f}x faster than {k.split(',')[0]}")
                open_peers.remove(k)
        if not open_peers:
            break
    for k in open_peers:
        print(f"  {k.split(',')[0]}: its accuracy not matched by (a) down to rtol "
              f"{rtol / ladder[-1]:.3g}")
    # and the other way round: loosen each loop (on the reference scenarios) until its error
    # is no smaller than (a)'s at the run's tolerance, and compare at that accuracy
    # (a loop already no more accurate than (a) at the base tolerance is matched there)
    for k in peers:
        name = k.split(",")[0]
        if not errors[k] < eb:
            print(f"  {name}: no more accurate than (a) at the base tolerance (matched there)")
            continue
        method = "Radau" if "Radau" in k else "LSODA"
        # the loop's cost at a looser tolerance, relative to its cost at the base tolerance on
        # the same scenarios (scenarios differ in cost: the reference ones are a subset)
        base_w, _, _ = _loop(loop, sc, ref_which, tr.t, rtol, atol, method)
        for grow in ladder[1:]:
            lw, st, fails = _loop(loop, sc, ref_which, tr.t, rtol * grow, atol * grow, method)
            e = error(st)
            per = loops[k][0] / count * lw / base_w
            print(f"  {name} at rtol {rtol * grow:.3g}: {lw / base_w:.2f} of its cost at the "
                  f"base tolerance ({per:.3f} s per scenario), max state error {e:.2e}")
            if fails:
                print(f"  {name} at rtol {rtol * grow:.3g}: {fails} of {ref_which.size} "
                      "failed; loosening stops")
                break
            if not e < eb:
                print(f"  at matched accuracy ({name} loosened to rtol {rtol * grow:.3g}) "
                      f"(a) is {per * count / wall:.1f}x faster")
                break
        else:
            print(f"  {name}: still more accurate than (a) at rtol {rtol * ladder[-1]:.3g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=256)
    parser.add_argument("--loop", type=int, default=8,
                        help="scenarios run through the LSODA loops (extrapolated if < N)")
    parser.add_argument("--radau-loop", type=int, default=4,
                        help="scenarios run through the Radau loop (extrapolated if < N)")
    parser.add_argument("--rho2", type=float, default=None,
                        help="constant rho2 for the seed [default: the spec's, 60]")
    parser.add_argument("--rtol", type=float, default=1e-3)
    parser.add_argument("--atol", type=float, default=1e-5)
    parser.add_argument("--outputs", type=int, default=101)
    parser.add_argument("--skip-puma", action="store_true")
    parser.add_argument("--puma-horizon", type=float, default=0.02)
    parser.add_argument("--puma-loop", type=int, default=2)
    parser.add_argument("--skip-search", action="store_true")
    args = parser.parse_args()
    from fjm_verify import dynamics_kernel

    print(f"fjm-verify simulate benchmark; python {platform.python_version()}, numpy "
          f"{np.__version__}, scipy {scipy.__version__}, {os.cpu_count()} CPU(s), "
          f"{platform.machine()}; compiled kernel: "
          f"{'yes' if dynamics_kernel.AVAILABLE else dynamics_kernel.UNAVAILABLE_REASON}")

    seed = load_spec(ROOT / "specs" / "seed_2link.yaml")
    sm = build_model(seed)
    sctrl = _design(seed, sm, None, args.rho2)
    r2txt = "the spec's 60" if args.rho2 is None else f"{args.rho2:g}"
    _bench(f"specs/seed_2link.yaml (rho2 = {r2txt})", seed, sctrl, sm, args.scenarios,
           float(seed.doc.verification.horizon), args.loop, args.radau_loop, 4, args.rtol,
           args.atol, args.outputs)

    if not args.skip_search:
        g = Guarantee(d_z=float("inf"), T_z=float("inf"), c1=-1.0, c2=0.5, z_radius=10.0)
        t0 = time.perf_counter()
        res = search(seed, sctrl, g, model=sm)
        t1 = time.perf_counter()
        counts = ", ".join(f"{k} {v['count']}" for k, v in res.methods.items())
        print(f"\ndefault worst-case search on the seed (rho2 = {r2txt}): {res.scenarios} "
              f"scenarios in {t1 - t0:.1f} s ({counts})")

        def make(r: float) -> Any:
            return _design(seed, sm, None, r)

        t2 = time.perf_counter()
        choice = trajectory_rho2(seed, make, 0.5, model=sm)
        t3 = time.perf_counter()
        cmp = compare_with_baseline(seed, make(choice.rho2), model=sm)
        t4 = time.perf_counter()
        print(f"trajectory-consistent rho2 = {choice.rho2:.4g} in {t3 - t2:.1f} s; comparison "
              f"with feedback linearisation in {t4 - t3:.1f} s")
        print(f"  steady-state error robust {cmp.robust.steady_state_error:.4g} rad, baseline "
              f"{cmp.baseline.steady_state_error:.4g} rad; settling robust "
              f"{cmp.robust.settling_time:.4g} s, baseline {cmp.baseline.settling_time:.4g} s")

    if not args.skip_puma:
        puma = load_spec(ROOT / "specs" / "puma560.yaml")
        pm = build_model(puma)
        pctrl = _design(puma, pm, 1.0, 10.0)
        _bench("specs/puma560.yaml (rho1 = 1, rho2 = 10, short horizon)", puma, pctrl, pm,
               args.scenarios, args.puma_horizon, args.puma_loop, min(args.puma_loop, 1), 1,
               args.rtol, args.atol, args.outputs, ladder=(1.0, 1.5, 2.0, 4.0, 8.0))


if __name__ == "__main__":
    main()
