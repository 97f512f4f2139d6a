"""The forward dynamics' Jacobians as compiled C: ∂a/∂q, ∂a/∂v and M⁻¹ of many states in one call.

Refinement's linear model (:mod:`synergy_pin.solver.sensitivities`) and the
feedback's linearisation (:mod:`synergy_pin.control.linearization`) take the
Jacobians of the damped forward dynamics ``a = ABA(q, v, τ − B v)`` at every
knot of every reach: 21 states per reach and step. Through Pinocchio's bindings
each is one ``computeABADerivatives`` call plus three array copies, ~11 µs on
ur5; here one C call serves all the states of a batch at ~3 µs each.

The expressions are CasADi's exact derivatives of the ABA of :mod:`.symbolic`
(the same :class:`.model.JointSpec` numbers as the compiled RK4 step), so they
agree with Pinocchio's to round-off (~1e-13 relative; checked at load,
:func:`reference_pairs`), not bit for bit. ``∂a/∂v`` includes the damping
(``∂ABA/∂v − M⁻¹ B``), and ``M⁻¹ = ∂a/∂τ`` is mirrored from its upper triangle,
as Pinocchio fills it.

The library is separate from the dynamics one (:mod:`.codegen`): the derivatives
are ~8x the ABA's code and take seconds to compile, which a user who only
simulates should not pay. It is built on first use, cached the same way by a key
of every number it depends on, and skipped (Pinocchio's derivatives then) for an
arm whose derivatives exceed :data:`MAX_OPS` operations.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .codegen import BuildOptions, cached, dynamics_key, load_checked
from .engine import _in_chunks
from .model import JointSpec, UnsupportedModel

__all__ = ["DerivativeLibrary", "build_derivatives", "derivatives_key", "reference_pairs", "MAX_OPS",
           "DERIVATIVES_GENERATOR_VERSION"]

#: Bumped whenever the generated code changes for the same model (invalidates the cache).
DERIVATIVES_GENERATOR_VERSION = 1

#: Above this many operations for the three Jacobians (CasADi's count), the library is not built: compiling
#: would take over ~10 s (ur5: 9741 operations, 2.7 s; panda: 17170, 5 s at -O2).
MAX_OPS = 40000

#: States per chunk when the batch is split over threads (below two chunks it runs on the caller's thread).
CHUNK = 64


def derivative_function(specs: list[JointSpec], gravity: NDArray[np.float64]) -> Any:
    """The CasADi function ``(q, v, tau) -> (dadq, dadv, minv)``, each (nv, nv) output row by row."""
    import casadi as ca

    from .symbolic import aba_function

    n = len(specs)
    aba = aba_function(specs, gravity, "aba")
    q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
    a = aba(q, v, tau)
    dq, dv, dt = ca.jacobian(a, q), ca.jacobian(a, v), ca.jacobian(a, tau)
    mi = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            mi[i, j] = dt[i, j]
            mi[j, i] = dt[i, j]
    # Dense, row by row (CasADi stores column by column): the driver's strides assume every entry.
    outs = [ca.densify(ca.vec(x.T)) for x in (dq, dv, mi)]
    return ca.Function("aba_derivatives", [q, v, tau], outs, ["q", "v", "tau"], ["dadq", "dadv", "minv"],
                       {"cse": True})


def derivatives_key(specs: list[JointSpec], gravity: NDArray[np.float64], opts: BuildOptions) -> str:
    """SHA-256 (24 hex digits) of everything the library depends on, the model's numbers to the bit."""
    return dynamics_key(f"derivatives{DERIVATIVES_GENERATOR_VERSION}", specs, gravity, opts)


