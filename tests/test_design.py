"""``fjm-verify design``: the impossibility proof of Assumption 2, a certified single-joint
design that round-trips through ``fjm-verify``, ``--target-radius`` and ``u_max``."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from fjm_verify.cli import main
from fjm_verify.design import DesignOptions, assumption2_proof, design, stiffness_lower_bound
from fjm_verify.design.space import Candidate, Screen, pareto, within_limits
from fjm_verify.errors import SpecError
from fjm_verify.report.html import render_design_search
from fjm_verify.results import DesignSearch
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parents[1]


def _partial(name: str, **robot_joint: object) -> dict:
    """``specs/<name>.yaml`` with its controller cut to the setpoint and the region."""
    data = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
    ctl = data["controller"]
    data["controller"] = {"setpoint": ctl["setpoint"], "region": ctl["region"]}
    for link in data["robot"]["links"]:
        link["joint"].update(robot_joint)
    return data


def _write(tmp_path: Path, data: dict, name: str = "in.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_stiffness_bound_is_the_best_any_nominal_can_do() -> None:
    # max over k in [a, b] of |m k - 1| is smallest at m = 2/(a + b), where it is
    # (b - a)/(b + a): checked on a grid of m
    a, b = 0.8, 1.2
    k = np.linspace(a, b, 401)
    worst = [np.max(np.abs(m * k - 1.0)) for m in np.linspace(0.1, 3.0, 20001)]
    assert min(worst) == pytest.approx((b - a) / (b + a), abs=1e-4)
    spec = load_spec_text((ROOT / "specs" / "seed_2link.yaml").read_text())
    bound, joint = stiffness_lower_bound(spec)
    assert bound == pytest.approx(0.4 / 2.0) and joint == 0


def test_a_stiffness_range_no_nominal_can_cover_is_proven_impossible(tmp_path: Path) -> None:
    data = _partial("seed_2link")
    data["robot"]["links"][1]["joint"]["stiffness"] = {"nominal": 1.0, "min": 0.5, "max": 3.5}
    out = tmp_path / "out"
    out.mkdir()
    for stale in ("design.yaml", "certificate.json", "manifest.json"):   # an earlier design
        (out / stale).write_text("{}")
    res = CliRunner().invoke(main, ["design", str(_write(tmp_path, data)), "--out", str(out),
                                    "-q"])
    assert res.exit_code == 1, res.output
    assert not any((out / f).exists() for f in ("design.yaml", "certificate.json",
                                                "manifest.json"))
    page = (out / "design_search.html").read_text()
    assert "PROVEN IMPOSSIBLE" in page and "stiffness range ratio" in page
    assert "cannot hold for any nominal model" in res.output and "Assumption 2" in res.output
    assert "joint 2's stiffness range ratio max/min = 7" in res.output
    search = json.loads((out / "design_search.json").read_text())
    assert search["proven_impossible"] is True
    assert search["assumption2_lower_bound"] == pytest.approx(0.75)
    assert not (out / "design.yaml").exists()


def test_no_proof_when_the_inertia_is_known() -> None:
    # D known: E1 = Kbar^-1 K - I is diagonal and the limit is 1, which (r - 1)/(r + 1) never
    # reaches; with the masses uncertain the same stiffness range is a proof
    data = yaml.safe_load((ROOT / "specs" / "seed_2link.yaml").read_text())
    for link in data["robot"]["links"]:
        link["joint"]["stiffness"] = {"nominal": 1.0, "min": 0.5, "max": 3.5}
    bound, proof = assumption2_proof(load_spec_text(yaml.safe_dump(data, sort_keys=False)))
    assert bound == pytest.approx(0.75) and "cannot hold" in proof
    for link in data["robot"]["links"]:
        link["mass"] = 1.0
    bound, proof = assumption2_proof(load_spec_text(yaml.safe_dump(data, sort_keys=False)))
    assert bound == pytest.approx(0.75) and proof is None


@pytest.mark.parametrize("gain", ["fast", 3.0, [None], ["pi"], {"a": 1}])
def test_malformed_gains_are_refused_before_any_work(tmp_path: Path, gain: object) -> None:
    data = _partial("single_link_ct")
    data["controller"].update({"L11": gain, "L21": [2.0], "L12": [25.0], "L22": [10.0]})
    res = CliRunner().invoke(main, ["design", str(_write(tmp_path, data)), "--out",
                                    str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "controller.L11" in res.output and "Traceback" not in res.output


def test_a_spec_without_setpoint_is_refused_before_any_work(tmp_path: Path) -> None:
    data = _partial("single_link_ct")
    del data["controller"]["setpoint"]
    res = CliRunner().invoke(main, ["design", str(_write(tmp_path, data)), "--out",
                                    str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "controller.setpoint" in res.output and "Traceback" not in res.output


@pytest.mark.parametrize("name", ["design.yaml", "certificate.json", "design_search.html"])
def test_an_input_among_the_files_the_design_writes_is_refused(tmp_path: Path,
                                                                name: str) -> None:
    """design DIR/design.yaml --out DIR replaced its own input without a word."""
    out = tmp_path / "o"
    out.mkdir()
    src = out / name
    src.write_text(yaml.safe_dump(_partial("single_link_ct"), sort_keys=False))
    before = src.read_bytes()
    res = CliRunner().invoke(main, ["design", str(src), "--out", str(out), "--quick"])
    assert res.exit_code == 2, res.output
    assert "is a file this design writes or removes" in res.output
    assert src.read_bytes() == before and sorted(p.name for p in out.iterdir()) == [name]


def test_a_design_does_not_replace_another_specs_certificate_set(tmp_path: Path) -> None:
    """The set of spec 'other' in --out: refused before the search (it used to be removed
    as an earlier design's files)."""
    out = tmp_path / "o"
    out.mkdir()
    manifest = '{"schema": "fjm-verify/manifest/1", "spec": {"name": "other"}}\n'
    (out / "manifest.json").write_text(manifest)
    res = CliRunner().invoke(main, ["design", str(_write(tmp_path, _partial("single_link_ct"))),
                                    "--out", str(out), "--quick"])
    assert res.exit_code == 2 and "holds the certificate set of spec 'other'" in res.output
    assert (out / "manifest.json").read_text() == manifest


def test_a_bad_robot_field_names_the_file_and_line(tmp_path: Path) -> None:
    data = _partial("single_link_ct")
    data["robot"]["links"][0]["mass"] = {"nominal": -1.0, "min": -2.0, "max": 1.0}
    res = CliRunner().invoke(main, ["design", str(_write(tmp_path, data)), "--out",
                                    str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "in.yaml:" in res.output and "mass" in res.output


def test_pareto_front() -> None:
    assert pareto([(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (0.5, 9.0)]) == [True, True, False,
                                                                         True]


def test_the_single_joint_design_certifies_and_round_trips(tmp_path: Path) -> None:
    out = tmp_path / "out"
    data = _partial("single_link_ct")
    data["verification"]["seed"] = 5      # --seed wins, and design.yaml records it
    src = _write(tmp_path, data)
    res = CliRunner().invoke(main, ["design", str(src), "--out", str(out), "--quick",
                                    "--format", "json", "-q", "--seed", "1"])
    assert res.exit_code == 0, res.output
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] == "certified"
    search = cert["design_search"]
    chosen = [c for c in search["candidates"] if c["chosen"]]
    assert len(chosen) == 1 and chosen[0]["index"] == search["chosen"]
    assert chosen[0]["d_z"] <= chosen[0]["z_radius"]
    assert cert["spec"]["path"].endswith("design.yaml")
    text = (out / "design.yaml").read_text()
    assert text.startswith("# Written by 'fjm-verify design'")
    # a --quick design says how to reproduce its numbers: with --quick (hostile test: the
    # printed command without it ran the full counts and did not certify)
    assert "# Verified with --quick (reduced samples)" in text
    assert f"'fjm-verify {out / 'design.yaml'} --quick' verifies it again" in res.output
    assert yaml.safe_load(text)["verification"]["seed"] == 1 == cert["provenance"]["seed"]
    again = CliRunner().invoke(main, [str(out / "design.yaml"), "--out", str(tmp_path / "v"),
                                      "--quick", "--format", "json", "-q"])
    assert again.exit_code == 0, again.output
    cert2 = json.loads((tmp_path / "v" / "certificate.json").read_text())
    assert cert2["verdict"] == "certified" and "design_search" not in cert2
    assert cert2["lyapunov"]["d_z"] == pytest.approx(cert["lyapunov"]["d_z"], rel=1e-12)


def test_target_radius_and_u_max_bind_the_choice(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Four designs of one robot. Only the first analyses and searches its candidates; the
    other three replay those results (neither the torque limits nor the target radius play
    a part in them; a candidate the first design did not see fails the test), so that the
    rest of each design, the choice and the statements included, runs for real."""
    seen: dict[tuple[str, tuple[float, ...]], object] = {}
    analyse, quick_search = Screen.analyse, Screen.quick_search

    def key(c: Candidate) -> tuple[float, ...]:
        return (c.index, c.z_radius, c.eps1, c.eps2, c.q2_scale)

    def record(name: str, real):   # type: ignore[no-untyped-def]
        def run(self: Screen, c: Candidate) -> object:
            seen[(name, key(c))] = out = real(self, c)
            return out
        return run

    def replay(name: str):   # type: ignore[no-untyped-def]
        return lambda self, c: seen[(name, key(c))]

    src = _write(tmp_path, _partial("single_link_ct"))
    monkeypatch.setattr(Screen, "analyse", record("analyse", analyse))
    monkeypatch.setattr(Screen, "quick_search", record("search", quick_search))
    free = design(str(src), DesignOptions(), lambda msg: None)
    monkeypatch.setattr(Screen, "analyse", replay("analyse"))
    monkeypatch.setattr(Screen, "quick_search", replay("search"))
    sims = [c for c in free.part["candidates"] if c["simulated"] and c["uub"]]
    assert len(sims) >= 2 and sum(k[0] == "search" for k in seen) == sum(
        c["simulated"] for c in free.part["candidates"])
    peaks = sorted(max(c["peak_torque"]) for c in sims)
    # a target radius: the cheapest design with d_z <= R
    radius = max(c["d_z"] for c in sims)
    picked = design(str(src), DesignOptions(target_radius=radius), lambda msg: None)
    first = next(c for c in picked.part["candidates"] if c["index"] == picked.choices[0][0])
    assert first["d_z"] <= radius
    assert max(first["peak_torque"]) == pytest.approx(min(
        max(c["peak_torque"]) for c in sims if c["d_z"] <= radius))
    # u_max between the cheapest and the dearest design: the choice respects it
    limit = 0.5 * (peaks[0] + peaks[-1])
    limited = design(str(_write(tmp_path, _partial("single_link_ct", u_max=limit), "u.yaml")),
                     DesignOptions(), lambda msg: None)
    first = next(c for c in limited.part["candidates"] if c["index"] == limited.choices[0][0])
    assert max(first["peak_torque"]) <= limit and first["torque_ratio"] <= 1.0
    # below every design's peak: none, and the statement names u_max with its number
    none = design(str(_write(tmp_path, _partial("single_link_ct", u_max=peaks[0] / 10),
                             "n.yaml")), DesignOptions(), lambda msg: None)
    assert not none.choices and "no design within u_max" in none.part["impossible"]
    assert not none.part["proven_impossible"] and math.isfinite(peaks[0])
    page = render_design_search(DesignSearch.model_validate(none.part))
    assert "NO DESIGN FOUND" in page and "<svg" in page and "no design within u_max" in page


def test_the_torque_ratio_ignores_unlimited_joints_and_names_an_excess() -> None:
    c = Candidate(0, 1.0, 0.1, 0.1, 1.0, reason="held", simulated=True,
                  peak_torque=(30.0, 500.0), uub=True)
    assert within_limits(c, None).torque_ratio is None
    ok = within_limits(c, np.array([60.0, math.inf]))
    assert ok.torque_ratio == pytest.approx(0.5) and ok.reason == "held"
    over = within_limits(c, np.array([20.0, 1000.0]))
    assert over.torque_ratio == pytest.approx(1.5) and "u_max = 1.5 > 1" in over.reason
    failed = within_limits(replace(c, uub=False, reason="left the ball"), np.array([20.0, 1.0]))
    assert failed.torque_ratio == pytest.approx(500.0) and failed.reason == "left the ball"
    assert within_limits(replace(c, peak_torque=(None, 1.0)), np.ones(2)).torque_ratio is None


def test_a_missing_setpoint_or_operating_radius_names_file_line_and_field(tmp_path: Path
                                                                          ) -> None:
    """Exit 2 before any work, the message with file:line (the nearest line the file has)."""
    runner = CliRunner()
    bare = _partial("single_link_ct")
    del bare["controller"]
    no_radius = _partial("single_link_ct")
    del no_radius["controller"]["region"]
    for data, field in ((bare, "controller.setpoint"),
                        (no_radius, "controller.region.operating.z_radius")):
        src = _write(tmp_path, data, f"{field}.yaml")
        res = runner.invoke(main, ["design", str(src), "--out", str(tmp_path / "out")])
        assert res.exit_code == 2, res.output
        assert f"{src}:" in res.output and f": {field}: the design needs" in res.output
        line = res.output.split(f"{src}:")[-1].split(":")[0]
        assert line.isdigit(), res.output
        assert not (tmp_path / "out").exists()   # nothing written: no empty folder left


def test_an_unwritable_out_folder_is_exit_2_once_the_spec_is_valid(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    src = _write(tmp_path, _partial("single_link_ct"))
    res = CliRunner().invoke(main, ["design", str(src), "--out", str(blocker / "sub")])
    assert res.exit_code == 2, res.output
    assert f"--out {blocker / 'sub'}: cannot write there" in res.output
    assert "quick worst-case search" not in res.output


def test_rho1_does_not_depend_on_the_boundary_layers_so_the_design_shares_it() -> None:
    """The design fits rho1 once per operating radius (Screen.rho1_of): that rests on rho1
    and its check being the same for controllers that differ only in eps1, eps2."""
    from fjm_verify.assumption_constants import compute_constants
    from fjm_verify.model import build_model
    from fjm_verify.pipeline import analyse_controller
    from fjm_verify.profile import RunProfile

    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    out = []
    for e1, e2 in (("1.0", "2.0"), ("0.05", "0.3")):
        spec = load_spec_text(text.replace("eps1: 1.0", f"eps1: {e1}")
                              .replace("eps2: 2.0", f"eps2: {e2}"))
        assert float(spec.doc.controller.eps1) == float(e1)
        p = RunProfile.of(spec, quick=True, seed=None, scenarios=None)
        model = build_model(spec)
        const = compute_constants(spec, model, samples=p.constants_samples,
                                  starts=p.optimizer_starts, seed=p.seed,
                                  boxes=p.bracket_boxes)
        out.append(analyse_controller(spec, model, const, p, lambda msg: None))
    assert out[0].bound1.as_dict() == out[1].bound1.as_dict()
    assert out[0].ctrl.rho1.as_dict() == out[1].ctrl.rho1.as_dict()
    assert out[0].bound2.as_dict() != out[1].bound2.as_dict()   # rho2 does depend on eps1


def test_the_spec_p1_the_design_replaces_is_not_solved_against_default_gains(tmp_path: Path
                                                                            ) -> None:
    """P1: identity is no Lyapunov matrix of the default gains (fjm-verify refuses it at
    load), but the design replaces P1: its validation passes and the search starts."""
    full = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    with pytest.raises(SpecError, match="controller.P1: the given P1 is not a Lyapunov matrix"):
        load_spec_text(full.replace("Q1: identity", "P1: identity"), "p1.yaml")
    data = _partial("single_link_ct")
    data["controller"]["P1"] = "identity"
    src = _write(tmp_path, data)

    class Started(Exception):
        pass

    def ready() -> None:
        raise Started

    with pytest.raises(Started):
        design(str(src), DesignOptions(), lambda msg: None, ready=ready)
