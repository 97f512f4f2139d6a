"""Featherstone's articulated-body algorithm and the RK4 step as CasADi expressions.

The PyPI ``pin`` wheels are built without Pinocchio's CasADi scalar type, and
``casadi-kin-dyn`` builds its functions from a URDF (not from the reduced
model synergy-pin simulates: locked joints, operational hand frames), so the
ABA is written here from the :class:`pinocchio.Model` itself, in Pinocchio's
local convention (spatial vectors ordered linear, angular; ``liMi`` maps a
child's coordinates to its parent's). The model's numbers (placements,
inertias, damping, armature, gravity) enter as constants, so CasADi folds the
zeros of axis-aligned joints and diagonal inertias away.

Supported joints: revolute (X, Y, Z, unaligned), continuous (Pinocchio's
unbounded revolute, whose coordinate here is the unwrapped angle of
:mod:`synergy_pin.robot.chart`) and prismatic (X, Y, Z, unaligned). Anything
else raises :class:`UnsupportedModel`, and the caller falls back to
Pinocchio's ``abaInParallel``.

The RK4 step is the one of :func:`synergy_pin.dynamics.simulate`, written with
the same expanded stage states (``x3 = x + h/2 v + h²/4 a1`` and so on), so the
two engines differ by round-off only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .model import JointSpec

__all__ = ["aba_function", "rnea_function", "rk4_step_function"]


# ------------------------------------------------------------------ spatial algebra on SX
# A 3-vector or 3x3 matrix is a casadi SX; a spatial vector is a (linear, angular) pair of 3-vectors.
SX = ca.SX
Pair = tuple[SX, SX]


def _const(a: NDArray[np.float64]) -> SX:
    return SX(ca.DM(np.asarray(a, dtype=float)))


def _axis_rotation(axis: NDArray[np.float64], c: SX, s: SX) -> SX:
    """Rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis`` (exact for x, y, z)."""
    R = SX.zeros(3, 3)
    k = [i for i in range(3) if axis[i] != 0.0]
    if len(k) == 1 and abs(axis[k[0]]) == 1.0:  # an aligned axis: the exact matrix, as Pinocchio's RX/RY/RZ
        i = k[0]
        a, b = (i + 1) % 3, (i + 2) % 3
        sg = float(axis[i])
        R[i, i] = 1.0
        R[a, a] = c
        R[b, b] = c
        R[a, b] = -sg * s if sg < 0 else -s
        R[b, a] = sg * s if sg < 0 else s
        return R
    # Rodrigues' formula, as Pinocchio's toRotationMatrix: (1 - c) a aᵀ + c I + s [a]×
    one_c = 1.0 - c
    for i in range(3):
        for j in range(3):
            R[i, j] = one_c * float(axis[i] * axis[j]) if axis[i] * axis[j] != 0.0 else 0.0
        R[i, i] += c
    ax, ay, az = (float(x) for x in axis)
    R[0, 1] -= s * az
    R[0, 2] += s * ay
    R[1, 0] += s * az
    R[1, 2] -= s * ax
    R[2, 0] -= s * ay
    R[2, 1] += s * ax
    return R


def _cross(a: SX, b: SX) -> SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


Transform = tuple[tuple[SX, SX], ...]  # liMi as a product of factors (R, p), outermost first


def _signed_permutation(R: NDArray[np.float64]) -> bool:
    """True when every row and column of ``R`` has one nonzero entry, ±1."""
    return bool(np.all(np.isin(R, (-1.0, 0.0, 1.0))) and np.all(np.count_nonzero(R, axis=0) == 1)
                and np.all(np.count_nonzero(R, axis=1) == 1))


def _motion_act_inv(M: Transform, m: Pair) -> Pair:
    """A parent-frame motion (v, w) in child coordinates; per factor ``(Rᵀ (v - p × w), Rᵀ w)``."""
    for R, p in M:  # liMi⁻¹ = joint⁻¹ placement⁻¹: the outer factor first
        v, w = m
        m = (R.T @ (v - _cross(p, w)), R.T @ w)
    return m


def _force_act(M: Transform, f: Pair) -> Pair:
    """A child-frame force (f, n) in parent coordinates; per factor ``(R f, R n + p × R f)``."""
    for R, p in reversed(M):  # the inner (joint) factor first
        Rf = R @ f[0]
        f = (Rf, R @ f[1] + _cross(p, Rf))
    return f


def _motion_cross(a: Pair, b: Pair) -> Pair:
    """``a × b`` of two motions: ``(w × v' + v × w', w × w')``."""
    return _cross(a[1], b[0]) + _cross(a[0], b[1]), _cross(a[1], b[1])


def _force_cross(a: Pair, f: Pair) -> Pair:
    """``a ×* f``, a motion acting on a force: ``(w × f, w × n + v × f)``."""
    return _cross(a[1], f[0]), _cross(a[1], f[1]) + _cross(a[0], f[0])


def _symmetric(rows: SX, cols: SX) -> SX:
    """``rows @ cols.T`` for a product known to be symmetric: the upper triangle, mirrored.

    (CasADi cannot see that entries (i, j) and (j, i) are equal: they are
    summed in a different order. Mirroring halves the work and keeps the
    result exactly symmetric, as Pinocchio keeps its ``Yaba``.)
    """
    n = rows.shape[0]
    out = SX.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            out[i, j] = ca.dot(rows[i, :].T, cols[j, :].T)
            out[j, i] = out[i, j]
    return out


def _inertia_act(M: Transform, Y: SX) -> SX:
    """A child-frame 6x6 inertia in parent coordinates, ``F Y Fᵀ`` per factor, ``F = [[R, 0], [p̂R, R]]``.

    By 3x3 blocks, as Pinocchio's ``SE3actOn``: with ``Y = [[A, B], [Bᵀ, D]]``
    and ``A', B', D'`` the blocks rotated by R (``R A Rᵀ``, ...), the result is
    ``[[A', T], [Tᵀ, D' + p̂ T + (p̂ B')ᵀ]]`` with ``T = B' - A' p̂`` (fewer
    operations than the 6x6 product).
    """
    for R, p in reversed(M):
        A, B, D = Y[:3, :3], Y[:3, 3:], Y[3:, 3:]
        A2 = _symmetric(R @ A, R)
        B2 = R @ B @ R.T
        D2 = _symmetric(R @ D, R)
        P = ca.skew(p)
        T = B2 - A2 @ P
        PT, PB = P @ T, P @ B2
        C = SX.zeros(3, 3)
        for i in range(3):
            for j in range(i, 3):
                C[i, j] = D2[i, j] + PT[i, j] + PB[j, i]
                C[j, i] = C[i, j]
        Y = ca.vertcat(ca.horzcat(A2, T), ca.horzcat(T.T, C))
    return Y


def _vec(p: Pair) -> SX:
    return ca.vertcat(p[0], p[1])


def _pair(x: SX) -> Pair:
    return x[:3], x[3:]


def _joint_transforms(specs: list[JointSpec], q: SX) -> tuple[list[Transform], list[Pair]]:
    """Each joint's ``liMi`` (as factors) and motion subspace S_i at the symbolic coordinates ``q`` (nv,).

    liMi = placement * joint(q_i). A placement whose rotation is a signed permutation (URDF rpy of
    multiples of π/2) stays a factor of its own: applied alone it costs sign flips only. Any other
    placement is multiplied into the joint's transform once, so every transport applies one general
    rotation rather than two.
    """
    X: list[Transform] = []
    S: list[Pair] = []
    zero3 = SX.zeros(3, 1)
    for i, js in enumerate(specs):
        ax = _const(js.axis)
        Rp, tp = _const(js.rotation), _const(js.translation)
        if js.kind == "revolute":
            joint = (_axis_rotation(js.axis, ca.cos(q[i]), ca.sin(q[i])), zero3)
            S.append((zero3, ax))
        else:
            joint = (SX.eye(3), ax * q[i])
            S.append((ax, zero3))
        X.append(((Rp, tp), joint) if _signed_permutation(js.rotation) else ((Rp @ joint[0], tp + Rp @ joint[1]),))
    return X, S


def aba_function(specs: list[JointSpec], gravity: NDArray[np.float64], name: str = "aba") -> ca.Function:
    """``a = ABA(q, v, tau - damping ⊙ v)`` as a CasADi SX function ``(q, v, tau) -> a``, all (nv,).

    ``q`` holds joint coordinates (continuous joints as angles), ``gravity``
    (3,) [m/s²] the model's. Damping is applied as Pinocchio-based
    :mod:`synergy_pin.dynamics` does: ``-damping ⊙ v`` added to the torque.
    """
    n = len(specs)
    q, v, tau = SX.sym("q", n), SX.sym("v", n), SX.sym("tau", n)
    X, S = _joint_transforms(specs, q)
    vel: list[Pair] = []
    bias: list[Pair] = []
    Ia: list[SX] = []
    pA: list[SX] = []
    zero3 = SX.zeros(3, 1)
    for i, js in enumerate(specs):
        vJ = (S[i][0] * v[i], S[i][1] * v[i])
        if js.parent < 0:
            vi = vJ
            bias.append((zero3, zero3))  # the base does not move
        else:
            vp = _motion_act_inv(X[i], vel[js.parent])
            vi = (vp[0] + vJ[0], vp[1] + vJ[1])
            bias.append(_motion_cross(vi, vJ))
        vel.append(vi)
        Y = _const(js.inertia)
        Ia.append(Y)
        pA.append(_vec(_force_cross(vi, _pair(Y @ _vec(vi)))))
    U: list[SX] = [SX()] * n
    D: list[SX] = [SX()] * n
    u: list[SX] = [SX()] * n
    for i in reversed(range(n)):
        js = specs[i]
        Si = _vec(S[i])
        U[i] = Ia[i] @ Si
        D[i] = Si.T @ U[i] + js.armature
        u[i] = tau[i] - js.damping * v[i] - Si.T @ pA[i]
        if js.parent >= 0:
            Ui_D = U[i] / D[i]
            Ia_i = Ia[i] - _symmetric(Ui_D, U[i])
            pa = pA[i] + Ia_i @ _vec(bias[i]) + Ui_D * u[i]
            Ia[js.parent] = Ia[js.parent] + _inertia_act(X[i], Ia_i)
            pA[js.parent] = pA[js.parent] + _vec(_force_act(X[i], _pair(pa)))
    acc: list[Pair] = []
    ddq: list[SX] = []
    a0 = (-_const(gravity), zero3)
    for i, js in enumerate(specs):
        parent = a0 if js.parent < 0 else acc[js.parent]
        ap = _motion_act_inv(X[i], parent)
        ai = _vec(ap) + _vec(bias[i])
        qdd = (u[i] - U[i].T @ ai) / D[i]
        ddq.append(qdd)
        acc.append(_pair(ai + _vec(S[i]) * qdd))
    return ca.Function(name, [q, v, tau], [ca.vertcat(*ddq)], ["q", "v", "tau"], ["a"], {"cse": True})


def rnea_function(specs: list[JointSpec], gravity: NDArray[np.float64], name: str = "rnea") -> ca.Function:
    """``tau = RNEA(q, v, a) + damping ⊙ v`` as a CasADi SX function ``(q, v, a) -> tau``, all (nv,).

    The operator D of :func:`synergy_pin.dynamics.inverse_dynamics`: Pinocchio's recursive Newton-Euler
    (armature included, ``armature ⊙ a``) plus the joint damping, in the local convention of
    :func:`aba_function` (the same transforms, the base accelerating at ``-gravity``).
    """
    n = len(specs)
    q, v, a = SX.sym("q", n), SX.sym("v", n), SX.sym("a", n)
    X, S = _joint_transforms(specs, q)
    vel: list[Pair] = []
    acc: list[Pair] = []
    f: list[Pair] = []
    zero3 = SX.zeros(3, 1)
    a0 = (-_const(gravity), zero3)
    for i, js in enumerate(specs):
        vJ = (S[i][0] * v[i], S[i][1] * v[i])
        if js.parent < 0:
            vi = vJ
            ai = _vec(_motion_act_inv(X[i], a0)) + _vec(S[i]) * a[i]  # the base does not move: no v × vJ
        else:
            vp = _motion_act_inv(X[i], vel[js.parent])
            vi = (vp[0] + vJ[0], vp[1] + vJ[1])
            ai = _vec(_motion_act_inv(X[i], acc[js.parent])) + _vec(_motion_cross(vi, vJ)) + _vec(S[i]) * a[i]
        vel.append(vi)
        acc.append(_pair(ai))
        Y = _const(js.inertia)
        f.append(_pair(Y @ ai + _vec(_force_cross(vi, _pair(Y @ _vec(vi))))))
    tau: list[SX] = [SX()] * n
    for i in reversed(range(n)):
        js = specs[i]
        tau[i] = _vec(S[i]).T @ _vec(f[i]) + js.armature * a[i] + js.damping * v[i]
        if js.parent >= 0:
            fp = _force_act(X[i], f[i])
            f[js.parent] = (f[js.parent][0] + fp[0], f[js.parent][1] + fp[1])
    return ca.Function(name, [q, v, a], [ca.densify(ca.vertcat(*tau))], ["q", "v", "a"], ["tau"], {"cse": True})


def rk4_step_function(aba: ca.Function, nv: int, *, inline: bool = True, name: str = "rk4_step") -> ca.Function:
    """One RK4 step of :func:`synergy_pin.dynamics.simulate` as a CasADi function.

    ``(q, v, u0, um, u1, h) -> (q_next, v_next, a0)``: ``q``, ``v`` (nv,) the
    state at t_n, ``u0``, ``um``, ``u1`` (nv,) the torques at t_n, t_n + h/2 and
    t_n + h [N·m | N], ``h`` the step [s]; ``a0`` is ABA's acceleration at t_n
    (the one ``simulate`` records). With ``inline`` the four ABA stages are
    expanded into one SX graph (one straight-line C function); otherwise the
    step is an MX graph that calls ``aba`` four times (a quarter of the code to
    compile, for arms with many joints).
    """
    sym: Callable[..., Any] = SX.sym if inline else ca.MX.sym  # SX or MX: the same arithmetic
    q, v, u0, um, u1 = (sym(s, nv) for s in ("q", "v", "u0", "um", "u1"))
    h = sym("h")
    h2 = h * h
    a1 = aba(q, v, u0)
    # the stage states of dynamics._rk4_history, c_stage / c_step, term by term
    q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
    a2 = aba(q2, v2, um)
    q3, v3 = q + 0.5 * h * v + 0.25 * h2 * a1, v + 0.5 * h * a2
    a3 = aba(q3, v3, um)
    q4, v4 = q + h * v + 0.5 * h2 * a2, v + h * a3
    a4 = aba(q4, v4, u1)
    qn = q + h * v + h2 / 6 * a1 + h2 / 6 * a2 + h2 / 6 * a3
    vn = v + h / 6 * a1 + h / 3 * a2 + h / 3 * a3 + h / 6 * a4
    opts = {"cse": True} if inline else {}
    return ca.Function(name, [q, v, u0, um, u1, h], [qn, vn, a1],
                       ["q", "v", "u0", "um", "u1", "h"], ["q_next", "v_next", "a0"], opts)
