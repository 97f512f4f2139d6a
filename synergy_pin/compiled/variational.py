"""Refinement's linear model in compiled C: the variational equations on knots, and their interpolation.

:func:`synergy_pin.solver.sensitivities.coarse_sensitivities` integrates, for M
reaches and K synergies, the sensitivities ``y = ∂x/∂β`` (2nv, K) of

    y' = A(t) y + b(t),   A = [[0, I], [L(t)]],   L = [∂a/∂q, ∂a/∂v],   b = [0; M⁻¹Φ],

by one classical RK4 step per knot interval (L linear between the knots, so
its midpoint value is their average; b at the knots and the midpoints). Its
numpy form builds each interval's affine map for all reaches and intervals at
once and chains them: stacks of 6x12 by 12x28 products, where numpy spends
~1 µs per small matrix (8 ms for 25 ur5 reaches of 16 synergies, four times
the rest of a refinement step). No library offers this batched recurrence,
so it is written here in C, ~25 lines: each reach's columns through the same
RK4 stages (the same arithmetic to round-off), and the linear interpolation
of the knot values to every sample, in the layout refinement reads.

The source does not depend on the robot: one library per compiler and flags,
built on first use and cached like the others (:func:`.codegen.cached`).
Where it cannot be had (no C compiler) the numpy form is used.
"""

from __future__ import annotations

import ctypes
import hashlib
import platform
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .codegen import BuildOptions, cached, load_checked
from .engine import _in_chunks

__all__ = ["VariationalLibrary", "build_variational", "VARIATIONAL_VERSION"]

#: Bumped whenever the C source changes (it is also part of the key).
VARIATIONAL_VERSION = 1

#: Reaches per chunk when a batch is split over threads.
CHUNK = 4

_SOURCE = r"""
#include <stdlib.h>
#include <string.h>

const char* synergy_pin_variational_key(void) { return "%(key)s"; }

/* y (2nv x K, row-major) -> lower rows of A y + b: out (nv x K) = L (nv x 2nv) y + b (nv x K). */
static void lower(long long nv, long long K, const double* L, const double* y, const double* b, double* out) {
  for (long long i = 0; i < nv; ++i) {
    for (long long k = 0; k < K; ++k) {
      double s = 0.0;
      for (long long c = 0; c < 2 * nv; ++c) s += L[i * 2 * nv + c] * y[c * K + k];
      out[i * K + k] = s + b[i * K + k];
    }
  }
}

/* Reaches m0 <= m < m1: S (M, J, 2nv, K) from L (M, J, nv, 2nv), Bk (M, J, nv, K) at the knots, Bm (M, J-1, nv, K)
   at the intervals' midpoints and H (J-1,) the intervals [s]; S at the first knot is zero. 0, or 1 if out of memory. */
int synergy_pin_knot_sensitivities(long long m0, long long m1, long long J, long long nv, long long K,
    const double* L, const double* Bk, const double* Bm, const double* H, double* S) {
  const long long n = 2 * nv * K, h = nv * K, lsz = nv * 2 * nv;
  double* buf = (double*) malloc(sizeof(double) * (size_t) (4 * n + 4 * h + lsz));
  if (!buf) return 1;
  double *Y2 = buf, *Y3 = buf + n, *Y4 = buf + 2 * n, *acc = buf + 3 * n;
  double *k1 = buf + 4 * n, *k2 = k1 + h, *k3 = k2 + h, *k4 = k3 + h, *Lm = k4 + h;
  for (long long m = m0; m < m1; ++m) {
    double* Sm = S + m * J * n;
    memset(Sm, 0, sizeof(double) * (size_t) n);
    for (long long j = 0; j + 1 < J; ++j) {
      const double* Y = Sm + j * n;
      const double* L0 = L + (m * J + j) * lsz;
      const double* L1 = L0 + lsz;
      const double* b0 = Bk + (m * J + j) * h;
      const double* b1 = b0 + h;
      const double* bm = Bm + (m * (J - 1) + j) * h;
      const double Hj = H[j];
      for (long long e = 0; e < lsz; ++e) Lm[e] = 0.5 * (L0[e] + L1[e]);
      /* the velocity rows of k_s are the velocity rows of the stage state: Y2 = Y + H/2 k1 and so on */
      lower(nv, K, L0, Y, b0, k1);
      for (long long e = 0; e < h; ++e) { Y2[e] = Y[e] + 0.5 * Hj * Y[h + e]; Y2[h + e] = Y[h + e] + 0.5 * Hj * k1[e]; }
      lower(nv, K, Lm, Y2, bm, k2);
      for (long long e = 0; e < h; ++e) { Y3[e] = Y[e] + 0.5 * Hj * Y2[h + e]; Y3[h + e] = Y[h + e] + 0.5 * Hj * k2[e]; }
      lower(nv, K, Lm, Y3, bm, k3);
      for (long long e = 0; e < h; ++e) { Y4[e] = Y[e] + Hj * Y3[h + e]; Y4[h + e] = Y[h + e] + Hj * k3[e]; }
      lower(nv, K, L1, Y4, b1, k4);
      double* Yn = Sm + (j + 1) * n;
      for (long long e = 0; e < h; ++e) {
        acc[e] = Y[h + e] + 2.0 * Y2[h + e] + 2.0 * Y3[h + e] + Y4[h + e];
        Yn[e] = Y[e] + Hj / 6.0 * acc[e];
        Yn[h + e] = Y[h + e] + Hj / 6.0 * (k1[e] + 2.0 * k2[e] + 2.0 * k3[e] + k4[e]);
      }
    }
  }
  free(buf);
  return 0;
}

/* Reaches m0 <= m < m1: S (M, J, 2nv, K) at the knots, linearly to every sample n of 0..N (n1 = N+1 samples):
   sample n lies in knot interval j[n] at weight w[n]; Sq, Sv (M, n1, nv, K) = (1 - w) S[j] + w S[j+1], rows split. */
int synergy_pin_interpolate_knots(long long m0, long long m1, long long J, long long n1, long long nv, long long K,
    const long long* jn, const double* w, const double* S, double* Sq, double* Sv) {
  const long long n = 2 * nv * K, h = nv * K;
  for (long long m = m0; m < m1; ++m) {
    for (long long t = 0; t < n1; ++t) {
      const double* a = S + (m * J + jn[t]) * n;
      const double* b = a + n;
      const double wt = w[t], w1 = 1.0 - wt;
      double* q = Sq + (m * n1 + t) * h;
      double* v = Sv + (m * n1 + t) * h;
      for (long long e = 0; e < h; ++e) { q[e] = w1 * a[e] + wt * b[e]; v[e] = w1 * a[h + e] + wt * b[h + e]; }
    }
  }
  return 0;
}
"""


