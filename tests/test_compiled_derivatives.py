"""The compiled Jacobians of the forward dynamics (synergy_pin.compiled.derivatives) against Pinocchio.

The slow reference is ``control.linearization.aba_jacobians`` under the pinocchio engine: one
``pin.computeABADerivatives`` per state, in a plain loop, with the damping applied as the simulation does.
The compiled library must agree to round-off on every joint kind the compiled route accepts; where it
cannot be had (the pinocchio engine, a library that disagrees, an arm too large) Pinocchio's are used; and
refinement and the feedback gains, its two users, give the same answers either way.
"""

from __future__ import annotations

import warnings
import weakref
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin import compiled
from synergy_pin.control.linearization import aba_jacobians
from synergy_pin.exceptions import SynergyPinWarning
from synergy_pin.solver import SolveOptions

from helpers import odd_model, own_compiled_cache
from urdf_factory import serial_arm

pytest.importorskip("casadi", reason="the compiled derivatives need CasADi: pip install -e '.[fast]'")

from synergy_pin.compiled import derivatives as cder  # noqa: E402  (needs casadi)
from synergy_pin.compiled import model  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def own_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    yield from own_compiled_cache(tmp_path_factory, "derivatives-cache")


def _load(source: str | Path, **kw: object) -> sp.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SynergyPinWarning)
        return sp.Robot.load(str(source), **kw)  # type: ignore[arg-type]


def _paths(robot: sp.Robot, M: int, n1: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.finite_limits()
    q = lo + (hi - lo) * rng.random((M, n1, robot.nv))
    return q, rng.uniform(-2.0, 2.0, q.shape), rng.uniform(-5.0, 5.0, q.shape)


def _assert_matches(robot: sp.Robot, seed: int = 0) -> None:
    q, v, u = _paths(robot, 3, 11, seed)
    knots = np.array([0, 3, 7, 10])
    assert compiled.derivatives_runner(robot) is not None
    got = aba_jacobians(robot, q, v, u, knots)
    with compiled.pinned("pinocchio"):  # one computeABADerivatives per state
        ref = aba_jacobians(robot, q, v, u, knots)
    for g, r in zip(got, ref):
        assert g.shape == r.shape == (3, 4, robot.nv, robot.nv)
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-10 * (1.0 + float(np.max(np.abs(r)))))
    np.testing.assert_array_equal(got[2], np.swapaxes(got[2], -1, -2))  # M⁻¹ exactly symmetric, as Pinocchio's


# planar arms with continuous joints (unwrapped angles), a 3-D industrial arm, a 7-joint arm, and a light
# arm with strong joint damping and a gripper whose mimic fingers are locked away
@pytest.mark.parametrize("name", ["planar_arm_3dof", "double_pendulum_continuous", "ur5", "panda"])
def test_matches_pinocchio_on_arms(name: str) -> None:
    _assert_matches(_load(name))


def test_matches_pinocchio_with_damping_and_gripper(tmp_path: Path) -> None:
    robot = _load(serial_arm(tmp_path, "damped", masses=(0.1, 0.1, 0.08, 0.05), damping=2.0, gripper=True))
    assert robot.has_damping
    _assert_matches(robot, seed=1)


def test_odd_joints_and_placements() -> None:
    """Prismatic and unaligned joints under rotated placements, full inertias, armature and damping."""
    m = odd_model()
    g = np.array(m.gravity.linear)
    f = cder.derivative_function(model.joint_specs(m), g)
    chart = sp.robot.JointChart.of(m)
    data = m.createData()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v, tau = rng.uniform(-2, 2, m.nv), rng.uniform(-2, 2, m.nv), rng.uniform(-3, 3, m.nv)
        dq, dv, mi = (np.array(x).reshape(m.nv, m.nv) for x in f(q, v, tau))
        pin.computeABADerivatives(m, data, chart.to_pinocchio(q), v, tau - m.damping * v)
        mi_ref = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        np.testing.assert_allclose(dq, data.ddq_dq, rtol=0, atol=1e-11)
        np.testing.assert_allclose(dv, data.ddq_dv - mi_ref * m.damping[None, :], rtol=0, atol=1e-11)
        np.testing.assert_allclose(mi, mi_ref, rtol=0, atol=1e-11)


def test_pinocchio_engine_keeps_pinocchio_derivatives() -> None:
    """The paper's reproduction pins Pinocchio: then nothing compiled is used."""
    robot = _load("planar_arm_3dof")
    assert compiled.derivatives_runner(robot) is not None
    with compiled.pinned("pinocchio"):
        assert compiled.derivatives_runner(robot) is None
    assert compiled.derivatives_runner(_load("planar_arm_3dof", engine="pinocchio")) is None


