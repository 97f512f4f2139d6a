#!/usr/bin/env python3
"""Performance figures of synergy-pin on the bundled planar arm, all measured in one run.

What is measured (robot: ``Robot.load("planar_arm_2dof")``, T = 1 s, N = 1000 steps):

1. **Exploration throughput** -- signal-steps per second of
   :func:`synergy_pin.simulate` on 190 low-passed random torque signals, against

   a. a naive per-signal Python loop: fixed-step RK4 with one ``pin.aba`` call
      per stage and the same torque interpolation as ``simulate`` (its
      midpoint stages use the package's ``trajectory.midpoint_samples`` when
      the package defines it, else the mean of the two neighbouring samples,
      i.e. linear interpolation). It is timed on a subset of the signals and
      scaled to all of them; its final postures are checked against
      ``simulate`` (they should agree to ~1e-12 rad; a warning is printed
      otherwise);
   b. MuJoCo's threaded ``mujoco.rollout`` on the same URDF (one motor per
      joint, RK4, same step). MuJoCo holds ``ctrl`` constant over a step
      (zero-order hold), so its final postures differ slightly from ours; the
      difference is reported, and a Python RK4 with zero-order hold is run
      against MuJoCo to show that the model itself matches. MuJoCo is the
      optional ``benchmark`` extra (``pip install -e .[benchmark]``); without it
      this comparison is skipped.

2. **Building 100 minimum-jerk exploration signals** with
   :func:`synergy_pin.signals.minimum_jerk`.

3. **One reach** q0 -> q_target without the forward check: the kernel
   ``SynergySet._solve_arrays`` (combinators a, Θa with its derivatives,
   D(Θa), the projection b and err_P) and the public ``solve`` with
   ``verify=False`` and ``verify=True``, for the set explored from the 100
   minimum-jerk signals; and the kernel for the 90-signal random set. The
   target is the inverse kinematics of a hand point 0.15 m from the start
   hand position (``circle_targets(robot)[0]``). The one-off factorisation
   of a set (built on its first solve) is reported separately.

4. **Batch solving**: ``SynergySet.evaluate`` on 1000 joint targets against a
   Python loop of ``solve(q, verify=False)`` over 100 of them (scaled).

Threads: Pinocchio's batched algorithms (``Robot(n_threads=...)``) and
``mujoco.rollout`` get the same number of threads, ``--threads`` (default 2,
as many MjData as threads), so the comparison is like for like on any machine.

Why the minimum of repeats: on a shared machine, other processes can only
*add* time to a measurement (pre-emption, cache and memory-bandwidth
contention, OpenMP threads waiting for a de-scheduled peer); nothing makes
code run faster than it can. The minimum over several repeats is therefore
the most reproducible estimate of the code's own cost, whereas the mean and
median absorb whatever else the machine was doing. Competing implementations
are timed in interleaved, rotated repeats (A B C, B C A, C A B, ...), so a
burst of background load hits all of them rather than one, and every ratio
printed is computed from timings taken in this same run. Each timed block
runs with the garbage collector disabled, after an untimed warm-up call.
Short calls are repeated inside a block so that it lasts about 0.1 s (0.03 s
with ``--quick``), and the block time is divided by the number of calls.
At the end the script reports how many CPUs other processes used during the
run (from ``/proc/stat``): if that is high, the figures are pessimistic. On
an overloaded machine a measurement stops repeating after a wall-clock cap
(keeping at least 2 repeats) and says so, to keep the run near one minute.

Usage::

    PYTHONPATH=. python scripts/benchmark.py [--repeats N] [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

import synergy_pin
from synergy_pin import Robot, kinematics, signals, tasks
from synergy_pin.synergies import SynergySet

ROBOT_NAME = "planar_arm_2dof"
DURATION = 1.0
N_STEPS = 1000  # time steps per signal (h = 1 ms)
N_EXPLORE = 190  # random signals for the exploration benchmark
N_MINJERK = 100
N_RANDOM_SET = 90
N_BATCH = 1000
N_LOOP = 100

# Targets of the summary table: (comparison, threshold).
TARGET_VS_MUJOCO = 2.5  # exploration at least this many times faster than MuJoCo
TARGET_VS_NAIVE = 20.0  # ... and than the naive Python loop
TARGET_REACH_S = 0.5e-3  # one reach (the kernel), seconds
TARGET_MINJERK_S = 2.0  # building 100 minimum-jerk signals, seconds
PARK_S = 0.2  # pause before each timed block, for idle thread pools to park


# ----------------------------------------------------------------------------- timing
@dataclass
class Timed:
    """A callable to time; ``number`` calls per timed block (0: calibrate from ``budget``)."""

    fn: Callable[[], Any]
    number: int = 1


def _block(fn: Callable[[], Any], number: int) -> float:
    """Seconds per call of one timed block of ``number`` calls, GC disabled."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        dt = time.perf_counter() - t0
    finally:
        if enabled:
            gc.enable()
    return dt / number


