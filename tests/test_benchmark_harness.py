"""The scripts' timing harness on trivial functions, and ``scripts/benchmark.py --quick`` end to end.

No assertion here is about how fast anything runs: the harness is checked
for what it returns and in which order it times, the benchmark for running,
printing every figure and its agreement checks (fast path against the slow
reference, MuJoCo against the same zero-order hold).
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
if str(SCRIPTS) not in sys.path:
    sys.path.insert(0, str(SCRIPTS))

import timing  # noqa: E402
from timing import MAX_NUMBER, CpuMeter, Timed, Timing, time_block  # noqa: E402

FIGURES = {
    "explore_throughput", "explore_vs_naive", "explore_vs_mujoco", "minimum_jerk", "reach_kernel_minjerk",
    "explore_compiled_throughput", "explore_compiled_vs_pinocchio", "explore_compiled_vs_mujoco",
    "reach_kernel_random", "reach_solve", "reach_solve_verify", "evaluate_per_target", "batch_vs_loop",
    "develop", "grid_map", "forward_map", "subset_study",
    "refine_cost_planar_arm_2dof", "sensitivities_planar_arm_2dof", "refine_cost_ur5", "sensitivities_ur5",
    "refine_joint_ur5", "synthesis_ur5", "payback_ur5", "payback_ur5_small", "synthesis_panda", "payback_panda",
    "refine_vs_crocoddyl", "refine_vs_crocoddyl_batch",
}


def quiet(repeats: int, *, budget: float = 0.002, min_rounds: int = 2) -> Timing:
    """A harness that neither pauses between blocks nor prints."""
    return Timing(repeats, budget, min_rounds=min_rounds, park=0.0, log=None)


class FakeClock:
    """Stands in for the ``time`` module inside :mod:`timing`: time moves only when told to."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


@pytest.fixture()
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(timing, "time", fake)
    return fake


def test_harness_divides_by_calls_keeps_the_minimum_and_calibrates(clock: FakeClock) -> None:
    assert time_block(lambda: clock.sleep(0.5), 4) == pytest.approx(0.5)
    costs = iter([1.0, 5.0, 3.0, 4.0])  # warm-up, then three repeats
    items = {"varying": Timed(lambda: clock.sleep(next(costs))), "short": Timed(lambda: clock.sleep(1e-3), 0)}
    best = quiet(3, budget=0.01).run("fake", items)
    assert best["varying"] == pytest.approx(3.0)
    assert items["short"].number == 10  # budget / warm-up time
    assert best["short"] == pytest.approx(1e-3)


def test_time_block_is_seconds_per_call() -> None:
    calls = []
    t = time_block(lambda: calls.append(1), 7)
    assert len(calls) == 7
    assert 0.0 < t < 1.0 and math.isfinite(t)
    # time.sleep never returns early, so a block of sleeps cannot come out shorter than them.
    assert time_block(lambda: time.sleep(1e-3), 3) >= 1e-3


def test_timing_returns_a_minimum_per_item_and_calibrates_short_calls() -> None:
    items = {"noop": Timed(lambda: None, 0), "sleep": Timed(lambda: time.sleep(1e-3))}
    best = quiet(3).run("trivial", items)
    assert set(best) == {"noop", "sleep"}
    assert all(math.isfinite(v) and v > 0 for v in best.values())
    assert best["sleep"] >= 1e-3
    assert 1 < items["noop"].number <= MAX_NUMBER  # calibrated to the budget
    assert items["sleep"].number == 1  # explicit counts are kept


def test_timing_interleaves_and_rotates_the_items() -> None:
    order: list[str] = []
    items = {k: Timed(functools.partial(order.append, k)) for k in "abc"}
    quiet(4).run("order", items)
    assert "".join(order) == "abc" + "abc" + "bca" + "cab" + "abc"  # warm-ups, then repeats rotated


def test_timing_stops_at_the_cap_but_keeps_the_minimum_rounds() -> None:
    calls: list[int] = []
    timing = quiet(6, min_rounds=2)
    best = timing.run("capped", {"x": Timed(lambda: calls.append(1))}, cap=0.0)
    assert timing.short == {"capped": 2}
    assert len(calls) == 1 + 2  # warm-up and two repeats
    assert math.isfinite(best["x"])


def test_timing_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="repeats"):
        Timing(0, 0.1)
    with pytest.raises(ValueError, match="nothing to time"):
        quiet(1).run("empty", {})


