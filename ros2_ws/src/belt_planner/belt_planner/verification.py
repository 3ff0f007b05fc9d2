"""Independent check of a planned path against every constraint (no rclpy).

Nothing here comes from the optimiser's linearisations: positions and orientations come
from fresh Pinocchio forward kinematics, distances from coal on the robot/board collision
model (also between timesteps, where the optimiser does not look), forces from the belt
model along the path's actual timing. The optimiser's claim of success is only believed
when this agrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_common.parameter_schema import Params
from belt_common.path_checks import PathBounds, PathCheck, check_path, gripper_poses, worst
from belt_description.task_board import TaskBoard
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import hunt_crossley, via_tolerance
from belt_planner.problem import BeltTask


@dataclass(frozen=True)
class Verification(PathCheck):
    forces: np.ndarray             # (T,) N, belt force at each timestep


def verify_path(path: JointPath, task: BeltTask, kinematics: Kinematics,
                collision_model: pin.GeometryModel, belt: BeltModel, config: Params,
                subdivisions: int = 4) -> Verification:
    """Worst violation of each constraint kind along `path` (timesteps = plan timesteps):
    what every path must keep (belt_common.path_checks: joint limits and velocities, the
    gripper's speed within the seating motion's, tilt, clearance at and between timesteps),
    then the task's own: the start, each waypoint, the path's gripper point at each
    waypoint's timestep in the tolerance box of the board's seating via point (`via_box`:
    how far outside, in metres, the box grown by the waypoint tolerance), the goal and the
    belt force along the path's actual timing.
    """
    board, tol = task.board, config.tolerances
    bounds = PathBounds(velocity_scale=config.path.velocity_scale, speed=board.seating_motion.speed,
                        max_tilt=config.orientation.max_tilt, clearance=config.collision.d_safe,
                        tilt_tolerance=tol.tilt, clearance_tolerance=tol.collision)
    common = check_path(path, kinematics, collision_model, board.base_T_board[:3, :3], bounds,
                        subdivisions)
    positions = np.array([pose.translation for pose in gripper_poses(path, kinematics)])
    elongation = belt.state(positions).elongation
    rate = np.zeros(len(positions))
    rate[1:] = np.diff(elongation) / np.diff(path.times)
    forces = hunt_crossley(config).force(elongation, rate)
    steps = [t for t, _ in task.waypoints]
    waypoint_misses = np.array([np.linalg.norm(positions[t] - target)
                                for t, target in task.waypoints])
    via_excess = _via_box_excess(board, positions[steps] if steps else np.zeros((0, 3)), config)

    violations, where = dict(common.violations), {}
    violations['start'] = float(np.max(np.abs(path.positions[0] - np.asarray(task.q_start,
                                                                              float))))
    violations['waypoint'], index = worst(waypoint_misses)
    if steps:
        where['waypoint'] = steps[index]
    violations['via_box'], index = worst(via_excess)
    if steps:
        where['via_box'] = steps[index]
    violations['goal'] = float(np.linalg.norm(positions[-1] - task.base_p_goal))
    violations['force'], where['force'] = worst(
        np.maximum(forces[1:] - config.force.upper, config.force.lower - forces[1:]), 1)
    # Waypoint and goal errors are checked as distances, the optimiser's per axis: allow
    # the diagonal of its tolerance box.
    tolerances = {**common.tolerances, 'start': 1e-9,
                  'waypoint': np.sqrt(3.0) * tol.waypoint, 'via_box': 1e-9,
                  'goal': np.sqrt(3.0) * tol.goal, 'force': tol.force}
    where = {**common.where, **{kind: t for kind, t in where.items()
                                if violations[kind] > tolerances[kind]}}
    return Verification(violations, tolerances, common.min_distance, where, forces)


def _via_box_excess(board: TaskBoard, base_points: np.ndarray,
                    config: Params) -> np.ndarray:
    """How far (m) each gripper point lies outside the tolerance box of its seating via
    point (the box grown by the waypoint tolerance), computed from the board alone."""
    via = np.array([[v.angle, v.radius, v.height] for v in board.seating_motion.via[:-1]])
    if len(base_points) != len(via):
        raise ValueError(f'{len(base_points)} waypoints for {len(via)} seating via points')
    if not len(via):
        return np.zeros(0)
    target = board.target_pulley
    board_p = (base_points - board.base_T_board[:3, 3]) @ board.base_T_board[:3, :3]
    offset = board_p[:, :2] - target.board_p_center[:2]
    outward = target.board_p_center[:2] - board.start_pulley.board_p_center[:2]
    angle = np.arctan2(offset[:, 1], offset[:, 0]) - np.arctan2(outward[1], outward[0])
    angle_error = np.abs(np.angle(np.exp(1j * (angle - via[:, 0]))))
    radius = np.linalg.norm(offset, axis=1)
    # The box grown by how far a path may miss a waypoint (the waypoint check's distance).
    box, reach = via_tolerance(config), np.sqrt(3.0) * config.tolerances.waypoint
    return np.max(np.column_stack([
        (angle_error - box.angle) * radius - reach,
        np.abs(radius - via[:, 1]) - box.radius - reach,
        np.abs(board_p[:, 2] - target.groove_height - via[:, 2]) - box.height - reach,
    ]), axis=1)
