"""Declared joint ranges: the constants are computed over them only, so the initial set must
lie inside them (exit 2) and the guaranteed ball must stay inside them (the check
``configuration-range``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from fjm_verify.assumption_constants import ConfigurationSet
from fjm_verify.checks import configuration_range_check
from fjm_verify.cli import main
from fjm_verify.errors import SpecError
from fjm_verify.results import check
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "specs" / "single_link_ct.yaml").read_text()   # setpoint 0.5, q_error 0.05


def _ranged(lo: float, hi: float) -> str:
    text = BASE.replace("        rotor_inertia: 0.5\n",
                        f"        rotor_inertia: 0.5\n        range: [{lo}, {hi}]\n", 1)
    assert text != BASE
    return text


def _region() -> object:
    return check("operating-region", "t", "(57)", True, 1.0, 2.0, "<=", "derived: x",
                 "m", "probabilistic", 0.01)


@pytest.mark.parametrize(("lo", "hi"), [(0.49, 0.51), (0.46, 0.6), (0.4, 0.54)])
def test_an_initial_set_beyond_a_declared_range_is_refused(lo: float, hi: float) -> None:
    with pytest.raises(SpecError) as info:
        load_spec_text(_ranged(lo, hi), "r.yaml")
    text = str(info.value)
    assert "r.yaml:" in text and "controller.region.initial.q_error[0]" in text
    assert "[0.45, 0.55]" in text and f"[{lo:g}, {hi:g}]" in text


def test_an_initial_set_at_the_ends_of_the_range_is_accepted() -> None:
    spec = load_spec_text(_ranged(0.45, 0.55), "r.yaml")
    assert spec.doc.robot.links[0].joint.range is not None


def test_the_check_compares_each_joints_reach_with_its_room() -> None:
    spec = load_spec_text(_ranged(-1.0, 2.0))     # room from q_d = 0.5: 1.5 below, 1.5 above
    config = ConfigurationSet((-1.0,), (2.0,), ("declared range",))
    inside = configuration_range_check(spec, config, [1.2], _region())
    assert inside is not None and inside.holds
    assert inside.value == pytest.approx(1.2 / 1.5) and inside.limit == 1.0
    assert inside.evidence == "probabilistic" and inside.eps == 0.01
    assert "q1 in [-0.7, 1.7] of [-1, 2]" in inside.message
    out = configuration_range_check(spec, config, [1.6], _region())
    assert out is not None and not out.holds and out.value == pytest.approx(1.6 / 1.5)
    assert "joint 1 leaves its declared range" in out.message and "widen the range" in out.message
    none = configuration_range_check(spec, config, None, _region())
    assert none is not None and not none.holds and "condition (54) fails" in none.message
    full = ConfigurationSet((-math.pi,), (math.pi,), ("full turn",))
    assert configuration_range_check(spec, full, [100.0], _region()) is None


def test_the_guaranteed_ball_leaving_the_range_fails_the_run(tmp_path: Path) -> None:
    """single_link_ct certifies on a full turn (tests/test_cli.py); with a range the ball
    leaves, not (exit 1, the check naming the joint); with a range wide enough, it holds."""
    verdicts = {}
    for name, (lo, hi, room) in {"narrow": (-1.0, 2.0, 1.5), "wide": (-20.0, 20.0, 19.5)
                                 }.items():
        src = tmp_path / f"{name}.yaml"
        src.write_text(_ranged(lo, hi))
        out = tmp_path / name
        res = CliRunner().invoke(main, [str(src), "--quick", "--no-simulate", "--out", str(out),
                                        "--format", "json", "--quiet"])
        cert = json.loads((out / "certificate.json").read_text())
        c = next(c for c in cert["checks"] if c["id"] == "configuration-range")
        lyap = cert["lyapunov"]
        ub = lyap["uniform_bound"]["value"]
        # the joint's reach (value x room) is sqrt(gamma1 d^2 (P1^-1)_00), below d itself
        inv = np.linalg.inv(np.array(lyap["P1"]))
        expect = math.sqrt(lyap["gamma1"] * ub ** 2 * inv[0, 0])
        assert c["value"] * room == pytest.approx(expect, rel=1e-9)
        assert expect < ub
        verdicts[name] = (res.exit_code, c["holds"], cert["coverage"]["prismatic_note"])
    assert verdicts["narrow"][:2] == (1, False)
    assert verdicts["wide"][:2] == (0, True)
    assert "declared range of joint 1" in str(verdicts["wide"][2])
    assert "prismatic" not in str(verdicts["wide"][2])   # a revolute joint


def test_the_reach_formula_is_the_largest_joint_error_on_the_level_set() -> None:
    """The formula the pipeline uses (tested through the certificate above): the largest
    e_i over z1' P1 z1 <= L is sqrt(L (P1^-1)_ii), against sampled points of the ellipsoid's
    boundary, and it is below sqrt(L / lambda_min(P1)), the bound on ||z1||."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4))
    p1 = a @ a.T + 0.5 * np.eye(4)
    level = 2.0
    w = rng.normal(size=(20000, 4))
    w /= np.sqrt(np.einsum("bi,ij,bj->b", w, p1, w))[:, None] / math.sqrt(level)
    inv = np.linalg.inv(p1)
    for i in range(2):
        bound = math.sqrt(level * inv[i, i])
        assert np.max(np.abs(w[:, i])) <= bound * (1 + 1e-12)
        assert np.max(np.abs(w[:, i])) >= 0.97 * bound
        assert bound <= math.sqrt(level / np.linalg.eigvalsh(p1)[0])
