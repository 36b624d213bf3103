"""Every limit the tool enforces, in one place (documented in ``docs/limits.md``).

Two kinds:

- *input limits* refuse a spec or a certificate before any work is done (exit 2), so that a
  hostile or runaway input costs seconds, not minutes and gigabytes;
- *evidence minimums* say below which sample counts or simulated horizon a sampled check
  cannot hold: a run with fewer samples still runs and reports its numbers, but the check
  fails and says why, so that 10 samples never print the same CERTIFIED as 20,000.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Callable
from pathlib import Path

# ---- input limits -----------------------------------------------------------------------------

#: Largest spec file read [bytes]. The largest real spec (a 7-link arm with comments) is
#: about 10 kB; 4 MiB leaves room for generated specs and refuses a 50 MB file before reading.
MAX_SPEC_BYTES = 4 * 1024 * 1024

#: Largest certificate read by ``--baseline`` or ``diff`` [bytes] (a full certificate with
#: its figure data is about 1 MB).
MAX_CERTIFICATE_BYTES = 64 * 1024 * 1024

#: Deepest nesting of a certificate read by ``--baseline`` or ``diff`` (a real one: about 8).
MAX_CERTIFICATE_DEPTH = 64

#: Largest URDF file read [bytes] (a 7-DOF arm's URDF with its visual and collision elements
#: is 15-60 kB).
MAX_URDF_BYTES = 4 * 1024 * 1024

#: Deepest nesting and most elements of a URDF's XML (a URDF nests about 5 deep).
MAX_URDF_DEPTH = 64
MAX_URDF_ELEMENTS = 200_000

#: YAML nodes a spec may hold, counted while the document is composed (aliases count once per
#: use), so that an alias bomb is refused before it is built.
MAX_YAML_NODES = 50_000

#: Deepest nesting of a spec's YAML.
MAX_YAML_DEPTH = 64

#: Most links a spec may declare. The constants cost O(n^3) per sample and the simulated state
#: has 4n coordinates; 32 covers any serial arm (humanoid limbs and snake robots included).
MAX_LINKS = 32

#: Longest simulated horizon ``verification.horizon`` [s]. The simulation and the time
#: variations are checked over the whole horizon; 10^4 s (almost three hours of motion) is
#: beyond any closed-loop test and keeps those checks dense.
MAX_HORIZON = 1.0e4

#: Instants (at least) at which a time variation is checked on [0, horizon], and the least
#: density [instants per second] over the horizon; at most :data:`VARIATION_MAX_POINTS`.
VARIATION_MIN_POINTS = 4001
VARIATION_DENSITY = 200.0
VARIATION_MAX_POINTS = 2_000_001

#: Largest magnitude of any number in a spec (SI units): 10^12 is beyond every physical
#: quantity of an arm (stiffnesses reach 10^7 N m/rad) and keeps products of a few of them
#: far from overflow.
MAX_MAGNITUDE = 1.0e12

#: Smallest value of a quantity that must be positive (masses, stiffnesses, rotor inertias,
#: gains, boundary layers, the operating radius): a subnormal 5e-324 passes "> 0" and then
#: breaks every division.
MIN_POSITIVE = 1.0e-12

#: A symmetric positive definite matrix of a spec (P1, P2, Q1, Q2) whose smallest eigenvalue is
#: at most this times its largest is refused: cond > 1e10 leaves about six digits of the
#: Lyapunov quantities computed from it. The Lyapunov stage refuses the same
#: (``fjm_verify.lyapunov.tolerances.EIG_RTOL``, and for the solutions P of a given Q).
MAX_CONDITION_EPS = 1.0e-10

#: Largest condition number of the inertia matrix D on which a constant may rest: beyond it a
#: solve with D loses more than 12 of its 16 digits, so neither a sampled value of
#: ||D^-1 K|| or ||E1|| nor a proven bound through D^-1 means anything (the constant is then
#: not proven and the checks that rest on it say why).
MAX_CONDITION_D = 1.0e12

#: Most boxes the branch and bound of one constant may evaluate (fjm_verify.brackets); each box
#: holds a few n x n matrices, so 10^6 boxes of a 7-link arm stay below a gigabyte.
MAX_BRACKET_BOXES = 1_000_000

#: Largest value a bounding function may take on the operating set [N m]: beyond it no
#: actuator realises the control and floating point loses the derivatives of u1.
MAX_RHO = 1.0e15

#: Most samples per constant or bounding function (some stages hold all of them in memory at
#: once: 10^6 samples of an 8-link arm stay within a few GB), local optimisations, and
#: scenarios.
MAX_SAMPLES = 1_000_000
MAX_OPTIMIZER_STARTS = 1000
MAX_SCENARIOS = 100_000

# ---- evidence minimums ------------------------------------------------------------------------

#: Confidence parameter beta of the scenario bound (shared/PROOF.md): with N independent
#: samples none of which violates an inequality, the violating set has probability at most
#: eps = ln(1/beta) / N under the sampling distribution, with confidence 1 - beta.
SCENARIO_BETA = 1.0e-6

#: Largest violation probability eps a sampled check may leave open; with beta = 1e-6 this
#: asks for N >= ln(1e6) / 0.014 = 987, rounded to the minimums below.
SCENARIO_EPS_MAX = 0.014

#: Fewest samples per assumption constant (alpha, rho_E1, max ||D^-1 K||) for a check that
#: rests on them to hold.
MIN_SAMPLES_CONSTANTS = 1000

#: Fewest samples of the operating set for the checks of rho1 and rho2 to hold.
MIN_SAMPLES_BOUNDING = 1000

#: Fewest simulated scenarios for the check 'simulation-uub' to hold.
MIN_SCENARIOS = 8

#: The simulated horizon must cover this many of the nominal design's slowest closed-loop
#: time constants (1 / the smallest |Re lambda| of A1 and A2, (25) and (37)): a shorter
#: simulation has not exercised the closed loop and cannot hold 'simulation-uub'.
MIN_HORIZON_TIME_CONSTANTS = 3.0


def scenario_eps(samples: int, beta: float = SCENARIO_BETA) -> float:
    """eps = ln(1/beta) / N: the violation probability a clean sample of N leaves open.

    Parameters
    ----------
    samples
        N, the number of clean samples (or scenarios).
    beta
        The confidence parameter (default :data:`SCENARIO_BETA`).

    Returns
    -------
    float
        eps; inf when ``samples`` <= 0.
    """
    return math.log(1.0 / beta) / samples if samples > 0 else math.inf


def read_limited(path: str | Path, limit: int, what: str,
                 error: Callable[[str], Exception]) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, checked before it is read.

    A FIFO, a device (``/dev/zero``) or a directory is refused without being opened (opening
    a FIFO would wait for a writer forever); the read itself stops after ``limit`` + 1 bytes,
    so a file that grows while it is read is refused too. ``error(message)`` builds the
    exception raised.

    Parameters
    ----------
    path
        The file.
    limit
        Largest accepted size [bytes].
    what
        What the file is, for the messages (e.g. 'spec').
    error
        Builds the exception from a message (e.g. ``SpecError`` bound to the path).

    Returns
    -------
    bytes
        The file's content.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"cannot read the {what}: file not found") from None
    except OSError as exc:
        raise error(f"cannot read the {what}: {exc.strerror or exc}") from None
    except ValueError as exc:   # a name with a NUL byte
        raise error(f"cannot read the {what}: {exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"cannot read the {what}: expected a file, got a directory")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"cannot read the {what}: expected a regular file, got a special file "
                    "(FIFO, device or socket), which is not opened")
    if st.st_size > limit:
        raise error(f"the {what} is {st.st_size} bytes, more than the limit of {limit} "
                    "(docs/limits.md)")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"the {what} is more than the limit of {limit} bytes (docs/limits.md)")
    return data
