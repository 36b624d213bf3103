"""Sweeps: one verification per variant of a spec, on Dask or in this process.

``fjm-verify sweep SPEC --vary FIELD=VALUES ... --out DIR`` (docs/sweep.md) builds the
variants of SPEC (the grid of the ``--vary`` values, or ``--samples N`` drawn with a seed),
verifies each one, writes each variant's certificate set under ``DIR/<variant id>/`` (the id is
a hash of the variant's spec, so a rerun skips the variants already complete) and a summary
(``DIR/sweep.json``, ``sweep.html``, ``sweep.md``).

The variants run on Dask (``distributed``): a ``LocalCluster`` of ``--workers`` processes by
default, an existing cluster with ``--scheduler ADDRESS``, or in this process with
``--serial``. A worker computes one variant from the variant's spec text and returns its
files; this process writes them, so workers need no shared file system. Every variant uses
its spec's own seed: the certificates do not depend on which worker ran them, nor on how
many there were. A task whose worker dies is rerun by Dask; a variant whose computation
fails is recorded with its error and the sweep goes on.

Nothing in a ``--vary`` value is evaluated as code: a value is a number, or a string the spec
itself then validates (an expression of the spec's grammar, a name).
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FjmError, SpecError, Terminated, UsageError
from .results.base import encode_real

SCHEMA = "fjm-verify/sweep/1"

#: Most variants one sweep may have (a grid multiplies quickly).
MAX_VARIANTS = 10_000

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_\-]*)((?:\[\d+\])*)")


@dataclass(frozen=True)
class Vary:
    """One ``--vary FIELD=VALUES``: a path into the spec and its values."""

    field: str
    """As given, e.g. ``robot.links[1].joint.stiffness.nominal``."""
    path: tuple[str | int, ...]
    """Keys and list indices."""
    values: tuple[Any, ...]
    """The grid's values (numbers or strings)."""
    span: tuple[float, float] | None
    """The ends of ``a:b`` or ``a:b:count``."""
    is_range: bool = False
    """``a:b`` without a count: a range, drawn uniformly by ``--samples`` (a grid needs a
    count)."""


def _number(text: str) -> float | int | None:
    try:
        value = float(text)
    except ValueError:
        return None
    if not math.isfinite(value):
        return None
    return int(value) if re.fullmatch(r"[+-]?\d+", text.strip()) else value


def parse_vary(text: str) -> Vary:
    """``FIELD=VALUES`` -> :class:`Vary` (see docs/sweep.md for the forms of VALUES).

    Parameters
    ----------
    text
        E.g. ``controller.eps1=0.5,1,2``, ``robot.links[1].joint.stiffness.nominal=0.8:1.2:5``
        (5 values from 0.8 to 1.2) or ``controller.eps2=0.5:2`` (a range, for ``--samples``).

    Returns
    -------
    Vary
        The field's path and values.

    Raises
    ------
    UsageError
        A malformed field or value list.
    """
    field, sep, raw = text.partition("=")
    field = field.strip()
    if not sep or not field or not raw.strip():
        raise UsageError(f"--vary {text!r}: expected FIELD=VALUES, e.g. controller.eps1=0.5,1,2")
    path: list[str | int] = []
    for part in field.split("."):
        m = _TOKEN.fullmatch(part)
        if m is None:
            raise UsageError(f"--vary {text!r}: {part!r} is not a field name (letters, digits, "
                             "'_' and '-', with [index] for list items)")
        path.append(m.group(1))
        path += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    raw = raw.strip()
    colon = raw.split(":")
    if len(colon) in (2, 3) and "," not in raw:
        ends = [_number(c) for c in colon[:2]]
        if any(e is None for e in ends):
            raise UsageError(f"--vary {text!r}: a range a:b[:count] needs numbers")
        lo, hi = float(ends[0]), float(ends[1])  # type: ignore[arg-type]
        if len(colon) == 2:
            return Vary(field, tuple(path), (lo, hi), (lo, hi), True)
        count = _number(colon[2])
        if not isinstance(count, int) or count < 1:
            raise UsageError(f"--vary {text!r}: the count of a:b:count must be a positive "
                             "integer")
        if count > MAX_VARIANTS:
            raise UsageError(f"--vary {text!r}: {count} values, more than the {MAX_VARIANTS} "
                             "variants a sweep may have")
        return Vary(field, tuple(path), tuple(float(v) for v in np.linspace(lo, hi, count)),
                    (lo, hi))
    values: list[Any] = []
    for item in raw.split(","):
        item = item.strip()
        if not item:
            raise UsageError(f"--vary {text!r}: an empty value in the list")
        number = _number(item)
        values.append(item if number is None else number)
    return Vary(field, tuple(path), tuple(values), None)


