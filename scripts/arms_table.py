#!/usr/bin/env python3
"""Synthesize synergies on every supported arm and print one Markdown table.

For each arm this runs ``synergy_pin.synthesize``, the pipeline of
``synergy-pin synthesize``:

1. ``Robot.load(arm)`` (model card: start posture ``q0``, workspace span, locked
   gripper joints);
2. ``K`` exploration signals, minimum-jerk and/or low-passed random torques,
   T = 1 s, N = ``--steps``, and the full set they give;
3. development with ``target_error = 1e-3`` [N·m·s^½] over a workspace
   grid of ``--grid`` targets, capped at ``--max-synergies`` (proto-tasks posed
   as hand targets solved in hand space on redundant arms, as postures otherwise);
4. the held-out report: 25 forward-simulated reaches to targets off the grid;

then solves the reaches of issue 8's setting: 25 held-out hand targets 8-20 cm
from the start hand position (``tasks.reach_targets``, seed ``seed + 1000``),
open loop (the paper's four steps with hand-space interpolation and the joint
and torque limits) and with forward refinement, and checks every refined reach:
landing within 1e-4 m at a hand speed of at most 1e-3 m/s, the simulated path
inside the joint limits and the torques within the effort limits.

Columns: arm, joints (nv), exploration class and number of signals, synergies
reached at the target (``≥cap (mean err_P X)`` when the cap stopped development
first), mean projection error err_P over the grid [N·m·s^½], held-out
err_forward_ee mean and max [m, m/s combined as in the paper's error], and the
wall time of the whole pipeline for that row [s].

``--classes both`` (default, about 5 minutes on 2 cores) gives one row per arm
and exploration class; ``--classes best`` runs, per arm, only the class listed
in ``BEST`` (about half the time).

Examples::

    python scripts/arms_table.py                          # all arms, both classes
    python scripts/arms_table.py --arms ur5 --classes minimum-jerk
    python scripts/arms_table.py --readme README.md --json results/arms.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path
from typing import Any


ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run from a source checkout without installing
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from synergy_pin import DevelopmentSettings, Exploration, HandReach, Robot, synthesize  # noqa: E402
from synergy_pin.solver import SolveOptions  # noqa: E402
from synergy_pin.tasks import reach_targets  # noqa: E402

ARMS = ["planar_arm_2dof", "planar_arm_3dof", "ur5", "panda", "kinova", "z1"]
CLASSES = ["minimum-jerk", "random"]
#: Exploration class that did best per arm in the full run recorded in README.md ("## Arms"):
#: minimum-jerk everywhere. It reached err_P < 1e-3 with fewer synergies than random
#: exploration (as many on planar_arm_3dof, with a lower held-out error) on every arm
#: but the 2-DOF one (8 vs 7, with a 10x lower held-out error),
#: and solved held-out reaches as well or better (z1: within 15 %, with 24 instead of 34
#: synergies); on ur5, panda and kinova random exploration did not reach the target in 40.
BEST = {
    "planar_arm_2dof": "minimum-jerk",
    "planar_arm_3dof": "minimum-jerk",
    "ur5": "minimum-jerk",
    "panda": "minimum-jerk",
    "kinova": "minimum-jerk",
    "z1": "minimum-jerk",
}
TARGET_ERROR = 1e-3
#: Synergies reached at err_P < 1e-3 before the joint and torque limits and hand-space
#: development (README, commit e3f550a): ``None`` where development hit the cap of 40.
PREVIOUS = {
    ("planar_arm_2dof", "minimum-jerk"): 8, ("planar_arm_2dof", "random"): 7,
    ("planar_arm_3dof", "minimum-jerk"): 14, ("planar_arm_3dof", "random"): 14,
    ("ur5", "minimum-jerk"): 29, ("ur5", "random"): None,
    ("panda", "minimum-jerk"): None, ("panda", "random"): None,
    ("kinova", "minimum-jerk"): 26, ("kinova", "random"): None,
    ("z1", "minimum-jerk"): 24, ("z1", "random"): 34,
}
#: Issue 8's landing requirements for refined reaches.
LAND_M, SPEED_M_S = 1e-4, 1e-3
START, END = "<!-- arms-table:start -->", "<!-- arms-table:end -->"


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_one(arm: str, kind: str, args: argparse.Namespace) -> dict[str, Any]:
    """The synthesize pipeline for one arm and exploration class; returns one table row."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        robot = Robot.load(arm)

    def on_step(step: Any) -> None:
        log(f"  [{arm} / {kind}] {step.n_synergies:3d} synergies: mean err_P {step.mean_error:.3e} "
            f"(max {step.max_error:.2e})  {time.perf_counter() - t0:6.1f} s")

    result = synthesize(
        robot, Exploration(kind, args.n_explore, 1.0, args.steps),
        DevelopmentSettings(TARGET_ERROR, args.max_synergies, args.grid), seed=args.seed, on_step=on_step,
    )
    t_synth = time.perf_counter()
    dev, sig = result.development, result.signals
    assert result.held_out is not None
    held = result.held_out.record()
    s = dev.summary()
    reaches = held_out_reaches(result.synergies, args.seed)
    t_end = time.perf_counter()
    row = {
        "arm": arm,
        "nv": robot.nv,
        "end_effector": robot.end_effector,
        "q0": robot.q0.tolist(),
        "workspace_span": robot.workspace_span,
        "exploration": kind,
        "n_explore": sig.n_signals,
        "n_synergies": s["n_synergies"],
        "converged": bool(dev.converged),
        "max_synergies": args.max_synergies,
        "mean_err_projection": s["mean_err_projection"],
        "max_err_projection": s["max_err_projection"],
        "grid_size": s["grid_size"],
        "held_out": held,
        "held_out_err_forward_ee_mean": held["err_forward_ee_mean"],
        "held_out_err_forward_ee_max": held["err_forward_ee_max"],
        "previous_n_synergies": PREVIOUS.get((arm, kind), "n/a"),
        "development_mode": dev.mode,
        "reaches": reaches,
        "wall_time_s": t_end - t0,
        "times_s": dict(result.seconds) | {"reaches": t_end - t_synth},
    }
    log(f"  [{arm} / {kind}] done: {row['n_synergies']} synergies, mean err_P {row['mean_err_projection']:.2e}; "
        f"8-20 cm reaches: open loop {reaches['open_loop_hand_mean'] * 1e3:.3f} mm mean, refined max "
        f"{reaches['refined_hand_max']:.1e} m, {reaches['failures']} failures, {row['wall_time_s']:.1f} s")
    return row


