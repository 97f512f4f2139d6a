"""Refinement's variational equations on knots in C (synergy_pin.compiled.variational) against their numpy form.

The numpy form (``solver.sensitivities._propagate``: each interval's affine RK4 map, chained; and
``interpolate_knots``) is the slow reference; the kernels must agree to round-off on random systems of the
shapes refinement gives them, on one thread and several, and refinement must give the same answers with
them as without. Where they cannot be had (the pinocchio engine, no compiler) the numpy form is used.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin import compiled
from synergy_pin.solver import sensitivities as sens

from helpers import own_compiled_cache

pytest.importorskip("casadi", reason="the compiled route needs CasADi: pip install -e '.[fast]'")

from synergy_pin.compiled import codegen, variational  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def own_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    yield from own_compiled_cache(tmp_path_factory, "variational-cache")


def _system(M: int, J: int, nv: int, K: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    L = rng.normal(0.0, 5.0, (M, J, nv, 2 * nv))
    Bk = rng.normal(0.0, 1.0, (M, J, nv, K))
    Bm = rng.normal(0.0, 1.0, (M, J - 1, nv, K))
    H = rng.uniform(0.01, 0.06, J - 1)
    return L, Bk, Bm, H


@pytest.mark.parametrize(("M", "J", "nv", "K", "threads"), [(1, 21, 6, 16, 1), (25, 21, 6, 16, 2), (9, 2, 1, 1, 2),
                                                             (3, 51, 7, 21, 1), (13, 11, 2, 40, 2)])
def test_propagation_matches_numpy(M: int, J: int, nv: int, K: int, threads: int) -> None:
    lib = compiled.variational_runner(sp.Robot.load("planar_arm_2dof"))
    assert lib is not None
    L, Bk, Bm, H = _system(M, J, nv, K, seed=M + J)
    got = lib.propagate(L, Bk, Bm, H, threads)
    ref = sens._propagate(L, Bk, Bm, H)
    assert got.shape == ref.shape == (M, J, 2 * nv, K)
    np.testing.assert_array_equal(got[:, 0], 0.0)  # at rest at the first knot
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * float(np.max(np.abs(ref))))


@pytest.mark.parametrize(("n_steps", "knots"), [(100, 20), (100, 7), (37, 5), (10, 10), (1, 1)])
def test_interpolation_matches_numpy(n_steps: int, knots: int) -> None:
    lib = compiled.variational_runner(sp.Robot.load("planar_arm_2dof"))
    assert lib is not None
    kn = sens.knot_grid(n_steps, knots)
    rng = np.random.default_rng(n_steps)
    S = rng.normal(size=(4, kn.shape[0], 6, 5))  # nv = 3, K = 5
    j, w, _ = sens._weights(kn, n_steps)
    Sq, Sv = lib.interpolate(S, j, w)
    for m in range(4):
        ref = sens.interpolate_knots(S[m], kn, n_steps)  # (N+1, 2nv, K)
        np.testing.assert_allclose(Sq[m], ref[:, :3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(Sv[m], ref[:, 3:], rtol=0, atol=1e-15)


def test_shapes_are_checked() -> None:
    lib = compiled.variational_runner(sp.Robot.load("planar_arm_2dof"))
    assert lib is not None
    L, Bk, Bm, H = _system(2, 5, 2, 3, seed=0)
    with pytest.raises(ValueError, match="inconsistent shapes"):
        lib.propagate(L, Bk, Bm[:, :-1], H)
    with pytest.raises(ValueError, match="inconsistent knots"):
        lib.interpolate(np.zeros((2, 5, 4, 3)), np.array([0, 4]), np.array([0.0, 1.0]))


def test_pinocchio_engine_and_no_compiler_keep_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = sp.Robot.load("planar_arm_2dof")
    with compiled.pinned("pinocchio"):
        assert compiled.variational_runner(robot) is None

    def no_compiler(*args: object, **kwargs: object) -> None:
        raise codegen.CompileError("no C compiler 'cc' on PATH")

    monkeypatch.setattr(compiled, "_VARIATIONAL", [])
    monkeypatch.setattr(variational, "build_variational", no_compiler)
    assert compiled.variational_runner(robot) is None
    phi = sp.signals.lowpass_random(robot, 3, n_steps=100, seed=0).torques
    u = np.full((1, 3), 0.4) @ phi.reshape(3, -1)
    u = u.reshape(1, 101, robot.nv)
    sim = sp.simulate(robot, u, robot.q0, 1.0)
    (model,) = sens.model_sensitivities(robot, phi, sim.q, sim.v, u, 1.0, 100)  # the numpy form
    assert model is not None and np.all(np.isfinite(model[0]))


def test_refinement_agrees_with_and_without_the_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    """Refined ur5 reaches take the same steps and land alike with the compiled kernels and with numpy's."""
    robot = sp.Robot.load("ur5")
    assert compiled.variational_runner(robot) is not None
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 8, n_steps=100, seed=0))
    targets, _ = sp.tasks.reach_targets(robot, 3, seed=5)
    fast = full.solve_many(ee_targets=targets, refine=True)
    monkeypatch.setattr(sens, "variational_runner", lambda robot: None)
    slow = full.solve_many(ee_targets=targets, refine=True)
    for a, b in zip(fast, slow):
        assert a.landed and b.landed and a.iterations == b.iterations
        np.testing.assert_allclose(a.beta, b.beta, rtol=0, atol=1e-4 * float(np.max(np.abs(b.beta))))  # to the 1 µm it stops at
