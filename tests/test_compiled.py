"""The compiled RK4 engine (synergy_pin.compiled) against Pinocchio's engine and the slow twin of tests/reference.py.

Libraries are built into a cache folder of this module's own, so every run
compiles (a fraction of a second for the small arms, ~1-2 s for ur5 and z1).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin import compiled, signals
from synergy_pin.exceptions import InvalidInputError, SimulationError, SynergyPinWarning

import reference
from helpers import odd_model, own_compiled_cache
from urdf_factory import serial_arm

pytest.importorskip("casadi", reason="the compiled engine needs CasADi: pip install -e '.[fast]'")

from synergy_pin.compiled import codegen, model, symbolic  # noqa: E402  (needs casadi)

T, N = 0.3, 200


@pytest.fixture(scope="module", autouse=True)
def own_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    yield from own_compiled_cache(tmp_path_factory, "compiled-cache")


def _signals(robot: sp.Robot, k: int = 4, seed: int = 1, n: int = N) -> np.ndarray:
    return signals.lowpass_random(robot, k, duration=T, n_steps=n, seed=seed, within_limits=False).torques


def _load(source: str | Path, **kw: object) -> sp.Robot:
    """A robot, without the start-posture and friction notices of the test arms (not what is tested here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SynergyPinWarning)
        return sp.Robot.load(str(source), **kw)  # type: ignore[arg-type]


def _used(robot: sp.Robot) -> str:
    return compiled.engine_status(robot, "compiled")["used"]


# Bundled arms (continuous joints, damping) and ur5. z1's stiff damping needs 400 steps over 0.3 s for RK4
# (with fewer, simulate integrates the damping exponentially, which is always Pinocchio's).
@pytest.mark.parametrize("name", ["planar_arm_2dof", "planar_arm_3dof", "double_pendulum_continuous", "ur5", "z1"])
def test_compiled_matches_pinocchio_engine_and_naive_twin(name: str) -> None:
    robot = _load(name)
    n = 400 if name == "z1" else N
    u = _signals(robot, n=n)
    assert sp.dynamics.integration_method(robot, robot.q0, T, n) == "rk4"
    fast = sp.simulate(robot, u, duration=T, engine="compiled")
    assert _used(robot) == "compiled"
    ref = sp.simulate(robot, u, duration=T, engine="pinocchio")
    for x, y in ((fast.q, ref.q), (fast.v, ref.v), (fast.a, ref.a)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(y)))))
    slow = reference.naive_rk4(robot, u[:2], robot.q0, T)
    np.testing.assert_allclose(fast.q[:2], slow, rtol=0, atol=1e-10 * max(1.0, float(np.max(np.abs(slow)))))
    # D of the compiled trajectory gives the torques back: its accelerations are ABA's at the samples
    tau = sp.inverse_dynamics(robot, fast.q, fast.v, fast.a)
    np.testing.assert_allclose(tau, u, rtol=0, atol=1e-9 * float(np.max(np.abs(u))))


def test_damping_start_velocity_and_threads(tmp_path: Path) -> None:
    robot = _load(serial_arm(tmp_path, "damped", damping=0.3), n_threads=1)
    assert robot.has_damping
    u = _signals(robot, k=6)
    v0 = np.random.default_rng(0).uniform(-1, 1, (6, robot.nv))
    one = sp.simulate(robot, u, duration=T, v0=v0, engine="compiled")
    ref = sp.simulate(robot, u, duration=T, v0=v0, engine="pinocchio")
    np.testing.assert_allclose(one.q, ref.q, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(ref.q)))))
    two = sp.simulate(robot.with_threads(2), u, duration=T, v0=v0, engine="compiled")
    assert np.array_equal(one.q, two.q) and np.array_equal(one.a, two.a)  # signals are independent: same bits


def test_symbolic_aba_matches_pinocchio_on_odd_joints() -> None:
    m = odd_model()
    specs = model.joint_specs(m)
    assert [s.kind for s in specs] == ["revolute", "prismatic", "revolute", "prismatic", "revolute", "revolute"]
    f = symbolic.aba_function(specs, np.array(m.gravity.linear))
    chart = sp.robot.JointChart.of(m)
    data = m.createData()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v, tau = (rng.uniform(-2, 2, m.nv) for _ in range(3))
        ref = pin.aba(m, data, chart.to_pinocchio(q), v, tau - m.damping * v)
        np.testing.assert_allclose(np.array(f(q, v, tau)).ravel(), ref, rtol=1e-12, atol=1e-12)


