"""fjm-verify: verify the robust controller of flexible-joint manipulators.

Public API: :func:`load_spec`, :func:`build_model`, :mod:`fjm_verify.simulate` (the simulation
stage; its batched closed-loop simulation is
``fjm_verify.simulate.simulate(spec, scenarios, controller, ...)``).
"""

from __future__ import annotations

import os as _os
from typing import TYPE_CHECKING, Any

if _os.environ.pop("FJM_VERIFY_WORKER_START", None) == "1":
    # A worker process of a run (fjm_verify.background.sigint_ignored sets this for the
    # processes it starts): the terminal's Ctrl-C is the parent's to handle (it held any
    # that came while this process started), so this one ignores SIGINT from its first
    # import on, before its job's modules load. Popped: its own children are not workers.
    import signal as _signal

    try:
        _signal.signal(_signal.SIGINT, _signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to do here
        pass

if TYPE_CHECKING:
    from .model import RobotModel
    from .spec import RobotSpec, load_spec

__all__ = ["RobotSpec", "load_spec", "build_model", "simulate", "__version__"]


def __getattr__(name: str) -> Any:
    """``fjm_verify.simulate`` on first use (numpy/scipy heavy; the CLI loads it late), and
    ``RobotSpec``, ``load_spec`` from :mod:`fjm_verify.spec` (pydantic: about 1 s), and
    ``__version__``. Importing
    the package itself stays cheap, so that the console script (``fjm_verify.__main__.run``)
    has its signal handling in place before anything heavy is imported."""
    import importlib

    if name == "__version__":
        # pyproject.toml is the one place the number is written; the installed metadata
        # carries it (looked up on first use: about 60 ms)
        from importlib import metadata

        try:
            return metadata.version("fjm-verify")
        except metadata.PackageNotFoundError:  # a source tree that was never installed
            return "0+unknown"
    if name == "simulate":
        return importlib.import_module(".simulate", __name__)
    if name in ("RobotSpec", "load_spec"):
        return getattr(importlib.import_module(".spec", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def build_model(spec: RobotSpec) -> RobotModel:
    """Build the dynamics model of ``spec`` (see :mod:`fjm_verify.model`)."""
    from .model import build_model as _build

    return _build(spec)
