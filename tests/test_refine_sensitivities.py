"""Refinement's linear model: the variational equations on coarse knots against finite differences, and what it saves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import synergy_pin as sp
import urdf_factory as uf
from synergy_pin import signals
from synergy_pin.exceptions import InvalidInputError
from synergy_pin.kinematics import ee_positions
from synergy_pin.robot import MODELS_DIR
from synergy_pin.solver import SolveOptions
from synergy_pin.solver import refine as refine_module
from synergy_pin.solver import sensitivities as sens
from synergy_pin.solver.kernels import combine
from synergy_pin.synthesis import workspace_grid


def _fd(robot: sp.Robot, phi: np.ndarray, beta: np.ndarray, u_extra: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Central finite differences of the whole simulated path: ∂q/∂β, ∂q̇/∂β (N+1, nv, K)."""
    K = phi.shape[0]
    eps = 1e-6 * max(1.0, float(np.abs(beta).max()))
    up = combine(beta[None] + eps * np.eye(K), phi) + u_extra
    dn = combine(beta[None] - eps * np.eye(K), phi) + u_extra
    sp_, sn = sp.simulate(robot, up, robot.q0, T), sp.simulate(robot, dn, robot.q0, T)
    return ((sp_.q - sn.q) / (2 * eps)).transpose(1, 2, 0), ((sp_.v - sn.v) / (2 * eps)).transpose(1, 2, 0)


