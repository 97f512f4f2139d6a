"""Section [7] of scripts/benchmark.py: refined synergy reaches against Crocoddyl's FDDP on the same ur5 targets.

What is compared:

- **Targets**: ``synergy_pin.tasks.reach_targets(ur5, n, seed=1000)``, hand targets 8-20 cm from the start,
  the same list on both sides (Crocoddyl's runs in another process: ``scripts/crocoddyl_reference.py``
  draws it with the same call and seed).
- **Ours**: ``SynergySet.solve(HandReach(p), refine=True)`` on a ur5 set synthesized in this run
  (``synthesize_with(ur5, "best")``: minimum-jerk exploration, hand-space development, gravity outside the
  synergies), the whole solve timed: plan, D(Θα), projection, open-loop simulation and refinement. 25 reaches
  together: ``solve_many(..., refine=True)``. A reach counts when it lands (``Solution.landed``, the default
  tolerance: hand within 1e-4 m at <= 1e-3 m/s), checked again by re-simulating its torque on a 10x finer
  grid.
- **Crocoddyl**: FDDP on the same reach (terminal hand cost ``ResidualModelFrameTranslation`` and rest,
  running costs on u - g(q) and x - x0), T = 1 s, RK4 knots, a gravity warm start, ``solve()`` alone timed
  (the problem is built outside the clock), with 1 and 2 threads (its OpenMP over the knots), the faster
  kept per target (on the shared 2-core machine 1 thread was 2-3x faster; 1 thread on 1000 knots). It also counts only when it lands, on its own rollout and on a replay
  of its controls by RK4 with 20 substeps per knot.
- **Fair grids**: both sides discretise the reach alike. The figure with the target puts Crocoddyl on 100
  RK4 knots (dt = 10 ms, the issue's problem) and the synergy set on the same 100-step RK4 grid. Two more
  rows, without target, show the default 1000-step set (``synthesize --steps 1000``) against those 100
  knots, and against 1000 RK4 knots (both at 1 ms).
- **Timing**: wall clock, min over interleaved repeats (``scripts/timing.py``) for ours and min of
  ``--repeats`` cold starts for Crocoddyl, whose reference runs twice, before and after ours, and keeps each
  target's faster run, so a burst of load on the shared machine hits both sides. Process CPU time (min over
  the repeats) is printed beside it: on a loaded machine it is the steadier measure.
- **The ratio**: per target, our time over Crocoddyl's, and the median over targets (the figure with the
  target); 25 reaches together: our time per reach over Crocoddyl's median per reach. Crocoddyl's time
  is that of a converged solve (FDDP's own stop, 3-4 iterations here); ``landed_seconds`` (FDDP stopped at
  the first iteration whose rollout lands, about one iteration less) is printed beside it.

Crocoddyl's environment (crocoddyl 3.2.1 needs pin 4.0.0: its wheels segfault on frame residuals with
4.1.0, see docs/install.md) is a virtual environment under the cache folder
(``$XDG_CACHE_HOME/synergy-pin`` or ``~/.cache/synergy-pin``, or ``--crocoddyl-env DIR``), built on first use
with ``pip install '<checkout>[crocoddyl]'`` (one progress line, 1-3 minutes) and reused after. The reference
runs this checkout's code (it puts the checkout first on ``sys.path``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import synergy_pin as sp
from synergy_pin.kinematics import ee_positions, ee_velocities

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "scripts" / "crocoddyl_reference.py"
#: The pair the [crocoddyl] extra pins (pyproject.toml).
CROCODDYL, PIN = "3.2.1", "4.0.0"
SEED = 1000
#: The targets of the figures: ≤ 0.1x per reach (median over targets), ≤ 0.05x per reach for 25 together.
TARGET_SINGLE, TARGET_BATCH = 0.1, 0.05
#: Knots of Crocoddyl's problem with the target, and the grid the synergy set is synthesized on for it.
KNOTS, FINE = 100, 1000
#: Re-simulation of our torques on a grid this many times finer (the physical landing check).
REPLAY = 10


def say(msg: str = "") -> None:
    print(msg, flush=True)


def fmt(s: float) -> str:
    return f"{s * 1e3:.1f} ms" if s < 1.0 else f"{s:.2f} s"


# --------------------------------------------------------------------------------- the environment
def env_dir(override: str | None) -> Path:
    """Where Crocoddyl's environment lives (``--crocoddyl-env`` or the cache folder)."""
    if override:
        return Path(override).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    tag = f"crocoddyl-{CROCODDYL}-pin-{PIN}-py{sys.version_info.major}.{sys.version_info.minor}"
    return Path(base).expanduser() / "synergy-pin" / tag


