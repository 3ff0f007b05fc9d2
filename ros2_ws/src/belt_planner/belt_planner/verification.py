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
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import PlannerConfig

# A path may clip d_safe between timesteps by this much, but never touch the board.
SWEPT_CLEARANCE = 0.0


@dataclass(frozen=True)
class Verification:
    violations: dict[str, float]   # worst violation per constraint kind, natural units
    tolerances: dict[str, float]
    forces: np.ndarray             # (T,) N, belt force at each timestep
    min_distance: float            # m, smallest robot/board distance, timesteps and between

    @property
    def passed(self) -> bool:
        return all(self.violations[kind] <= self.tolerances[kind] for kind in self.violations)

    def failures(self) -> list[str]:
        return [f'{kind} violated by {self.violations[kind]:.4g} (tolerance '
                f'{self.tolerances[kind]:.3g})' for kind in self.violations
                if self.violations[kind] > self.tolerances[kind]]


def verify_path(path: JointPath, q_start: np.ndarray,
                waypoints: tuple[tuple[int, np.ndarray], ...], base_p_goal: np.ndarray,
                kinematics: Kinematics, collision_model: pin.GeometryModel, belt: BeltModel,
                config: PlannerConfig, subdivisions: int = 4) -> Verification:
    """Worst violation of each constraint kind along `path` (timesteps = plan timesteps)."""
    Q, model = path.positions, kinematics.model
    data, collision_data = model.createData(), collision_model.createData()
    gripper = kinematics.frame_id(kinematics.config.gripper_frame)
    limits = kinematics.config.urdf_limits.velocity * config.velocity_scale

    def gripper_pose(q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, gripper)

    def distance(q: np.ndarray) -> float:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, collision_model, collision_data)
        pin.computeDistances(collision_model, collision_data)
        return min(result.min_distance for result in collision_data.distanceResults)

    poses = [gripper_pose(q) for q in Q]
    positions = np.array([pose.translation for pose in poses])
    board_R_base = belt.board.base_T_board[:3, :3].T
    tilt = np.array([np.max(np.abs((board_R_base @ pose.rotation[:, 2])[:2])) for pose in poses])
    step_distances = np.array([distance(q) for q in Q])
    between = [distance(Q[t] + fraction * (Q[t + 1] - Q[t]))
               for t in range(len(Q) - 1)
               for fraction in np.arange(1, subdivisions) / subdivisions]
    elongation = belt.state(positions).elongation
    rate = np.zeros(len(Q))
    rate[1:] = np.diff(elongation) / np.diff(path.times)
    forces = config.hunt_crossley.force(elongation, rate)
    lower, upper = kinematics.lower, kinematics.upper

    violations = {
        'start': float(np.max(np.abs(Q[0] - q_start))),
        'joint_limits': float(max(np.max(Q - upper), np.max(lower - Q), 0.0)),
        'velocity': float(max(np.max(np.abs(np.diff(Q, axis=0)) / np.diff(path.times)[:, None]
                                     - limits), 0.0)),
        'waypoint': float(max((np.linalg.norm(positions[t] - target) for t, target in waypoints),
                              default=0.0)),
        'goal': float(np.linalg.norm(positions[-1] - base_p_goal)),
        'orientation': float(max(np.max(tilt[1:]) - np.sin(config.max_tilt), 0.0)),
        'collision': float(max(np.max(config.d_safe - step_distances[1:]), 0.0)),
        'swept_collision': float(max(SWEPT_CLEARANCE - min(between, default=np.inf), 0.0)),
        'force': float(max(np.max(forces[1:] - config.force_upper),
                           np.max(config.force_lower - forces[1:]), 0.0)),
    }
    tol = config.tolerances
    # Waypoint and goal errors are checked as distances, the optimiser's per axis: allow
    # the diagonal of its tolerance box.
    tolerances = {'start': 1e-9, 'joint_limits': 1e-9, 'velocity': 1e-9,
                  'waypoint': np.sqrt(3.0) * tol.waypoint, 'goal': np.sqrt(3.0) * tol.goal,
                  'orientation': tol.tilt, 'collision': tol.collision, 'swept_collision': 0.0,
                  'force': tol.force}
    return Verification(violations, tolerances, forces,
                        float(min(step_distances.min(), min(between, default=np.inf))))