_DRIVER = r"""
#define SP_NV {nv}
CASADI_SYMBOL_EXPORT const char* synergy_pin_derivatives_key(void) {{ return "{key}"; }}

/* States k0 <= k < k1 of q, v, tau (B, nv): dadq, dadv, minv (B, nv, nv). 0, or 1 on failure. */
CASADI_SYMBOL_EXPORT int synergy_pin_aba_derivatives(long long k0, long long k1, const double* q, const double* v,
    const double* tau, double* dq, double* dv, double* mi) {{
  const casadi_real* arg[{arg}]; casadi_real* res[{res}]; casadi_int iw[{iw}]; casadi_real w[{w}];
  for (long long k = k0; k < k1; ++k) {{
    arg[0] = q + k * SP_NV; arg[1] = v + k * SP_NV; arg[2] = tau + k * SP_NV;
    res[0] = dq + k * SP_NV * SP_NV; res[1] = dv + k * SP_NV * SP_NV; res[2] = mi + k * SP_NV * SP_NV;
    if (aba_derivatives(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def generate_source(specs: list[JointSpec], gravity: NDArray[np.float64], key: str) -> str:
    """The C source of the library; :class:`UnsupportedModel` past :data:`MAX_OPS`."""
    import casadi as ca

    f = derivative_function(specs, gravity)
    ops = int(f.n_instructions())
    if ops > MAX_OPS:
        raise UnsupportedModel(f"its dynamics' derivatives have {ops} operations, more than the {MAX_OPS} worth "
                               "compiling")
    cg = ca.CodeGenerator("synergy_pin_derivatives_gen", {"with_header": False, "casadi_real": "double",
                                                          "casadi_int": "long long int"})
    cg.add(f)
    sizes = {k: max(getattr(f, f"sz_{k}")(), 1) for k in ("arg", "res", "iw", "w")}
    return cg.dump() + _DRIVER.format(nv=len(specs), key=key, **sizes)


class DerivativeLibrary:
    """A loaded derivatives library: :meth:`batch` gives the Jacobians of B states in one C call."""

    def __init__(self, path: Path, key: str, nv: int, compile_seconds: float | None) -> None:
        lib = load_checked(path, key, "synergy_pin_derivatives_key")
        ll, vp = ctypes.c_longlong, ctypes.c_void_p
        lib.synergy_pin_aba_derivatives.argtypes = [ll, ll, vp, vp, vp, vp, vp, vp]
        lib.synergy_pin_aba_derivatives.restype = ctypes.c_int
        self._fn = lib.synergy_pin_aba_derivatives
        self._lib = lib
        self.path, self.key, self.nv, self.compile_seconds = path, key, nv, compile_seconds

    def batch(self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], n_threads: int = 1
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``∂a/∂q`` [1/s²], ``∂a/∂v`` [1/s] (damping included) and ``M⁻¹`` [1/(kg·m²)], each (B, nv, nv), of
        ``a = ABA(q, v, tau − B v)`` at the states ``q``, ``v``, ``tau`` (B, nv) [rad | m, rad/s | m/s, N·m | N]
        (continuous joints as angles). ``n_threads`` threads share large batches."""
        B = q.shape[0]
        if not (q.shape == v.shape == tau.shape == (B, self.nv)):
            raise ValueError(f"expected states of shape (B, {self.nv}), got {q.shape}, {v.shape}, {tau.shape}")
        q, v, tau = (np.ascontiguousarray(x, dtype=np.float64) for x in (q, v, tau))
        dq, dv, mi = (np.empty((B, self.nv, self.nv)) for _ in range(3))
        ptrs = tuple(x.ctypes.data for x in (q, v, tau, dq, dv, mi))
        status = _in_chunks(lambda k0, k1: int(self._fn(k0, k1, *ptrs)), B, max(1, min(int(n_threads), B // CHUNK)))
        if status != 0:
            raise RuntimeError("the compiled dynamics derivatives reported a failure")
        return dq, dv, mi


def build_derivatives(specs: list[JointSpec], gravity: NDArray[np.float64], opts: BuildOptions | None = None,
                      name: str = "robot") -> DerivativeLibrary:
    """The derivatives library: loaded from the cache, else generated and compiled into it (:class:`CompileError`;
    :class:`UnsupportedModel` for an arm past :data:`MAX_OPS`)."""
    opts = opts or BuildOptions.from_env()
    key = derivatives_key(specs, gravity, opts)
    return cached(f"{name}-derivatives", key, opts, lambda: generate_source(specs, gravity, key),
                  lambda path, seconds: DerivativeLibrary(path, key, len(specs), seconds))


def reference_pairs(robot: Any, lib: DerivativeLibrary) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """(compiled, ``pin.computeABADerivatives``) pairs of the three Jacobians at a few fixed states: the
    self-check at load (:func:`synergy_pin.compiled.derivatives_runner`) compares them."""
    rng = np.random.default_rng(24680)  # a fixed test pattern, not a result: no user seed needed
    lo, hi = robot.finite_limits()
    q = lo + (hi - lo) * rng.random((3, robot.nv))
    v = rng.uniform(-1.0, 1.0, (3, robot.nv))
    tau = rng.uniform(-1.0, 1.0, (3, robot.nv)) * (1.0 + np.abs(robot.damping))
    dq, dv, mi = lib.batch(q, v, tau)
    m, data = robot.model, robot.model.createData()
    pairs = []
    for k in range(q.shape[0]):
        pin.computeABADerivatives(m, data, robot.to_pinocchio(q[k]), v[k], tau[k] - robot.damping * v[k])
        mi_ref = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        pairs += [(dq[k], np.array(data.ddq_dq)), (dv[k], np.array(data.ddq_dv) - mi_ref * robot.damping[None, :]),
                  (mi[k], mi_ref)]
    return pairs
