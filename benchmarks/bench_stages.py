"""Benchmark of the whole run, stage by stage, for n = 1, 2, 6 and 7 joints.

Runs ``fjm-verify SPEC --timings`` (a fresh process per spec, JSON + HTML + PDF, the default
budgets) on specs/single_link.yaml (n = 1), specs/seed_2link.yaml (n = 2), specs/puma560.yaml
(n = 6) and the made-up 7-DOF arm of benchmarks/bench_model.py (n = 7, written to a temporary
file), reads the per-stage table the CLI prints on stderr, and prints one table: seconds per
stage and spec, the total, and the simulation's cost per simulated scenario-second (search
time over scenarios x horizon, from the certificate). Stages that run in a second process
meanwhile (the nominal repair, the comparison) show only their cost on the critical path; run
with ``--jobs 1`` to see them in full.

Figures only; nothing is asserted. Run: ``python benchmarks/bench_stages.py [--jobs N]
[--no-simulate] [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_model import _arm7_yaml  # noqa: E402


def _run(spec: Path, out: Path, jobs: int | None, simulate: bool) -> tuple[dict[str, float],
                                                                         float, dict]:
    env = dict(os.environ)
    if jobs is not None:
        env["FJM_VERIFY_JOBS"] = str(jobs)
    cmd = [sys.executable, "-m", "fjm_verify", str(spec), "--out", str(out), "--timings"]
    if not simulate:
        cmd.append("--no-simulate")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    stages: dict[str, float] = {}
    reading = False
    for line in proc.stderr.splitlines():
        if line.startswith("stage ") and "seconds" in line:
            reading = True
            continue
        if reading:
            parts = line.split()
            if len(parts) >= 2 and parts[0] != "total":
                name = " ".join(parts[:-2]) if parts[-1].endswith("%") else parts[0]
                try:
                    stages[name] = float(parts[-2] if parts[-1].endswith("%") else parts[1])
                except ValueError:
                    pass
    cert_path = out / "certificate.json"
    cert = json.loads(cert_path.read_text()) if cert_path.exists() else {}
    if proc.returncode not in (0, 1):
        print(f"  {spec.name}: exit {proc.returncode}: {proc.stderr.strip()[-400:]}")
    return stages, wall, cert


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=None,
                        help="FJM_VERIFY_JOBS for the runs (default: the machine's cores)")
    parser.add_argument("--no-simulate", action="store_true")
    parser.add_argument("--only", nargs="*", default=None, help="spec names to run")
    args = parser.parse_args()
    print(f"fjm-verify stage benchmark; python {platform.python_version()}, {os.cpu_count()} "
          f"CPU(s), {platform.machine()}, jobs {args.jobs or 'default'}")
    with tempfile.TemporaryDirectory() as tmp:
        arm7 = Path(tmp) / "arm7.yaml"
        arm7.write_text(_arm7_yaml())
        specs = {"single_link (n=1)": ROOT / "specs" / "single_link.yaml",
                 "seed_2link (n=2)": ROOT / "specs" / "seed_2link.yaml",
                 "puma560 (n=6)": ROOT / "specs" / "puma560.yaml",
                 "arm7 (n=7)": arm7}
        if args.only:
            specs = {k: v for k, v in specs.items() if any(o in k for o in args.only)}
        results = {}
        for label, path in specs.items():
            stages, wall, cert = _run(path, Path(tmp) / label.split()[0], args.jobs,
                                      not args.no_simulate)
            results[label] = (stages, wall, cert)
            print(f"  {label}: {wall:.1f} s wall, verdict "
                  f"{cert.get('verdict', '?')}", flush=True)
    names: list[str] = []
    for stages, _, _ in results.values():
        names += [s for s in stages if s not in names]
    width = max(len(k) for k in results)
    print("\nseconds per stage (critical path)")
    print(f"{'stage':16s}" + "".join(f"{k:>{width + 2}s}" for k in results))
    for s in names:
        row = "".join(f"{results[k][0].get(s, float('nan')):>{width + 2}.2f}" for k in results)
        print(f"{s:16s}{row}")
    print(f"{'total (wall)':16s}" + "".join(f"{results[k][1]:>{width + 2}.2f}" for k in results))
    print("\nsimulation per scenario-second (search stage / (scenarios x horizon))")
    for k, (stages, _, cert) in results.items():
        sim = cert.get("simulation") or {}
        count, horizon = sim.get("scenarios"), sim.get("horizon")
        if count and horizon and "search" in stages:
            per = stages["search"] / (count * horizon)
            print(f"  {k}: {1e3 * per:.3f} ms ({count} scenarios of {horizon:g} s, "
                  f"{sim.get('integrated')} integrated to the end)")
        else:
            print(f"  {k}: not simulated")


if __name__ == "__main__":
    main()
