"""The belt task as a TrajOpt problem: variables, cost, bounds and nonconvex constraints.

Variables: the joint configurations q_0 ... q_{T-1} (driver order), flattened. Cost:
the joint-space path length `w sum_t |q_{t+1} - q_t|^2`, its weight w set against the
penalty coefficients below (w = 1e4: a 1e-3 rad^2 longer path costs what a 1 cm waypoint
miss does at the first penalty; a cost weighted up makes the subproblems less like linear
programmes, which OSQP solves in far fewer iterations).
Hard: q_0 = start, joint limits (and the trust box, added by the optimiser). Penalised,
linearised at each iterate:
- `waypoint`, `goal`: the gripper point at its timestep equals the target (equalities);
- `orientation`: the tool z axis stays within `max_tilt` of straight down into the board
  (its board-frame x and y components within +-sin(max_tilt));
- `collision`: `d_safe - sd <= 0` for every robot/board pair with signed distance
  `sd < d_check`, with `sd(q) ~ sd(q0) - n^T J_p(q0) dq` (n the contact normal from the
  robot to the board, J_p the Jacobian of the robot's witness point);
- `force`: `f_lower <= F_t <= f_upper` with F the Hunt-Crossley force of the belt model's
  elongation, its rate a backward difference over the nominal timestep. Where the belt is
  slack the force is zero and flat, which would leave the optimiser no direction; the
  lower bound therefore uses the force extended below the elongation d_low that gives
  f_lower by its tangent there, `F(d_low) + F'(d_low) (d - d_low)`: the same feasible set,
  but a violation that grows with the slack and a slope that points back into tension.
No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from belt_common.kinematics import Kinematics
from belt_common.parameter_schema import Params
from belt_description.task_board import TaskBoard
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import hunt_crossley
from belt_planner.trajopt import ConstraintBlock

# Penalty weight per natural unit: 1 cm of position, 0.1 of tilt sine, 1 cm of clearance
# and 10 N of force each weigh one unit.
COEFFICIENTS = {'waypoint': 100.0, 'goal': 100.0, 'orientation': 10.0, 'collision': 100.0,
                'force': 0.1}


class PlanningError(ValueError):
    """The request cannot be planned; says why in one line, with the numbers.

    `cause` names the check that refused it: 'request' (malformed input, settings),
    'target_region', 'goal_force', 'via_force', 'start_collision', 'start_force',
    'workspace', 'reach', 'via_collision', 'goal_collision'.
    """

    def __init__(self, message: str, cause: str = 'request') -> None:
        super().__init__(message)
        self.cause = cause


@dataclass(frozen=True)
class BeltTask:
    """One planning problem: where to start, where to pass, where to end."""
    q_start: np.ndarray                               # (dof,)
    waypoints: tuple[tuple[int, np.ndarray], ...]     # (timestep, base_p_gripper)
    base_p_goal: np.ndarray                           # gripper point at the last timestep
    board: TaskBoard                                  # with the target pulley where asked
    via: np.ndarray | None = None    # (K, 3) the waypoints as [angle, radius, height] about
    #                                  the target pulley (None: waypoints given directly)


@dataclass
class PathState:
    """Kinematic and belt quantities of every timestep of a path."""
    positions: np.ndarray       # (T, 3) gripper point, base frame
    z_axes: np.ndarray          # (T, 3) tool z axis, base frame
    jac_position: np.ndarray | None    # (T, 3, dof)
    jac_z_axis: np.ndarray | None      # (T, 3, dof)
    contacts: list[list[tuple[float, np.ndarray]]]  # per timestep: (sd, d sd/dq) for close pairs
    min_distance: np.ndarray    # (T,) smallest signed distance to the board
    closest_pair: list[str]


class PathEvaluator:
    """FK, Jacobians and robot/board signed distances of a path, on Pinocchio and coal."""

    def __init__(self, kinematics: Kinematics, collision_model: pin.GeometryModel) -> None:
        self.kinematics = kinematics
        self.model = kinematics.model
        self.data = self.model.createData()
        self.collision_model = collision_model
        self.collision_data = collision_model.createData()
        self.gripper = kinematics.frame_id(kinematics.config.gripper_frame)
        self.pair_names = [
            f'{collision_model.geometryObjects[p.first].name}/'
            f'{collision_model.geometryObjects[p.second].name}'
            for p in collision_model.collisionPairs]
        self.pair_joints = [collision_model.geometryObjects[p.first].parentJoint
                            for p in collision_model.collisionPairs]
        self.active = list(range(len(self.pair_names)))   # the pairs measured (see focus)

    def reset(self) -> None:
        """Forget coal's warm-start guesses and any focus, so a solve depends on its inputs
        only and every pair is measured."""
        self.collision_data = self.collision_model.createData()
        self.active = list(range(len(self.pair_names)))

    def focus(self, Q: np.ndarray, margin: float) -> None:
        """Measure from now on only the pairs that come within `margin` of each other
        somewhere along Q (a seed path): a broad phase. Most robot/board pairs (the upper
        arm and the far pulley, say) stay tens of centimetres apart, and reading their
        distances cost the optimiser more than computing them. The verifier measures every
        pair, so a pair that the optimiser's path brings closer than this never passes."""
        self.reset()
        nearest = np.full(len(self.pair_names), np.inf)
        for q in Q:
            self._place(q)
            pin.computeDistances(self.collision_model, self.collision_data)
            nearest = np.minimum(nearest, [r.min_distance
                                           for r in self.collision_data.distanceResults])
        self.active = [int(index) for index in np.flatnonzero(nearest < margin)]
        for index in np.flatnonzero(nearest >= margin):
            self.collision_data.deactivateCollisionPair(int(index))

    def _place(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.collision_model,
                                     self.collision_data)

    def evaluate(self, Q: np.ndarray, jacobians: bool, d_check: float) -> PathState:
        T, dof = Q.shape
        positions, z_axes = np.zeros((T, 3)), np.zeros((T, 3))
        jac_position = np.zeros((T, 3, dof)) if jacobians else None
        jac_z_axis = np.zeros((T, 3, dof)) if jacobians else None
        contacts, min_distance, closest = [], np.zeros(T), []
        model, data = self.model, self.data
        for t, q in enumerate(Q):
            if jacobians:
                pin.computeJointJacobians(model, data, q)
            else:
                pin.forwardKinematics(model, data, q)
            placement = pin.updateFramePlacement(model, data, self.gripper)
            positions[t] = placement.translation
            z_axes[t] = placement.rotation[:, 2]
            if jacobians:
                frame_jacobian = pin.getFrameJacobian(model, data, self.gripper,
                                                      pin.LOCAL_WORLD_ALIGNED)
                jac_position[t] = frame_jacobian[:3]
                # d z / dq = omega x z = -[z]x omega
                jac_z_axis[t] = -pin.skew(z_axes[t]) @ frame_jacobian[3:]
            pin.updateGeometryPlacements(model, data, self.collision_model,
                                         self.collision_data)
            # The nearest of the measured pairs (pinocchio returns its index).
            nearest = pin.computeDistances(self.collision_model, self.collision_data)
            results = self.collision_data.distanceResults
            min_distance[t], step_contacts = results[nearest].min_distance, []
            closest.append(self.pair_names[nearest])
            for index in self.active:
                if results[index].min_distance >= d_check:
                    continue
                gradient = None
                if jacobians:
                    result = results[int(index)]
                    joint = self.pair_joints[index]
                    joint_jacobian = pin.getJointJacobian(model, data, joint,
                                                          pin.LOCAL_WORLD_ALIGNED)
                    lever = result.getNearestPoint1() - data.oMi[joint].translation
                    witness_jacobian = joint_jacobian[:3] - pin.skew(lever) @ joint_jacobian[3:]
                    # The normal points from the robot to the board: moving the robot's
                    # witness point along it closes the gap.
                    gradient = -result.normal @ witness_jacobian
                step_contacts.append((float(results[index].min_distance), gradient))
            contacts.append(step_contacts)
        return PathState(positions, z_axes, jac_position, jac_z_axis, contacts, min_distance,
                         closest)


