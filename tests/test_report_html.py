"""The HTML and PDF certificates (fjm_verify/report/html.py, pdf.py, figures.py).

The inputs are real certificates in tests/gold/ (tests/gold/README.md): ``--quick`` runs of
specs/single_link_ct.yaml (certified) and specs/seed_2link.yaml (not certified), read as
:class:`~fjm_verify.results.Certificate`; a test that needs a variant makes one with
``model_copy(update=...)``.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest

from fjm_verify.report import ReportContext
from fjm_verify.report import figures as figs
from fjm_verify.report.html import render_html, write_html
from fjm_verify.report.view import build_view, evidence, num
from fjm_verify.results import Certificate

GOLD = Path(__file__).parent / "gold"
REGEN = os.environ.get("FJM_REGEN_GOLD") == "1"

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


def _load(name: str) -> Certificate:
    return Certificate.model_validate_json((GOLD / name).read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def certified() -> Certificate:
    return _load("certified.json")


@pytest.fixture(scope="module")
def not_certified() -> Certificate:
    return _load("not_certified.json")


@pytest.fixture(scope="module")
def html_certified(certified: Certificate) -> str:
    return render_html(certified)


@pytest.fixture(scope="module")
def html_not_certified(not_certified: Certificate) -> str:
    return render_html(not_certified)


@pytest.fixture(scope="module")
def pdf_not_certified(not_certified: Certificate) -> bytes:
    """The not-certified gold certificate's PDF, drawn and paged in this process."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report.pdf import render_pdf

    return render_pdf(not_certified)


def _with_check(cert: Certificate, index: int, **update: Any) -> Certificate:
    """``cert`` with ``checks[index]`` updated."""
    checks = list(cert.checks)
    checks[index] = checks[index].model_copy(update=update)
    return cert.model_copy(update={"checks": checks})


def _figures(cert: Certificate, **update: Any) -> Certificate:
    """``cert`` with its figures updated (``None`` removes one; drawing fewer is faster)."""
    assert cert.figures is not None
    return cert.model_copy(update={"figures": cert.figures.model_copy(update=update)})


def _only(cert: Certificate, *fields: str) -> Certificate:
    """``cert`` with only the figures ``fields`` (lambda_min_D is required, it stays)."""
    return _figures(cert, **{k: None for k in ("worst_z", "V", "violation", "comparison")
                             if k not in fields})


