"""Saved synergy sets: round trip, atomic writes, corrupt files, other bodies."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin.robot import MODELS_DIR
from synergy_pin.storage import read_metadata
from synergy_pin.synergies import SynergySet
from synergy_pin.synthesis import reduce


@pytest.fixture(scope="module")
def small_set(random_set: SynergySet) -> SynergySet:
    red = reduce(random_set, np.array([[0.3, 1.0], [1.2, 1.4], [0.9, 2.2], [0.1, 0.6]]))
    return red.with_info(development={"seed": 0})


@pytest.fixture(scope="module")
def heavier(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text().replace('<mass value="1.0"/>', '<mass value="1.2"/>')
    p = Path(tmp_path_factory.mktemp("heavier")) / "heavier.urdf"
    p.write_text(text)
    return sp.Robot.load(p, end_effector="hand")


def test_round_trip_solves_exactly_as_before(small_set: SynergySet, tmp_path: Path) -> None:
    path = sp.save(small_set, tmp_path / "arm.npz")
    loaded = sp.load(path)
    np.testing.assert_array_equal(loaded.phi, small_set.phi)
    np.testing.assert_array_equal(loaded.theta.a, small_set.theta.a)
    q = np.array([[0.5, 1.2], [1.0, 1.9]])
    for a, b in zip(small_set.solve_many(q_targets=q), loaded.solve_many(q_targets=q)):
        np.testing.assert_array_equal(a.beta, b.beta)
        assert a.err_forward_ee == b.err_forward_ee
    meta = read_metadata(path)
    assert meta["format_version"] == 1
    assert meta["robot"]["fingerprint"] == small_set.robot.fingerprint
    assert meta["robot"]["source"] == "planar_arm_2dof"
    assert meta["q0"] == small_set.q0.tolist() and meta["duration"] == 1.0 and meta["n_steps"] == 1000
    assert meta["info"]["exploration"]["seed"] == 0 and len(meta["info"]["proto_tasks"]) == 4
    assert oct(os.stat(path).st_mode & 0o777) != "0o600"
    with np.load(path, allow_pickle=False) as npz:  # plain arrays, no pickles
        assert set(npz.files) >= {"phi", "theta_q", "theta_v", "theta_a", "t", "q0", "metadata"}
        json.loads(str(npz["metadata"][()]))


def test_a_failed_write_leaves_nothing_behind(small_set: SynergySet, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "arm.npz"
    sp.save(small_set, target)
    before = target.read_bytes()

    def crash(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(np, "savez", crash)
    with pytest.raises(RuntimeError, match="disk on fire"):
        sp.save(small_set, target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.npz"]


def test_corrupt_truncated_and_foreign_files(small_set: SynergySet, tmp_path: Path) -> None:
    good = sp.save(small_set, tmp_path / "good.npz").read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(sp.SynergyFileError, match="corrupt or truncated"):
        sp.load(truncated)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all" * 10)
    with pytest.raises(sp.SynergyFileError, match=r"not an \.npz \(zip\) archive"):
        sp.load(garbage)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(sp.SynergyFileError, match="not a synergy-pin synergy file"):
        sp.load(foreign)
    with pytest.raises(sp.SynergyFileError, match="does not exist"):
        sp.load(tmp_path / "missing.npz")
    # wrong shapes inside an otherwise valid file
    with np.load(tmp_path / "good.npz", allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["theta_v"] = arrays["theta_v"][:, :-1]
    bad = tmp_path / "bad_shape.npz"
    np.savez(bad, **arrays)
    with pytest.raises(sp.SynergyFileError, match="theta_v has shape"):
        sp.load(bad)


def test_another_body_is_refused_then_adapted(small_set: SynergySet, heavier: sp.Robot, tmp_path: Path) -> None:
    path = sp.save(small_set, tmp_path / "arm.npz")
    with pytest.raises(sp.FingerprintMismatchError, match="adapt=True"):
        sp.load(path, heavier)
    adapted = sp.load(path, heavier, adapt=True)
    np.testing.assert_array_equal(adapted.theta.q, small_set.theta.q)
    np.testing.assert_allclose(adapted.phi, sp.inverse_dynamics(heavier, *(getattr(small_set.theta, k) for k in "qva")))
    assert not np.allclose(adapted.phi, small_set.phi)
    assert adapted.info["adapted_from_fingerprint"] == small_set.robot.fingerprint
    # The adapted synergies drive the new body along the same responses.
    sol = adapted.solve(q_target=[0.9, 2.2])
    assert sol.err_forward < 1e-6
    # Unadapted synergies on the heavier arm miss the target.
    stale = SynergySet(heavier, small_set.phi, small_set.theta, small_set.q0, 1.0)
    assert stale.solve(q_target=[0.9, 2.2]).err_forward > 1e3 * sol.err_forward