@pytest.fixture(scope="module")
def damped(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    """The bundled planar arm with URDF damping 0.1 N·m·s/rad on both joints (the model carries the -B v term)."""
    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
    path = tmp_path_factory.mktemp("arm") / "damped2.urdf"
    path.write_text(text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/>\n    <dynamics damping="0.1"/>'))
    robot = sp.Robot.load(str(path), q0=sp.Robot.load("planar_arm_2dof").q0)
    assert robot.has_damping
    return robot


@pytest.fixture(scope="module")
def stiff(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    """A vertical 3-link arm near upright with damping 0.05 on light links: damping rates of ~85 1/s."""
    return sp.Robot.load(str(uf.inverted_arm(tmp_path_factory.mktemp("arm"), "stiff3", damping=0.05)))


@pytest.mark.parametrize("which", ["planar", "damped"])
def test_coarse_sensitivities_match_finite_differences(which: str, arm: sp.Robot, damped: sp.Robot) -> None:
    robot = arm if which == "planar" else damped
    rng = np.random.default_rng(0)
    sig = signals.lowpass_random(robot, 4, n_steps=200, seed=1)
    phi = sig.torques
    K, n1, nv = phi.shape
    N, T = n1 - 1, 1.0
    beta = rng.uniform(0.2, 0.6, K)
    tonic = 0.3 * phi[0] + 0.1  # an offset outside the mix: the model linearises about the total torque
    u = combine(beta[None], phi) + tonic  # (1, N+1, nv)
    sim = sp.simulate(robot, u, robot.q0, T)
    fq, fv = _fd(robot, phi, beta, tonic, T)
    errs = {}
    for knots in (20, 100):
        kn = sens.knot_grid(N, knots)
        Sqk, Svk, ok = sens.coarse_sensitivities(robot, phi, sim.q, sim.v, u, T, kn)
        assert ok.tolist() == [True]
        Sq, Sv = sens.interpolate_knots(Sqk[0], kn, N), sens.interpolate_knots(Svk[0], kn, N)
        assert Sq.shape == (n1, nv, K) and np.all(Sq[0] == 0) and np.all(Sv[0] == 0)
        errs[knots] = max(np.abs(Sq[-1] - fq[-1]).max() / np.abs(fq[-1]).max(),
                          np.abs(Sv[-1] - fv[-1]).max() / np.abs(fv[-1]).max())
        # between knots the path's sensitivities are interpolated: still close along the whole path
        assert np.abs(Sq - fq).max() <= 0.05 * np.abs(fq).max()
    assert errs[20] < 1e-2, errs  # knots every 50 ms: what refinement uses
    assert errs[100] < errs[20] / 5, errs  # and it converges as the knots get denser


def test_stiff_model_is_flagged(arm: sp.Robot, stiff: sp.Robot) -> None:
    """Knots spaced beyond the arm's time scales are refused per reach (refinement then measures), not integrated."""
    for robot, knots, flagged in ((stiff, sens.KNOTS, True), (arm, 1, True), (arm, sens.KNOTS, False)):
        phi = signals.lowpass_random(robot, 3, n_steps=100, seed=0, within_limits=False).torques
        u = combine(np.full((1, 3), 0.5), phi)
        sim = sp.simulate(robot, u, robot.q0, 1.0)
        _, _, ok = sens.coarse_sensitivities(robot, phi, sim.q, sim.v, u, 1.0, sens.knot_grid(100, knots))
        assert ok.tolist() == [not flagged], (robot.urdf_path, knots)


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    rows: list[int] = []
    real = refine_module.simulate

    def counting(robot: sp.Robot, u: np.ndarray, *args: object, **kwargs: object) -> object:
        rows.append(len(u))
        return real(robot, u, *args, **kwargs)

    monkeypatch.setattr(refine_module, "simulate", counting)
    return rows


@pytest.fixture(scope="module")
def small(arm: sp.Robot) -> sp.SynergySet:
    return sp.SynergySet.explore(arm, signals.lowpass_random(arm, 12, n_steps=100, seed=3))


def test_variational_refinement_simulates_only_its_steps(small: sp.SynergySet, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the linear model, a step costs one simulation of the reach: no K perturbed mixes."""
    targets = workspace_grid(small.robot, 49).q[::6][1:8]
    rows = _counting(monkeypatch)
    refined = small.solve_many(q_targets=targets, refine=True)
    monkeypatch.undo()
    fd_rows = _counting(monkeypatch)
    by_fd = small.solve_many(q_targets=targets, options=SolveOptions(refine=True, refine_sensitivities="finite-differences"))
    monkeypatch.undo()
    K = small.n_synergies
    assert all(r.err_forward_ee < 1e-6 for r in refined)
    steps = sum(r.iterations for r in refined)
    assert sum(rows) == steps, (rows, steps)  # every simulation is a step's; none measures a Jacobian
    assert sum(fd_rows) >= len(by_fd) * K  # the finite differences' first Jacobian alone costs K per reach
    for a, b in zip(refined, by_fd):  # both land the same reaches
        assert a.err_forward_ee < 1e-6 and b.err_forward_ee < 1e-6


def test_refinement_falls_back_to_finite_differences_where_the_model_is_stiff(
    small: sp.SynergySet, monkeypatch: pytest.MonkeyPatch
) -> None:
    targets = workspace_grid(small.robot, 49).q[::6][1:4]
    monkeypatch.setattr(sens, "STIFF", 0.0)  # every reach's model is flagged stiff
    rows = _counting(monkeypatch)
    refined = small.solve_many(q_targets=targets, refine=True)
    monkeypatch.undo()
    assert all(r.err_forward_ee < 1e-6 for r in refined)
    assert sum(rows) >= len(refined) * small.n_synergies  # measured by finite differences instead


def _rho_max(robot: sp.Robot, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> float:
    """The largest bound on the linearised dynamics' spectral radius along paths (M, N+1, nv), as coarse_sensitivities
    takes it, over every sample."""
    from synergy_pin.control.linearization import aba_jacobians

    Aq, Av, _ = aba_jacobians(robot, q, v, u, np.arange(q.shape[1]))
    return float(np.max(np.sqrt(np.abs(Aq).sum(axis=-1).max(axis=-1)) + np.abs(Av).sum(axis=-1).max(axis=-1)))


def test_a_reach_too_fast_for_the_default_knots_takes_a_finer_grid_not_finite_differences(
    small: sp.SynergySet, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A reach whose model is flagged stiff on the default knots (as panda's light wrist is) is modelled on the
    first finer grid that resolves it, with no simulation spent measuring its Jacobian; the model there agrees
    with finite differences. Here STIFF is lowered until the default knots are 2.5 times too coarse."""
    robot, phi = small.robot, small.phi
    targets = workspace_grid(robot, 49).q[::6][1:4]
    opened = small.solve_many(q_targets=targets, verify=True)
    q = np.concatenate([o.forward.q for o in opened])  # each forward is one signal: (1, N+1, nv)
    v = np.concatenate([o.forward.v for o in opened])
    u = np.stack([o.torques_applied for o in opened])
    H = small.duration / sens.KNOTS
    monkeypatch.setattr(sens, "STIFF", H * _rho_max(robot, q, v, u) / 2.5)
    grids: list[int] = []
    real = sens.coarse_sensitivities

    def recording(*args: object, **kwargs: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        grids.append(len(args[-1]))  # type: ignore[arg-type]
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(sens, "coarse_sensitivities", recording)
    models = sens.model_sensitivities(robot, phi, q, v, u, small.duration, 100)
    assert all(m is not None for m in models) and grids[0] == sens.KNOTS + 1 and max(grids) > sens.KNOTS + 1, grids
    for o, m in zip(opened, models):
        assert m is not None
        Sq_fd, _ = _fd(robot, phi, o.beta, o.torques_applied - combine(o.beta[None], phi)[0], small.duration)
        assert np.max(np.abs(m[0] - Sq_fd)) < 2e-2 * np.max(np.abs(Sq_fd))
    rows = _counting(monkeypatch)
    refined = small.solve_many(q_targets=targets, refine=True)
    assert all(r.err_forward_ee < 1e-6 for r in refined)
    assert sum(rows) == sum(r.iterations for r in refined), rows  # every simulation is a step's: none measures


def test_refinement_falls_back_when_a_modelled_step_fails(small: sp.SynergySet, monkeypatch: pytest.MonkeyPatch) -> None:
    """A wrong model (here: sensitivities scaled by -1) cannot stop a reach from landing: its failed step sends the
    reach to finite differences, and the best iterate is kept."""
    real = sens.coarse_sensitivities

    def wrong(*args: object, **kwargs: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Sq, Sv, ok = real(*args, **kwargs)  # type: ignore[arg-type]
        return -Sq, -Sv, ok

    monkeypatch.setattr(sens, "coarse_sensitivities", wrong)
    targets = workspace_grid(small.robot, 49).q[::6][1:4]
    opened = small.solve_many(q_targets=targets, verify=True)
    refined = small.solve_many(q_targets=targets, refine=True)
    for o, r in zip(opened, refined):
        assert r.err_forward_ee < 1e-6 and r.err_forward_ee <= o.err_forward_ee


def test_variational_refinement_lands_hand_targets_with_joint_limits(random_set: sp.SynergySet) -> None:
    p0 = ee_positions(random_set.robot, random_set.q0)
    targets = p0[None] + np.array([[0.1, 0.05, 0.0], [-0.08, 0.1, 0.0]])
    for sol in random_set.solve_many(ee_targets=targets, refine=True):
        assert sol.hand_error < 1e-6 and sol.hand_speed < 1e-5 and sol.within_limits
        assert sol.landed


def test_unknown_sensitivities_are_refused() -> None:
    with pytest.raises(InvalidInputError, match="finite-differences"):
        SolveOptions(refine_sensitivities="adjoint")
    assert SolveOptions().refine_sensitivities == "variational"


def test_knot_grid_ends_on_the_last_sample() -> None:
    assert sens.knot_grid(100).tolist() == list(range(0, 101, 5))
    assert sens.knot_grid(7).tolist() == list(range(8))
    kn = sens.knot_grid(1000, 7)
    assert kn[0] == 0 and kn[-1] == 1000 and np.all(np.diff(kn) > 0)


def test_gram_is_computed_once_per_synergies(small: sp.SynergySet) -> None:
    g1 = refine_module._gram(small.phi, small.duration)
    assert refine_module._gram(small.phi, small.duration) is g1
    assert refine_module._gram(small.phi.copy(), small.duration) is not g1
    np.testing.assert_allclose(refine_module._gram(small.phi.copy(), small.duration), g1)
    assert not g1.flags.writeable


def test_hand_at_rest_scale_is_kept_per_end_posture(random_set: sp.SynergySet, tmp_path: Path) -> None:
    """The rest residual's ℓ is recomputed when the end posture or the robot changes, and reused otherwise."""
    from synergy_pin.tasks.conditions import HandAtRest, _hand_scale

    robot = random_set.robot
    c = HandAtRest(n=-1, target=np.zeros(robot.nv))
    q = np.zeros((1, 5, robot.nv))
    v = np.ones((1, 5, robot.nv))
    qa, qb = robot.q0, robot.q0 + 0.3
    ra = c.residual(robot, q, v, qa)
    np.testing.assert_allclose(ra, _hand_scale(robot, qa) * v[:, -1])
    np.testing.assert_allclose(c.residual(robot, q, v, qb), _hand_scale(robot, qb) * v[:, -1])
    np.testing.assert_allclose(c.residual(robot, q, v, qa), ra)
