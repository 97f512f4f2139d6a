"""A stable hash of a model's dynamics, recorded in synergy files."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["dynamics_fingerprint"]


def dynamics_fingerprint(model: pin.Model) -> str:
    """SHA-256 (first 16 hex digits) of the model's dynamic parameters.

    Covers joint types, the tree (parents), joint placements, inertias, limits,
    damping and gravity, each rounded to 10 decimals so the hash is stable across
    platforms. Names and visuals are left out: they do not change ``D``.
    """

    def r(a: Any) -> list[float]:
        return (np.round(np.asarray(a, dtype=float), 10) + 0.0).ravel().tolist()

    doc: dict[str, Any] = {"joints": [], "gravity": r(model.gravity.linear)}
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        doc["joints"].append(
            {
                "type": model.joints[j].shortname(),
                "parent": int(model.parents[j]),
                "placement": r(model.jointPlacements[j].homogeneous),
                "mass": r(inertia.mass),
                "lever": r(inertia.lever),
                "inertia": r(inertia.inertia),
            }
        )
    doc["lower"] = r(model.lowerPositionLimit)
    doc["upper"] = r(model.upperPositionLimit)
    doc["damping"] = r(model.damping)
    doc["armature"] = r(model.armature)
    blob = json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
