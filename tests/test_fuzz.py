"""Property-based fuzzing of every reader of outside input (Hypothesis, fixed seed).

Every input either loads or raises the project's own error type (``SpecError`` for a spec,
``ExpressionError`` for an expression, ``BaselineError`` for a certificate); any other
exception fails the test, and nothing in the input is ever executed. The default run keeps
the example counts small; the ``slow`` variants run many more.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fjm_verify import expr, gate
from fjm_verify.errors import ExpressionError, FjmError, SpecError
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.yaml")) + sorted((ROOT / "tests" / "data" / "valid")
                                                         .glob("*.yaml"))
TEXTS = [p.read_text(encoding="utf-8") for p in SPECS]
SENTINEL = "fjm_fuzz_executed"

#: Values a hostile user puts where a number, a string or a list belongs.
HOSTILE = [
    '!!bool "maybe"', '!!int ""', '!!float ""', "!!binary AAAA", "!!python/object:os.system",
    "!!timestamp 2001-12-14", "1e999", "-1e999", ".nan", ".inf", "-.inf", "1" + "0" * 400,
    "0x1F", "0o17", "1_000", "~", "null", "[]", "{}", "[[[[1]]]]", '""', "''", "yes", "no",
    "&a [*a]", "*undefined", "<<: {a: 1}", "!!str 1", "'1e3'", "1e-320", "-0.0",
    f"\"__import__('os').system('touch {SENTINEL}')\"", '"1/0"', '"10**400"', '"sin(t)**1e9"',
    '"e1 if e1 else 1"', '"[x for x in ()]"', '"(lambda: 1)()"', '"a.b"', '"x[0]"',
    "[0, 0, 1e308]", "[0, 0, 0]", "[1e-300, 0, 0]", "[.nan, 0, 1]", '"1 + 0.2*sin(1e6*t)"',
]

SCALAR = re.compile(r"(?<=: )[^\n#{}\[\],]+|(?<=\[)[^\n\[\],]+|(?<=, )[^\n\[\],{}]+")


@st.composite
def mutated_specs(draw: st.DrawFn) -> str:
    """A real spec with one to three scalar values replaced by hostile or random text."""
    text = draw(st.sampled_from(TEXTS))
    spans = [m.span() for m in SCALAR.finditer(text)]
    for _ in range(draw(st.integers(1, 3))):
        a, b = draw(st.sampled_from(spans))
        value = draw(st.one_of(st.sampled_from(HOSTILE),
                               st.text(st.characters(codec="utf-8"), max_size=12),
                               st.floats(allow_nan=True, allow_infinity=True).map(repr),
                               st.integers(-(10**400), 10**400).map(str)))
        text = text[:a] + value + text[b:]
        spans = [s for s in spans if s[1] <= a]  # earlier spans stay valid
        if not spans:
            break
    return text


def _loads_or_spec_error(text: str) -> None:
    try:
        load_spec_text(text, "fuzz.yaml")
    except SpecError as exc:
        assert str(exc).startswith("fuzz.yaml")


def _nothing_ran() -> None:
    assert not Path(SENTINEL).exists()


FAST = settings(max_examples=120, derandomize=True, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(max_examples=3000, derandomize=True, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@FAST
@given(mutated_specs())
def test_mutated_specs_load_or_raise_spec_error(text: str) -> None:
    _loads_or_spec_error(text)
    _nothing_ran()


@FAST
@given(st.text(st.characters(codec="utf-8"), max_size=300))
def test_arbitrary_text_loads_or_raises_spec_error(text: str) -> None:
    _loads_or_spec_error(text)


JSONISH = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers(-(10**30), 10**30)
    | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids,
                                                               max_size=4),
    max_leaves=30)


@FAST
@given(JSONISH.map(lambda v: json.dumps({"format": "fjm-verify/spec/1", "name": "x",
                                         "robot": v, "controller": v})))
def test_structured_garbage_loads_or_raises_spec_error(text: str) -> None:
    _loads_or_spec_error(text)  # JSON is YAML


EXPR_ALPHABET = st.sampled_from(list("0123456789.e+-*/() ,tzxa_") + [
    "sin(", "cos(", "exp(", "log(", "sqrt(", "abs(", "min(", "max(", "**", "pi", "e1", "de1",
    "1e308", "1e999", "9" * 400, "__import__", "os", ".system", "[", "]", "lambda", "if",
    "'", '"', "j", "@", "%", "//", "<<", "not ", " and ", "{", "}", ":"])


@FAST
@given(st.lists(EXPR_ALPHABET, max_size=40).map("".join))
def test_expressions_parse_or_raise_expression_error(text: str) -> None:
    import numpy as np

    try:
        e = expr.parse(text)
    except ExpressionError:
        return
    env = {name: np.linspace(-2.0, 2.0, 5) for name in e.names}
    value = np.asarray(e(env), dtype=float)  # numpy semantics: inf/nan, never an exception
    assert value.size in (1, 5)


def _certificate_texts() -> st.SearchStrategy[str]:
    from certs import make_cert

    base = make_cert().to_json()
    spans = [m.span() for m in re.finditer(r'(?<=: )[^,{}\[\]]+', base)]

    @st.composite
    def mutate(draw: st.DrawFn) -> str:
        a, b = draw(st.sampled_from(spans))
        value = draw(st.one_of(
            st.sampled_from(["1e999", "NaN", "-Infinity", "1" + "0" * 5000, "[" * 3000,
                             "{}", "[]", "null", '"x"', "true", "0", "-1"]),
            JSONISH.map(json.dumps)))
        return base[:a] + value + base[b:]

    return st.one_of(mutate(), JSONISH.map(json.dumps), st.text(max_size=200))


@FAST
@given(_certificate_texts())
def test_certificates_read_or_raise_baseline_error(tmp_path_factory: pytest.TempPathFactory,
                                                   text: str) -> None:
    p = tmp_path_factory.mktemp("cert") / "certificate.json"
    p.write_text(text, encoding="utf-8")
    try:
        cert = gate.load_certificate(p)
        gate.check_baseline(cert, "single_link_ct", str(p))
        decision = gate.compare(cert, cert, 0.0)
        gate.exit_code(cert.verdict, decision)
    except FjmError:
        pass


@pytest.mark.slow
@SLOW
@given(mutated_specs())
def test_many_mutated_specs_load_or_raise_spec_error(text: str) -> None:
    _loads_or_spec_error(text)
    _nothing_ran()


@pytest.mark.slow
@SLOW
@given(_certificate_texts())
def test_many_certificates_read_or_raise_baseline_error(
        tmp_path_factory: pytest.TempPathFactory, text: str) -> None:
    test_certificates_read_or_raise_baseline_error.hypothesis.inner_test(tmp_path_factory, text)
