from __future__ import annotations

import pytest

import synergy_pin as sp
from synergy_pin import signals
from synergy_pin.synergies import SynergySet


@pytest.fixture(scope="session")
def arm() -> sp.Robot:
    return sp.Robot.load("planar_arm_2dof")


@pytest.fixture(scope="session")
def random_set(arm: sp.Robot) -> SynergySet:
    return SynergySet.explore(arm, signals.lowpass_random(arm, 90, seed=0))


@pytest.fixture(scope="session")
def minjerk_signals(arm: sp.Robot) -> signals.Signals:
    return signals.minimum_jerk(arm, 100, seed=0)


@pytest.fixture(scope="session")
def minjerk_set(arm: sp.Robot, minjerk_signals: signals.Signals) -> SynergySet:
    return SynergySet.explore(arm, minjerk_signals)


@pytest.fixture(scope="session")
def arm3() -> sp.Robot:
    return sp.Robot.load("planar_arm_3dof")


@pytest.fixture(scope="session")
def set3(arm3: sp.Robot) -> SynergySet:
    """A small reduced set on the redundant 3-DOF planar arm (30 minimum-jerk signals, 10 synergies)."""
    from synergy_pin.synthesis import develop

    full = SynergySet.explore(arm3, signals.minimum_jerk(arm3, 30, n_steps=300, seed=0))
    return develop(full, target_error=1e-3, max_synergies=10, grid_size=100, seed=0).synergies
