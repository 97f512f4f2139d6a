#!/usr/bin/env python3
"""Crocoddyl's FDDP on the joint-target reach that ``scripts/benchmark.py`` refines, as a reference.

Crocoddyl pulls a newer example-robot-data than synergy-pin needs, so this runs
in an environment of its own, not in synergy-pin's::

    python3 -m venv /tmp/croc && /tmp/croc/bin/pip install crocoddyl
    /tmp/croc/bin/python scripts/crocoddyl_reference.py

The reach: ur5 from the "ready" posture of synergy-pin's model card
(``models/cards/ur5.json``) to ``q0 + DQ`` in T = 1 s on N = 1000 steps of 1 ms,
at rest at both ends, under gravity. The optimal control problem: running
costs ``1e-5 ‖u‖² + 1e-2 ‖x − (q_T, 0)‖²``, a terminal cost
``1e4 ‖x(T) − (q_T, 0)‖²``, Euler integration of ABA
(``IntegratedActionModelEuler``), solved by FDDP from a gravity-compensating
warm start. Printed: the solve time (best of ``--repeats``), iterations and the
final joint error; compare with the "refined joint reach on ur5" line of
``scripts/benchmark.py``, which solves the same reach with synergies.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: The joint displacement of the reach [rad] (the same constant is in scripts/benchmark.py).
#: The last wrist joint stays (it does not move the hand; scripts/benchmark.py explains).
DQ = np.array([0.2, -0.15, 0.1, 0.1, -0.1, 0.0])
T, N = 1.0, 1000


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--max-iter", type=int, default=200)
    args = p.parse_args(argv)
    try:
        import crocoddyl
        import example_robot_data
        import pinocchio as pin
    except ImportError as exc:
        print(f"crocoddyl_reference: {exc}; run it in an environment with crocoddyl (see the docstring)", file=sys.stderr)
        return 2
    card = json.loads((ROOT / "models" / "cards" / "ur5.json").read_text())
    robot = example_robot_data.load("ur5")
    model = robot.model
    q0 = np.array(card["q0"])
    qT = q0 + DQ
    nq, nv = model.nq, model.nv
    x0 = np.concatenate([q0, np.zeros(nv)])
    xT = np.concatenate([qT, np.zeros(nv)])
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    dt = T / N

    def action(terminal: bool) -> crocoddyl.ActionModelAbstract:
        costs = crocoddyl.CostModelSum(state, actuation.nu)
        goal = crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelState(state, xT, actuation.nu))
        if terminal:
            costs.addCost("goal", goal, 1e4)
        else:
            costs.addCost("u", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, actuation.nu)), 1e-5)
            costs.addCost("x", goal, 1e-2)
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs)
        return crocoddyl.IntegratedActionModelEuler(dam, 0.0 if terminal else dt)

    problem = crocoddyl.ShootingProblem(x0, [action(False)] * N, action(True))
    data = model.createData()
    best, it, err = np.inf, 0, np.nan
    for _ in range(args.repeats):
        solver = crocoddyl.SolverFDDP(problem)
        xs = [x0] * (N + 1)
        us = [pin.computeGeneralizedGravity(model, data, q0)] * N
        t0 = time.perf_counter()
        solver.solve(xs, us, args.max_iter, False)
        best = min(best, time.perf_counter() - t0)
        it = solver.iter
        xN = solver.xs[-1]
        err = float(np.sqrt(np.sum((xN[:nq] - qT) ** 2) + np.sum(xN[nq:] ** 2)))
    print(f"Crocoddyl {crocoddyl.__version__} FDDP, ur5 joint reach q0 -> q0 + {DQ.tolist()} in {T:g} s, N = {N}:")
    print(f"  solve time {best * 1e3:.1f} ms (best of {args.repeats}), {it} iterations, "
          f"final joint error {err:.2e} [rad, rad/s]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
