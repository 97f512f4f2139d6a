"""End-effector kinematics: positions, Jacobians, inverse kinematics, paths, workspace.

All functions take joint coordinates ``q`` with ``nv`` columns (see
:mod:`synergy_pin.robot.chart`) and return world-frame quantities of the robot's
end-effector frame. Positions are in metres. Each call works on scratch Pinocchio data of its
thread (:func:`scratch_data`, one per model and thread, made once), so calls
are independent of each other and no result depends on an earlier call.
"""

from __future__ import annotations

import math
import threading
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .compiled import hand_runner
from .exceptions import InvalidInputError, UnreachableTargetError
from .robot import Robot
from .validation import as_float_array, count
from .validation import seed as check_seed

__all__ = [
    "nearest_turn",
    "inverse_kinematics_closest",
    "ee_positions",
    "ee_velocities",
    "ee_jacobians",
    "frame_jacobian",
    "ee_jdot_qdot",
    "skeleton",
    "task_target",
    "inverse_kinematics",
    "straight_line_paths",
    "sample_workspace",
    "workspace_boundary",
    "PathKnots",
    "PATH_FAILURES",
    "scratch_data",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

_SCRATCH = threading.local()


def scratch_data(model: pin.Model) -> Any:
    """Pinocchio data for ``model``, made once per model and thread and reused by every call.

    ``model.createData()`` costs ~20 µs on a 6-DOF arm, more than the forward kinematics
    of one posture. Callers must read what they need from it before they call anything
    else that may use the same scratch data (every function here does: each copies its
    results out before it returns), and must not keep it.
    """
    cache: dict[int, tuple[Any, Any, tuple[int, int]]] | None = getattr(_SCRATCH, "data", None)
    if cache is None:
        cache = _SCRATCH.data = {}
    # Keyed by identity (a weak-keyed mapping would compare models with pin.Model.__eq__, which walks them).
    # The sizes guard against a model given frames or joints after its data was made.
    sizes = (model.nframes, model.njoints)
    hit = cache.get(id(model))
    if hit is not None and hit[0]() is model and hit[2] == sizes:
        return hit[1]
    data = model.createData()
    for key in [k for k, (ref, _, _) in cache.items() if ref() is None]:
        del cache[key]  # models that are gone
    cache[id(model)] = (weakref.ref(model), data, sizes)
    return data


def _compiled_hand(robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64] | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None] | None:
    """The compiled hand kinematics (p, J, J̇v, flat over postures) of ``q`` (..., nv) and ``v`` (broadcast to
    it), or ``None`` where Pinocchio's is used (the engine, the arm, or no postures)."""
    lib = hand_runner(robot)
    if lib is None or not q.size:
        return None
    flat_v = None if v is None else np.broadcast_to(v, q.shape).reshape(-1, robot.nv)
    return lib.batch(q.reshape(-1, robot.nv), flat_v)


