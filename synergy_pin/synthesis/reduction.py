"""*Reduction* (paper, Sec. 2.2): solve a few reaches (proto-tasks) with the full
exploration set Θ0; each solution Θ0 α becomes a dynamic response (with its
exact derivatives Θ̇0 α, Θ̈0 α) and its inverse dynamics D(Θ0 α) the synergy."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInputError
from ..robot import Robot
from ..solver import SolveOptions
from ..synergies import SynergySet
from ..tasks import HandReach
from ..trajectory import Trajectory
from ..validation import instance

__all__ = ["reduce", "adapt"]


#: Options of the many solves of error maps: errors only, closest plan inside the limits when a target cannot be met.
_EVALUATE = SolveOptions(verify=False, best_fit=True)


def reduce(
    full: SynergySet,
    proto_targets: NDArray[np.float64] | None = None,
    *,
    hand_targets: NDArray[np.float64] | None = None,
    info: dict[str, Any] | None = None,
    criterion: str = "norm",
) -> SynergySet:
    """The reduced set for P proto-tasks: joint targets ``proto_targets`` (P, nv) [rad | m],
    or hand targets ``hand_targets`` (P, 3) [m] solved in hand space. P synergies.

    Θ_k = Θ0 α_k with its exact derivatives; Φ_k = D(Θ_k). Each plan stays
    inside the joint limits; a proto-task that Θ0 cannot reach exactly within
    them gets the plan inside them that comes closest.
    """
    if (proto_targets is None) == (hand_targets is None):
        raise InvalidInputError("give exactly one of proto_targets (joint postures) / hand_targets")
    meta = dict(full.info)
    meta.update(info or {})
    if hand_targets is not None:
        hand = np.atleast_2d(np.asarray(hand_targets, dtype=float))
        batch = full.batch([HandReach(p, mode="hand") for p in hand])
        tr = full.interpolate(batch=batch, options=dataclasses.replace(_EVALUATE, criterion=criterion)).trajectory
        meta["proto_tasks"] = tr.q[:, -1].tolist()
        meta["proto_tasks_hand"] = hand.tolist()
    else:
        assert proto_targets is not None  # exactly one of the two was given (checked above)
        tr = full.interpolate(proto_targets).trajectory
        meta["proto_tasks"] = np.asarray(proto_targets, dtype=float).tolist()
    meta["n_exploration_signals"] = full.n_synergies
    return SynergySet.from_responses(full.robot, Trajectory(full.t, tr.q, tr.v, tr.a), full.q0, info=meta, tonic=full.tonic,
                                     projection=full.projection)


def adapt(syn: SynergySet, robot: Robot) -> SynergySet:
    """The set's responses Θ on a new body, Φ = D_new(Θ) (see :meth:`SynergySet.adapt`)."""
    instance("adapt()'s set", syn, SynergySet, "load one with synergy_pin.load(path)")
    return syn.adapt(robot)
