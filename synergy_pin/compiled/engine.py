"""The compiled RK4 rollout: arrays in, arrays out, signals split over threads.

:func:`rk4_rollout` integrates K torque signals with the library of
:mod:`.codegen` (one C call per chunk of signals, each signal over all N steps
at once). Signals are independent, so there is no synchronisation per step:
the chunks go to a pool of Python threads (ctypes releases the GIL during the
call), several chunks per thread, so that a thread the operating system
deschedules on a shared machine delays the run by one chunk at most, where a
lockstep barrier per step (``abaInParallel``) waits for it 4000 times.
"""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

from .codegen import Library

__all__ = ["rk4_rollout", "aba", "rnea", "CHUNKS_PER_THREAD", "RNEA_CHUNK"]

#: Chunks of signals per thread (see the module docstring).
CHUNKS_PER_THREAD = 4

_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOL_LOCK = threading.Lock()
# A forked child inherits the pools but not their threads: it must start its own.
os.register_at_fork(after_in_child=_POOLS.clear)


def _pool(n: int) -> ThreadPoolExecutor:
    """A pool of exactly ``n`` threads, kept for the process."""
    with _POOL_LOCK:
        pool = _POOLS.get(n)
        if pool is None:
            pool = _POOLS[n] = ThreadPoolExecutor(max_workers=n, thread_name_prefix="synergy-pin-rk4")
        return pool


def _in_chunks(run: Callable[[int, int], int], total: int, n: int) -> int:
    """``run(k0, k1)`` over ``0 … total`` on ``n`` threads (``CHUNKS_PER_THREAD`` chunks each; one call on this
    thread when ``n`` is 1); the largest status returned."""
    if n == 1:
        return run(0, total)
    edges = np.linspace(0, total, min(total, CHUNKS_PER_THREAD * n) + 1).astype(int)
    futures = [_pool(n).submit(run, int(lo), int(hi)) for lo, hi in zip(edges[:-1], edges[1:]) if hi > lo]
    return max(f.result() for f in futures)


def _ptr(a: NDArray[np.float64]) -> "ctypes._Pointer[ctypes.c_double]":
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _c_array(a: NDArray[np.float64], shape: tuple[int, ...]) -> NDArray[np.float64]:
    out = np.ascontiguousarray(a, dtype=np.float64)
    if out.shape != shape:
        raise ValueError(f"expected an array of shape {shape}, got {out.shape}")
    return out


def rk4_rollout(
    lib: Library,
    u: NDArray[np.float64],
    u_mid: NDArray[np.float64],
    q0: NDArray[np.float64],
    v0: NDArray[np.float64],
    h: float,
    n_threads: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """RK4 of K signals: ``(q, v, a)``, each (K, N+1, nv), from the torques and the start states.

    ``u``: (K, N+1, nv) torque samples [N·m | N]; ``u_mid``: (K, N, nv) the
    torques at the step midpoints (:func:`~synergy_pin.trajectory.midpoint_samples`);
    ``q0``: (nv,) or (K, nv) joint coordinates [rad | m]; ``v0``: (K, nv)
    velocities; ``h``: the step [s]. ``a`` is ABA's acceleration at each sample.
    ``n_threads`` threads share the signals. A diverging signal ends with
    non-finite values; the caller checks.
    """
    K, n1, nv = u.shape
    N = n1 - 1
    u = _c_array(u, (K, n1, nv))
    u_mid = _c_array(u_mid, (K, N, nv))
    q0 = _c_array(np.broadcast_to(q0, (K, nv)), (K, nv))
    v0 = _c_array(np.broadcast_to(v0, (K, nv)), (K, nv))
    q, v, a = (np.empty((K, n1, nv)) for _ in range(3))
    args = [_ptr(x) for x in (u, u_mid, q0, v0, q, v, a)]
    fn = lib.lib.synergy_pin_rollout
    status = _in_chunks(lambda k0, k1: int(fn(k0, k1, N, float(h), *args)), K, max(1, min(int(n_threads), K)))
    if status != 0:
        raise RuntimeError("the compiled RK4 step reported a failure")
    return q, v, a


#: Samples per chunk of :func:`rnea` when it runs on several threads (below 2 chunks it runs on the caller's).
RNEA_CHUNK = 2048


def rnea(lib: Library, q: NDArray[np.float64], v: NDArray[np.float64], a: NDArray[np.float64],
         n_threads: int = 1) -> NDArray[np.float64]:
    """The operator D of B samples: ``tau = RNEA(q, v, a) + damping ⊙ v``, all (B, nv), C-ordered float64
    (``q`` with continuous joints as angles). ``n_threads`` threads share the samples in chunks."""
    B = q.shape[0]
    if not (q.shape == v.shape == a.shape and q.ndim == 2) or not all(
            x.dtype == np.float64 and x.flags.c_contiguous for x in (q, v, a)):
        raise ValueError(f"rnea needs C-ordered float64 (B, nv) arrays of one shape, got {q.shape}, {v.shape}, {a.shape}")
    tau = np.empty_like(v)
    fn = lib.lib.synergy_pin_rnea
    ptrs = (q.ctypes.data, v.ctypes.data, a.ctypes.data, tau.ctypes.data)
    status = _in_chunks(lambda k0, k1: int(fn(k0, k1, *ptrs)), B, max(1, min(int(n_threads), B // RNEA_CHUNK)))
    if status != 0:
        raise RuntimeError("the compiled RNEA reported a failure")
    return tau


def aba(lib: Library, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """ABA with damping of one sample: (nv,) joint coordinates, velocities, torques -> (nv,) accelerations."""
    q, v, tau = (np.ascontiguousarray(x, dtype=np.float64) for x in (q, v, tau))
    out = np.empty_like(v)
    if lib.lib.synergy_pin_aba(_ptr(q), _ptr(v), _ptr(tau), _ptr(out)) != 0:
        raise RuntimeError("the compiled ABA reported a failure")
    return out
