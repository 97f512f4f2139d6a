"""Refinement's acceptance test on many paths at once (Limit.path_excess_many) against one path at a time.

Each candidate step's simulated path must not go further beyond any limit than the path it starts from;
refinement asks that of all candidates of a step in one call per limit. Each path must get the number
``path_excess`` gives it, whatever it holds: inside, outside on either side, unbounded joints, and paths
that diverged to NaN or infinity (refinement then keeps its best iterate).
"""

from __future__ import annotations

import numpy as np

from synergy_pin.limits import JointLimits, Limit
from synergy_pin.limits.velocity import JointVelocityLimits


def _paths(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (9, 11, 3))
    v = rng.uniform(-3.0, 3.0, (9, 11, 3))
    q[2, 4, 1], v[2, 4, 1] = np.nan, np.nan  # diverged
    q[3, 7, 0], v[3, 7, 0] = np.inf, -np.inf
    q[4] *= 0.1  # well inside
    v[4] *= 0.1
    q[5, :, 2] = np.nan  # a whole joint lost
    return q, v


def test_joint_limits_give_each_path_its_own_excess() -> None:
    lim = JointLimits(np.array([-1.0, -np.inf, -0.5]), np.array([1.0, 1.2, np.inf]), ("a", "b", "c"))
    for seed in range(4):
        q, v = _paths(seed)
        got = lim.path_excess_many(q, v)
        ref = np.array([lim.path_excess(q[m], v[m]) for m in range(q.shape[0])])
        np.testing.assert_array_equal(got, ref)
        assert got[4] == 0.0 and got.shape == (9,)


def test_velocity_limits_give_each_path_its_own_excess() -> None:
    lim = JointVelocityLimits(np.array([2.0, np.inf, 1.0]), ("a", "b", "c"))
    for seed in range(4):
        q, v = _paths(seed)
        got = lim.path_excess_many(q, v)
        ref = np.array([lim.path_excess(q[m], v[m]) for m in range(q.shape[0])])
        np.testing.assert_array_equal(got, ref)


def test_a_limit_without_a_batched_form_is_asked_path_by_path() -> None:
    """A plug-in limit need only say one path's excess: the default asks it for each."""
    asked: list[int] = []

    class Band(Limit):
        kind = "band"

        def path_excess(self, q: np.ndarray, v: np.ndarray) -> float:
            asked.append(1)
            return float(max(0.0, np.max(np.abs(q)) - 1.0))

        def violations(self, t, q, v, u):  # type: ignore[no-untyped-def]
            return []

    q, v = _paths(0)
    got = Band().path_excess_many(q, v)
    assert len(asked) == 9
    np.testing.assert_array_equal(got, [Band().path_excess(q[m], v[m]) for m in range(9)])
