"""The HTML and PDF certificates (fjm_verify/report/html.py, pdf.py, figures.py).

Fixtures are TEST FIXTURE certificates in tests/gold/ (tests/gold/README.md): a real
certificate of specs/seed_2link.yaml with synthetic figure data, and a certified variant with
every section and figure filled by synthetic curves.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest

from fjm_verify.report import figures as figs
from fjm_verify.report.html import build_view, evidence, num, render_html, write_html

GOLD = Path(__file__).parent / "gold"
REGEN = os.environ.get("FJM_REGEN_GOLD") == "1"

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


def _load(name: str) -> dict[str, Any]:
    return json.loads((GOLD / name).read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def certified() -> dict[str, Any]:
    return _load("fixture_certified.json")


@pytest.fixture(scope="module")
def not_certified() -> dict[str, Any]:
    return _load("fixture_not_certified.json")


@pytest.fixture(scope="module")
def html_certified(certified: dict[str, Any]) -> str:
    return render_html(certified)


@pytest.fixture(scope="module")
def html_not_certified(not_certified: dict[str, Any]) -> str:
    return render_html(not_certified)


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


# ---- structure and content --------------------------------------------------------------------

@pytest.mark.parametrize("which", ["certified", "not_certified"])
def test_html_parses_and_shows_verdict_and_every_check(which: str, request: Any) -> None:
    cert = request.getfixturevalue(which)
    doc = _parse(request.getfixturevalue(f"html_{which}"))
    assert doc.errors == []
    assert doc.stack == [], f"unclosed elements: {doc.stack}"
    banner = _words("".join(doc.text_by_id["verdict"]))
    word = "CERTIFIED" if cert["verdict"] == "certified" else "NOT CERTIFIED"
    assert banner.startswith(word)
    assert _words(cert["reason"].split(" - ")[0]) in banner
    for chk in cert["checks"]:
        row = _words("".join(doc.text_by_id[f"check-{chk['id']}"]))
        assert row.startswith(chk["id"])
        assert ("holds" if chk["holds"] else "FAILS") in row
        assert chk["equation"] in row
        assert _words(chk["message"]) in row
    assert len(cert["checks"]) >= 7


def test_check_rows_show_value_limit_margin_and_witness(not_certified: dict[str, Any],
                                                        html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    row = _words("".join(doc.text_by_id["check-assumption-2"]))
    chk = not_certified["checks"][0]
    assert chk["id"] == "assumption-2"
    assert f"≈ {chk['value']:.6g}" in row  # an optimised estimate, marked as such
    assert f"< {chk['limit']:.6g}" in row
    assert f"{chk['margin']:.6g}".replace("-", "−") in row
    assert "estimate" in row
    wq = not_certified["constants"]["rho_E1"]["witness"]["q"]
    assert f"q = ({wq[0]:.4g}, " in row
    rigorous = _words("".join(doc.text_by_id["check-assumption-3"]))
    assert "≈" not in rigorous and "exact" in rigorous


def test_evidence_classes() -> None:
    assert evidence("rigorous", False) == "exact"
    assert evidence("optimised", True) == "estimate"
    assert evidence("sampled") == "estimate"
    assert evidence("not run", True) == "not run"
    assert evidence("closed form + numpy re-check", None, rests_on_estimates=True) == "derived"
    assert evidence("closed form + numpy re-check", None, rests_on_estimates=False) == "exact"
    assert num(-0.0) == "0" and num(None) == "—" and num(float("inf")) == "∞"
    assert num(-1.5) == "−1.5" and num(True) == "yes" and num(3) == "3"


def test_not_certified_shows_failures_and_repairs(not_certified: dict[str, Any],
                                                  html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    section = _words("".join(doc.text_by_id["repairs"]))
    failing = [c for c in not_certified["checks"] if not c["holds"]]
    assert failing
    for chk in failing:
        assert chk["id"] in section
    assert len(not_certified["repairs"]) >= 2
    for r in not_certified["repairs"]:
        assert _words(r) in section
    nominal = not_certified["repair_nominal"]["nominal"]
    for name, value in nominal.items():
        assert f"{name} = {value:.6g}" in section
    assert "do not ship" in _words("".join(doc.text_by_id["verdict"]))


def test_certified_has_no_repair_section_and_says_so(html_certified: str) -> None:
    doc = _parse(html_certified)
    assert "repairs" not in doc.ids
    banner = _words("".join(doc.text_by_id["verdict"]))
    assert "All 8 checks hold" in banner


def test_spec_lyapunov_bounding_and_reproducibility(not_certified: dict[str, Any],
                                                    html_not_certified: str) -> None:
    doc = _parse(html_not_certified)
    spec = _words("".join(doc.text_by_id["spec"]))
    for name in not_certified["coverage"]["parameters"]:
        assert name in spec
    assert "outside range" in spec  # the seed's biased nominal stiffness
    assert "1 + 0.2*sin(t)" in spec
    for line in not_certified["coverage"]["configuration"]:
        assert line in spec
    lyap = _words("".join(doc.text_by_id["lyapunov"]))
    syn = not_certified["synthesis"]
    for key in ("gamma1", "gamma3", "R_z", "d_z"):
        assert f"{syn[key]:.6g}" in lyap
    p1 = syn["P1"]
    assert f"{p1[0][0]:.4g}" in lyap
    bounding = _words("".join(doc.text_by_id["bounding"]))
    assert not_certified["bounding"]["rho2"]["rho"]["text"] in bounding
    repro = _words("".join(doc.text_by_id["reproducibility"]))
    prov = not_certified["provenance"]
    for value in (not_certified["spec"]["sha256"], prov["command"], prov["timestamp"],
                  prov["python"], *prov["packages"].values(),
                  not_certified["synthesis"]["solver"]["name"]):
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


def test_html_escapes_certificate_text(not_certified: dict[str, Any]) -> None:
    cert = copy.deepcopy(not_certified)
    cert["reason"] = "fails: x - <script>alert(1)</script>"
    cert["checks"][0]["message"] = 'a <b onclick="x()">bold</b> & "quoted"'
    cert["spec"]["name"] = "<i>name</i>"
    cert.pop("figures")
    html = render_html(cert)
    doc = _parse(html)
    assert "script" not in {t for t, _ in doc.tags}
    assert "b" not in {t for t, _ in doc.tags if t == "b"} or all(
        "onclick" not in a for t, a in doc.tags)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<i>name</i>" not in html


def test_figure_labels_from_the_certificate_cannot_inject_markup(
        certified: dict[str, Any]) -> None:
    cert = _only(certified, "worst_z")
    cert["figures"]["worst_z"]["cases"][0]["label"] = "--><script>alert(1)</script><!--"
    html = render_html(cert)
    doc = _parse(html)
    assert "script" not in {t for t, _ in doc.tags}
    assert "<!--" not in html.split("<body", 1)[1]
    assert "figure-worst-z" in doc.ids


def test_rendering_is_deterministic(not_certified: dict[str, Any],
                                    html_not_certified: str) -> None:
    assert render_html(copy.deepcopy(not_certified)) == html_not_certified


def test_a_bare_certificate_renders_with_notes() -> None:
    cert = {"verdict": "not-certified", "reason": "fails: everything", "checks": []}
    doc = _parse(render_html(cert))
    assert doc.errors == []
    text = _words("".join(doc.text))
    assert "NOT CERTIFIED" in text
    assert "This certificate contains no checks." in text
    assert "Not computed: the certificate has no Lyapunov result." in text
    assert "Not computed: this certificate has no closed-loop simulation" in text
    with pytest.raises(TypeError, match="mapping"):
        render_html([1, 2])  # type: ignore[arg-type]


def test_unknown_sections_are_shown_not_dropped(not_certified: dict[str, Any]) -> None:
    cert = dict(not_certified, future_stage={"answer": 42.5, "series": list(range(20))})
    doc = _parse(render_html(cert))
    other = _words("".join(doc.text_by_id["other"]))
    assert "future_stage" in other and "42.5" in other and "(20 values)" in other


def test_quick_run_is_never_silent(not_certified: dict[str, Any]) -> None:
    cert = dict(not_certified, quick=True)
    doc = _parse(render_html(cert))
    assert "Not a release certificate" in _words("".join(doc.text_by_id["verdict"]))


# ---- figures ----------------------------------------------------------------------------------

def test_every_figure_with_data_is_drawn_the_rest_noted(certified: dict[str, Any],
                                                        not_certified: dict[str, Any],
                                                        html_certified: str,
                                                        html_not_certified: str) -> None:
    drawn = {"comparison-link", "comparison-motor", "comparison-torque", "worst-z",
             "lyapunov-v", "violation", "lambda-min-d"}
    doc = _parse(html_certified)
    ids = set(doc.ids)
    assert {f"figure-{k}" for k in drawn} <= ids
    assert "figure-reaching-time" not in ids  # T(d) = 0 everywhere for this design
    assert html_certified.count('<figure class="plot"') == len(drawn)
    doc = _parse(html_not_certified)
    assert html_not_certified.count('<figure class="plot"') == 1
    assert "figure-lambda-min-d" in doc.ids
    notes = _words("".join(doc.text_by_id["figures"]))
    assert notes.count("not computed") == 6
    for f in doc.text_by_id:
        assert not f.startswith("figure-worst")
    # Captions say what to look at; axes carry units; legends name the joints.
    cap = _words("".join(_parse(html_certified).text_by_id["figure-worst-z"]))
    assert "breaks the certificate" in cap and "Data: figures.worst_z." in cap


def _only(cert: dict[str, Any], *fields: str) -> dict[str, Any]:
    """A copy of ``cert`` whose figures section keeps only ``fields`` (faster to draw)."""
    out = copy.deepcopy(cert)
    out["figures"] = {k: v for k, v in out["figures"].items() if k in fields}
    return out


def test_figures_are_deterministic_and_carry_no_date(certified: dict[str, Any],
                                                     html_certified: str) -> None:
    first = figs.render_figures(certified)
    drawn = [f for f in first if f.svg is not None]
    assert len(drawn) == 7
    for f in drawn:  # the same bytes as in the document rendered before
        assert f.svg in html_certified
    for f in first:
        if f.svg is None:
            continue
        assert f.svg.startswith("<svg ") and "<?xml" not in f.svg
        assert "<metadata" not in f.svg and "dc:date" not in f.svg
        assert f'id="fig-{f.key}-' in f.svg
        assert re.search(r'aria-label="[^"]+"', f.svg)


def test_figures_use_the_data(certified: dict[str, Any]) -> None:
    """Changing the data changes the drawing; the guarantee lines follow d_z."""
    small = _only(certified, "worst_z", "lambda_min_D", "violation")
    base = {f.key: f.svg for f in figs.render_figures(small)}
    cert = copy.deepcopy(small)
    cert["figures"]["worst_z"]["d_z"] = 1000.0
    cert["figures"]["lambda_min_D"]["alpha"] = 0.3
    changed = {f.key: f.svg for f in figs.render_figures(cert)}
    assert base["worst-z"] is not None and base["lambda-min-d"] is not None
    assert changed["worst-z"] != base["worst-z"]
    assert changed["lambda-min-d"] != base["lambda-min-d"]
    assert changed["violation"] == base["violation"]


@pytest.mark.parametrize(("field", "mutate", "expected"), [
    ("worst_z", lambda d: d["cases"][0].update(z_norm=[1.0, 2.0]),
     "figures.worst_z.cases[0].z_norm: 2 values for 401 times"),
    ("comparison", lambda d: d["robust"].pop("u"), "figures.comparison.robust.u is missing"),
    ("violation", lambda d: d.update(values="abc"), "figures.violation.values"),
    ("lambda_min_D", lambda d: [d.pop("q"), d.pop("samples", None)],
     "figures.lambda_min_D: needs either q/min/max or samples"),
])
def test_malformed_figure_data_gives_a_note(certified: dict[str, Any], field: str, mutate: Any,
                                            expected: str) -> None:
    cert = _only(certified, field)
    mutate(cert["figures"][field])
    notes = [f.note or "" for f in figs.render_figures(cert) if f.source == f"figures.{field}"]
    bad = [n for n in notes if "malformed data" in n]
    assert bad and all(expected in n for n in bad)
    if field == "comparison":  # only the torque figure needs u; the other two still draw
        assert len(bad) == 1 and len(notes) == 3


def test_lambda_min_d_histogram_and_diverged_scenarios(certified: dict[str, Any]) -> None:
    cert = _only(certified, "violation")
    cert["figures"]["lambda_min_D"] = {"samples": [0.5 + 0.01 * k for k in range(100)],
                                       "alpha": 0.5}
    values = cert["figures"]["violation"]["values"]
    values[:3] = [None, None, None]
    out = {f.key: f for f in figs.render_figures(cert)}
    assert out["lambda-min-d"].svg is not None
    assert out["violation"].svg is not None
    # Every scenario is far below the limit 1 here: the axis says so instead of drawing it.
    cert["figures"]["violation"]["limit"] = 0.003
    on_axis = {f.key: f for f in figs.render_figures(cert)}["violation"].svg
    assert on_axis is not None and on_axis != out["violation"].svg
    view = build_view(cert)
    assert [f.key for f in view["figures"] if f.svg] == ["violation", "lambda-min-d"]


def test_reaching_time_figure_drawn_when_non_trivial(not_certified: dict[str, Any]) -> None:
    cert = copy.deepcopy(not_certified)
    d = [300.0 + 10.0 * k for k in range(20)]
    cert["lyapunov"]["curve"] = {"r0": 500.0, "d": d, "T_58": [40.0 - k for k in range(20)],
                                 "T_comparison": [20.0 - 0.5 * k for k in range(20)],
                                 "T_joint": []}
    cert["lyapunov"]["d_z"] = 294.0
    out = {f.key: f for f in figs.render_figures(cert)}
    assert out["reaching-time"].svg is not None and out["reaching-time"].note is None


# ---- gold file --------------------------------------------------------------------------------

_TIMESTAMP = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(?:\.\d+)?(?:[+-]\d\d:\d\d|Z)?")
_VERSION = re.compile(r"\b\d+\.\d+\.\d+(?:[.\-+]?[A-Za-z0-9]+)*\b")
_SVG = re.compile(r'(<svg role="img" aria-label="[^"]*")[^>]*>.*?</svg>', re.S)


def scrub(html: str, cert: dict[str, Any]) -> str:
    """The HTML without what changes between runs and machines: timestamps, versions (tool,
    python, packages, solvers), the platform string, and the SVG drawings (their bytes follow
    matplotlib's version; the figures have tests of their own)."""
    prov = cert.get("provenance") or {}
    for value in (prov.get("platform"), prov.get("python")):
        if value:
            html = html.replace(str(value), "<SCRUBBED>")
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


def test_scrub_removes_what_varies(not_certified: dict[str, Any],
                                   html_not_certified: str) -> None:
    cert = copy.deepcopy(not_certified)
    cert["provenance"].update(timestamp="2031-01-02T03:04:05+00:00", python="3.12.9",
                              platform="Linux-9.9-other")
    cert["provenance"]["packages"]["numpy"] = "9.8.7"
    assert scrub(render_html(cert), cert) == scrub(html_not_certified, not_certified)
    cert["checks"][0]["message"] = "a different finding"
    assert scrub(render_html(cert), cert) != scrub(html_not_certified, not_certified)


# ---- files, PDF, browser ----------------------------------------------------------------------

def test_write_html_is_atomic_and_reports_errors(tmp_path: Path,
                                                 not_certified: dict[str, Any]) -> None:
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
                                                        certified: dict[str, Any]) -> None:
    pages = _pdf_pages(pdf_certified)
    assert len(pages) >= 4
    text = "\n".join(pages)
    assert "CERTIFIED" in pages[0]
    for chk in certified["checks"]:
        assert chk["id"] in text, chk["id"]
    for k, page in enumerate(pages, start=1):
        assert "fixture_certified" in page, f"page {k}: no spec name in the header"
        assert "CERTIFIED" in page, f"page {k}: no verdict in the header"
        assert f"page {k} of {len(pages)}" in page


def test_pdf_not_certified_verdict(tmp_path: Path, not_certified: dict[str, Any],
                                   html_not_certified: str) -> None:
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report.pdf import write_pdf

    pages = _pdf_pages(write_pdf(not_certified, tmp_path / "c.pdf", html=html_not_certified))
    assert all("NOT CERTIFIED" in p for p in pages)
    text = "\n".join(pages)
    for chk in not_certified["checks"]:
        assert chk["id"] in text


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


def test_pdf_refuses_external_resources(caplog: Any) -> None:
    pytest.importorskip("weasyprint", reason="PDF output needs WeasyPrint")
    from fjm_verify.report.pdf import render_pdf

    html = ('<!DOCTYPE html><html><body><p>x</p><img src="http://127.0.0.1:9/x.png" alt="x">'
            '<svg width="10" height="10"><rect style="fill: #ff0000" width="5" height="5"/>'
            "</svg></body></html>")
    with caplog.at_level("WARNING", logger="weasyprint"):
        assert render_pdf({}, html=html).startswith(b"%PDF")  # rendered, not fetched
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
