"""Motor torque limits: ``u_max`` in the spec (and the URDF section), the peak torque of the
worst-case search, and the check 'torque-limit'."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from fjm_verify.cli import main
from fjm_verify.errors import SpecError
from fjm_verify.simulate.section import torque_check
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parents[1]


def _ct_text(**joint: object) -> str:
    data = yaml.safe_load((ROOT / "specs" / "single_link_ct.yaml").read_text())
    data["robot"]["links"][0]["joint"].update(joint)
    return yaml.safe_dump(data, sort_keys=False)


def _found(peak: list[float], scenarios: int = 40) -> types.SimpleNamespace:
    return types.SimpleNamespace(peak_torque=np.array(peak), scenarios=scenarios,
                                 peak_torque_scenario=tuple(range(len(peak))))


def test_u_max_is_read_and_defaults_to_none() -> None:
    assert load_spec_text(_ct_text()).u_max is None
    assert load_spec_text(_ct_text(u_max=12.5)).u_max.tolist() == [12.5]


@pytest.mark.parametrize("bad", [0, -1.0, "lots", float("nan")])
def test_u_max_must_be_a_positive_number(bad: object) -> None:
    with pytest.raises(SpecError) as err:
        load_spec_text(_ct_text(u_max=bad), "t.yaml")
    assert "u_max" in str(err.value)


def test_torque_check_compares_the_largest_ratio() -> None:
    held = torque_check(_found([3.0, 8.0]), np.array([4.0, 10.0]))
    assert held["holds"] and held["value"] == pytest.approx(0.8)
    failed = torque_check(_found([3.0, 8.0]), np.array([2.0, 10.0]))
    assert not failed["holds"] and failed["value"] == pytest.approx(1.5)
    assert "joint 1 needs |u| = 3 > u_max = 2" in failed["message"]
    # a joint without a limit (inf) is not compared
    free = torque_check(_found([300.0, 8.0]), np.array([math.inf, 10.0]))
    assert free["holds"] and free["value"] == pytest.approx(0.8)


def test_torque_check_fails_without_a_completed_scenario() -> None:
    out = torque_check(_found([math.nan]), np.array([5.0]))
    assert not out["holds"] and out["value"] is None


def test_a_limit_below_the_simulated_peak_fails_the_certificate(tmp_path: Path) -> None:
    spec = tmp_path / "ct.yaml"
    spec.write_text(_ct_text(u_max=5.0))
    res = CliRunner().invoke(main, [str(spec), "--quick", "--format", "json", "-q",
                                    "--out", str(tmp_path / "out")])
    assert res.exit_code == 1, res.output
    cert = json.loads((tmp_path / "out" / "certificate.json").read_text())
    check = {c["id"]: c for c in cert["checks"]}["torque-limit"]
    peak = cert["simulation"]["peak_torque"]["per_joint"][0]
    assert not check["holds"] and check["evidence"] == "simulated"
    assert check["value"] == pytest.approx(peak / 5.0)
    assert "sampled lower estimate" in cert["simulation"]["peak_torque"]["rule"]
    assert cert["verdict"] == "not-certified" and "torque-limit" in cert["reason"]
