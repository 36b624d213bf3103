"""Write the gold INPUT certificates of tests/test_report_html.py: real runs of the pipeline.

Run from the repository root (by hand, not by the tests; about a minute per spec):

    python tests/gold/make_fixtures.py

Each is ``fjm_verify.pipeline.verify`` of an example spec with ``--quick``, written by
``Certificate.to_json`` exactly as ``fjm-verify SPEC --quick`` writes certificate.json:

* ``certified.json``: ``specs/single_link_ct.yaml`` (certified, every section and figure);
* ``not_certified.json``: ``specs/seed_2link.yaml`` (not certified: failing checks, repairs,
  a suggested nominal model).

Regenerate the gold HTML afterwards and review the diff (tests/gold/README.md).
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

#: gold file -> the spec it is a certificate of
RUNS = {"certified.json": "specs/single_link_ct.yaml",
        "not_certified.json": "specs/seed_2link.yaml"}


def main() -> None:
    import os

    from fjm_verify import load_spec
    from fjm_verify.pipeline import RunOptions, verify

    os.chdir(ROOT)  # the spec path as the command line gives it, relative to the root
    for name, spec in RUNS.items():
        cert = verify(load_spec(spec), RunOptions(quick=True,
                                                         command=f"fjm-verify {spec} --quick"))
        (HERE / name).write_text(cert.to_json(), encoding="utf-8")
        print(f"wrote {HERE / name}: {cert.verdict}")


if __name__ == "__main__":
    main()