class Timing:
    """Interleaved minimum-of-repeats timing with a wall-clock cap per measurement.

    On a badly overloaded machine one repeat can take many times longer than
    on an idle one; after ``cap`` seconds a measurement stops at the end of
    the current round (keeping at least ``min_rounds``) and says so, so the
    whole benchmark stays around a minute.
    """

    def __init__(self, repeats: int, budget: float, cap_scale: float = 1.0, min_rounds: int = 2) -> None:
        self.repeats = repeats
        self.budget = budget
        self.cap_scale = cap_scale
        self.min_rounds = min(min_rounds, repeats)
        self.short: dict[str, int] = {}  # measurement -> repeats actually done, when cut short

    def run(self, label: str, items: dict[str, Timed], cap: float) -> dict[str, float]:
        """Minimum over the repeats of the seconds per call of each item.

        Each item is warmed up once (that call also calibrates ``number`` when
        it is 0). Repeat r starts with item r mod len(items), so no item is
        always first or last.
        """
        names = list(items)
        gc.collect()
        t0 = time.perf_counter()
        for name in names:
            it = items[name]
            t = _block(it.fn, 1)  # warm-up
            if it.number <= 0:
                it.number = max(1, min(100_000, int(self.budget / max(t, 1e-9))))
        best = {name: math.inf for name in names}
        for r in range(self.repeats):
            k = r % len(names)
            for name in names[k:] + names[:k]:
                # Let the previous item's thread pools (OpenMP, MuJoCo's) stop spinning first:
                # on 2 cores a pool still busy-waiting slows whatever runs next.
                time.sleep(PARK_S)
                best[name] = min(best[name], _block(items[name].fn, items[name].number))
            done = r + 1
            if done < self.repeats and done >= self.min_rounds and time.perf_counter() - t0 > cap * self.cap_scale:
                self.short[label] = done
                say(f"    (time cap: {label} stopped after {done} of {self.repeats} repeats; machine busy)")
                break
        return best


# ------------------------------------------------------------------------- machine
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def n_procs() -> int:
    """Like ``nproc``: CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class CpuMeter:
    """CPU time used by *other* processes while the benchmark runs, from ``/proc/stat``.

    Machine-wide busy time (user, nice, system, irq, softirq, plus time stolen
    by the hypervisor) minus this process's own CPU time, over wall time:
    the average number of CPUs something else kept busy. ``None`` off Linux.
    """

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.busy0 = self._busy()
        self.own0 = self._own()

    @staticmethod
    def _busy() -> float | None:
        try:
            fields = Path("/proc/stat").read_text().splitlines()[0].split()
        except (OSError, IndexError):
            return None
        if not fields or fields[0] != "cpu":
            return None
        v = [int(x) for x in fields[1:]]
        v += [0] * (8 - len(v))
        user, nice, system, _idle, _iowait, irq, softirq, steal = v[:8]
        return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")

    @staticmethod
    def _own() -> float:
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def others(self) -> float | None:
        busy = self._busy()
        if busy is None or self.busy0 is None:
            return None
        wall = time.perf_counter() - self.t0
        return max(0.0, (busy - self.busy0) - (self._own() - self.own0)) / max(wall, 1e-9)


def _loadavg() -> tuple[float, float, float]:
    try:
        return os.getloadavg()
    except (AttributeError, OSError):
        return (float("nan"),) * 3


def machine_info(mujoco_version: str | None) -> dict[str, Any]:
    load = _loadavg()
    return {
        "cpu": cpu_model(),
        "nproc": n_procs(),
        "loadavg_1_5_15": [round(x, 2) for x in load],
        "python": platform.python_version(),
        "pin": pin.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco_version or "not installed",
        "synergy_pin": synergy_pin.__version__,
        "platform": platform.platform(),
    }


# ----------------------------------------------------------------- naive reference
def _package_midpoints() -> tuple[Callable[[NDArray[np.float64]], NDArray[np.float64]] | None, str]:
    """The midpoint rule ``simulate`` uses: the package's own, else linear (the mean)."""
    from synergy_pin import trajectory

    fn = getattr(trajectory, "midpoint_samples", None)
    if callable(fn):
        return fn, "package rule synergy_pin.trajectory.midpoint_samples"
    return None, "linear (mean of neighbouring samples)"


