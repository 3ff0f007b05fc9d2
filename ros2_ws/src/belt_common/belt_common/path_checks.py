"""Independent checks of a joint path against what every path the robot follows must keep
(no rclpy): joint limits, joint velocities, the gripper's speed, the tool's tilt from the
board's normal, and clearance from the board and pulleys, at the path's timesteps and
between them.

Nothing here comes from whoever made the path: positions and orientations come from fresh
Pinocchio forward kinematics, distances from coal on the robot/board collision model. The
planner's verifier adds its own task checks (waypoints, goal, belt force) to these; the
policy server refuses a learned path that fails them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics

# The unit of each kind of violation the project's checks report.
UNITS = {'start': 'rad', 'joint_limits': 'rad', 'velocity': 'rad/s', 'speed': 'm/s',
         'waypoint': 'm', 'via_box': 'm', 'goal': 'm', 'orientation': '(sine of the tilt)',
         'collision': 'm', 'swept_collision': 'm', 'force': 'N'}
# Between timesteps a path may come closer than the clearance, but never touch.
SWEPT_CLEARANCE = 0.0
# Relative: a timing computed to meet a limit exactly leaves rounding of that order.
RELATIVE_ROUNDING = 1e-9


@dataclass(frozen=True)
class PathBounds:
    velocity_scale: float       # fraction of the URDF joint velocity limits
    speed: float                # m/s, the gripper's
    max_tilt: float             # rad, between the tool's z axis and the board's downward normal
    clearance: float            # m, robot to board and pulleys at the path's timesteps
    tilt_tolerance: float       # of the tilt's sine
    clearance_tolerance: float  # m


@dataclass(frozen=True)
class PathCheck:
    violations: dict[str, float]   # worst violation per kind, natural units (0: none)
    tolerances: dict[str, float]
    min_distance: float            # m, smallest robot/board distance, timesteps and between
    where: dict[str, int]          # timestep of each worst violation beyond its tolerance

    @property
    def passed(self) -> bool:
        return all(self.violations[kind] <= self.tolerances[kind] for kind in self.violations)

    def failures(self) -> list[str]:
        """One phrase per violated kind: by how much, where, against what tolerance."""
        return [f'{kind} violated by {self.violations[kind]:.4g} {UNITS[kind]}'
                + (f' at timestep {self.where[kind]}' if kind in self.where else '')
                + f' (tolerance {self.tolerances[kind]:.3g})' for kind in self.violations
                if self.violations[kind] > self.tolerances[kind]]


def worst(values: np.ndarray, offset: int = 0) -> tuple[float, int]:
    """Largest positive value and its index (plus offset); 0 where none is positive."""
    if not len(values):
        return 0.0, offset
    index = int(np.argmax(values))
    return float(max(values[index], 0.0)), index + offset


def gripper_poses(path: JointPath, kinematics: Kinematics) -> list[pin.SE3]:
    """The gripper point's pose at each timestep, by fresh forward kinematics."""
    model = kinematics.model
    data = model.createData()
    gripper = kinematics.frame_id(kinematics.config.gripper_frame)
    poses = []
    for q in path.positions:
        pin.forwardKinematics(model, data, q)
        poses.append(pin.updateFramePlacement(model, data, gripper).copy())
    return poses


def check_path(path: JointPath, kinematics: Kinematics, collision_model: pin.GeometryModel,
               base_R_board: np.ndarray, bounds: PathBounds,
               subdivisions: int = 4) -> PathCheck:
    """Worst violation of each kind along `path`; distances also at `subdivisions - 1`
    points between consecutive timesteps (linear in joint space, as a controller moves)."""
    Q, model = path.positions, kinematics.model
    data, collision_data = model.createData(), collision_model.createData()

    def distance(q: np.ndarray) -> float:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, collision_model, collision_data)
        nearest = pin.computeDistances(collision_model, collision_data)  # every pair
        return collision_data.distanceResults[nearest].min_distance

    poses = gripper_poses(path, kinematics)
    positions = np.array([pose.translation for pose in poses])
    board_R_base = np.asarray(base_R_board).T
    tilt = np.array([np.max(np.abs((board_R_base @ pose.rotation[:, 2])[:2])) for pose in poses])
    step_distances = np.array([distance(q) for q in Q])
    between = np.array([distance(Q[t] + fraction * (Q[t + 1] - Q[t]))
                        for t in range(len(Q) - 1)
                        for fraction in np.arange(1, subdivisions) / subdivisions])
    durations = np.diff(path.times)
    limits = kinematics.config.urdf_limits.velocity * bounds.velocity_scale
    gripper_speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / durations

    violations, where = {}, {}
    violations['joint_limits'], where['joint_limits'] = worst(
        np.maximum(Q - kinematics.upper, kinematics.lower - Q).max(axis=1))
    violations['velocity'], where['velocity'] = worst(
        (np.abs(np.diff(Q, axis=0)) / durations[:, None]
         - limits * (1 + RELATIVE_ROUNDING)).max(axis=1), 1)
    violations['speed'], where['speed'] = worst(
        gripper_speed - bounds.speed * (1 + RELATIVE_ROUNDING), 1)
    violations['orientation'], where['orientation'] = worst(
        tilt[1:] - np.sin(bounds.max_tilt), 1)
    violations['collision'], where['collision'] = worst(bounds.clearance - step_distances[1:], 1)
    violations['swept_collision'], index = worst(SWEPT_CLEARANCE - between)
    where['swept_collision'] = index // max(subdivisions - 1, 1)
    tolerances = {'joint_limits': 1e-9, 'velocity': 1e-9, 'speed': 1e-9,
                  'orientation': bounds.tilt_tolerance,
                  'collision': bounds.clearance_tolerance, 'swept_collision': 0.0}
    return PathCheck(violations, tolerances,
                     float(min(step_distances.min(), between.min(initial=np.inf))),
                     {kind: t for kind, t in where.items()
                      if violations[kind] > tolerances[kind]})