class Document(HTMLParser):
    """A strict reading of the HTML: nesting errors, ids, references, text by element id."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.tags: list[tuple[str, dict[str, str]]] = []
        self.ids: list[str] = []
        self.text: list[str] = []
        self.text_by_id: dict[str, list[str]] = {}
        self._id_stack: list[tuple[int, str]] = []
        self.in_style = False
        self.style = ""

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.append((tag, a))
        if "id" in a:
            self.ids.append(a["id"])
        if tag in VOID:
            return
        self.stack.append(tag)
        if "id" in a:
            self._id_stack.append((len(self.stack), a["id"]))
            self.text_by_id[a["id"]] = []
        self.in_style = tag == "style"

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.append((tag, a))
        if "id" in a:
            self.ids.append(a["id"])

    def handle_endtag(self, tag: str) -> None:
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            if tag in self.stack:
                while self.stack and self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()
        while self._id_stack and self._id_stack[-1][0] > len(self.stack):
            self._id_stack.pop()
        self.in_style = False

    def handle_data(self, data: str) -> None:
        if self.in_style:
            self.style += data
            return
        self.text.append(data)
        for _, ident in self._id_stack:
            self.text_by_id[ident].append(data)


def _parse(html: str) -> Document:
    doc = Document()
    doc.feed(html)
    doc.close()
    return doc


def _words(text: str) -> str:
    return " ".join(text.split())


# ---- the gold inputs are the certificates the pipeline writes ----------------------------------

def _key_paths(raw: Any, model: Any, prefix: str = "") -> tuple[set[str], set[str]]:
    """(paths of the keys of the JSON ``raw``, paths whose value is null), walking the
    validated ``model`` alongside to tell a model's fields (kept) from a mapping's data keys
    (parameter names, monitor names: written '*'). Below a sparse part (a witness, a signal, a
    scenario method, lambda_min(D): its keys say which alternative it is) only the part
    itself is recorded; an empty list counts as null, and the
    entries of a list of numbers or strings are data, not keys."""
    from pydantic import BaseModel

    from fjm_verify.results import LambdaMinD, ScenarioMethod, Signal, Witness

    paths: set[str] = set()
    nulls: set[str] = set()
    if isinstance(model, Witness | Signal | ScenarioMethod | LambdaMinD):
        return paths, nulls
    if isinstance(model, BaseModel):
        names = {f.alias or name: name for name, f in type(model).model_fields.items()}
        items = [(key, key, getattr(model, names[key])) for key in raw]
    elif isinstance(model, dict):
        items = [("*", key, model[key]) for key in raw]
    elif isinstance(model, list):
        items = [("[]", i, sub) for i, sub in enumerate(model)
                 if isinstance(sub, BaseModel | dict | list)]
    else:
        return paths, nulls
    for label, key, sub in items:
        path = f"{prefix}.{label}"
        paths.add(path)
        if raw[key] is None or raw[key] == []:
            nulls.add(path)
            continue
        p, n = _key_paths(raw[key], sub, path)
        paths |= p
        nulls |= n
    return paths, nulls


@pytest.fixture(scope="session")
def pipeline_json() -> str:
    """certificate.json as the pipeline writes it in this session (a small, fast run)."""
    from fjm_verify import load_spec
    from fjm_verify.pipeline import RunOptions, verify

    spec = load_spec(Path(__file__).resolve().parent.parent / "specs" / "single_link_ct.yaml")
    return verify(spec, RunOptions(quick=True, simulate=False)).to_json()


@pytest.mark.parametrize("which", ["certified", "not_certified"])
def test_gold_inputs_have_the_keys_the_pipeline_writes(which: str, pipeline_json: str) -> None:
    """A gold input is a certificate of the current schema (strict: an unknown or renamed key
    fails), and has every key a certificate of this pipeline has, and no other; parts that are
    null on one side (a stage that did not run) are compared only where both have them."""
    import json

    text = (GOLD / f"{which}.json").read_text(encoding="utf-8")
    gold = Certificate.model_validate_json(text)
    fresh = Certificate.model_validate_json(pipeline_json)
    gold_paths, gold_nulls = _key_paths(json.loads(text), gold)
    fresh_paths, fresh_nulls = _key_paths(json.loads(pipeline_json), fresh)
    nulls = gold_nulls | fresh_nulls

    def explained(path: str) -> bool:  # under a part that is null on one side
        return any(path.startswith(n + ".") for n in nulls)

    assert sorted(p for p in gold_paths - fresh_paths if not explained(p)) == []
    assert sorted(p for p in fresh_paths - gold_paths if not explained(p)) == []
    assert len(gold_paths & fresh_paths) > 200


def test_a_renamed_key_is_refused(certified: Certificate) -> None:
    import json

    from pydantic import ValidationError

    data = json.loads(certified.to_json())
    data["simulation"]["worst"]["ratio_to_dz"] = data["simulation"]["worst"].pop("ratio_to_d_z")
    with pytest.raises(ValidationError, match="ratio_to_dz"):
        Certificate.model_validate_json(json.dumps(data))


# ---- structure and content --------------------------------------------------------------------

@pytest.mark.parametrize("which", ["certified", "not_certified"])
def test_html_parses_and_shows_verdict_and_every_check(which: str, request: Any) -> None:
    cert: Certificate = request.getfixturevalue(which)
    doc = _parse(request.getfixturevalue(f"html_{which}"))
    assert doc.errors == []
    assert doc.stack == [], f"unclosed elements: {doc.stack}"
    banner = _words("".join(doc.text_by_id["verdict"]))
    assert banner.startswith("CERTIFIED" if cert.certified else "NOT CERTIFIED")
    if cert.failing:  # the failing checks, then the first failure's message
        assert "fails: " + ", ".join(c.id for c in cert.failing) in banner
        assert _words(cert.failing[0].message) in banner
    else:
        assert _words(cert.reason) in banner
    for chk in cert.checks:
        row = _words("".join(doc.text_by_id[f"check-{chk.id}"]))
        assert row.startswith(chk.id)
        assert ("holds" if chk.holds else "FAILS") in row
        assert chk.equation in row
        assert _words(chk.message) in row
    assert len(cert.checks) >= 8


def test_check_rows_show_value_limit_margin_and_witness(not_certified: Certificate,
                                                        html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    row = _words("".join(doc.text_by_id["check-assumption-2"]))
    chk = not_certified.checks[0]
    assert chk.id == "assumption-2" and chk.evidence == "proven"
    assert chk.value is not None and chk.limit is not None and chk.margin is not None
    assert f"{chk.value:.6g} < {chk.limit:.6g}" in row and "≈" not in row
    assert f"{chk.margin:.6g}".replace("-", "−") in row
    assert "proven" in row
    wq = not_certified.constants.rho_E1.witness.q
    assert wq is not None and f"Witness: q = ({num(wq[0], 4)}, " in row
    # a sampled estimate is marked as one
    estimate = not_certified.find("bounding-rho2")
    assert estimate is not None and estimate.evidence == "estimate"
    rho2 = _words("".join(doc.text_by_id["check-bounding-rho2"]))
    assert f"≈ {estimate.value:.6g}" in rho2 and "estimate" in rho2
    # a check that was not evaluated says so, with no number
    not_run = _words("".join(doc.text_by_id["check-bounding-rho1"]))
    assert "not run" in not_run and "—" in not_run


def test_evidence_classes() -> None:
    assert evidence("rigorous", False) == "exact"
    assert evidence("optimised", True) == "estimate"
    assert evidence("sampled") == "estimate"
    assert evidence("not run", True) == "not run"
    assert evidence("closed form + numpy re-check", None, rests_on_estimates=True) == "derived"
    assert evidence("closed form + numpy re-check", None, rests_on_estimates=False) == "exact"
    assert num(-0.0) == "0" and num(None) == "—" and num(float("inf")) == "∞"
    assert num(float("-inf")) == "−∞" and num(float("nan")) == "—"
    assert num(-1.5) == "−1.5" and num(True) == "yes" and num(3) == "3"


def test_infinite_numbers_show_as_infinity(not_certified: Certificate,
                                           html_not_certified: str) -> None:
    """certificate.json writes them as the string 'Infinity'; the page shows ∞."""
    sim = not_certified.simulation
    assert sim is not None and sim.d_z == float("inf")
    assert sim.baseline is not None and sim.baseline.robust.settling_time == float("inf")
    section = _words("".join(_parse(html_not_certified).text_by_id["simulation"]))
    assert "settling time ∞ s" in section
    assert "Infinity" not in section.split("All simulation data")[0]


def test_not_certified_shows_failures_and_repairs(not_certified: Certificate,
                                                  html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    section = _words("".join(doc.text_by_id["repairs"]))
    assert not_certified.failing
    for chk in not_certified.failing:
        assert chk.id in section
    assert len(not_certified.repairs) >= 2
    for r in not_certified.repairs:
        assert _words(r) in section
    assert not_certified.repair_nominal is not None
    for name, value in not_certified.repair_nominal.nominal.items():
        assert f"{name} = {value:.6g}" in section
    assert "do not ship" in _words("".join(doc.text_by_id["verdict"]))


def test_certified_has_no_repair_section_and_says_so(certified: Certificate,
                                                     html_certified: str) -> None:
    doc = _parse(html_certified)
    assert "repairs" not in doc.ids
    banner = _words("".join(doc.text_by_id["verdict"]))
    assert f"All {len(certified.checks)} checks hold" in banner
    assert certified.evidence_detail and f"evidence: {certified.evidence_detail}" in banner


def test_spec_lyapunov_bounding_and_reproducibility(not_certified: Certificate,
                                                    html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    spec = _words("".join(doc.text_by_id["spec"]))
    for name in not_certified.coverage.parameters:
        assert name in spec
    assert "outside range" in spec  # the seed's biased nominal stiffness
    assert "1 + 0.2*sin(t)" in spec
    for line in not_certified.coverage.configuration:
        assert line in spec
    lyap = _words("".join(doc.text_by_id["lyapunov"]))
    syn = not_certified.synthesis
    assert syn is not None and not hasattr(syn, "status")
    for value in (syn.gamma1, syn.gamma3, syn.R_z, syn.d_z):
        assert value is not None and f"{value:.6g}" in lyap
    assert f"{syn.P1[0][0]:.4g}" in lyap
    bounding = _words("".join(doc.text_by_id["bounding"]))
    assert not_certified.bounding is not None
    assert not_certified.bounding.rho2.rho.text in bounding
    repro = _words("".join(doc.text_by_id["reproducibility"]))
    prov = not_certified.provenance
    for value in (not_certified.spec.sha256, prov.command, prov.timestamp, prov.python,
                  *[v for v in prov.packages.values() if v], syn.solver.name):
        assert value in repro
    assert "optimal" in repro


def test_html_is_self_contained(html_certified: str) -> None:
    doc = _parse(html_certified)
    tags = {t for t, _ in doc.tags}
    assert not tags & {"script", "link", "img", "iframe", "object", "embed", "base", "form"}
    for tag, attrs in doc.tags:
        for key, value in attrs.items():
            if key.startswith("on"):
                pytest.fail(f"<{tag} {key}=...>: an event handler")
            if key in ("src", "href", "xlink:href", "action", "srcset", "poster"):
                assert value.startswith("#"), f"<{tag} {key}={value!r}>: not a fragment"
            if key not in ("xmlns", "xmlns:xlink"):
                assert "://" not in value, f"<{tag} {key}={value!r}>"
    css = doc.style
    assert "@import" not in css
    for ref in re.findall(r"url\(([^)]*)\)", html_certified):
        assert ref.startswith("#"), ref


def test_ids_unique_and_every_reference_resolves(html_certified: str) -> None:
    doc = _parse(html_certified)
    dupes = {i for i in doc.ids if doc.ids.count(i) > 1}
    assert dupes == set()
    ids = set(doc.ids)
    refs = set(re.findall(r'href="#([^"]+)"', html_certified))
    refs |= set(re.findall(r"url\(#([^)]+)\)", html_certified))
    assert refs, "the figures' clip paths and glyphs are referenced by id"
    assert refs - ids == set()


def test_html_escapes_certificate_text(not_certified: Certificate) -> None:
    cert = _with_check(not_certified, 0, message='x <script>alert(1)</script> & <b onclick="x()">')
    cert = cert.model_copy(update={"spec": cert.spec.model_copy(update={"name": "<i>name</i>"}),
                                   "figures": None})
    html = render_html(cert)
    doc = _parse(html)
    assert not {"script", "b", "i"} & {t for t, _ in doc.tags}
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<i>name</i>" not in html and "&lt;i&gt;name&lt;/i&gt;" in html


def test_figure_labels_from_the_certificate_cannot_inject_markup(
        certified: Certificate) -> None:
    assert certified.figures is not None and certified.figures.worst_z is not None
    worst = certified.figures.worst_z
    cases = [worst.cases[0].model_copy(update={"label": "--><script>alert(1)</script><!--"}),
             *worst.cases[1:]]
    cert = _figures(_only(certified, "worst_z"), worst_z=worst.model_copy(update={"cases": cases}))
    html = render_html(cert)
    doc = _parse(html)
    assert "script" not in {t for t, _ in doc.tags}
    assert "<!--" not in html.split("<body", 1)[1]
    assert "figure-worst-z" in doc.ids


def test_rendering_is_deterministic(not_certified: Certificate, html_not_certified: str) -> None:
    assert render_html(not_certified.model_copy(deep=True)) == html_not_certified


def test_reporter_interface(not_certified: Certificate, html_not_certified: str) -> None:
    from fjm_verify.report import render

    assert render("html", not_certified, ReportContext()) == html_not_certified


def test_stages_that_did_not_run_are_noted(not_certified: Certificate) -> None:
    cert = not_certified.model_copy(update={
        "checks": [], "bounding": None, "lyapunov": None, "synthesis": None,
        "gain_search": None, "simulation": None, "figures": None})
    doc = _parse(render_html(cert))
    assert doc.errors == []
    text = _words("".join(doc.text))
    assert "NOT CERTIFIED" in text
    assert "This certificate contains no checks." in text
    assert "Not computed: the certificate has no Lyapunov result." in text
    assert "Not computed: the certificate has no bounding-function verification." in text
    assert "Not computed: this certificate has no closed-loop simulation" in text
    assert text.count("not computed: no data in the certificate") == 7


def test_a_design_stage_that_did_not_run_says_why(certified: Certificate) -> None:
    from fjm_verify.results import NotRun

    why = "not run: condition (54) fails for the design as specified"
    cert = certified.model_copy(update={"synthesis": NotRun(status="not run", message=why)})
    doc = _parse(render_html(cert))
    design = _words("".join(doc.text_by_id["design-synthesis"]))
    assert f"Not available: {why}" in design
    lyap = _words("".join(doc.text_by_id["lyapunov"]))
    assert certified.lyapunov is not None and f"{certified.lyapunov.gamma3:.6g}" in lyap


def test_quick_and_skipped_simulation_are_never_silent(certified: Certificate,
                                                      html_certified: str) -> None:
    assert certified.quick and not certified.simulation_skipped
    banner = _words("".join(_parse(html_certified).text_by_id["verdict"]))
    assert "Not a release certificate" in banner and "Simulation not run" not in banner
    cert = certified.model_copy(update={"quick": False, "simulation_skipped": True})
    doc = _parse(render_html(cert))
    banner = _words("".join(doc.text_by_id["verdict"]))
    assert "Not a release certificate" not in banner
    assert "Simulation not run (--no-simulate)" in banner
    assert "no (--no-simulate)" in _words("".join(doc.text_by_id["reproducibility"]))


# ---- figures ----------------------------------------------------------------------------------

_ALL = {"comparison-link", "comparison-motor", "comparison-torque", "worst-z", "lyapunov-v",
        "violation", "lambda-min-d", "reaching-time"}


def test_every_figure_with_data_is_drawn_the_rest_noted(html_certified: str,
                                                        html_not_certified: str) -> None:
    doc = _parse(html_certified)
    assert {f"figure-{k}" for k in _ALL} <= set(doc.ids)
    assert html_certified.count('<figure class="plot"') == len(_ALL)
    cap = _words("".join(doc.text_by_id["figure-worst-z"]))
    assert "breaks the certificate" in cap and "Data: figures.worst_z." in cap
    # the seed's synthesised design reaches every ball at once: nothing to draw, and it says so
    doc = _parse(html_not_certified)
    assert html_not_certified.count('<figure class="plot"') == len(_ALL) - 1
    assert "figure-reaching-time" not in doc.ids
    notes = _words("".join(doc.text_by_id["figures"]))
    assert "Figures not drawn" in notes and "the reaching time of the synthesised design is 0" \
        in notes


def test_figures_without_data_are_noted(certified: Certificate) -> None:
    out = {f.key: f for f in figs.render_figures(_only(certified))}
    absent = {"comparison-link", "comparison-motor", "comparison-torque", "worst-z",
              "lyapunov-v", "violation"}
    assert {k for k, f in out.items() if f.svg is None} == absent
    assert all((out[k].note or "").startswith("not computed") for k in absent)


def test_figures_are_deterministic_and_carry_no_date(certified: Certificate,
                                                     html_certified: str) -> None:
    first = figs.render_figures(certified)
    drawn = [f for f in first if f.svg is not None]
    assert len(drawn) == len(_ALL)
    for f in drawn:  # the same bytes as in the document rendered before
        assert f.svg is not None and f.svg in html_certified
        assert f.svg.startswith("<svg ") and "<?xml" not in f.svg
        assert "<metadata" not in f.svg and "dc:date" not in f.svg
        assert f'id="fig-{f.key}-' in f.svg
        assert re.search(r'aria-label="[^"]+"', f.svg)


def test_pdf_figures_are_opaque_rgb_pngs_with_savefigs_pixels(certified: Certificate) -> None:
    """The PDF's figures: PNG without an alpha channel (WeasyPrint would split it into a
    mask, a second encode per figure), the pixels those of matplotlib's own PNG writer."""
    import io

    import matplotlib
    import numpy as np
    from PIL import Image

    drawn = [f for f in figs.render_figures(certified, png=True, svg=False) if f.png]
    assert len(drawn) == len(_ALL)
    spec = next(s for s in figs._specs() if s.key == drawn[0].key)
    with matplotlib.rc_context(figs._RC):  # type: ignore[arg-type]
        fig = spec.draw(figs._figure_data(certified.figures, spec.source), spec.key)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=figs.PRINT_DPI)
    reference = np.asarray(Image.open(buf))
    for f in drawn:
        img = Image.open(io.BytesIO(f.png or b""))
        assert img.format == "PNG" and img.mode == "RGB"
    ours = np.asarray(Image.open(io.BytesIO(drawn[0].png or b"")))
    assert reference.shape[:2] == ours.shape[:2] and (reference[..., 3] == 255).all()
    assert (reference[..., :3] == ours).all()