def naive_rk4(robot: Robot, torques: NDArray[np.float64], duration: float, *, hold: bool = False) -> NDArray[np.float64]:
    """Final postures (K, nv): per-signal fixed-step RK4 in plain Python, one ``pin.aba`` per stage.

    Torque at the end stages is the sample itself; the two midpoint stages use
    the same midpoint value as :func:`synergy_pin.simulate` (the mean of the
    two neighbouring samples, or the package's ``midpoint_samples`` rule when
    it defines one; it is computed per signal before the loop).
    ``hold=True`` instead holds sample n over the whole step (MuJoCo's
    zero-order hold).
    Damping is applied as ``tau - damping * v`` like the package does. Plain
    RK4 on (q, v) needs nq == nv (revolute/prismatic joints), as for the planar arm.
    """
    model, data = robot.model, robot.data
    if model.nq != model.nv:
        raise ValueError("naive_rk4 integrates q like v: it needs nq == nv (no continuous joints)")
    K, n1, nv = torques.shape
    N = n1 - 1
    h = duration / N
    damp = robot.damping if robot.has_damping else None
    aba = pin.aba
    mid_rule, _ = _package_midpoints()
    out = np.empty((K, nv))
    for k in range(K):
        u = torques[k]
        mids = None if (hold or mid_rule is None) else mid_rule(u)  # (N, nv)
        q = robot.q0.copy()
        v = np.zeros(nv)

        def f(qs: NDArray[np.float64], vs: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
            return aba(model, data, qs, vs, tau if damp is None else tau - damp * vs)

        for n in range(N):
            u0 = u[n]
            um = u0 if hold else (0.5 * (u[n] + u[n + 1]) if mids is None else mids[n])
            u1 = u0 if hold else u[n + 1]
            a1 = f(q, v, u0)
            q2 = q + 0.5 * h * v
            v2 = v + 0.5 * h * a1
            a2 = f(q2, v2, um)
            q3 = q + 0.5 * h * v2
            v3 = v + 0.5 * h * a2
            a3 = f(q3, v3, um)
            q4 = q + h * v3
            v4 = v + h * a3
            a4 = f(q4, v4, u1)
            q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        out[k] = q
    return out


# -------------------------------------------------------------------------- MuJoCo
@dataclass
class MujocoBench:
    """A compiled MuJoCo model of the URDF plus a thread pool and buffers for ``rollout``."""

    mujoco: Any
    model: Any
    datas: list[Any]
    pool: Any
    init: NDArray[np.float64]  # (K, nstate)
    ctrl: NDArray[np.float64]  # (K, N, nu)
    state: NDArray[np.float64]  # (K, N, nstate) output
    sensordata: NDArray[np.float64]
    nstep: int

    @classmethod
    def build(cls, urdf: str, q0: NDArray[np.float64], torques: NDArray[np.float64], duration: float, nthread: int) -> "MujocoBench":
        import mujoco
        from mujoco import rollout

        K, n1, nv = torques.shape
        N = n1 - 1
        spec = mujoco.MjSpec.from_file(urdf)
        for j in spec.joints:
            act = spec.add_actuator()
            act.name = f"motor_{j.name}"
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.target = j.name
            act.gear[0] = 1.0
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
        spec.option.timestep = duration / N
        model = spec.compile()
        if model.nu != nv or model.nq != nv:
            raise RuntimeError(f"MuJoCo model has nq={model.nq}, nu={model.nu}; expected {nv}")
        d = mujoco.MjData(model)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        mujoco.mj_forward(model, d)
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        s0 = np.empty(mujoco.mj_stateSize(model, full))
        mujoco.mj_getState(model, d, s0, full)
        datas = [mujoco.MjData(model) for _ in range(nthread)]
        pool = rollout.Rollout(nthread=nthread)
        return cls(
            mujoco=mujoco,
            model=model,
            datas=datas,
            pool=pool,
            init=np.ascontiguousarray(np.tile(s0, (K, 1))),
            ctrl=np.ascontiguousarray(torques[:, :N]),  # ctrl is held over each step
            state=np.empty((K, N, s0.size)),
            sensordata=np.empty((K, N, model.nsensordata)),
            nstep=N,
        )

    def run_checked(self) -> None:
        """One rollout through the checking wrapper (validates shapes; also a warm-up)."""
        self.pool.rollout(self.model, self.datas, self.init, self.ctrl, state=self.state, sensordata=self.sensordata)

    def run(self) -> None:
        """The timed call: preallocated outputs, no Python-side checks (MuJoCo's fastest path)."""
        self.pool.rollout(
            [self.model] * self.init.shape[0], self.datas, self.init, self.ctrl,
            skip_checks=True, nstep=self.nstep, state=self.state, sensordata=self.sensordata,
        )

    def final_q(self) -> NDArray[np.float64]:
        """(K, nq) joint positions after the last step, read back through ``mj_setState``."""
        mj = self.mujoco
        d = mj.MjData(self.model)
        out = np.empty((self.state.shape[0], self.model.nq))
        for k in range(out.shape[0]):
            mj.mj_setState(self.model, d, self.state[k, -1], mj.mjtState.mjSTATE_FULLPHYSICS)
            out[k] = d.qpos
        return out

    def mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        mj = self.mujoco
        d = mj.MjData(self.model)
        d.qpos[:] = q
        mj.mj_forward(self.model, d)
        M = np.zeros((self.model.nv, self.model.nv))
        try:
            mj.mj_fullM(self.model, d, M)  # MuJoCo >= 3.3 signature
        except TypeError:
            mj.mj_fullM(self.model, M, d.qM)
        return M

    def close(self) -> None:
        self.pool.close()


def import_mujoco() -> tuple[Any | None, str]:
    try:
        import mujoco
        import mujoco.rollout  # noqa: F401
    except Exception as exc:  # ImportError, or a broken install (missing libGL, ...)
        return None, f"{type(exc).__name__}: {exc}"
    return mujoco, ""


# ------------------------------------------------------------------------- figures
@dataclass
class Figure:
    key: str
    label: str
    value: float | None
    unit: str
    shown: str
    target: str = ""
    ok: bool | None = None  # None: no target; a skipped figure has value None
    note: str = ""

    @property
    def status(self) -> str:
        if self.value is None:
            return "SKIP"
        if self.ok is None:
            return ""
        return "PASS" if self.ok else "MISS"


@dataclass
class Report:
    figures: list[Figure] = field(default_factory=list)
    checks: dict[str, Any] = field(default_factory=dict)
    raw_seconds: dict[str, float] = field(default_factory=dict)

    def add(self, fig: Figure) -> None:
        self.figures.append(fig)


def fmt_time(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.0f} µs"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.3f} s"


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:.3f} M/s" if r >= 1e6 else f"{r / 1e3:.1f} k/s"