def held_out_reaches(syn: Any, seed: int) -> dict[str, Any]:
    """Issue 8's setting: 25 hand targets 8-20 cm away, open loop and refined, every refined reach checked."""
    robot = syn.robot
    targets, rejected = reach_targets(robot, 25, (0.08, 0.20), seed=seed + 1000)
    tasks = [HandReach(p) for p in targets]
    t0 = time.perf_counter()
    sols = syn.solve_many(tasks, options=SolveOptions(refine=True))
    seconds = time.perf_counter() - t0
    open_hand = []
    for s in syn.solve_many(tasks, options=SolveOptions()):
        open_hand.append(s.hand_error)
    hand = np.array([s.hand_error for s in sols])
    speed = np.array([s.hand_speed for s in sols])
    inside = np.array([s.within_limits for s in sols])
    effort = robot.effort
    in_effort = np.array([bool(np.all(np.abs(s.torques) <= effort * (1 + 1e-6))) for s in sols])
    landed = (hand <= LAND_M) & (speed <= SPEED_M_S) & inside & in_effort
    return {
        "n": len(sols),
        "rejected_draws": rejected,
        "hand_mode": "hand" if sols[0].hand_space else "posture",
        "open_loop_hand_mean": float(np.mean(open_hand)),
        "open_loop_hand_max": float(np.max(open_hand)),
        "refined_hand_max": float(hand.max()),
        "refined_speed_max": float(speed.max()),
        "refined_inside_joint_limits": int(inside.sum()),
        "refined_within_effort": int(in_effort.sum()),
        "failures": int((~landed).sum()),
        "iterations_mean": float(np.mean([s.iterations for s in sols])),
        "iterations_max": int(max(s.iterations for s in sols)),
        "seconds_refined": seconds,
        "torque_limits_active": int(sum(s.torque_limits_active for s in sols)),
        "joint_limits_active": int(sum(s.joint_limits_active for s in sols)),
    }


