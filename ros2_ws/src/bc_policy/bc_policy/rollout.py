"""From a trained policy to a reference path the controller can follow (no rclpy).

1. Rollout: from the start pose, the policy is stepped on its own predictions,
   `base_p_{k+1} = base_p_k + displacement(base_p_k - base_p_pulley, s_k)`, with the
   orientation it predicts for the pose ahead; `s_k = k * step_length`, the progress,
   counts the steps taken (seen only by a policy whose state holds it): the path's phase,
   which moves on also where a swing turns back and its step is short. A rollout stops
   when a predicted step is shorter than `stop_step_fraction * step_length` (the policy
   has arrived where every demonstration ends: their final poses are taught as fixed
   points), after taking that last short step; a policy that sees its progress stops so
   only once the progress has reached `stop_progress_fraction` of the shortest
   demonstration's end (a swing turning back takes a short step too). One still moving
   after `max_steps` is not converged and is refused.
2. Smoothing: a Savitzky-Golay filter (cubic, `smoothing_window` steps) over positions and
   6D orientations, both ends kept exactly where the rollout put them.
3. Timing: the smoothed path is sampled every `sample_period` s along a minimum-jerk
   profile (at rest at both ends), its duration chosen so the tool's peak speed is
   `max_tool_speed`: duration = 1.875 * length / max_tool_speed.
4. Joint trajectory: damped least-squares IK pose by pose, each seeded with the previous
   solution (the first with the robot's current configuration), then the whole timing is
   slowed uniformly if a joint would exceed `joint_velocity_scale` of its velocity limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

from bc_policy.model import Policy
from bc_policy.policy_config import RolloutSettings
from bc_policy.tool_path import (
    ToolPath,
    cumulative_arc_length,
    minimum_jerk,
    rotation_from_6d,
    rotation_to_6d,
)
from belt_common.joint_path import JointPath
from belt_common.kinematics import IkOptions, Kinematics

# Peak of the minimum-jerk profile's rate, d s / d u at u = 1/2.
MINIMUM_JERK_PEAK_RATE = 1.875
IK_OPTIONS = IkOptions(position_tolerance=1e-5, rotation_tolerance=1e-4, max_iterations=100)


class PathGenerationError(ValueError):
    """The policy cannot give a path for this request; the message says why."""


@dataclass(frozen=True)
class Rollout:
    base_p_tool: np.ndarray   # (K + 1, 3) the start and each step's position
    rotation_6d: np.ndarray   # (K + 1, 6) the start's and each step's orientation
    converged: bool           # stopped by the stopping rule (not by the step bound)

    @property
    def steps(self) -> int:
        return len(self.base_p_tool) - 1


def rollout_batch(policy: Policy, base_p_start: np.ndarray, base_R_start: Rotation,
                  base_p_pulley: np.ndarray, max_steps: int | None = None) -> list[Rollout]:
    """Roll B start poses out at once (one network call per step for all of them), towards
    one pulley (3,) or each its own (B, 3)."""
    settings = policy.config.rollout
    max_steps = settings.max_steps if max_steps is None else max_steps
    stop_length = settings.stop_step_fraction * policy.config.data.step_length
    stop_progress = (settings.stop_progress_fraction * float(policy.normalisation.end_progress[0])
                     if policy.uses_progress else 0.0)
    position = np.array(base_p_start, dtype=float).reshape(-1, 3)
    count = len(position)
    positions = [position.copy()]
    orientations = [rotation_to_6d(base_R_start).reshape(count, 6)]
    active = np.ones(count, dtype=bool)
    steps = np.zeros(count, dtype=int)
    for step in range(max_steps):
        progress = np.full(count, step * policy.config.data.step_length)
        displacement, rotation_6d = policy.predict(policy.state(position - base_p_pulley,
                                                                progress))
        displacement = np.where(active[:, None], displacement, 0.0)
        position = position + displacement
        positions.append(position.copy())
        orientations.append(np.where(active[:, None], rotation_6d, orientations[-1]))
        steps += active
        arrived = (np.linalg.norm(displacement, axis=1) < stop_length) & (
            progress >= stop_progress)
        active &= ~arrived
        if not active.any():
            break
    positions, orientations = np.stack(positions, axis=1), np.stack(orientations, axis=1)
    return [Rollout(positions[b, :steps[b] + 1], orientations[b, :steps[b] + 1],
                    not active[b]) for b in range(count)]


def rollout(policy: Policy, base_T_start: np.ndarray, base_p_pulley: np.ndarray) -> Rollout:
    """One rollout from a start pose; PathGenerationError if the start state lies outside
    the states the policy was trained on (by more than `state_margin`) or the rollout does
    not converge within the step bound."""
    base_T_start = np.asarray(base_T_start, dtype=float)
    base_p_pulley = np.asarray(base_p_pulley, dtype=float)
    if not (np.all(np.isfinite(base_T_start)) and np.all(np.isfinite(base_p_pulley))):
        raise PathGenerationError('start pose or pulley position holds NaN or infinite values')
    state = base_T_start[:3, 3] - base_p_pulley
    outside = float(policy.normalisation.distance_outside(state))
    margin = policy.config.rollout.state_margin
    if outside > margin:
        raise PathGenerationError(
            f'start state (tool relative to the pulley) {np.round(state, 4).tolist()} m lies '
            f'{outside * 1000:.1f} mm outside the states the policy was trained on (at most '
            f'{margin * 1000:.1f} mm): the pulley is out of the policy\'s reach')
    result = rollout_batch(policy, base_T_start[:3, 3], Rotation.from_matrix(
        base_T_start[:3, :3]), base_p_pulley)[0]
    if not result.converged:
        raise PathGenerationError(f'the policy did not arrive within '
                                  f'{policy.config.rollout.max_steps} steps')
    return result


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    window = min(window, len(values) if len(values) % 2 else len(values) - 1)
    if window <= 3:
        return values.copy()
    smoothed = savgol_filter(values, window, 3, axis=0, mode='interp')
    smoothed[0], smoothed[-1] = values[0], values[-1]
    return smoothed


def reference_path(result: Rollout, settings: RolloutSettings) -> ToolPath:
    """The rollout smoothed and timed (module docstring, steps 2 and 3)."""
    positions = _smooth(result.base_p_tool, settings.smoothing_window)
    rotations = rotation_from_6d(_smooth(result.rotation_6d, settings.smoothing_window))
    length = cumulative_arc_length(positions)
    if length[-1] <= 0.0:
        raise PathGenerationError('the policy does not move the tool from its start')
    duration = MINIMUM_JERK_PEAK_RATE * length[-1] / settings.max_tool_speed
    times = np.arange(0.0, duration, settings.sample_period)
    if duration - times[-1] < 0.5 * settings.sample_period and len(times) > 1:
        times = times[:-1]  # no sliver of a last interval
    times = np.append(times, duration)
    smoothed = ToolPath(np.arange(len(positions), dtype=float), positions, rotations.as_quat())
    return smoothed.at_parameter(length, length[-1] * minimum_jerk(times / duration), times)


def joint_trajectory(path: ToolPath, kinematics: Kinematics, q_seed: np.ndarray,
                     velocity_scale: float) -> tuple[JointPath, ToolPath]:
    """IK of every pose of the path and the (possibly slowed) timing both share
    (module docstring, step 4); PathGenerationError if a pose is out of reach."""
    q = np.asarray(q_seed, dtype=float)
    solutions = []
    rotations = path.rotations.as_matrix()
    for index, (position, rotation) in enumerate(zip(path.base_p_tool, rotations)):
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = rotation, position
        result = kinematics.solve_ik(target, q, options=IK_OPTIONS)
        if not result.success:
            raise PathGenerationError(f'pose {index} of {len(path)} at '
                                      f'{np.round(position, 4).tolist()} m is out of the '
                                      f'robot\'s reach: {result.message}')
        q = result.q
        solutions.append(q)
    positions = np.array(solutions)
    limits = kinematics.config.urdf_limits.velocity * velocity_scale
    speeds = np.abs(np.diff(positions, axis=0)) / np.diff(path.times)[:, None]
    slow_down = max(1.0, float(np.max(speeds / limits)) * (1.0 + 1e-9))
    times = path.times * slow_down
    return JointPath(times, positions), ToolPath(times, path.base_p_tool, path.base_q_tool)


def generate(policy: Policy, base_T_start: np.ndarray, base_p_pulley: np.ndarray,
             kinematics: Kinematics, q_seed: np.ndarray) -> tuple[ToolPath, JointPath, Rollout]:
    """Everything the policy server does for one request: rollout, smoothing, timing, IK."""
    result = rollout(policy, base_T_start, base_p_pulley)
    path = reference_path(result, policy.config.rollout)
    joint_path, path = joint_trajectory(path, kinematics, q_seed,
                                        policy.config.rollout.joint_velocity_scale)
    return path, joint_path, result
