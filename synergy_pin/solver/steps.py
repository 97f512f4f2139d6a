"""The four steps of the paper's reach solver, as typed functions over a :class:`ReachBatch`.

1. :func:`interpolate`: combinators α (M, K) so that the responses' mix
   ``q(t) = q0 + Σ α_k (θ_k(t) − q0)`` meets the batch's conditions
   (minimum-norm least squares), with exact derivatives;
2. :func:`ideal_torques`: ``ũ = D(q, q̇, q̈)`` of that interpolant (RNEA);
3. :func:`project`: β = Φ⁺ũ in the L2([0, T]) norm, and err_P;
4. :func:`verify`: simulate Φβ and measure where it ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..dynamics import inverse_dynamics, simulate
from ..kinematics import ee_positions, ee_velocities
from ..robot import Robot
from ..trajectory import Trajectory
from .batch import ReachBatch
from .kernels import Interpolator, Projector, combine, combine_about

__all__ = [
    "Interpolation",
    "Projection",
    "ForwardCheck",
    "interpolate",
    "ideal_torques",
    "project",
    "verify",
]


@dataclass(frozen=True, eq=False)
class Interpolation:
    """Step 1's result: ``alpha`` (M, K); ``trajectory`` (M signals) with exact
    derivatives; ``err_interpolation`` (M,) [rad, rad/s] how far it misses the conditions."""

    alpha: NDArray[np.float64]
    trajectory: Trajectory
    err_interpolation: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Projection:
    """Step 3's result: ``beta`` (M, K); ``torques_ideal`` (M, N+1, nv) [N·m] the
    torque ũ it approximates; ``err_projection`` (M,) [N·m·s^½] = sqrt(∫‖ũ − Φβ‖² dt)."""

    beta: NDArray[np.float64]
    torques_ideal: NDArray[np.float64]
    err_projection: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ForwardCheck:
    """Step 4's result: the simulated response to Φβ (M signals) and its final errors.

    ``err_forward`` (M,) [rad, rad/s]: final joint posture and velocity against
    the target; ``err_forward_ee`` (M,) [m, m/s]: final hand position and speed;
    ``torques`` (M, N+1, nv) [N·m]: Φβ.
    """

    trajectory: Trajectory
    torques: NDArray[np.float64]
    err_forward: NDArray[np.float64]
    err_forward_ee: NDArray[np.float64]


def interpolate(responses: Trajectory, batch: ReachBatch, interpolator: Interpolator) -> Interpolation:
    """Step 1: the minimum-norm α meeting the batch's conditions, and its interpolant.

    ``responses``: Θ (K signals) from rest at ``batch.q0``; ``interpolator``: the
    factorised conditions for ``batch.rows`` (:meth:`Interpolator.build`).
    """
    alpha = interpolator.solve(batch.rhs())
    q = combine_about(alpha, responses.q, batch.q0)
    v = combine(alpha, responses.v)
    a = combine(alpha, responses.a)
    return Interpolation(alpha, Trajectory(responses.t, q, v, a), batch.residuals(q, v))


def ideal_torques(robot: Robot, interpolation: Interpolation) -> NDArray[np.float64]:
    """Step 2: ũ = D(Θα) from the interpolant's exact derivatives: (M, N+1, nv) [N·m]."""
    tr = interpolation.trajectory
    return inverse_dynamics(robot, tr.q, tr.v, tr.a, check=False)


def project(projector: Projector, torques_ideal: NDArray[np.float64]) -> Projection:
    """Step 3: β = argmin ∫‖ũ − Φβ‖² dt and the projection error."""
    beta, err = projector.project(torques_ideal)
    return Projection(beta, torques_ideal, err)


def verify(robot: Robot, phi: NDArray[np.float64], beta: NDArray[np.float64], batch: ReachBatch, duration: float) -> ForwardCheck:
    """Step 4: forward-simulate Φβ (all M in lockstep) from rest at q0 and measure the final errors."""
    u = combine(beta, phi)
    fwd = simulate(robot, u, batch.q0, duration)
    qT, vT = fwd.q[:, -1], fwd.v[:, -1]
    qt = batch.q_target
    err_f = np.sqrt(np.sum(robot.difference(qT, qt) ** 2, 1) + np.sum(vT**2, 1))
    p_goal = ee_positions(robot, qt)
    p_end = ee_positions(robot, qT)
    pd_end = ee_velocities(robot, qT, vT)
    err_ee = np.sqrt(np.sum((p_end - p_goal) ** 2, 1) + np.sum(pd_end**2, 1))
    return ForwardCheck(fwd, u, err_f, err_ee)