def _set(data: Any, path: Sequence[str | int], value: Any, field: str) -> None:
    """Set ``value`` at ``path`` in ``data`` (in place). A parameter given as a plain number
    becomes {nominal, min, max} when one of those is set."""
    from .spec.messages import _fmt_loc  # paths as the spec's own messages write them

    node = data
    for depth, key in enumerate(path[:-1]):
        nxt = path[depth + 1]
        if isinstance(key, int):
            if not isinstance(node, list) or not -len(node) <= key < len(node):
                raise UsageError(f"--vary {field}: {_fmt_loc(path[:depth])} has no "
                                 f"item [{key}]")
            child = node[key]
        else:
            if not isinstance(node, dict):
                raise UsageError(f"--vary {field}: {key!r} is below a value that is not a "
                                 "mapping")
            child = node.get(key)
            if child is None:
                child = [] if isinstance(nxt, int) else {}
                node[key] = child
        if (isinstance(child, (int, float)) and not isinstance(child, bool)
                and nxt in ("nominal", "min", "max") and depth + 1 == len(path) - 1):
            if nxt == "nominal":
                where = _fmt_loc(path[:-1])
                raise UsageError(f"--vary {field}: {where} is a plain number (a known value: "
                                 f"nominal = min = max); vary {where} itself, or give it a "
                                 "range {nominal, min, max} in the spec")
            child = {"nominal": child, "min": child, "max": child}
            node[key] = child
        node = child
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not -len(node) <= last < len(node):
            raise UsageError(f"--vary {field}: no item [{last}] to set")
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise UsageError(f"--vary {field}: {last!r} is below a value that is not a mapping")


@dataclass(frozen=True)
class Variant:
    """One variant of the base spec."""

    id: str
    """Stable hash of the variant's spec (its folder's name)."""
    values: dict[str, Any]
    """Field -> value of this variant."""
    text: str
    """The variant's spec, YAML."""


def _canonical(x: Any) -> Any:
    """Integral floats as ints (``1`` and ``1.0`` are the same variant)."""
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_canonical(v) for v in x]
    if isinstance(x, float) and math.isfinite(x) and x == int(x):
        return int(x)
    return x


def variant_id(data: Any, run: Mapping[str, Any] | None = None) -> str:
    """The first 16 hex digits of the SHA-256 of the spec data's canonical JSON and of the
    run settings that change a certificate (--quick, --no-simulate).

    Parameters
    ----------
    data
        The variant's spec data.
    run
        The run settings (None: none).

    Returns
    -------
    str
        The id.
    """
    canonical = json.dumps([_canonical(data), dict(run or {})], sort_keys=True,
                           separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:16]


