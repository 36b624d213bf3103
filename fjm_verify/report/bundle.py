"""A certificate set on disk: every format of one run, or none of them.

The formats are rendered in memory first. :func:`write_set` then writes each to a temporary
file in the output folder, and only when all are complete renames them into place, removes
the formats of an earlier run that this run does not write, and writes ``manifest.json`` last:
the spec's hash, the seed, the formats, the hash of every file and of the certificate itself.
While the files are swapped the manifest of the earlier set is gone, so a reader can tell a
complete set (a manifest whose hashes match the files) from anything else
(:func:`check_set`). SIGINT and SIGTERM are held back during the swap, which takes
milliseconds; an interrupt before it leaves the earlier complete set as it was.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from ..errors import FjmError
from .github import OutputError

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "fjm-verify/manifest/1"

#: The file of each format.
FILES = {"json": "certificate.json", "html": "certificate.html", "pdf": "certificate.pdf"}


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while the block runs (main thread, POSIX only)."""
    if threading.current_thread() is not threading.main_thread() or \
            not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def _folder_locked(out: Path) -> Iterator[None]:
    """An exclusive advisory lock (flock) on the folder itself while the block runs: another
    fjm-verify swapping a set into the same folder waits (POSIX; elsewhere no lock)."""
    try:
        import fcntl
    except ImportError:     # not POSIX
        yield
        return
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)        # releases the lock


def manifest(files: Mapping[str, bytes], spec: Mapping[str, Any], seed: int
             ) -> dict[str, Any]:
    """The manifest of a set of certificate files (name -> content).

    Parameters
    ----------
    files
        File name -> content of every file of the set, the manifest itself excluded.
    spec
        The certificate's ``spec`` section; only ``name`` and ``sha256`` are read (None in
        the manifest when missing).
    seed
        The run's seed.

    Returns
    -------
    dict
        ``schema`` (:data:`MANIFEST_SCHEMA`), ``spec`` (name and sha256), ``seed``,
        ``formats`` (the formats of :data:`FILES` whose file is in ``files``, in the order of
        :data:`FILES`), ``files`` (name -> SHA-256 hex digest, sorted by name) and
        ``certificate_sha256`` (the digest of certificate.json, None when the set has none).
    """
    cert = files.get(FILES["json"])
    return {
        "schema": MANIFEST_SCHEMA,
        "spec": {"name": spec.get("name"), "sha256": spec.get("sha256")},
        "seed": seed,
        "formats": [fmt for fmt, name in FILES.items() if name in files],
        "files": {name: _sha256(data) for name, data in sorted(files.items())},
        "certificate_sha256": None if cert is None else _sha256(cert),
    }


def write_set(out: Path, files: Mapping[str, bytes], spec: Mapping[str, Any], seed: int,
              say: Callable[[str], None] | None = None) -> list[Path]:
    """Write a complete certificate set into ``out`` (see the module docstring).

    Parameters
    ----------
    out
        The output folder (created when missing).
    files
        File name (a value of :data:`FILES`) -> content.
    spec, seed
        For the manifest: the certificate's ``spec`` section and the run's seed.
    say
        Told which stale files of an earlier run were removed.

    Returns
    -------
    list of Path
        The files written, in the order of ``files``, then the manifest.

    Raises
    ------
    OutputError
        When a file cannot be written; nothing of this run is then left in ``out`` and the
        earlier set is untouched.
    """
    tell = say or (lambda msg: None)
    data = dict(files)
    man = (json.dumps(manifest(data, spec, seed), indent=2) + "\n").encode("utf-8")
    tmps: dict[str, Path] = {}
    current: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, content in [*data.items(), (MANIFEST, man)]:
            tmp = out / f".{name}.{os.getpid()}.tmp"
            current[:] = [tmp]
            with open(tmp, "wb") as fh:
                fh.write(content)
                fh.flush()
                os.fsync(fh.fileno())
            tmps[name] = tmp
    except BaseException as exc:  # an interrupt too: leave no temporary file behind
        for tmp in [*tmps.values(), *current]:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(exc, OSError):
            raise OutputError(f"{out}: cannot write the certificate: "
                              f"{exc.strerror or exc}") from None
        raise
    try:
        # one swap at a time in a folder: two runs into one --out swap their sets in turn,
        # so the folder holds one run's complete set, never a mix of both
        with _signals_held(), _folder_locked(out):
            stale = [name for name in FILES.values()
                     if name not in data and (out / name).exists()]
            (out / MANIFEST).unlink(missing_ok=True)
            for name in data:
                tmps[name].replace(out / name)
            for name in stale:
                (out / name).unlink()
            tmps[MANIFEST].replace(out / MANIFEST)
    except OSError as exc:
        raise OutputError(f"{out}: cannot complete the certificate set: "
                          f"{exc.strerror or exc}") from None
    if stale:
        tell(f"removed {', '.join(stale)} of an earlier run (not written by this run)")
    return [out / name for name in data] + [out / MANIFEST]


class IncompleteSetError(FjmError):
    """A certificate folder does not hold a complete set."""


def check_set(out: Path) -> dict[str, Any]:
    """The manifest of ``out`` after checking that every file it lists matches its hash.

    Raises
    ------
    IncompleteSetError
        When the manifest is missing or unreadable, or a file is missing or differs.
    """
    try:
        man = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise IncompleteSetError(f"{out}: no readable {MANIFEST}: {exc}") from None
    for name, digest in dict(man.get("files", {})).items():
        path = out / name
        try:
            actual = _sha256(path.read_bytes())
        except OSError:
            raise IncompleteSetError(f"{path}: listed in the manifest but missing") from None
        if actual != digest:
            raise IncompleteSetError(f"{path}: differs from the manifest (another run?)")
    return dict(man)


def write_atomically(path: Path, data: bytes) -> Path:
    """Write one file whole or not at all: a per-process temporary file beside it, renamed
    over it (removed again when writing fails).

    Parameters
    ----------
    path
        The file to write.
    data
        Its content.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        When the file cannot be written (its folder, permissions, a full disk).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from None
    return path
