"""The time-sampled trajectory data type shared by simulation and the reach solver."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Trajectory:
    """K joint trajectories sampled on a uniform time grid.

    - ``t``: (N+1,) [s], ``t[0] = 0``, ``t[-1] = duration``;
    - ``q``: (K, N+1, nv) joint coordinates [rad | m];
    - ``v``: (K, N+1, nv) joint velocities [rad/s | m/s];
    - ``a``: (K, N+1, nv) joint accelerations [rad/s² | m/s²].
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    a: NDArray[np.float64]

    @property
    def n_signals(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_steps(self) -> int:
        """N, the number of time steps (the grid has N+1 samples)."""
        return int(self.t.shape[0] - 1)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def __getitem__(self, k: int | slice | NDArray[np.intp]) -> "Trajectory":
        """Select signals; an int keeps a leading axis of size 1."""
        if isinstance(k, (int, np.integer)):
            k = slice(int(k), int(k) + 1) if k != -1 else slice(-1, None)
        return Trajectory(self.t, self.q[k], self.v[k], self.a[k])


def time_grid(duration: float, n_steps: int) -> NDArray[np.float64]:
    """Uniform grid of ``n_steps + 1`` samples on [0, duration] [s]."""
    return np.linspace(0.0, duration, n_steps + 1)


def trapezoid_weights(duration: float, n_steps: int) -> NDArray[np.float64]:
    """Trapezoidal quadrature weights (N+1,) [s] on the uniform grid: ∫f dt ≈ w·f."""
    w = np.full(n_steps + 1, duration / n_steps)
    w[[0, -1]] *= 0.5
    return w