def variants(base: Any, varies: Sequence[Vary], samples: int | None = None, seed: int = 0,
             run: Mapping[str, Any] | None = None) -> list[Variant]:
    """The variants of ``base``: the grid of every ``varies``' values, or ``samples`` points
    drawn with ``seed`` (a range a:b uniformly, a list uniformly among its values).

    Parameters
    ----------
    base
        The base spec's data (not modified).
    varies
        The fields to vary.
    samples
        Random design size, or None for the grid.
    seed
        Seed of the random design.
    run
        The run settings that enter the ids (:func:`variant_id`).

    Returns
    -------
    list of Variant
        In grid (or draw) order; duplicates (the same spec twice) kept once.

    Raises
    ------
    UsageError
        Too many variants, or a field that cannot be set.
    """
    import yaml

    fields = [v.field for v in varies]
    same = [v.path for v in varies]
    twice = sorted({v.field for v in varies if same.count(v.path) > 1})
    if twice:
        raise UsageError(f"--vary {twice[0]}: the field is varied twice")
    paths = [v.path for v in varies]
    for a, fa in zip(paths, fields, strict=True):
        for b, fb in zip(paths, fields, strict=True):
            if len(a) < len(b) and b[:len(a)] == a:
                raise UsageError(f"--vary {fa} and --vary {fb}: the second lies inside the "
                                 "first; vary one of them")
    if samples is None:
        ranges = [v.field for v in varies if v.is_range]
        if ranges:
            raise UsageError(f"--vary {ranges[0]}: a range a:b is for --samples; give a grid "
                             "a:b:count or a list")
    if samples is not None:
        rng = np.random.default_rng([int(seed), 7])
        combos: list[tuple[Any, ...]] = []
        for _ in range(samples):
            combos.append(tuple(
                float(rng.uniform(*v.span)) if v.is_range and v.span is not None
                else v.values[int(rng.integers(len(v.values)))] for v in varies))
    else:
        count = math.prod(len(v.values) for v in varies)
        if count > MAX_VARIANTS:
            raise UsageError(f"the grid has {count} variants, more than {MAX_VARIANTS}; use "
                             "fewer values or --samples")
        combos = list(itertools.product(*[v.values for v in varies]))
    if len(combos) > MAX_VARIANTS:
        raise UsageError(f"{len(combos)} variants, more than {MAX_VARIANTS}")
    out: list[Variant] = []
    seen: set[str] = set()
    for combo in combos:
        data = copy.deepcopy(base)
        for v, value in zip(varies, combo, strict=True):
            _set(data, v.path, value, v.field)
        vid = variant_id(data, run)
        if vid in seen:
            continue
        seen.add(vid)
        out.append(Variant(vid, {v.field: value for v, value in zip(varies, combo,
                                                                    strict=True)},
                           yaml.safe_dump(data, sort_keys=False, allow_unicode=True)))
    return out


def check_fields(todo: Sequence[Variant], path: str, varies: Sequence[Vary]) -> None:
    """Refuse (exit 2, before any work) a varied field the spec format does not have: the
    first variant's spec is validated and an unknown key named by a ``--vary`` is a usage
    error, not an invalid variant.

    Parameters
    ----------
    todo
        The variants.
    path
        The base spec's file.
    varies
        The fields varied.

    Raises
    ------
    UsageError
        With the spec's message (and its 'did you mean').
    """
    from .spec import load_spec_text

    if not todo:
        return
    try:
        load_spec_text(todo[0].text, path)
    except SpecError as exc:
        for problem in exc.problems:
            for v in varies:
                keys = [repr(str(k)) for k in v.path if isinstance(k, str)]
                if "unknown key" in problem and any(k in problem for k in keys):
                    text = problem.split(": ", 2)[-1]
                    raise UsageError(f"--vary {v.field}: {text}") from None