def test_figures_drawn_ahead_are_taken_only_for_the_same_data(certified: Certificate,
                                                               monkeypatch: pytest.MonkeyPatch
                                                               ) -> None:
    """figures.draw_ahead (the worker's comparison and lambda_min(D) figures, drawn before
    the certificate exists): render_figures takes them for a PNG-only drawing of the same
    data, the same pixels as a fresh drawing; for other data, or with the SVG asked for, it
    draws."""
    monkeypatch.setattr(figs, "_AHEAD", {})
    keys = figs.ahead_keys()
    assert keys == ["comparison-link", "comparison-motor", "comparison-torque",
                    "lambda-min-d"]
    assert certified.figures is not None and certified.figures.comparison is not None
    fresh = figs.render_figures(certified, png=True, svg=False, keys=keys)
    for source in figs.AHEAD:
        figs.draw_ahead(source, getattr(certified.figures, source.split(".")[1]).model_dump())
    taken = figs.render_figures(certified, png=True, svg=False, keys=keys)
    assert all(any(f is g for g in figs._AHEAD.values()) for f in taken)
    assert [f.png for f in taken] == [f.png for f in fresh] and all(f.png for f in taken)
    both = figs.render_figures(certified, png=True, svg=True, keys=keys)
    assert not any(f is g for f in both for g in figs._AHEAD.values())
    other = certified.figures.comparison.model_copy(update={"scenario": "another"})
    changed = certified.model_copy(update={"figures": certified.figures.model_copy(
        update={"comparison": other})})
    again = figs.render_figures(changed, png=True, svg=False, keys=keys)
    assert [any(f is g for g in figs._AHEAD.values()) for f in again] == [
        False, False, False, True]


