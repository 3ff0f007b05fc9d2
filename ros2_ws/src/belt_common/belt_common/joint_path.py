"""A time-parametrised joint-space path: what the planner produces and the controller follows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointPath:
    times: np.ndarray      # (N,) s from the start, strictly increasing, times[0] == 0
    positions: np.ndarray  # (N, dof) rad, driver joint order

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        if times.ndim != 1 or len(times) < 1:
            raise ValueError('a joint path needs at least one time point')
        if positions.shape[0] != len(times) or positions.ndim != 2:
            raise ValueError(f'positions {positions.shape} do not match {len(times)} times')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError('joint path holds NaN or infinite values')
        if abs(times[0]) > 1e-9 or np.any(np.diff(times) <= 0.0):
            raise ValueError('joint path times must start at 0 and strictly increase')
        object.__setattr__(self, 'times', times)
        object.__setattr__(self, 'positions', positions)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float) -> np.ndarray:
        """Piecewise-linear position at time t, held at the ends."""
        return np.array([np.interp(t, self.times, joint) for joint in self.positions.T])

    @staticmethod
    def interpolate(q_start: np.ndarray, q_goal: np.ndarray, velocity_limits: np.ndarray,
                    velocity_scale: float, steps: int) -> JointPath:
        """Straight joint-space line timed so no joint exceeds velocity_scale * its limit."""
        if not 0.0 < velocity_scale <= 1.0:
            raise ValueError(f'velocity_scale must be in (0, 1], got {velocity_scale}')
        if steps < 2:
            raise ValueError(f'a path needs at least 2 steps, got {steps}')
        fractions = np.linspace(0.0, 1.0, steps)
        positions = q_start + fractions[:, None] * (q_goal - q_start)
        slowest = np.max(np.abs(q_goal - q_start) / (velocity_scale * velocity_limits))
        duration = max(slowest, 1e-3)
        return JointPath(fractions * duration, positions)
