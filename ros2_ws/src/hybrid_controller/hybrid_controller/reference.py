"""Time-parametrised tool references the controller follows (pure: no rclpy).

A reference is a sequence of tool poses at strictly increasing times from 0. It comes
either from a joint trajectory (each point through forward kinematics) or from a gripper
path whose poses are stamped at their times. Sampling interpolates positions linearly and
orientations by slerp, holds the ends, and gives the feedforward velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from belt_description.joint_path import JointPath
from belt_description.kinematics import Kinematics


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
        self.times, self.positions = times, positions
        self._rotations = Rotation.from_matrix(rotations)
        self._slerp = Slerp(times, self._rotations) if len(times) > 1 else None

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @classmethod
    def from_joint_path(cls, path: JointPath, kinematics: Kinematics,
                        frame: str | None = None) -> 'ToolReference':
        poses = np.array([kinematics.frame_pose(q, frame) for q in path.positions])
        return cls(path.times, poses[:, :3, 3], poses[:, :3, :3])

    @classmethod
    def from_poses(cls, times: np.ndarray, base_T_tool: np.ndarray) -> 'ToolReference':
        base_T_tool = np.asarray(base_T_tool, dtype=float)
        return cls(np.asarray(times, dtype=float) - float(times[0]), base_T_tool[:, :3, 3],
                   base_T_tool[:, :3, :3])

    def sample(self, t: float) -> ReferenceSample:
        t_clamped = float(np.clip(t, 0.0, self.times[-1]))
        position = np.array([np.interp(t_clamped, self.times, axis)
                             for axis in self.positions.T])
        if self._slerp is None:
            return ReferenceSample(position, self._rotations[0].as_matrix(), np.zeros(3),
                                   True)
        index = int(np.clip(np.searchsorted(self.times, t_clamped, side='right') - 1, 0,
                            len(self.times) - 2))
        inside = 0.0 <= t < self.times[-1]
        velocity = ((self.positions[index + 1] - self.positions[index])
                    / (self.times[index + 1] - self.times[index])) if inside else np.zeros(3)
        return ReferenceSample(position, self._slerp([t_clamped])[0].as_matrix(), velocity,
                               t >= self.times[-1])
