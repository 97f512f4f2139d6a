"""The operator ``D`` (RNEA plus damping) and ABA with the same damping, batched over samples; M(q)."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .. import compiled
from ..exceptions import InvalidInputError
from ..robot import Robot
from ..validation import as_float_batch
from .engines import _engine, threads_for

__all__ = ["inverse_dynamics", "forward_dynamics", "gravity_torque", "mass_matrix"]

def _batch(robot: Robot, name: str, arr: ArrayLike) -> NDArray[np.float64]:
    """``arr`` as finite float64 (..., nv): the checks of every public dynamics function."""
    return as_float_batch(name, arr, robot.nv, hint=f"its last axis must be the robot's {robot.nv} joints")


def inverse_dynamics(
    robot: Robot, q: ArrayLike, v: ArrayLike, a: ArrayLike, *, check: bool = True
) -> NDArray[np.float64]:
    """The operator D: joint torques that realise a motion.

    ``q``, ``v``, ``a``: (..., nv) joint coordinates [rad | m], velocities and
    accelerations, all with the same shape. Returns ``tau``: (..., nv) [N·m | N].
    ``check=False`` skips the argument checks (for callers that built the
    arrays themselves, on the solver's hot path).

    Where the engine is compiled (:mod:`synergy_pin.compiled`), D is the
    library's generated RNEA plus damping, equal to Pinocchio's to round-off;
    under the ``pinocchio`` engine (the paper's reproduction) it is
    ``pin.rneaInParallel``.
    """
    if check:
        q, v, a = (_batch(robot, n, x) for n, x in (("q", q), ("v", v), ("a", a)))
        if not (q.shape == v.shape == a.shape):
            raise InvalidInputError(f"q, v and a must have the same shape, got {q.shape}, {v.shape}, {a.shape}")
    q, v, a = np.asarray(q), np.asarray(v), np.asarray(a)
    shape = q.shape
    compiled_d = compiled.rnea_runner(robot)
    if compiled_d is not None:  # RNEA and damping as generated C (synergy_pin.compiled), equal to round-off
        flat = [np.ascontiguousarray(x.reshape(-1, robot.nv), dtype=np.float64) for x in (q, v, a)]
        return np.asarray(compiled_d(*flat)).reshape(shape)
    Q = np.ascontiguousarray(robot.to_pinocchio(q.reshape(-1, robot.nv)))
    V = np.ascontiguousarray(v.reshape(-1, robot.nv))
    A = np.ascontiguousarray(a.reshape(-1, robot.nv))
    tau = np.empty_like(V)
    eng = _engine(robot)
    nt = eng.calls.pick(Q.shape[0])
    t0 = time.perf_counter()
    # (B, n) C-contiguous arrays transposed are (n, B) column-major: no copies.
    pin.rneaInParallel(nt, eng.pool, Q.T, V.T, A.T, tau.T)
    eng.calls.record(nt, Q.shape[0], time.perf_counter() - t0)
    if robot.has_damping:
        tau += robot.damping * V
    return tau.reshape(shape)


def forward_dynamics(robot: Robot, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Joint accelerations (..., nv) from ABA with damping; inputs as :func:`inverse_dynamics`."""
    q, v, tau = (_batch(robot, n, x) for n, x in (("q", q), ("v", v), ("tau", tau)))
    shape = q.shape
    Q = np.ascontiguousarray(robot.to_pinocchio(q.reshape(-1, robot.nv)))
    V = np.ascontiguousarray(v.reshape(-1, robot.nv))
    T = np.ascontiguousarray(tau.reshape(-1, robot.nv))
    if robot.has_damping:
        T = T - robot.damping * V
    acc = np.empty_like(V)
    nt = threads_for(robot, Q.shape[0])
    pin.abaInParallel(nt, _engine(robot).pool, Q.T, V.T, T.T, acc.T)
    return acc.reshape(shape)


def gravity_torque(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """Torque that holds the arm still at ``q``: (..., nv) -> (..., nv) [N·m | N]."""
    q = _batch(robot, "q", q)
    z = np.zeros_like(q)
    return inverse_dynamics(robot, q, z, z)


def mass_matrix(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """Joint-space inertia M(q) (nv, nv) [kg·m² | kg] at one posture ``q`` (nv,), from ``pin.crba``."""
    M = pin.crba(robot.model, _engine(robot).data, robot.to_pinocchio(np.asarray(q, dtype=float)))
    return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only


def _mass_matrices(robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """M(q) for a batch of postures: (K, nv) -> (K, nv, nv), by a loop of ``pin.crba``.

    Pinocchio 4.1 has no batched CRBA. Only the upper triangle of crba's result
    is used (the lower one is mirrored from it).
    """
    eng = _engine(robot)
    qp = q if robot.chart.identity else robot.to_pinocchio(q)
    M = np.empty((q.shape[0], robot.nv, robot.nv))
    for k in range(q.shape[0]):
        M[k] = pin.crba(robot.model, eng.data, qp[k])
    lower = np.tril(np.ones((robot.nv, robot.nv), dtype=bool), -1)
    return np.where(lower, np.swapaxes(M, 1, 2), M)
