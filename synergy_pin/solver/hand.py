"""Step 1 for a hand target: the combinators found from the hand constraint itself.

For a hand target p* the interpolant must end with the hand at p* and at rest:

    h(q0 + Δ_T α) = p*,     θ̇(T) α = 0,

(the conditions at t = 0 hold by construction), where ``Δ_T = θ(T) − q0`` and h
is the end effector's position on the task axes. On a redundant arm many α
meet these; we take the one of least ``αᵀWα`` — the *criterion* (see
:data:`CRITERIA`) — by a sequential, minimum-norm Gauss–Newton iteration:
each step solves the constraints linearised with Pinocchio's frame Jacobian,

    minimise αᵀWα   subject to   J Δ_T α = p* − h(q_k) + J Δ_T α_k,   θ̇(T) α = 0,

(and the joint limits at every sample, as a QP, when they bind). Its fixed
points are exactly the KKT points of the nonlinear problem. The iteration
starts from the joint-space solution to an inverse-kinematics posture, which
is feasible already; the synergies, not an IK heuristic, then resolve the
redundancy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import UnreachableTargetError
from ..robot import Robot
from .bounds import SampledBounds
from .qp import compress_equalities

__all__ = ["CRITERIA", "HandSolve", "hand_metric", "min_metric_solution", "solve_hand", "solve_hand_batch"]

#: Redundancy criteria: the metric W of ``αᵀWα`` that picks among hand-space solutions.
#:
#: - ``"norm"``: W = I, the paper's minimum-norm combinators, as in the joint-space solve;
#: - ``"motion"``: W = ∫(θ−q0)ᵀ(θ−q0) dt, the plan that moves the joints least (L2 over time);
#: - ``"effort"``: W = ∫ΦᵀΦ dt, the combination of least synergy torque in L2.
CRITERIA = ("norm", "motion", "effort")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class HandSolve:
    """One hand-space solve: ``alpha`` (K,), the hand miss ``hand_error`` [m] at T, ``iterations``."""

    alpha: NDArray[np.float64]
    hand_error: float
    iterations: int
    limits_active: bool


def hand_metric(criterion: str, theta_q: NDArray[np.float64], q0: NDArray[np.float64], phi: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The metric W (K, K) of a criterion, ``None`` for the identity.

    ``theta_q``, ``phi``: (K, N+1, nv); ``w``: (N+1,) trapezoidal weights [s].
    Scaled to unit mean diagonal, so damping and tolerances mean the same for every criterion.
    """
    if criterion == "norm":
        return None
    X = (theta_q - q0) if criterion == "motion" else phi
    Xw = X * np.sqrt(w)[None, :, None]
    K = X.shape[0]
    Wm = Xw.reshape(K, -1) @ Xw.reshape(K, -1).T
    Wm /= max(float(np.mean(np.diag(Wm))), 1e-300)
    return Wm + 1e-12 * np.eye(K)  # responses that barely move would make W singular