def ee_positions(robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """End-effector positions. ``q``: (..., nv) [rad | m] -> (..., 3) [m].

    Where the engine is compiled, all postures in one call of the compiled hand kinematics
    (:mod:`synergy_pin.compiled.hand`, equal to round-off); else Pinocchio, one posture at a time.
    """
    q = np.asarray(q, dtype=float)
    fast = _compiled_hand(robot, q)
    if fast is not None:
        return fast[0].reshape(q.shape[:-1] + (3,))
    flat = robot.to_pinocchio(q.reshape(-1, robot.nv))
    out = np.empty((flat.shape[0], 3))
    m, d, f = robot.model, scratch_data(robot.model), robot.ee_frame_id
    for i in range(flat.shape[0]):
        pin.forwardKinematics(m, d, flat[i])
        out[i] = pin.updateFramePlacement(m, d, f).translation
    return out.reshape(q.shape[:-1] + (3,))


def skeleton(robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """World positions of every joint then the end effector at posture ``q`` (nv,): (njoints, 3) [m].

    Row 0 is the base (universe origin); drawing the rows as a polyline shows the arm.
    """
    m = robot.model
    d = scratch_data(m)
    pin.forwardKinematics(m, d, robot.to_pinocchio(np.asarray(q, dtype=float)))
    pts = [d.oMi[j].translation.copy() for j in range(m.njoints)]
    pts.append(pin.updateFramePlacement(m, d, robot.ee_frame_id).translation.copy())
    return np.array(pts)


def frame_jacobian(model: pin.Model, data: Any, q_pin: NDArray[np.float64], frame_id: int) -> NDArray[np.float64]:
    """Frame ``frame_id``'s Jacobian in world-aligned axes at ``q_pin`` (nq,): (6, nv) [m/rad | m/m; rad/rad].

    Pinocchio hands a one-joint model's 6 x 1 Jacobian back as a vector (6,); this keeps it (6, 1).
    """
    return np.asarray(pin.computeFrameJacobian(model, data, q_pin, frame_id, _LWA)).reshape(6, model.nv)


def ee_jacobians(robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Translational end-effector Jacobians in world axes: (..., nv) -> (..., 3, nv) [m/rad] (compiled, as
    :func:`ee_positions`, where the engine is)."""
    q = np.asarray(q, dtype=float)
    fast = _compiled_hand(robot, q)
    if fast is not None:
        return fast[1].reshape(q.shape[:-1] + (3, robot.nv))
    flat = robot.to_pinocchio(q.reshape(-1, robot.nv))
    out = np.empty((flat.shape[0], 3, robot.nv))
    m, d, f = robot.model, scratch_data(robot.model), robot.ee_frame_id
    for i in range(flat.shape[0]):
        out[i] = frame_jacobian(m, d, flat[i], f)[:3]
    return out.reshape(q.shape[:-1] + (3, robot.nv))


def ee_velocities(robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """End-effector linear velocities ``J(q) v``: (..., nv), (..., nv) -> (..., 3) [m/s]."""
    J = ee_jacobians(robot, q)
    return np.einsum("...ij,...j->...i", J, np.asarray(v, dtype=float))


def ee_jdot_qdot(robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The hand's velocity-product acceleration ``J̇(q, v) v``: (..., nv), (..., nv) -> (..., 3) [m/s²].

    Pinocchio's classical frame acceleration at zero joint acceleration (so the
    hand acceleration is ``J q̈ + J̇ q̇``).
    """
    q = np.asarray(q, dtype=float)
    fast = _compiled_hand(robot, q, np.asarray(v, dtype=float))
    if fast is not None:
        assert fast[2] is not None  # given v
        return fast[2].reshape(q.shape[:-1] + (3,))
    flat = robot.to_pinocchio(q.reshape(-1, robot.nv))
    vel = np.asarray(v, dtype=float).reshape(-1, robot.nv)
    out = np.empty((flat.shape[0], 3))
    m, d, f = robot.model, scratch_data(robot.model), robot.ee_frame_id
    zero = np.zeros(robot.nv)
    for i in range(flat.shape[0]):
        pin.forwardKinematics(m, d, flat[i], vel[i], zero)
        out[i] = pin.getFrameClassicalAcceleration(m, d, f, _LWA).linear
    return out.reshape(q.shape[:-1] + (3,))


def task_target(robot: Robot, target: ArrayLike, name: str = "ee_target") -> NDArray[np.float64]:
    """Validate an end-effector target and return it as a full (3,) world point [m].

    A planar arm accepts its two task coordinates (e.g. ``(x, y)``); a 3-D
    point must then lie in the arm's plane.
    """
    try:
        flat = np.ravel(np.asarray(target))
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a point [m] ({exc})") from None
    arr = as_float_array(name, flat, (None,))
    axes = robot.task_axes
    if arr.size == len(axes) and arr.size < 3:
        full = ee_positions(robot, robot.q0).copy()
        full[list(axes)] = arr
        arr = full
    coords = f"{len(axes)} or 3 coordinates" if len(axes) < 3 else "3 coordinates"
    arr = as_float_array(name, arr, (3,), hint=f"give {coords} in metres")
    if len(axes) < 3:
        plane = ee_positions(robot, robot.q0)
        off = [i for i in range(3) if i not in axes]
        gap = float(np.max(np.abs(arr[off] - plane[off])))
        if gap > 1e-6:
            raise UnreachableTargetError(
                f"{name} {arr.tolist()} is {gap:.3g} m off the plane the planar arm moves in; "
                f"give only the {'/'.join('xyz'[i] for i in axes)} coordinates"
            )
    return arr


def inverse_kinematics(
    robot: Robot,
    target: ArrayLike,
    *,
    q_init: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 300,
    damping: float = 1e-3,
    restarts: int = 16,
    seed: int = 0,
    closest: bool = False,
) -> NDArray[np.float64]:
    """Joint posture (nv,) [rad | m] whose end effector is at ``target`` [m].

    Damped least squares (Levenberg-Marquardt) on the task axes, started from
    ``q_init`` (default: ``robot.q0``), with every iterate projected into the
    joint limits. If that start does not converge, up to ``restarts`` seeded
    random postures within the limits are tried. Among redundant solutions the
    one reached from ``q_init`` is returned (damped least squares takes
    minimum-norm steps, so it stays close to the start posture); when restarts
    are needed, the converged solution closest to ``q_init`` wins.

    Raises :class:`UnreachableTargetError` when no posture within the limits
    puts the end effector within ``tol`` metres of the target, unless
    ``closest``: then the posture reached from ``q_init`` that came closest is
    returned (a start for solvers that judge reachability themselves).
    """
    p_target = task_target(robot, target)
    check_seed(seed)
    axes = list(robot.task_axes)
    start = robot.q0 if q_init is None else robot.check_configuration("q_init", q_init)
    lo, hi = robot.lower, robot.upper
    m, d, f = robot.model, scratch_data(robot.model), robot.ee_frame_id
    hand = hand_runner(robot)
    p_axes = p_target[axes]
    damped = damping**2 * np.eye(len(axes))

    def solve_from(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, float]:
        q = q.copy()
        err = best = np.inf
        for _ in range(max_iter):
            if hand is not None:  # the compiled hand kinematics (equal to round-off)
                P, J3, _ = hand.batch(q[None])
                J, e = J3[0, axes], p_axes - P[0, axes]
            else:
                J = frame_jacobian(m, d, robot.to_pinocchio(q), f)[axes, :]
                pin.updateFramePlacement(m, d, f)
                e = p_axes - d.oMf[f].translation[axes]
            err = math.sqrt(float(e.dot(e)))  # np.linalg.norm's own arithmetic for a vector
            best = min(best, err)
            if err < tol:
                break
            JJt = J @ J.T + damped
            q = np.minimum(np.maximum(q + J.T @ np.linalg.solve(JJt, e), lo), hi)  # np.clip's values, without its overhead
        return q, err, best

    best: tuple[NDArray[np.float64], float] | None = None
    q, err, nearest = solve_from(start)
    if err < tol or closest:
        return nearest_turn(robot, q, start)
    rng = np.random.default_rng(seed)
    flo, fhi = robot.finite_limits()
    for _ in range(restarts):
        q, err, near = solve_from(flo + (fhi - flo) * rng.random(robot.nv))
        nearest = min(nearest, near)
        if err < tol:
            dist = float(np.linalg.norm(robot.difference(q, start)))
            if best is None or dist < best[1]:
                best = (q, dist)
    if best is None:
        raise UnreachableTargetError(
            f"end-effector target {np.round(p_target, 6).tolist()} m is out of reach of "
            f"'{robot.source}' within its joint limits (closest approach {nearest:.3g} m); "
            "pick a target inside the workspace"
        )
    return nearest_turn(robot, best[0], start)


def inverse_kinematics_closest(
    robot: Robot,
    targets: ArrayLike,
    *,
    q_init: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 300,
    damping: float = 1e-3,
) -> NDArray[np.float64]:
    """:func:`inverse_kinematics` with ``closest=True`` for M hand targets (M, 3) [m] at once: (M, nv).

    The same damped least squares from ``q_init``, every target's iteration in
    lockstep (one compiled kinematics call and one stacked 3x3 solve per
    iteration for all of them), each target stopping where the one-target
    solve stops; equal to it to round-off. Without the compiled kinematics
    (:func:`~synergy_pin.compiled.hand_runner`), it is the one-target solve in
    a loop, bit for bit.
    """
    arr = np.atleast_2d(np.asarray(targets, dtype=float))
    hand = hand_runner(robot)
    if hand is None or arr.shape[0] < 2:
        return np.array([inverse_kinematics(robot, p, q_init=q_init, tol=tol, max_iter=max_iter, damping=damping,
                                            closest=True) for p in arr]).reshape(arr.shape[0], robot.nv)
    p_axes = np.array([task_target(robot, p) for p in arr])[:, list(robot.task_axes)]
    start = robot.q0 if q_init is None else robot.check_configuration("q_init", q_init)
    axes = list(robot.task_axes)
    lo, hi = robot.lower, robot.upper
    damped = damping**2 * np.eye(len(axes))
    q = np.repeat(start[None], arr.shape[0], axis=0)
    live = np.arange(arr.shape[0])
    for _ in range(max_iter):
        P, J3, _ = hand.batch(q[live])
        J, e = J3[:, axes], p_axes[live] - P[:, axes]
        err = np.sqrt(np.einsum("mi,mi->m", e, e))
        going = err >= tol
        if not going.any():
            break
        live, J, e = live[going], J[going], e[going]
        JJt = J @ J.transpose(0, 2, 1) + damped
        step = np.einsum("mji,mj->mi", J, np.linalg.solve(JJt, e[:, :, None])[:, :, 0])
        q[live] = np.minimum(np.maximum(q[live] + step, lo), hi)
    return nearest_turn(robot, q, start)


def nearest_turn(robot: Robot, q: NDArray[np.float64], start: NDArray[np.float64]) -> NDArray[np.float64]:
    """``q`` (nv,) with each angle moved by whole turns to the value nearest ``start`` that its joint limits
    allow: the same hand posture, and the displacement a plan from ``start`` must make. Damped least squares
    can end a full turn away where a joint's limits span more than 2π (a shoulder at π with limits ±3.9 rad
    turned by −6.4 rad to −3.3 rad instead of +0.16 rad to 3.0 rad), and the plan then moves the whole turn."""
    near = start + robot.difference(q, start)
    # only angles that do move by a turn (elsewhere ``near`` is ``q`` up to round-off, and ``q`` stays bit for bit)
    ok = robot.angular & (np.abs(near - q) > np.pi) & (near >= robot.lower) & (near <= robot.upper)
    return np.where(ok, near, q)


# ---------------------------------------------------------------------- paths
#: Why a straight-line path is dropped, in the order the causes are checked.
PATH_FAILURES = ("numerical failure", "singular", "joint limits", "off the line")


@dataclass(frozen=True)
class PathKnots:
    """Joint-space samples of straight end-effector paths, parametrised by s ∈ [0, 1].

    ``q``, ``dq``, ``ddq``: (K, S+1, nv) joint coordinates and their first and
    second derivatives with respect to the path parameter ``s`` (knots at
    ``s = linspace(0, 1, S+1)``). ``ok``: (K,) True where the path stayed inside
    the joint limits, away from singularities and on the straight line.
    ``reasons``: (K,) why each path is not ok (one of :data:`PATH_FAILURES`, the
    first that applies), ``""`` for the good ones; ``conditioning``: (K,) the
    smallest singular value ratio of the task Jacobian along each path (0 where
    it became singular). The knots of a path that is not ok are not meaningful.
    """

    s: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    ok: NDArray[np.bool_]
    p_start: NDArray[np.float64]
    p_end: NDArray[np.float64]
    reasons: tuple[str, ...] = ()
    conditioning: NDArray[np.float64] | None = None

    def dropped(self) -> dict[str, int]:
        """How many paths were dropped for each reason (only reasons that occurred)."""
        return {r: n for r in PATH_FAILURES if (n := sum(1 for x in self.reasons if x == r))}


def straight_line_paths(
    robot: Robot,
    q_start: NDArray[np.float64],
    p_targets: NDArray[np.float64],
    *,
    n_knots: int = 100,
    min_conditioning: float = 0.1,
    tol: float = 1e-6,
) -> PathKnots:
    """Follow straight end-effector lines from ``q_start`` to each of ``p_targets``.

    The path is ``p(s) = p0 + s (p_k - p0)``. It is resolved at the
    acceleration level in ``s``: ``q'' = J⁺ (p'' - J̇ q') `` (plus a stabilising
    feedback on the task error, and damping of self-motion for redundant arms),
    integrated with RK4 on ``n_knots`` steps for all K paths in lockstep. The
    Jacobian and ``J̇ q'`` are analytic (Pinocchio's, or the compiled hand
    kinematics of :mod:`synergy_pin.compiled.hand` where the engine is compiled:
    all K paths in one C call, equal to round-off), so ``q'`` and ``q''`` are
    exact derivatives of the integrated path, not finite differences.

    ``q_start``: (nv,) [rad | m]; ``p_targets``: (K, 3) [m].
    A path is flagged not ``ok``, with its reason in ``reasons``, if its state
    stops being finite ("numerical failure"), if the task Jacobian's singular
    value ratio drops below ``min_conditioning`` ("singular"; a path whose
    ``J Jᵀ`` cannot be inverted stops there), if it leaves the joint limits
    ("joint limits") or if the hand strays more than ``tol`` metres from the
    line ("off the line"). A failing path never stops the others: it is frozen
    where it failed and the rest go on with the same arithmetic as if it had
    not been in the batch.
    """
    axes = list(robot.task_axes)
    m_dim = len(axes)
    K = p_targets.shape[0]
    nv = robot.nv
    m, d, f = robot.model, scratch_data(robot.model), robot.ee_frame_id
    p0 = ee_positions(robot, q_start)
    delta = p_targets - p0  # (K, 3): p'(s)
    kp, kd, kn = 400.0, 40.0, 20.0
    zeros = np.zeros(nv)
    conditioning = np.full(K, np.inf)
    worst_dev = np.zeros(K)
    failed = np.zeros(K, dtype=bool)  # non-finite state
    stuck = np.zeros(K, dtype=bool)  # J Jᵀ not invertible

    hand = hand_runner(robot)  # None: Pinocchio's kinematics, one path at a time
    Jb = np.empty((K, m_dim, nv))
    jdot = np.empty((K, m_dim))
    pb = np.empty((K, m_dim))
    eye = np.eye(nv)

    def accel(s: float, q_b: NDArray[np.float64], dq_b: NDArray[np.float64], track: bool) -> NDArray[np.float64]:
        # Pinocchio per path (analytic J and J̇q'), then the linear algebra batched over K.
        dead = failed | stuck
        bad = dead | ~np.all(np.isfinite(q_b), axis=1) | ~np.all(np.isfinite(dq_b), axis=1)
        if bad.any():
            failed[bad & ~dead] = True
            dead = failed | stuck
            q_b = np.where(dead[:, None], q_start, q_b)
            dq_b = np.where(dead[:, None], 0.0, dq_b)
        if hand is not None:  # the compiled kinematics, all paths in one call
            P3, J3, jd3 = hand.batch(q_b, dq_b)
            pb[:], Jb[:], jdot[:] = P3[:, axes], J3[:, axes], jd3[:, axes]  # type: ignore[index]
        else:
            Q = robot.to_pinocchio(q_b)
            for k in range(K):
                pin.forwardKinematics(m, d, Q[k], dq_b[k], zeros)
                jdot[k] = pin.getFrameClassicalAcceleration(m, d, f, _LWA).linear[axes]
                pb[k] = pin.updateFramePlacement(m, d, f).translation[axes]
                Jb[k] = frame_jacobian(m, d, Q[k], f)[axes, :]
        JJt = Jb @ Jb.transpose(0, 2, 1)
        # A J Jᵀ that cannot be inverted stops its path (the solve below would raise for the whole batch).
        ev = np.linalg.eigvalsh(JJt)
        newly = ~dead & ~(ev[:, 0] > 1e-14 * np.maximum(ev[:, -1], 1e-300))
        if newly.any():
            stuck[newly] = True
            conditioning[newly] = 0.0
            dead = failed | stuck
        e_p = p0[axes] + s * delta[:, axes] - pb
        if not dead.any():
            acc = _path_accel(Jb, JJt, jdot, e_p, delta[:, axes], dq_b, kp, kd, kn, eye, nv > m_dim)
        else:
            live = ~dead
            acc = np.zeros((K, nv))
            acc[live] = _path_accel(Jb[live], JJt[live], jdot[live], e_p[live], delta[live][:, axes], dq_b[live],
                                    kp, kd, kn, eye, nv > m_dim)
        if track:
            live = ~dead
            if live.all():
                sv = np.linalg.svd(Jb, compute_uv=False)
                np.minimum(conditioning, sv[:, -1] / sv[:, 0], out=conditioning)
                np.maximum(worst_dev, np.linalg.norm(e_p, axis=1), out=worst_dev)
            elif live.any():
                sv = np.linalg.svd(Jb[live], compute_uv=False)
                conditioning[live] = np.minimum(conditioning[live], sv[:, -1] / sv[:, 0])
                worst_dev[live] = np.maximum(worst_dev[live], np.linalg.norm(e_p[live], axis=1))
        return acc

    S = n_knots
    s_grid = np.linspace(0.0, 1.0, S + 1)
    h = 1.0 / S
    Qs = np.empty((K, S + 1, nv))
    DQ = np.empty_like(Qs)
    DDQ = np.empty_like(Qs)
    Qs[:, 0] = q_start
    # Initial s-velocity: q'(0) = J⁺ p'(0).
    J0 = ee_jacobians(robot, q_start)[axes, :]
    DQ[:, 0] = (np.linalg.pinv(J0) @ delta[:, axes].T).T
    q, dq = Qs[:, 0].copy(), DQ[:, 0].copy()
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging path is caught as a failure, not a warning
        a1 = accel(0.0, q, dq, True)
        for i in range(S):
            s = s_grid[i]
            DDQ[:, i] = a1
            a2 = accel(s + h / 2, q + h / 2 * dq, dq + h / 2 * a1, False)
            dq2 = dq + h / 2 * a1
            a3 = accel(s + h / 2, q + h / 2 * dq2, dq + h / 2 * a2, False)
            dq3 = dq + h / 2 * a2
            a4 = accel(s + h, q + h * dq3, dq + h * a3, False)
            dq4 = dq + h * a3
            q = q + h / 6 * (dq + 2 * dq2 + 2 * dq3 + dq4)
            dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            Qs[:, i + 1], DQ[:, i + 1] = q, dq
            a1 = accel(s + h, q, dq, True)
        DDQ[:, S] = a1
        finite = np.all(np.isfinite(Qs), axis=(1, 2)) & np.all(np.isfinite(DQ), axis=(1, 2)) & np.all(np.isfinite(DDQ), axis=(1, 2))
        inside = robot.joint_limits.inside(Qs, axis=1)
    failed |= ~finite
    singular = ~failed & (stuck | ~(conditioning >= min_conditioning))
    limits = ~failed & ~singular & ~inside
    off = ~failed & ~singular & ~limits & ~(worst_dev <= tol)
    ok = ~(failed | singular | limits | off)
    reasons = tuple(
        "numerical failure" if failed[k] else "singular" if singular[k] else "joint limits" if limits[k]
        else "off the line" if off[k] else "" for k in range(K)
    )
    return PathKnots(s_grid, Qs, DQ, DDQ, ok, p0, p_targets, reasons, np.where(failed, 0.0, conditioning))


def _path_accel(
    Jb: NDArray[np.float64], JJt: NDArray[np.float64], jdot: NDArray[np.float64], e_p: NDArray[np.float64],
    delta: NDArray[np.float64], dq_b: NDArray[np.float64], kp: float, kd: float, kn: float,
    eye: NDArray[np.float64], redundant: bool,
) -> NDArray[np.float64]:
    """``q''`` (K, nv) of the path law for a batch of paths whose ``J Jᵀ`` (K, m, m) is invertible."""
    Jp = np.linalg.solve(JJt, Jb).transpose(0, 2, 1)  # (K, nv, m) right pseudo-inverse
    e_v = delta - np.einsum("kij,kj->ki", Jb, dq_b)
    acc = np.einsum("kij,kj->ki", Jp, kp * e_p + kd * e_v - jdot)
    if redundant:
        null = eye - Jp @ Jb
        acc -= kn * np.einsum("kij,kj->ki", null, dq_b)
    return acc


# ------------------------------------------------------------------ workspace
def sample_workspace(robot: Robot, n: int, *, seed: int = 0, margin: float = 0.0) -> NDArray[np.float64]:
    """``n`` postures spread over the robot's workspace box: (n, nv) [rad | m].

    A scrambled Halton sequence (seeded) fills :meth:`Robot.workspace_box`
    (the joint limits, around q0 by ``workspace_span`` if set) shrunk by
    ``margin`` (a fraction of each joint's range on both sides). Their
    end-effector images cover the reachable workspace within the joint limits.
    """
    from scipy.stats import qmc

    n = count("number of workspace samples", n, 1)
    check_seed(seed)
    lo, hi = robot.workspace_box(margin)
    u = qmc.Halton(d=robot.nv, scramble=True, seed=seed).random(n)
    return lo + (hi - lo) * u


def workspace_boundary(robot: Robot, n_per_edge: int = 200) -> NDArray[np.float64]:
    """Closed outline of a 2-joint planar arm's workspace: (M, 3) [m].

    The image of the boundary of the workspace box. For arms with
    other than two joints this returns the convex hull of sampled end-effector
    positions on the task plane (or raises for 3-D arms).
    """
    lo, hi = robot.workspace_box()
    if robot.nv == 2:
        t = np.linspace(0.0, 1.0, n_per_edge)
        a = lo[0] + (hi[0] - lo[0]) * t
        b = lo[1] + (hi[1] - lo[1]) * t
        edges = [
            np.stack([a, np.full_like(a, lo[1])], 1),
            np.stack([np.full_like(b, hi[0]), b], 1),
            np.stack([a[::-1], np.full_like(a, hi[1])], 1),
            np.stack([np.full_like(b, lo[0]), b[::-1]], 1),
        ]
        return ee_positions(robot, np.concatenate(edges))
    if not robot.is_planar:
        raise InvalidInputError("workspace_boundary is only defined for planar arms")
    from scipy.spatial import ConvexHull

    pts = ee_positions(robot, sample_workspace(robot, 4096))
    axes = list(robot.task_axes)
    hull = ConvexHull(pts[:, axes])
    idx = np.append(hull.vertices, hull.vertices[0])
    return pts[idx]