def run_variant(text: str, path: str, quick: bool, simulate: bool, timestamp: str,
                formats: tuple[str, ...], one_process: bool = False) -> dict[str, Any]:
    """Verify one variant and render its files (what a worker runs).

    Parameters
    ----------
    text
        The variant's spec (YAML).
    path
        The base spec's file (a URDF's path is relative to its folder).
    quick, simulate
        As ``fjm-verify --quick`` / ``--no-simulate``.
    timestamp
        The provenance timestamp of every variant of the sweep.
    formats
        Files to render: 'json' and/or 'html'.
    one_process
        Run the variant in this process only (``FJM_VERIFY_JOBS=1``, on a Dask worker:
        the sweep's parallelism is across variants; the certificate is the same).

    Returns
    -------
    dict
        ``status`` 'ok' with ``files`` (name -> bytes), ``verdict``, ``reason``, ``d_z``,
        ``failing``; 'invalid' with ``error`` (the spec's messages); or 'failed' with
        ``error`` (a stage could not complete).
    """
    from .pipeline import RunOptions, verify
    from .report import ReportContext, reporter
    from .report.bundle import FILES
    from .spec import load_spec_text

    try:
        spec = load_spec_text(text, path)
    except SpecError as exc:
        # the lines are those of the variant's spec, which the sweep writes as spec.yaml
        return {"status": "invalid", "error": "\n".join(
            p.replace(path, "spec.yaml", 1) if p.startswith(path) else p
            for p in exc.problems)}
    import os

    saved = os.environ.get("FJM_VERIFY_JOBS")
    if one_process:
        os.environ["FJM_VERIFY_JOBS"] = "1"
    try:
        cert = verify(spec, RunOptions(quick=quick, simulate=simulate,
                                       command="fjm-verify sweep"))
    except FjmError as exc:
        return {"status": "failed", "error": str(exc)}
    finally:
        if one_process:
            if saved is None:
                os.environ.pop("FJM_VERIFY_JOBS", None)
            else:
                os.environ["FJM_VERIFY_JOBS"] = saved
    cert = cert.model_copy(update={"provenance": cert.provenance.model_copy(
        update={"timestamp": timestamp})})
    ctx = ReportContext(spec_path=Path(path).as_posix())
    files: dict[str, bytes] = {"spec.yaml": text.encode("utf-8")}
    raw = reporter("json")(cert, ctx)
    files[FILES["json"]] = raw.encode("utf-8") if isinstance(raw, str) else raw
    if "html" in formats:
        import dataclasses

        from .report.figures import render_figures

        ctx = dataclasses.replace(ctx, figures=tuple(render_figures(cert)))
        html = reporter("html")(cert, ctx)
        files[FILES["html"]] = html.encode("utf-8") if isinstance(html, str) else html
    return {"status": "ok", "files": files, "verdict": cert.verdict,
            "reason": cert.reason_line(), "d_z": _d_z(cert),
            "failing": [c.id for c in cert.checks if not c.holds], "seed": cert.provenance.seed,
            "spec": cert.spec.model_dump()}


@dataclass
class Outcome:
    """What became of one variant."""

    variant: Variant
    status: str
    """'certified', 'not-certified', 'invalid', 'failed' (could not complete) or 'skipped'
    (complete from an earlier run)."""
    verdict: str | None = None
    d_z: float | None = None
    failing: tuple[str, ...] = ()
    reason: str = ""
    error: str = ""

    def row(self) -> dict[str, Any]:
        # a non-finite d_z as the certificate writes it ('Infinity'; was Python's 'inf')
        d_z = None if self.d_z is None else encode_real(self.d_z)
        return {"id": self.variant.id, "values": self.variant.values, "status": self.status,
                "verdict": self.verdict, "d_z": d_z, "failing": list(self.failing),
                "reason": self.reason, "error": self.error}


def previous(folder: Path, formats: Sequence[str] = ("json",)) -> Outcome | None:
    """The outcome recorded in a variant's folder by an earlier run, when its certificate
    set is complete (its manifest checks) with every format asked for, else None.

    Parameters
    ----------
    folder
        The variant's folder.
    formats
        The formats the sweep writes.

    Returns
    -------
    Outcome or None
        Its status, verdict, d̄_z, failing checks and reason, read as a fresh run gives them.
    """
    from .report import bundle
    from .results import Certificate

    cert_file = folder / bundle.FILES["json"]
    if not (folder / bundle.MANIFEST).is_file() or not all(
            (folder / bundle.FILES[f]).is_file() for f in formats):
        return None
    try:
        bundle.check_set(folder)
        cert = Certificate.model_validate_json(cert_file.read_text(encoding="utf-8"))
    except (FjmError, OSError, ValueError):
        return None
    from . import __version__

    if cert.provenance.version != __version__:
        return None           # another version of the tool: computed again
    urdf = cert.spec.urdf
    if urdf is not None:      # the URDF changed since: a different input
        try:
            if hashlib.sha256(Path(urdf.path).read_bytes()).hexdigest() != urdf.sha256:
                return None
        except OSError:
            return None
    return Outcome(Variant("", {}, ""), "skipped", cert.verdict, _d_z(cert),
                   tuple(c.id for c in cert.checks if not c.holds), cert.reason_line())


