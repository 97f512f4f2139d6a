"""synergy-pin: motor synergies for point-to-point reaching with any URDF arm."""

from __future__ import annotations

from .dynamics import forward_dynamics, gravity_torque, inverse_dynamics, simulate
from .exceptions import (
    FingerprintMismatchError,
    InvalidInputError,
    RobotLoadError,
    SimulationError,
    SynergyFileError,
    SynergyPinError,
    UnreachableTargetError,
    UnsupportedJointError,
)
from .robot import Robot, bundled_models
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "Robot",
    "bundled_models",
    "Trajectory",
    "inverse_dynamics",
    "forward_dynamics",
    "gravity_torque",
    "simulate",
    "SynergyPinError",
    "InvalidInputError",
    "RobotLoadError",
    "SimulationError",
    "UnsupportedJointError",
    "UnreachableTargetError",
    "SynergyFileError",
    "FingerprintMismatchError",
]
