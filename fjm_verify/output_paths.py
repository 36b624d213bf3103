"""Where a run writes: each output folder and file checked before any work (exit 2), so that
a run never fails at its end for want of a writable place, and never replaces what it was
not asked to (an input, another spec's certificate set)."""

from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path

from .errors import UsageError


def probe_folder(path: Path, option: str) -> None:
    """Create ``path`` and write (then remove) a file in it, or raise UsageError.

    Parameters
    ----------
    path
        The folder.
    option
        The option that names it, for the message (``--out``).
    """
    try:
        if path.is_symlink() and not path.exists():
            raise UsageError(f"{option} {path}: is a symbolic link that does not resolve (a "
                             "loop, or its target is missing)")
        if path.exists() and not path.is_dir():
            raise UsageError(f"{option} {path}: exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".fjm-verify-probe-", dir=path)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write there: {exc.strerror or exc}") \
            from None


def probe_file(path: Path, option: str) -> Path:
    """Check that the file ``path`` can be written (its folder is probed), or raise.

    Anything but a regular file (a device such as /dev/null, a FIFO, a folder) is refused:
    an atomic replace would put a regular file in its place.

    Parameters
    ----------
    path
        The file.
    option
        The option that names it, for the message (``--junit``).

    Returns
    -------
    Path
        The path with symbolic links resolved: the file is replaced atomically there, so a
        link stays a link.
    """
    real = Path(os.path.realpath(path))
    if real.is_dir():
        raise UsageError(f"{option} {path}: is a folder, expected a file path")
    if real.exists() and not real.is_file():
        raise UsageError(f"{option} {path}: exists and is not a regular file (a device, FIFO "
                         "or socket); it is not written")
    try:
        probe_folder(real.parent, option)
    except UsageError as exc:
        raise UsageError(f"{option} {path}: cannot be written ({exc})") from None
    return real


def set_of(folder: Path) -> str | None:
    """The spec name in the manifest of the certificate set in ``folder`` (None: no set, or
    a manifest that is not a regular file of at most 1 MB naming one)."""
    from .report import bundle  # on demand: it imports the certificate's models

    path = folder / bundle.MANIFEST
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode) or info.st_size > 1_000_000:
            return None     # a FIFO would block the read; check_set_files names it
        data = json.loads(path.read_text(encoding="utf-8"))
        name = data["spec"]["name"]
    except (OSError, ValueError, TypeError, KeyError, RecursionError):
        return None
    return name if isinstance(name, str) else None


def check_set_folder(folder: Path, name: str | None, extra: tuple[str, ...] = ()) -> None:
    """Before any work: the files of a certificate set in ``folder`` (and ``extra``) can be
    replaced (none is a folder, a FIFO or a device), and the set there, if any, is of the
    spec ``name`` (a run of another spec would replace it); UsageError otherwise.

    Parameters
    ----------
    folder
        The output folder.
    name
        The spec the run writes the set of; None: the set's spec is not checked.
    extra
        Other files the run writes there (``fjm-verify design``'s).
    """
    from .report import bundle

    for file in (*bundle.FILES.values(), bundle.MANIFEST, *extra):
        path = folder / file
        try:
            mode = path.lstat().st_mode
        except OSError:
            continue
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise UsageError(f"--out {folder}: {file} there is not a regular file (a folder, "
                             "a FIFO or a device); the certificate set cannot be written: "
                             "move it or choose another folder")
    other = set_of(folder) if name is not None else None
    if other is not None and other != name:
        raise UsageError(f"--out {folder}: holds the certificate set of spec {other!r} "
                         f"(its {bundle.MANIFEST}); this run of {name!r} would replace it: "
                         "choose another folder, or remove that set first")