def _pair(python: Path) -> str | None:
    """``"crocoddyl X, pin Y"`` as that interpreter imports them, or None when it cannot."""
    try:
        out = subprocess.run([str(python), "-c", "import crocoddyl, pinocchio; "
                              "print(crocoddyl.__version__, pinocchio.__version__)"],
                             capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    c, p = out.stdout.split()
    return f"crocoddyl {c}, pin {p}"


def crocoddyl_python(override: str | None, build: bool = True) -> tuple[Path | None, str]:
    """The Python of Crocoddyl's environment, built on first use (unless ``build`` is False); or None and
    what to do instead."""
    where = env_dir(override)
    python = where / "bin" / "python"
    want = f"crocoddyl {CROCODDYL}, pin {PIN}"
    by_hand = (f"build it by hand: python3 -m venv {where} && {where}/bin/pip install '{ROOT}[crocoddyl]', "
               "or pass --no-crocoddyl")
    if python.exists():
        got = _pair(python)
        if got == want:
            return python, f"{want} in {where} (reused)"
        say(f"    the environment in {where} has {got or 'no working crocoddyl'}; rebuilding it")
    if not build:
        return None, (f"skipped: no Crocoddyl environment in {where} (--quick does not build one; a full run "
                      f"builds it, or {by_hand})")
    say(f"    building Crocoddyl's environment in {where} ({want}; one-off, 1-3 minutes: python -m venv, "
        f"pip install '.[crocoddyl]')")
    t0 = time.perf_counter()
    try:
        subprocess.run([sys.executable, "-m", "venv", "--clear", str(where)], check=True, capture_output=True,
                       timeout=300)
        subprocess.run([str(python), "-m", "pip", "install", "-q", f"{ROOT}[crocoddyl]"], check=True,
                       capture_output=True, text=True, timeout=1800)
    except subprocess.CalledProcessError as exc:
        tail = (exc.stderr or b"")[-400:] if isinstance(exc.stderr, bytes) else (exc.stderr or "")[-400:]
        return None, f"building Crocoddyl's environment failed ({str(tail).strip()}); {by_hand}"
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"building Crocoddyl's environment failed ({exc}); {by_hand}"
    got = _pair(python)
    if got != want:
        return None, f"the new environment in {where} imports {got or 'no crocoddyl'}, not {want}; {by_hand}"
    return python, f"{want} in {where} (built in {time.perf_counter() - t0:.0f} s)"


def run_reference(python: Path, n_targets: int, knots: int, repeats: int, threads: tuple[str, ...] = ("1", "2"),
                  robot: str = "ur5") -> dict[str, Any]:
    """One run of scripts/crocoddyl_reference.py (hand problem on ``robot``): its per-target rows for ``knots``;
    each thread count in ``threads`` is timed and the faster kept per target."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "crocoddyl.json"
        cmd = [str(python), str(REFERENCE), "--problem", "hand", "--robot", robot, "--targets", str(n_targets),
               "--seed", str(SEED), "--knots", str(knots), "--repeats", str(repeats), "--threads", *threads,
               "--json", str(out)]
        proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=3600)
        if proc.returncode != 0:
            raise RuntimeError(f"scripts/crocoddyl_reference.py exited {proc.returncode}: {proc.stderr[-600:]}")
        doc = json.loads(out.read_text())
    block = doc["problems"]["hand"]["knots"][str(knots)]
    block["environment"] = doc["environment"]
    return dict(block)


def crocoddyl_hand_median(args: Any, arm: str, n_targets: int, repeats: int) -> tuple[float | None, str]:
    """Crocoddyl FDDP's median wall time [s] over the ``n_targets`` hand reaches of ``arm`` it lands (on its
    rollout and on the replay), on :data:`KNOTS` knots, 1 and 2 threads; or None and why not. Uses the
    environment section [7] builds (never builds one itself)."""
    if args.no_crocoddyl:
        return None, "skipped (--no-crocoddyl)"
    python, how = crocoddyl_python(args.crocoddyl_env, build=False)
    if python is None:
        return None, how
    rows = run_reference(python, n_targets, KNOTS, repeats, robot=arm)["targets"]
    landed = [r["seconds"] for r in rows if r["landed"] and r["replay_landed"]]
    if not landed:
        return None, f"FDDP landed none of the {len(rows)} {arm} hand reaches"
    return float(np.median(landed)), f"FDDP on {KNOTS} knots, {len(landed)} of {len(rows)} {arm} reaches landed"


def merge_runs(a: dict[str, Any], b: dict[str, Any]) -> list[dict[str, Any]]:
    """Per target, the row of the faster of two runs (both list the same targets)."""
    rows = []
    for ra, rb in zip(a["targets"], b["targets"]):
        assert np.allclose(ra["target_m"], rb["target_m"]), "the two reference runs drew different targets"
        best = dict(ra if ra["seconds"] <= rb["seconds"] else rb)
        best["cpu_seconds"] = min(ra["cpu_seconds"], rb["cpu_seconds"])
        best["seconds_median"] = min(ra["seconds_median"], rb["seconds_median"])  # of the less loaded run
        if ra["landed_seconds"] is not None and rb["landed_seconds"] is not None:
            best["landed_seconds"] = min(ra["landed_seconds"], rb["landed_seconds"])
        rows.append(best)
    return rows


# ----------------------------------------------------------------------------------------- our side
def upsample(u: NDArray[np.float64], factor: int) -> NDArray[np.float64]:
    """Torque samples (N+1, nv) on a grid ``factor`` times finer, by the cubic ``simulate`` interpolates with.

    Each interval [n, n+1] is evaluated on the 4-point Lagrange cubic through samples j0 … j0+3,
    j0 = clip(n − 1, 0, N − 3) (one-sided at the ends), as :func:`synergy_pin.trajectory.midpoint_samples`.
    """
    n1 = u.shape[0]
    N = n1 - 1
    n = np.repeat(np.arange(N), factor)
    x = n + np.tile(np.arange(factor) / factor, N)
    j0 = np.clip(n - 1, 0, N - 3)
    xi = x - j0  # in [0, 3]
    out = np.zeros((x.size + 1,) + u.shape[1:])
    for k in range(4):
        w = np.ones_like(xi)
        for m in range(4):
            if m != k:
                w *= (xi - m) / (k - m)
        out[:-1] += w[:, None] * u[j0 + k]
    out[-1] = u[-1]
    return out


def replay_landing(syn: sp.SynergySet, sols: list[Any], goals: NDArray[np.float64]) -> tuple[float, float]:
    """Worst hand error [m] and speed [m/s] of the refined torques re-simulated on a REPLAY-times finer grid."""
    u = np.stack([upsample(s.torques, REPLAY) for s in sols])
    fine = sp.simulate(syn.robot, u, syn.q0, syn.duration)
    qT, vT = fine.q[:, -1], fine.v[:, -1]
    err = np.linalg.norm(ee_positions(syn.robot, qT) - goals, axis=1)
    speed = np.linalg.norm(ee_velocities(syn.robot, qT, vT), axis=1)
    return float(err.max()), float(speed.max())


def synthesize_best(robot: sp.Robot, n_steps: int, n_signals: int, grid: int) -> tuple[sp.SynergySet, float]:
    """The set of this comparison on ``robot`` (minimum-jerk x ``n_signals`` on ``n_steps`` steps, a ``grid``-target
    development to 1e-3 with at most 40 synergies, method best, no held-out report) and its wall time [s]."""
    from synergy_pin.synthesis import synthesize_with

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sp.SynergyPinWarning)
        s = synthesize_with(robot, "best", sp.Exploration("minimum-jerk", n_signals, n_steps=n_steps),
                            sp.DevelopmentSettings(1e-3, 40, grid_size=grid), held_out=0, seed=0)
    return s.synergies, time.perf_counter() - t0


def cpu_min(fn: Callable[[], Any], repeats: int) -> float:
    """Least process CPU time [s] of ``repeats`` calls (all threads of this process)."""
    best = np.inf
    for _ in range(repeats):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return float(best)


@dataclass
class Ours:
    """Our side on one set: per target wall min [s], CPU min [s], steps, landed; the split; the batch."""

    n_steps: int
    n_synergies: int
    seconds: NDArray[np.float64]
    seconds_median: NDArray[np.float64]  # per target, the median over the repeats
    cpu: NDArray[np.float64]
    steps: list[int]
    landed: list[bool]
    split: dict[str, float]  # median over targets of: four steps, + open-loop simulation, refined
    batch_seconds: float  # per reach
    batch_seconds_median: float  # per reach, the median over the repeats
    batch_cpu: float  # per reach
    batch_landed: int
    replay: tuple[float, float]


def time_ours(syn: sp.SynergySet, targets: NDArray[np.float64], n_single: int, timing: Any, repeats: int) -> Ours:
    from timing import Timed  # scripts/timing.py

    tasks = [sp.HandReach(p) for p in targets]
    single = tasks[:n_single]
    items: dict[str, Any] = {}
    for i, t in enumerate(single):
        items[f"refine{i}"] = Timed(lambda t=t: syn.solve(t, refine=True))
        items[f"verify{i}"] = Timed(lambda t=t: syn.solve(t, verify=True))
        items[f"plan{i}"] = Timed(lambda t=t: syn.solve(t, verify=False))
    items["batch"] = Timed(lambda: syn.solve_many(tasks, refine=True))
    label = f"crocoddyl_ours_{syn.theta.n_steps}"
    best = timing.run(label, items, cap=60.0)
    sec = np.array([best[f"refine{i}"] for i in range(n_single)])
    sec_med = np.array([timing.median(label, f"refine{i}") for i in range(n_single)])
    cpu = np.array([cpu_min(lambda t=t: syn.solve(t, refine=True), repeats) for t in single])
    sols = syn.solve_many(tasks, refine=True)
    batch_cpu = cpu_min(lambda: syn.solve_many(tasks, refine=True), repeats) / len(tasks)
    split = {"steps": float(np.median([best[f"plan{i}"] for i in range(n_single)])),
             "verified": float(np.median([best[f"verify{i}"] for i in range(n_single)])),
             "refined": float(np.median(sec))}
    goals = np.array([s.hand_target for s in sols])
    return Ours(syn.theta.n_steps, syn.n_synergies, sec, sec_med, cpu, [s.iterations for s in sols[:n_single]],
                [bool(s.landed) for s in sols[:n_single]], split, best["batch"] / len(tasks),
                timing.median(label, "batch") / len(tasks), batch_cpu,
                sum(bool(s.landed) for s in sols), replay_landing(syn, sols, goals))


# ------------------------------------------------------------------------------------------ section
def bench_crocoddyl(args: Any, timing: Any, rep: Any, figure: Callable[..., Any]) -> None:
    """Section [7]: see the module docstring. ``figure`` builds the summary rows (benchmark.Figure)."""
    quick = bool(args.quick)
    n_targets = 3 if quick else 25
    n_single = 3 if quick else 25
    n_fine_single = 3 if quick else 10
    say(f"[7] refinement vs Crocoddyl's FDDP: {n_targets} ur5 hand reaches (reach_targets, seed {SEED}), "
        f"{KNOTS} RK4 knots / a {KNOTS}-step set{'' if quick else f'; and the default {FINE}-step set'}")
    if args.no_crocoddyl:
        python, how = None, "skipped (--no-crocoddyl)"
    else:
        python, how = crocoddyl_python(args.crocoddyl_env, build=not quick)
    say(f"    Crocoddyl: {how}")
    robot = sp.Robot.load("ur5", n_threads=args.threads)
    targets, _ = sp.tasks.reach_targets(robot, n_targets, seed=SEED)
    n_sig, grid = (30, 36) if quick else (90, 300)
    sets = {}
    for n_steps in ((KNOTS,) if quick else (KNOTS, FINE)):
        say(f"    synthesizing the ur5 set on {n_steps} steps (minimum-jerk x {n_sig}, grid {grid}, method best)")
        sets[n_steps], t_syn = synthesize_best(robot, n_steps, n_sig, grid)
        say(f"      {sets[n_steps].n_synergies} synergies in {t_syn:.1f} s")
        rep.raw_seconds[f"synthesis_ur5_{n_steps}_steps"] = t_syn

    ref: dict[int, list[dict[str, Any]]] = {}
    first: dict[str, Any] | None = None
    repeats = 1 if quick else 3
    if python is not None:
        say(f"    Crocoddyl run 1 of {1 if quick else 2} ({KNOTS} knots, {n_targets} targets, {repeats} repeats)")
        first = run_reference(python, n_targets, KNOTS, repeats, ("1",) if quick else ("1", "2"))
    ours = {n: time_ours(s, targets, n_single if n == KNOTS else n_fine_single, timing, 1 if quick else 5)
            for n, s in sets.items()}
    if python is not None and first is not None and quick:
        ref[KNOTS] = first["targets"]
    elif python is not None and first is not None:
        say(f"    Crocoddyl run 2 of 2 ({KNOTS} knots)")
        ref[KNOTS] = merge_runs(first, run_reference(python, n_targets, KNOTS, repeats))
        if FINE in sets:
            say(f"    Crocoddyl on {FINE} knots ({n_fine_single} targets, 1 repeat)")
            ref[FINE] = run_reference(python, n_fine_single, FINE, 1, ("1",))["targets"]

    for n, o in ours.items():
        say(f"    ours, {o.n_steps}-step set ({o.n_synergies} synergies): refined reach {fmt(float(np.median(o.seconds)))}"
            f" median wall (CPU {fmt(float(np.median(o.cpu)))}), {np.mean(o.steps):.1f} steps, "
            f"{sum(o.landed)}/{len(o.landed)} landed; where the time goes (medians): the four steps "
            f"{fmt(o.split['steps'])}, + the open-loop simulation {fmt(o.split['verified'] - o.split['steps'])}, "
            f"+ refinement {fmt(o.split['refined'] - o.split['verified'])}")
        say(f"      {n_targets} together: {fmt(o.batch_seconds)} per reach (CPU {fmt(o.batch_cpu)}), "
            f"{o.batch_landed}/{n_targets} landed; re-simulated {REPLAY}x finer: worst {o.replay[0]:.1e} m at "
            f"{o.replay[1]:.1e} m/s")
        rep.raw_seconds[f"refined_reach_ur5_{n}_steps_median"] = float(np.median(o.seconds))
        rep.raw_seconds[f"refined_reach_ur5_{n}_steps_batch_per_reach"] = o.batch_seconds

    if not ref:
        for key, label, tgt in (("refine_vs_crocoddyl", f"refined ur5 reach, {KNOTS}-step set / FDDP {KNOTS} knots "
                                 "(median)", TARGET_SINGLE),
                                ("refine_vs_crocoddyl_batch", f"{n_targets} refined together, {KNOTS}-step set / FDDP "
                                 f"{KNOTS} knots", TARGET_BATCH)):
            rep.add(figure(key, label, None, "x", "skipped", f"<= {tgt:g}x", None, how))
        return

    def show(n_set: int, n_knots: int, key: str, with_target: bool) -> None:
        o, rows = ours[n_set], ref[n_knots]
        m = min(len(rows), len(o.seconds))
        c_wall = np.array([r["seconds"] for r in rows[:m]])
        c_cpu = np.array([r["cpu_seconds"] for r in rows[:m]])
        c_land = [r["landed_seconds"] for r in rows[:m]]
        ok = [bool(r["landed"] and r["replay_landed"]) for r in rows[:m]]
        ratio, ratio_cpu = o.seconds[:m] / c_wall, o.cpu[:m] / c_cpu
        say(f"    {o.n_steps}-step set vs Crocoddyl on {n_knots} knots, per target (wall min; CPU):")
        say("       #  dist     Crocoddyl: time   CPU      iter  lands after  replayed          |  ours: time  "
            "CPU      steps  |  ratio  CPU ratio")
        for i, r in enumerate(rows[:m]):
            ls = "-" if c_land[i] is None else fmt(c_land[i])
            say(f"      {i + 1:2d}  {r['distance_m'] * 100:4.1f} cm  {fmt(r['seconds']):>9}  {fmt(r['cpu_seconds']):>8}  "
                f"{r['iterations']:4d}  {ls:>11}  {r['replay_hand_error_m']:.0e} m{'' if ok[i] else ' MISS'}  |  "
                f"{fmt(o.seconds[i]):>9}  {fmt(o.cpu[i]):>8}  {o.steps[i]:5d}{'' if o.landed[i] else ' MISS'}  |  "
                f"{ratio[i]:.3f}  {ratio_cpu[i]:.3f}")
        med, med_cpu = float(np.median(ratio)), float(np.median(ratio_cpu))
        c_med = np.array([r["seconds_median"] for r in rows[:m]])
        med_rep = float(np.median(o.seconds_median[:m] / c_med))  # the same from each side's median over repeats
        b_rep = o.batch_seconds_median / float(np.median(c_med))
        per_reach = float(np.median(c_wall))
        b, b_cpu = o.batch_seconds / per_reach, o.batch_cpu / float(np.median(c_cpu))
        landed_all = all(ok) and all(o.landed[:m]) and o.batch_landed == len(targets)
        land_ratio = float(np.median([o.seconds[i] / c_land[i] for i in range(m) if c_land[i]])) if any(c_land) else np.nan
        say(f"      median ratio {med:.3f} (CPU {med_cpu:.3f}; against FDDP stopped as soon as it lands {land_ratio:.3f});"
            f" {len(targets)} together: {b:.3f} per reach (CPU {b_cpu:.3f}); Crocoddyl median {fmt(per_reach)} "
            f"(CPU {fmt(float(np.median(c_cpu)))}), {np.mean([r['iterations'] for r in rows[:m]]):.1f} iterations; "
            f"{'every reach lands on both sides' if landed_all else 'NOT every reach lands: see MISS'}")
        say(f"      from the medians over repeats instead of the minima: median ratio {med_rep:.3f}; "
            f"{len(targets)} together {b_rep:.3f} per reach")
        rep.checks[f"{key}_per_target"] = [{"crocoddyl_s": float(c_wall[i]), "ours_s": float(o.seconds[i]),
                                             "ratio": float(ratio[i]), "cpu_ratio": float(ratio_cpu[i])} for i in range(m)]
        note = (f"CPU {med_cpu:.3f}x, repeat medians {med_rep:.3f}x; FDDP {per_reach * 1e3:.0f} ms, "
                f"{np.mean([r['iterations'] for r in rows[:m]]):.1f} it"
                + ("" if landed_all else "; NOT all landed"))
        tgt = f"<= {TARGET_SINGLE:g}x" if with_target else ""
        rep.add(figure(key, f"refined ur5 reach, {o.n_steps}-step set / FDDP {n_knots} knots (median)", med, "x",
                       f"{med:.3f}x", tgt, (med <= TARGET_SINGLE and landed_all) if with_target else None, note))
        tgt = f"<= {TARGET_BATCH:g}x" if with_target else ""
        rep.add(figure(f"{key}_batch", f"{len(targets)} refined together, {o.n_steps}-step set / FDDP {n_knots} knots",
                       b, "x", f"{b:.3f}x", tgt, (b <= TARGET_BATCH and landed_all) if with_target else None,
                       f"per reach; CPU {b_cpu:.3f}x, repeat medians {b_rep:.3f}x"))
        rep.raw_seconds.setdefault(f"crocoddyl_{n_knots}_knots_median", per_reach)  # over the first show()'s targets

    show(KNOTS, KNOTS, "refine_vs_crocoddyl", True)
    if FINE in ours:
        show(FINE, KNOTS, "refine_1000_vs_crocoddyl_100", False)
        if FINE in ref:
            show(FINE, FINE, "refine_vs_crocoddyl_1000", False)
