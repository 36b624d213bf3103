"""Tests of the spec stage (the fjm_verify/spec/ package).

The invalid-input corpus lives in tests/data/invalid/: one spec per file, whose leading
comment lines say what the loader must report::

    # expect: <substring of one problem message>     (one or more)
    # problems: <exact number of problems>            (optional)

so adding a case is adding a file. Small valid specs live in tests/data/valid/.
"""

from __future__ import annotations

import builtins
import copy
import hashlib
import importlib
import importlib.util
import json
import re
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fjm_verify import expr, spec
from fjm_verify.errors import EXIT_INVALID, SpecError
from fjm_verify.spec import (
    Param,
    ParameterInfo,
    RobotSpec,
    json_schema,
    load_spec,
    load_spec_text,
    rho_variables,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
SEED = ROOT / "specs" / "seed_2link.yaml"
INVALID = sorted((DATA / "invalid").glob("*.yaml"))
VALID = sorted((DATA / "valid").glob("*.yaml"))
DOCS = ROOT / "docs" / "spec-format.md"
PAYLOAD = "__import__('os').system('touch pwned')"


def directives(path: Path) -> tuple[list[str], int | None]:
    """The ``# expect:`` substrings and the optional ``# problems:`` count of a corpus file."""
    expects: list[str] = []
    count = None
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if line.startswith("# expect: "):
            expects.append(line[len("# expect: "):])
        elif line.startswith("# problems: "):
            count = int(line[len("# problems: "):])
    return expects, count


def problems_of(text: str, path: str = "x.yaml") -> list[str]:
    with pytest.raises(SpecError) as info:
        load_spec_text(text, path)
    return info.value.problems


def line_of(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based line of the ``occurrence``-th ``needle`` in ``text``."""
    at = -1
    for _ in range(occurrence):
        at = text.index(needle, at + 1)
    return text.count("\n", 0, at) + 1


def replace_nth(text: str, old: str, new: str, occurrence: int) -> str:
    at = -1
    for _ in range(occurrence):
        at = text.index(old, at + 1)
    return text[:at] + new + text[at + len(old):]


@pytest.fixture(autouse=True)
def _isolated_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run every test in an empty directory: should a payload ever run, it cannot touch the
    repository, and the tests that look for its file see it."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(scope="module")
def seed_text() -> str:
    return SEED.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def seed() -> RobotSpec:
    return load_spec(SEED)


@pytest.fixture(scope="module")
def minimal_text() -> str:
    return (DATA / "valid" / "minimal_1link.yaml").read_text(encoding="utf-8")


# --------------------------------------------------------------------------------------------
# The invalid-input corpus
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_spec(path: Path) -> None:
    assert path.read_text(encoding="utf-8").startswith("# expect: "), \
        "a corpus file starts with '# expect: <substring of the message>'"
    expects, count = directives(path)
    with pytest.raises(SpecError) as info:  # any other exception fails the test
        load_spec(path)
    err = info.value
    assert err.exit_code == EXIT_INVALID == 2
    assert err.path == str(path)
    for wanted in expects:
        assert any(wanted in p for p in err.problems), (wanted, err.problems)
    if count is not None:
        assert len(err.problems) == count, err.problems
    lines = []
    for p in err.problems:
        assert p.startswith(f"{path}:") or p.startswith(f"{path}: "), p  # names the file
        assert "\n" not in p and "Traceback" not in p
        m = re.match(re.escape(str(path)) + r":(\d+)", p)
        lines.append(int(m.group(1)) if m else 0)
    assert lines == sorted(lines), "problems are reported in file order"
    assert all(p in str(err) for p in err.problems)


REQUIRED_CASES = {
    # the kinds of bad input the spec format refuses, each kept as at least one file
    "yaml_syntax_error": "YAML syntax error",
    "unknown_key_nested": "unknown key",
    "missing_fields": "required field is missing",
    "wrong_types": "expected a number",
    "non_finite_numbers": "finite",
    "mass_nonpositive": "mass",
    "stiffness_rotor_nonpositive": "stiffness",
    "inertia_negative": "inertia.xx",
    "inertia_not_psd": "positive semidefinite",
    "inertia_triangle": "triangle inequality",
    "min_greater_than_max": ">= min",
    "nominal_outside_range": "outside [min, max]",
    "gain_dimension": "diagonal entries",
    "expr_parse_error": "does not parse",
    "expr_injection_variation": "__import__",
    "expr_injection_constant": "__import__",
    "expr_injection_setpoint": "__import__",
    "expr_injection_rho": "__import__",
    "time_varying_without_rate": "needs 'rate'",
    "problems_in_every_section": "verification",
}


@pytest.mark.parametrize("name", sorted(REQUIRED_CASES))
def test_corpus_covers_required_case(name: str) -> None:
    path = DATA / "invalid" / f"{name}.yaml"
    assert path.exists(), f"corpus case {name} is missing"
    expects, _ = directives(path)
    assert any(REQUIRED_CASES[name] in e for e in expects)


def test_spec_error_message() -> None:
    err = SpecError("a.yaml", ["a.yaml:3: x: one", "a.yaml:9: y: two"])
    assert err.exit_code == 2
    assert str(err).splitlines() == ["a.yaml: 2 problem(s) in the spec", "  a.yaml:3: x: one",
                                     "  a.yaml:9: y: two"]


# --------------------------------------------------------------------------------------------
# All problems together, with their lines
# --------------------------------------------------------------------------------------------


def test_problems_across_sections_are_all_reported(seed_text: str) -> None:
    text = seed_text.replace("  K_max: 1.2 ", "  K_max: 1.2 * ")  # constants
    text = replace_nth(text, "mass: {nominal: 1.0, min: 0.8,", "mass: {nominal: 1.0, min: 1.3,", 2)
    text = text.replace("L12: [1.0, 1.0]", "L12: [1.0, 1.0, 1.0]")  # controller
    text = text.replace("  seed: 1\n", "  seed: one\n")  # verification
    probs = problems_of(text)
    expected = [
        (line_of(text, "  K_max: 1.2 * "), "constants.K_max: does not parse"),
        (line_of(text, "mass: {nominal: 1.0, min: 1.3", 1),
         "robot.links[1].mass.max: expected a number >= min (1.3), got 1.2"),
        (line_of(text, "L12: [1.0, 1.0, 1.0]"), "controller.L12: expected 2 diagonal entries"),
        (line_of(text, "  seed: one"), "verification.seed: expected an integer, got 'one'"),
    ]
    assert len(probs) == len(expected), probs
    for (line, message), got in zip(expected, probs, strict=True):
        assert got.startswith(f"x.yaml:{line}: {message}"), (got, line, message)


def test_nested_field_line(seed_text: str) -> None:
    # flow mapping inside a block list: link 2's rotor inertia
    old = "rotor_inertia: {nominal: 0.25, min: 0.5, max: 0.5, biased: true}"
    text = replace_nth(seed_text, old, old.replace("max: 0.5", "max: 0.4"), 2)
    line = line_of(text, "max: 0.4")
    assert line > line_of(text, "- name: link 2")
    assert problems_of(text) == [
        f"x.yaml:{line}: robot.links[1].joint.rotor_inertia.max: expected a number >= min "
        "(0.5), got 0.4"
    ]


def test_line_of_block_items_and_missing_fields(seed_text: str) -> None:
    text = seed_text.replace("      q_error: [0.5, 0.5]", "      q_error: [0.5, -0.5]")
    text = replace_nth(text, "      com: [0.5, 0, 0]          # l2", "      com: [0.5, 0]  # l2", 1)
    text = replace_nth(text, "      inertia: {xx: 0.0, yy: 1.0, zz: 1.0}\n", "", 2)
    item = line_of(text, "- name: link 2")
    com = line_of(text, "com: [0.5, 0]  # l2")
    q_error = line_of(text, "q_error: [0.5, -0.5]")
    assert item < com < q_error
    assert problems_of(text) == [
        # a missing field points at the list item that lacks it
        f"x.yaml:{item}: robot.links[1].inertia: required field is missing",
        f"x.yaml:{com}: robot.links[1].com: expected at least 3 item(s), got 2",
        f"x.yaml:{q_error}: controller.region.initial.q_error[1]: expected a half-width >= 0, "
        "got -0.5",
    ]


def test_yaml_syntax_error_has_line_and_column() -> None:
    text = "format: fjm-verify/spec/1\nname: x\nrobot:\n  name: [unclosed\n  convention: dh\n"
    (msg,) = problems_of(text)
    assert re.match(r"x\.yaml:\d+:\d+: YAML syntax error: ", msg), msg


def test_unreadable_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(SpecError, match="cannot read the spec"):
        load_spec(missing)
    with pytest.raises(SpecError, match="cannot read the spec"):
        load_spec(tmp_path)
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(SpecError, match="not UTF-8"):
        load_spec(binary)


# --------------------------------------------------------------------------------------------
# Nothing from a spec runs
# --------------------------------------------------------------------------------------------

INJECTIONS = ["expr_injection_variation", "expr_injection_constant", "expr_injection_setpoint",
              "expr_injection_rho", "expr_injection_variants", "yaml_python_tag"]


@pytest.mark.parametrize("name", INJECTIONS)
def test_injection_is_rejected_and_nothing_runs(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = DATA / "invalid" / f"{name}.yaml"
    assert "pwned" in source.read_text(encoding="utf-8") or "__" in source.read_text()
    shutil.copy(source, tmp_path / "spec.yaml")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    assert any("not allowed" in p for p in info.value.problems)
    assert not (tmp_path / "pwned").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("variation: 1 + 0.2*sin(t)", f'variation: "{PAYLOAD}"'),
        ("  l1: 1.0\n", f'  l1: "{PAYLOAD}"\n'),
        ("setpoint: [pi, 0.0]", f'setpoint: [pi, "{PAYLOAD}"]'),
        ("rho2: {norm_polynomial: [60.0]}", f'rho2: {{expression: "{PAYLOAD}"}}'),
    ],
    ids=["variation", "constant", "setpoint", "rho"],
)
def test_payload_in_seed_spec(
    old: str, new: str, seed_text: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert old in seed_text
    monkeypatch.chdir(tmp_path)
    probs = problems_of(seed_text.replace(old, new, 1))
    assert any("call of \"__import__('os').system\" is not allowed" in p for p in probs), probs
    assert not (tmp_path / "pwned").exists()


def test_loading_uses_no_eval_exec_or_sympify(monkeypatch: pytest.MonkeyPatch) -> None:
    # sympy is no dependency; where some other package installed it, sympify is guarded too
    found = importlib.util.find_spec("sympy") is not None
    sympy: Any = importlib.import_module("sympy") if found else None

    calls: list[object] = []

    def guard(real: Any) -> Any:
        # Python's import machinery runs module code objects through exec: let those pass,
        # record anything else (source text, or code compiled from it).
        def checked(source: object, *args: object, **kwargs: object) -> object:
            if isinstance(source, (str, bytes)) or (
                hasattr(source, "co_filename") and not source.co_filename.endswith(".py")
            ):
                calls.append(source)
                raise AssertionError(f"eval/exec of {source!r}")
            return real(source, *args, **kwargs)

        return checked

    def no_sympify(*args: object, **kwargs: object) -> None:
        calls.append(args)
        raise AssertionError("sympify called")

    load_spec(SEED)  # warm up imports
    monkeypatch.setattr(builtins, "eval", guard(builtins.eval))
    monkeypatch.setattr(builtins, "exec", guard(builtins.exec))
    if sympy is not None:
        monkeypatch.setattr(sympy, "sympify", no_sympify)
        monkeypatch.setattr(sys.modules["sympy.core.sympify"], "sympify", no_sympify)
    for path in [SEED, *VALID]:
        load_spec(path)
    for name in INJECTIONS:
        with pytest.raises(SpecError):
            load_spec(DATA / "invalid" / f"{name}.yaml")
    assert calls == []


# --------------------------------------------------------------------------------------------
# The seed spec and the valid specs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", [SEED, *VALID], ids=lambda p: p.stem)
def test_valid_specs_load(path: Path) -> None:
    s = load_spec(path)
    assert s.n == len(s.doc.robot.links) >= 1
    assert s.setpoint.shape == (s.n,)
    assert np.all(np.isfinite(s.setpoint))
    per_link = 14 if s.doc.robot.convention == "dh" else None
    if per_link is not None:
        assert len(s.parameters) == 3 + per_link * s.n
    names = [p.name for p in s.parameters]
    assert len(set(names)) == len(names)
    assert all(isinstance(p, ParameterInfo) and isinstance(p.param, Param) for p in s.parameters)


def test_seed_spec(seed: RobotSpec) -> None:
    assert seed.n == 2
    assert seed.name == "seed_2link"
    np.testing.assert_allclose(seed.setpoint, [np.pi, 0.0], rtol=0, atol=1e-15)
    assert [p.name for p in seed.uncertain] == [
        "links[0].mass", "links[0].joint.stiffness", "links[0].joint.rotor_inertia",
        "links[1].mass", "links[1].joint.stiffness", "links[1].joint.rotor_inertia",
    ]
    k = seed.parameter("links[1].joint.stiffness")
    assert (k.nominal, k.min, k.max, k.rate, k.biased) == (0.5, 0.8, 1.2, 0.2, True)
    assert k.is_time_varying and k.is_uncertain
    assert k.midpoint == pytest.approx(1.0, rel=1e-15)
    j = seed.parameter("links[0].joint.rotor_inertia")
    assert (j.nominal, j.min, j.max) == (0.25, 0.5, 0.5)
    assert j.is_uncertain and not j.is_time_varying  # known to be off, not varying
    g = seed.parameter("gravity[0]")
    assert g.nominal == 1.0 and not g.is_uncertain
    assert seed.nominal_params()["links[0].com[0]"] == 0.5
    assert len(seed.parameters) == 3 + 2 * 15  # gravity, then per link 15 scalars
    assert seed.constants["a22"] == pytest.approx(1.2 * 0.5**2 + 1.0, rel=1e-15)
    with pytest.raises(KeyError):
        seed.parameter("links[2].mass")


def test_seed_needs_biased_flag(seed_text: str) -> None:
    """The paper's nominal K = 0.5 lies outside its range [0.8, 1.2]: only 'biased' allows it."""
    text = seed_text.replace("rate: 0.2, biased: true}", "rate: 0.2}")
    assert text.count("biased: true") == 2  # the rotor inertias keep theirs
    probs = problems_of(text)
    assert len(probs) == 2
    for i, p in enumerate(probs):
        assert f"robot.links[{i}].joint.stiffness.nominal: 0.5 lies outside [min, max] = " \
               "[0.8, 1.2]; set 'biased: true'" in p


def test_hash_is_the_files_sha256(seed: RobotSpec, tmp_path: Path) -> None:
    assert seed.sha256 == hashlib.sha256(SEED.read_bytes()).hexdigest()
    assert seed.path == str(SEED)
    # a change of a comment changes the hash but not the content
    other = tmp_path / "seed.yaml"
    other.write_bytes(SEED.read_bytes() + b"# trailing comment\n")
    s2 = load_spec(other)
    assert s2.sha256 == hashlib.sha256(other.read_bytes()).hexdigest() != seed.sha256
    assert s2.doc == seed.doc


def test_loading_is_deterministic(seed: RobotSpec, seed_text: str) -> None:
    again = load_spec(SEED)
    assert again.doc == seed.doc
    assert again.parameters == seed.parameters
    assert dict(again.constants) == dict(seed.constants)
    from_text = load_spec_text(seed_text, str(SEED))
    assert from_text.doc == seed.doc
    assert from_text.sha256 == seed.sha256  # the file is plain UTF-8


def test_parameter_roles_and_links(seed_text: str) -> None:
    """Each parameter carries its role and link (the stages read these, not the name): here
    with uncertain masses, stiffnesses, rotor inertias and gravity."""
    text = seed_text.replace("gravity: [1.0, 0.0, 0.0]",
                             "gravity: [{nominal: 1.0, min: 0.9, max: 1.1}, 0.0, 0.0]", 1)
    s = load_spec_text(text, "roles.yaml")
    assert [(p.name, p.role, p.link) for p in s.uncertain] == [
        ("gravity[0]", "gravity", None),
        ("links[0].mass", "mass", 0),
        ("links[0].joint.stiffness", "stiffness", 0),
        ("links[0].joint.rotor_inertia", "rotor_inertia", 0),
        ("links[1].mass", "mass", 1),
        ("links[1].joint.stiffness", "stiffness", 1),
        ("links[1].joint.rotor_inertia", "rotor_inertia", 1),
    ]
    assert s.parameter_info("links[1].com[0]").role == "com"
    assert s.parameter_info("links[0].inertia.zz").role == "inertia"
    assert s.parameter_info("links[1].joint.origin.xyz[0]").role == "length"
    assert s.parameter_info("links[1].mass") is s.uncertain[4]
    with pytest.raises(KeyError):
        s.parameter_info("links[2].mass")
    # what the stages derive from the roles: D and K depend on masses and stiffnesses only,
    # alpha's proof takes the masses as the parameters D is affine in
    from fjm_verify import assumption_constants
    from fjm_verify import brackets as br
    assert assumption_constants._d_k_names(s) == ["links[0].mass", "links[0].joint.stiffness",
                                    "links[1].mass", "links[1].joint.stiffness"]
    assert not assumption_constants.inertia_is_known(s)
    assert [p.name for p in s.uncertain if br._is_affine_in_d(p)] == ["links[0].mass",
                                                                     "links[1].mass"]
    # masses known: only the drive (K, J) and gravity are uncertain, so D is known
    known = load_spec_text(re.sub(r"mass: \{[^}]*\}", "mass: 1.0", text), "known.yaml")
    assert [p.role for p in known.uncertain] == ["gravity", *["stiffness", "rotor_inertia"] * 2]
    assert assumption_constants.inertia_is_known(known)


@pytest.mark.parametrize("path", [SEED, *VALID, *sorted((ROOT / "specs").glob("*.yaml"))],
                         ids=lambda p: p.stem)
def test_every_role_and_link_matches_the_spec_path(path: Path) -> None:
    expected = [("gravity", "gravity"), ("mass", "mass"), ("com", "com"),
                ("inertia", "inertia"), ("joint.dh.a", "length"), ("joint.dh.d", "length"),
                ("joint.origin.xyz", "length"), ("joint.stiffness", "stiffness"),
                ("joint.rotor_inertia", "rotor_inertia")]
    for p in load_spec(path).parameters:
        m = re.fullmatch(r"links\[(\d+)\]\.([a-z_.]+?)(\.[a-z]{2}|\[\d\])?", p.name)
        link, field = (int(m.group(1)), m.group(2)) if m else (None, p.name.split("[")[0])
        assert (p.link, p.role) == (link, dict(expected)[field]), p.name


def test_rp_arm_features() -> None:
    s = load_spec(DATA / "valid" / "rp_arm_origin_axis.yaml")
    turret, slide = s.doc.robot.links
    assert turret.joint.axis == [0.0, 0.0, 1.0]  # [0, 0, 2] normalised
    assert s.parameter("links[0].joint.rotor_inertia").nominal == 0.02  # YAML 1.2 float 2e-2
    assert s.doc.controller.eps1 == 0.01
    assert slide.inertia.zz.nominal == 1e-3
    assert slide.joint.stiffness == turret.joint.stiffness  # the alias
    assert slide.joint.type == "prismatic" and slide.joint.range == [0.0, 0.4]
    assert slide.joint.origin is not None and slide.joint.origin.rpy[0] == pytest.approx(
        -np.pi / 2, rel=1e-15)
    k = s.parameter("links[1].joint.stiffness")
    assert k.is_time_varying and k.variation is None and k.rate == 5.0
    np.testing.assert_allclose(s.setpoint, [np.pi / 4, 0.2], rtol=1e-15, atol=0)
    c = s.doc.controller
    assert c.Q1 is None and c.P1 is not None and len(c.P1) == 4
    assert isinstance(c.rho1, spec.NormPolynomial) and c.rho1.norm_polynomial == [1.0, 0.5, 0.1]
    assert isinstance(c.rho2, spec.RhoExpression)
    assert s.doc.verification.samples.scenarios == 8
    assert s.parameter("links[0].inertia.xy").min == -1e-3


def test_dh_and_origin_axis_forms_of_the_seed_arm(seed: RobotSpec) -> None:
    dh = load_spec(DATA / "valid" / "planar_2link_dh.yaml")
    assert [p.name for p in dh.uncertain] == [p.name for p in seed.uncertain]
    for a, b in zip(dh.uncertain, seed.uncertain, strict=True):
        assert a.param == b.param
    assert dh.parameter("links[0].joint.dh.a").nominal == 1.0
    assert dh.parameter("links[0].com[0]").nominal == -0.5  # lc1 - a1 in frame 1


def test_an_integer_beyond_pythons_string_limit_is_one_clear_problem(minimal_text: str
                                                                       ) -> None:
    text = minimal_text + "verification:\n  seed: " + "9" * 5000 + "\n"
    (msg,) = problems_of(text)
    assert "verification.seed" in msg and "an integer of 5000 digits" in msg
    assert "set_int_max_str_digits" not in msg
    # below Python's limit but beyond any float: refused at its field, not accepted (a
    # 400-digit seed ran) nor failed later (4300 digits: exit 3 in the gain search)
    for digits in (400, 4300):
        (msg,) = problems_of(minimal_text + "verification:\n  seed: " + "9" * digits + "\n")
        assert "verification.seed: number too large: 9999" in msg


def test_yaml_12_floats_and_timestamps(minimal_text: str) -> None:
    text = minimal_text.replace("eps1: 0.1", "eps1: 1e-1").replace("eps2: 0.1", "eps2: 1E-1")
    s = load_spec_text(text)
    assert s.doc.controller.eps1 == 0.1 == s.doc.controller.eps2
    probs = problems_of(minimal_text.replace("eps1: 0.1", "eps1: 2024-01-01"))
    assert probs == [f"x.yaml:{line_of(minimal_text, 'eps1: 0.1')}: controller.eps1: expected "
                     "a number, got '2024-01-01'"]


# --------------------------------------------------------------------------------------------
# Time variation
# --------------------------------------------------------------------------------------------


def with_mass(text: str, mass: str, horizon: float | None = None) -> str:
    out = text.replace("      mass: 1.0\n", f"      mass: {mass}\n")
    assert out != text
    if horizon is not None:
        out += f"verification:\n  horizon: {horizon}\n"
    return out


@pytest.mark.parametrize(
    ("mass", "horizon", "problem"),
    [
        ("{nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}", None, None),
        ("{nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.19}", None,
         "faster than rate 0.19"),
        ("{nominal: 1.0, min: 0.81, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}", None,
         "outside [min, max] = [0.81, 1.2]"),
        ("{nominal: 1.0, min: 0.8, max: 1.19, variation: 1 + 0.2*sin(t), rate: 0.2}", None,
         "outside [min, max] = [0.8, 1.19]"),
        ("{nominal: 1.0, min: 1.0, max: 1.1, variation: 1 + 0.01*t, rate: 0.01}", 10.0, None),
        ("{nominal: 1.0, min: 1.0, max: 1.1, variation: 1 + 0.01*t, rate: 0.01}", 20.0,
         "takes values in [1, 1.2] on [0, 20] s"),
        ("{nominal: 1.0, min: 0.9, max: 1.1, rate: 0.05}", None, None),
        ("{nominal: 1.0, min: 0.9, max: 1.1, time_varying: true}", None, "needs 'rate'"),
        ("{nominal: 1.0, min: 0.9, max: 1.1, variation: 1 + 0.1*cos(2*t)}", None, "needs 'rate'"),
        ("{nominal: 1.0, min: 0.9, max: 1.1, variation: '1.0', rate: 0.0}", None, None),
        # an excursion of 1e-10 s, between any two checked instants, with an honest rate:
        # the range proof refutes it at a point (the stiffness went negative there)
        ("{nominal: 1.0, min: 0.9, max: 1.1, variation: '1 + 0.09*sin(t) - 1.5*exp(-((t - 3)"
         "/1e-10)**2)', rate: 2e10}", None, "leaves [min, max] = [0.9, 1.1] at t = 2.9999999"),
        ("{nominal: 1.0, min: 0.9, max: 1.1, variation: '1 + 0.09*sin(t) + 0.02*exp(-((t - 1.5)"
         "/1e-10)**2)', rate: 2e10}", None, "leaves [min, max] = [0.9, 1.1] at t = 1.4999999"),
    ],
)
def test_time_variation(minimal_text: str, mass: str, horizon: float | None,
                        problem: str | None) -> None:
    text = with_mass(minimal_text, mass, horizon)
    if problem is None:
        p = load_spec_text(text).parameter("links[0].mass")
        assert p.is_time_varying and p.rate is not None
    else:
        (msg,) = problems_of(text)
        assert problem in msg
        assert f"x.yaml:{line_of(text, '      mass: ')}: robot.links[0].mass." in msg


def test_seed_variations_respect_their_bounds(seed: RobotSpec) -> None:
    """Independent of the loader's grid: a 10x denser one and the exact derivative."""
    horizon = seed.doc.verification.horizon
    t = np.linspace(0.0, horizon, 40001)
    varying = [p for p in seed.parameters if p.param.variation is not None]
    assert len(varying) == 4
    for info in varying:
        p = info.param
        e = expr.parse(p.variation or "", {"t"} | set(seed.constants))
        v = np.asarray(e({"t": t, **seed.constants}))
        assert v.min() >= p.min - 1e-12 and v.max() <= p.max + 1e-12, info.name
        assert p.variation == "1 + 0.2*sin(t)"
        assert np.abs(0.2 * np.cos(t)).max() <= (p.rate or 0.0) + 1e-12, info.name
        assert np.abs(np.gradient(v, t)).max() <= (p.rate or 0.0) * (1 + 1e-6), info.name


# --------------------------------------------------------------------------------------------
# Bounding-function expressions
# --------------------------------------------------------------------------------------------


def test_rho_variables() -> None:
    assert rho_variables(2, "rho1") == {"e1", "e2", "de1", "de2", "z1norm"}
    assert rho_variables(2, "rho2") == {"e1", "e2", "de1", "de2", "s1", "s2", "ds1", "ds2",
                                        "z1norm", "z2norm", "znorm"}
    assert len(rho_variables(7, "rho2")) == 4 * 7 + 3


def test_seed_rho1_uses_only_allowed_names(seed: RobotSpec) -> None:
    rho1 = seed.doc.controller.rho1
    assert isinstance(rho1, spec.RhoExpression)
    e = expr.parse(rho1.expression)
    assert e.names <= rho_variables(2, "rho1") | set(seed.constants)
    assert {"e1", "de1", "e2", "de2"} <= e.names
    env: dict[str, Any] = dict.fromkeys(rho_variables(2, "rho1"), 0.0)
    assert float(e({**env, **seed.constants})) > 0


@pytest.mark.parametrize(
    ("which", "expression", "problem"),
    [
        ("rho1", "1 + e1**2 + de1**2 + z1norm", None),
        ("rho1", "1 + znorm", "unknown name 'znorm': rho1 may use e1, de1, z1norm"),
        ("rho1", "1 + ds1", "unknown name 'ds1'"),
        ("rho1", "1 + e2", "unknown name 'e2'"),
        ("rho2", "1 + s1**2 + ds1**2 + z2norm + znorm + e1 * 0", None),
        ("rho2", "1 + t", "unknown name 't'"),
        ("rho2", "sqrt(e1)", "must be finite and >= 0"),
        ("rho2", "-1 + e1**2", "with every error variable = 0 it is -1"),
    ],
)
def test_rho_expression_checked_at_load(minimal_text: str, which: str, expression: str,
                                        problem: str | None) -> None:
    text = minimal_text.replace("  setpoint: [0.0]\n",
                                f"  setpoint: [0.0]\n  {which}: {{expression: '{expression}'}}\n")
    if problem is None:
        rho = getattr(load_spec_text(text).doc.controller, which)
        assert rho.expression == expression
    else:
        (msg,) = problems_of(text)
        assert f"controller.{which}.expression: " in msg and problem in msg, msg


def test_rho_may_use_constants(minimal_text: str) -> None:
    text = minimal_text.replace("controller:\n", "constants:\n  c0: 2.5\ncontroller:\n")
    text = text.replace("  setpoint: [0.0]\n",
                        "  setpoint: [0.0]\n  rho1: {expression: c0*z1norm}\n")
    assert load_spec_text(text).constants == {"c0": 2.5}


# --------------------------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------------------------


def spec_data(path: Path) -> Any:
    """The plain data the loader reads from a YAML file (YAML 1.2 floats included)."""
    data, _ = spec._compose(path.read_text(encoding="utf-8"), str(path))
    return data


def test_json_schema_structure() -> None:
    schema = json_schema()
    json.dumps(schema)  # serialisable
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["type"] == "object" and schema["additionalProperties"] is False
    assert {"format", "name", "robot", "controller"} <= set(schema["required"])
    defs = schema["$defs"]
    refs = re.findall(r'"\$ref": "#/\$defs/([^"]+)"', json.dumps(schema))
    assert refs and all(r in defs for r in refs)
    assert defs["Param"]["anyOf"][0] == {"type": "number"}
    assert defs["Param"]["anyOf"][1]["required"] == ["nominal", "min", "max"]
    for name, d in defs.items():
        if d.get("type") == "object":
            assert d.get("additionalProperties") is False, name  # unknown keys are errors
            for key, prop in d.get("properties", {}).items():
                target = prop.get("$ref", "").rsplit("/", 1)[-1]
                assert "description" in prop or "description" in defs.get(target, {}), (name, key)


def test_json_schema_validates_specs() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in [SEED, *VALID]:
        errors = list(validator.iter_errors(spec_data(path)))
        assert not errors, (path, [e.message for e in errors])

    data = spec_data(SEED)
    link = data["robot"]["links"][0]
    for mass in (2.0, 2, {"nominal": 1.0, "min": 0.9, "max": 1.1}):  # a number where a Param is
        variant = copy.deepcopy(data)
        variant["robot"]["links"][0]["mass"] = mass
        assert validator.is_valid(variant), mass
    assert isinstance(link["mass"], dict)
    for mutate in (
        lambda d: d["robot"]["links"][0].__setitem__("mass", "heavy"),
        lambda d: d["robot"]["links"][0].__setitem__("mass", {"nominal": 1.0, "maximum": 2.0}),
        lambda d: d.__setitem__("verfication", {}),
        lambda d: d["controller"].__setitem__("eps1", "150"),
        lambda d: d["robot"].pop("gravity"),
        lambda d: d["controller"].__setitem__("rho1", [1, 2]),
    ):
        variant = copy.deepcopy(data)
        mutate(variant)
        assert not validator.is_valid(variant)


# --------------------------------------------------------------------------------------------
# Documentation
# --------------------------------------------------------------------------------------------

MODELS = [spec.SpecDocument, spec.Robot, spec.Link, spec.Joint, spec.DH, spec.Origin,
          spec.Inertia, spec.Param, spec.Controller, spec.NormPolynomial, spec.RhoExpression,
          spec.Region, spec.InitialSet, spec.OperatingSet, spec.Verification, spec.Samples,
          spec.Brackets]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.__name__)
def test_every_field_is_documented(model: type) -> None:
    text = DOCS.read_text(encoding="utf-8")
    missing = [f for f in model.model_fields if f"`{f}`" not in text]  # type: ignore[attr-defined]
    assert not missing, f"{model.__name__} fields not in docs/spec-format.md: {missing}"


def test_docs_name_the_rho_variables_and_functions() -> None:
    text = DOCS.read_text(encoding="utf-8")
    for name in ["e1", "de1", "s1", "ds1", "z1norm", "z2norm", "znorm", "fjm-verify schema",
                 "biased", *expr.FUNCTIONS]:
        assert f"`{name}" in text, name


def test_a_jump_or_pole_between_the_checked_instants_is_found(minimal_text: str) -> None:
    # a pole 1e-7 s wide near t = 5: no instant of the grid lands on it
    text = minimal_text.replace(
        "      mass: 1.0",
        '      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: "1 + 1e-12/(t - 5.0000001)", '
        "rate: 100}")
    problems = problems_of(text)
    assert any("between the checked instants" in p or "not finite" in p for p in problems), \
        problems


def test_an_oscillation_that_aliases_every_fixed_step_is_caught(minimal_text: str) -> None:
    # 5e7 periods per second: a multiple of 1/1e-6, so a central difference of step 1e-6 s
    # reads zero; the exact derivative does not
    text = minimal_text.replace(
        "      mass: 1.0",
        '      mass: {nominal: 1.0, min: 0.9, max: 1.1, variation: "1 + 0.05*sin(1e8*pi*t)", '
        "rate: 150}")
    assert any("faster than rate 150" in p for p in problems_of(text))


@pytest.mark.parametrize(("old", "new", "field"), [
    ("L11: [1.0]", "L11: [1e12]", "controller.L11"),       # Hurwitz only in exact arithmetic
    ("L21: [2.0]", "L21: [1e-12]", "controller.L11"),
    ("Q2: [8.0, 8.0]", "Q2: [1e6, 1e-5]", "controller.Q2"),
    ("Q1: identity", "P1: [[1e6, 0], [0, 1e-5]]", "controller.P1"),
    # Q given: the solution P itself (a P of the wrong sign passes the relative residual)
    ("L11: [1.0]\n  L21: [2.0]", "L11: [1e8]\n  L21: [1.0]", "controller.L11"),
    ("L11: [1.0]\n  L21: [2.0]", "L11: [1e-8]\n  L21: [100.0]", "controller.L11"),
])
def test_gains_and_matrices_the_lyapunov_stage_refuses_are_refused_at_load(
        old: str, new: str, field: str) -> None:
    """Exit 2 with file:line and the field before any work (they were refused after the
    constants had run, with a message calling -1 '>= 0')."""
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    assert old in text
    with pytest.raises(SpecError) as info:
        load_spec_text(text.replace(old, new), "g.yaml")
    msg = str(info.value)
    assert re.search(rf"g\.yaml:\d+: {re.escape(field)}", msg), msg
    assert ">= 0" not in msg and "must be positive definite" not in msg


@pytest.mark.parametrize(("written", "why"), [
    ("1_000", "'_' separators"), ("010", "octal"), ("0b11", "binary"), ("1:30", "base-60")])
def test_yaml_11_numbers_that_yaml_12_reads_otherwise_are_refused(written: str, why: str
                                                                   ) -> None:
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    with pytest.raises(SpecError) as info:
        load_spec_text(text.replace("  eps1: 1.0", f"  eps1: {written}"), "y.yaml")
    assert re.search(rf"y\.yaml:\d+: controller\.eps1: '{re.escape(written)}' is a YAML 1\.1",
                     str(info.value)) and why in str(info.value)


@pytest.mark.parametrize(("written", "value"), [("0x10", 16.0), ("07", 7.0), ("1e3", 1000.0),
                                                ("+.5", 0.5), (".5", 0.5)])
def test_numbers_both_yaml_versions_agree_on_are_read(written: str, value: float) -> None:
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    spec = load_spec_text(text.replace("  eps1: 1.0", f"  eps1: {written}"), "y.yaml")
    assert float(spec.doc.controller.eps1) == value


def test_a_signed_number_with_a_leading_dot_is_a_number() -> None:
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    assert "setpoint: [0.5]" in text
    spec = load_spec_text(text.replace("setpoint: [0.5]", "setpoint: [-.5]"), "y.yaml")
    assert float(spec.setpoint[0]) == -0.5


def test_an_indefinite_matrix_is_called_indefinite() -> None:
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    with pytest.raises(SpecError) as info:
        load_spec_text(text.replace("Q1: identity", "P1: [[1.0, 2.0], [2.0, 1.0]]"), "y.yaml")
    assert "controller.P1: expected a positive definite matrix, got eigenvalues -1 .. 3 (not " \
        "positive definite)" in str(info.value)


def test_a_hostile_key_is_escaped_in_the_field_path(minimal_text: str) -> None:
    """A key holding terminal escapes (set the title, return the carriage, overwrite the line
    with 'FAKE: CERTIFIED') was printed raw in the field path of an exit-2 message."""
    key = r"bad\e]0;pwned\a\r\u202eFAKE: CERTIFIED"     # YAML escapes: ESC, BEL, CR, RLO
    text = minimal_text.replace("controller:\n", f'controller:\n  "{key}": 1\n', 1)
    assert text != minimal_text
    found = problems_of(text)
    assert found and all("\x1b" not in p and "\r" not in p and "\u202e" not in p
                         for p in found), found
    assert any("\\x1b]0;pwned" in p for p in found), found