def _hand(robot: Robot, data: pin.Data, q: NDArray[np.float64], axes: list[int]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    q_pin = robot.to_pinocchio(q)
    J = pin.computeFrameJacobian(robot.model, data, q_pin, robot.ee_frame_id, _LWA)[:3]
    pin.updateFramePlacement(robot.model, data, robot.ee_frame_id)
    return data.oMf[robot.ee_frame_id].translation[axes].copy(), J[axes]


def min_metric_solution(A: NDArray[np.float64], b: NDArray[np.float64], Winv_half: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """argmin αᵀWα s.t. A α = b, with ``Winv_half`` = W^{-1/2} (``None``: W = I)."""
    if Winv_half is None:
        return np.linalg.lstsq(A, b, rcond=None)[0]
    z = np.linalg.lstsq(A @ Winv_half, b, rcond=None)[0]
    return Winv_half @ z


def _restore(
    robot: Robot,
    data: pin.Data,
    q0: NDArray[np.float64],
    delta_T: NDArray[np.float64],
    C_rest: NDArray[np.float64],
    d_rest: NDArray[np.float64],
    p_star: NDArray[np.float64],
    axes: list[int],
    alpha: NDArray[np.float64],
    p: NDArray[np.float64],
    J: NDArray[np.float64],
    err: float,
    Winv_half: NDArray[np.float64] | None,
    rtol: float,
    tol: float,
    steps: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """Up to ``steps`` minimum-norm Newton corrections δ back onto the constraints (kept only when they help)."""
    for _ in range(steps):
        if err < tol:
            break
        A = np.vstack([J @ delta_T, C_rest])
        b = np.concatenate([p_star - p, d_rest - C_rest @ alpha])
        Ac, bc = compress_equalities(A, b, rtol)
        trial = alpha + min_metric_solution(Ac, bc, Winv_half)
        p_t, J_t = _hand(robot, data, q0 + delta_T @ trial, axes)
        e_t = float(np.linalg.norm(p_star - p_t))
        if not e_t < err:
            break
        alpha, p, J, err = trial, p_t, J_t, e_t
    return alpha, p, J, err


def solve_hand(
    robot: Robot,
    q0: NDArray[np.float64],
    delta_T: NDArray[np.float64],
    C_rest: NDArray[np.float64],
    d_rest: NDArray[np.float64],
    p_target: NDArray[np.float64],
    alpha0: NDArray[np.float64],
    *,
    metric: NDArray[np.float64] | None = None,
    bounds: SampledBounds | None = None,
    tol: float = 1e-12,
    max_iter: int = 60,
    rtol: float = 1e-9,
    best_fit: bool = False,
) -> HandSolve:
    """Combinators α (K,) that put the hand at ``p_target`` (3,) [m] at T, at rest.

    ``delta_T``: (nv, K) the responses' final displacements θ_k(T) − q0;
    ``C_rest`` (R, K), ``d_rest`` (R,): the other linear conditions (start at rest,
    final velocity); ``alpha0``: a feasible or nearly feasible start (the
    joint-space solution to an IK posture); ``metric``: W (K, K) of the
    criterion (``None``: W = I); ``bounds``: joint limits on the plan, or ``None``.
    Converges when the hand misses by less than ``tol`` [m] and the step has
    stopped; raises :class:`UnreachableTargetError` when it cannot get within
    1e-9 m, unless ``best_fit``: then the closest α found is returned (its
    ``hand_error`` says how far it misses).
    """
    axes = list(robot.task_axes)
    data = robot.model.createData()
    p_star = np.asarray(p_target, dtype=float)[axes]
    Winv_half = None
    if metric is not None:
        evals, evecs = np.linalg.eigh(metric)
        Winv_half = (evecs / np.sqrt(evals)) @ evecs.T
    alpha = alpha0.copy()
    W = np.eye(alpha.size) if metric is None else metric
    p, J = _hand(robot, data, q0 + delta_T @ alpha, axes)
    err = float(np.linalg.norm(p_star - p))
    used_limits = False
    it = 0

    for it in range(1, max_iter + 1):
        JD = J @ delta_T
        A = np.vstack([JD, C_rest])
        b = np.concatenate([p_star - p + JD @ alpha, d_rest])
        Ac, bc = compress_equalities(A, b, rtol)
        cand = min_metric_solution(Ac, bc, Winv_half)
        if bounds is not None and bounds.worst(cand) is not None:
            res = bounds.solve(W, np.zeros(alpha.size), Ac, bc, cand)
            if res.x is None:
                break
            cand, used_limits = res.x, True
        # Second-order correction: every trial point is pulled back onto the constraints by a few
        # Newton corrections, then judged by the objective alone (its hand miss must not grow).
        step, accepted = 1.0, False
        f0 = 0.5 * float(alpha @ W @ alpha)
        for _ in range(16):
            trial = alpha + step * (cand - alpha)
            p_t, J_t = _hand(robot, data, q0 + delta_T @ trial, axes)
            e_t = float(np.linalg.norm(p_star - p_t))
            trial, p_t, J_t, e_t = _restore(robot, data, q0, delta_T, C_rest, d_rest, p_star, axes, trial, p_t, J_t, e_t, Winv_half, rtol, tol, 4)
            if 0.5 * float(trial @ W @ trial) <= f0 and e_t <= max(err, tol):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        moved = float(np.linalg.norm(trial - alpha))
        alpha, p, J, err = trial, p_t, J_t, e_t
        if err < tol and moved <= 1e-9 * (1.0 + float(np.linalg.norm(alpha))):
            break
    # Pure Gauss-Newton corrections on the constraints: quadratic convergence to the manifold.
    alpha, p, J, err = _restore(robot, data, q0, delta_T, C_rest, d_rest, p_star, axes, alpha, p, J, err, Winv_half, rtol, tol, 10)
    if not err < max(1e-9, tol) and not best_fit:
        raise UnreachableTargetError(
            f"hand target {np.round(np.asarray(p_target, dtype=float), 6).tolist()} m is out of reach of this set's "
            f"responses (closest {err:.3g} m after {it} iterations); pick a target inside the workspace, or solve it "
            "through an inverse-kinematics posture (HandReach(..., mode='posture'))",
            target=np.asarray(p_target, dtype=float).tolist(), miss=err,
        )
    return HandSolve(alpha, err, it, used_limits)


# ------------------------------------------------------------------ batched
def _hands(robot: Robot, data: pin.Data, q: NDArray[np.float64], axes: list[int]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Hand positions (M, m) and task Jacobians (M, m, nv) at postures (M, nv)."""
    M = q.shape[0]
    P = np.empty((M, len(axes)))
    J = np.empty((M, len(axes), robot.nv))
    for i in range(M):
        P[i], J[i] = _hand(robot, data, q[i], axes)
    return P, J


def _min_norm_batch(A: NDArray[np.float64], b: NDArray[np.float64], rtol: float) -> NDArray[np.float64]:
    """Minimum-norm solutions (M, K) of A x = b for stacked (M, R, K), (M, R), dropping small singular values."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > rtol * s[:, :1]
    inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    c = np.einsum("mri,mr->mi", U, b) * inv
    return np.einsum("mik,mi->mk", Vt, c)


def solve_hand_batch(
    robot: Robot,
    q0: NDArray[np.float64],
    delta_T: NDArray[np.float64],
    C_rest: NDArray[np.float64],
    p_targets: NDArray[np.float64],
    alpha0: NDArray[np.float64],
    *,
    metric: NDArray[np.float64] | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
    rtol: float = 1e-9,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """:func:`solve_hand` for M targets (M, 3) at once, without joint limits; never raises.

    The same iteration, vectorised over the targets (Pinocchio's kinematics
    per target, the linear algebra stacked). ``C_rest``'s right-hand side is
    zero (start at rest, end at rest). Returns α (M, K), the hand misses (M,) [m]
    and the iterations (M,); a miss above 1e-9 m means the target was not met.
    """
    axes = list(robot.task_axes)
    data = robot.model.createData()
    M, K = alpha0.shape
    p_star = np.asarray(p_targets, dtype=float)[:, axes]
    Winv_half = None
    W = np.eye(K) if metric is None else metric
    if metric is not None:
        evals, evecs = np.linalg.eigh(metric)
        Winv_half = (evecs / np.sqrt(evals)) @ evecs.T
    rest = np.broadcast_to(C_rest, (M,) + C_rest.shape)

    def solve(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        if Winv_half is None:
            return _min_norm_batch(A, b, rtol)
        return _min_norm_batch(A @ Winv_half, b, rtol) @ Winv_half.T

    def restore(alpha: NDArray[np.float64], P: NDArray[np.float64], J: NDArray[np.float64], err: NDArray[np.float64], steps: int):
        for _ in range(steps):
            todo = np.flatnonzero(err >= tol)
            if todo.size == 0:
                break
            A = np.concatenate([J[todo] @ delta_T, rest[todo]], axis=1)
            b = np.concatenate([p_star[todo] - P[todo], -np.einsum("rk,mk->mr", C_rest, alpha[todo])], axis=1)
            trial = alpha[todo] + solve(A, b)
            Pt, Jt = _hands(robot, data, q0 + trial @ delta_T.T, axes)
            et = np.linalg.norm(p_star[todo] - Pt, axis=1)
            better = et < err[todo]
            idx = todo[better]
            alpha[idx], P[idx], J[idx], err[idx] = trial[better], Pt[better], Jt[better], et[better]
            if not better.any():
                break
        return alpha, P, J, err

    alpha = alpha0.copy()
    P, J = _hands(robot, data, q0 + alpha @ delta_T.T, axes)
    err = np.linalg.norm(p_star - P, axis=1)
    iters = np.zeros(M, dtype=np.int64)
    active = np.ones(M, dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        JD = J[idx] @ delta_T
        A = np.concatenate([JD, rest[idx]], axis=1)
        b = np.concatenate([p_star[idx] - P[idx] + np.einsum("mrk,mk->mr", JD, alpha[idx]), np.zeros((idx.size, C_rest.shape[0]))], axis=1)
        cand = solve(A, b)
        f0 = 0.5 * np.einsum("mk,kl,ml->m", alpha[idx], W, alpha[idx])
        step = np.ones(idx.size)
        done = np.zeros(idx.size, dtype=bool)
        new_a, new_P, new_J, new_e = alpha[idx].copy(), P[idx].copy(), J[idx].copy(), err[idx].copy()
        for _ in range(16):
            left = np.flatnonzero(~done)
            if left.size == 0:
                break
            tr = alpha[idx[left]] + step[left, None] * (cand[left] - alpha[idx[left]])
            Pt, Jt = _hands(robot, data, q0 + tr @ delta_T.T, axes)
            et = np.linalg.norm(p_star[idx[left]] - Pt, axis=1)
            tr, Pt, Jt, et = restore(tr, Pt, Jt, et, 4)
            ft = 0.5 * np.einsum("mk,kl,ml->m", tr, W, tr)
            ok = (ft <= f0[left]) & (et <= np.maximum(err[idx[left]], tol))
            acc = left[ok]
            new_a[acc], new_P[acc], new_J[acc], new_e[acc] = tr[ok], Pt[ok], Jt[ok], et[ok]
            done[acc] = True
            step[left[~ok]] *= 0.5
        moved = np.linalg.norm(new_a - alpha[idx], axis=1)
        iters[idx[done]] += 1
        alpha[idx[done]], P[idx[done]], J[idx[done]], err[idx[done]] = new_a[done], new_P[done], new_J[done], new_e[done]
        f1 = 0.5 * np.einsum("mk,kl,ml->m", alpha[idx], W, alpha[idx])
        settled = (moved <= 1e-7 * (1.0 + np.linalg.norm(alpha[idx], axis=1))) | (f0 - f1 <= 1e-8 * f0)
        stop = ~done | ((err[idx] < tol) & settled)
        active[idx[stop]] = False
    alpha, P, J, err = restore(alpha, P, J, err, 10)
    return alpha, err, iters
