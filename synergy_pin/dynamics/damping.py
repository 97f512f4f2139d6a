"""How fast the joint damping decays: the largest eigenvalue of M(q)⁻¹ diag(damping), at a posture or over the joint box.

The rate decides whether explicit RK4 is stable at a step (see
:mod:`.integrators`); ``synergy-pin inspect`` reports it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import expint
from ..robot import Robot
from .engines import _engine
from .operators import _mass_matrices, mass_matrix

__all__ = ["damping_rate", "damping_rate_bound", "RATE_SAMPLES"]

#: Postures whose :func:`damping_rate` is kept per robot (the sets' start postures, mostly).
RATE_CACHE = 16
#: Quasi-random postures (besides the box centre and corners) :func:`damping_rate_bound` samples.
RATE_SAMPLES = 256


def damping_rate(robot: Robot, q: NDArray[np.float64]) -> float:
    """Fastest decay rate [1/s] of the joint damping at posture ``q``: max eig of M(q)⁻¹ diag(damping).

    Explicit RK4 with step h diverges once h times this rate exceeds ~2.8;
    :func:`simulate` then integrates the damping exponentially.
    """
    if not robot.has_damping:
        return 0.0
    import scipy.linalg

    # Every simulation and refinement of a set asks at its q0 (a mass matrix and a generalised eigenproblem,
    # ~0.3 ms on panda, more than a simulation): kept per robot for the last few postures, bit for bit.
    key = np.ascontiguousarray(q, dtype=np.float64).tobytes()
    rates = _engine(robot).rates
    rate = rates.get(key)
    if rate is None:
        M = mass_matrix(robot, q)
        rate = float(np.max(scipy.linalg.eigh(np.diag(robot.damping), M, eigvals_only=True)))
        if len(rates) >= RATE_CACHE:
            rates.clear()  # a fresh start rather than an eviction order another thread could disturb
        rates[key] = rate
    return rate


def damping_rate_bound(robot: Robot) -> float:
    """Largest damping rate [1/s] found over the robot's joint box; 0 without damping.

    The box is :meth:`Robot.finite_limits`; sampled at its centre, its corners
    (up to 8 joints) and ``RATE_SAMPLES`` points of an unscrambled Halton
    sequence (deterministic, no random draw). Computed once per robot (~5 ms).
    A sample, not a bound in the strict sense: postures in between can be a
    little stiffer (z1: 1595 1/s sampled, 1790 1/s found by 2000 random postures).
    """
    if not robot.has_damping:
        return 0.0
    eng = _engine(robot)
    if eng.rate_bound is None:
        import itertools

        from scipy.stats import qmc

        lo, hi = robot.finite_limits()
        nv = robot.nv
        unit = [np.full(nv, 0.5)]
        if nv <= 8:
            unit += [np.array(c, dtype=float) for c in itertools.product((0.0, 1.0), repeat=nv)]
        unit += list(qmc.Halton(d=nv, scramble=False).random(RATE_SAMPLES))
        postures = lo + (hi - lo) * np.array(unit)
        M = _mass_matrices(robot, postures)
        ok = np.all(np.linalg.eigvalsh(M) > 0.0, axis=1)  # skip postures where an invalid inertia breaks M
        lam = expint.damping_modes(M[ok], robot.damping)[0] if ok.any() else np.zeros(1)
        eng.rate_bound = float(np.max(lam))
    return eng.rate_bound
