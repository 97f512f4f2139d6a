"""The hand's kinematics as compiled C: position, Jacobian and ``J̇ v`` of many postures in one call.

What the solvers ask of the kinematics thousands of times per reach or synthesis
(straight-line exploration paths, the hand-space solve, inverse kinematics) is
the end-effector point ``p(q)`` (3,) [m], its translational Jacobian
``J(q) = ∂p/∂q`` (3, nv) in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``
linear rows) and its velocity-product acceleration ``J̇(q, v) v`` (3,) [m/s²]
(Pinocchio's classical frame acceleration at zero joint acceleration). Through
Pinocchio's Python bindings each posture costs four calls and their array
conversions, ~25 µs on ur5; here one C call serves M postures at ~1 µs each.

The chain is the one of :mod:`.symbolic` (the same :class:`.model.JointSpec`
numbers), the point is the hand frame's origin in its parent joint's frame,
``J`` and ``J̇ v`` are CasADi's exact derivatives of ``p`` (``J̇ v = ∂(J v)/∂q · v``),
so the results agree with Pinocchio's to round-off (~1e-15 relative; checked
at load, :func:`self_check`), not bit for bit.

The library is separate from the dynamics one (:mod:`.codegen`): a hand frame
is not part of the dynamics, so moving the hand point (``--ee-offset``) does
not recompile the RK4 step. It is cached the same way, by a key of every number
it depends on.
"""

from __future__ import annotations

import ctypes
import hashlib
import platform
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .codegen import BuildOptions, cached, casadi_version, load_checked
from .model import JointSpec, UnsupportedModel

__all__ = ["HandSpec", "hand_spec", "HandLibrary", "build_hand", "hand_key", "self_check", "HAND_GENERATOR_VERSION"]

#: Bumped whenever the generated hand code changes for the same model (invalidates the cache).
HAND_GENERATOR_VERSION = 2

#: Largest difference accepted between the compiled and Pinocchio's kinematics at the self-check, relative to
#: (1 + the largest magnitude of the quantity).
SELF_CHECK_RTOL = 1e-10


class HandSpec:
    """The hand point: ``joint`` (index into the joint list) and its position ``point`` (3,) [m] in that joint's
    frame."""

    def __init__(self, joint: int, point: NDArray[np.float64]) -> None:
        self.joint = joint
        self.point = np.array(point, dtype=float)


def hand_spec(model: pin.Model, frame_id: int) -> HandSpec:
    """The hand frame of ``model`` as a :class:`HandSpec`; :class:`UnsupportedModel` if it is fixed to the base."""
    frame = model.frames[frame_id]
    if frame.parentJoint == 0:
        raise UnsupportedModel(f"the hand frame '{frame.name}' is fixed to the base")
    return HandSpec(int(frame.parentJoint) - 1, np.array(frame.placement.translation, dtype=float))


def hand_functions(specs: list[JointSpec], hand: HandSpec) -> tuple[Any, Any]:
    """CasADi functions ``pj: q -> (p, J)`` and ``pjd: (q, v) -> (p, J, jdv)``; ``J`` is output row-major."""
    import casadi as ca

    from .symbolic import _axis_rotation, _const

    n = len(specs)
    q, v = ca.SX.sym("q", n), ca.SX.sym("v", n)
    R: list[Any] = []
    p: list[Any] = []
    for i, js in enumerate(specs):
        Rp, tp = _const(js.rotation), _const(js.translation)
        if js.kind == "revolute":
            Rj, tj = _axis_rotation(js.axis, ca.cos(q[i]), ca.sin(q[i])), ca.SX.zeros(3, 1)
        else:
            Rj, tj = ca.SX.eye(3), _const(js.axis) * q[i]
        Rl, tl = Rp @ Rj, tp + Rp @ tj  # liMi = placement * joint(q_i)
        if js.parent < 0:
            R.append(Rl)
            p.append(tl)
        else:
            R.append(R[js.parent] @ Rl)
            p.append(p[js.parent] + R[js.parent] @ tl)
    point = p[hand.joint] + R[hand.joint] @ _const(hand.point)
    J = ca.jacobian(point, q)  # (3, nv)
    jdv = ca.jtimes(J @ v, q, v)  # ∂(J v)/∂q · v
    # Dense outputs: CasADi writes only the structural nonzeros of a sparse one (a base joint about z has
    # ∂z/∂q₀ = 0), and the driver's strides assume every entry.
    point, rows, jdv = ca.densify(point), ca.densify(ca.vec(J.T)), ca.densify(jdv)  # J row by row: C-ordered
    pj = ca.Function("hand_pj", [q], [point, rows], ["q"], ["p", "J"], {"cse": True})
    pjd = ca.Function("hand_pjd", [q, v], [point, rows, jdv], ["q", "v"], ["p", "J", "jdv"], {"cse": True})
    return pj, pjd