def say(msg: str = "") -> None:
    print(msg, flush=True)


# ------------------------------------------------------------------------ sections
def bench_exploration(robot: Robot, args: argparse.Namespace, timing: Timing, rep: Report) -> None:
    say(f"[1] exploration: simulate {N_EXPLORE} signals x {N_STEPS} steps, T = {DURATION:g} s")
    sig = signals.lowpass_random(robot, N_EXPLORE, seed=0, n_steps=N_STEPS)
    u = sig.torques
    K, n1, nv = u.shape
    N = n1 - 1
    steps = K * N
    n_sub = max(1, min(args.naive_signals, K))
    scale = K / n_sub

    keep: dict[str, Any] = {}

    def run_ours() -> None:
        keep["ours"] = synergy_pin.simulate(robot, u, duration=DURATION)

    def run_naive() -> None:
        keep["naive"] = naive_rk4(robot, u[:n_sub], DURATION)

    items: dict[str, Timed] = {"simulate": Timed(run_ours), "naive": Timed(run_naive)}
    mj_bench: MujocoBench | None = None
    mujoco, why = import_mujoco()
    if mujoco is not None:
        try:
            assert robot.urdf_path is not None
            mj_bench = MujocoBench.build(robot.urdf_path, robot.q0, u, DURATION, args.threads)
            mj_bench.run_checked()
            items["mujoco"] = Timed(mj_bench.run)
        except Exception as exc:  # a MuJoCo that cannot load this URDF: report, do not crash
            why = f"{type(exc).__name__}: {exc}"
            mj_bench = None
    if mj_bench is None:
        say(f"    MuJoCo comparison SKIPPED: mujoco unavailable ({why}); "
            "install the benchmark extra: pip install -e .[benchmark]")

    best = timing.run("exploration", items, cap=25.0)
    t_ours = best["simulate"]
    t_naive = best["naive"] * scale
    rep.raw_seconds.update(simulate_190=t_ours, naive_subset=best["naive"], naive_scaled=t_naive)

    # Agreement checks, on the outputs of the last timed calls.
    ours = keep["ours"]
    d_naive = float(np.max(np.abs(keep["naive"] - ours.q[:n_sub, -1])))
    _, rule = _package_midpoints()
    rep.checks["naive_vs_simulate_max_abs_final_q_rad"] = d_naive
    rep.checks["naive_midpoint_rule"] = rule

    rate = steps / t_ours
    say(f"    synergy_pin.simulate   {fmt_time(t_ours):>10}   {fmt_rate(rate)} signal-steps"
        f"   (pin threads: {robot.n_threads})")
    say(f"    naive Python RK4       {fmt_time(t_naive):>10}   {fmt_rate(steps / t_naive)} signal-steps"
        f"   (timed on {n_sub} of {K} signals: {fmt_time(best['naive'])}, scaled x{scale:g})")
    say(f"      naive vs simulate: max |Δq(T)| = {d_naive:.2e} rad   (midpoint torque: {rule})")
    if not d_naive < 1e-9:
        say("      WARNING: the naive loop does not reproduce simulate; the package's torque "
            "interpolation may have changed, so the naive timing may not be like-for-like")
    rep.add(Figure("explore_throughput", "exploration throughput (simulate)", rate, "signal-steps/s", fmt_rate(rate)))
    r_naive = t_naive / t_ours
    rep.add(Figure("explore_vs_naive", "exploration speed-up vs naive Python RK4", r_naive, "x", f"{r_naive:.1f}x",
                   f">= {TARGET_VS_NAIVE:g}x", r_naive >= TARGET_VS_NAIVE,
                   f"naive timed on {n_sub}/{K} signals, scaled"))

    if mj_bench is not None:
        t_mj = best["mujoco"]
        rep.raw_seconds["mujoco_190"] = t_mj
        q_mj = mj_bench.final_q()
        d_mj = float(np.max(np.abs(q_mj - ours.q[:, -1])))
        n_zoh = min(5, K)
        q_zoh = naive_rk4(robot, u[:n_zoh], DURATION, hold=True)
        d_zoh = float(np.max(np.abs(q_mj[:n_zoh] - q_zoh)))
        dM = float(np.max(np.abs(mj_bench.mass_matrix(robot.q0) - pin.crba(robot.model, robot.data, robot.q0))))
        rep.checks.update(
            mujoco_vs_simulate_max_abs_final_q_rad=d_mj,
            mujoco_vs_python_rk4_zoh_max_abs_final_q_rad=d_zoh,
            mujoco_vs_pin_mass_matrix_max_abs=dM,
        )
        say(f"    mujoco.rollout         {fmt_time(t_mj):>10}   {fmt_rate(steps / t_mj)} signal-steps"
            f"   (nthread={args.threads}, {len(mj_bench.datas)} MjData, RK4, dt={DURATION / N:g} s)")
        say(f"      MuJoCo vs simulate: max |Δq(T)| = {d_mj:.2e} rad "
            "(expected: MuJoCo holds ctrl over each step, simulate interpolates between samples)")
        say(f"      MuJoCo vs Python RK4 with the same zero-order hold ({n_zoh} signals): "
            f"max |Δq(T)| = {d_zoh:.2e} rad; mass matrix at q0: max |ΔM| = {dM:.1e}")
        r_mj = t_mj / t_ours
        rep.add(Figure("explore_vs_mujoco", "exploration speed-up vs mujoco.rollout", r_mj, "x", f"{r_mj:.2f}x",
                       f">= {TARGET_VS_MUJOCO:g}x", r_mj >= TARGET_VS_MUJOCO))
        mj_bench.close()
    else:
        rep.add(Figure("explore_vs_mujoco", "exploration speed-up vs mujoco.rollout", None, "x", "skipped",
                       f">= {TARGET_VS_MUJOCO:g}x", None, f"mujoco unavailable: {why}"))