def test_the_pdfs_html_leaves_the_screen_only_tree_out(certified: Certificate,
                                                       html_certified: str) -> None:
    """The simulation tree is for the screen; the PDF's HTML omits it (WeasyPrint would style
    its elements, about half the document's, only to hide them) and says where it is."""
    printed = render_html(certified, figs.render_figures(certified, png=True, svg=False),
                          raster=True)
    assert "All simulation data" in html_certified and '<dl class="tree">' in html_certified
    assert "All simulation data" not in printed and '<dl class="tree">' not in printed
    assert "is in certificate.json, section" in printed


def test_figures_use_the_data(certified: Certificate) -> None:
    """Changing the data changes the drawing; the guarantee lines follow d_z."""
    small = _only(certified, "worst_z", "violation")
    assert small.figures is not None and small.figures.worst_z is not None
    base = {f.key: f.svg for f in figs.render_figures(small)}
    cert = _figures(small, worst_z=small.figures.worst_z.model_copy(update={"d_z": 1000.0}),
                    lambda_min_D=small.figures.lambda_min_D.model_copy(update={"alpha": 0.3}))
    changed = {f.key: f.svg for f in figs.render_figures(cert)}
    assert base["worst-z"] is not None and base["lambda-min-d"] is not None
    assert changed["worst-z"] != base["worst-z"]
    assert changed["lambda-min-d"] != base["lambda-min-d"]
    assert changed["violation"] == base["violation"]


