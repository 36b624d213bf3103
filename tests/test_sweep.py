"""Sweeps (fjm-verify sweep): the variants, serial and on Dask (a LocalCluster, and a real
scheduler with two worker processes on 127.0.0.1, one killed during the sweep), resume, invalid
variants and exit codes. Small specs with --quick --no-simulate keep each variant to seconds.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fjm_verify import sweep as sw
from fjm_verify.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "single_link.yaml"
CLI = [sys.executable, "-m", "fjm_verify", "sweep"]
FAST = ["--quick", "--no-simulate", "--format", "json", "-q"]


def _certs(folder: Path) -> dict[str, dict]:
    """Every variant's certificate.json, the sweep's timestamp taken out."""
    out = {}
    for d in sorted(p for p in folder.iterdir() if p.is_dir()):
        cert = json.loads((d / "certificate.json").read_text())
        cert["provenance"].pop("timestamp")
        out[d.name] = cert
    return out


def _sweep(out: Path, *extra: str, vary: tuple[str, ...] = (
        "controller.eps1=0.5,2",), timeout: float = 600) -> subprocess.CompletedProcess[str]:
    args = [*CLI, str(SPEC), *[f"--vary={v}" for v in vary], "--out", str(out), *FAST, *extra]
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, check=False,
                          cwd=ROOT)


def test_vary_values_and_ranges() -> None:
    v = sw.parse_vary("robot.links[1].joint.stiffness.nominal=0.8:1.2:5")
    assert v.path == ("robot", "links", 1, "joint", "stiffness", "nominal")
    assert v.values == pytest.approx((0.8, 0.9, 1.0, 1.1, 1.2))
    assert sw.parse_vary("controller.eps1=0.5,1,2").values == (0.5, 1, 2)
    assert sw.parse_vary("controller.eps2=0.5:2").span == (0.5, 2.0)
    assert sw.parse_vary("controller.rho1=auto,1 + z1norm").values == ("auto", "1 + z1norm")
    for bad in ("controller.eps1", "=1", "controller..eps1=1", "a=1:x", "a=1:2:0", "a=1,,2"):
        with pytest.raises(UsageError):
            sw.parse_vary(bad)


def test_variants_grid_dedup_and_plain_parameters() -> None:
    base = {"robot": {"links": [{"joint": {"stiffness": 100.0}}]}, "controller": {"eps1": 1}}
    grid = sw.variants(base, [sw.parse_vary("controller.eps1=1,2,2.0"),
                              sw.parse_vary("robot.links[0].joint.stiffness.min=90,95")])
    assert len(grid) == 4                           # 2 x 2: 2 and 2.0 are the same variant
    assert len({v.id for v in grid}) == 4
    assert base["robot"]["links"][0]["joint"]["stiffness"] == 100.0      # not modified
    assert "min: 90" in grid[0].text and "nominal: 100.0" in grid[0].text
    again = sw.variants(base, [sw.parse_vary("controller.eps1=1,2,2.0"),
                               sw.parse_vary("robot.links[0].joint.stiffness.min=90,95")])
    assert [v.id for v in again] == [v.id for v in grid]     # stable ids
    quick = sw.variants(base, [sw.parse_vary("controller.eps1=1,2")], run={"quick": True})
    assert {v.id for v in quick}.isdisjoint(v.id for v in grid)   # other run settings
    with pytest.raises(UsageError, match=r"robot\.links\[0\]\.joint\.stiffness is a plain number"):
        sw.variants(base, [sw.parse_vary("robot.links[0].joint.stiffness.nominal=90")])
    with pytest.raises(UsageError, match="varied twice"):
        sw.variants(base, [sw.parse_vary("controller.eps1=1"), sw.parse_vary("controller.eps1=2")])
    with pytest.raises(UsageError, match="varied twice"):    # the same field, spelt apart
        sw.variants(base, [sw.parse_vary("robot.links[0].mass=1"),
                           sw.parse_vary("robot.links[00].mass=2")])
    for pair in (("controller.eps1=1", "controller=2"), ("controller=2", "controller.eps1=1"),
                 ("robot.links[0].mass=1", "robot.links[0].mass.min=0.5"),
                 ("robot.links[00].mass=1", "robot.links[0].mass.min=0.5")):
        with pytest.raises(UsageError, match="lies inside the first"):   # in either order
            sw.variants(base, [sw.parse_vary(v) for v in pair])
    with pytest.raises(UsageError, match="a range a:b is for --samples"):
        sw.variants(base, [sw.parse_vary("controller.eps1=1:2")])
    with pytest.raises(UsageError, match="more than the 10000"):
        sw.parse_vary("controller.eps1=1:2:100000000000")
    drawn = sw.variants(base, [sw.parse_vary("controller.eps1=0.5:2")], samples=5, seed=3)
    assert len(drawn) == 5 and all(0.5 <= v.values["controller.eps1"] <= 2 for v in drawn)
    assert [v.id for v in drawn] == [v.id for v in sw.variants(
        base, [sw.parse_vary("controller.eps1=0.5:2")], samples=5, seed=3)]
    with pytest.raises(UsageError, match="no item"):
        sw.variants(base, [sw.parse_vary("robot.links[3].mass=1")])


def test_a_local_cluster_equals_the_serial_run_and_a_rerun_resumes(tmp_path: Path) -> None:
    serial = _sweep(tmp_path / "serial", "--serial")
    assert serial.returncode == 1, serial.stderr         # single_link is not certified
    dask = _sweep(tmp_path / "dask", "--workers", "2")
    assert dask.returncode == 1, dask.stderr
    assert _certs(tmp_path / "serial") == _certs(tmp_path / "dask")
    summary = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert summary["schema"] == sw.SCHEMA and summary["counts"] == {"not-certified": 2}
    assert (tmp_path / "dask" / "sweep.html").read_text().count("<tr>") == 3
    # resume: one variant's folder lost, the other kept and skipped
    first = sorted(p for p in (tmp_path / "serial").iterdir() if p.is_dir())[0]
    for f in first.iterdir():
        f.unlink()
    first.rmdir()
    again = _sweep(tmp_path / "serial", "--serial", "--quiet")
    assert again.returncode == 1
    assert _certs(tmp_path / "serial") == _certs(tmp_path / "dask")


def test_invalid_variants_are_recorded_and_the_exit_code_follows_the_fraction(
        tmp_path: Path) -> None:
    out = tmp_path / "s"
    res = _sweep(out, "--serial", vary=("controller.eps1=-1,1",))
    assert res.returncode == 1
    data = json.loads((out / "sweep.json").read_text())
    assert data["counts"] == {"invalid": 1, "not-certified": 1}
    bad = next(r for r in data["variants"] if r["status"] == "invalid")
    assert "controller.eps1: expected a number > 0, got -1" in bad["error"]
    assert "Traceback" not in res.stderr
    ok = _sweep(out, "--serial", "--require-fraction", "0", vary=("controller.eps1=-1,1",))
    assert ok.returncode == 0
    usage = _sweep(out, "--serial", vary=("controller.eps1",))
    assert usage.returncode == 2 and "expected FIELD=VALUES" in usage.stderr
    typo = _sweep(tmp_path / "t", "--serial", vary=("controller.esp1=1,2",))
    assert typo.returncode == 2 and "did you mean 'eps1'" in typo.stderr
    assert not (tmp_path / "t").exists() or not any((tmp_path / "t").iterdir())
    both = _sweep(tmp_path / "b", "--serial", "--workers", "2")
    assert both.returncode == 2 and "excludes --workers" in both.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_real_scheduler_with_a_worker_killed_during_the_sweep(tmp_path: Path) -> None:
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1; one worker is killed
    while the sweep runs: Dask reruns its task elsewhere and the results equal the serial
    run's."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(3)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads",
                 "1", "--nworkers", "1", "--no-nanny", "--host", "127.0.0.1"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        time.sleep(4)
        out = tmp_path / "cluster"
        args = [*CLI, str(SPEC), "--vary=controller.eps1=0.5,1,2,4", "--out", str(out),
                "--scheduler", address, *FAST[:-1]]
        sweep = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True)
        assert sweep.stderr is not None
        lines = []
        for line in sweep.stderr:          # the first variant done: both workers are busy
            lines.append(line)
            if "1/4 done" in line:
                procs[1].send_signal(signal.SIGKILL)
                break
        lines += sweep.stderr.readlines()
        sweep.wait(timeout=600)
        assert sweep.returncode == 1, "".join(lines)
        assert procs[1].poll() is not None          # the worker was killed mid-sweep
        data = json.loads((out / "sweep.json").read_text())
        assert data["counts"] == {"not-certified": 4}, data["counts"]
        serial = _sweep(tmp_path / "serial", "--serial", vary=("controller.eps1=0.5,1,2,4",))
        assert serial.returncode == 1
        assert _certs(out) == _certs(tmp_path / "serial")
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=30)


def test_a_search_on_a_local_cluster_equals_the_serial_one(tmp_path: Path) -> None:
    """1,024 scenarios (the search's first batch: four chunks of the fixed chunking), on two
    Dask workers or in order here, give the same certificate."""
    seed = ROOT / "specs" / "seed_2link.yaml"
    base = [sys.executable, "-m", "fjm_verify", str(seed), "--scenarios", "1024", "--format",
            "json", "-q"]
    runs = {}
    for name, extra in (("serial", []), ("dask", ["--dask-workers", "2"])):
        res = subprocess.run([*base, "--out", str(tmp_path / name), *extra], cwd=ROOT,
                             capture_output=True, text=True, timeout=600, check=False)
        assert res.returncode == 1, res.stderr          # the seed is not certified
        cert = json.loads((tmp_path / name / "certificate.json").read_text())
        for key in ("timestamp", "command"):
            cert["provenance"].pop(key)
        runs[name] = cert
    assert runs["serial"]["simulation"]["scenarios"] == 1024
    assert runs["serial"] == runs["dask"]


def test_ctrl_c_stops_a_dask_sweep_and_a_rerun_resumes(tmp_path: Path) -> None:
    """SIGINT to the whole process group (a terminal's Ctrl-C) after the first variant: exit 3
    within seconds, no traceback, the summary matches the folders; the rerun completes."""
    out = tmp_path / "int"
    args = [*CLI, str(SPEC), "--vary=controller.eps1=0.5,1,1.5,2,2.5,3", "--out", str(out),
            "--workers", "2", *FAST[:-1]]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    assert proc.stderr is not None
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if "1/6 done" in line:
            os.killpg(proc.pid, signal.SIGINT)
            break
    start = time.monotonic()
    lines += proc.stderr.readlines()
    proc.wait(timeout=120)
    text = "".join(lines)
    assert proc.returncode == 3, text
    assert time.monotonic() - start < 60
    assert "Traceback" not in text and "interrupted" in text
    data = json.loads((out / "sweep.json").read_text())
    folders = {p.name for p in out.iterdir() if (p / "manifest.json").is_file()}
    assert {r["id"] for r in data["variants"]} == folders and 1 <= len(folders) < 6
    kept = {f: (out / f / "certificate.json").stat().st_mtime_ns for f in folders}
    again = _sweep(out, "--serial", vary=("controller.eps1=0.5,1,1.5,2,2.5,3",))
    assert again.returncode == 1
    assert json.loads((out / "sweep.json").read_text())["done"] == 6
    assert {f: (out / f / "certificate.json").stat().st_mtime_ns for f in folders} == kept


def test_a_changed_urdf_or_a_misspelt_middle_field(tmp_path: Path) -> None:
    import shutil

    (tmp_path / "urdf").mkdir()
    src = ROOT / "specs" / "robots"
    shutil.copy(src / "urdf" / "quanser_srv02_flexjoint.urdf", tmp_path / "urdf")
    spec = tmp_path / "q.yaml"
    shutil.copy(src / "quanser_srv02_flexjoint.yaml", spec)
    out = tmp_path / "s"
    args = [*CLI, str(spec), "--vary=controller.eps1=1", "--out", str(out), *FAST[:-1]]
    first = subprocess.run([*args, "--serial"], cwd=ROOT, capture_output=True, text=True,
                           timeout=300, check=False)
    assert first.returncode in (0, 1), first.stderr
    urdf = tmp_path / "urdf" / "quanser_srv02_flexjoint.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="0.064"/>', '<mass value="0.640"/>'))
    again = subprocess.run([*args, "--serial"], cwd=ROOT, capture_output=True, text=True,
                           timeout=300, check=False)
    assert "complete from an earlier run" not in again.stderr      # computed again
    (cert_dir,) = [p for p in out.iterdir() if p.is_dir()]
    cert = json.loads((cert_dir / "certificate.json").read_text())
    import hashlib
    assert cert["spec"]["urdf"]["sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    typo = _sweep(tmp_path / "t", "--serial", vary=("controllr.eps1=1,2",))
    assert typo.returncode == 2 and "unknown key 'controllr'" in typo.stderr


def test_a_non_finite_d_z_is_written_as_the_certificate_writes_it() -> None:
    """sweep.json wrote Python's 'inf' where certificate.json writes 'Infinity' (hostile
    test): one spelling for a consumer of both."""
    import math

    from fjm_verify.sweep import Outcome, Variant

    v = Variant("abc", {"controller.eps1": 1.0}, "")
    assert Outcome(v, "not-certified", "not-certified", math.inf).row()["d_z"] == "Infinity"
    assert Outcome(v, "certified", "certified", 2.5).row()["d_z"] == 2.5
    assert Outcome(v, "invalid").row()["d_z"] is None
    json.dumps(Outcome(v, "failed", None, math.nan).row(), allow_nan=False)


def test_the_printed_table_has_no_html_entities_and_no_control_characters():
    """sweep.md is HTML-escaped (a step summary renders it); the table the sweep prints on a
    terminal is not (it showed 'expected a number &gt;= 0'), but a spec's control characters
    are escaped there."""
    from fjm_verify.sweep_report import markdown

    data = {"spec": "s.yaml", "fields": ["f"], "done": 1, "planned": 1,
            "counts": {"invalid": 1},
            "variants": [{"id": "v1", "values": {"f": "\x1b[31mred"}, "status": "invalid",
                          "error": "verification.seed: expected a number >= 0, got -1"}]}
    md, term = markdown(data), markdown(data, terminal=True)
    assert "&gt;= 0" in md and ">= 0" not in md
    assert "expected a number >= 0" in term and "&gt;" not in term
    assert "\x1b" not in term and "\\x1b[31mred" in term and "\x1b" not in md


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
def test_a_variants_set_and_the_summary_row_that_lists_it_are_one_critical_section(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C between a variant's certificate set and the summary could leave a complete
    set that sweep.json did not list: both are now written with SIGINT held."""
    import yaml

    from fjm_verify.report import bundle

    blocked: list[tuple[str, bool]] = []

    def held() -> bool:
        return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])

    real_set, real_summary = bundle.write_set, sw.write_summary
    monkeypatch.setattr(bundle, "write_set",
                        lambda *a, **k: (blocked.append(("set", held())), real_set(*a, **k))[1])
    monkeypatch.setattr(sw, "write_summary",
                        lambda *a, **k: (blocked.append(("summary", held())),
                                         real_summary(*a, **k))[1])
    files = {"certificate.json": b"{}\n"}
    monkeypatch.setattr(sw, "run_variant", lambda *a, **k: {
        "status": "ok", "files": files, "spec": {"name": "x", "sha256": "0" * 64}, "seed": 1,
        "verdict": "certified", "d_z": 1.0, "failing": [], "reason": ""})
    data = yaml.safe_load(SPEC.read_text())
    todo = sw.variants(data, [sw.parse_vary("controller.eps1=0.5,2")], None, 0,
                       run={"quick": True, "simulate": False})
    sw.run_sweep(str(SPEC), data, todo, tmp_path / "s", sw.SweepOptions(serial=True,
                 formats=("json",)), "2026-12-25T00:00:00+00:00", lambda msg: None, {})
    inside = [h for kind, h in blocked[:-1]]       # the last summary: after the loop
    assert [k for k, _ in blocked] == ["set", "summary", "set", "summary", "summary"]
    assert all(inside) and not held()