def test_unsupported_joints_are_named() -> None:
    m = pin.Model()
    m.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(model.UnsupportedModel, match="'ball' is a JointModelSpherical"):
        model.joint_specs(m)


def test_called_stages_match_inlined(monkeypatch: pytest.MonkeyPatch) -> None:
    """Arms above INLINE_MAX_OPS get a step that calls the ABA four times: same numbers to round-off."""
    robot = sp.Robot.load("planar_arm_3dof")
    u = _signals(robot)
    inlined = sp.simulate(robot, u, duration=T, engine="compiled")
    monkeypatch.setattr(codegen, "INLINE_MAX_OPS", 0)  # enters the cache key: a second library
    other = sp.Robot.load("planar_arm_3dof")
    called = sp.simulate(other, u, duration=T, engine="compiled")
    assert compiled.engine_status(other, "compiled")["library"] != compiled.engine_status(robot, "compiled")["library"]
    np.testing.assert_allclose(called.q, inlined.q, rtol=0, atol=1e-13)


def test_cache_is_reused_and_rebuilt_when_broken(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(tmp_path / "cache"))
    robot = sp.Robot.load("planar_arm_2dof")
    specs, g = model.joint_specs(robot.model), np.array(robot.model.gravity.linear)
    first = codegen.build(specs, g, name="planar_arm_2dof")
    assert first.compile_seconds is not None and first.path.parent == tmp_path / "cache"
    again = codegen.build(specs, g, name="planar_arm_2dof")
    assert again.compile_seconds is None and again.path == first.path
    heavier = serial_arm(tmp_path, "a", masses=(1.0, 2.0, 1.5, 0.5))
    lighter = serial_arm(tmp_path, "b", masses=(1.0, 2.0, 1.5, 0.4))
    keys = {codegen.model_key(model.joint_specs(_load(p).model), g, codegen.BuildOptions.from_env())
            for p in (heavier, lighter)}
    assert len(keys) == 2  # a mass is part of the key
    broken = tmp_path / "broken"
    broken.mkdir()
    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(broken))
    codegen.library_path("planar_arm_2dof", first.key).write_bytes(b"not a library")
    rebuilt = codegen.build(specs, g, name="planar_arm_2dof")
    assert rebuilt.compile_seconds is not None


def test_falls_back_with_one_notice_without_a_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    u = _signals(sp.Robot.load("planar_arm_2dof"), k=2)
    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(tmp_path / "empty"))
    monkeypatch.setenv("SYNERGY_PIN_CC", str(tmp_path / "no-such-cc"))
    robot = sp.Robot.load("planar_arm_2dof")
    with pytest.warns(SynergyPinWarning, match="compiled RK4 engine is unavailable .*no C compiler") as rec:
        got = sp.simulate(robot, u, duration=T, engine="compiled")
        sp.simulate(robot, u, duration=T, engine="compiled")
    assert sum("compiled RK4" in str(w.message) for w in rec) == 1  # once per robot and reason
    assert np.array_equal(got.q, sp.simulate(robot, u, duration=T, engine="pinocchio").q)


def test_arm_too_large_to_compile_falls_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SYNERGY_PIN_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "MAX_OPS", 10)
    robot = _load(serial_arm(tmp_path, "big", masses=(1.0, 2.0, 1.5, 0.7)))  # a model no other test compiles
    with pytest.warns(SynergyPinWarning, match="operations, more than the 10 worth compiling"):
        sp.simulate(robot, np.zeros((1, N + 1, robot.nv)), duration=T, engine="compiled")
    assert compiled.engine_status(robot, "compiled")["used"] == "pinocchio"


