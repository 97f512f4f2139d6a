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

This module holds the criteria and the batched solve of many targets without
joint limits (:func:`solve_hand_batch`); one target with its limits goes
through the general solve of :mod:`.hand_path` (hand conditions at any
samples, and a final hand velocity), of which the point-to-point reach is the
simplest case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..compiled import hand_runner
from ..compiled.hand import HandLibrary
from ..kinematics import frame_jacobian, scratch_data
from ..robot import Robot

__all__ = ["CRITERIA", "HandSolve", "hand_metric", "min_metric_solution", "solve_hand_batch"]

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
    J = frame_jacobian(robot.model, data, q_pin, robot.ee_frame_id)[:3]
    pin.updateFramePlacement(robot.model, data, robot.ee_frame_id)
    return data.oMf[robot.ee_frame_id].translation[axes].copy(), J[axes]


def min_metric_solution(A: NDArray[np.float64], b: NDArray[np.float64], Winv_half: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """argmin αᵀWα s.t. A α = b, with ``Winv_half`` = W^{-1/2} (``None``: W = I)."""
    if Winv_half is None:
        return np.asarray(np.linalg.lstsq(A, b, rcond=None)[0], dtype=np.float64)
    z = np.linalg.lstsq(A @ Winv_half, b, rcond=None)[0]
    return Winv_half @ z


# ------------------------------------------------------------------ batched
def _hands(robot: Robot, data: pin.Data, q: NDArray[np.float64], axes: list[int], lib: HandLibrary | None
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Hand positions (M, m) and task Jacobians (M, m, nv) at postures (M, nv).

    ``lib``, the compiled hand kinematics (:func:`~synergy_pin.compiled.hand_runner`, asked once per solve), does
    all M in one call; ``None``: Pinocchio, one posture at a time.
    """
    if lib is not None:
        P3, J3, _ = lib.batch(q)
        return P3[:, axes], J3[:, axes]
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


#: Margin of :class:`_RestNullSpace`: a target takes the null-space solve where every singular value the
#: stacked SVD keeps is this many times above its truncation threshold, and every one it drops this many
#: times below; elsewhere the stacked SVD itself.
NULL_SPACE_MARGIN = 1e3


class _RestNullSpace:
    """Minimum-norm solutions of ``[H; C] x = [h; c]`` for M hand blocks H (M, m, K) and one constant C (R, K),
    as the stacked SVD of :func:`_min_norm_batch` gives them, at a fraction of its cost.

    That SVD, of an (m + R, K) matrix per target and step, costs most of a hand-space solve, while C (the
    conditions at 0 and the rest at T) is the same for every target and step. With C = U S Vᵀ split at its
    rank r into the kept directions V_r and the null space N: ``x = C⁺c + N z`` meets the C rows for every z,
    and since C⁺c ⊥ N z the least-norm x takes the least-norm z of ``(H N) z = h − H C⁺c``: one SVD of the
    small (m, K − r) block. r is C's rank as the stacked SVD sees it, relative to the whole matrix's scale
    (a reduced set's responses all end at rest, so its C is round-off and r = 0: the hand rows alone).
    That is the stacked solution itself for a target whose singular values all sit clearly on one side of
    its stacked truncation (:data:`NULL_SPACE_MARGIN`, checked with bounds on the stacked matrix's singular
    values, for each target alone: which way a target is solved never depends on the rest of the batch),
    up to the rows both drop: they perturb it by at most their size over the smallest value kept
    (1e-6 relative at the margin; round-off for C's rows at 0, and a reduced set's rest rows, which are
    round-off themselves: 1e-12 relative measured on ur5, panda and the planar 3-DOF arm). The other
    targets take the stacked SVD.
    """

    def __init__(self, C: NDArray[np.float64], m: int, rtol: float) -> None:
        self.C, self.m, self.rtol = C, m, rtol
        U, self.s, Vt = np.linalg.svd(C, full_matrices=True)
        self.U, self.V = U, Vt.T
        self._parts: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    def _split(self, r: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(C⁺ on the first r directions (K, R), the other K − r directions N (K, K − r))."""
        if r not in self._parts:
            pinv = (self.V[:, :r] / self.s[:r]) @ self.U[:, :r].T
            self._parts[r] = (pinv, np.ascontiguousarray(self.V[:, r:]))
        return self._parts[r]

    def solve(self, H: NDArray[np.float64], h: NDArray[np.float64], c: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """x (M, K) for H (M, m, K), h (M, m) and c (M, R) (``None``: zeros)."""
        M, m, K = H.shape
        s, margin = self.s, NULL_SPACE_MARGIN
        hF = np.sqrt(np.einsum("mik,mik->m", H, H))  # ‖H‖F per target
        top = float(s[0]) if s.size else 0.0
        # Each target's stacked matrix has its largest singular value in [max(top, ‖H‖F/√m), √2 max(top, ‖H‖F)],
        # so its SVD cuts between t_lo and t_hi. C's rank as that SVD sees it is r where no singular value of
        # C lies near the cut. Decided target by target: a target's x never depends on the others in the batch.
        t_lo = self.rtol * np.maximum(top, hF / np.sqrt(m))
        t_hi = self.rtol * np.sqrt(2.0) * np.maximum(top, hF)
        kept = np.count_nonzero(s[None, :] > margin * t_hi[:, None], axis=1)
        sure = (kept == np.count_nonzero(s[None, :] > t_lo[:, None] / margin, axis=1)) & (K - kept >= m)
        x = np.empty((M, K))
        todo = np.ones(M, dtype=bool)
        for r in (np.unique(kept[sure]) if sure.any() else ()):
            rows = np.flatnonzero(sure & (kept == r))
            pinv, N = self._split(int(r))
            Hr = H[rows]
            xp = c[rows] @ pinv.T if c is not None and r > 0 else None  # (n, K)
            B = Hr @ N  # (n, m, K − r)
            rhs = h[rows] - np.einsum("mik,mk->mi", Hr, xp) if xp is not None else h[rows]
            U, sv, Vt = np.linalg.svd(B, full_matrices=False)
            # The stacked matrix is [[H V_r, B], [S_r, 0]] in these coordinates: its smallest singular value is
            # at least σ(B) σ(S_r) / (σ(B) + σ(S_r) + ‖H‖) (σ(B) itself when r = 0).
            sb = sv[:, -1]
            low = sb if r == 0 else sb * s[r - 1] / (sb + s[r - 1] + hF[rows])
            ok = low > margin * t_hi[rows]
            z = np.einsum("mik,mi->mk", Vt, np.einsum("mri,mr->mi", U, rhs) / np.where(ok[:, None], sv, 1.0))
            x[rows[ok]] = (z @ N.T if xp is None else xp + z @ N.T)[ok]
            todo[rows[ok]] = False
        if todo.any():
            bad = np.flatnonzero(todo)
            x[bad] = self._stacked(H[bad], h[bad], None if c is None else c[bad])
        return x

    def _stacked(self, H: NDArray[np.float64], h: NDArray[np.float64], c: NDArray[np.float64] | None) -> NDArray[np.float64]:
        M = H.shape[0]
        A = np.concatenate([H, np.broadcast_to(self.C, (M,) + self.C.shape)], axis=1)
        b = np.concatenate([h, np.zeros((M, self.C.shape[0])) if c is None else c], axis=1)
        return _min_norm_batch(A, b, self.rtol)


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
    """The hand-space solve for M targets (M, 3) at once, without joint limits; never raises.

    The same iteration, vectorised over the targets (Pinocchio's kinematics
    per target, the linear algebra stacked). ``C_rest``'s right-hand side is
    zero (start at rest, end at rest). Returns α (M, K), the hand misses (M,) [m]
    and the iterations (M,); a miss above 1e-9 m means the target was not met.
    """
    axes = list(robot.task_axes)
    data = scratch_data(robot.model)
    lib = hand_runner(robot)
    M, K = alpha0.shape
    p_star = np.asarray(p_targets, dtype=float)[:, axes]
    Winv_half = None
    W = np.eye(K) if metric is None else metric
    if metric is not None:
        evals, evecs = np.linalg.eigh(metric)
        Winv_half = (evecs / np.sqrt(evals)) @ evecs.T
    rows = _RestNullSpace(C_rest if Winv_half is None else C_rest @ Winv_half, len(axes), rtol)

    def solve(H: NDArray[np.float64], h: NDArray[np.float64], c: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """The least-(W-)norm x with H x = h (the hand rows) and C_rest x = c (``None``: 0)."""
        if Winv_half is None:
            return rows.solve(H, h, c)
        return rows.solve(H @ Winv_half, h, c) @ Winv_half.T

    def restore(alpha: NDArray[np.float64], P: NDArray[np.float64], J: NDArray[np.float64], err: NDArray[np.float64], steps: int):
        for _ in range(steps):
            todo = np.flatnonzero(err >= tol)
            if todo.size == 0:
                break
            trial = alpha[todo] + solve(J[todo] @ delta_T, p_star[todo] - P[todo],
                                        -np.einsum("rk,mk->mr", C_rest, alpha[todo]))
            Pt, Jt = _hands(robot, data, q0 + trial @ delta_T.T, axes, lib)
            et = np.linalg.norm(p_star[todo] - Pt, axis=1)
            better = et < err[todo]
            idx = todo[better]
            alpha[idx], P[idx], J[idx], err[idx] = trial[better], Pt[better], Jt[better], et[better]
            if not better.any():
                break
        return alpha, P, J, err

    alpha = alpha0.copy()
    P, J = _hands(robot, data, q0 + alpha @ delta_T.T, axes, lib)
    err = np.linalg.norm(p_star - P, axis=1)
    iters = np.zeros(M, dtype=np.int64)
    active = np.ones(M, dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        a_i = alpha[idx]
        JD = J[idx] @ delta_T
        cand = solve(JD, p_star[idx] - P[idx] + np.einsum("mrk,mk->mr", JD, a_i), None)
        # A target already met whose whole Gauss–Newton step is below the settled threshold has converged:
        # a line search could only add a fraction of that step (the objective's change is then round-off,
        # so it halved ~14 times to a step of ~1e-13 relative) and the iteration would stop after it anyway.
        met = (err[idx] < tol) & (np.linalg.norm(cand - a_i, axis=1) <= 1e-7 * (1.0 + np.linalg.norm(a_i, axis=1)))
        if met.any():
            active[idx[met]] = False
            keep = ~met
            if not keep.any():
                continue
            idx, a_i, cand = idx[keep], a_i[keep], cand[keep]
        f0 = 0.5 * np.einsum("mk,kl,ml->m", a_i, W, a_i)
        # The line search on the targets still left (``left``, in order); each trial's arithmetic is
        # that of the whole batch's, only taken on fewer rows.
        d_i, p_i, e_max = cand - a_i, p_star[idx], np.maximum(err[idx], tol)
        step = np.ones(idx.size)
        done = np.zeros(idx.size, dtype=bool)
        new_a, new_P, new_J, new_e = a_i.copy(), P[idx], J[idx], err[idx]
        left = np.arange(idx.size)
        for _ in range(16):
            full = left.size == idx.size
            tr = a_i + step[:, None] * d_i if full else a_i[left] + step[left, None] * d_i[left]
            Pt, Jt = _hands(robot, data, q0 + tr @ delta_T.T, axes, lib)
            et = np.linalg.norm((p_i if full else p_i[left]) - Pt, axis=1)
            if np.any(et >= tol):
                tr, Pt, Jt, et = restore(tr, Pt, Jt, et, 4)
            ft = 0.5 * np.einsum("mk,kl,ml->m", tr, W, tr)
            ok = (ft <= f0[left]) & (et <= e_max[left])
            acc = left[ok]
            new_a[acc], new_P[acc], new_J[acc], new_e[acc] = tr[ok], Pt[ok], Jt[ok], et[ok]
            done[acc] = True
            if acc.size == left.size:
                break
            left = left[~ok]
            step[left] *= 0.5
        moved = np.linalg.norm(new_a - a_i, axis=1)
        iters[idx[done]] += 1
        alpha[idx[done]], P[idx[done]], J[idx[done]], err[idx[done]] = new_a[done], new_P[done], new_J[done], new_e[done]
        a_i = alpha[idx]
        f1 = 0.5 * np.einsum("mk,kl,ml->m", a_i, W, a_i)
        settled = (moved <= 1e-7 * (1.0 + np.linalg.norm(a_i, axis=1))) | (f0 - f1 <= 1e-8 * f0)
        stop = ~done | ((err[idx] < tol) & settled)
        active[idx[stop]] = False
    alpha, P, J, err = restore(alpha, P, J, err, 10)
    return alpha, err, iters
