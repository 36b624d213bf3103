"""Figure data the certificate carries besides the stages' own (docs/certificate.md)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from .assumption_constants import configuration_set
from .model import RobotModel
from .spec import RobotSpec


def lambda_min_d_figure(spec: RobotSpec, model: RobotModel, alpha: float, seed: int
                        ) -> dict[str, Any]:
    """Figure data: lambda_min(D) over the configuration space (docs/certificate.md).

    n <= 2: a band over the last joint coordinate (the others at 0), min and max over the
    vertices of the box of the parameters that enter D (at most 64, random beyond); n > 2: a
    sample of values at random q and random vertices.

    Parameters
    ----------
    spec
        The validated spec.
    model
        Its dynamics.
    alpha
        The constant alpha, drawn as the reference line.
    seed
        Seed of the random vertices and configurations.

    Returns
    -------
    dict
        n <= 2: {'axis', 'unit' ('rad' or 'm'), 'q' (181 grid values), 'min', 'max' (of
        lambda_min(D) per grid value), 'alpha'}; n > 2: {'samples' (2000 values), 'alpha'}.
    """
    n = spec.n
    box = [p for p in spec.uncertain if p.role not in ("rotor_inertia", "gravity")]
    rng = np.random.default_rng([seed, 99])
    if len(box) <= 6:
        verts = np.array(list(itertools.product((0, 1), repeat=len(box))), dtype=float)
    else:
        verts = (rng.random((64, len(box))) < 0.5).astype(float)
    lo = np.array([p.param.min for p in box])
    hi = np.array([p.param.max for p in box])
    sigma = lo + verts * (hi - lo) if box else np.zeros((1, 0))
    cfg = configuration_set(spec)
    if n <= 2:
        grid = np.linspace(cfg.lower[-1], cfg.upper[-1], 181)
        q = np.zeros((grid.size * sigma.shape[0], n))
        q[:, -1] = np.repeat(grid, sigma.shape[0])
        params = {p.name: np.tile(sigma[:, k], grid.size) for k, p in enumerate(box)}
        lam = np.linalg.eigvalsh(model.inertia(q, params or None))[:, 0]
        lam = lam.reshape(grid.size, sigma.shape[0])
        unit = "m" if spec.doc.robot.links[-1].joint.type == "prismatic" else "rad"
        return {"axis": f"q{n}", "unit": unit, "q": grid.tolist(), "min": lam.min(1).tolist(),
                "max": lam.max(1).tolist(), "alpha": alpha}
    m = 2000
    lo_q, hi_q = np.array(cfg.lower), np.array(cfg.upper)
    q = lo_q + (hi_q - lo_q) * rng.random((m, n))
    pick = rng.integers(0, sigma.shape[0], m)
    params = {p.name: sigma[pick, k] for k, p in enumerate(box)}
    lam = np.linalg.eigvalsh(model.inertia(q, params or None))[:, 0]
    return {"samples": [float(v) for v in lam], "alpha": alpha}
