"""Reproductions of the paper's results on the bundled planar arm (edge module: prints, writes files)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import signals
from .fileio import ensure_dir, write_json
from .progress import progress, status
from .robot import Robot
from .synergies import SynergySet
from .tasks import circle_targets

__all__ = ["table1", "format_table1", "PAPER_TABLE1"]

#: Orders of magnitude of the maximum errors in the paper's Table 1.
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "minimum_jerk": {"err_interpolation_max": 1e-15, "err_projection_max": 1e-5, "err_forward_max": 1e-4},
    "random": {"err_interpolation_max": 1e-15, "err_projection_max": 1e-3, "err_forward_max": 1e-3},
}

ERROR_KEYS = ("err_interpolation", "err_projection", "err_forward", "err_forward_ee")


def _meets(value: float, order: float) -> bool:
    """True when ``value`` is of the paper's order or smaller (below 10 x order, rounded in log10)."""
    return bool(np.floor(np.log10(max(value, 1e-300)) + 0.5) <= np.log10(order))


def table1(
    out_dir: str | os.PathLike[str] | None = None,
    *,
    robot: Robot | None = None,
    seed: int = 0,
    n_minimum_jerk: int = 100,
    n_random: int = 90,
    n_targets: int = 13,
    radius: float = 0.15,
    duration: float = 1.0,
    n_steps: int = 1000,
) -> dict[str, Any]:
    """Table 1: maximum errors of the full exploration sets on 13 circle targets.

    Builds 100 minimum-jerk and 90 low-passed random signals on the planar arm,
    solves ``n_targets`` reaches to hand targets on a circle of ``radius`` [m]
    around the start hand position (T = ``duration`` s, ``n_steps`` steps) and
    returns (and, with ``out_dir``, writes to ``table1.json``) the maxima.
    """
    if out_dir is not None:
        ensure_dir(out_dir)
    robot = robot or Robot.load("planar_arm_2dof")
    targets = circle_targets(robot, n_targets, radius)
    builders = {
        "minimum_jerk": lambda: signals.minimum_jerk(robot, n_minimum_jerk, duration=duration, n_steps=n_steps, seed=seed),
        "random": lambda: signals.lowpass_random(robot, n_random, duration=duration, n_steps=n_steps, seed=seed),
    }
    result: dict[str, Any] = {
        "robot": robot.describe(),
        "settings": {
            "seed": seed,
            "n_targets": n_targets,
            "radius_m": radius,
            "duration_s": duration,
            "n_steps": n_steps,
            "q0": robot.q0.tolist(),
        },
        "targets": targets.tolist(),
        "paper_orders": PAPER_TABLE1,
    }
    for name, build in progress(builders.items(), "Table 1", total=2):
        t0 = time.perf_counter()
        sig = build()
        syn = SynergySet.explore(robot, sig)
        sols = syn.solve_many(ee_targets=targets)
        errs = {k: np.array([getattr(s, k) for s in sols]) for k in ERROR_KEYS}
        entry: dict[str, Any] = {f"{k}_max": float(v.max()) for k, v in errs.items()}
        entry.update({f"{k}_mean": float(v.mean()) for k, v in errs.items()})
        entry["n_signals"] = syn.n_synergies
        entry["exploration"] = sig.params
        entry["per_target"] = {k: v.tolist() for k, v in errs.items()}
        entry["meets_paper"] = {
            k: _meets(entry[k], order) for k, order in PAPER_TABLE1[name].items()
        }
        entry["seconds"] = time.perf_counter() - t0
        result[name] = entry
        status(f"{name}: {syn.n_synergies} signals, solved {len(sols)} reaches in {entry['seconds']:.2f} s")
    if out_dir is not None:
        write_json(Path(out_dir) / "table1.json", result)
    return result


def format_table1(result: dict[str, Any]) -> str:
    """The table as text: our maxima beside the paper's orders of magnitude."""
    rows = [
        ("I  interpolation [rad]", "err_interpolation_max"),
        ("P  projection [N·m·s^½]", "err_projection_max"),
        ("F  forward, joints [rad]", "err_forward_max"),
        ("F  forward, hand [m]", "err_forward_ee_max"),
    ]
    mj, rd = result["minimum_jerk"], result["random"]
    head = f"{'max error':<26}{'minimum jerk':>14}{'paper':>8}{'random':>14}{'paper':>8}"
    lines = [
        f"Table 1 — full exploration sets ({mj['n_signals']} minimum-jerk, {rd['n_signals']} random signals), "
        f"{len(result['targets'])} targets",
        head,
        "-" * len(head),
    ]
    for label, key in rows:
        pm = PAPER_TABLE1["minimum_jerk"].get(key)
        pr = PAPER_TABLE1["random"].get(key)
        lines.append(
            f"{label:<26}{mj[key]:>14.2e}{(f'{pm:.0e}' if pm else '—'):>8}{rd[key]:>14.2e}{(f'{pr:.0e}' if pr else '—'):>8}"
        )
    ok = all(all(e["meets_paper"].values()) for e in (mj, rd))
    lines.append("meets or beats the paper on every entry" if ok else "DOES NOT meet the paper on every entry")
    return "\n".join(lines)