def markdown(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    head = (
        "| arm | joints (nv) | exploration | synergies at err_P < 1e-3 (before) | mean err_P (grid) "
        "| open loop: hand miss mean / max [mm] | refined: hand miss max [m] | refined: hand speed max [m/s] "
        "| refined: failures | refinement steps mean (max) | wall time [s] |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        if r["converged"]:
            reached = f"{r['n_synergies']}"
        else:
            reached = f"≥{r['max_synergies']} (mean err_P {r['mean_err_projection']:.1e})"
        before = r["previous_n_synergies"]
        reached += f" ({'≥40' if before is None else before})"
        h = r["reaches"]
        lines.append(
            f"| {r['arm']} | {r['nv']} | {r['exploration']} × {r['n_explore']} | {reached} "
            f"| {r['mean_err_projection']:.2e} | {h['open_loop_hand_mean'] * 1e3:.2f} / {h['open_loop_hand_max'] * 1e3:.2f} "
            f"| {h['refined_hand_max']:.1e} | {h['refined_speed_max']:.1e} | {h['failures']} / {h['n']} "
            f"| {h['iterations_mean']:.1f} ({h['iterations_max']}) | {r['wall_time_s']:.1f} |"
        )
    short = sorted({(r["arm"], r["grid_size"]) for r in rows if r["grid_size"] != args.grid})
    dropped = (" (" + ", ".join(f"{a}: {g}, the rest failed inverse kinematics from q0" for a, g in short) + ")") if short else ""
    note = (
        f"\nSeed {args.seed}; T = 1 s, N = {args.steps} steps; development grid of {args.grid} targets{dropped}, "
        f"cap {args.max_synergies} synergies, hand-space proto-tasks on the redundant arms; (before): the count "
        "without joint and torque limits and with posture proto-tasks. Reaches: 25 held-out hand targets 8-20 cm "
        "from the start hand position (`tasks.reach_targets`, seed 1000), solved with the joint and torque limits. "
        f"A refined reach fails unless its hand ends within {LAND_M:g} m of the target at most {SPEED_M_S:g} m/s, "
        "its simulated path stays inside the joint limits and its torques within the effort limits. "
        "err_P in N·m·s^½."
    )
    return "\n".join(lines) + "\n" + note


def replace_in_readme(path: Path, table: str) -> None:
    text = path.read_text()
    pattern = re.compile(re.escape(START) + r".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: markers {START} ... {END} not found; add them where the table goes")
    new = pattern.sub(lambda _: f"{START}\n{table}\n{END}", text, count=1)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(new)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", nargs="+", default=ARMS, metavar="ARM", help=f"arms to run (default: {' '.join(ARMS)})")
    p.add_argument("--classes", default="both", choices=["both", "best", *CLASSES],
                   help="exploration classes: both (default), best (per-arm choice in BEST), or one class")
    p.add_argument("--n-explore", type=int, default=90, metavar="K", help="exploration signals per run (default: 90)")
    p.add_argument("--max-synergies", type=int, default=40, metavar="M", help="cap on the synergies (default: 40)")
    p.add_argument("--grid", type=int, default=900, metavar="G", help="workspace grid size (default: 900)")
    p.add_argument("--steps", type=int, default=1000, metavar="N", help="time steps per reach (default: 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed for every random draw (default: 0)")
    p.add_argument("--readme", type=Path, metavar="README.md",
                   help=f"replace the text between {START} and {END} in this file with the table")
    p.add_argument("--json", type=Path, metavar="PATH", help="also write every row (and its details) as JSON")
    args = p.parse_args(argv)
    for a in args.arms:
        if a not in ARMS:
            log(f"note: '{a}' is not one of the table's arms ({', '.join(ARMS)}); running it anyway")
    rows = []
    t_all = time.perf_counter()
    for arm in args.arms:
        if args.classes == "both":
            kinds = CLASSES
        elif args.classes == "best":
            kinds = [BEST.get(arm, "minimum-jerk")]
        else:
            kinds = [args.classes]
        for kind in kinds:
            log(f"{arm}: {kind} exploration ({args.n_explore} signals)")
            rows.append(run_one(arm, kind, args))
    total = time.perf_counter() - t_all
    table = markdown(rows, args)
    print(table)
    log(f"total wall time {total:.1f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"seed": args.seed, "n_explore": args.n_explore, "max_synergies": args.max_synergies,
                   "grid": args.grid, "steps": args.steps, "target_error": TARGET_ERROR,
                   "total_wall_time_s": total, "rows": rows}
        args.json.write_text(json.dumps(payload, indent=2))
        log(f"wrote {args.json}")
    if args.readme:
        replace_in_readme(args.readme, table)
        log(f"updated the table in {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
