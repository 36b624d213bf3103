"""The certificate set on disk: all formats or none, a manifest, stale formats removed."""

from __future__ import annotations

import json

import pytest

from fjm_verify.report import bundle
from fjm_verify.report.github import OutputError

SPEC = {"name": "arm", "sha256": "a" * 64}


def test_manifest_lists_every_file_with_its_hash(tmp_path):
    files = {"certificate.json": b"{}\n", "certificate.html": b"<html></html>"}
    written = bundle.write_set(tmp_path, files, SPEC, 7)
    assert [p.name for p in written] == ["certificate.json", "certificate.html", "manifest.json"]
    man = bundle.check_set(tmp_path)
    assert man["formats"] == ["json", "html"] and man["seed"] == 7
    assert man["spec"] == SPEC
    assert man["certificate_sha256"] == man["files"]["certificate.json"]


def test_a_file_of_another_run_is_detected(tmp_path):
    bundle.write_set(tmp_path, {"certificate.json": b"{}\n"}, SPEC, 1)
    (tmp_path / "certificate.json").write_text('{"other": "run"}')
    with pytest.raises(bundle.IncompleteSetError, match="differs from the manifest"):
        bundle.check_set(tmp_path)


def test_a_folder_without_manifest_is_not_a_complete_set(tmp_path):
    (tmp_path / "certificate.json").write_text("{}")
    with pytest.raises(bundle.IncompleteSetError, match="manifest"):
        bundle.check_set(tmp_path)


def test_stale_formats_are_removed_and_said(tmp_path):
    (tmp_path / "certificate.pdf").write_bytes(b"%PDF old")
    said = []
    bundle.write_set(tmp_path, {"certificate.json": b"{}\n"}, SPEC, 1, say=said.append)
    assert not (tmp_path / "certificate.pdf").exists()
    assert said and "certificate.pdf" in said[0]


def test_a_failed_write_leaves_the_earlier_set_and_no_temporary_file(tmp_path, monkeypatch):
    bundle.write_set(tmp_path, {"certificate.json": b"old\n"}, SPEC, 1)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real_open = open

    def failing_open(path, mode="r", *args, **kwargs):
        if "certificate.html" in str(path) and "w" in mode:
            raise OSError(28, "No space left on device")
        return real_open(path, mode, *args, **kwargs)

    monkeypatch.setattr("builtins.open", failing_open)
    with pytest.raises(OutputError, match="No space left on device"):
        bundle.write_set(tmp_path, {"certificate.json": b"new\n",
                                    "certificate.html": b"<html>"}, SPEC, 2)
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert json.loads((tmp_path / "manifest.json").read_text())["seed"] == 1


def test_two_runs_swap_their_sets_in_turn(tmp_path, monkeypatch):
    """Two runs into one --out: while one swaps its set in, the folder is locked, so the
    other waits and the folder ends with one run's complete set, not a mix (a hostile
    reading of write_set, which renamed file by file with no lock)."""
    import fcntl
    import multiprocessing
    import os
    from pathlib import Path

    bundle.write_set(tmp_path, {"certificate.json": b"first\n"}, SPEC, 1)
    held = []
    real_replace = Path.replace

    def replace(self, target):
        fd = os.open(tmp_path, os.O_RDONLY)   # a second open file: flock sees another owner
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(False)
        except BlockingIOError:
            held.append(True)
        finally:
            os.close(fd)
        return real_replace(self, target)

    monkeypatch.setattr(Path, "replace", replace)
    bundle.write_set(tmp_path, {"certificate.json": b"second\n",
                                "certificate.html": b"<html>"}, SPEC, 2)
    assert held and all(held)       # every rename of the swap ran under the lock
    monkeypatch.undo()
    # two processes at once, each many times (each swap locked): a complete set remains
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_swap_often, args=(tmp_path, k)) for k in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    man = bundle.check_set(tmp_path)
    assert man["seed"] in (0, 1)


def _swap_often(folder, k):
    for i in range(30):
        bundle.write_set(folder, {"certificate.json": f"run {k} {i}\n".encode(),
                                  "certificate.html": f"{k} {i}".encode()}, SPEC, k)
