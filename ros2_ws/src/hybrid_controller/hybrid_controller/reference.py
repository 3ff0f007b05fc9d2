"""Time-parametrised tool references the controller follows (pure: no rclpy).

A reference is a sequence of tool poses at strictly increasing times from 0. It comes
either from a joint trajectory (each point through forward kinematics) or from a gripper
path whose poses are stamped at their times. Sampling interpolates positions linearly and
orientations by slerp, holds the ends, and gives the feedforward velocity.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics


@dataclass(frozen=True)
class ReferenceSample:
    position: np.ndarray   # (3,)
    rotation: np.ndarray   # (3, 3)
    velocity: np.ndarray   # (3,) m/s
    finished: bool         # t is at or past the end


class ToolReference:
    """Tool poses (base frame) at times (s from the reference's start)."""

    def __init__(self, times: np.ndarray, positions: np.ndarray, rotations: np.ndarray) -> None:
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        rotations = np.asarray(rotations, dtype=float)
        if times.ndim != 1 or len(times) < 1:
            raise ValueError('a reference needs at least one pose')
        if positions.shape != (len(times), 3) or rotations.shape != (len(times), 3, 3):
            raise ValueError(f'{len(times)} times need (N, 3) positions and (N, 3, 3) '
                             f'rotations, got {positions.shape} and {rotations.shape}')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))
                and np.all(np.isfinite(rotations))):
            raise ValueError('reference holds NaN or infinite values')
        if abs(times[0]) > 1e-9 or np.any(np.diff(times) <= 0.0):
            raise ValueError('reference times must start at 0 and strictly increase')
        self.times, self.positions, self.rotations = times, positions, rotations
        # The controller samples every 2 ms: what each segment needs (the rotation vector
        # from one pose to the next, as scipy's Slerp keeps it, and the velocity) is
        # computed once, so a sample is a bisection and one exp3 (a Slerp call costs 0.2 ms).
        self._time_list = times.tolist()
        self._steps = np.diff(positions, axis=0)
        self._durations = np.diff(times)
        self._velocities = self._steps / self._durations[:, None]
        self._rotation_steps = np.array([pin.log3(a.T @ b)
                                         for a, b in zip(rotations[:-1], rotations[1:])])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @classmethod
    def from_joint_path(cls, path: JointPath, kinematics: Kinematics,
                        frame: str | None = None) -> ToolReference:
        poses = np.array([kinematics.frame_pose(q, frame) for q in path.positions])
        return cls(path.times, poses[:, :3, 3], poses[:, :3, :3])

    @classmethod
    def from_poses(cls, times: np.ndarray, base_T_tool: np.ndarray) -> ToolReference:
        base_T_tool = np.asarray(base_T_tool, dtype=float)
        return cls(np.asarray(times, dtype=float) - float(times[0]), base_T_tool[:, :3, 3],
                   base_T_tool[:, :3, :3])

    def sample(self, t: float) -> ReferenceSample:
        """Linear in position, slerp in orientation (R_i exp(s log(R_i^T R_i+1)))."""
        end = self._time_list[-1]
        finished = t >= end
        if len(self._time_list) == 1:
            return ReferenceSample(self.positions[0].copy(), self.rotations[0].copy(),
                                   np.zeros(3), True)
        t_clamped = min(max(float(t), 0.0), end)
        index = min(bisect_right(self._time_list, t_clamped) - 1, len(self._time_list) - 2)
        s = (t_clamped - self._time_list[index]) / self._durations[index]
        position = self.positions[index] + s * self._steps[index]
        rotation = self.rotations[index] @ pin.exp3(s * self._rotation_steps[index])
        velocity = (self._velocities[index].copy() if 0.0 <= t < end else np.zeros(3))
        return ReferenceSample(position, rotation, velocity, finished)
