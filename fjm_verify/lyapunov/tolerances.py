"""Numerical tolerances of the Lyapunov stage and its float-array type.

The relative residual above which a solution of the Lyapunov equations (25), (37) is not
trusted (``RESIDUAL_TOL``; ``SOLVER_RESIDUAL_TOL`` for a pair returned by an interior-point
solver), the fraction of the largest eigenvalue above which an eigenvalue counts as positive
(``EIG_RTOL``), the relative accuracy to which numpy must reproduce a solver's claims
(``CLAIM_RTOL``) and machine epsilon (``EPS``), the unit of the round-off bounds of
condition (54).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Relative residual of a Lyapunov equation above which a solution is not trusted.
RESIDUAL_TOL = 1e-8
#: The same for a pair (P, Q) returned by an interior-point solver (its own tolerance ~1e-8).
SOLVER_RESIDUAL_TOL = 1e-6
#: An eigenvalue counts as positive when it exceeds this fraction of the largest one.
EIG_RTOL = 1e-10
#: A solver's claimed objective pieces must be reproduced by numpy to this relative accuracy.
CLAIM_RTOL = 1e-5


#: Machine epsilon of float64.
EPS = float(np.finfo(float).eps)