def test_shapes_are_checked() -> None:
    lib = compiled.derivatives_runner(_load("ur5"))
    assert lib is not None
    with pytest.raises(ValueError, match=r"shape \(B, 6\)"):
        lib.batch(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 5)))
    with pytest.raises(ValueError, match=r"shape \(B, 6\)"):
        lib.batch(np.zeros((3, 6)), np.zeros((2, 6)), np.zeros((3, 6)))


def test_large_batches_split_over_threads_give_the_same_numbers() -> None:
    one, two = _load("ur5", n_threads=1), _load("ur5", n_threads=2)
    q, v, u = _paths(one, 40, 21, 7)
    knots = np.arange(21)  # 840 states: several chunks on two threads
    for a, b in zip(aba_jacobians(one, q, v, u, knots), aba_jacobians(two, q, v, u, knots)):
        np.testing.assert_array_equal(a, b)


def test_a_library_that_disagrees_is_not_used(monkeypatch: pytest.MonkeyPatch) -> None:
    """The self-check at load refuses a library whose numbers differ from Pinocchio's: the Jacobians are
    then Pinocchio's, bit for bit."""
    monkeypatch.setattr(compiled, "_DER_LIBS", {})
    monkeypatch.setattr(compiled, "_DER_STATES", weakref.WeakKeyDictionary())
    monkeypatch.setattr(compiled, "SELF_CHECK_RTOL", -1.0)  # nothing can pass
    robot = _load("planar_arm_2dof")
    assert compiled.derivatives_runner(robot) is None
    q, v, u = _paths(robot, 2, 5, 2)
    knots = np.array([0, 2, 4])
    got = aba_jacobians(robot, q, v, u, knots)
    with compiled.pinned("pinocchio"):
        ref = aba_jacobians(robot, q, v, u, knots)
    for g, r in zip(got, ref):
        np.testing.assert_array_equal(g, r)


def test_an_arm_too_large_to_compile_keeps_pinocchio(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(tmp_path))  # nothing cached: the library would be generated
    monkeypatch.setattr(compiled, "_DER_LIBS", {})
    monkeypatch.setattr(compiled, "_DER_STATES", weakref.WeakKeyDictionary())
    monkeypatch.setattr(cder, "MAX_OPS", 10)
    robot = _load("planar_arm_2dof")
    with pytest.raises(model.UnsupportedModel, match="more than the 10 worth compiling"):
        cder.generate_source(model.joint_specs(robot.model), np.array(robot.model.gravity.linear), "key")
    assert compiled.derivatives_runner(robot) is None


def test_refinement_and_feedback_agree_with_and_without_them(monkeypatch: pytest.MonkeyPatch) -> None:
    """The two users of the Jacobians: refined reaches take the same steps and land the same, and the
    feedback gains are the same, whether the Jacobians are compiled or Pinocchio's (to the refinement's
    own tolerance: its steps differ by round-off, so its iterates by a fraction of the 1 µm it stops at)."""
    robot = _load("ur5")
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 8, n_steps=100, seed=0))
    targets, _ = sp.tasks.reach_targets(robot, 3, seed=5)
    options = SolveOptions(refine=True, feedback=True)
    fast = [full.solve(sp.HandReach(p), options=options) for p in targets]
    import synergy_pin.control.linearization as lin

    monkeypatch.setattr(lin, "derivatives_runner", lambda robot: None)  # Pinocchio's Jacobians from here on
    slow = [full.solve(sp.HandReach(p), options=options) for p in targets]
    for a, b in zip(fast, slow):
        assert a.landed and b.landed and a.iterations == b.iterations
        np.testing.assert_allclose(a.beta, b.beta, rtol=0, atol=1e-4 * float(np.max(np.abs(b.beta))))
        assert a.feedback is not None and b.feedback is not None
        ga, gb = a.feedback.plan.gains, b.feedback.plan.gains
        np.testing.assert_allclose(ga, gb, rtol=0, atol=1e-4 * float(np.max(np.abs(gb))))


def test_a_first_compile_says_so_on_a_terminal(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The first refinement on a new arm compiles its derivatives (seconds): on a terminal, one line says so;
    once cached, nothing is said."""
    import io
    import sys

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_DER_LIBS", {})
    monkeypatch.setattr(compiled, "_DER_STATES", weakref.WeakKeyDictionary())
    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    robot = _load("planar_arm_2dof")
    assert compiled.derivatives_runner(robot) is not None
    assert err.getvalue().count("compiling the dynamics' derivatives of planar_arm_2dof") == 1
    monkeypatch.setattr(compiled, "_DER_LIBS", {})
    monkeypatch.setattr(compiled, "_DER_STATES", weakref.WeakKeyDictionary())
    again = Terminal()
    monkeypatch.setattr(sys, "stderr", again)
    assert compiled.derivatives_runner(_load("planar_arm_2dof")) is not None
    assert "derivatives" not in again.getvalue()  # loaded from the cache
