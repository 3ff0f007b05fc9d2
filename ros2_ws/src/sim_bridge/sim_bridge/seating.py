"""The scripted seating motion run open loop in the simulated cell (pure, no rclpy).

The motion is data (`TaskBoard.seating_motion`, config/task_board.yaml): gripper points in
the board frame from the grasp point to the goal. `run_motion` follows them with the tool z
down at the motion's speed through the world's joint servos (inverse kinematics at knots
every `KNOT_SPACING` of path, joint targets interpolated linearly between knots, one
command per physics step), lets go, lets the belt settle and asks the evaluator. Variants
for checking the evaluator: stop part of the way along, shift the whole path, or let go
early.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from belt_common.kinematics import IkOptions, Kinematics
from belt_description.task_board import TaskBoard
from sim_bridge.world import SimWorld

KNOT_SPACING = 0.001   # m of gripper path between inverse-kinematics solutions
SETTLE_TIME = 0.6      # s after letting go before the evaluation
TENSION_LIMIT = 40.0   # N, the sim node's default `tension_limit`
IK_OPTIONS = IkOptions(position_tolerance=1e-5, rotation_tolerance=1e-4)


@dataclass(frozen=True)
class MotionVariant:
    """How a run departs from the nominal motion (all defaults: the nominal motion)."""
    stop_fraction: float = 1.0      # let go after this fraction of the path's length
    board_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, added to every point
    #                                 after the grasp point (the start stays where it is)
    release_fraction: float | None = None  # let go here and keep moving the empty gripper

    def __post_init__(self) -> None:
        if not 0.0 <= self.stop_fraction <= 1.0:
            raise ValueError(f'stop_fraction must be within [0, 1], got {self.stop_fraction}')
        if self.release_fraction is not None and not 0.0 <= self.release_fraction <= 1.0:
            raise ValueError(f'release_fraction must be within [0, 1], got '
                             f'{self.release_fraction}')
        if not np.all(np.isfinite(self.board_shift)):
            raise ValueError(f'board_shift must be finite, got {self.board_shift}')


@dataclass
class MotionRun:
    """What happened: the evaluator's metrics after settling, and the tension trace."""
    metrics: dict
    tension_n: np.ndarray                # (steps,) mean belt tension at every physics step
    released_at_s: float                 # sim time of letting go
    board_p_gripper: np.ndarray          # (steps, 3) gripper point, board frame
    via_tension_n: list[float] = field(default_factory=list)  # when each path point is reached

    @property
    def success(self) -> bool:
        return bool(self.metrics['success'])


def path_with_variant(board_path: np.ndarray, variant: MotionVariant) -> np.ndarray:
    """The path's points after the variant's shift and stop (the start is kept)."""
    path = np.asarray(board_path, dtype=float).copy()
    path[1:] += np.asarray(variant.board_shift)
    if variant.stop_fraction >= 1.0:
        return path
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    stop = variant.stop_fraction * arc[-1]
    keep = int(np.searchsorted(arc, stop, side='right'))
    last = np.array([np.interp(stop, arc, path[:, axis]) for axis in range(3)])
    return np.vstack([path[:keep], last])


def joint_targets(kinematics: Kinematics, base_T_board: np.ndarray, board_path: np.ndarray,
                  q_start: np.ndarray, speed: float, timestep: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Joint targets, one per physics step, moving the gripper along the path at `speed`
    (tool orientation of the start kept), and the arc length reached at each step."""
    lengths = np.linalg.norm(np.diff(board_path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    knots_s = np.unique(np.concatenate([arc, np.arange(0.0, arc[-1], KNOT_SPACING)]))
    pose = kinematics.frame_pose(q_start)
    q = np.asarray(q_start, dtype=float)
    knots_q = []
    for s in knots_s:
        board_p = np.array([np.interp(s, arc, board_path[:, axis]) for axis in range(3)])
        pose[:3, 3] = base_T_board[:3, :3] @ board_p + base_T_board[:3, 3]
        result = kinematics.solve_ik(pose, q, options=IK_OPTIONS)
        if not result.success:
            raise ValueError(f'seating path point {np.round(board_p, 4).tolist()} (board '
                             f'frame) is out of reach: {result.message}')
        q = result.q
        knots_q.append(q)
    knots_q = np.array(knots_q)
    steps = max(1, int(np.ceil(arc[-1] / (speed * timestep))))
    reached = np.linspace(0.0, arc[-1], steps + 1)[1:]
    targets = np.column_stack([np.interp(reached, knots_s, knots_q[:, joint])
                               for joint in range(knots_q.shape[1])])
    return targets, reached


def run_motion(world: SimWorld, kinematics: Kinematics, plan_board: TaskBoard,
               variant: MotionVariant = MotionVariant(), settle: float = SETTLE_TIME,
               tension_limit: float = TENSION_LIMIT) -> MotionRun:
    """From the world's current state (normally just after `reset`: the start), follow the
    seating motion planned on `plan_board` (the nominal board, or a corrected one), let go,
    settle, evaluate."""
    if world.belt is None or not world.holding:
        raise ValueError('run_motion needs a world whose gripper holds the belt')
    base_T_board = world.board.base_T_board
    board_path = path_with_variant(plan_board.board_seating_path(), variant)
    board_path[0] = world.belt.solids.to_board(world.gripper_position()[None])[0]
    targets, reached = joint_targets(kinematics, base_T_board, board_path,
                                     world.joints().position, plan_board.seating_motion.speed,
                                     world.timestep)
    total = reached[-1]
    release_at = None if variant.release_fraction is None else variant.release_fraction * total
    vertex_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(board_path, axis=0),
                                                                 axis=1))])
    next_vertex = 1
    tensions, gripper, via_tension = [], [], []
    released_at = None

    def record() -> None:
        tensions.append(world.belt.tension())
        gripper.append(world.belt.solids.to_board(world.gripper_position()[None])[0])

    for q, s in zip(targets, reached):
        if release_at is not None and released_at is None and s >= release_at:
            world.release()
            released_at = world.time
        world.command(q)
        world.step()
        record()
        while next_vertex < len(vertex_arc) and s >= vertex_arc[next_vertex] - 1e-9:
            via_tension.append(world.belt.tension())
            next_vertex += 1
    if released_at is None:
        world.release()
        released_at = world.time
    for _ in range(round(settle / world.timestep)):
        world.step()
        record()
    return MotionRun(world.evaluate(tension_limit), np.array(tensions), released_at,
                     np.array(gripper), via_tension)