def _inconsistent(cert: Certificate, field: str) -> Certificate:
    """``cert`` with figure ``field`` made inconsistent (series of different lengths)."""
    f = cert.figures
    assert f is not None and f.worst_z is not None and f.comparison is not None \
        and f.violation is not None
    if field == "worst_z":
        case = f.worst_z.cases[0].model_copy(update={"z_norm": [1.0, 2.0]})
        part: Any = f.worst_z.model_copy(update={"cases": [case, *f.worst_z.cases[1:]]})
    elif field == "comparison":
        robust = f.comparison.robust.model_copy(update={"u": [[1.0, 2.0]]})
        part = f.comparison.model_copy(update={"robust": robust})
    elif field == "violation":
        part = f.violation.model_copy(update={"methods": ["vertex"]})
    else:
        part = f.lambda_min_D.model_copy(update={"q": None, "samples": None})
    return _figures(_only(cert, field), **{field: part})


@pytest.mark.parametrize(("field", "expected"), [
    ("worst_z", "figures.worst_z.cases[0]: 2 values for 101 times"),
    ("comparison", "figures.comparison.robust.u: 2 values per joint for"),
    ("violation", "figures.violation: 1 methods for"),
    ("lambda_min_D", "figures.lambda_min_D: needs either q/min/max or samples"),
])
def test_inconsistent_figure_data_gives_a_note(certified: Certificate, field: str,
                                               expected: str) -> None:
    notes = [f.note or "" for f in figs.render_figures(_inconsistent(certified, field))
             if f.source == f"figures.{field}"]
    bad = [n for n in notes if "malformed data" in n]
    assert bad and all(expected in n for n in bad)
    if field == "comparison":  # only the torque figure needs u; the other two still draw
        assert len(bad) == 1 and len(notes) == 3


def test_lambda_min_d_histogram_and_diverged_scenarios(certified: Certificate) -> None:
    from fjm_verify.results import LambdaMinD

    cert = _only(certified, "violation")
    assert cert.figures is not None and cert.figures.violation is not None
    violation = cert.figures.violation
    values = [None, None, None, *violation.values[3:]]
    cert = _figures(cert, violation=violation.model_copy(update={"values": values}),
                    lambda_min_D=LambdaMinD(samples=[0.5 + 0.01 * k for k in range(100)],
                                            alpha=0.5))
    out = {f.key: f for f in figs.render_figures(cert)}
    assert out["lambda-min-d"].svg is not None
    assert out["violation"].svg is not None
    # every scenario far below the limit: the axis says so instead of drawing it
    assert cert.figures is not None and cert.figures.violation is not None
    far = _figures(cert, violation=cert.figures.violation.model_copy(update={"limit": 1e6}))
    off_axis = {f.key: f for f in figs.render_figures(far)}["violation"].svg
    assert off_axis is not None and off_axis != out["violation"].svg
    view = build_view(cert)
    assert [f.key for f in view["figures"] if f.svg] == ["violation", "lambda-min-d",
                                                         "reaching-time"]


