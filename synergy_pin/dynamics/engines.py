"""Per-robot state of the batched dynamics: the model pool, the thread-count policies and scratch data.

All batched calls go through ``pinocchio.rneaInParallel`` / ``abaInParallel``
on a ``ModelPool`` of ``robot.n_threads`` models (columns are samples). The
pools, the thread-count policies and the scratch data belong to this package:
each robot gets one :class:`_Engine`, kept while the robot lives.
"""

from __future__ import annotations

import time
import weakref

import pinocchio as pin

from ..robot import Robot
from ..threads import limit_blas_threads

__all__ = ["MIN_PARALLEL_BATCH", "threads_for", "engine_of", "ThreadChooser"]

#: Below this many samples per call, one thread beats OpenMP's start-up cost.
MIN_PARALLEL_BATCH = 64


def threads_for(robot: Robot, batch: int) -> int:
    """Threads for one batched call of ``batch`` samples."""
    return robot.n_threads if batch >= MIN_PARALLEL_BATCH else 1


class _CallThreads:
    """Thread count for one-off batched calls (RNEA/ABA outside the integrator).

    Keeps a running per-sample cost for 1 and ``n`` threads and uses the
    cheaper; every 64th call tries the other count, so the choice follows the
    machine's load (with another process on a core, 2 OpenMP threads cost ~10x
    more than 1).
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.cost: dict[int, float] = {}
        self.calls = 0

    def pick(self, batch: int) -> int:
        if self.n == 1 or batch < MIN_PARALLEL_BATCH:
            return 1
        self.calls += 1
        for nt in (self.n, 1):
            if nt not in self.cost:
                return nt
        best = min(self.cost, key=self.cost.__getitem__)
        if self.calls % 64 == 0:
            return 1 if best == self.n else self.n
        return best

    def record(self, nt: int, batch: int, seconds: float) -> None:
        if self.n == 1 or batch < MIN_PARALLEL_BATCH:
            return
        per = seconds / batch
        old = self.cost.get(nt)
        self.cost[nt] = per if old is None else 0.7 * old + 0.3 * per


class _Engine:
    """Per-robot state of the batched dynamics: the model pool, thread policy and scratch data."""

    def __init__(self, robot: Robot) -> None:
        limit_blas_threads()
        self.pool = pin.ModelPool(robot.model, robot.n_threads)
        self.calls = _CallThreads(robot.n_threads)
        self.data = robot.model.createData()
        self.rate_bound: float | None = None  # damping_rate_bound, computed on first use
        self.rates: dict[bytes, float] = {}  # damping_rate by posture (its bytes), for the last few postures


_ENGINES: "weakref.WeakKeyDictionary[Robot, _Engine]" = weakref.WeakKeyDictionary()


def _engine(robot: Robot) -> _Engine:
    eng = _ENGINES.get(robot)
    if eng is None:
        eng = _ENGINES[robot] = _Engine(robot)
    return eng


class _ThreadChooser:
    """Picks 1 or ``n`` OpenMP threads for a long run of small parallel calls.

    A simulation makes 4 ``abaInParallel`` calls per step. On an idle machine
    ``n`` threads are ~1.8x faster, but when another process holds a core,
    every call waits for a descheduled thread and ``n`` threads become ~10x
    *slower* than one. So every ``period`` steps we time ``trial`` steps with
    each count and use the faster until the next check.
    """

    def __init__(self, n: int, period: int = 250, trial: int = 4) -> None:
        self.n, self.period, self.trial = n, period, trial
        self.current = n
        self._t: dict[int, float] = {}
        self._t0 = 0.0

    def threads(self, step: int) -> int:
        if self.n == 1:
            return 1
        phase = step % self.period
        if phase == 0:
            self._t0 = time.perf_counter()
            return self.n
        if phase == self.trial:
            now = time.perf_counter()
            self._t[self.n], self._t0 = now - self._t0, now
            return 1
        if phase == 2 * self.trial:
            self._t[1] = time.perf_counter() - self._t0
            self.current = self.n if self._t[self.n] <= self._t[1] else 1
        if phase < self.trial:
            return self.n
        if phase < 2 * self.trial:
            return 1
        return self.current


#: Public names for code outside :mod:`synergy_pin.dynamics` that integrates its own state in lockstep
#: (the muscle layer): the per-robot engine (its ``pool`` feeds ``pinocchio.abaInParallel``) and the
#: load-following thread choice of long runs of small parallel calls.
engine_of = _engine
ThreadChooser = _ThreadChooser
