"""Independent check of a planned path against every constraint (no rclpy).

Nothing here comes from the optimiser's linearisations: positions and orientations come
from fresh Pinocchio forward kinematics, distances from coal on the robot/board collision
model (also between timesteps, where the optimiser does not look), forces from the belt
model along the path's actual timing. The optimiser's claim of success is only believed
when this agrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_description.task_board import TaskBoard
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import PlannerConfig
from belt_planner.problem import BeltTask

# A path may clip d_safe between timesteps by this much, but never touch the board.
SWEPT_CLEARANCE = 0.0
UNITS = {'start': 'rad', 'joint_limits': 'rad', 'velocity': 'rad/s', 'speed': 'm/s',
         'waypoint': 'm', 'via_box': 'm', 'goal': 'm', 'orientation': '(sine of the tilt)',
         'collision': 'm', 'swept_collision': 'm', 'force': 'N'}


@dataclass(frozen=True)
class Verification:
    violations: dict[str, float]   # worst violation per constraint kind, natural units
    tolerances: dict[str, float]
    forces: np.ndarray             # (T,) N, belt force at each timestep
    min_distance: float            # m, smallest robot/board distance, timesteps and between
    where: dict[str, int] = field(default_factory=dict)  # timestep of each worst violation

    @property
    def passed(self) -> bool:
        return all(self.violations[kind] <= self.tolerances[kind] for kind in self.violations)

    def failures(self) -> list[str]:
        """One phrase per violated kind: by how much, where, against what tolerance."""
        return [f'{kind} violated by {self.violations[kind]:.4g} {UNITS[kind]}'
                + (f' at timestep {self.where[kind]}' if kind in self.where else '')
                + f' (tolerance {self.tolerances[kind]:.3g})' for kind in self.violations
                if self.violations[kind] > self.tolerances[kind]]


def _worst(values: np.ndarray, offset: int = 0) -> tuple[float, int]:
    """Largest positive value and its index (plus offset); 0 where none is positive."""
    if not len(values):
        return 0.0, offset
    index = int(np.argmax(values))
    return float(max(values[index], 0.0)), index + offset


def verify_path(path: JointPath, task: BeltTask, kinematics: Kinematics,
                collision_model: pin.GeometryModel, belt: BeltModel, config: PlannerConfig,
                subdivisions: int = 4) -> Verification:
    """Worst violation of each constraint kind along `path` (timesteps = plan timesteps).

    Beyond the task's own waypoints, the path's gripper point at each waypoint's timestep
    must lie in the tolerance box of the task board's seating via point (`via_box`: how
    far outside, in metres, the box grown by the waypoint tolerance), and the gripper
    must never move faster than the seating motion's speed (`speed`).
    """
    Q, model = path.positions, kinematics.model
    data, collision_data = model.createData(), collision_model.createData()
    gripper = kinematics.frame_id(kinematics.config.gripper_frame)
    limits = kinematics.config.urdf_limits.velocity * config.velocity_scale
    board = task.board

    def gripper_pose(q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, gripper)

    def distance(q: np.ndarray) -> float:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, collision_model, collision_data)
        nearest = pin.computeDistances(collision_model, collision_data)  # every pair
        return collision_data.distanceResults[nearest].min_distance

    poses = [gripper_pose(q) for q in Q]
    positions = np.array([pose.translation for pose in poses])
    board_R_base = board.base_T_board[:3, :3].T
    tilt = np.array([np.max(np.abs((board_R_base @ pose.rotation[:, 2])[:2])) for pose in poses])
    step_distances = np.array([distance(q) for q in Q])
    between = np.array([distance(Q[t] + fraction * (Q[t + 1] - Q[t]))
                        for t in range(len(Q) - 1)
                        for fraction in np.arange(1, subdivisions) / subdivisions])
    elongation = belt.state(positions).elongation
    durations = np.diff(path.times)
    rate = np.zeros(len(Q))
    rate[1:] = np.diff(elongation) / durations
    forces = config.hunt_crossley.force(elongation, rate)
    lower, upper = kinematics.lower, kinematics.upper
    gripper_speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / durations
    speed_limit = board.seating_motion.speed

    steps = [t for t, _ in task.waypoints]
    waypoint_misses = np.array([np.linalg.norm(positions[t] - target)
                                for t, target in task.waypoints])
    via_excess = _via_box_excess(board, positions[steps] if steps else np.zeros((0, 3)), config)

    violations, where = {}, {}
    violations['start'] = float(np.max(np.abs(Q[0] - np.asarray(task.q_start, float))))
    violations['joint_limits'], where['joint_limits'] = _worst(
        np.maximum(Q - upper, lower - Q).max(axis=1))
    violations['velocity'], where['velocity'] = _worst(
        (np.abs(np.diff(Q, axis=0)) / durations[:, None] - limits).max(axis=1), 1)
    # Relative: the timing divides by the limit, which leaves rounding of that order.
    violations['speed'], where['speed'] = _worst(gripper_speed - speed_limit * (1 + 1e-9), 1)
    violations['waypoint'], index = _worst(waypoint_misses)
    if steps:
        where['waypoint'] = steps[index]
    violations['via_box'], index = _worst(via_excess)
    if steps:
        where['via_box'] = steps[index]
    violations['goal'] = float(np.linalg.norm(positions[-1] - task.base_p_goal))
    violations['orientation'], where['orientation'] = _worst(
        tilt[1:] - np.sin(config.max_tilt), 1)
    violations['collision'], where['collision'] = _worst(config.d_safe - step_distances[1:], 1)
    violations['swept_collision'], index = _worst(SWEPT_CLEARANCE - between)
    where['swept_collision'] = index // max(subdivisions - 1, 1)
    violations['force'], where['force'] = _worst(
        np.maximum(forces[1:] - config.force_upper, config.force_lower - forces[1:]), 1)
    tol = config.tolerances
    # Waypoint and goal errors are checked as distances, the optimiser's per axis: allow
    # the diagonal of its tolerance box.
    tolerances = {'start': 1e-9, 'joint_limits': 1e-9, 'velocity': 1e-9, 'speed': 1e-9,
                  'waypoint': np.sqrt(3.0) * tol.waypoint, 'via_box': 1e-9,
                  'goal': np.sqrt(3.0) * tol.goal, 'orientation': tol.tilt,
                  'collision': tol.collision, 'swept_collision': 0.0, 'force': tol.force}
    where = {kind: t for kind, t in where.items() if violations[kind] > tolerances[kind]}
    return Verification(violations, tolerances, forces,
                        float(min(step_distances.min(), between.min(initial=np.inf))), where)


def _via_box_excess(board: TaskBoard, base_points: np.ndarray,
                    config: PlannerConfig) -> np.ndarray:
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
    box, reach = config.via_tolerance, np.sqrt(3.0) * config.tolerances.waypoint
    return np.max(np.column_stack([
        (angle_error - box.angle) * radius - reach,
        np.abs(radius - via[:, 1]) - box.radius - reach,
        np.abs(board_p[:, 2] - target.groove_height - via[:, 2]) - box.height - reach,
    ]), axis=1)