def test_reaching_time_figure_drawn_when_non_trivial(not_certified: Certificate) -> None:
    from fjm_verify.results import ReachingCurve

    assert not_certified.lyapunov is not None
    d = [300.0 + 10.0 * k for k in range(20)]
    curve = ReachingCurve(r0=500.0, d=d, T_58=[40.0 - k for k in range(20)],
                          T_comparison=[20.0 - 0.5 * k for k in range(20)], T_joint=[])
    cert = not_certified.model_copy(update={"lyapunov": not_certified.lyapunov.model_copy(
        update={"curve": curve, "d_z": 294.0})})
    out = {f.key: f for f in figs.render_figures(cert)}
    assert out["reaching-time"].svg is not None and out["reaching-time"].note is None


# ---- gold file --------------------------------------------------------------------------------

_TIMESTAMP = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(?:\.\d+)?(?:[+-]\d\d:\d\d|Z)?")
_VERSION = re.compile(r"\b\d+\.\d+\.\d+(?:[.\-+]?[A-Za-z0-9]+)*\b")
_SVG = re.compile(r'(<svg role="img" aria-label="[^"]*")[^>]*>.*?</svg>', re.S)


def scrub(html: str, cert: Certificate) -> str:
    """The HTML without what changes between runs and machines: timestamps, versions (tool,
    python, packages, solvers), the platform string, and the SVG drawings (their bytes follow
    matplotlib's version; the figures have tests of their own)."""
    for value in (cert.provenance.platform, cert.provenance.python):
        if value:
            html = html.replace(value, "<SCRUBBED>")
    html = _TIMESTAMP.sub("<TIMESTAMP>", html)
    html = _VERSION.sub("<VERSION>", html)
    return _SVG.sub(lambda m: m.group(1) + ">[figure]</svg>", html)


@pytest.mark.parametrize("which", ["certified", "not_certified"])
def test_gold(which: str, request: Any) -> None:
    cert = request.getfixturevalue(which)
    html = scrub(request.getfixturevalue(f"html_{which}"), cert)
    gold = GOLD / f"{which}.html"
    if REGEN:
        gold.write_text(html, encoding="utf-8")
        pytest.skip(f"regenerated {gold}")
    assert gold.exists(), f"{gold} missing: FJM_REGEN_GOLD=1 python -m pytest {__file__}"
    expected = gold.read_text(encoding="utf-8")
    if html != expected:
        import difflib

        diff = "".join(list(difflib.unified_diff(expected.splitlines(True),
                                                 html.splitlines(True), "gold", "now"))[:80])
        pytest.fail(f"{gold.name} differs (regenerate with FJM_REGEN_GOLD=1 if intended):\n"
                    + diff)


def test_scrub_removes_what_varies(not_certified: Certificate,
                                   html_not_certified: str) -> None:
    prov = not_certified.provenance
    other = prov.model_copy(update={
        "timestamp": "2031-01-02T03:04:05+00:00", "python": "3.12.9",
        "platform": "Linux-9.9-other", "packages": {**prov.packages, "numpy": "9.8.7"}})
    cert = not_certified.model_copy(update={"provenance": other})
    assert scrub(render_html(cert), cert) == scrub(html_not_certified, not_certified)
    cert = _with_check(cert, 0, message="a different finding")
    assert scrub(render_html(cert), cert) != scrub(html_not_certified, not_certified)


# ---- files, PDF, browser ----------------------------------------------------------------------

def test_write_html_is_atomic_and_reports_errors(tmp_path: Path,
                                                 not_certified: Certificate) -> None:
    from fjm_verify.report.github import OutputError

    out = write_html(not_certified, tmp_path / "sub" / "certificate.html")
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert not list(tmp_path.rglob("*.tmp"))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="cannot write"):
        write_html(not_certified, blocker / "certificate.html")