def _key(opts: BuildOptions) -> str:
    h = hashlib.sha256()
    h.update(f"variational{VARIATIONAL_VERSION};{platform.machine()};{opts.cc};{' '.join(opts.cflags)}".encode())
    h.update(_SOURCE.encode())
    return h.hexdigest()[:24]


class VariationalLibrary:
    """The loaded kernels: :meth:`propagate` and :meth:`interpolate`."""

    def __init__(self, path: Path, key: str) -> None:
        lib = load_checked(path, key, "synergy_pin_variational_key")
        ll, vp = ctypes.c_longlong, ctypes.c_void_p
        lib.synergy_pin_knot_sensitivities.argtypes = [ll, ll, ll, ll, ll, vp, vp, vp, vp, vp]
        lib.synergy_pin_knot_sensitivities.restype = ctypes.c_int
        lib.synergy_pin_interpolate_knots.argtypes = [ll, ll, ll, ll, ll, ll, vp, vp, vp, vp, vp]
        lib.synergy_pin_interpolate_knots.restype = ctypes.c_int
        self._lib = lib
        self.path, self.key = path, key

    def propagate(self, L: NDArray[np.float64], Bk: NDArray[np.float64], Bm: NDArray[np.float64],
                  H: NDArray[np.float64], n_threads: int = 1) -> NDArray[np.float64]:
        """S (M, J, 2nv, K) at the knots from ``L`` (M, J, nv, 2nv) [1/s², 1/s], ``Bk`` (M, J, nv, K) and
        ``Bm`` (M, J-1, nv, K) [per unit of β, 1/s²], ``H`` (J-1,) [s] (see the module docstring)."""
        M, J, nv, _ = L.shape
        K = Bk.shape[-1]
        if L.shape != (M, J, nv, 2 * nv) or Bk.shape != (M, J, nv, K) or Bm.shape != (M, J - 1, nv, K) \
                or H.shape != (J - 1,):
            raise ValueError(f"inconsistent shapes {L.shape}, {Bk.shape}, {Bm.shape}, {H.shape}")
        L, Bk, Bm, H = (np.ascontiguousarray(x, dtype=np.float64) for x in (L, Bk, Bm, H))
        S = np.empty((M, J, 2 * nv, K))
        ptrs = tuple(x.ctypes.data for x in (L, Bk, Bm, H, S))
        fn = self._lib.synergy_pin_knot_sensitivities
        status = _in_chunks(lambda m0, m1: int(fn(m0, m1, J, nv, K, *ptrs)), M, max(1, min(int(n_threads), M // CHUNK)))
        if status != 0:
            raise MemoryError("the compiled variational equations could not allocate their buffers")
        return S

    def interpolate(self, S: NDArray[np.float64], j: NDArray[np.intp], w: NDArray[np.float64], n_threads: int = 1
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``Sq``, ``Sv`` (M, N+1, nv, K) from ``S`` (M, J, 2nv, K) at the knots: sample n is ``(1 − w[n]) S[j[n]]
        + w[n] S[j[n] + 1]`` (``j``, ``w``: (N+1,), :func:`~synergy_pin.solver.sensitivities.interpolate_knots`'s)."""
        M, J, n2, K = S.shape
        nv, n1 = n2 // 2, j.shape[0]
        if w.shape != (n1,) or n2 != 2 * nv or J < 2 or int(j.min()) < 0 or int(j.max()) > J - 2:
            raise ValueError(f"inconsistent knots: S {S.shape}, j {j.shape}, w {w.shape}")
        S = np.ascontiguousarray(S, dtype=np.float64)
        jj = np.ascontiguousarray(j, dtype=np.int64)
        ww = np.ascontiguousarray(w, dtype=np.float64)
        Sq, Sv = np.empty((M, n1, nv, K)), np.empty((M, n1, nv, K))
        ptrs = tuple(x.ctypes.data for x in (jj, ww, S, Sq, Sv))
        fn = self._lib.synergy_pin_interpolate_knots
        # (memory-bound: one thread unless the batch is large)
        _in_chunks(lambda m0, m1: int(fn(m0, m1, J, n1, nv, K, *ptrs)), M, max(1, min(int(n_threads), M // (16 * CHUNK))))
        return Sq, Sv


def build_variational(opts: BuildOptions | None = None) -> VariationalLibrary:
    """The kernels: loaded from the cache, else compiled into it (:class:`~.codegen.CompileError`)."""
    opts = opts or BuildOptions.from_env()
    key = _key(opts)
    return cached("variational", key, opts, lambda: _SOURCE % {"key": key},
                  lambda path, seconds: VariationalLibrary(path, key))