def _d_z(cert: Any) -> float | None:
    lyap = cert.lyapunov
    return None if lyap is None or lyap.d_z is None else float(lyap.d_z)


Progress = Callable[[str], None]


@dataclass(frozen=True)
class SweepOptions:
    """How a sweep runs."""

    quick: bool = False
    simulate: bool = True
    formats: tuple[str, ...] = ("json", "html")
    workers: int = 0
    """Processes of the LocalCluster (0: the machine's cores)."""
    scheduler: str | None = None
    """Address of an existing Dask scheduler (None: a LocalCluster)."""
    serial: bool = False
    """Run in this process, without Dask."""
    retries: int = 2
    """Reruns of a task whose worker died (Dask's retries)."""


def run_sweep(spec_path: str, base: Any, todo: Sequence[Variant], out: Path,
              options: SweepOptions, timestamp: str, say: Progress,
              header: Mapping[str, Any]) -> list[Outcome]:
    """Verify every variant (skipping those complete in ``out`` from an earlier run) and
    keep the summary in ``out`` current after each one.

    Parameters
    ----------
    spec_path
        The base spec's file.
    base
        The base spec's data (for the summary).
    todo
        The variants.
    out
        The sweep's folder.
    options
        Execution settings.
    timestamp
        The provenance timestamp of every variant.
    say
        Progress messages (stderr).
    header
        The summary's description of the sweep (fields varied, base spec, options).

    Returns
    -------
    list of Outcome
        In the order of ``todo``.
    """
    from .report import bundle

    outcomes: dict[str, Outcome] = {}
    pending: list[Variant] = []
    for v in todo:
        done = previous(out / v.id, options.formats)
        if done is not None:
            done.variant = v
            done.status = "certified" if done.verdict == "certified" else "not-certified"
            outcomes[v.id] = done
        else:
            pending.append(v)
    if outcomes:
        say(f"sweep: {len(outcomes)} of {len(todo)} variants complete from an earlier run, "
            "skipped")

    def finish(v: Variant, result: Mapping[str, Any] | None, error: str = "") -> None:
        # the variant's set and the summary row that lists it, with signals held: an
        # interrupt between the two left a complete set the summary did not list
        with bundle._signals_held():
            record(v, result, error)
        failed = sum(o.status in ("failed", "invalid") for o in outcomes.values())
        say(f"sweep: {len(outcomes)}/{len(todo)} done, "
            f"{len(todo) - len(outcomes)} running or queued, {failed} invalid or failed "
            f"(variant {v.id}: {outcomes[v.id].status})")

    def record(v: Variant, result: Mapping[str, Any] | None, error: str) -> None:
        if result is None:
            outcomes[v.id] = Outcome(v, "failed", error=error or "the task failed")
        elif result["status"] == "ok":
            bundle.write_set(out / v.id, result["files"], result["spec"], result["seed"])
            outcomes[v.id] = Outcome(v, "certified" if result["verdict"] == "certified"
                                     else "not-certified", result["verdict"], result["d_z"],
                                     tuple(result["failing"]), result["reason"])
        else:
            error = result["error"]
            if result["status"] == "invalid":   # its messages give the lines of this file
                (out / v.id).mkdir(parents=True, exist_ok=True)
                bundle.write_atomically(out / v.id / "spec.yaml", v.text.encode("utf-8"))
                error = "\n".join(f"{out / v.id}/{line}" if line.startswith("spec.yaml")
                                  else line for line in error.splitlines())
            outcomes[v.id] = Outcome(v, result["status"], error=error)
        write_summary(out, header, [outcomes[t.id] for t in todo if t.id in outcomes],
                      len(todo))

    args = (spec_path, options.quick, options.simulate, timestamp, options.formats)
    if options.serial or not pending:
        for v in pending:
            try:
                finish(v, run_variant(v.text, *args))
            except Exception as exc:  # noqa: BLE001 - recorded; the sweep goes on
                finish(v, None, f"{type(exc).__name__}: {exc}")
    else:
        _distributed(pending, args, options, say, finish)
    write_summary(out, header, [outcomes[t.id] for t in todo if t.id in outcomes], len(todo))
    return [outcomes[t.id] for t in todo if t.id in outcomes]