def test_auto_without_casadi_is_silent_and_compiled_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(compiled, "casadi_installed", lambda: False)
    robot = sp.Robot.load("planar_arm_2dof")
    u = _signals(robot, k=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sp.simulate(robot, u, duration=T)  # auto: the default install, no notice
    assert compiled.engine_status(robot)["used"] == "pinocchio"
    with pytest.warns(SynergyPinWarning, match=r"CasADi is not installed \(pip install 'synergy-pin\[fast\]'\)"):
        sp.simulate(robot, u, duration=T, engine="compiled")


def test_engine_choice_order_and_bad_names(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = sp.Robot.load("planar_arm_2dof")
    assert compiled.requested_engine(None, robot) == "auto"
    monkeypatch.setenv("SYNERGY_PIN_ENGINE", "pinocchio")
    assert compiled.requested_engine(None, robot) == "pinocchio"
    assert compiled.requested_engine(None, robot.with_engine("compiled")) == "compiled"
    assert compiled.requested_engine("auto", robot.with_engine("compiled")) == "auto"
    with compiled.pinned("pinocchio"):
        assert compiled.requested_engine(None, robot.with_engine("compiled")) == "pinocchio"
        import os

        assert os.environ["SYNERGY_PIN_ENGINE"] == "pinocchio"
    monkeypatch.setenv("SYNERGY_PIN_ENGINE", "compield")
    with pytest.raises(InvalidInputError, match=r"\$SYNERGY_PIN_ENGINE is 'compield', not an engine; choose one of"):
        sp.simulate(robot, _signals(robot, k=1), duration=T)
    with pytest.raises(InvalidInputError, match="engine is 'fast'"):
        robot.with_engine("fast")


def test_divergence_is_reported(tmp_path: Path) -> None:
    robot = sp.Robot.load("planar_arm_2dof")
    u = np.full((2, 51, robot.nv), 1e12)
    with pytest.raises(SimulationError, match="diverged"):
        sp.simulate(robot, u, duration=1.0, engine="compiled")


def test_the_papers_reproduction_never_uses_the_compiled_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    from synergy_pin.paper import reproduce
    from synergy_pin.compiled import engine

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the compiled engine ran inside the paper's reproduction")

    monkeypatch.setenv("SYNERGY_PIN_ENGINE", "compiled")
    monkeypatch.setattr(engine, "rk4_rollout", refuse)
    reproduce.table1(None, n_minimum_jerk=6, n_random=6, n_targets=2, n_steps=100)
    robot = sp.Robot.load("planar_arm_2dof")
    with pytest.raises(AssertionError, match="compiled engine ran"):
        sp.simulate(robot, _signals(robot, k=1), duration=T)


def test_a_forked_child_simulates_with_threads_of_its_own() -> None:
    """The thread pool of a parent is not the child's: after a fork the child starts its own threads."""
    import multiprocessing as mp

    robot = sp.Robot.load("planar_arm_2dof", n_threads=2)
    u = _signals(robot, k=8)
    parent = sp.simulate(robot, u, duration=T, engine="compiled")  # the parent's pool exists now
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        child = pool.apply_async(_final_q, (robot, u)).get(timeout=20)
    assert np.array_equal(child, parent.q[:, -1])


def _final_q(robot: sp.Robot, u: np.ndarray) -> np.ndarray:
    return sp.simulate(robot, u, duration=T, engine="compiled").q[:, -1]


def test_symbolic_rnea_matches_pinocchio_on_odd_joints() -> None:
    """D = RNEA + damping, armature included, on prismatic and unaligned joints under rotated placements."""
    m = odd_model()
    f = symbolic.rnea_function(model.joint_specs(m), np.array(m.gravity.linear))
    chart = sp.robot.JointChart.of(m)
    data = m.createData()
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, v, a = (rng.uniform(-2, 2, m.nv) for _ in range(3))
        ref = pin.rnea(m, data, chart.to_pinocchio(q), v, a) + m.damping * v
        np.testing.assert_allclose(np.array(f(q, v, a)).ravel(), ref, rtol=1e-12, atol=1e-12)


# continuous joints (the planar arms, the double pendulum), stiff damping (z1), a 6-joint industrial arm
@pytest.mark.parametrize("name", ["planar_arm_2dof", "double_pendulum_continuous", "ur5", "z1"])
def test_inverse_dynamics_compiled_matches_pinocchio(name: str) -> None:
    robot = _load(name)
    rng = np.random.default_rng(6)
    lo, hi = robot.finite_limits()
    q = lo + (hi - lo) * rng.random((7, 31, robot.nv))
    v, a = rng.uniform(-3, 3, (2,) + q.shape)
    assert compiled.rnea_runner(robot) is not None
    fast = sp.inverse_dynamics(robot, q, v, a)
    with compiled.pinned("pinocchio"):
        assert compiled.rnea_runner(robot) is None
        ref = sp.inverse_dynamics(robot, q, v, a)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(ref)))))
    # one sample, and many samples split over threads: the same numbers
    np.testing.assert_array_equal(sp.inverse_dynamics(robot, q[0, :1], v[0, :1], a[0, :1]), fast[0, :1])
    from synergy_pin.compiled import engine

    lib = compiled._state(robot).lib
    flat = [np.ascontiguousarray(x.reshape(-1, robot.nv)) for x in (q, v, a)]
    big = [np.repeat(x, 2 * engine.RNEA_CHUNK // x.shape[0] + 1, axis=0) for x in flat]
    one, two = engine.rnea(lib, *big, n_threads=1), engine.rnea(lib, *big, n_threads=2)
    assert np.array_equal(one, two)
