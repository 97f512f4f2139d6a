#!/usr/bin/env python3
"""Performance figures of synergy-pin on the bundled planar arm, all measured in one run.

What is measured (robot: ``Robot.load("planar_arm_2dof")``, T = 1 s, N = 1000 steps):

1. **Exploration throughput** -- signal-steps per second of
   :func:`synergy_pin.simulate` on 190 low-passed random torque signals, with
   each RK4 engine (:mod:`synergy_pin.compiled`): ``"compiled"`` (the whole
   step as generated C; needs the ``fast`` extra and a C compiler, else its
   figures are skipped and the script says how to install them) and
   ``"pinocchio"`` (4 ``abaInParallel`` calls per step), against

   a. a naive per-signal Python loop: the slow reference ``naive_rk4`` of
      ``tests/reference.py`` (fixed-step RK4, one ``pin.aba`` call per stage).
      It is handed the package's own midpoint rule
      (``synergy_pin.trajectory.midpoint_samples``, computed once per signal),
      so its torque interpolation is the one ``simulate`` uses and the loop,
      not a per-step Lagrange evaluation, is what gets timed. It is timed on
      a subset of the signals and scaled to all of them; its final postures
      are checked against ``simulate`` (they should agree to ~1e-12 rad; a
      warning is printed otherwise). The share of ``simulate`` spent inside
      Pinocchio's ``abaInParallel`` (4 calls per step, timed on their own) is
      printed too, with the speed-ups that a zero-overhead loop would reach;
   b. MuJoCo's threaded ``mujoco.rollout`` on the same URDF (one motor per
      joint, RK4, same step). MuJoCo holds ``ctrl`` constant over a step
      (zero-order hold), so its final postures differ slightly from ours; the
      difference is reported, and ``naive_rk4(..., hold=True)`` (the same
      zero-order hold) is run against MuJoCo to show that the model itself
      matches. MuJoCo is the optional ``bench`` extra
      (``pip install -e '.[bench]'``); without it this comparison is skipped
      and the benchmark says so (``MUJOCO_MISSING``).

2. **Building 100 minimum-jerk exploration signals** with
   :func:`synergy_pin.signals.minimum_jerk`.

3. **One reach** q0 -> q_target, for the set explored from the 100
   minimum-jerk signals and for a 90-signal random set: the kernel
   ``ReachSolver.run(batch, SolveOptions(verify=False))`` on a prepared one-target
   batch (combinators a, Θa with its derivatives, D(Θa), the projection b and
   err_P), split into the public steps ``interpolate``, ``ideal_torques`` and
   ``project`` of :mod:`synergy_pin.solver`; and the public
   ``SynergySet.solve`` with ``verify=False`` and ``verify=True``. The target
   is the inverse kinematics of a hand point 0.15 m from the start hand
   position (``tasks.circle_targets(robot)[0]``). The one-off factorisations
   of a set (built on its first solve) are reported separately.

4. **Batch solving**: ``SynergySet.evaluate`` on 1000 joint targets against a
   Python loop of ``solve(q_target=q, verify=False)`` over 100 of them (scaled).

5. **Synthesis**: ``develop`` on a 900-target grid, the projection- and
   forward-error maps of the developed set against loops of ``solve``, and
   ``comparison.evaluate_subsets`` on 100 random subsets x 13 targets against
   a per-subset loop.

6. **Forward refinement** on the planar arm and on ur5, in verified solves.

7. **Refinement against Crocoddyl's FDDP** (``scripts/bench_crocoddyl.py`` says
   how): refined ur5 hand reaches against FDDP on the same targets, one reach
   at a time and 25 together, Crocoddyl run by ``scripts/crocoddyl_reference.py``
   in an environment of its own (built under ``~/.cache/synergy-pin`` on first
   use; ``--crocoddyl-env DIR`` names another, ``--no-crocoddyl`` skips it).

8. **Synthesis payback** on ur5 and panda: the wall time of
   ``synthesize_with(robot, "best")`` (90 minimum-jerk signals, the default
   development), our median refined hand reach that lands, and after how many
   reaches the set pays for itself against Crocoddyl FDDP:
   ``N = synthesis_time / (croc_reach_time - our_reach_time)``, target <= 10 on
   ur5 (:func:`bench_payback`); and on ur5 the same for a smaller synthesis
   (:data:`SMALL_SYNTHESIS`: 20 signals, a 16-target grid, at most 10 synergies, on
   100 steps), with how many of its 25 refined reaches land. Crocoddyl's time comes from this run's section [7]
   (the same 100-step grid on both sides), else from ``--crocoddyl-seconds ARM=S``; without either the script
   says how to get it.

Everything goes through synergy-pin's public API (no name starting with
``_``). The slow reference comes from ``tests/reference.py``, the one copy
the tests also check the package against: this script puts the repository
root and its ``tests/`` folder on ``sys.path`` (the root first, so a source
checkout runs without installing).

Timing (``scripts/timing.py``, shared with other scripts): each figure is the
minimum over interleaved, rotated repeats, so background load on a shared
machine can only make figures pessimistic, never flattering, and every ratio
printed comes from timings of this same run; see that module for why. At the
end the script reports how many CPUs other processes used during the run
(from ``/proc/stat``): if that is high, the figures are pessimistic.

Threads: Pinocchio's batched algorithms (``Robot(n_threads=...)``) and
``mujoco.rollout`` get the same number of threads, ``--threads`` (default 2,
as many MjData as threads), so the comparison is like for like on any machine.

``--quick`` shrinks every size (100 steps, a few signals and targets) and
times each figure once with short blocks: a smoke test of the whole script in
seconds. Its figures are not comparable with the full run's and are not
checked against the targets.

Usage::

    python scripts/benchmark.py [--repeats N] [--quick] [--threads N] [--json PATH] [--no-crocoddyl]
                                [--crocoddyl-env DIR] [--crocoddyl-seconds ur5=S]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
for extra in (ROOT / "tests", ROOT):  # sys.path becomes [ROOT, ROOT/tests, scripts/, ...]
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from reference import naive_rk4  # noqa: E402  (tests/reference.py)
from timing import CpuMeter, Timed, Timing, cpu_model, loadavg, n_procs  # noqa: E402  (scripts/timing.py)
from bench_crocoddyl import bench_crocoddyl  # noqa: E402  (scripts/bench_crocoddyl.py: section [7])

import synergy_pin  # noqa: E402
import synergy_pin as sp  # noqa: E402
from synergy_pin import Robot, compiled, dynamics, kinematics, signals, tasks  # noqa: E402
from synergy_pin.solver import ReachSolver, SolveOptions, ideal_torques, project  # noqa: E402
from synergy_pin.synergies import SynergySet  # noqa: E402
from synergy_pin.trajectory import midpoint_samples  # noqa: E402

#: The joint displacement of the reach scripts/crocoddyl_reference.py solves with Crocoddyl's FDDP [rad].
#: The last wrist joint stays: it does not move the hand, so minimum-jerk exploration never moves it either.
CROCODDYL_DQ = np.array([0.2, -0.15, 0.1, 0.1, -0.1, 0.0])

#: The paper's four steps without the forward simulation (the reach kernel that is timed).
NO_VERIFY = SolveOptions(verify=False)

ROBOT_NAME = "planar_arm_2dof"
DURATION = 1.0

# Targets of the summary table: (comparison, threshold).
TARGET_VS_MUJOCO = 3.0  # exploration (the compiled engine) at least this many times faster than MuJoCo
TARGET_VS_NAIVE = 20.0  # ... and than the naive Python loop
TARGET_REACH_S = 0.5e-3  # one reach (the kernel), seconds
TARGET_MINJERK_S = 2.0  # building 100 minimum-jerk signals, seconds


@dataclass(frozen=True)
class Sizes:
    """Problem sizes of one run (the full run's are the README's)."""

    n_steps: int = 1000  # time steps per signal (h = 1 ms)
    n_explore: int = 190  # random signals for the exploration benchmark
    n_naive: int = 19  # of which the naive loop is timed on (then scaled)
    n_zoh: int = 5  # signals of the zero-order-hold check against MuJoCo
    n_minjerk: int = 100
    n_random_set: int = 90
    n_batch: int = 1000  # targets of evaluate()
    n_loop: int = 100  # of which a loop of solve() is timed on
    n_develop_set: int = 90  # random signals of the set develop() reduces
    grid: int = 900  # development grid
    max_synergies: int = 12
    n_grid_loop: int = 50  # grid targets of the loop of solve(verify=False)
    n_fwd_loop: int = 10  # ... of the loop of solve(verify=True)
    n_subsets: int = 100


FULL = Sizes()
QUICK = Sizes(n_steps=100, n_explore=8, n_naive=2, n_zoh=2, n_minjerk=8, n_random_set=8, n_batch=40, n_loop=4,
              n_develop_set=12, grid=36, max_synergies=4, n_grid_loop=4, n_fwd_loop=2, n_subsets=4)


# ------------------------------------------------------------------------- machine
def machine_info(mujoco_version: str | None) -> dict[str, Any]:
    return {
        "cpu": cpu_model(),
        "nproc": n_procs(),
        "loadavg_1_5_15": [round(x, 2) for x in loadavg()],
        "python": platform.python_version(),
        "pin": pin.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco_version or "not installed",
        "synergy_pin": synergy_pin.__version__,
        "platform": platform.platform(),
    }


# ----------------------------------------------------------------- naive reference
class SignalMidpoints:
    """``midpoint=`` for :func:`reference.naive_rk4`: the rule of :func:`synergy_pin.simulate`, per signal.

    ``naive_rk4`` calls ``midpoint(u, n)`` with ``u`` (N+1, nv) one signal, for
    n = 0, 1, ..., N-1 in order. At n = 0 this computes all N midpoints of the
    signal with :func:`synergy_pin.trajectory.midpoint_samples`; later calls
    look them up. (The reference's default ``cubic_midpoint`` gives the same
    values but evaluates Lagrange weights in Python at every step; timed, it
    would measure that evaluation rather than the integrator loop.)
    """

    rule = "package rule synergy_pin.trajectory.midpoint_samples, once per signal"

    def __init__(self) -> None:
        self.mids: NDArray[np.float64] | None = None

    def __call__(self, u: NDArray[np.float64], n: int) -> NDArray[np.float64]:
        if n == 0 or self.mids is None:
            self.mids = midpoint_samples(u)
        return self.mids[n]


def naive_final_q(robot: Robot, torques: NDArray[np.float64], *, hold: bool = False) -> NDArray[np.float64]:
    """Final postures (K, nv) [rad] of the naive reference from ``robot.q0`` at rest."""
    return naive_rk4(robot, torques, robot.q0, DURATION, midpoint=SignalMidpoints(), hold=hold)[:, -1]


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
    def build(
        cls, urdf: str, q0: NDArray[np.float64], torques: NDArray[np.float64], duration: float, nthread: int
    ) -> MujocoBench:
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


#: What the benchmark prints when MuJoCo is not installed (tests/test_benchmark_harness.py checks it).
MUJOCO_MISSING = "MuJoCo is not installed; pip install -e '.[bench]' to time it"


def import_mujoco() -> tuple[Any | None, str]:
    """MuJoCo and its rollout module, or None and the line that says why not (how to install it)."""
    try:
        import mujoco
        import mujoco.rollout  # noqa: F401
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] == "mujoco":
            return None, MUJOCO_MISSING
        return None, f"MuJoCo does not import ({exc}); reinstall it: pip install -e '.[bench]'"
    except Exception as exc:  # a broken install (missing libGL, ...)
        return None, f"MuJoCo does not import ({type(exc).__name__}: {exc}); reinstall it: pip install -e '.[bench]'"
    return mujoco, ""


# ------------------------------------------------------------------------- figures
@dataclass
class Figure:
    """One row of the summary table (``key`` names it in the JSON output)."""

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
    """The figures, agreement checks and raw timings [s] of one run (``quick``: targets not checked)."""

    quick: bool = False
    figures: list[Figure] = field(default_factory=list)
    checks: dict[str, Any] = field(default_factory=dict)
    raw_seconds: dict[str, float] = field(default_factory=dict)

    def add(self, fig: Figure) -> None:
        if self.quick and fig.ok is not None:
            fig.ok, fig.target = None, f"({fig.target}; not checked with --quick)"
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
def aba_call_seconds(robot: Robot, torques: NDArray[np.float64], timing: Timing) -> tuple[float, int]:
    """Seconds of one ``pin.abaInParallel`` call over the K signals' first samples, and its thread count.

    As ``simulate`` makes the call, on a model pool of its own; the faster of
    1 and ``robot.n_threads`` threads (``simulate`` switches between those two
    as the machine's load changes).
    """
    K = torques.shape[0]
    pool = pin.ModelPool(robot.model, robot.n_threads)
    q = np.ascontiguousarray(np.tile(robot.to_pinocchio(robot.q0), (K, 1)))  # (K, nq); q.T is the (nq, K) batch
    v = np.zeros((K, robot.nv))
    u = np.ascontiguousarray(torques[:, 0])
    a = np.empty((K, robot.nv))
    counts = sorted({1, robot.n_threads})

    def call(n: int) -> Callable[[], None]:
        return lambda: pin.abaInParallel(n, pool, q.T, v.T, u.T, a.T)

    items = {str(n): Timed(call(n), 0) for n in counts}
    best = timing.run("abaInParallel", items, cap=3.0)
    n = min(counts, key=lambda c: best[str(c)])
    return best[str(n)], n


def bench_exploration(robot: Robot, sz: Sizes, args: argparse.Namespace, timing: Timing, rep: Report) -> None:
    """Exploration: ``simulate`` with each RK4 engine, the naive loop and ``mujoco.rollout``, timed interleaved.

    The two engines (``synergy_pin.compiled``): ``"compiled"``, the whole RK4
    step as generated C, and ``"pinocchio"``, 4 ``abaInParallel`` calls per
    step. Both get ``robot.n_threads`` = ``--threads``, as MuJoCo does. Ratios
    are of minima over the repeats; the medians' ratios are printed beside them.
    """
    say(f"[1] exploration: simulate {sz.n_explore} signals x {sz.n_steps} steps, T = {DURATION:g} s")
    sig = signals.lowpass_random(robot, sz.n_explore, seed=0, n_steps=sz.n_steps)
    u = sig.torques
    K, n1, _ = u.shape
    N = n1 - 1
    steps = K * N
    n_sub = max(1, min(sz.n_naive, K))
    scale = K / n_sub

    keep: dict[str, Any] = {}
    pin_robot, fast_robot = robot.with_engine("pinocchio"), robot.with_engine("compiled")

    def run_ours() -> None:
        keep["ours"] = synergy_pin.simulate(pin_robot, u, duration=DURATION)

    def run_compiled() -> None:
        keep["compiled"] = synergy_pin.simulate(fast_robot, u, duration=DURATION)

    def run_naive() -> None:
        keep["naive"] = naive_final_q(robot, u[:n_sub])

    items: dict[str, Timed] = {"simulate": Timed(run_ours)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sp.SynergyPinWarning)  # the status below says why, in one line
        engine = compiled.engine_status(fast_robot)  # compiles (or loads) the library before any timing
    if engine["used"] == "compiled":
        items["compiled"] = Timed(run_compiled)
        how = (f"compiled in {engine['compile_seconds']:.1f} s" if engine["compile_seconds"] is not None
               else "loaded from the cache")
        say(f"    compiled engine: {engine['library']} ({how}; CFLAGS: "
            f"{os.environ.get('SYNERGY_PIN_CFLAGS') or 'default'})")
    else:
        say(f"    compiled engine SKIPPED: {engine['reason']}; it needs CasADi and a C compiler: "
            "pip install -e '.[fast]' and apt-get install gcc")
    mj_bench: MujocoBench | None = None
    mujoco, why = import_mujoco()
    if mujoco is not None:
        try:
            if robot.urdf_path is None:
                raise RuntimeError("the robot has no URDF file for MuJoCo to load")
            mj_bench = MujocoBench.build(robot.urdf_path, robot.q0, u, DURATION, args.threads)
            mj_bench.run_checked()
            items["mujoco"] = Timed(mj_bench.run)
        except Exception as exc:  # a MuJoCo that cannot load this URDF: report, do not crash
            why = (f"MuJoCo comparison skipped: MuJoCo {mujoco.__version__} cannot run this arm "
                   f"({type(exc).__name__}: {exc})")
            mj_bench = None
    if mj_bench is None:
        say(f"    {why}")

    # The engines and MuJoCo interleaved; the naive loop (10-50x slower) on its own, so that it does not
    # use up the time cap of the figures that carry the target.
    best = timing.run("exploration", items, cap=25.0)
    med = {k: timing.median("exploration", k) for k in items}
    best.update(timing.run("naive", {"naive": Timed(run_naive)}, cap=25.0))
    n_rep = len(timing.samples["exploration"]["simulate"])
    t_ours = best["simulate"]
    t_naive = best["naive"] * scale
    t_aba, aba_threads = aba_call_seconds(robot, u, timing)
    t_aba_all = (4 * N + 1) * t_aba  # 4 stages per step and the final sample's acceleration
    rep.raw_seconds.update(simulate=t_ours, naive_subset=best["naive"], naive_scaled=t_naive,
                           aba_in_parallel_call=t_aba)
    rep.raw_seconds.update({f"{k}_median": v for k, v in med.items()})

    # Agreement checks, on the outputs of the last timed calls.
    ours = keep["ours"]
    d_naive = float(np.max(np.abs(keep["naive"] - ours.q[:n_sub, -1])))
    rep.checks["naive_vs_simulate_max_abs_final_q_rad"] = d_naive
    rep.checks["naive_midpoint_rule"] = SignalMidpoints.rule

    rate = steps / t_ours
    say(f"    times: min / median of {n_rep} interleaved repeats (a shared machine only adds time, so the "
        "minimum is the code's own cost; the median shows the spread)")
    say(f"    simulate, engine=pinocchio {fmt_time(t_ours):>10} / {fmt_time(med['simulate']):>10}   "
        f"{fmt_rate(rate)} signal-steps   (abaInParallel, pin threads: {robot.n_threads})")
    if "compiled" in items:
        t_c = best["compiled"]
        rep.raw_seconds["simulate_compiled"] = t_c
        d_c = float(np.max(np.abs(keep["compiled"].q - ours.q)) / max(1.0, float(np.max(np.abs(ours.q)))))
        rep.checks["compiled_vs_pinocchio_max_rel_q"] = d_c
        say(f"    simulate, engine=compiled  {fmt_time(t_c):>10} / {fmt_time(med['compiled']):>10}   "
            f"{fmt_rate(steps / t_c)} signal-steps   ({robot.n_threads} thread(s)); "
            f"{t_ours / t_c:.1f}x the Pinocchio engine; max |Δq| / max |q| = {d_c:.1e}")
        rep.add(Figure("explore_compiled_throughput", f"exploration throughput, compiled engine ({K} x {N})",
                       steps / t_c, "signal-steps/s", fmt_rate(steps / t_c), note=f"{fmt_time(t_c)} per call"))
        rep.add(Figure("explore_compiled_vs_pinocchio", "exploration, compiled engine vs abaInParallel",
                       t_ours / t_c, "x", f"{t_ours / t_c:.1f}x",
                       note=f"medians: {med['simulate'] / med['compiled']:.1f}x; results agree to {d_c:.0e}"))
    else:
        for key, label in (("explore_compiled_throughput", f"exploration throughput, compiled engine ({K} x {N})"),
                           ("explore_compiled_vs_pinocchio", "exploration, compiled engine vs abaInParallel")):
            rep.add(Figure(key, label, None, "x", "skipped", note=str(engine["reason"])))
    say(f"    naive Python RK4           {fmt_time(t_naive):>10}   {fmt_rate(steps / t_naive)} signal-steps"
        f"   (tests/reference.py naive_rk4, timed on {n_sub} of {K} signals: {fmt_time(best['naive'])},"
        f" scaled x{scale:g})")
    say(f"      naive vs simulate: max |Δq(T)| = {d_naive:.2e} rad   (midpoint torque: {SignalMidpoints.rule})")
    if not d_naive < 1e-9:
        say("      WARNING: the naive loop does not reproduce simulate; the package's torque "
            "interpolation may have changed, so the naive timing may not be like-for-like")
    share = t_aba_all / t_ours
    say(f"    inside simulate (pinocchio): {4 * N + 1} abaInParallel calls x {fmt_time(t_aba)} = "
        f"{fmt_time(t_aba_all)} ({share:.0%}; {t_aba * aba_threads / K * 1e6:.2f} µs per evaluation per thread, "
        f"{aba_threads} thread(s)), the rest {fmt_time(max(t_ours - t_aba_all, 0.0))}"
        f" is the loop around them (matmuls, Python) and, on a busy machine, threads waiting for a core;")
    say(f"      with no such overhead simulate would be {t_naive / t_aba_all:.1f}x the naive loop")
    rep.checks["simulate_share_in_aba"] = share
    rep.add(Figure("explore_throughput", f"exploration throughput (simulate, abaInParallel, {K} x {N})", rate,
                   "signal-steps/s", fmt_rate(rate), note=f"{fmt_time(t_ours)} per call"))
    r_naive = t_naive / t_ours
    rep.add(Figure("explore_vs_naive", "exploration speed-up vs naive Python RK4 (abaInParallel)", r_naive, "x",
                   f"{r_naive:.1f}x", f">= {TARGET_VS_NAIVE:g}x", r_naive >= TARGET_VS_NAIVE,
                   f"naive timed on {n_sub}/{K} signals, scaled; zero-overhead ceiling {t_naive / t_aba_all:.1f}x"
                   + (f"; compiled engine: {t_naive / best['compiled']:.0f}x" if "compiled" in items else "")))

    if mj_bench is not None:
        t_mj = best["mujoco"]
        rep.raw_seconds["mujoco"] = t_mj
        q_mj = mj_bench.final_q()
        d_mj = float(np.max(np.abs(q_mj - ours.q[:, -1])))
        n_zoh = min(sz.n_zoh, K)
        d_zoh = float(np.max(np.abs(q_mj[:n_zoh] - naive_final_q(robot, u[:n_zoh], hold=True))))
        dM = float(np.max(np.abs(mj_bench.mass_matrix(robot.q0) - dynamics.mass_matrix(robot, robot.q0))))
        rep.checks.update(
            mujoco_vs_simulate_max_abs_final_q_rad=d_mj,
            mujoco_vs_python_rk4_zoh_max_abs_final_q_rad=d_zoh,
            mujoco_vs_pin_mass_matrix_max_abs=dM,
        )
        say(f"    mujoco.rollout             {fmt_time(t_mj):>10} / {fmt_time(med['mujoco']):>10}   "
            f"{fmt_rate(steps / t_mj)} signal-steps   (nthread={args.threads}, {len(mj_bench.datas)} MjData, RK4, "
            f"dt={DURATION / N:g} s)")
        say(f"      MuJoCo vs simulate: max |Δq(T)| = {d_mj:.2e} rad "
            "(expected: MuJoCo holds ctrl over each step, simulate interpolates between samples)")
        say(f"      MuJoCo vs naive_rk4(hold=True), the same zero-order hold ({n_zoh} signals): "
            f"max |Δq(T)| = {d_zoh:.2e} rad; mass matrix at q0: max |ΔM| = {dM:.1e}")
        say(f"      a zero-overhead abaInParallel loop would be {t_mj / t_aba_all:.1f}x mujoco.rollout")
        r_mj = t_mj / t_ours
        say(f"    vs mujoco.rollout (min / median): abaInParallel {r_mj:.2f}x / {med['mujoco'] / med['simulate']:.2f}x"
            + (f", compiled {t_mj / best['compiled']:.2f}x / {med['mujoco'] / med['compiled']:.2f}x "
               f"(target >= {TARGET_VS_MUJOCO:g}x)" if "compiled" in items else ""))
        rep.add(Figure("explore_vs_mujoco", "exploration speed-up vs mujoco.rollout (abaInParallel)", r_mj, "x",
                       f"{r_mj:.2f}x", note=f"medians {med['mujoco'] / med['simulate']:.2f}x; "
                       f"zero-overhead ceiling {t_mj / t_aba_all:.1f}x"))
        if "compiled" in items:
            r_c = t_mj / best["compiled"]
            rep.add(Figure("explore_compiled_vs_mujoco", "exploration speed-up vs mujoco.rollout (compiled)", r_c,
                           "x", f"{r_c:.1f}x", f">= {TARGET_VS_MUJOCO:g}x", r_c >= TARGET_VS_MUJOCO,
                           f"medians {med['mujoco'] / med['compiled']:.1f}x"))
        else:
            rep.add(Figure("explore_compiled_vs_mujoco", "exploration speed-up vs mujoco.rollout (compiled)", None,
                           "x", "skipped", f">= {TARGET_VS_MUJOCO:g}x", None, str(engine["reason"])))
        mj_bench.close()
    else:
        rep.add(Figure("explore_vs_mujoco", "exploration speed-up vs mujoco.rollout (abaInParallel)", None, "x",
                       "skipped", "", None, why))
        rep.add(Figure("explore_compiled_vs_mujoco", "exploration speed-up vs mujoco.rollout (compiled)", None, "x",
                       "skipped", f">= {TARGET_VS_MUJOCO:g}x", None, why))


def bench_minimum_jerk(robot: Robot, sz: Sizes, timing: Timing, rep: Report) -> signals.Signals:
    say(f"[2] building {sz.n_minjerk} minimum-jerk signals")
    out: dict[str, signals.Signals] = {}

    def build() -> None:
        out["sig"] = signals.minimum_jerk(robot, sz.n_minjerk, seed=0, n_steps=sz.n_steps)

    t = timing.run("minimum_jerk", {"minimum_jerk": Timed(build)}, cap=6.0)["minimum_jerk"]
    rep.raw_seconds["minimum_jerk"] = t
    say(f"    signals.minimum_jerk(robot, {sz.n_minjerk}, seed=0)   {fmt_time(t)}")
    rep.add(Figure("minimum_jerk", f"build {sz.n_minjerk} minimum-jerk signals", t, "s", fmt_time(t),
                   f"< {TARGET_MINJERK_S:g} s", t < TARGET_MINJERK_S))
    return out["sig"]


def factorise(s: SynergySet, rows: Any) -> Callable[[], Any]:
    """A fresh solver for set ``s``, with both of its factorisations built (the one-off cost of a set)."""

    def build() -> tuple[Any, Any]:
        solver = ReachSolver(s.robot, s.phi, s.theta, s.q0, s.duration)
        return solver.interpolator(rows), solver.projector

    return build


def bench_reach(robot: Robot, sz: Sizes, mj_sig: signals.Signals, timing: Timing, rep: Report) -> SynergySet:
    say("[3] one reach (q0 -> IK of a hand target 0.15 m away)")
    syn = SynergySet.explore(robot, mj_sig)
    rnd = SynergySet.explore(robot, signals.lowpass_random(robot, sz.n_random_set, seed=0, n_steps=sz.n_steps))
    target = tasks.circle_targets(robot)[0]
    q_t = kinematics.inverse_kinematics(robot, target)
    solver, solver_r = syn.solver, rnd.solver
    batch = solver.joint_batch(q_t[None])  # prepared once: the kernel is the four steps, not the input checks

    # Factorisations: one-off per set (the first solve builds them).
    fac = timing.run("factorisation", {"mj": Timed(factorise(syn, batch.rows)),
                                       "rnd": Timed(factorise(rnd, batch.rows))}, cap=2.0)
    res = solver.run(batch, NO_VERIFY)  # builds syn's factorisations
    solver_r.run(batch, NO_VERIFY)
    interp, u_ideal = res.interpolation, res.projection.torques_ideal
    items = {
        "kernel": Timed(lambda: solver.run(batch, NO_VERIFY), 0),
        "kernel_rnd": Timed(lambda: solver_r.run(batch, NO_VERIFY), 0),
        "interpolate": Timed(lambda: solver.interpolate(batch), 0),
        "ideal_torques": Timed(lambda: ideal_torques(robot, interp), 0),
        "project": Timed(lambda: project(solver.projector, u_ideal), 0),
        "solve": Timed(lambda: syn.solve(q_target=q_t, verify=False), 0),
        "solve_verify": Timed(lambda: syn.solve(q_target=q_t, verify=True), 0),
    }
    best = timing.run("reach", items, cap=8.0)
    rep.raw_seconds.update({f"reach_{k}": v for k, v in best.items()})
    rep.raw_seconds.update(factorise_minjerk=fac["mj"], factorise_random=fac["rnd"])
    sol = syn.solve(q_target=q_t, verify=True)
    sol_r = rnd.solve(q_target=q_t, verify=False)
    d_kernel = abs(float(res.projection.err_projection[0]) - sol.err_projection)
    rep.checks.update(
        reach_q_target=q_t.tolist(),
        reach_err_projection_minjerk=sol.err_projection,
        reach_err_forward_minjerk=sol.err_forward,
        reach_err_projection_random=sol_r.err_projection,
        reach_kernel_vs_solve_abs_err_projection=d_kernel,
    )
    nyn = syn.n_synergies
    say(f"    q_target = {np.array2string(q_t, precision=4)} rad;  err_P = {sol.err_projection:.2e} N·m·s^½ "
        f"(random set: {sol_r.err_projection:.2e}), err_forward = {sol.err_forward:.2e}")
    say(f"    kernel solver.run(verify=False), {nyn} minimum-jerk synergies  {fmt_time(best['kernel']):>10}"
        f"   ({items['kernel'].number} calls per block)")
    steps_sum = best["interpolate"] + best["ideal_torques"] + best["project"]
    say(f"      steps timed alone (warm caches): interpolate (a, Θa, derivatives) {fmt_time(best['interpolate'])}"
        f" + ideal_torques (RNEA on {sz.n_steps + 1} samples) {fmt_time(best['ideal_torques'])}"
        f" + project (b, err_P) {fmt_time(best['project'])} = {fmt_time(steps_sum)};")
    say(f"      the other {fmt_time(max(best['kernel'] - steps_sum, 0.0))} of the kernel: chaining them (fresh arrays,"
        " colder caches), the joint-limit check and the result object")
    mb = 3 * syn.theta.q.nbytes / 1e6
    say(f"      Θ, Θ̇, Θ̈ of the set: {mb:.2g} MB streamed by interpolate")
    say(f"    kernel solver.run(verify=False), {rnd.n_synergies} random synergies"
        f"{'':8}{fmt_time(best['kernel_rnd']):>10}")
    say(f"    solve(verify=False)                          {fmt_time(best['solve']):>10}")
    say(f"    solve(verify=True), with forward simulation  {fmt_time(best['solve_verify']):>10}")
    say(f"    one-off factorisation per set: minimum-jerk {fmt_time(fac['mj'])}, random {fmt_time(fac['rnd'])}")
    rep.add(Figure("reach_kernel_minjerk", f"reach kernel ({nyn} min-jerk synergies)", best["kernel"], "s",
                   fmt_time(best["kernel"]), f"< {TARGET_REACH_S * 1e3:g} ms", best["kernel"] < TARGET_REACH_S,
                   f"interpolate {fmt_time(best['interpolate'])}, RNEA {fmt_time(best['ideal_torques'])}, "
                   f"project {fmt_time(best['project'])}"))
    rep.add(Figure("reach_kernel_random", f"reach kernel ({rnd.n_synergies} random synergies)", best["kernel_rnd"], "s",
                   fmt_time(best["kernel_rnd"])))
    rep.add(Figure("reach_solve", "reach, solve(verify=False)", best["solve"], "s", fmt_time(best["solve"])))
    rep.add(Figure("reach_solve_verify", "reach, solve(verify=True)", best["solve_verify"], "s",
                   fmt_time(best["solve_verify"])))
    return syn


def bench_batch(robot: Robot, sz: Sizes, syn: SynergySet, timing: Timing, rep: Report) -> None:
    say(f"[4] batch: evaluate({sz.n_batch} targets) vs a Python loop of solve() over {sz.n_loop}")
    Q = kinematics.sample_workspace(robot, sz.n_batch, seed=0)
    sub = Q[: sz.n_loop]
    items = {
        "evaluate": Timed(lambda: syn.evaluate(Q)),
        "loop": Timed(lambda: [syn.solve(q_target=q, verify=False) for q in sub]),
    }
    best = timing.run("batch", items, cap=6.0)
    per_batch = best["evaluate"] / sz.n_batch
    per_loop = best["loop"] / sz.n_loop
    rep.raw_seconds.update(evaluate=best["evaluate"], solve_loop=best["loop"])
    ev = syn.evaluate(Q)
    loop_err = np.array([syn.solve(q_target=q, verify=False).err_projection for q in sub])
    d = float(np.max(np.abs(ev.err_projection[: sz.n_loop] - loop_err)))
    rep.checks["evaluate_vs_solve_max_abs_err_projection"] = d
    ratio = per_loop / per_batch
    say(f"    evaluate: {fmt_time(best['evaluate'])} for {sz.n_batch} = {fmt_time(per_batch)} per target")
    say(f"    loop:     {fmt_time(best['loop'])} for {sz.n_loop} = {fmt_time(per_loop)} per target"
        f"  (scaled to {sz.n_batch}: {fmt_time(per_loop * sz.n_batch)})")
    say(f"    batch speed-up {ratio:.1f}x;  evaluate vs solve: max |Δerr_P| = {d:.1e}")
    rep.add(Figure("evaluate_per_target", f"evaluate(), per target (M={sz.n_batch})", per_batch, "s",
                   fmt_time(per_batch)))
    rep.add(Figure("batch_vs_loop", "batch speed-up, evaluate() vs solve() loop", ratio, "x", f"{ratio:.1f}x",
                   note=f"loop timed on {sz.n_loop} targets, scaled"))


def bench_synthesis(robot: Robot, sz: Sizes, timing: Timing, rep: Report) -> None:
    """The many small solves of synthesis: development grids, forward-error maps, the subset study."""
    from synergy_pin.paper.comparison import evaluate_subsets, random_subsets
    from synergy_pin.synthesis import develop, workspace_grid

    say(f"[5] synthesis: development on a {sz.grid}-target grid, forward-error map, "
        f"{sz.n_subsets} random subsets x 13 targets")
    full = SynergySet.explore(robot, signals.lowpass_random(robot, sz.n_develop_set, seed=0, n_steps=sz.n_steps))
    grid = workspace_grid(robot, sz.grid)
    dev_box: dict[str, Any] = {}

    def run_develop() -> None:
        dev_box["dev"] = develop(full, target_error=1e-3, max_synergies=sz.max_synergies, grid=grid, seed=0)

    best = timing.run("develop", {"develop": Timed(run_develop)}, cap=10.0)
    dev = dev_box["dev"]
    red = dev.synergies
    n_evals = len(dev.steps)
    say(f"    develop(): {fmt_time(best['develop'])} for {n_evals} grid evaluations "
        f"-> {red.n_synergies} synergies, mean err_P {dev.steps[-1].mean_error:.2e}")
    rep.add(Figure("develop", f"develop() on the planar arm ({sz.n_develop_set} random signals)", best["develop"], "s",
                   fmt_time(best["develop"]), note=f"{n_evals} evaluations of {grid.size} targets"))

    sub_q = grid.q[:: max(1, grid.size // sz.n_grid_loop)][: sz.n_grid_loop]
    fwd_q = sub_q[: sz.n_fwd_loop]
    items = {
        "grid": Timed(lambda: red.evaluate(grid.q)),
        "grid_loop": Timed(lambda: [red.solve(q_target=q, verify=False) for q in sub_q]),
        "fwd_map": Timed(lambda: red.evaluate(grid.q, verify=True)),
        "fwd_loop": Timed(lambda: [red.solve(q_target=q, verify=True) for q in fwd_q]),
    }
    t = timing.run("grid", items, cap=15.0)
    per_grid, per_loop = t["grid"] / grid.size, t["grid_loop"] / len(sub_q)
    per_fwd, per_fwd_loop = t["fwd_map"] / grid.size, t["fwd_loop"] / len(fwd_q)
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
    idx = random_subsets(full.n_synergies, red.n_synergies, sz.n_subsets, seed=0)
    items = {
        "batched": Timed(lambda: evaluate_subsets(full, idx, qt)),
        "loop": Timed(lambda: [full.subset(i).evaluate(qt) for i in idx]),
    }
    t = timing.run("subsets", items, cap=10.0)
    a = evaluate_subsets(full, idx, qt)
    b = np.stack([full.subset(i).evaluate(qt).err_projection for i in idx])
    rep.checks["subsets_batched_vs_loop_max_rel"] = float(np.max(np.abs(a - b) / b))
    say(f"    subset study: batched {fmt_time(t['batched'])}, per-subset loop {fmt_time(t['loop'])} "
        f"-> {t['loop'] / t['batched']:.1f}x (max rel. difference {rep.checks['subsets_batched_vs_loop_max_rel']:.1e})")
    rep.add(Figure("subset_study", f"subset study, {sz.n_subsets} subsets x {len(qt)} targets", t["batched"], "s",
                   fmt_time(t["batched"]), note=f"{t['loop'] / t['batched']:.1f}x the per-subset loop"))


def bench_refinement(robot: Robot, sz: Sizes, timing: Timing, rep: Report, *, arm: str = "ur5") -> None:
    """What forward refinement costs, in verified solves, and its two sensitivity methods.

    On the bundled planar arm (the developed random set) and on ``arm`` (a
    minimum-jerk set developed in hand space), reaches to hand targets 8-20 cm
    away are solved with ``solve(verify=True)`` and with ``solve(refine=True)``;
    the ratio of their times is the cost of refinement in verified solves. The
    sensitivities of one reach are timed both ways: one batched simulation of
    the K perturbed mixes (finite differences, what refinement uses) against
    the variational equations along the trajectory (``computeABADerivatives``
    at every RK4 stage, and on refinement's coarse knots).
    """
    from synergy_pin.solver.kernels import combine
    from synergy_pin.solver.refine import variational_sensitivities
    from synergy_pin.solver.sensitivities import coarse_sensitivities, knot_grid
    from synergy_pin.synthesis import develop
    from synergy_pin.tasks import reach_targets

    n_reach = 5 if sz.n_steps < 1000 else 10
    say(f"[6] forward refinement: {n_reach} hand targets 8-20 cm away, planar arm and {arm}")
    cases = []
    full = SynergySet.explore(robot, signals.lowpass_random(robot, sz.n_develop_set, seed=0, n_steps=sz.n_steps))
    cases.append((robot.source, develop(full, target_error=1e-3, max_synergies=sz.max_synergies,
                                        grid_size=sz.grid, seed=0).synergies))
    other = Robot.load(arm, n_threads=robot.n_threads)
    say(f"    (exploring and developing a hand-space set on {arm}: about a minute)")
    full_o = SynergySet.explore(other, signals.minimum_jerk(other, max(20, sz.n_minjerk // 2), seed=0, n_steps=sz.n_steps))
    cases.append((arm, develop(full_o, target_error=1e-3, max_synergies=3 * other.nv, grid_size=max(sz.grid // 3, 36),
                               seed=0).synergies))
    for name, syn in cases:
        targets, _ = reach_targets(syn.robot, n_reach, seed=1000)
        items = {
            "verified": Timed(lambda: [syn.solve(ee_target=p, verify=True) for p in targets]),
            "refined": Timed(lambda: [syn.solve(ee_target=p, refine=True) for p in targets]),
        }
        t = timing.run(f"refine_{name}", items, cap=20.0)
        sols = [syn.solve(ee_target=p, refine=True) for p in targets]
        ratio = t["refined"] / t["verified"]
        iters = [s.iterations for s in sols]
        worst = max(s.hand_error for s in sols)
        say(f"    {name} ({syn.n_synergies} synergies): verified solve {fmt_time(t['verified'] / n_reach)}, refined "
            f"{fmt_time(t['refined'] / n_reach)} per reach = {ratio:.1f} verified solves; steps {np.mean(iters):.1f} "
            f"(max {max(iters)}); worst landing {worst:.1e} m (open loop "
            f"{max(s.err_forward_ee_open_loop or 0.0 for s in sols):.1e})")
        rep.add(Figure(f"refine_cost_{name}", f"refined reach on {name}, in verified solves", ratio, "x",
                       f"{ratio:.1f}x", "<= 15x", ratio <= 15.0, f"{np.mean(iters):.1f} steps on average"))
        # sensitivities of one reach: finite differences (one batched simulation) vs variational equations
        sol = sols[0]
        K = syn.n_synergies
        beta = sol.beta

        def fd() -> None:
            pert = beta[None] + 1e-6 * np.eye(K)
            sp.simulate(syn.robot, combine(pert, syn.phi), syn.q0, syn.duration)

        def variational() -> None:
            variational_sensitivities(syn.robot, syn.phi, beta, syn.q0, syn.duration)

        u_sol = combine(beta[None], syn.phi)
        path = sp.simulate(syn.robot, u_sol, syn.q0, syn.duration)
        knots = knot_grid(syn.theta.n_steps)

        def coarse() -> None:  # what refinement uses: the variational equations on knots (solver/sensitivities.py)
            coarse_sensitivities(syn.robot, syn.phi, path.q, path.v, u_sol, syn.duration, knots)

        t = timing.run(f"sens_{name}", {"fd": Timed(fd), "var": Timed(variational), "coarse": Timed(coarse)},
                       cap=10.0)
        dq_v, _ = variational_sensitivities(syn.robot, syn.phi, beta, syn.q0, syn.duration)
        dq_c = coarse_sensitivities(syn.robot, syn.phi, path.q, path.v, u_sol, syn.duration, knots)[0][0, -1]
        eps = 1e-6
        pert = beta[None] + eps * np.eye(K)
        base = sp.simulate(syn.robot, combine(beta[None], syn.phi), syn.q0, syn.duration).q[0, -1]
        dq_fd = (sp.simulate(syn.robot, combine(pert, syn.phi), syn.q0, syn.duration).q[:, -1] - base).T / eps
        agree = float(np.max(np.abs(dq_fd - dq_v)) / max(np.max(np.abs(dq_v)), 1e-300))
        agree_c = float(np.max(np.abs(dq_fd - dq_c)) / max(np.max(np.abs(dq_fd)), 1e-300))
        say(f"      sensitivities of one reach: finite differences {fmt_time(t['fd'])}, variational equations "
            f"{fmt_time(t['var'])} ({t['var'] / t['fd']:.1f}x; they agree to {agree:.1e}, relative), the same on "
            f"{len(knots)} knots (what refinement uses) {fmt_time(t['coarse'])} ({t['coarse'] / t['fd']:.2f}x; "
            f"{agree_c:.1e})")
        rep.add(Figure(f"sensitivities_{name}", f"sensitivities on {name}: variational on knots / finite differences",
                       t["coarse"] / t["fd"], "x", f"{t['coarse'] / t['fd']:.2f}x",
                       note=f"at every RK4 stage: {t['var'] / t['fd']:.1f}x; knots agree to {agree_c:.0e}"))
        if name == arm:
            # The joint-target reach of scripts/crocoddyl_reference.py (Crocoddyl's FDDP in its own environment),
            # with a set developed on joint targets (posture proto-tasks): a joint reach is a posture task.
            say(f"      (developing a set on joint targets on {name} for the joint reach)")
            joint_set = develop(full_o, target_error=1e-3, max_synergies=3 * other.nv, grid_size=max(sz.grid // 3, 36),
                                seed=0, mode="posture").synergies
            qt = joint_set.q0 + CROCODDYL_DQ
            t = timing.run("refine_joint", {"refined": Timed(lambda: joint_set.solve(q_target=qt, refine=True))},
                           cap=10.0)
            sol = joint_set.solve(q_target=qt, refine=True)
            say(f"      joint reach q0 + {CROCODDYL_DQ.tolist()} (scripts/crocoddyl_reference.py): refined in "
                f"{fmt_time(t['refined'])}, {sol.iterations} steps, final joint error {sol.err_forward:.1e} "
                f"({joint_set.n_synergies} synergies developed on joint targets)")
            rep.add(Figure(f"refine_joint_{name}", f"refined joint reach on {name} (vs Crocoddyl FDDP)", t["refined"],
                           "s", fmt_time(t["refined"]), note="FDDP: run scripts/crocoddyl_reference.py"))


# ------------------------------------------------------------------ synthesis payback
#: The target: the ur5 set should pay for itself within this many reaches (panda: the same order, PAYBACK_ORDER x).
TARGET_PAYBACK = 10.0
PAYBACK_ORDER = 3.0
#: Where a Crocoddyl side-by-side section of this run leaves its median landed hand-reach time on an arm [s].
CROC_REACH_KEY = "crocoddyl_hand_reach_median_{arm}"
#: How to time Crocoddyl when this run cannot (it needs its own environment, see scripts/crocoddyl_reference.py).
CROC_HOWTO = (
    "Crocoddyl was not timed in this run. It runs in an environment of its own (Crocoddyl 3.2.1's wheels "
    "segfault with pin 4.1.0, they work with pin 4.0.0): python3 -m venv /tmp/croc && /tmp/croc/bin/pip install "
    "crocoddyl==3.2.1 pin==4.0.0 example-robot-data, then /tmp/croc/bin/python scripts/crocoddyl_reference.py "
    "(its docstring says what it solves); give its median landed hand-reach time with --crocoddyl-seconds ARM=S"
)


def timed_synthesis(robot: Robot, explore: Any, develop_with: Any, repeats: int, **kwargs: Any) -> tuple[float, Any]:
    """``synthesize_with(robot, "best", ...)``: the least wall time [s] of ``repeats`` runs, and the last result."""
    from synergy_pin.synthesis import synthesize_with

    seconds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = synthesize_with(robot, "best", explore, develop_with, seed=0, **kwargs)
        seconds.append(time.perf_counter() - t0)
    return min(seconds), res


def refined_reaches(syn: SynergySet, n: int, timing: Timing, label: str) -> tuple[list[float], list[bool]]:
    """Each of ``n`` hand targets 8-20 cm away (``reach_targets``, seed 1000) refined: its time [s] (this run's
    harness, min of repeats) and whether it lands (within ``LAND_M`` at most ``SPEED_M_S``)."""
    from synergy_pin.synthesis import LAND_M, SPEED_M_S
    from synergy_pin.tasks import reach_targets

    targets, _ = reach_targets(syn.robot, n, seed=1000)
    items = {f"reach{i}": Timed(lambda p=p: syn.solve(ee_target=p, refine=True)) for i, p in enumerate(targets)}
    t = timing.run(label, items, cap=30.0)
    sols = [syn.solve(ee_target=p, refine=True) for p in targets]
    landed = [s.hand_error is not None and s.hand_speed is not None and s.hand_error <= LAND_M
              and s.hand_speed <= SPEED_M_S for s in sols]
    return [t[f"reach{i}"] for i in range(len(targets))], landed


def bench_payback(sz: Sizes, args: argparse.Namespace, timing: Timing, rep: Report,
                  arms: Sequence[str] = ("ur5", "panda")) -> None:
    """After how many reaches the synthesis of a set pays for itself against Crocoddyl.

    On each arm: the wall time of ``synthesize_with(robot, "best")`` (90 minimum-jerk
    signals on the 100 steps of Crocoddyl's 100 knots, a 300-target development to
    1e-3 with at most 40 synergies, no held-out report, as section [7]; the minimum
    of two runs), the median over hand targets 8-20 cm away of our refined reach that
    lands (``solve(ee_target, refine=True)``, within ``LAND_M`` at most
    ``SPEED_M_S``), and Crocoddyl FDDP's median landed reach to the same targets
    on 100 knots: from this run's Crocoddyl section on ur5
    (``rep.raw_seconds[CROC_REACH_KEY]``), timed here on another arm (a full run,
    where section [7] has Crocoddyl's environment), else from ``--crocoddyl-seconds``.
    The set pays for itself after ``N = synthesis_time / (croc_reach_time −
    our_reach_time)`` reaches (never, when our reach is not the cheaper).
    """
    from synergy_pin.synthesis import DevelopmentSettings, Exploration

    from bench_crocoddyl import KNOTS, crocoddyl_hand_median

    quick = sz.n_steps < 1000
    n_reach = 3 if quick else 10
    say(f"[8] synthesis payback: synthesis time / (Crocoddyl's landed hand reach - ours), on {', '.join(arms)}; "
        f"sets on {KNOTS} steps, as Crocoddyl's {KNOTS} knots")
    # The sets of section [7]'s like-for-like comparison: minimum-jerk signals on Crocoddyl's grid.
    explore = Exploration("minimum-jerk", 20 if quick else 90, DURATION, KNOTS)
    develop_with = DevelopmentSettings(1e-3, 40, grid_size=36 if quick else 300)
    for arm in arms:
        robot = Robot.load(arm, n_threads=args.threads)
        key = CROC_REACH_KEY.format(arm=arm)
        if arm != "ur5" and not quick and key not in rep.raw_seconds and arm not in args.crocoddyl_seconds:
            # Section [7] times Crocoddyl on ur5; another arm's hand reaches are timed here, on the same targets.
            croc_s, how = crocoddyl_hand_median(args, arm, n_reach, 2)
            say(f"    {arm}: Crocoddyl: {how}" + ("" if croc_s is None else f", median {fmt_time(croc_s)}"))
            if croc_s is not None:
                rep.raw_seconds[key] = croc_s
        synth, res = timed_synthesis(robot, explore, develop_with, 1 if quick else 2, held_out=0)
        syn = res.synergies
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in res.seconds.items() if k != "total")
        say(f"    {arm}: synthesis {fmt_time(synth)} ({stages}; {syn.n_synergies} synergies)")
        rep.add(Figure(f"synthesis_{arm}", f"synthesis of the {arm} set (best method)", synth, "s", fmt_time(synth),
                       note=f"{syn.n_synergies} synergies, {explore.n_signals} minimum-jerk signals on {KNOTS} steps"))
        times, lands = refined_reaches(syn, n_reach, timing, f"payback_{arm}")
        landed = [t for t, ok in zip(times, lands) if ok]
        ours = float(np.median(landed or times))
        say(f"    {arm}: our refined hand reach {fmt_time(ours)} (median; {len(landed)} of {len(times)} landed)")
        rep.raw_seconds[f"synthesis_{arm}"] = synth
        rep.raw_seconds[f"refined_hand_reach_median_{arm}"] = ours
        croc = rep.raw_seconds.get(CROC_REACH_KEY.format(arm=arm), args.crocoddyl_seconds.get(arm))
        like = {k: rep.raw_seconds.get(k) for k in
                ("crocoddyl_100_knots_median", "refined_reach_ur5_100_steps_median", "synthesis_ur5_100_steps")}
        if arm == "ur5" and all(v is not None for v in like.values()):
            # Section [7] timed both sides on the same 100-step grid: use its like-for-like numbers.
            croc, ours, synth = (float(like[k]) for k in like)  # type: ignore[arg-type]
            say(f"    {arm}: from section [7], the same 100-step grid on both sides: synthesis {fmt_time(synth)}, "
                f"our refined reach {fmt_time(ours)}, Crocoddyl {fmt_time(croc)}")
            rep.raw_seconds[CROC_REACH_KEY.format(arm=arm)] = croc
        target = TARGET_PAYBACK * (1.0 if arm == arms[0] else PAYBACK_ORDER)
        label = f"{arm} set pays for itself after N reaches"
        if croc is None:
            say(f"    {arm}: {CROC_HOWTO}")
            rep.add(Figure(f"payback_{arm}", label, None, "reaches", "-", f"<= {target:g}",
                           note="Crocoddyl not timed in this run"))
            continue
        given = CROC_REACH_KEY.format(arm=arm) not in rep.raw_seconds
        source = " (given with --crocoddyl-seconds)" if given else ""
        if croc <= ours:
            say(f"    {arm}: Crocoddyl's reach {fmt_time(croc)}{source} is not slower than ours: never pays for itself")
            rep.add(Figure(f"payback_{arm}", label, math.inf, "reaches", "never", f"<= {target:g}", False,
                           f"Crocoddyl {fmt_time(croc)}{source}, ours {fmt_time(ours)}"))
            continue
        n = synth / (croc - ours)
        say(f"    {arm}: N = {fmt_time(synth)} / ({fmt_time(croc)}{source} - {fmt_time(ours)}) = {n:.1f} reaches "
            f"(target <= {target:g})")
        rep.add(Figure(f"payback_{arm}", label, n, "reaches", f"{n:.1f}", f"<= {target:g}", n <= target,
                       f"synthesis {fmt_time(synth)} / (Crocoddyl {fmt_time(croc)}{source} - ours {fmt_time(ours)})"))
        if arm == "ur5":
            bench_small_payback(robot, croc, target, quick, timing, rep)


#: The smaller ur5 synthesis of the payback study (docs/performance.md): K minimum-jerk signals on the 100-step
#: grid, a G-target development grid, at most M synergies. The smallest tried whose 25 refined reaches all land.
SMALL_SYNTHESIS = (20, 16, 10)


def bench_small_payback(robot: Robot, croc: float, target: float, quick: bool, timing: Timing, rep: Report) -> None:
    """The payback of the smaller ur5 synthesis (:data:`SMALL_SYNTHESIS`, 100 steps, as Crocoddyl's 100 knots):
    its wall time (min of two), the median over 25 hand targets of its refined reach, how many land."""
    from synergy_pin.synthesis import DevelopmentSettings, Exploration

    k, g, m = SMALL_SYNTHESIS
    explore = Exploration("minimum-jerk", k, DURATION, 100)
    develop_with = DevelopmentSettings(1e-3, m, grid_size=g)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sp.SynergyPinWarning)
        synth, res = timed_synthesis(robot, explore, develop_with, 1 if quick else 2, held_out=0)
    syn = res.synergies
    times, lands = refined_reaches(syn, 3 if quick else 25, timing, "payback_ur5_small")
    landed = sum(lands)
    ours = float(np.median(times))
    label = f"smaller ur5 synthesis ({k} signals, grid {g}, <= {m} synergies) pays for itself after N reaches"
    note = (f"synthesis {fmt_time(synth)} ({syn.n_synergies} synergies) / (Crocoddyl {fmt_time(croc)} - ours "
            f"{fmt_time(ours)}); {landed} of {len(times)} refined reaches land")
    n = synth / (croc - ours) if croc > ours else math.inf
    say(f"    ur5, smaller synthesis ({k} minimum-jerk signals, grid {g}, at most {m} synergies): {note}: "
        f"N = {n:.1f} reaches (target <= {target:g})")
    rep.raw_seconds["synthesis_ur5_small"] = synth
    rep.add(Figure("payback_ur5_small", label, n, "reaches", f"{n:.1f}", f"<= {target:g}",
                   n <= target and landed == len(times), note))


def crocoddyl_seconds(items: Sequence[str]) -> dict[str, float]:
    """``--crocoddyl-seconds`` values ``ARM=S`` as {arm: seconds}."""
    out: dict[str, float] = {}
    for item in items:
        arm, sep, value = item.partition("=")
        try:
            out[arm] = float(value)
        except ValueError:
            sep = ""
        if not sep or not arm or not out.get(arm, 0) > 0:
            raise SystemExit(f"benchmark.py: error: --crocoddyl-seconds takes ARM=SECONDS (e.g. ur5=1.6), got {item!r}")
    return out


# ---------------------------------------------------------------------------- main
def summary(rep: Report) -> str:
    """The figures as a plain-text table (label, value, target, status, note)."""
    rows = [("figure", "value", "target", "status", "note")]
    rows += [(f.label, f.shown, f.target or "-", f.status, f.note) for f in rep.figures]
    w = [max(len(r[i]) for r in rows) for i in range(5)]
    line = "  ".join("-" * x for x in w)
    out = [line]
    for i, r in enumerate(rows):
        out.append(f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}".rstrip())
        if i == 0:
            out.append(line)
    out.append(line)
    return "\n".join(out)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n", 1)[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=None,
                   help="timed repeats per measurement (default 5, 1 with --quick)")
    p.add_argument("--quick", action="store_true",
                   help="smoke test: small sizes, short blocks, 1 repeat (figures not comparable with a full run)")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON to PATH")
    p.add_argument("--threads", type=int, default=2,
                   help="threads for Pinocchio's batched algorithms and for mujoco.rollout (default 2)")
    p.add_argument("--naive-signals", type=int, default=None,
                   help=f"signals the naive loop is timed on (default {FULL.n_naive}, {QUICK.n_naive} with --quick)")
    p.add_argument("--no-crocoddyl", action="store_true",
                   help="section [7] without Crocoddyl (its environment is built on first use otherwise)")
    p.add_argument("--crocoddyl-env", metavar="DIR",
                   help="Crocoddyl's virtual environment (default: under ~/.cache/synergy-pin; built when missing)")
    p.add_argument("--crocoddyl-seconds", action="append", default=[], metavar="ARM=S",
                   help="Crocoddyl FDDP's median landed hand-reach time on ARM [s], measured elsewhere (e.g. with "
                   "scripts/crocoddyl_reference.py in its own environment), for the synthesis payback when this "
                   "run does not time Crocoddyl itself")
    args = p.parse_args(argv)
    args.crocoddyl_seconds = crocoddyl_seconds(args.crocoddyl_seconds)
    if args.repeats is None:
        args.repeats = 1 if args.quick else 5
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    if args.threads < 1:
        p.error("--threads must be >= 1")
    if args.naive_signals is not None and args.naive_signals < 1:
        p.error("--naive-signals must be >= 1")
    sizes = QUICK if args.quick else FULL
    if args.naive_signals is not None:
        sizes = dataclasses.replace(sizes, n_naive=args.naive_signals)
    args.sizes = sizes
    args.budget = 0.005 if args.quick else 0.1  # seconds per timed block of short calls
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    sz: Sizes = args.sizes
    t_start = time.perf_counter()
    meter = CpuMeter()
    mujoco, _ = import_mujoco()
    info = machine_info(getattr(mujoco, "__version__", None) if mujoco is not None else None)
    say(f"synergy-pin benchmark  |  CPU: {info['cpu']}  |  nproc: {info['nproc']}  |  "
        f"load avg: {', '.join(f'{x:g}' for x in info['loadavg_1_5_15'])}")
    say(f"python {info['python']}  pin {info['pin']}  numpy {info['numpy']}  mujoco {info['mujoco']}  "
        f"synergy-pin {info['synergy_pin']}")
    say(f"RK4 engine of sections [2]-[6]: {compiled.engine_status(Robot.load(ROBOT_NAME))['used']} "
        f"(section [1] times both; {compiled.ENV_VAR}={os.environ.get(compiled.ENV_VAR, '') or 'unset: auto'})")
    say(f"robot: {ROBOT_NAME}; timing: min of {args.repeats} interleaved repeats"
        f"{' (--quick: reduced sizes, figures not comparable with a full run)' if args.quick else ''}; "
        f"threads: {args.threads}")
    say()
    robot = Robot.load(ROBOT_NAME, n_threads=args.threads)
    rep = Report(quick=args.quick)
    timing = Timing(args.repeats, args.budget, cap_scale=0.5 if args.quick else 1.0,
                    park=0.0 if args.quick else 0.2, log=say)
    bench_exploration(robot, sz, args, timing, rep)
    mj_sig = bench_minimum_jerk(robot, sz, timing, rep)
    syn = bench_reach(robot, sz, mj_sig, timing, rep)
    bench_batch(robot, sz, syn, timing, rep)
    bench_synthesis(robot, sz, timing, rep)
    bench_refinement(robot, sz, timing, rep)
    bench_crocoddyl(args, timing, rep, Figure)
    bench_payback(sz, args, timing, rep)
    elapsed = time.perf_counter() - t_start
    info["loadavg_end_1_5_15"] = [round(x, 2) for x in loadavg()]
    say()
    say(summary(rep))
    if timing.short:
        cut = ", ".join(f"{k} {v}/{args.repeats}" for k, v in timing.short.items())
        say(f"repeats cut short by the time cap: {cut}")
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
                         "threads": args.threads, "sizes": dataclasses.asdict(sz),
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
