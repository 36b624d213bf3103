"""fjm-verify: verify the robust controller of flexible-joint manipulators.

Public API: :func:`load_spec`, :func:`build_model`.
"""

from __future__ import annotations

__version__ = "0.1.0"

from typing import TYPE_CHECKING

from .spec import RobotSpec, load_spec

if TYPE_CHECKING:
    from .model import RobotModel

__all__ = ["RobotSpec", "load_spec", "build_model", "__version__"]


def build_model(spec: RobotSpec) -> RobotModel:
    """Build the dynamics model of ``spec`` (see :mod:`fjm_verify.model`)."""
    from .model import build_model as _build

    return _build(spec)