@pytest.fixture(scope="module")
def paged_certified(html_certified: str) -> Any:
    """The certified fixture laid out in pages once (weasyprint.Document)."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint (pip install "
                                             "weasyprint)")
    from fjm_verify.report.pdf import layout

    return layout(html_certified)


@pytest.fixture(scope="module")
def pdf_certified(tmp_path_factory: Any, paged_certified: Any) -> Path:
    path = tmp_path_factory.mktemp("pdf") / "certificate.pdf"
    path.write_bytes(paged_certified.write_pdf())
    return path


def _pdf_pages(path: Path) -> list[str]:
    try:
        from pypdf import PdfReader
    except ImportError:
        if shutil.which("pdftotext") is None:
            pytest.skip("neither pypdf nor pdftotext is installed")
        out = subprocess.run(["pdftotext", "-layout", str(path), "-"], capture_output=True,
                             text=True, check=True, timeout=60).stdout
        return out.split("\f")[:-1] if out.endswith("\f") else out.split("\f")
    return [p.extract_text() or "" for p in PdfReader(str(path)).pages]


def test_pdf_text_has_verdict_checks_and_page_furniture(pdf_certified: Path,
                                                        certified: Certificate) -> None:
    pages = _pdf_pages(pdf_certified)
    assert len(pages) >= 4
    text = "\n".join(pages)
    assert "CERTIFIED" in pages[0]
    for chk in certified.checks:
        assert chk.id in text, chk.id
    for k, page in enumerate(pages, start=1):
        assert certified.spec.name in page, f"page {k}: no spec name in the header"
        assert "CERTIFIED" in page, f"page {k}: no verdict in the header"
        assert f"page {k} of {len(pages)}" in page


def test_pdf_not_certified_verdict(tmp_path: Path, not_certified: Certificate,
                                   html_not_certified: str) -> None:
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report.pdf import write_pdf

    pages = _pdf_pages(write_pdf(not_certified, tmp_path / "c.pdf", html=html_not_certified))
    assert all("NOT CERTIFIED" in p for p in pages)
    text = "\n".join(pages)
    for chk in not_certified.checks:
        assert chk.id in text


def test_pdf_never_splits_a_figure_or_a_check(paged_certified: Any) -> None:
    doc = paged_certified
    seen: dict[int, set[int]] = {}
    names: dict[int, str] = {}
    for number, page in enumerate(doc.pages):
        box = getattr(page, "_page_box", None)
        if box is None:
            pytest.skip("this WeasyPrint exposes no page boxes")
        for b in box.descendants():
            el = getattr(b, "element", None)
            if el is None:
                continue
            cls = el.get("class") or ""
            if el.tag in ("figure", "tbody") and (el.get("id") or "").startswith(
                    ("figure-", "check-")) or (el.tag == "table" and cls in (
                        "kv", "matrix", "solvers", "packages", "designs")):
                seen.setdefault(id(el), set()).add(number)
                names[id(el)] = el.get("id") or f"table.{cls}"
    assert len(seen) > 20
    split = sorted(names[k] for k, pages in seen.items() if len(pages) > 1)
    assert split == []


def test_pdf_reporter_lays_out_the_given_html_and_says_so(not_certified: Certificate) -> None:
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report import render

    said: list[str] = []
    html = "<!DOCTYPE html><html><body><p>the given page</p></body></html>"
    pdf = render("pdf", not_certified, ReportContext(html=html, progress=said.append))
    assert isinstance(pdf, bytes) and pdf.startswith(b"%PDF")
    assert said == ["report: paging the certificate to PDF (WeasyPrint)"]  # no HTML rendered


def test_pdf_refuses_external_resources(caplog: Any, not_certified: Certificate) -> None:
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report.pdf import render_pdf

    html = ('<!DOCTYPE html><html><body><p>x</p><img src="http://127.0.0.1:9/x.png" alt="x">'
            '<svg width="10" height="10"><rect style="fill: #ff0000" width="5" height="5"/>'
            "</svg></body></html>")
    with caplog.at_level("WARNING", logger="weasyprint"):
        assert render_pdf(not_certified, html=html).startswith(b"%PDF")  # not fetched
    messages = [r.getMessage() for r in caplog.records]
    assert any("refused to fetch 'http://127.0.0.1:9/x.png'" in m for m in messages)
    assert not any("unknown property" in m for m in messages)  # SVG styles: not noise


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def test_chromium_renders_the_page_without_errors(tmp_path: Path, html_certified: str) -> None:
    browser = _chromium()
    if browser is None:
        pytest.skip("headless Chromium is not installed (Debian package 'chromium'; .ci/run "
                    "installs it)")
    from PIL import Image

    page = tmp_path / "certificate.html"
    page.write_text(html_certified, encoding="utf-8")
    png = tmp_path / "shot.png"
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", "--host-resolver-rules=MAP * ~NOTFOUND",
           f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
           f"--screenshot={png}", "--window-size=1280,2000", page.as_uri()]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    console = [line for line in run.stderr.splitlines() if ":CONSOLE" in line
               or "Uncaught" in line or "net::ERR" in line]
    assert console == []
    img = Image.open(png).convert("RGB")
    assert img.size == (1280, 2000)
    small = img.resize((128, 200))
    pixels = [small.getpixel((x, y)) for y in range(small.height) for x in range(small.width)]
    ink = sum(1 for p in pixels if sum(p) < 600)
    assert ink > 0.03 * len(pixels), "the page looks blank"
    # The green verdict banner is near the top: its border colour (#1e6b34) must be there.
    top = img.crop((0, 0, 1280, 500)).tobytes()
    green = sum(1 for k in range(0, len(top), 3) if abs(top[k] - 0x1e) < 30
                and abs(top[k + 1] - 0x6b) < 30 and abs(top[k + 2] - 0x34) < 30)
    assert green > 500, "no verdict banner in the first screen"


def test_a_violation_figure_whose_values_are_all_zero_is_drawn(certified: Certificate) -> None:
    """Every scenario unresolved (score 0) with a positive limit: once a division by zero
    (found by a sweep)."""
    cert = _only(certified, "violation")
    assert cert.figures is not None and cert.figures.violation is not None
    v = cert.figures.violation
    zero = _figures(cert, violation=v.model_copy(update={
        "values": [0.0] * 4, "methods": ["vertex"] * 4, "limit": 1.0}))
    drawn = {f.key: f for f in figs.render_figures(zero)}["violation"]
    assert drawn.svg and drawn.note is None


def test_the_pdf_workers_warm_up_changes_no_byte_of_the_pdf() -> None:
    """report.pdf.warm_up (the run's worker calls it while idle) only fills caches: the same
    certificate's PDF from a fresh process, with and without the warm-up first, byte for
    byte (each in its own interpreter, so the cold one is really cold)."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    script = ("import sys; from pathlib import Path\n"
              "from fjm_verify.results import Certificate\n"
              "from fjm_verify.report import pdf\n"
              "cert = Certificate.model_validate_json(Path(sys.argv[1]).read_text('utf-8'))\n"
              "if sys.argv[2] == 'warm':\n    pdf.warm_up()\n"
              "sys.stdout.buffer.write(pdf.pdf_document(cert))\n")
    out = [subprocess.run([sys.executable, "-c", script, str(GOLD / "not_certified.json"), how],
                          capture_output=True, check=True, timeout=300).stdout
           for how in ("cold", "warm")]
    assert out[0].startswith(b"%PDF") and out[0] == out[1]