def test_cpu_meter_reports_a_nonnegative_load_or_none() -> None:
    others = CpuMeter().others()
    assert others is None or (others >= 0.0 and math.isfinite(others))


def test_benchmark_uses_no_private_name_of_the_package() -> None:
    tree = ast.parse((SCRIPTS / "benchmark.py").read_text())
    imports = [
        n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("synergy_pin")
    ]
    private = [a.name for node in imports for a in node.names if a.name.startswith("_")]
    private += [
        node.attr for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
    ]
    assert private == []


def test_benchmark_quick_runs_and_prints_every_figure(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    env = {**os.environ, "SYNERGY_PIN_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "benchmark.py"), "--quick", "--threads", "1", "--json", str(out),
         "--crocoddyl-seconds", "ur5=5", "--crocoddyl-seconds", "panda=5"],  # Crocoddyl runs in its own environment
        capture_output=True, text=True, env=env, timeout=180, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(out.read_text())
    assert doc["settings"]["quick"] is True
    figs = doc["figures"]
    assert set(figs) == FIGURES
    for key, f in figs.items():
        assert f["label"] in proc.stdout, key
        if f["value"] is None:  # only MuJoCo, the compiled engine (CasADi, a C compiler) and Crocoddyl may be missing
            assert key.startswith(("explore_vs_mujoco", "explore_compiled", "refine_vs_crocoddyl")), key
            assert f["status"] == "SKIP", key
        else:
            assert math.isfinite(f["value"]) and f["value"] > 0, key
        assert f["status"] in (None, "SKIP")  # --quick checks no target
    checks = doc["checks"]
    assert checks["naive_vs_simulate_max_abs_final_q_rad"] < 1e-9
    assert checks["evaluate_vs_solve_max_abs_err_projection"] < 1e-9
    assert checks["reach_kernel_vs_solve_abs_err_projection"] < 1e-12
    assert checks["subsets_batched_vs_loop_max_rel"] < 1e-9
    if importlib.util.find_spec("mujoco") is None:  # the benchmark names the extra that installs it
        assert "MuJoCo is not installed; pip install -e '.[bench]' to time it" in proc.stdout
        assert figs["explore_vs_mujoco"]["note"] == "MuJoCo is not installed; pip install -e '.[bench]' to time it"
    if figs["explore_vs_mujoco"]["value"] is not None:
        assert checks["mujoco_vs_python_rk4_zoh_max_abs_final_q_rad"] < 1e-9
        assert checks["mujoco_vs_pin_mass_matrix_max_abs"] < 1e-9


def test_crocoddyl_reference_refuses_the_pair_that_segfaults() -> None:
    import crocoddyl_reference as ref  # scripts/crocoddyl_reference.py

    assert ref.check_pair("3.2.1", "4.0.0") is None
    why = ref.check_pair("3.2.1", "4.1.0")
    assert why is not None and "pin 4.1.0" in why and "pip install -e '.[crocoddyl]'" in why
    assert ref.check_pair("9.9.9", "4.1.0") is None  # a pair nobody has seen fail is tried


@pytest.mark.skipif(importlib.util.find_spec("crocoddyl") is not None, reason="crocoddyl is installed here")
def test_crocoddyl_reference_without_crocoddyl_says_what_to_install() -> None:
    proc = subprocess.run([sys.executable, str(SCRIPTS / "crocoddyl_reference.py")], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "pip install -e '.[crocoddyl]'" in proc.stderr and "Traceback" not in proc.stderr


def test_crocoddyl_reference_takes_another_arm_for_the_hand_problem_only() -> None:
    """``--robot`` names the arm of the hand reaches; the joint reach's displacement is ur5's, so asking for
    it on another arm is refused before any work, in one line, saying what to ask instead."""
    proc = subprocess.run([sys.executable, str(SCRIPTS / "crocoddyl_reference.py"), "--robot", "panda"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    assert "use --problem hand" in proc.stderr


def test_crocoddyl_reference_says_an_unknown_robot_in_one_line() -> None:
    """A wrong ``--robot`` is refused before anything else, in one line, wherever the script runs."""
    proc = subprocess.run([sys.executable, str(SCRIPTS / "crocoddyl_reference.py"), "--robot", "nosuch_arm",
                           "--problem", "hand"], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    assert "unknown robot 'nosuch_arm'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
