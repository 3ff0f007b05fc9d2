"""Synthetic demonstrations with a known answer, for tests and benchmarks (pure numpy).

Offline paths: from a start near the task's grasp point the gripper swings over the
target pulley and down into its groove plane, arriving at the task goal from above:

    p(s) = goal + (1 - s) R_y(theta s) (start - goal),    s = 10 u^3 - 15 u^4 + 6 u^5

with u = t / duration and R_y a rotation about the base y axis (the pulley axes are base
z, the pulleys lie along base x), so the offset to the goal turns by `theta` while it
shrinks. Because the path is a fixed function of the start, paths from nearby starts do
not cross: the family is what a state-feedback policy can represent. The tool keeps the
task's orientation (tool z down, as at the robot's home) tilted about base y by up to
`tilt` over the path.

Corrections: a bump that lifts the path and pushes it outwards in the middle and vanishes
at both ends, as an operator lifting the belt over the flange would:
    correction(u) = amplitude * sin(pi u)^2 * direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from bc_policy.demonstrations import Demonstration
from bc_policy.tool_path import ToolPath, minimum_jerk


@dataclass(frozen=True)
class SyntheticTask:
    base_p_start: np.ndarray       # nominal start (the task's grasp point)
    base_p_goal: np.ndarray        # where every path ends
    base_q_tool: np.ndarray        # nominal tool orientation, x y z w
    theta: float = np.radians(50.0)
    tilt: float = np.radians(4.0)
    start_spread: float = 0.01     # m, starts uniform within +- this per axis
    duration: float = 8.0          # s
    samples: int = 161
    correction_direction: tuple[float, float, float] = (0.45, 0.0, 0.89)


def task_from_board(board, base_q_tool: np.ndarray, **overrides) -> SyntheticTask:
    """The synthetic task of a belt_description TaskBoard (start: grasp point, goal: task
    goal) with the tool orientation `base_q_tool`."""
    return SyntheticTask(np.asarray(board.base_p_grasp, dtype=float),
                         np.asarray(board.base_p_goal, dtype=float),
                         np.asarray(base_q_tool, dtype=float), **overrides)


def offline_path(task: SyntheticTask, base_p_start: np.ndarray) -> ToolPath:
    times = np.linspace(0.0, task.duration, task.samples)
    s = minimum_jerk(times / task.duration)
    offset = np.asarray(base_p_start, dtype=float) - task.base_p_goal
    turn = Rotation.from_rotvec(np.outer(task.theta * s, [0.0, 1.0, 0.0]))
    positions = task.base_p_goal + (1.0 - s)[:, None] * turn.apply(offset)
    tilt = Rotation.from_rotvec(np.outer(task.tilt * np.sin(np.pi * s), [0.0, 1.0, 0.0]))
    orientations = (tilt * Rotation.from_quat(task.base_q_tool)).as_quat()
    return ToolPath(times, positions, orientations)


def correction(task: SyntheticTask, times: np.ndarray, amplitude: float) -> np.ndarray:
    u = np.asarray(times, dtype=float) / task.duration
    direction = np.asarray(task.correction_direction, dtype=float)
    direction = direction / np.linalg.norm(direction)
    return amplitude * np.sin(np.pi * u)[:, None] ** 2 * direction


def random_start(task: SyntheticTask, rng: np.random.Generator) -> np.ndarray:
    return task.base_p_start + rng.uniform(-1.0, 1.0, 3) * task.start_spread


def demonstrations(task: SyntheticTask, count: int, seed: int,
                   amplitude: tuple[float, float] = (0.006, 0.006)) -> list[Demonstration]:
    """`count` corrected demonstrations: random starts, correction amplitudes uniform in
    `amplitude` (m); demonstration i uses the random stream (seed, i)."""
    result = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        reference = offline_path(task, random_start(task, rng))
        bump = correction(task, reference.times, rng.uniform(*amplitude))
        corrected = ToolPath(reference.times, reference.base_p_tool + bump,
                             reference.base_q_tool)
        result.append(Demonstration(f'synthetic_{seed}_{i:03d}', corrected, reference))
    return result


def offline_paths(task: SyntheticTask, count: int, seed: int) -> list[ToolPath]:
    """`count` offline paths from random starts (random stream (seed, i) for path i)."""
    return [offline_path(task, random_start(task, np.random.default_rng([seed, i])))
            for i in range(count)]


def swing_demonstrations(task: SyntheticTask, count: int, seed: int, amplitude: float = 0.03,
                         spread: float = 0.002, size_spread: float = 0.05
                         ) -> list[Demonstration]:
    """`count` demonstrations of a swing that comes back: from a start near the task's, the
    tool swings `amplitude` out along base +y and back through the same positions to the
    start, then goes on to the task's goal (as the seating motion swings a strand off the
    flange and comes back to hook it). On the way out and on the way back the same
    position needs opposite next steps: the paper's state cannot tell them apart.
    Demonstration i uses the random stream (seed, i) for its start (uniform within
    `spread` per axis) and its swing's size (within `size_spread`, relative)."""
    times = np.linspace(0.0, task.duration, task.samples)
    u = times / task.duration
    swing_end = 0.6  # of the duration: out and back, then to the goal
    result = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        start = task.base_p_start + rng.uniform(-1.0, 1.0, 3) * spread
        reach = amplitude * rng.uniform(1.0 - size_spread, 1.0 + size_spread)
        out = reach * np.sin(np.pi * minimum_jerk(np.minimum(u / swing_end, 1.0)))
        towards_goal = minimum_jerk(np.clip((u - swing_end) / (1.0 - swing_end), 0.0, 1.0))
        positions = (start + out[:, None] * np.array([0.0, 1.0, 0.0])
                     + towards_goal[:, None] * (task.base_p_goal - start))
        path = ToolPath(times, positions, np.tile(task.base_q_tool, (len(times), 1)))
        result.append(Demonstration(f'swing_{seed}_{i:03d}', path))
    return result
