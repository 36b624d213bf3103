"""What ``fjm-verify design`` does after its options are read: the search, design.yaml, and
the full verification of the chosen design (its certificate set beside design.yaml)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

from ..errors import UsageError
from ..output_paths import check_set_folder, probe_folder
from .run import DesignOptions, design, read_partial

#: The files a design writes into its --out besides the certificate set.
DESIGN_FILES = ("design.yaml", "design_search.json", "design_search.html")

#: Designs the full verification tries, best first, before giving up.
FULL_RUNS = 3


def design_text(header: list[str], data: dict[str, Any]) -> str:
    """design.yaml: the header comments, then the spec data.

    Parameters
    ----------
    header
        The comment lines.
    data
        The chosen design's spec data.

    Returns
    -------
    str
        The YAML text.
    """
    import yaml

    head = "".join(f"# {line}\n" for line in header)
    return head + yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def run(spec_path: Path, out: Path, options: DesignOptions, quick: bool,
        formats: tuple[str, ...], say: Any) -> int:
    """Search, write design.yaml and the certificate set of the chosen design.

    Parameters
    ----------
    spec_path
        The spec to design for.
    out
        The output folder.
    options
        The search's options.
    quick
        The full verification at ``--quick`` sample counts.
    formats
        Certificate formats.
    say
        The command line's progress printer.

    Returns
    -------
    int
        0 when the chosen design is certified, 1 otherwise (no design, or not certified).
    """
    from .. import cli, console
    from ..report.bundle import FILES, MANIFEST, write_atomically
    from ..results import DesignSearch
    from ..spec import load_spec_text

    written = (*FILES.values(), MANIFEST, *DESIGN_FILES)
    if os.path.realpath(spec_path) in {os.path.realpath(out / name) for name in written}:
        raise UsageError(f"{spec_path}: is a file this design writes or removes in "
                         f"--out {out}; copy it elsewhere or choose another --out")
    name = read_partial(str(spec_path))[0].get("name")   # design.yaml keeps the spec's name
    check_set_folder(out, name if isinstance(name, str) else None, extra=DESIGN_FILES)
    outcome = design(str(spec_path), options, say,
                     ready=lambda: probe_folder(out, "--out"))
    part = outcome.part
    if not outcome.choices:
        say.done()
        # an earlier design in this folder would read as this spec's: its files go
        stale = [out / name for name in written    # design_search.json: replaced below
                 if name != "design_search.json" and (out / name).exists()]
        for path in stale:
            path.unlink()
        if stale:
            console.stderr(f"design: removed the earlier design's files from {out}: "
                        + ", ".join(p.name for p in stale))
        search = DesignSearch.model_validate(part)
        write_atomically(out / "design_search.json",
                         (search.model_dump_json(indent=2) + "\n").encode("utf-8"))
        if "html" in formats:
            from ..report.html import render_design_search

            write_atomically(out / "design_search.html",
                             render_design_search(search).encode("utf-8"))
        click.echo(f"fjm-verify design {spec_path}: NO DESIGN")
        click.echo(f"  {part['impossible']}")
        kind = ("a proof, for Assumption 2 as fjm-verify checks it" if part["proven_impossible"]
                else "within the search budgets of docs/design.md")
        page = f", {out / 'design_search.html'}" if "html" in formats else ""
        click.echo(f"  ({kind}; the search: {out / 'design_search.json'}{page})")
        return 1
    o = cli._Outputs(out, formats, None, 0.0, None, None)
    full_runs: list[str] = []
    tries = outcome.choices[:FULL_RUNS]
    path = out / "design.yaml"
    refused: list[int] = []
    again = f"fjm-verify {path}" + (" --quick" if quick else "")
    for k, (index, data, header) in enumerate(tries):
        last = k == len(tries) - 1
        if quick:   # the numbers are a --quick run's: say so where the design is kept
            header = [*header, f"Verified with --quick (reduced samples): '{again}' gives "
                      "the same numbers; a release needs the full run (without --quick), "
                      "which samples more and may not certify a design this stiff."]
        if refused:
            header = [*header, "Not the first choice: the full verification did not certify "
                      + ", ".join(f"candidate {i + 1}" for i in refused)
                      + " (section design_search.full_runs of the certificate)."]
        text = design_text(header, data)
        spec = load_spec_text(text, str(path))
        say(f"design: full verification of candidate {index + 1}")

        def amend(cert: Any, index: int = index, text: str = text, last: bool = last) -> Any:
            if cert.verdict != "certified" and not last:
                full_runs.append(f"candidate {index + 1}: {cert.reason}")
                refused.append(index)
                return None
            cands = [dict(c, chosen=c["index"] == index, refused=c["index"] in refused)
                     for c in part["candidates"]]
            search = DesignSearch.model_validate({**part, "candidates": cands,
                                                  "chosen": index, "full_runs": full_runs})
            write_atomically(path, text.encode("utf-8"))
            return cert.model_copy(update={"design_search": search})

        code = cli._verify(spec, out, o, None, options.seed, quick, True, say, amend)
        if code is not None:
            for name in ("design_search.json", "design_search.html"):   # an earlier 'no design'
                if (out / name).exists():
                    (out / name).unlink()
            click.echo(f"design: {path} (the spec of the chosen design; '{again}' verifies "
                       "it again" + ("; without --quick for a release certificate)" if quick
                                     else ")"))
            return code
    return 1