def test_a_pdf_paged_in_a_worker_with_half_its_figures_drawn_here_is_the_same_pdf(
        not_certified: Certificate, pdf_not_certified: bytes,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The CLI's PDF: a worker draws some figures and pages the PDF, this process draws the
    others (report.pdf.pdf_share) and sends each as it is drawn, while the worker parses
    the document; the bytes are those of the PDF drawn and paged in one process."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify import background
    from fjm_verify.report import pdf

    cert = not_certified
    share = pdf.pdf_share(cert)
    drawn = {f.key for f in figs.render_figures(cert, svg=False) if f.note is None}
    assert drawn & set(share) and drawn - set(share), "both processes draw figures"
    alone = pdf_not_certified
    monkeypatch.setenv("FJM_VERIFY_JOBS", "2")
    try:
        assert background.start()
        job = background.Pending.later(pdf.pdf_document)
        job.submit(cert, share)
        figs.render_figures(cert, png=True, svg=True, keys=share,
                            on_png=lambda f: job.send(f"figure:{f.key}", f))
        assert job.in_worker             # sent to the worker, not computed here
        assert job.result() == alone
    finally:
        background.stop()


def test_the_print_html_given_as_it_is_has_its_figures_drawn_on_demand(
        not_certified: Certificate, pdf_not_certified: bytes) -> None:
    """render_pdf(cert, html=...) with the print HTML, which refers to its figures: they
    are drawn as WeasyPrint asks for them, the same bytes as a PDF drawn in one go."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report import pdf

    drawn = figs.render_figures(not_certified, png=True, svg=False)
    printed = render_html(not_certified, drawn, raster=True)
    assert printed.count('src="fjm-figure:') == sum(1 for f in drawn if f.png) > 0
    assert pdf.render_pdf(not_certified, html=printed) == pdf_not_certified


def test_a_figure_the_parent_never_sends_fails_the_pdf_job_after_one_wait(
        not_certified: Certificate, monkeypatch: pytest.MonkeyPatch) -> None:
    """The worker's PDF job waits once for each figure of the parent's; one that does not
    come fails the job (the parent then pages the PDF itself) instead of WeasyPrint laying
    the document out without it."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify import background
    from fjm_verify.report import pdf

    share = pdf.pdf_share(not_certified)
    asked: list[str] = []

    def never(key: str) -> Any:
        asked.append(key)
        raise LookupError(f"{key}: not sent")

    monkeypatch.setattr(background, "receive", never)
    with pytest.raises(LookupError, match="not sent"):
        pdf.pdf_document(not_certified, share)
    assert sorted(asked) == sorted(f"figure:{k}" for k in share)


def test_a_figure_that_arrives_not_as_promised_gives_the_pdf_of_one_process(
        not_certified: Certificate, monkeypatch: pytest.MonkeyPatch) -> None:
    """The worker's PDF lays its document out with the parent's figures promised; when one
    arrives undrawn after all (its data only fail when drawn), the document is redone: the
    same bytes as one process's PDF, whose figure shows the note."""
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify import background
    from fjm_verify.report import pdf

    share = pdf.pdf_share(not_certified)
    planned = [f for f in figs.promised(not_certified, share) if f.pending]
    assert planned and all(f.png is None and f.width_in == figs.WIDTH for f in planned)
    broken = planned[0].key
    real = figs._drawn_in_two

    def fails(s: Any, arg: Any, png: bool, svg: bool, on_png: Any) -> Any:
        if s.key == broken:
            s = dataclasses.replace(s, draw=lambda data, key: (_ for _ in ()).throw(
                figs.FigureDataError("nothing finite")))
        return real(s, arg, png, svg, on_png)

    monkeypatch.setattr(figs, "_drawn_in_two", fails)
    alone = pdf.render_pdf(not_certified)
    assert b"nothing finite" not in alone      # compressed; the note is checked below
    sent: dict[str, Any] = {}
    figs.render_figures(not_certified, png=True, svg=False, keys=share,
                        on_png=lambda f: sent.__setitem__(f"figure:{f.key}", f))
    assert sent[f"figure:{broken}"].note == "not drawn: malformed data: nothing finite"
    monkeypatch.setattr(background, "receive", sent.__getitem__)
    assert pdf.pdf_document(not_certified, share) == alone
    text = render_html(not_certified, figs.render_figures(not_certified, png=True, svg=False),
                       raster=True)
    assert "nothing finite" in text and f'src="fjm-figure:{broken}"' not in text
