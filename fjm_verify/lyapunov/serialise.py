"""The two JSON sanitisers of the stage's certificate blocks.

``_jsonable`` turns arrays and tuples into lists and non-finite floats into None;
``_jsonable_tree`` does the same through nested dicts and lists. They serve
``ReachingCurve.to_dict`` (the T(d) curve of (58)) and ``LyapunovResult.to_dict`` (the
``lyapunov`` / ``synthesis`` blocks with the numbers of (54)-(59)).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


def _jsonable_tree(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable_tree(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable_tree(v) for v in x]
    return _jsonable(x)
