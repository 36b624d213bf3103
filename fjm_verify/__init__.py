"""fjm-verify: verify the robust controller of flexible-joint manipulators.

Public API: :func:`load_spec`, :func:`build_model`, :mod:`fjm_verify.simulate` (the simulation
stage; its batched closed-loop simulation is
``fjm_verify.simulate.simulate(spec, scenarios, controller, ...)``).
"""

from __future__ import annotations

from importlib import metadata
from typing import TYPE_CHECKING, Any

try:
    # pyproject.toml is the one place the number is written; the installed metadata carries it
    __version__ = metadata.version("fjm-verify")
except metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

if TYPE_CHECKING:
    from .model import RobotModel
    from .spec import RobotSpec, load_spec

__all__ = ["RobotSpec", "load_spec", "build_model", "simulate", "__version__"]


def __getattr__(name: str) -> Any:
    """``fjm_verify.simulate`` on first use (numpy/scipy heavy; the CLI loads it late), and
    ``RobotSpec``, ``load_spec`` from :mod:`fjm_verify.spec` (pydantic: about 1 s). Importing
    the package itself stays cheap, so that the console script (``fjm_verify.__main__.run``)
    has its signal handling in place before anything heavy is imported."""
    import importlib

    if name == "simulate":
        return importlib.import_module(".simulate", __name__)
    if name in ("RobotSpec", "load_spec"):
        return getattr(importlib.import_module(".spec", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def build_model(spec: RobotSpec) -> RobotModel:
    """Build the dynamics model of ``spec`` (see :mod:`fjm_verify.model`)."""
    from .model import build_model as _build

    return _build(spec)