def bench_minimum_jerk(robot: Robot, timing: Timing, rep: Report) -> signals.Signals:
    say(f"[2] building {N_MINJERK} minimum-jerk signals")
    out: dict[str, signals.Signals] = {}

    def build() -> None:
        out["sig"] = signals.minimum_jerk(robot, N_MINJERK, seed=0, n_steps=N_STEPS)

    t = timing.run("minimum_jerk", {"minimum_jerk": Timed(build)}, cap=6.0)["minimum_jerk"]
    rep.raw_seconds["minimum_jerk_100"] = t
    say(f"    signals.minimum_jerk(robot, {N_MINJERK}, seed=0)   {fmt_time(t)}")
    rep.add(Figure("minimum_jerk_100", f"build {N_MINJERK} minimum-jerk signals", t, "s", fmt_time(t),
                   f"< {TARGET_MINJERK_S:g} s", t < TARGET_MINJERK_S))
    return out["sig"]


def bench_reach(robot: Robot, mj_sig: signals.Signals, timing: Timing, rep: Report) -> SynergySet:
    say("[3] one reach (q0 -> IK of a hand target 0.15 m away)")
    syn = SynergySet.explore(robot, mj_sig)
    rnd = SynergySet.explore(robot, signals.lowpass_random(robot, N_RANDOM_SET, seed=0, n_steps=N_STEPS))
    target = tasks.circle_targets(robot)[0]
    q_t = kinematics.inverse_kinematics(robot, target)
    qt2 = q_t[None]

    def fresh(s: SynergySet) -> Callable[[], Any]:
        return lambda: SynergySet(robot=robot, phi=s.phi, theta=s.theta, q0=s.q0, duration=s.duration)._solver()

    # Factorisations: one-off per set (the first solve builds them).
    fac = timing.run("factorisation", {"mj": Timed(fresh(syn)), "rnd": Timed(fresh(rnd))}, cap=2.0)
    syn._solver()
    rnd._solver()
    items = {
        "kernel": Timed(lambda: syn._solve_arrays(qt2, verify=False, keep=False), 0),
        "kernel_rnd": Timed(lambda: rnd._solve_arrays(qt2, verify=False, keep=False), 0),
        "solve": Timed(lambda: syn.solve(q_target=q_t, verify=False), 0),
        "solve_verify": Timed(lambda: syn.solve(q_target=q_t, verify=True), 0),
    }
    best = timing.run("reach", items, cap=6.0)
    rep.raw_seconds.update({f"reach_{k}": v for k, v in best.items()})
    rep.raw_seconds.update(factorise_minjerk=fac["mj"], factorise_random=fac["rnd"])
    sol = syn.solve(q_target=q_t, verify=True)
    sol_r = rnd.solve(q_target=q_t, verify=False)
    rep.checks.update(
        reach_q_target=q_t.tolist(),
        reach_err_projection_minjerk=sol.err_projection,
        reach_err_forward_minjerk=sol.err_forward,
        reach_err_projection_random=sol_r.err_projection,
    )
    say(f"    q_target = {np.array2string(q_t, precision=4)} rad;  err_P = {sol.err_projection:.2e} N·m·s^½ "
        f"(random set: {sol_r.err_projection:.2e}), err_forward = {sol.err_forward:.2e}")
    say(f"    kernel _solve_arrays, {syn.n_synergies} minimum-jerk synergies   {fmt_time(best['kernel']):>10}"
        f"   ({items['kernel'].number} calls per block)")
    say(f"    kernel _solve_arrays, {rnd.n_synergies} random synergies         {fmt_time(best['kernel_rnd']):>10}")
    say(f"    solve(verify=False)                          {fmt_time(best['solve']):>10}")
    say(f"    solve(verify=True), with forward simulation  {fmt_time(best['solve_verify']):>10}")
    say(f"    one-off factorisation per set: minimum-jerk {fmt_time(fac['mj'])}, random {fmt_time(fac['rnd'])}")
    rep.add(Figure("reach_kernel_minjerk", f"reach kernel ({syn.n_synergies} min-jerk synergies)", best["kernel"], "s",
                   fmt_time(best["kernel"]), f"< {TARGET_REACH_S * 1e3:g} ms", best["kernel"] < TARGET_REACH_S))
    rep.add(Figure("reach_kernel_random", f"reach kernel ({rnd.n_synergies} random synergies)", best["kernel_rnd"], "s",
                   fmt_time(best["kernel_rnd"])))
    rep.add(Figure("reach_solve", "reach, solve(verify=False)", best["solve"], "s", fmt_time(best["solve"])))
    rep.add(Figure("reach_solve_verify", "reach, solve(verify=True)", best["solve_verify"], "s",
                   fmt_time(best["solve_verify"])))
    return syn


