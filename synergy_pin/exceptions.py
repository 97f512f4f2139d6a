"""Every error synergy-pin raises on purpose derives from :class:`SynergyPinError`.

Messages say what was wrong and how to fix it; the command line prints them as a
single line and exits with status 2.
"""

from __future__ import annotations


class SynergyPinError(Exception):
    """Root of all synergy-pin errors."""


class InvalidInputError(SynergyPinError, ValueError):
    """An argument has the wrong shape, type, range or contains NaN/inf."""


class RobotLoadError(SynergyPinError):
    """A robot description could not be found, parsed or accepted."""


class UnsupportedJointError(RobotLoadError):
    """The model has a joint type the method cannot handle (free-flyer, spherical, ...)."""


class UnreachableTargetError(SynergyPinError, ValueError):
    """A reaching target lies outside the workspace or the joint limits."""


class SynergyFileError(SynergyPinError):
    """A synergy file is missing, truncated, corrupt or of an unknown format."""


class FingerprintMismatchError(SynergyPinError):
    """A synergy set was built for a body whose dynamics differ from the given robot."""


class SimulationError(SynergyPinError):
    """The forward simulation diverged (non-finite state)."""