def path_length_hessian(timesteps: int, dof: int, weight: float = 1.0) -> sp.csc_matrix:
    """P with 1/2 x^T P x = weight * sum_t |q_{t+1} - q_t|^2 for x = Q.ravel()."""
    difference = sp.diags([-np.ones(timesteps - 1), np.ones(timesteps - 1)], [0, 1],
                          shape=(timesteps - 1, timesteps))
    return sp.csc_matrix(2.0 * weight * sp.kron(difference.T @ difference, sp.eye(dof)))


class BeltPathProblem:
    """Cost, bounds and constraint callback for the SCO, for one BeltTask."""

    def __init__(self, evaluator: PathEvaluator, config: Params, task: BeltTask) -> None:
        self.evaluator = evaluator
        evaluator.reset()
        self.config = config
        self.hunt_crossley = hunt_crossley(config)  # the belt force law, built once
        self.task = task
        self.belt = BeltModel(task.board)
        kinematics = evaluator.kinematics
        self.T, self.dof = config.path.timesteps, kinematics.dof
        self.lower = np.tile(kinematics.lower, self.T)
        self.upper = np.tile(kinematics.upper, self.T)
        self.lower[:self.dof] = self.upper[:self.dof] = task.q_start
        self.cost_hessian = path_length_hessian(self.T, self.dof, config.path.length_weight)
        self.dt = config.path.nominal_duration / (self.T - 1)
        self.board_R_base = task.board.base_T_board[:3, :3].T
        self.lower_band_elongation = self.hunt_crossley.elongation_for_force(
            max(config.force.lower, 1e-3))

    def columns(self, t: int) -> np.ndarray:
        return np.arange(t * self.dof, (t + 1) * self.dof)

    def forces(self, state: PathState, dt: float) -> tuple[np.ndarray, np.ndarray, object]:
        belt = self.belt.state(state.positions)
        rate = np.zeros(self.T)
        rate[1:] = np.diff(belt.elongation) / dt
        return self.hunt_crossley.force(belt.elongation, rate), rate, belt

    def constraints(self, x: np.ndarray, jacobians: bool) -> list[ConstraintBlock]:
        Q = x.reshape(self.T, self.dof)
        config, task = self.config, self.task
        state = self.evaluator.evaluate(Q, jacobians, config.collision.d_check)
        n = len(x)
        blocks = []

        def block(kind: str, equality: bool, rows: list[tuple[float, dict[int, np.ndarray]]],
                  tolerance: float) -> ConstraintBlock:
            values = np.array([value for value, _ in rows])
            jacobian = None
            if jacobians:
                data, indices, pointers = [], [], [0]
                for _, parts in rows:
                    for t, gradient in parts.items():
                        data.append(gradient)
                        indices.append(self.columns(t))
                    pointers.append(pointers[-1] + self.dof * len(parts))
                jacobian = sp.csr_matrix(
                    (np.concatenate(data) if data else np.zeros(0),
                     np.concatenate(indices) if indices else np.zeros(0, dtype=int), pointers),
                    shape=(len(rows), n))
            return ConstraintBlock(kind, equality, values, COEFFICIENTS[kind], tolerance,
                                   jacobian)

        def point_rows(t: int, target: np.ndarray) -> list:
            return [(state.positions[t, axis] - target[axis],
                     {t: state.jac_position[t, axis]} if jacobians else {})
                    for axis in range(3)]

        waypoint_rows = []
        for t, target in task.waypoints:
            waypoint_rows += point_rows(t, target)
        blocks.append(block('waypoint', True, waypoint_rows, config.tolerances.waypoint))
        blocks.append(block('goal', True, point_rows(self.T - 1, task.base_p_goal),
                            config.tolerances.goal))

        limit = np.sin(config.orientation.max_tilt)
        board_z = state.z_axes @ self.board_R_base.T
        tilt_rows = []
        for t in range(1, self.T):
            for axis in range(2):
                gradient = (self.board_R_base[axis] @ state.jac_z_axis[t]) if jacobians else None
                for sign in (1.0, -1.0):
                    tilt_rows.append((sign * board_z[t, axis] - limit,
                                      {t: sign * gradient} if jacobians else {}))
        blocks.append(block('orientation', False, tilt_rows, config.tolerances.tilt))

        collision_rows = [(config.collision.d_safe - distance, {t: -gradient} if jacobians else {})
                          for t in range(1, self.T) for distance, gradient in state.contacts[t]]
        blocks.append(block('collision', False, collision_rows, config.tolerances.collision))

        force, rate, belt = self.forces(state, self.dt)
        hc = self.hunt_crossley
        slope_d, slope_rate = hc.force_derivatives(belt.elongation, rate)
        d_low = self.lower_band_elongation
        below = belt.elongation < d_low
        low_slope = hc.force_derivatives(np.array([d_low]), np.zeros(1))[0][0]
        extended = np.where(below, hc.force(d_low) + low_slope * (belt.elongation - d_low),
                            force)
        if jacobians:
            length_jacobian = np.einsum('ti,tij->tj', belt.gradient, state.jac_position)
        force_rows = []
        for t in range(1, self.T):
            upper_parts, lower_parts = {}, {}
            if jacobians:
                # F_t depends on q_t (elongation and rate) and on q_{t-1} (rate).
                current = (slope_d[t] + slope_rate[t] / self.dt) * length_jacobian[t]
                previous = -(slope_rate[t] / self.dt) * length_jacobian[t - 1]
                upper_parts = {t: current, t - 1: previous}
                lower_parts = ({t: -low_slope * length_jacobian[t]} if below[t]
                               else {t: -current, t - 1: -previous})
            force_rows.append((force[t] - config.force.upper, upper_parts))
            force_rows.append((config.force.lower - extended[t], lower_parts))
        blocks.append(block('force', False, force_rows, config.tolerances.force))
        return blocks

    def polyline(self, knots: list[int], configurations: np.ndarray) -> np.ndarray:
        """(T, dof) joint-space polyline through configurations at timesteps `knots`."""
        steps = np.arange(self.T)
        return np.column_stack([np.interp(steps, knots, configurations[:, j])
                                for j in range(self.dof)])