def bench_batch(robot: Robot, syn: SynergySet, timing: Timing, rep: Report) -> None:
    say(f"[4] batch: evaluate({N_BATCH} targets) vs a Python loop of solve() over {N_LOOP}")
    Q = kinematics.sample_workspace(robot, N_BATCH, seed=0)
    sub = Q[:N_LOOP]
    items = {
        "evaluate": Timed(lambda: syn.evaluate(Q)),
        "loop": Timed(lambda: [syn.solve(q, verify=False) for q in sub]),
    }
    best = timing.run("batch", items, cap=6.0)
    per_batch = best["evaluate"] / N_BATCH
    per_loop = best["loop"] / N_LOOP
    rep.raw_seconds.update(evaluate_1000=best["evaluate"], solve_loop_100=best["loop"])
    ev = syn.evaluate(Q)
    loop_err = np.array([syn.solve(q, verify=False).err_projection for q in sub])
    d = float(np.max(np.abs(ev["err_projection"][:N_LOOP] - loop_err)))
    rep.checks["evaluate_vs_solve_max_abs_err_projection"] = d
    ratio = per_loop / per_batch
    say(f"    evaluate: {fmt_time(best['evaluate'])} for {N_BATCH} = {fmt_time(per_batch)} per target")
    say(f"    loop:     {fmt_time(best['loop'])} for {N_LOOP} = {fmt_time(per_loop)} per target"
        f"  (scaled to {N_BATCH}: {fmt_time(per_loop * N_BATCH)})")
    say(f"    batch speed-up {ratio:.1f}x;  evaluate vs solve: max |Δerr_P| = {d:.1e}")
    rep.add(Figure("evaluate_per_target", f"evaluate(), per target (M={N_BATCH})", per_batch, "s", fmt_time(per_batch)))
    rep.add(Figure("batch_vs_loop", "batch speed-up, evaluate() vs solve() loop", ratio, "x", f"{ratio:.1f}x",
                   note=f"loop timed on {N_LOOP} targets, scaled"))


