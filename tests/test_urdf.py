"""URDF robots in a spec: reading, the chain, the elastic-joint data, and hostile files.

Every refusal is a SpecError (exit 2) whose message names the spec's field and the URDF's
element; nothing in a URDF is executed, fetched or expanded.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fjm_verify import load_spec
from fjm_verify.errors import SpecError
from fjm_verify.spec.urdf import rotation, rpy_of
from tests.urdf_helpers import spec_text

LINK = ('<link name="{0}"><inertial><origin xyz="0 0 0.1"/><mass value="{1}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>')


def joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "") -> str:
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if kind in (
        "revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>{limit}{extra}'
            "</joint>")


def two_link(extra: str = "") -> str:
    return ("<robot name='two'>" + '<link name="base"/>' + LINK.format("l1", 1.0)
            + LINK.format("l2", 0.5) + joint("j1", "base", "l1") + joint("j2", "l1", "l2")
            + extra + "</robot>")


def write(tmp_path: Path, text: str, n: int = 2, **robot: object) -> Path:
    (tmp_path / "arm.urdf").write_text(text)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text("arm.urdf", n, **robot))
    return spec


def problems(spec: Path) -> str:
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    return str(info.value)


def test_a_two_link_urdf_becomes_two_origin_axis_links(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, two_link()))
    links = spec.doc.robot.links
    assert spec.n == 2 and spec.doc.robot.convention == "origin-axis"
    assert [link.name for link in links] == ["l1 (joint j1)", "l2 (joint j2)"]
    assert links[0].joint.range == [-1.0, 1.0]          # the URDF's limits
    assert links[1].joint.origin.xyz[2].nominal == pytest.approx(0.2)
    assert [c.nominal for c in links[0].com] == [0.0, 0.0, pytest.approx(0.1)]
    assert links[0].joint.stiffness.min == 4500.0
    assert spec.doc.robot.gravity[2].nominal == -9.81
    assert spec.urdf is not None and spec.urdf.chain == ("j1", "j2")
    assert len(spec.urdf.sha256) == 64


def test_the_urdf_path_is_relative_to_the_spec_not_the_working_directory(
        tmp_path: Path) -> None:
    spec = write(tmp_path, two_link())
    out = subprocess.run([sys.executable, "-c", f"from fjm_verify import load_spec; "
                          f"print(load_spec({str(spec)!r}).n)"], cwd="/", capture_output=True,
                         text=True, check=False)
    assert out.stdout.strip() == "2", out.stderr


def test_per_joint_data_overrides_the_default_and_ranges_override_limits(
        tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, two_link(), joints={
        "default": {"stiffness": 100.0, "rotor_inertia": 0.1},
        "j2": {"stiffness": {"nominal": 50.0, "min": 40.0, "max": 60.0}, "range": [-0.5, 0.5]}}))
    j1, j2 = (link.joint for link in spec.doc.robot.links)
    assert (j1.stiffness.nominal, j2.stiffness.nominal, j2.stiffness.max) == (100, 50, 60)
    assert j2.rotor_inertia.nominal == 0.1 and j2.range == [-0.5, 0.5]


def test_a_mass_range_without_nominal_takes_the_urdf_mass(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, two_link(), links={"l2": {"mass": {"min": 0.4,
                                                                         "max": 0.7}}}))
    mass = spec.doc.robot.links[1].mass
    assert (mass.nominal, mass.min, mass.max) == (0.5, 0.4, 0.7)
    assert spec.parameter_info("links[1].mass").param.is_uncertain


def test_fixed_and_locked_children_merge_into_the_parent_body(tmp_path: Path) -> None:
    urdf = ("<robot name='g'>" + '<link name="base"/>' + LINK.format("l1", 1.0)
            + LINK.format("hand", 2.0) + LINK.format("finger", 0.25)
            + joint("j1", "base", "l1") + joint("hand_joint", "l1", "hand", "fixed")
            + joint("finger_joint", "hand", "finger", "prismatic") + "</robot>")
    spec = load_spec(write(tmp_path, urdf, n=1, locked=["finger_joint"]))
    body = spec.doc.robot.links[0]
    assert body.mass.nominal == pytest.approx(3.25)
    # centres of mass at z = 0.1, 0.3, 0.5 in l1's frame
    assert body.com[2].nominal == pytest.approx((0.1 + 2 * 0.3 + 0.25 * 0.5) / 3.25)


def test_rpy_round_trips_to_rounding_even_near_gimbal_lock() -> None:
    import numpy as np

    rng = np.random.default_rng(0)
    cases = [[0.1, -0.2, 0.3], [3.0, 1.2, -2.9], [0.0, 1.5707963267948966, 0.4]]
    cases += [[a, s * (1.5707963267948966 - 10.0 ** e), b] for a, b, e, s in zip(
        rng.uniform(-3, 3, 200), rng.uniform(-3, 3, 200), rng.uniform(-16, -1, 200),
        rng.choice([-1.0, 1.0], 200), strict=True)]
    for rpy in cases:
        R = rotation(rpy)
        assert abs(rotation(rpy_of(R)) - R).max() < 1e-14


@pytest.mark.parametrize(("urdf", "robot", "expected"), [
    (two_link(), {"joints": {"j3": {"stiffness": 1.0}}}, "robot.joints.j3: joint 'j3' is no "
     "joint of the URDF"),
    (two_link(), {"joints": {"default": {"rotor_inertia": 0.1}}},
     "joint 'j1' has no stiffness: give joints.j1.stiffness or joints.default.stiffness"),
    (two_link(), {"links": {"l3": {"mass": 1.0}}}, "robot.links.l3: 'l3' is no link of"),
    (two_link(), {"links": {"l3": {"mass": {"min": 1, "max": 2}}}}, "'l3' is no link of"),
    (two_link(), {"links": {"l2": {"mass": {"min": 2, "max": 3}}}},
     "robot.links.l2.mass: the URDF's mass of 'l2', 0.5 kg (the nominal value when none is "
     "given), lies outside [2, 3]"),
    (two_link(), {"locked": ["j2", "j2"]}, "robot.locked: joint 'j2' is listed twice"),
    (two_link().replace('name="j1"', 'name="default"').replace('joint="j1"', 'joint="default"'),
     {}, "has a moving joint named 'default'"),
    (two_link().replace('upper="1"', 'upper="1_0"', 1), {}, "'1_0' is not a number"),
    (two_link().replace('<mass value="0.5"/>', '<mass value="\u0661"/>'), {},
     "is not a number (ASCII decimal digits"),
    (two_link().replace('<?xml', '<?xml'), {"urdf": "arm\u0000.urdf"}, "robot.urdf:"),
    ('<?xml version="1.0" encoding="x-nonexistent"?><robot/>', {}, "not readable as XML"),
    (two_link(), {"links": {"base": {"mass": 1.0}}}, "does not move (it is part of the fixed "
     "base)"),
    (two_link(), {"links": {"l1": {"inertia": 1.0}}}, "unknown key 'inertia'"),
    (two_link(), {"locked": ["jx"]}, "robot.locked: 'jx' is no joint of"),
    (two_link(), {"tip_link": "l9"}, "robot.tip_link: 'l9' is no link of"),
    (two_link(), {"urdf": "missing.urdf"}, "robot.urdf:"),
    (two_link(joint("j3", "l1", "l3") + LINK.format("l3", 1.0)), {},
     "branch ('j2' and 'j3' are on different branches); set robot.tip_link"),
    (two_link(joint("j3", "l1", "l3") + LINK.format("l3", 1.0)), {"tip_link": "l2"},
     "moving joint 'j3' of"),
    (two_link().replace('type="revolute"><parent link="l1"',
                        'type="revolute"><mimic joint="j1"/><parent link="l1"'), {},
     "has <mimic>: a joint driven by another has no spring and motor of its own"),
    # locked, a mimic of a moving joint would be held at 0 while the real one follows it
    (two_link().replace('type="revolute"><parent link="l1"',
                        'type="revolute"><mimic joint="j1"/><parent link="l1"'),
     {"locked": ["j2"]}, "robot.locked: joint 'j2' of"),
    (two_link().replace('type="revolute"><parent link="l1"',
                        'type="revolute"><mimic joint="j1"/><parent link="l1"'),
     {"locked": ["j2"]}, "follows joint 'j1', which moves"),
    (two_link().replace('name="j1" type="revolute"', 'name="j1" type="floating"'), {},
     "is floating: fjm-verify models fixed-base serial arms"),
    (two_link().replace('name="j1" type="revolute"', 'name="j1" type="planar"'), {},
     "is planar"),
    (two_link().replace('name="j2" type="revolute"', 'name="j2" type="prismatic"').replace(
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        "</joint></robot>"), {}, "prismatic joint 'j2' has no <limit>; give "
     "robot.joints.j2.range"),
    (two_link().replace('lower="-1" upper="1"', 'lower="1" upper="1"', 1), {},
     "<limit lower upper> = [1, 1] is empty"),
    (two_link().replace('<mass value="0.5"/>', '<mass value="-0.5"/>'), {},
     "link 'l2' <inertial> <mass value>: expected a mass >= 0"),
    # as for a spec's own masses (a hostile test: 1e-20 kg loaded from a URDF, not a spec)
    (two_link().replace('<mass value="0.5"/>', '<mass value="1e-20"/>'), {},
     "<mass value>: 1e-20 is below the smallest positive value accepted, 1e-12"),
    (two_link().replace('ixx="0.01" ixy="0"', 'ixx="0.001" ixy="0"', 1), {},
     "breaks the triangle inequality"),
    (two_link().replace('izz="0.005"', 'izz="-0.005"', 1), {}, "not positive semidefinite"),
    (two_link().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', 1), {},
     "<axis xyz>: expected a non-zero vector"),
    (two_link().replace('<origin xyz="0 0 0.2"/>', '<origin xyz="0 0 nan"/>', 1), {},
     "expected finite numbers"),
    (two_link().replace('<origin xyz="0 0 0.2"/>', '<origin xyz="0 0"/>', 1), {},
     "<origin xyz>: expected 3 number(s)"),
    (two_link().replace('<child link="l2"/>', '<child link="l1"/>'), {},
     "is already the child of joint 'j1'"),
    (two_link().replace('<child link="l2"/>', '<child link="nowhere"/>'), {},
     "<child link='nowhere'> names no <link>"),
    ("<robot name='x'><link name='a'/></robot>", {}, "has no moving joint"),
    ("<sdf version='1.6'/>", {}, "the top element is <sdf>, a URDF's is <robot>"),
    ("<robot><link name='a'>", {}, "not well-formed XML"),
    # every inertia attribute is required (urdfdom requires them): a missing one is no zero
    (two_link().replace(' izz="0.005"', "", 1), {}, "link 'l1' <inertial> <inertia izz>: missing"),
    # a second element of one kind is refused: parsers read the first without a word
    (two_link().replace('<mass value="0.5"/>', '<mass value="0.5"/><mass value="5"/>'), {},
     "2 <mass> elements; a URDF parser reads only the first"),
    (two_link().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><axis xyz="1 0 0"/>', 1),
     {}, "joint 'j1': 2 <axis> elements"),
    (two_link().replace("</inertial></link>", "</inertial><inertial><mass value='9'/>"
                        "</inertial></link>", 1), {}, "2 <inertial> elements"),
])
def test_a_bad_urdf_or_section_is_one_clear_message(tmp_path: Path, urdf: str,
                                                    robot: dict, expected: str) -> None:
    text = problems(write(tmp_path, urdf, **robot))
    assert expected in text, text
    assert "Traceback" not in text


def test_the_default_entry_gives_every_field_including_range(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, two_link(), joints={"default": {
        "stiffness": 100.0, "rotor_inertia": 0.1, "range": [-3.0, 3.0]}}))
    assert [link.joint.range for link in spec.doc.robot.links] == [[-3.0, 3.0]] * 2


def test_u_max_comes_from_the_joint_or_the_default(tmp_path: Path) -> None:
    joints = {"default": {"stiffness": 100.0, "rotor_inertia": 0.1, "u_max": 40.0},
              "j2": {"u_max": 12.0}}
    spec = load_spec(write(tmp_path, two_link(), joints=joints))
    assert spec.u_max.tolist() == [40.0, 12.0]
    joints["default"].pop("u_max")
    spec = load_spec(write(tmp_path, two_link(), joints=joints))
    assert [link.joint.u_max for link in spec.doc.robot.links] == [None, 12.0]
    assert spec.u_max[1] == 12.0 and spec.u_max[0] == float("inf")


def test_a_placeholder_limit_is_the_full_turn_and_a_wide_one_is_kept(tmp_path: Path) -> None:
    urdf = two_link().replace('lower="-1" upper="1"', 'lower="-1e16" upper="1e16"', 1)
    spec = load_spec(write(tmp_path, urdf))
    assert spec.doc.robot.links[0].joint.range is None    # the angle's whole circle
    assert spec.doc.robot.links[1].joint.range == [-1.0, 1.0]
    # stops more than a turn apart still stop the joint: kept, and a setpoint beyond them
    # refused (it was dropped as a full turn and such a spec certified; found by a helper)
    wide = two_link().replace('lower="-1" upper="1"', 'lower="1.0" upper="7.3"', 1)
    inside = write(tmp_path, wide)
    inside.write_text(spec_text("arm.urdf", 2, setpoint=[2.0, 0.0]))
    assert load_spec(inside).doc.robot.links[0].joint.range == [1.0, 7.3]
    assert "controller.setpoint[0]: 0 lies outside the range [1, 7.3]" in problems(
        write(tmp_path, wide))


def test_a_bad_inertia_where_nothing_moves_is_not_an_error(tmp_path: Path) -> None:
    base = '<link name="base"><inertial><mass value="5"/><inertia ixx="1" ixy="0" ixz="0" '\
           'iyy="0" iyz="0" izz="0"/></inertial></link>'
    spec = load_spec(write(tmp_path, two_link().replace('<link name="base"/>', base)))
    assert spec.n == 2


def test_many_moving_joints_are_refused_before_the_chain_is_searched(tmp_path: Path) -> None:
    links = "".join(f'<link name="l{k}"/>' for k in range(3001))
    joints = "".join(joint(f"j{k}", f"l{k}", f"l{k + 1}", "continuous") for k in range(3000))
    text = problems(write(tmp_path, f"<robot name='snake'>{links}{joints}</robot>"))
    assert "3000 moving joints that are not locked, more than the limit of 32" in text


def test_mass_ranges_on_merged_parts(tmp_path: Path) -> None:
    parts = "".join(LINK.format(f"p{k}", 0.2) for k in range(7))
    fixed = "".join(joint(f"f{k}", "l1", f"p{k}", "fixed") for k in range(7))
    urdf = ("<robot name='m'>" + '<link name="base"/>' + LINK.format("l1", 1.0) + parts
            + joint("j1", "base", "l1") + fixed + "</robot>")
    ranges = {f"p{k}": {"mass": {"min": 0.19, "max": 0.21}} for k in range(7)}
    text = problems(write(tmp_path, urdf, n=1, links=ranges))
    assert "7 links merged into the body moved by joint 'j1' have a mass range, more than 6" \
        in text
    del ranges["p6"]
    body = load_spec(write(tmp_path, urdf, n=1, links=ranges)).doc.robot.links[0]
    assert (body.mass.min, body.mass.max) == pytest.approx((1.2 + 6 * 0.19, 1.2 + 6 * 0.21))
    # a heavy tool far from the link: its mass range moves the inertia too far for a box
    tool = ('<link name="tool"><inertial><mass value="1"/><inertia ixx="0.001" ixy="0" '
            'ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>'
            '<joint name="t" type="fixed"><parent link="l1"/><child link="tool"/>'
            '<origin xyz="0.3 0.3 0.3"/></joint>')
    urdf = ("<robot name='t'>" + '<link name="base"/>' + LINK.format("l1", 1.0) + tool
            + joint("j1", "base", "l1") + "</robot>")
    text = problems(write(tmp_path, urdf, n=1, links={"tool": {"mass": {"min": 0.5,
                                                                         "max": 2.0}}}))
    assert "robot.links.tool: the mass range of tool (merged with l1 into the body moved " \
        "by joint 'j1')" in text and "narrow the range" in text


def test_a_setpoint_outside_a_urdf_limit_names_the_joint(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    (tmp_path / "arm.urdf").write_text(two_link())
    spec.write_text(spec_text("arm.urdf", 2, [2.0, 0.0]))
    assert "URDF joint 'j1': its <limit> or robot.joints.j1.range" in problems(spec)


def test_locked_at_zero_outside_its_limits_is_refused(tmp_path: Path) -> None:
    urdf = two_link().replace('lower="-1" upper="1"', 'lower="0.2" upper="1"', 1)
    text = problems(write(tmp_path, urdf, n=1, locked=["j1"]))
    assert "robot.locked: joint 'j1' is held at 0, outside its URDF limits [0.2, 1]" in text


def test_a_line_number_points_at_the_spec_field(tmp_path: Path) -> None:
    spec = write(tmp_path, two_link(), joints={"default": {
        "stiffness": -5.0, "rotor_inertia": 0.1}})
    text = problems(spec)
    line = next(i for i, t in enumerate(spec.read_text().splitlines(), 1) if "stiffness" in t)
    assert f"spec.yaml:{line}: robot.joints.default.stiffness: expected a value > 0" in text


@pytest.mark.parametrize("attack", [
    # billion laughs, external entity (file and network), a DOCTYPE alone
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;">'
    ']><robot name="&b;"><link name="x"/></robot>',
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    '<robot name="&x;"><link name="x"/></robot>',
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "http://127.0.0.1:9/x">]>'
    '<robot name="&x;"><link name="x"/></robot>',
    '<?xml version="1.0"?><!DOCTYPE robot SYSTEM "robot.dtd"><robot><link name="x"/></robot>',
])
def test_document_type_declarations_are_refused_unexpanded(tmp_path: Path,
                                                           attack: str) -> None:
    text = problems(write(tmp_path, attack))
    assert "a document type declaration" in text
    assert "root:" not in text  # nothing of /etc/passwd


def test_deep_nesting_and_large_files_are_refused_before_use(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    deep = "<robot>" + "<a>" * 5000 + "</a>" * 5000 + "</robot>"
    assert "nested deeper than 64 levels" in problems(write(tmp_path, deep))
    from fjm_verify import limits
    monkeypatch.setattr(limits, "MAX_URDF_BYTES", 100)
    assert "more than the limit of 100" in problems(write(tmp_path, two_link()))


def test_the_cli_exits_2_with_the_message_and_no_traceback(tmp_path: Path) -> None:
    spec = write(tmp_path, two_link().replace('<mass value="0.5"/>', '<mass value="x"/>'))
    out = subprocess.run([sys.executable, "-m", "fjm_verify", str(spec), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, check=False)
    assert out.returncode == 2, out.stderr
    assert "robot.urdf:" in out.stderr and "'x' is not a number" in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "out").exists()


def test_a_locked_mimic_loads_only_with_its_leader_locked_at_offset_0(tmp_path: Path) -> None:
    """Held at 0, a mimic joint is where the real one is only when its leader is held at 0
    and its offset is 0: then the URDF loads with one chain joint; an offset is refused."""
    text = two_link(joint("j3", "l2", "l3", extra='<mimic joint="j1"/>')
                    + LINK.format("l3", 0.2))
    spec = load_spec(write(tmp_path, text, n=1, locked=["j1", "j3"]))
    assert spec.n == 1 and spec.doc.robot.links[0].name == "l2 (joint j2)"
    shifted = text.replace('<mimic joint="j1"/>', '<mimic joint="j1" offset="0.1"/>')
    assert "has the offset 0.1" in problems(write(tmp_path, shifted, n=1,
                                                  locked=["j1", "j3"]))
