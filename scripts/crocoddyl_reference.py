#!/usr/bin/env python3
"""Crocoddyl's FDDP on the ur5 reaches that ``scripts/benchmark.py`` refines with synergies, as a reference.

Run it in an environment with synergy-pin's ``crocoddyl`` extra, which pins the
Crocoddyl/Pinocchio pair whose ABI matches (crocoddyl 3.2.1 with pin 4.0.0; with
pin 4.1.0 frame residuals segfault, see docs/install.md)::

    python3 -m venv /tmp/croc && /tmp/croc/bin/pip install -e ".[crocoddyl]"
    /tmp/croc/bin/python scripts/crocoddyl_reference.py --json results/crocoddyl.json

The problems, on synergy-pin's ur5 (``Robot.load("ur5")``: its model, its model
card's "ready" posture q0 and its hand frame; ``--robot NAME`` for another arm, the
hand problem only), in T = 1 s on ``--knots`` N knots
(default 100, dt = 10 ms; several values run one after the other), RK4
integration of ABA (``IntegratedActionModelRK``, the integrator synergy-pin
simulates with; ``--integrator euler`` for ``IntegratedActionModelEuler``),
controls held over each knot, solved by FDDP from a gravity-compensating warm
start (states at x0, torques g(q0)), with ``--threads`` (OpenMP over the
knots; each listed count is timed and the faster kept):

- ``hand``: the benchmark's hand reaches, ``--targets`` hand targets 8-20 cm from
  the start (``synergy_pin.tasks.reach_targets``, seed ``--seed``, 1000 as in
  the benchmark). Running costs ``1e-5 ‖u − g(q)‖² + 1e-3 ‖x − x0‖²``; terminal
  costs ``1e4 ‖p_hand(q_N) − p*‖²`` (``ResidualModelFrameTranslation``) and
  ``1e2 ‖v_N‖²`` (at rest at the end).
- ``joint``: the joint reach q0 -> q0 + DQ, at rest at both ends. Running costs
  ``1e-5 ‖u‖² + 1e-2 ‖x − (q_T, 0)‖²``, terminal cost ``1e4 ‖x_N − (q_T, 0)‖²``.

Output: one JSON document on stdout (also written to ``--json PATH``) with, per
problem, knot count and target: the solve time (min and median of ``--repeats``
cold starts, ``solve()`` alone), the FDDP iterations, whether it converged, where
the hand (or the joints) ended and how fast they still moved, measured on FDDP's
own rollout x_N and on a replay of its controls by RK4 with 20 substeps per knot
(``replay_*``: what the arm does with those torques, whatever the knots; Euler
knots of 1 ms miss there by ~0.1 mm). For hand reaches also ``landed_seconds``:
the time of the first iteration count whose rollout lands (hand within 1e-4 m at
≤ 1e-3 m/s, synergy-pin's default tolerance), i.e. FDDP stopped the moment it
lands, a lower bound on its cost. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run from a source checkout without installing
    sys.path.insert(0, str(ROOT))

#: The joint displacement of the joint reach [rad] (the same constant is in scripts/benchmark.py).
#: The last wrist joint stays (it does not move the hand; scripts/benchmark.py explains).
DQ = np.array([0.2, -0.15, 0.1, 0.1, -0.1, 0.0])
T = 1.0
ROBOT = "ur5"
#: What counts as landed (synergy-pin's DEFAULT_TOLERANCE): hand within LAND_M at no more than SPEED_M_S.
LAND_M, SPEED_M_S = 1e-4, 1e-3
#: RK4 substeps per knot of the replay that measures where FDDP's controls take the arm.
REPLAY_SUBSTEPS = 20

#: Crocoddyl releases whose wheels are known to fail with some Pinocchio releases: the Pinocchio
#: versions (prefixes) they work with. Checked by .ci/ecosystem; docs/install.md says what to install.
KNOWN_PAIRS = {"3.2.1": ("4.0.",)}

#: Cost weights (see the module docstring).
HAND_WEIGHTS = {"control_minus_gravity": 1e-5, "state_regularisation": 1e-3, "terminal_hand": 1e4,
                "terminal_velocity": 1e2}
JOINT_WEIGHTS = {"control": 1e-5, "state_to_goal": 1e-2, "terminal_state_to_goal": 1e4}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def check_pair(croc_version: str, pin_version: str) -> str | None:
    """Why this Crocoddyl/Pinocchio pair cannot run frame residuals, or None when it is not known to fail."""
    good = KNOWN_PAIRS.get(croc_version)
    if good is None or pin_version.startswith(good):
        return None
    return (f"crocoddyl {croc_version} does not work with pin {pin_version} (ABI mismatch: frame residuals "
            f"segfault); install the pair synergy-pin's extra pins: pip install -e '.[crocoddyl]'")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--problem", choices=["hand", "joint", "both"], default="both")
    p.add_argument("--robot", default=ROBOT, help=f"the arm, as synergy-pin's Robot.load names it (default {ROBOT}; "
                   "the joint problem is ur5's)")
    p.add_argument("--targets", type=int, default=10, help="hand targets (default 10, as scripts/benchmark.py)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the hand targets (default 1000, as the benchmark)")
    p.add_argument("--repeats", type=int, default=3,
                   help="timed solves per target, each a cold start; min and median are kept (default 3)")
    p.add_argument("--max-iter", type=int, default=200)
    p.add_argument("--knots", type=int, nargs="+", default=[100], metavar="N",
                   help="knots over T = 1 s (default 100: dt = 10 ms); several values run in turn")
    p.add_argument("--integrator", choices=["rk4", "euler"], default="rk4",
                   help="integration of each knot (default rk4, as synergy-pin simulates)")
    p.add_argument("--threads", type=int, nargs="+", default=[1], metavar="N",
                   help="Crocoddyl's threads over the knots (problem.nthreads); each count listed is timed, "
                        "the faster kept per target (default 1)")
    p.add_argument("--json", type=Path, metavar="PATH", help="also write the JSON document here")
    args = p.parse_args(argv)
    if args.targets < 1 or args.repeats < 1 or args.max_iter < 1:
        p.error("--targets, --repeats and --max-iter must be >= 1")
    if min(args.knots) < 2 or min(args.threads) < 1:
        p.error("--knots must be >= 2 and --threads >= 1")
    if args.problem != "hand" and args.robot != ROBOT:
        p.error(f"the joint problem is {ROBOT}'s (its displacement DQ has {ROBOT}'s joints); on {args.robot} "
                "use --problem hand")
    import synergy_pin as sp
    from synergy_pin.tasks import reach_targets

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # example-robot-data's deprecation notices
        try:  # the arm first: a wrong --robot is said in one line wherever the script runs
            robot = sp.Robot.load(args.robot)
        except sp.SynergyPinError as exc:
            log(f"crocoddyl_reference: {exc}")
            return 2
    try:
        import crocoddyl
        import pinocchio as pin
    except ImportError as exc:
        log(f"crocoddyl_reference: {exc}; run it where synergy-pin's crocoddyl extra is installed: "
            "pip install -e '.[crocoddyl]'")
        return 2
    why = check_pair(crocoddyl.__version__, pin.__version__)
    if why is not None:
        log(f"crocoddyl_reference: {why}")
        return 2
    model, frame = robot.model, robot.ee_frame_id
    data = model.createData()
    q0, nv = np.asarray(robot.q0, dtype=float), model.nv
    x0 = np.concatenate([q0, np.zeros(nv)])
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    g0 = pin.computeGeneralizedGravity(model, data, q0)

    def residual_cost(residual: Any, activation: Any = None) -> Any:
        if activation is None:
            return crocoddyl.CostModelResidual(state, residual)
        return crocoddyl.CostModelResidual(state, activation, residual)

    def knot(costs: Any, dt: float) -> Any:
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs)
        if args.integrator == "euler":
            return crocoddyl.IntegratedActionModelEuler(dam, dt)
        return crocoddyl.IntegratedActionModelRK(dam, crocoddyl.RKType.four, dt)

    def hand_problem(target: np.ndarray, N: int) -> Any:
        w = HAND_WEIGHTS
        run = crocoddyl.CostModelSum(state, actuation.nu)
        run.addCost("u", residual_cost(crocoddyl.ResidualModelControlGrav(state, actuation.nu)),
                    w["control_minus_gravity"])
        run.addCost("x", residual_cost(crocoddyl.ResidualModelState(state, x0, actuation.nu)), w["state_regularisation"])
        term = crocoddyl.CostModelSum(state, actuation.nu)
        term.addCost("hand", residual_cost(crocoddyl.ResidualModelFrameTranslation(state, frame, target, actuation.nu)),
                     w["terminal_hand"])
        velocities = crocoddyl.ActivationModelWeightedQuad(np.concatenate([np.zeros(nv), np.ones(nv)]))
        term.addCost("rest", residual_cost(crocoddyl.ResidualModelState(state, x0, actuation.nu), velocities),
                     w["terminal_velocity"])
        return crocoddyl.ShootingProblem(x0, [knot(run, T / N)] * N, knot(term, 0.0))

    def joint_problem(q_target: np.ndarray, N: int) -> Any:
        w = JOINT_WEIGHTS
        xT = np.concatenate([q_target, np.zeros(nv)])
        goal = residual_cost(crocoddyl.ResidualModelState(state, xT, actuation.nu))
        run = crocoddyl.CostModelSum(state, actuation.nu)
        run.addCost("u", residual_cost(crocoddyl.ResidualModelControl(state, actuation.nu)), w["control"])
        run.addCost("x", goal, w["state_to_goal"])
        term = crocoddyl.CostModelSum(state, actuation.nu)
        term.addCost("goal", goal, w["terminal_state_to_goal"])
        return crocoddyl.ShootingProblem(x0, [knot(run, T / N)] * N, knot(term, 0.0))

    def solve(problem: Any, N: int, max_iter: int | None = None) -> tuple[list[float], Any, bool, int, float]:
        """Wall times [s] of ``--repeats`` cold starts with the faster thread count, the last solver, whether it
        converged, the thread count and the least process CPU time [s] of a solve."""
        best: tuple[list[float], Any, bool, int, float] | None = None
        for n_threads in args.threads:
            problem.nthreads = n_threads
            times, solver, converged, cpu = [], None, False, np.inf
            for _ in range(args.repeats):
                solver = crocoddyl.SolverFDDP(problem)
                xs, us = [x0] * (N + 1), [g0] * N
                c0, t0 = time.process_time(), time.perf_counter()
                converged = bool(solver.solve(xs, us, max_iter or args.max_iter, False))
                times.append(time.perf_counter() - t0)
                cpu = min(cpu, time.process_time() - c0)
            if best is None or min(times) < min(best[0]):
                best = (times, solver, converged, n_threads, cpu)
        assert best is not None
        return best

    def hand_state(x: np.ndarray) -> tuple[np.ndarray, float]:
        """Hand position [m] and hand speed [m/s] at the state x = (q, v)."""
        q, v = x[:nv], x[nv:]
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        lin = pin.getFrameVelocity(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
        return data.oMf[frame].translation.copy(), float(np.linalg.norm(lin))

    def replay(us: list[np.ndarray], N: int) -> np.ndarray:
        """The final state (q, v) of the arm driven by FDDP's controls, each held over its knot, integrated
        by RK4 with REPLAY_SUBSTEPS substeps per knot (written out: the check must not use Crocoddyl)."""
        h = T / N / REPLAY_SUBSTEPS
        q, v = q0.copy(), np.zeros(nv)
        for u in us:
            u = np.asarray(u)
            for _ in range(REPLAY_SUBSTEPS):
                a1 = pin.aba(model, data, q, v, u)
                q2, v2 = q + h / 2 * v, v + h / 2 * a1
                a2 = pin.aba(model, data, q2, v2, u)
                q3, v3 = q + h / 2 * v2, v + h / 2 * a2
                a3 = pin.aba(model, data, q3, v3, u)
                q4, v4 = q + h * v3, v + h * a3
                a4 = pin.aba(model, data, q4, v4, u)
                q, v = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        return np.concatenate([q, v])

    def lands(x: np.ndarray, target: np.ndarray) -> bool:
        hand, speed = hand_state(x)
        return bool(np.linalg.norm(hand - target) <= LAND_M and speed <= SPEED_M_S)

    doc: dict[str, Any] = {
        "environment": {"crocoddyl": crocoddyl.__version__, "pinocchio": pin.__version__,
                        "synergy_pin": sp.__version__, "python": platform.python_version(),
                        "machine": platform.machine(), "cpus": os.cpu_count(),
                        "load_average_start": [round(x, 2) for x in os.getloadavg()]},
        "settings": {"robot": args.robot, "end_effector": robot.end_effector, "q0_rad": q0.tolist(), "duration_s": T,
                     "knots": args.knots, "integrator": f"{args.integrator} of ABA, controls held over each knot",
                     "solver": "FDDP", "max_iter": args.max_iter, "repeats": args.repeats,
                     "threads_tried": args.threads,
                     "time": "min and median of repeats (wall) and min process CPU time, solve() alone (problem built once, cold start each repeat)",
                     "warm_start": "states x0, torques g(q0)", "measured_on": "FDDP's own rollout x_N; replay_*: "
                     f"its controls integrated by RK4 with {REPLAY_SUBSTEPS} substeps per knot",
                     "landed": f"hand within {LAND_M:g} m at <= {SPEED_M_S:g} m/s"},
        "problems": {},
    }

    if args.problem in ("hand", "both"):
        targets, _ = reach_targets(robot, args.targets, seed=args.seed)
        p_start, _ = hand_state(x0)
        for N in args.knots:
            log(f"crocoddyl {crocoddyl.__version__} (pin {pin.__version__}): {len(targets)} hand reaches on {args.robot}, "
                f"N = {N} {args.integrator} knots, {args.repeats} repeats, threads {args.threads}")
            rows = []
            for i, target in enumerate(targets, 1):
                target = np.asarray(target, dtype=float)
                problem = hand_problem(target, N)
                times, solver, converged, n_threads, cpu = solve(problem, N)
                xN = np.asarray(solver.xs[-1])
                hand, hand_speed = hand_state(xN)
                xr = replay(list(solver.us), N)
                hand_r, speed_r = hand_state(xr)
                # FDDP stopped the moment it lands: the fewest iterations whose rollout lands, timed alone.
                landed_s, landed_it = None, None
                for k in range(1, int(solver.iter) + 1):
                    t_k, s_k, _, _, _ = solve(problem, N, max_iter=k)
                    if lands(np.asarray(s_k.xs[-1]), target):
                        landed_s, landed_it = min(t_k), k
                        break
                rows.append({"target_m": target.tolist(),
                             "distance_m": float(np.linalg.norm(target - p_start)),
                             "seconds": min(times), "seconds_median": float(np.median(times)), "threads": n_threads,
                             "cpu_seconds": cpu, "iterations": int(solver.iter), "converged": converged,
                             "hand_error_m": float(np.linalg.norm(hand - target)), "hand_speed_m_s": hand_speed,
                             "joint_speed_rad_s": float(np.linalg.norm(xN[nv:])),
                             "replay_hand_error_m": float(np.linalg.norm(hand_r - target)),
                             "replay_hand_speed_m_s": speed_r,
                             "landed": lands(xN, target), "replay_landed": lands(xr, target),
                             "landed_seconds": landed_s, "landed_iterations": landed_it})
                r = rows[-1]
                log(f"  hand target {i}/{len(targets)}: {r['seconds'] * 1e3:.0f} ms ({n_threads} thread(s)), "
                    f"{r['iterations']} iterations, hand {r['hand_error_m']:.1e} m from the target at "
                    f"{hand_speed:.1e} m/s (replayed: {r['replay_hand_error_m']:.1e} m, {speed_r:.1e} m/s); "
                    f"lands after {landed_it} iteration(s)")
            doc["problems"].setdefault("hand", {"targets_seed": args.seed, "weights": HAND_WEIGHTS, "knots": {}})
            doc["problems"]["hand"]["knots"][str(N)] = {
                "n_knots": N, "dt_s": T / N, "targets": rows,
                "summary": {"seconds_median": float(np.median([r["seconds"] for r in rows])),
                            "iterations_mean": float(np.mean([r["iterations"] for r in rows])),
                            "hand_error_max_m": max(r["hand_error_m"] for r in rows),
                            "hand_speed_max_m_s": max(r["hand_speed_m_s"] for r in rows),
                            "replay_hand_error_max_m": max(r["replay_hand_error_m"] for r in rows),
                            "replay_hand_speed_max_m_s": max(r["replay_hand_speed_m_s"] for r in rows),
                            "all_converged": all(r["converged"] for r in rows),
                            "all_landed": all(r["landed"] and r["replay_landed"] for r in rows)},
            }

    if args.problem in ("joint", "both"):
        qT = q0 + DQ
        doc["problems"]["joint"] = {"dq_rad": DQ.tolist(), "weights": JOINT_WEIGHTS, "knots": {}}
        for N in args.knots:
            log(f"crocoddyl {crocoddyl.__version__}: the joint reach q0 -> q0 + {DQ.tolist()}, N = {N}")
            times, solver, converged, n_threads, cpu = solve(joint_problem(qT, N), N)
            xN = np.asarray(solver.xs[-1])
            hand, hand_speed = hand_state(xN)
            row = {"q_target_rad": qT.tolist(), "seconds": min(times), "seconds_median": float(np.median(times)),
                   "threads": n_threads, "cpu_seconds": cpu, "iterations": int(solver.iter), "converged": converged,
                   "joint_error_rad": float(np.linalg.norm(xN[:nv] - qT)),
                   "joint_speed_rad_s": float(np.linalg.norm(xN[nv:])), "hand_speed_m_s": hand_speed}
            log(f"  {row['seconds'] * 1e3:.0f} ms, {row['iterations']} iterations, joints {row['joint_error_rad']:.1e} "
                f"rad from the target at {row['joint_speed_rad_s']:.1e} rad/s")
            doc["problems"]["joint"]["knots"][str(N)] = {"n_knots": N, "dt_s": T / N, "targets": [row]}

    doc["environment"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    text = json.dumps(doc, indent=2)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
        log(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
