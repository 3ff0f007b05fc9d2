"""A timed joint path (a planner's offline path) run open loop in the simulated cell, and
where the belt's two strands are at the target pulley (pure, no rclpy).

`run_joint_path` resets nothing: from the world's current state (normally just after
`reset`, the task's start) it commands the path's joint positions, linearly interpolated
in time, one command per physics step, lets go at the path's end, lets the belt settle and
asks the evaluator, as `seating.run_motion` does for the scripted motion. At given times
(the path's waypoints) it records the tension and `strand_states`.

The strands: the two runs of belt between the pulleys, named by the side of the line from
the start pulley through the target pulley they lie on (`+` counterclockwise seen from
above, board +y on the task board; `-` the other). Near the target pulley each strand is
`in_groove` (belt nodes on its pitch circle in the groove plane, the evaluator's seated
criterion), `above_groove` (its nodes there higher than the groove: on or over the upper
flange) or `below_groove`.

`scripted_joint_path` is the task's scripted seating motion (`seating.joint_targets`) as
such a path, with the times it reaches its via points: the reference an offline path is
compared with.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_description.task_board import TaskBoard
from sim_bridge.evaluation import AXIAL_TOLERANCE, RADIAL_TOLERANCE
from sim_bridge.seating import SETTLE_TIME, TENSION_LIMIT, joint_targets
from sim_bridge.world import SimWorld

STRANDS = ('+', '-')
# Belt nodes within this of the target pulley's flange rim (plate plane) belong to it.
NEAR_PULLEY = 0.008  # m
# A strand is in the groove with at least this many of its nodes seated there.
SEATED_NODES = 2


@dataclass
class JointPathRun:
    """What happened: the evaluator's metrics after settling and the strands at the marks."""
    metrics: dict
    tension_n: np.ndarray                # (steps,) belt tension at every physics step
    mark_tension_n: list[float] = field(default_factory=list)
    mark_strands: list[dict] = field(default_factory=list)  # strand_states at each mark
    final_strands: dict = field(default_factory=dict)       # after settling

    @property
    def success(self) -> bool:
        return bool(self.metrics['success'])


def strand_states(board_p_nodes: np.ndarray, board: TaskBoard) -> dict[str, dict]:
    """Each strand's state at the target pulley: `state` (in_groove, above_groove,
    below_groove or absent), `seated_nodes` and `height_mm` (median height above the groove
    plane of its nodes near the pulley)."""
    target, start = board.target_pulley, board.start_pulley
    outward = target.board_p_center[:2] - start.board_p_center[:2]
    outward /= np.linalg.norm(outward)
    offset = board_p_nodes[:, :2] - target.board_p_center[:2]
    rho = np.linalg.norm(offset, axis=1)
    side = outward[0] * offset[:, 1] - outward[1] * offset[:, 0]   # + counterclockwise
    near = rho <= 0.5 * target.flange_diameter + NEAR_PULLEY
    height = board_p_nodes[:, 2] - target.groove_height
    seated = (np.abs(rho - target.pitch_radius) <= RADIAL_TOLERANCE) & (
        np.abs(height) <= AXIAL_TOLERANCE)
    states = {}
    for name, mask in (('+', side > 0.0), ('-', side <= 0.0)):
        nodes = near & mask
        count = int(np.count_nonzero(seated & mask))
        if count >= SEATED_NODES:
            state = 'in_groove'
        elif not np.any(nodes):
            state = 'absent'
        elif np.median(height[nodes]) > 0.5 * target.groove_width:
            state = 'above_groove'
        else:
            state = 'below_groove'
        states[name] = {'state': state, 'seated_nodes': count,
                        'height_mm': (round(float(np.median(height[nodes])) * 1e3, 2)
                                      if np.any(nodes) else math.nan)}
    return states


def run_joint_path(world: SimWorld, path: JointPath, marks: Sequence[float] = (),
                   settle: float = SETTLE_TIME,
                   tension_limit: float = TENSION_LIMIT) -> JointPathRun:
    """Follow `path` (times from 0) open loop, let go at its end, settle, evaluate;
    record tension and strands when the path's time passes each of `marks` (s)."""
    if world.belt is None or not world.holding:
        raise ValueError('run_joint_path needs a world whose gripper holds the belt')
    times, positions = path.times - path.times[0], path.positions
    steps = max(1, int(math.ceil(times[-1] / world.timestep)))
    marks = sorted(float(m) for m in marks)
    tensions, mark_tension, mark_strands, next_mark = [], [], [], 0
    for step in range(1, steps + 1):
        t = min(step * world.timestep, times[-1])
        world.command(np.array([np.interp(t, times, positions[:, j])
                                for j in range(positions.shape[1])]))
        world.step()
        tensions.append(world.belt.tension())
        while next_mark < len(marks) and t >= marks[next_mark] - 1e-9:
            mark_tension.append(world.belt.tension())
            mark_strands.append(strand_states(world.belt.board_positions(), world.board))
            next_mark += 1
    world.release()
    for _ in range(round(settle / world.timestep)):
        world.step()
        tensions.append(world.belt.tension())
    return JointPathRun(world.evaluate(tension_limit), np.array(tensions), mark_tension,
                        mark_strands, strand_states(world.belt.board_positions(), world.board))


def scripted_joint_path(world: SimWorld, kinematics: Kinematics) -> tuple[JointPath, list[float]]:
    """The scripted seating motion (task.seating_motion on the nominal board) as a timed
    joint path from the world's current state, and the time it reaches each waypoint (its
    via points but the last, the goal)."""
    board = world.nominal_board
    board_path = board.board_seating_path()
    board_path[0] = world.belt.solids.to_board(world.gripper_position()[None])[0]
    q_start = world.joints().position
    targets, reached = joint_targets(kinematics, world.board.base_T_board, board_path,
                                     q_start, board.seating_motion.speed, world.timestep)
    times = np.arange(len(targets) + 1) * world.timestep
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(board_path, axis=0),
                                                          axis=1))])
    via = board.board_p_about_target([[v.angle, v.radius, v.height]
                                      for v in board.seating_motion.via[:-1]])
    rows = [int(np.argmin(np.linalg.norm(board_path - point, axis=1))) for point in via]
    marks = [float(np.interp(arc[row], np.concatenate([[0.0], reached]), times))
             for row in rows]
    return JointPath(times, np.vstack([q_start, targets])), marks
