"""The hand-space solve's null-space shortcut (solver.hand._RestNullSpace) against the stacked SVD it replaces.

The slow reference is ``_min_norm_batch`` on the stacked system ``[H; C] x = [h; c]``: the shortcut must
give its solution to round-off wherever it is taken, and fall back to it wherever the stacked SVD's
truncation of small singular values could matter.
"""

from __future__ import annotations

import numpy as np
import pytest

from synergy_pin.solver.hand import _min_norm_batch, _RestNullSpace

RTOL = 1e-9


def _stacked(H: np.ndarray, C: np.ndarray, h: np.ndarray, c: np.ndarray | None) -> np.ndarray:
    M = H.shape[0]
    A = np.concatenate([H, np.broadcast_to(C, (M,) + C.shape)], axis=1)
    b = np.concatenate([h, np.zeros((M, C.shape[0])) if c is None else c], axis=1)
    return _min_norm_batch(A, b, RTOL)


def _case(rng: np.random.Generator, M: int, m: int, K: int, c_rows: int, c_rank: int, c_scale: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    H = rng.normal(size=(M, m, K))
    C = np.zeros((c_rows, K))
    C[:c_rank] = c_scale * rng.normal(size=(c_rank, K))  # the rows at t = 0 are zero, as a set's are
    h, c = rng.normal(size=(M, m)), rng.normal(size=(M, c_rows)) * (np.arange(c_rows) < c_rank)
    return H, C, h, c


# C of full effect (rest rows that matter), of round-off size (a reduced set's responses all end at rest),
# and absent (rank 0); with and without a right-hand side for C
@pytest.mark.parametrize("c_scale, c_rank", [(1.0, 6), (0.3, 4), (1e-14, 6), (1.0, 0)])
@pytest.mark.parametrize("with_c", [True, False])
def test_null_space_solution_is_the_stacked_one(c_scale: float, c_rank: int, with_c: bool,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(7)
    H, C, h, c = _case(rng, 40, 3, 12, 18, c_rank, c_scale)
    c_in = c * c_scale if with_c else None
    ns = _RestNullSpace(C, 3, RTOL)
    monkeypatch.setattr(ns, "_stacked", lambda *a: pytest.fail("a well-conditioned row took the stacked SVD"))
    got = ns.solve(H, h, c_in)
    ref = _stacked(H, C, h, c_in)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * (1.0 + float(np.max(np.abs(ref)))))


def test_every_row_is_the_stacked_one_when_some_fall_back(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows whose hand block is nearly dependent on C's rows (the stacked SVD truncates there) take the stacked
    SVD; every row still equals it, and each row is solved as it would be alone (the way a target is solved
    never depends on the rest of the batch)."""
    rng = np.random.default_rng(8)
    H, C, h, c = _case(rng, 30, 3, 10, 18, 6, 1.0)
    H[:5, 0] = C[0] + 1e-13 * rng.normal(size=10)  # a hand row almost in C's row space
    ns = _RestNullSpace(C, 3, RTOL)
    calls: list[int] = []
    real = ns._stacked
    monkeypatch.setattr(ns, "_stacked", lambda *a: (calls.append(a[0].shape[0]), real(*a))[1])
    got = ns.solve(H, h, c)
    assert calls == [5]  # exactly the dependent rows went to the stacked SVD
    np.testing.assert_allclose(got, _stacked(H, C, h, c), rtol=0, atol=1e-9 * (1.0 + float(np.max(np.abs(got)))))
    for i in (0, 7, 29):
        np.testing.assert_allclose(ns.solve(H[i:i + 1], h[i:i + 1], c[i:i + 1])[0], got[i], rtol=0, atol=1e-13)
    H[10] *= 1e6  # a row of another scale does not change how the others are solved
    calls.clear()
    again = ns.solve(H, h, c)
    assert calls[0] >= 5  # the dependent rows still go to the stacked SVD, the others not (row 10 may)
    np.testing.assert_allclose(np.delete(again, 10, axis=0), np.delete(got, 10, axis=0), rtol=0, atol=1e-13)


def test_fewer_null_directions_than_hand_rows_take_the_stacked_svd() -> None:
    """K − rank(C) < m: the C rows leave no room to meet the hand rows exactly (least squares), stacked."""
    rng = np.random.default_rng(9)
    H, C, h, c = _case(rng, 20, 3, 8, 18, 6, 1.0)
    got = _RestNullSpace(C, 3, RTOL).solve(H, h, c)
    np.testing.assert_array_equal(got, _stacked(H, C, h, c))


def test_hand_space_plans_of_a_grid_are_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    """A reduced ur5 set's hand-space plans of 60 grid targets, with the shortcut and without it."""
    import synergy_pin as sp
    from synergy_pin.synthesis import reduce, workspace_grid

    robot = sp.Robot.load("ur5")
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 16, n_steps=60, seed=0))
    g = workspace_grid(robot, 60, seed=0, mode="hand")
    syn = reduce(full, hand_targets=g.p[[3, 17, 29, 41, 52, 8, 33, 12, 47, 21]])
    tasks = [sp.HandReach(p, mode="hand") for p in g.p]
    taken: list[int] = []
    split = _RestNullSpace._split
    monkeypatch.setattr(_RestNullSpace, "_split", lambda self, r: (taken.append(r), split(self, r))[1])
    fast = syn.interpolate(batch=syn.batch(tasks))
    assert taken  # the shortcut was used
    monkeypatch.setattr(_RestNullSpace, "solve", lambda self, H, h, c: self._stacked(H, h, c))  # the SVD alone
    slow = syn.interpolate(batch=syn.batch(tasks))
    np.testing.assert_allclose(fast.alpha, slow.alpha, rtol=0, atol=1e-8 * (1.0 + float(np.max(np.abs(slow.alpha)))))
    np.testing.assert_allclose(fast.err_interpolation, slow.err_interpolation, rtol=0, atol=1e-11)
