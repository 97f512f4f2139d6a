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
