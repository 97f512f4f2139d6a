"""Shared test helpers (not fixtures)."""

from __future__ import annotations

import numpy as np

import synergy_pin as sp


def smooth_trajectory(robot: sp.Robot, K: int, N: int, T: float, seed: int, amp: float = 0.3):
    """Random smooth joint trajectories with analytic derivatives: (K, N+1, nv) each."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, T, N + 1)
    nv = robot.nv
    n_modes = 3
    c = rng.uniform(-amp, amp, (K, n_modes, nv))
    w = rng.uniform(0.5, 3.0, (K, n_modes, nv)) * 2 * np.pi / T
    ph = rng.uniform(0, 2 * np.pi, (K, n_modes, nv))
    arg = w[:, :, None, :] * t[None, None, :, None] + ph[:, :, None, :]
    q = robot.q0 + np.sum(c[:, :, None, :] * (np.sin(arg) - np.sin(ph)[:, :, None, :]), axis=1)
    v = np.sum(c[:, :, None, :] * w[:, :, None, :] * np.cos(arg), axis=1)
    a = -np.sum(c[:, :, None, :] * w[:, :, None, :] ** 2 * np.sin(arg), axis=1)
    return t, q, v, a