def _distributed(pending: Sequence[Variant], args: tuple[Any, ...], options: SweepOptions,
                 say: Progress,
                 finish: Callable[[Variant, Mapping[str, Any] | None, str], None]) -> None:
    """Run ``pending`` on Dask: a LocalCluster, or the cluster at ``options.scheduler``."""
    try:
        from distributed import wait
    except ImportError:
        raise UsageError("sweep: Dask's 'distributed' package is not installed (pip install "
                         "distributed), or use --serial") from None
    import uuid

    from .cluster import client as dask_client

    with dask_client(options.scheduler, options.workers or None, say, "sweep") as client:
        run = uuid.uuid4().hex[:8]          # keys of this sweep only, on a shared cluster
        futures = {client.submit(run_variant, v.text, *args, True,
                                 key=f"fjm-verify-{v.id}-{run}", retries=options.retries,
                                 pure=False): v for v in pending}
        stop: list[BaseException] = []
        with _interrupt_flag(stop):
            left = set(futures)
            while left and not stop:
                try:
                    done, _ = wait(list(left), timeout=0.5, return_when="FIRST_COMPLETED")
                except TimeoutError:    # nothing finished within the half second
                    continue
                for fut in sorted(done, key=lambda f: pending.index(futures[f])):
                    left.discard(fut)
                    v = futures[fut]
                    try:
                        result = fut.result()
                    except Exception as exc:  # noqa: BLE001 - recorded; the sweep goes on
                        finish(v, None, f"{type(exc).__name__}: {exc}")
                    else:
                        finish(v, result, "")
        if stop:
            client.cancel(list(futures))
            raise stop[0]


@contextlib.contextmanager
def _interrupt_flag(stop: list[BaseException]) -> Iterator[None]:
    """SIGINT and SIGTERM record an interrupt in ``stop`` instead of raising inside Dask's
    callbacks (where it could be swallowed); the loop then stops the sweep itself."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on(signum: int, frame: Any) -> None:
        stop.append(Terminated() if signum == signal.SIGTERM else KeyboardInterrupt())

    saved = {sig: signal.signal(sig, on) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def summary(header: Mapping[str, Any], outcomes: Sequence[Outcome], planned: int
            ) -> dict[str, Any]:
    """The sweep's summary (``sweep.json``).

    Parameters
    ----------
    header
        The sweep's description.
    outcomes
        Every variant done so far.
    planned
        Variants of the sweep.

    Returns
    -------
    dict
        ``schema``, the header, ``planned``, ``counts`` by status and ``variants``.
    """
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.status] = counts.get(o.status, 0) + 1
    return {"schema": SCHEMA, **header, "planned": planned, "done": len(outcomes),
            "counts": dict(sorted(counts.items())), "variants": [o.row() for o in outcomes]}


def write_summary(out: Path, header: Mapping[str, Any], outcomes: Sequence[Outcome],
                  planned: int) -> None:
    """Write ``sweep.json``, ``sweep.md`` and ``sweep.html`` atomically (each consistent with
    the variants' folders written so far).

    Parameters
    ----------
    out
        The sweep's folder.
    header
        The sweep's description.
    outcomes
        Every variant done so far.
    planned
        Variants of the sweep.
    """
    from .report.bundle import _signals_held, write_atomically
    from .sweep_report import html_page, markdown

    data = summary(header, outcomes, planned)
    texts = {"sweep.json": json.dumps(data, indent=2) + "\n", "sweep.md": markdown(data),
             "sweep.html": html_page(data)}            # everything rendered first
    out.mkdir(parents=True, exist_ok=True)
    with _signals_held():                                 # then the three files together
        for name, text in texts.items():
            write_atomically(out / name, text.encode("utf-8"))