def hand_key(specs: list[JointSpec], hand: HandSpec, opts: BuildOptions) -> str:
    """SHA-256 (24 hex digits) of everything the hand library depends on, the numbers to the bit."""
    h = hashlib.sha256()
    h.update(f"hand{HAND_GENERATOR_VERSION};casadi{casadi_version()};{platform.machine()};{opts.cc};"
             f"{' '.join(opts.cflags)};{hand.joint}".encode())
    h.update(np.ascontiguousarray(hand.point, dtype=float).tobytes())
    for js in specs:  # the chain only: inertias, damping and gravity do not enter the kinematics
        h.update(f"{js.kind};{js.parent};".encode())
        for arr in (js.axis, js.rotation, js.translation):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.hexdigest()[:24]


_DRIVER = r"""
#define SP_NV {nv}
CASADI_SYMBOL_EXPORT const char* synergy_pin_hand_key(void) {{ return "{key}"; }}

/* Postures k0 <= k < k1 of q (M, nv): p (M, 3), J (M, 3, nv); with v (M, nv) also jdv (M, 3). 0, or 1 on failure. */
CASADI_SYMBOL_EXPORT int synergy_pin_hand(long long k0, long long k1, const double* q, const double* v,
    double* p, double* J, double* jdv) {{
  const casadi_real* arg[{arg}]; casadi_real* res[{res}]; casadi_int iw[{iw}]; casadi_real w[{w}];
  for (long long k = k0; k < k1; ++k) {{
    arg[0] = q + k * SP_NV; res[0] = p + 3 * k; res[1] = J + 3 * SP_NV * k;
    if (v) {{
      arg[1] = v + k * SP_NV; res[2] = jdv + 3 * k;
      if (hand_pjd(arg, res, iw, w, 0)) return 1;
    }} else if (hand_pj(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def generate_hand_source(specs: list[JointSpec], hand: HandSpec, key: str) -> str:
    """The C source of the hand library."""
    import casadi as ca

    pj, pjd = hand_functions(specs, hand)
    cg = ca.CodeGenerator("synergy_pin_hand_gen", {"with_header": False, "casadi_real": "double",
                                                   "casadi_int": "long long int"})
    cg.add(pj)
    cg.add(pjd)
    sizes = {k: max(getattr(pj, f"sz_{k}")(), getattr(pjd, f"sz_{k}")(), 1) for k in ("arg", "res", "iw", "w")}
    return cg.dump() + _DRIVER.format(nv=len(specs), key=key, **sizes)


class HandLibrary:
    """A loaded hand library: :meth:`batch` computes the kinematics of M postures in one C call."""

    def __init__(self, path: Path, key: str, nv: int, compile_seconds: float | None) -> None:
        lib = load_checked(path, key, "synergy_pin_hand_key")
        ll, vp = ctypes.c_longlong, ctypes.c_void_p  # arrays go as addresses: data_as() costs ~1 µs each
        lib.synergy_pin_hand.argtypes = [ll, ll, vp, vp, vp, vp, vp]
        lib.synergy_pin_hand.restype = ctypes.c_int
        self._fn = lib.synergy_pin_hand
        self._local = threading.local()
        self._lib = lib
        self.path, self.key, self.nv, self.compile_seconds = path, key, nv, compile_seconds

    def batch(self, q: NDArray[np.float64], v: NDArray[np.float64] | None = None
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
        """``p`` (M, 3) [m], ``J`` (M, 3, nv) [m/rad | m/m] and, with ``v`` (M, nv), ``J̇ v`` (M, 3) [m/s²]
        at the postures ``q`` (M, nv) [rad | m] (continuous joints as angles). Fresh arrays."""
        M = q.shape[0]
        if q.shape != (M, self.nv) or (v is not None and v.shape != q.shape):
            raise ValueError(f"expected postures (and velocities) of shape (M, {self.nv}), got {q.shape}"
                             + ("" if v is None else f" and {v.shape}"))
        buf = self._buffers(M)
        buf.q[:M] = q
        if v is None:
            status = self._fn(0, M, buf.addr[0], None, buf.addr[2], buf.addr[3], None)
        else:
            buf.v[:M] = v
            status = self._fn(0, M, *buf.addr)
        if status != 0:
            raise RuntimeError("the compiled hand kinematics reported a failure")
        return buf.p[:M].copy(), buf.J[:M].copy(), None if v is None else buf.jdv[:M].copy()

    def _buffers(self, M: int) -> "_Buffers":
        """This thread's C-ordered in/out buffers for at least M postures, with their addresses.

        Kept and reused because taking an array's address (``a.ctypes.data``) costs ~2 µs, as much as the
        kinematics of two postures: a one-posture call (inverse kinematics) would be mostly that.
        """
        buf: _Buffers | None = getattr(self._local, "buf", None)
        if buf is None or buf.cap < M:
            buf = self._local.buf = _Buffers(max(M, 16, 2 * (buf.cap if buf else 0)), self.nv)
        return buf


class _Buffers:
    def __init__(self, cap: int, nv: int) -> None:
        self.cap = cap
        self.q, self.v = np.zeros((cap, nv)), np.zeros((cap, nv))
        self.p, self.J, self.jdv = np.empty((cap, 3)), np.empty((cap, 3, nv)), np.empty((cap, 3))
        self.addr = tuple(a.ctypes.data for a in (self.q, self.v, self.p, self.J, self.jdv))


def build_hand(specs: list[JointSpec], hand: HandSpec, opts: BuildOptions | None = None,
               name: str = "robot") -> HandLibrary:
    """The hand library: loaded from the cache, else generated and compiled into it (:class:`CompileError`)."""
    opts = opts or BuildOptions.from_env()
    key = hand_key(specs, hand, opts)
    return cached(f"{name}-hand", key, opts, lambda: generate_hand_source(specs, hand, key),
                  lambda path, seconds: HandLibrary(path, key, len(specs), seconds))


def self_check(robot: Any, lib: HandLibrary) -> str:
    """"" if the library's p, J and J̇v match Pinocchio's at a few fixed states, else what differs."""
    rng = np.random.default_rng(54321)  # a fixed test pattern, not a result: no user seed needed
    lo, hi = robot.finite_limits()
    q = lo + (hi - lo) * rng.random((3, robot.nv))
    v = rng.uniform(-1.0, 1.0, (3, robot.nv))
    p, J, jdv = lib.batch(q, v)
    assert jdv is not None  # given v
    m, f, lwa = robot.model, robot.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    data = m.createData()
    worst = 0.0
    for k in range(q.shape[0]):
        qp = robot.to_pinocchio(q[k])
        J_ref = np.asarray(pin.computeFrameJacobian(m, data, qp, f, lwa)).reshape(6, m.nv)[:3]
        pin.forwardKinematics(m, data, qp, v[k], np.zeros(m.nv))
        p_ref = pin.updateFramePlacement(m, data, f).translation
        a_ref = pin.getFrameClassicalAcceleration(m, data, f, lwa).linear
        for got, ref in ((p[k], p_ref), (J[k], J_ref), (jdv[k], a_ref)):
            if not np.all(np.isfinite(got)):
                return "its compiled hand kinematics is not finite"
            worst = max(worst, float(np.max(np.abs(got - ref))) / (1.0 + float(np.max(np.abs(ref)))))
    return "" if worst <= SELF_CHECK_RTOL else f"its compiled hand kinematics differs from Pinocchio's by {worst:.1e}"
