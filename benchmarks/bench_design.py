"""Benchmark of `fjm-verify design` on the example specs and the robot library: the table of
docs/design.md (outcome, deciding statement, wall time).

Each input is the named spec with its controller section cut to ``setpoint`` and ``region``
(and ``link_acceleration`` where it states one), a robot's URDF path made absolute; the
design runs as a user runs it (a fresh process, full sample counts unless ``--quick``).
Figures only; nothing is asserted.

Run: ``python benchmarks/bench_design.py [--quick] [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

#: (name, spec, change to the input) of the table.
CASES = [
    ("single_link_ct", "specs/single_link_ct.yaml", None),
    ("single_link", "specs/single_link.yaml", None),
    ("seed_2link", "specs/seed_2link.yaml", None),
    ("seed_2link, initial set 0.05 rad", "specs/seed_2link.yaml", [0.05, 0.05]),
    ("robots/so100", "specs/robots/so100.yaml", None),
    ("robots/ur5", "specs/robots/ur5.yaml", None),
    ("robots/quanser_srv02_flexjoint", "specs/robots/quanser_srv02_flexjoint.yaml", None),
]


def cut(spec: Path, q_error: list[float] | None) -> str:
    """The design input: ``spec`` with its controller cut to setpoint and region."""
    data = yaml.safe_load(spec.read_text(encoding="utf-8"))
    ctl = data["controller"]
    keep = {k: ctl[k] for k in ("setpoint", "region", "link_acceleration") if k in ctl}
    if q_error is not None:
        keep["region"]["initial"]["q_error"] = q_error
    data["controller"] = keep
    robot = data["robot"]
    if "urdf" in robot:
        robot["urdf"] = str((spec.parent / robot["urdf"]).resolve())
    return yaml.safe_dump(data, sort_keys=False)


def outcome(out: Path) -> str:
    """One line: the verdict and d_z, or the statement of no design."""
    if (out / "design_search.json").exists():
        d = json.loads((out / "design_search.json").read_text())
        kind = "proven impossible" if d["proven_impossible"] else "no design found"
        return f"{kind}: {d['impossible'][:220]}"
    cert = json.loads((out / "certificate.json").read_text())
    chosen = next(c for c in cert["design_search"]["candidates"] if c["chosen"])
    peak = cert["simulation"]["peak_torque"]["per_joint"]
    return (f"{cert['verdict'].upper()}: d_z = {cert['lyapunov']['d_z']:.4g} on ||z|| <= "
            f"{chosen['z_radius']:g}, simulated peak torque {max(peak):.4g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the final verification at --quick")
    ap.add_argument("--only", nargs="*", default=None, help="names of CASES to run")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}, python "
          f"{platform.python_version()}; full verification{' at --quick' if args.quick else ''}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec, q_error in CASES:
            if args.only and name not in args.only:
                continue
            src = Path(tmp) / f"{len(name)}-{abs(hash(name))}.yaml"
            src.write_text(cut(ROOT / spec, q_error), encoding="utf-8")
            out = Path(tmp) / f"out-{abs(hash(name))}"
            cmd = [sys.executable, "-m", "fjm_verify", "design", str(src), "--out", str(out),
                   "--format", "json", "-q", *(["--quick"] if args.quick else [])]
            start = time.perf_counter()
            code = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True).returncode
            wall = time.perf_counter() - start
            print(f"{name}: exit {code}, {wall:.1f} s: {outcome(out)}", flush=True)


if __name__ == "__main__":
    main()
