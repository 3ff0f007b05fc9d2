"""Offline belt paths: task set-up, the SCO solve, timing and verification (no rclpy)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from belt_common.collision import build_collision_model
from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_description.task_board import TaskBoard, load_task_board
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import PlannerConfig, Waypoint
from belt_planner.problem import BeltPathProblem, BeltTask, PathEvaluator, PlanningError
from belt_planner.trajopt import SequentialConvexOptimizer
from belt_planner.verification import Verification, verify_path

# How far a requested target pulley may sit from the task board's nominal one.
MAX_TARGET_OFFSET = 0.02  # m


@dataclass(frozen=True)
class Plan:
    success: bool
    message: str                 # one line: what happened
    path: JointPath              # timed joint path (the seed's when the solve failed)
    gripper_poses: np.ndarray    # (T, 4, 4) base_T_gripper
    elongation: np.ndarray       # (T,) m, belt model
    forces: np.ndarray           # (T,) N, predicted belt force along the timed path
    status: str
    iterations: int
    penalty_increases: int
    solve_time: float            # s, SCO only
    worst_violation: dict[str, float]   # independent verification, natural units
    waypoints: tuple[tuple[int, np.ndarray], ...]

    def diagnostics(self) -> dict:
        return {'success': self.success, 'status': self.status, 'message': self.message,
                'iterations': self.iterations, 'penalty_increases': self.penalty_increases,
                'solve_time_s': self.solve_time, 'duration_s': self.path.duration,
                'worst_violation': dict(self.worst_violation),
                'force_min_n': float(self.forces[1:].min()),
                'force_max_n': float(self.forces[1:].max())}


class OfflinePlanner:
    """Plans gripper paths that carry the belt over the target pulley, for one robot/board."""

    def __init__(self, config: PlannerConfig, kinematics: Kinematics | None = None,
                 board: TaskBoard | None = None) -> None:
        self.config = config
        self.kinematics = kinematics or Kinematics()
        self.board = board or load_task_board()
        self._evaluators: dict[tuple[float, float], tuple[TaskBoard, PathEvaluator]] = {}

    def board_with_target_at(self, base_p_target: np.ndarray | None) -> tuple[TaskBoard,
                                                                              PathEvaluator]:
        """The board with its target pulley moved to a requested groove centre (base frame)."""
        offset = np.zeros(2)
        if base_p_target is not None:
            board_p = (self.board.base_T_board[:3, :3].T
                       @ (np.asarray(base_p_target, dtype=float) - self.board.base_T_board[:3, 3]))
            target = self.board.target_pulley
            nominal = np.append(target.board_p_center[:2], target.groove_height)
            error = board_p - nominal
            if abs(error[2]) > 1e-3 or np.linalg.norm(error[:2]) > MAX_TARGET_OFFSET:
                raise PlanningError(
                    f'target pulley at {np.round(board_p, 4).tolist()} (board frame) is '
                    f'{np.linalg.norm(error) * 1000:.1f} mm from the task board\'s '
                    f'{target.name} pulley groove; at most {MAX_TARGET_OFFSET * 1000:.0f} mm '
                    f'in the plate plane is accepted')
            offset = np.round(error[:2], 6)
        key = (float(offset[0]), float(offset[1]))
        if key not in self._evaluators:
            board = self.board
            if np.any(offset):
                target = board.target_pulley
                moved = dataclasses.replace(
                    target, board_p_center=target.board_p_center + np.append(offset, 0.0))
                board = dataclasses.replace(board, pulleys={**board.pulleys, target.name: moved})
            self._evaluators[key] = (board, PathEvaluator(
                self.kinematics, build_collision_model(self.kinematics, board)))
        return self._evaluators[key]

    def task(self, q_start: np.ndarray, base_p_target: np.ndarray | None = None,
             waypoints: tuple[Waypoint, ...] | None = None) -> tuple[BeltTask, PathEvaluator]:
        try:
            q_start = self.kinematics.check_configuration(q_start)
        except ValueError as error:
            raise PlanningError(f'start configuration: {error}') from None
        lower, upper = self.kinematics.lower, self.kinematics.upper
        if np.any(q_start < lower - 1e-6) or np.any(q_start > upper + 1e-6):
            raise PlanningError(f'start configuration {np.round(q_start, 4).tolist()} is '
                                f'outside the planning joint limits')
        board, evaluator = self.board_with_target_at(base_p_target)
        last = self.config.timesteps - 1
        waypoints = waypoints or self.config.waypoints
        if board is not self.board:
            # Waypoints move with the target pulley, then slide radially back to the belt
            # stretch they had on the nominal board: the moved pulley changes the stretch.
            shift = board.target_pulley.board_p_center - self.board.target_pulley.board_p_center
            nominal, moved = BeltModel(self.board), BeltModel(board)
            waypoints = tuple(Waypoint(w.fraction, self.project_to_elongation(
                w.board_xyz + shift,
                float(nominal.state(self.to_base(w.board_xyz)).elongation[0]), moved))
                for w in waypoints)
        placed = tuple((int(round(w.fraction * last)), self.to_base(w.board_xyz))
                       for w in waypoints)
        steps = [t for t, _ in placed]
        if len(set(steps)) != len(steps) or min(steps) < 1 or max(steps) >= last:
            raise PlanningError(f'waypoints fall on timesteps {steps}: more timesteps needed')
        return BeltTask(np.clip(q_start, lower, upper), placed, board.base_p_goal, board), \
            evaluator

    def time_path(self, Q: np.ndarray) -> JointPath:
        """Uniform timestep: the nominal duration, or longer if a joint would be too fast."""
        limits = self.kinematics.config.urdf_limits.velocity * self.config.velocity_scale
        nominal = self.config.nominal_duration / (len(Q) - 1)
        fastest = float(np.max(np.abs(np.diff(Q, axis=0)) / limits)) * (1.0 + 1e-9)
        return JointPath(np.arange(len(Q)) * max(nominal, fastest), Q)

    def check_start(self, problem: BeltPathProblem) -> None:
        state = problem.evaluator.evaluate(problem.task.q_start[None, :], False, 0.0)
        if state.min_distance[0] < 0.0:
            raise PlanningError(f'start configuration is in collision ({state.closest_pair[0]}, '
                                f'{state.min_distance[0] * 1000:.1f} mm)')
        elongation = problem.belt.state(state.positions).elongation[0]
        force = float(self.config.hunt_crossley.force(elongation))
        config = self.config
        if not (config.force_lower - config.tolerances.force <= force
                <= config.force_upper + config.tolerances.force):
            raise PlanningError(f'belt force at the start is {force:.2f} N (elongation '
                                f'{elongation * 1000:.2f} mm), outside the band '
                                f'[{config.force_lower}, {config.force_upper}] N: the gripper '
                                f'must start holding the belt in tension')

    def plan(self, q_start: np.ndarray, base_p_target: np.ndarray | None = None,
             waypoints: tuple[Waypoint, ...] | None = None) -> Plan:
        """Solve one task; PlanningError for requests that cannot be attempted."""
        task, evaluator = self.task(q_start, base_p_target, waypoints)
        problem = BeltPathProblem(evaluator, self.config, task)
        self.check_start(problem)
        seed = problem.seed()
        optimizer = SequentialConvexOptimizer(problem.cost_hessian, problem.lower, problem.upper,
                                              problem.constraints, self.config.solver)
        result = optimizer.solve(seed.ravel())
        Q = result.x.reshape(problem.T, problem.dof)
        path = self.time_path(Q)
        verification = self.verify(path, task, evaluator, problem.belt)
        success = result.success and verification.passed
        if success:
            message = (f'planned {problem.T} timesteps over {path.duration:.2f} s in '
                       f'{result.solve_time:.3f} s, belt force '
                       f'{verification.forces[1:].min():.2f}-{verification.forces[1:].max():.2f} N')
        elif not result.success:
            message = (f'optimiser did not satisfy the constraints ({result.status}): '
                       + '; '.join(verification.failures() or ['see worst violations']))
        else:
            message = 'independent check failed: ' + '; '.join(verification.failures())
        poses = np.array([self.kinematics.frame_pose(q) for q in Q])
        return Plan(success=success, message=message, path=path, gripper_poses=poses,
                    elongation=problem.belt.state(poses[:, :3, 3]).elongation,
                    forces=verification.forces, status=result.status,
                    iterations=result.iterations, penalty_increases=result.penalty_increases,
                    solve_time=result.solve_time, worst_violation=verification.violations,
                    waypoints=task.waypoints)

    def verify(self, path: JointPath, task: BeltTask, evaluator: PathEvaluator,
               belt: BeltModel) -> Verification:
        return verify_path(path, task.q_start, task.waypoints, task.base_p_goal,
                           self.kinematics, evaluator.collision_model, belt, self.config)

    def random_waypoints(self, rng: np.random.Generator) -> tuple[Waypoint, ...]:
        """The configured waypoints perturbed, then moved radially into the force band.

        Each waypoint is shifted uniformly within the batch spread, then slid along the
        line from the looped pulley's axis (in the plate plane) until the belt model's
        quasi-static force is a random fraction of the way up the force band, so every
        randomised waypoint is one the belt can pass through in tension.
        """
        config, belt = self.config, BeltModel(self.board)
        low_fraction, high_fraction = config.batch.force_fractions
        placed = []
        for waypoint in config.waypoints:
            point = waypoint.board_xyz + rng.uniform(-1.0, 1.0, 3) * config.batch.spread
            fraction = rng.uniform(low_fraction, high_fraction)
            force = config.force_lower + fraction * (config.force_upper - config.force_lower)
            elongation = config.hunt_crossley.elongation_for_force(force)
            placed.append(Waypoint(waypoint.fraction,
                                   self.project_to_elongation(point, elongation, belt)))
        return tuple(placed)

    def to_base(self, board_p: np.ndarray) -> np.ndarray:
        return self.board.base_T_board[:3, :3] @ board_p + self.board.base_T_board[:3, 3]

    def project_to_elongation(self, board_p: np.ndarray, elongation: float,
                              belt: BeltModel) -> np.ndarray:
        """Slide a board-frame point along the plate, radially from the looped pulley's
        axis, to where the belt held there has the given elongation."""
        hub = self.board.start_pulley.board_p_center[:2]
        radial = board_p[:2] - hub

        def excess(scale: float) -> float:
            moved = np.append(hub + scale * radial, board_p[2])
            return float(belt.state(self.to_base(moved)).elongation[0]) - elongation

        try:
            scale = brentq(excess, 0.2, 3.0, xtol=1e-9)
        except ValueError:
            raise PlanningError(f'no point along {np.round(board_p, 4).tolist()} (board frame) '
                                f'stretches the belt by {elongation * 1000:.2f} mm') from None
        return np.append(hub + scale * radial, board_p[2])
