"""Timed tool paths (gripper_tcp poses in base_link) and the ways this package resamples them.

Pure numpy/scipy. Orientations are stored as unit quaternions (x, y, z, w), as in ROS
messages and the recorder's dataset; the policy sees them in the 6D representation below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


@dataclass(frozen=True)
class ToolPath:
    """Poses of the tool over time: times (n,) s from the path's start, strictly increasing;
    base_p_tool (n, 3) m; base_q_tool (n, 4) unit quaternions x, y, z, w."""
    times: np.ndarray
    base_p_tool: np.ndarray
    base_q_tool: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        positions = np.asarray(self.base_p_tool, dtype=float)
        quaternions = np.asarray(self.base_q_tool, dtype=float)
        n = len(times)
        if times.ndim != 1 or n < 2:
            raise ValueError(f'a tool path needs at least 2 samples, got {n}')
        if positions.shape != (n, 3) or quaternions.shape != (n, 4):
            raise ValueError(f'tool path arrays do not match {n} times: positions '
                             f'{positions.shape}, quaternions {quaternions.shape}')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))
                and np.all(np.isfinite(quaternions))):
            raise ValueError('tool path holds NaN or infinite values')
        if np.any(np.diff(times) <= 0.0):
            raise ValueError('tool path times must strictly increase')
        norms = np.linalg.norm(quaternions, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise ValueError(f'tool path quaternions must be unit length (norms '
                             f'{norms.min():.4f}-{norms.max():.4f})')
        object.__setattr__(self, 'times', times - times[0])
        object.__setattr__(self, 'base_p_tool', positions)
        object.__setattr__(self, 'base_q_tool', quaternions / norms[:, None])

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def rotations(self) -> Rotation:
        return Rotation.from_quat(self.base_q_tool)

    def matrices(self) -> np.ndarray:
        """(n, 4, 4) base_T_tool."""
        transforms = np.tile(np.eye(4), (len(self), 1, 1))
        transforms[:, :3, :3] = self.rotations.as_matrix()
        transforms[:, :3, 3] = self.base_p_tool
        return transforms

    def arc_length(self) -> np.ndarray:
        """Cumulative path length at each sample (m), starting at 0."""
        return cumulative_arc_length(self.base_p_tool)

    def at_parameter(self, parameter: np.ndarray, new_parameter: np.ndarray,
                     new_times: np.ndarray) -> ToolPath:
        """Positions interpolated linearly and orientations slerped from `parameter` (one
        nondecreasing value per sample) to `new_parameter`, stamped `new_times`."""
        parameter, keep = _strictly_increasing(parameter)
        positions = np.column_stack([np.interp(new_parameter, parameter, column)
                                     for column in self.base_p_tool[keep].T])
        slerp = Slerp(parameter, Rotation.from_quat(self.base_q_tool[keep]))
        new_parameter = np.clip(new_parameter, parameter[0], parameter[-1])
        return ToolPath(new_times, positions, slerp(new_parameter).as_quat())

    def at_normalised_times(self, tau: np.ndarray) -> ToolPath:
        """The path sampled at normalised times tau in [0, 1] (0 = start, 1 = end), keeping
        its own timing: the sample at tau is stamped tau * duration."""
        tau = np.asarray(tau, dtype=float)
        return self.at_parameter(self.times / self.duration, tau, tau * self.duration)

    def by_arc_length(self, step: float) -> ToolPath:
        """Samples every `step` metres along the path (the last one at its end), stamped
        with the times at which the original path passed those points."""
        if not step > 0.0:
            raise ValueError(f'arc length step must be positive, got {step}')
        length = self.arc_length()
        if length[-1] < step:
            raise ValueError(f'path is {length[-1] * 1000:.2f} mm long, shorter than one '
                             f'{step * 1000:.2f} mm step')
        stations = np.append(np.arange(0.0, length[-1], step), length[-1])
        if stations[-1] - stations[-2] < 1e-9:
            stations = stations[:-1]
        station_times = np.interp(stations, *_strictly_increasing(length, self.times))
        return self.at_parameter(length, stations, station_times)


def _strictly_increasing(parameter: np.ndarray, values: np.ndarray | None = None):
    """Drop samples that do not advance `parameter` (a path standing still): (parameter,
    values or the kept indices)."""
    parameter = np.asarray(parameter, dtype=float)
    keep = np.concatenate([[True], np.diff(parameter) > 1e-12])
    if values is None:
        return parameter[keep], np.flatnonzero(keep)
    return parameter[keep], np.asarray(values)[keep]


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling: 0 -> 1 with zero velocity and acceleration at both ends;
    its peak rate is 1.875 at u = 0.5."""
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10.0 - 15.0 * u + 6.0 * u ** 2)


def cumulative_arc_length(positions: np.ndarray) -> np.ndarray:
    positions = np.asarray(positions, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0),
                                                           axis=1))])


def resample_by_arc_length(positions: np.ndarray, count: int) -> np.ndarray:
    """`count` points equally spaced in arc length along a polyline (n, d), ends kept."""
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 2 or len(positions) < 1:
        raise ValueError(f'positions must be (n, d) with n >= 1, got {positions.shape}')
    if count < 2:
        raise ValueError(f'resample to at least 2 points, got {count}')
    length = cumulative_arc_length(positions)
    if length[-1] <= 0.0:
        return np.repeat(positions[:1], count, axis=0)
    length, keep = _strictly_increasing(length)
    stations = np.linspace(0.0, length[-1], count)
    return np.column_stack([np.interp(stations, length, column)
                            for column in positions[keep].T])


def align(first: ToolPath, second: ToolPath, count: int,
          by: str = 'normalised_time') -> tuple[ToolPath, ToolPath]:
    """Two paths resampled onto `count` common stations: equal normalised times (0 at the
    start, 1 at the end of each) or equal normalised arc length ('normalised_arc_length')."""
    stations = np.linspace(0.0, 1.0, count)
    if by == 'normalised_time':
        return first.at_normalised_times(stations), second.at_normalised_times(stations)
    if by == 'normalised_arc_length':
        pair = []
        for path in (first, second):
            length = path.arc_length()
            if length[-1] <= 0.0:
                raise ValueError('cannot align a path that does not move by arc length')
            station_times = np.interp(stations, *_strictly_increasing(length / length[-1],
                                                                       path.times))
            pair.append(path.at_parameter(length / length[-1], stations, station_times))
        return pair[0], pair[1]
    raise ValueError(f'unknown alignment {by!r}: normalised_time or normalised_arc_length')


# The 6D rotation representation (Zhou et al., CVPR 2019): the first two columns of R. It
# is continuous over SO(3), unlike Euler angles (gimbal lock, wrap-around) and unlike
# quaternions, whose double cover (q ~ -q) forces a sign choice that must jump somewhere;
# Gram-Schmidt turns any 6 numbers (not parallel) back into a rotation.
def rotation_to_6d(rotations: Rotation) -> np.ndarray:
    matrices = rotations.as_matrix().reshape(-1, 3, 3)
    return np.concatenate([matrices[:, :, 0], matrices[:, :, 1]], axis=1)


def rotation_from_6d(values: np.ndarray) -> Rotation:
    values = np.asarray(values, dtype=float).reshape(-1, 6)
    first = values[:, :3] / np.linalg.norm(values[:, :3], axis=1, keepdims=True)
    second = values[:, 3:] - np.sum(first * values[:, 3:], axis=1, keepdims=True) * first
    second /= np.linalg.norm(second, axis=1, keepdims=True)
    third = np.cross(first, second)
    return Rotation.from_matrix(np.stack([first, second, third], axis=2))