def bench_synthesis(robot: Robot, timing: Timing, rep: Report) -> None:
    """Issue 3's many small solves: development grids, forward-error maps, the subset study."""
    from synergy_pin.comparison import evaluate_subsets, random_subsets
    from synergy_pin.synthesis import develop, workspace_grid

    say("[5] synthesis: development on a 900-target grid, forward-error map, 100 random subsets x 13 targets")
    full = SynergySet.explore(robot, signals.lowpass_random(robot, 90, seed=0))
    grid = workspace_grid(robot, 900)
    dev_box: dict[str, Any] = {}

    def run_develop() -> None:
        dev_box["dev"] = develop(full, target_error=1e-3, max_synergies=12, grid=grid, seed=0)

    best = timing.run("develop", {"develop": Timed(run_develop)}, cap=10.0)
    dev = dev_box["dev"]
    red = dev.synergies
    n_steps = len(dev.steps)
    say(f"    develop(): {fmt_time(best['develop'])} for {n_steps} grid evaluations "
        f"-> {red.n_synergies} synergies, mean err_P {dev.steps[-1].mean_error:.2e}")
    rep.add(Figure("develop", "develop() on the planar arm (90 random signals)", best["develop"], "s",
                   fmt_time(best["develop"]), note=f"{n_steps} evaluations of {grid.size} targets"))

    sub_q = grid.q[:: max(1, grid.size // 50)][:50]
    items = {
        "grid": Timed(lambda: red.evaluate(grid.q)),
        "grid_loop": Timed(lambda: [red.solve(q, verify=False) for q in sub_q]),
        "fwd_map": Timed(lambda: red.evaluate(grid.q, verify=True)),
        "fwd_loop": Timed(lambda: [red.solve(q, verify=True) for q in sub_q[:10]]),
    }
    t = timing.run("grid", items, cap=15.0)
    per_grid, per_loop = t["grid"] / grid.size, t["grid_loop"] / len(sub_q)
    per_fwd, per_fwd_loop = t["fwd_map"] / grid.size, t["fwd_loop"] / 10
    say(f"    projection-error map: {fmt_time(t['grid'])} for {grid.size} targets ({fmt_time(per_grid)} each); "
        f"loop of solve(): {fmt_time(per_loop)} each -> {per_loop / per_grid:.1f}x")
    say(f"    forward-error map:    {fmt_time(t['fwd_map'])} for {grid.size} targets, one simulation "
        f"({fmt_time(per_fwd)} each); loop of solve(verify=True): {fmt_time(per_fwd_loop)} each "
        f"-> {per_fwd_loop / per_fwd:.1f}x")
    rep.add(Figure("grid_map", f"projection-error map, {grid.size} targets", t["grid"], "s", fmt_time(t["grid"]),
                   note=f"{per_loop / per_grid:.1f}x a loop of solve()"))
    rep.add(Figure("forward_map", f"forward-error map, {grid.size} targets", t["fwd_map"], "s", fmt_time(t["fwd_map"]),
                   note=f"{per_fwd_loop / per_fwd:.1f}x a loop of solve(verify=True)"))

    qt = np.stack([kinematics.inverse_kinematics(robot, p) for p in tasks.circle_targets(robot)])
    idx = random_subsets(full.n_synergies, red.n_synergies, 100, seed=0)
    items = {
        "batched": Timed(lambda: evaluate_subsets(full, idx, qt)),
        "loop": Timed(lambda: [full.subset(i).evaluate(qt) for i in idx]),
    }
    t = timing.run("subsets", items, cap=10.0)
    a = evaluate_subsets(full, idx, qt)
    b = np.stack([full.subset(i).evaluate(qt)["err_projection"] for i in idx])
    rep.checks["subsets_batched_vs_loop_max_rel"] = float(np.max(np.abs(a - b) / b))
    say(f"    subset study: batched {fmt_time(t['batched'])}, per-subset loop {fmt_time(t['loop'])} "
        f"-> {t['loop'] / t['batched']:.1f}x (max rel. difference {rep.checks['subsets_batched_vs_loop_max_rel']:.1e})")
    rep.add(Figure("subset_study", "subset study, 100 subsets x 13 targets", t["batched"], "s", fmt_time(t["batched"]),
                   note=f"{t['loop'] / t['batched']:.1f}x the per-subset loop"))


# ---------------------------------------------------------------------------- main
def summary(rep: Report) -> str:
    rows = [("figure", "value", "target", "status")]
    rows += [(f.label, f.shown, f.target or "-", f.status) for f in rep.figures]
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    line = "  ".join("-" * x for x in w)
    out = [line]
    for i, r in enumerate(rows):
        out.append(f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:<{w[2]}}  {r[3]}")
        if i == 0:
            out.append(line)
    out.append(line)
    return "\n".join(out)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=None, help="timed repeats per measurement (default 5, 2 with --quick)")
    p.add_argument("--quick", action="store_true", help="fewer repeats and shorter blocks")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON to PATH")
    p.add_argument("--threads", type=int, default=2,
                   help="threads for Pinocchio's batched algorithms and for mujoco.rollout (default 2)")
    p.add_argument("--naive-signals", type=int, default=19, help="signals the naive loop is timed on (default 19)")
    args = p.parse_args(argv)
    if args.repeats is None:
        args.repeats = 2 if args.quick else 5
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    args.budget = 0.03 if args.quick else 0.1  # seconds per timed block of short calls
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    t_start = time.perf_counter()
    meter = CpuMeter()
    mujoco, _ = import_mujoco()
    info = machine_info(getattr(mujoco, "__version__", None) if mujoco is not None else None)
    say(f"synergy-pin benchmark  |  CPU: {info['cpu']}  |  nproc: {info['nproc']}  |  "
        f"load avg: {', '.join(f'{x:g}' for x in info['loadavg_1_5_15'])}")
    say(f"python {info['python']}  pin {info['pin']}  numpy {info['numpy']}  mujoco {info['mujoco']}  "
        f"synergy-pin {info['synergy_pin']}")
    say(f"robot: {ROBOT_NAME}; timing: min of {args.repeats} interleaved repeats"
        f"{' (--quick)' if args.quick else ''}; threads: {args.threads}")
    say()
    robot = Robot.load(ROBOT_NAME, n_threads=args.threads)
    rep = Report()
    timing = Timing(args.repeats, args.budget, cap_scale=0.5 if args.quick else 1.0)
    bench_exploration(robot, args, timing, rep)
    mj_sig = bench_minimum_jerk(robot, timing, rep)
    syn = bench_reach(robot, mj_sig, timing, rep)
    bench_batch(robot, syn, timing, rep)
    bench_synthesis(robot, timing, rep)
    elapsed = time.perf_counter() - t_start
    load_end = _loadavg()
    info["loadavg_end_1_5_15"] = [round(x, 2) for x in load_end]
    say()
    say(summary(rep))
    if timing.short:
        say("repeats cut short by the time cap: " + ", ".join(f"{k} {v}/{args.repeats}" for k, v in timing.short.items()))
    say(f"total benchmark time: {elapsed:.1f} s;  load average at the end: "
        f"{', '.join(f'{x:g}' for x in info['loadavg_end_1_5_15'])}")
    others = meter.others()
    info["other_processes_cpus"] = None if others is None else round(others, 2)
    if others is not None:
        say(f"other processes used {others:.2f} of {info['nproc']} CPUs on average during the run")
        if others > 0.25:
            say("NOTE: the machine was shared. Figures that rely on OpenMP threads "
                "(simulate, D(Θa), solve(verify=True)) suffer most from competing processes, "
                "so they are pessimistic; re-run on an idle machine for reference numbers.")

    if args.json:
        doc = {
            "machine": info,
            "settings": {"robot": ROBOT_NAME, "repeats": args.repeats, "quick": args.quick,
                         "threads": args.threads, "n_steps": N_STEPS, "naive_signals": args.naive_signals,
                         "statistic": "minimum over interleaved repeats",
                         "repeats_cut_short": timing.short},
            "figures": {
                f.key: {"label": f.label, "value": f.value, "unit": f.unit, "target": f.target or None,
                        "status": f.status or None, "note": f.note or None}
                for f in rep.figures
            },
            "checks": rep.checks,
            "seconds": rep.raw_seconds,
            "total_seconds": elapsed,
        }
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        say(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
