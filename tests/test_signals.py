from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

import synergy_pin as sp
from synergy_pin import signals
from synergy_pin.kinematics import ee_positions


def test_minimum_jerk_follows_straight_minimum_jerk_paths(arm: sp.Robot, minjerk_signals: signals.Signals) -> None:
    sig = minjerk_signals
    assert sig.torques.shape == (100, 1001, 2) and sig.kind == "minimum-jerk"
    # The response to each actuation is the planned path (D and simulate are inverses):
    traj = sp.simulate(arm, sig.torques[:10])
    p = ee_positions(arm, traj.q)
    p0 = ee_positions(arm, arm.q0)
    s, _, _ = signals.minimum_jerk_profile(traj.t, 1.0)
    planned = p0 + s[None, :, None] * (sig.targets[:10] - p0)[:, None, :]
    assert np.max(np.abs(p - planned)) < 1e-6
    # inside the joint limits, at rest at the end, and spread over the workspace
    assert np.all((traj.q >= arm.lower - 1e-9) & (traj.q <= arm.upper + 1e-9))
    assert np.max(np.abs(traj.v[:, -1])) < 1e-5
    spread = sig.targets.max(0) - sig.targets.min(0)
    assert spread[0] > 0.5 and spread[1] > 0.5


def test_minimum_jerk_is_seeded(arm: sp.Robot, minjerk_signals: signals.Signals) -> None:
    again = signals.minimum_jerk(arm, 100, seed=0)
    np.testing.assert_array_equal(again.torques, minjerk_signals.torques)
    other = signals.minimum_jerk(arm, 10, seed=1)
    assert not np.allclose(other.targets, minjerk_signals.targets[:10])


def test_lowpass_random_spectrum_amplitude_and_limits(arm: sp.Robot) -> None:
    sig = signals.lowpass_random(arm, 30, seed=5, cutoff=2.0)
    u = sig.torques
    amp = np.array(sig.params["amplitude"])
    np.testing.assert_allclose(np.max(np.abs(u), axis=1), np.broadcast_to(amp, (30, 2)), rtol=1e-12)
    f, pxx = welch(u, fs=1000.0, axis=1, nperseg=1001)
    low = pxx[:, f <= 2.0].sum()
    high = pxx[:, f >= 10.0].sum()
    assert high < 1e-4 * low
    traj = sp.simulate(arm, u)
    assert np.all((traj.q >= arm.lower) & (traj.q <= arm.upper))
    again = signals.lowpass_random(arm, 30, seed=5, cutoff=2.0)
    np.testing.assert_array_equal(again.torques, u)
    assert not np.allclose(signals.lowpass_random(arm, 30, seed=6).torques, u)


def test_lowpass_random_explicit_amplitude_and_bad_parameters(arm: sp.Robot) -> None:
    sig = signals.lowpass_random(arm, 4, amplitude=[0.1, 0.05], within_limits=False)
    np.testing.assert_allclose(np.max(np.abs(sig.torques), axis=1), [[0.1, 0.05]] * 4)
    with pytest.raises(sp.InvalidInputError, match="Nyquist"):
        signals.lowpass_random(arm, 4, cutoff=600.0)
    with pytest.raises(sp.InvalidInputError, match="amplitude"):
        signals.lowpass_random(arm, 4, amplitude=-1.0)
    with pytest.raises(sp.InvalidInputError, match="number of signals"):
        signals.lowpass_random(arm, 0)
    with pytest.raises(sp.InvalidInputError, match="duration"):
        signals.minimum_jerk(arm, 3, duration=0)
    with pytest.raises(sp.InvalidInputError, match="n_steps"):
        signals.minimum_jerk(arm, 3, n_steps=1)


def test_signals_from_file(arm: sp.Robot, tmp_path: Path) -> None:
    good = tmp_path / "u.npy"
    arr = np.random.default_rng(0).normal(size=(4, 51, 2)) * 0.01
    np.save(good, arr)
    sig = signals.from_file(arm, good, duration=0.5)
    np.testing.assert_array_equal(sig.torques, arr)
    assert sig.n_steps == 50 and sig.duration == 0.5
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.zeros((4, 51, 3)))
    with pytest.raises(sp.InvalidInputError, match=r"expected \(K, N\+1, 2\)"):
        signals.from_file(arm, wrong)
    nan = tmp_path / "nan.npy"
    arr[0, 0, 0] = np.nan
    np.save(nan, arr)
    with pytest.raises(sp.InvalidInputError, match="NaN"):
        signals.from_file(arm, nan)
    pickled = tmp_path / "obj.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(sp.InvalidInputError, match="not a readable"):
        signals.from_file(arm, pickled)
    empty = tmp_path / "empty.npy"
    np.save(empty, np.zeros((0, 51, 2)))
    with pytest.raises(sp.InvalidInputError, match="no signals"):
        signals.from_file(arm, empty)
    with pytest.raises(sp.InvalidInputError, match="does not exist"):
        signals.from_file(arm, tmp_path / "missing.npy")
