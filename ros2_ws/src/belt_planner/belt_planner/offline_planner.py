"""Offline belt paths: the task's feasibility checks, the SCO solve, timing and
verification (no rclpy).

A request (start configuration, target pulley) is first checked against what the belt
model and the kinematics can decide without solving, cheapest first; a request that
fails a check is refused with a PlanningError naming the check (`cause`) and the numbers:
1. the start configuration is finite and within the joint limits;
2. the target pulley lies within MAX_TARGET_OFFSET of the board's, its axis along the
   board's (`target_region`);
3. the belt held at the goal, on the board with that pulley, pulls within the force band
   (`goal_force`): outside it no path can end at the goal;
4. each waypoint (a seating via point, `seating_waypoints`) has points in its tolerance
   box where the belt pulls within the band (`via_force`), over the plate and above it
   (`workspace`);
5. the start is clear of the board and holds the belt within the band (`start_collision`,
   `start_force`);
6. one of each waypoint's points in the band is reachable with the tool as at the start
   (`reach`) and clear of the board (`via_collision`); the goal is reachable and clear too
   (`reach`, `goal_collision`).
Only a request that passes is solved: the SCO from seeds in turn (the inverse kinematics
of the seating curve through the waypoints, then the joint-space polyline through the
waypoints' configurations) until one returns a path the independent verifier accepts.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from belt_common.collision import build_collision_model
from belt_common.joint_path import JointPath
from belt_common.kinematics import IkOptions, Kinematics
from belt_common.parameter_schema import Params
from belt_description.task_board import TaskBoard, load_task_board
from belt_planner.belt_model import BeltModel
from belt_planner.planner_config import hunt_crossley, solver_settings, via_tolerance
from belt_planner.problem import BeltPathProblem, BeltTask, PathEvaluator, PlanningError
from belt_planner.seating_waypoints import (
    SeatingCurve,
    grid_candidates,
    random_candidates,
    seating_via,
)
from belt_planner.trajopt import SequentialConvexOptimizer
from belt_planner.verification import Verification, verify_path

# How far a requested target pulley may sit from the task board's nominal one.
MAX_TARGET_OFFSET = 0.02  # m
# Boards (with their collision models) kept for recently requested target pulleys.
BOARD_CACHE = 64
# Candidates of a waypoint's box drawn for a batch path, and how many of those in the
# force band are tried with inverse kinematics and collision before the path is refused.
RANDOM_CANDIDATES = 64
IK_TRIES = 6
# Chained from the configuration before: no random restarts, which could jump to another
# branch of the arm's inverse kinematics and leave the seed a path through the air.
CHAINED_IK = IkOptions(restarts=0)
# The optimiser measures only robot/board pairs within d_check plus this of each other
# somewhere along the seed (PathEvaluator.focus); far more than a solve moves the arm.
FOCUS_MARGIN = 0.1  # m


@dataclass(frozen=True)
class Plan:
    success: bool
    message: str                 # one line: what happened
    path: JointPath              # timed joint path (the best attempt's when the solve failed)
    gripper_poses: np.ndarray    # (T, 4, 4) base_T_gripper
    elongation: np.ndarray       # (T,) m, belt model
    forces: np.ndarray           # (T,) N, predicted belt force along the timed path
    status: str
    iterations: int              # QPs, over every attempt
    penalty_increases: int
    solve_time: float            # s, SCO only, over every attempt
    worst_violation: dict[str, float]   # independent verification, natural units
    waypoints: tuple[tuple[int, np.ndarray], ...]
    via: np.ndarray              # (K, 3) the waypoints as [angle, radius, height]
    seed: str                    # the seed of the returned path (or of the best attempt)
    attempts: int                # seeds solved from
    check_time: float            # s, the feasibility checks
    plan_time: float             # s, the whole request: checks, seeds, solves, verification

    def diagnostics(self) -> dict:
        return {'success': self.success, 'cause': '' if self.success else 'solve',
                'status': self.status, 'message': self.message, 'seed': self.seed,
                'attempts': self.attempts,
                'iterations': self.iterations, 'penalty_increases': self.penalty_increases,
                'check_time_s': self.check_time, 'solve_time_s': self.solve_time,
                'plan_time_s': self.plan_time, 'duration_s': self.path.duration,
                'worst_violation': dict(self.worst_violation),
                'waypoints_angle_radius_height': np.round(self.via, 5).tolist(),
                'force_min_n': float(self.forces[1:].min()),
                'force_max_n': float(self.forces[1:].max())}


@dataclass(frozen=True)
class CheckedRequest:
    """A request that passed every feasibility check, with what the checks found."""
    task: BeltTask
    evaluator: PathEvaluator
    belt: BeltModel
    curve: SeatingCurve          # the seating motion through the chosen waypoints
    steps: np.ndarray            # (K + 1,) timesteps of the waypoints and the goal
    knot_q: np.ndarray           # (K + 1, dof) configurations at the waypoints and the goal
    base_R_tool: np.ndarray      # the gripper orientation of the start, kept by the seeds
    check_time: float            # s


@dataclass(frozen=True)
class Attempt:
    seed: str
    result: object               # trajopt.SolveResult
    path: JointPath
    verification: Verification

    @property
    def passed(self) -> bool:
        return bool(self.result.success and self.verification.passed)

    def badness(self) -> float:
        """Violations in units of their tolerances, summed: which failure came closest."""
        v = self.verification
        return sum(v.violations[kind] / max(v.tolerances[kind], 1e-9) for kind in v.violations
                   if v.violations[kind] > v.tolerances[kind])


class OfflinePlanner:
    """Plans gripper paths through the seating via points of the target pulley, for one
    robot and board."""

    def __init__(self, config: Params, kinematics: Kinematics | None = None,
                 board: TaskBoard | None = None) -> None:
        self.config = config
        self.kinematics = kinematics or Kinematics()
        self.board = board or load_task_board()
        self._boards: OrderedDict[tuple[float, float], tuple[TaskBoard, PathEvaluator]] = \
            OrderedDict()

    # --- the board a request asks for ------------------------------------------------------
    def target_offset(self, base_p_target: np.ndarray | None) -> np.ndarray:
        """The requested groove centre's offset (board frame, plate plane) from the board's
        target pulley; PlanningError('target_region') outside the accepted region."""
        if base_p_target is None:
            return np.zeros(2)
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
                f'in the plate plane is accepted', 'target_region')
        return np.round(error[:2], 6)

    def board_with_offset(self, offset: np.ndarray) -> tuple[TaskBoard, PathEvaluator]:
        """The board with its target pulley moved by `offset` and its collision model."""
        key = (float(offset[0]), float(offset[1]))
        if key in self._boards:
            self._boards.move_to_end(key)
        else:
            board = self.board.with_target_offset(offset) if np.any(offset) else self.board
            self._boards[key] = (board, PathEvaluator(
                self.kinematics, build_collision_model(self.kinematics, board)))
            if len(self._boards) > BOARD_CACHE:
                self._boards.popitem(last=False)
        return self._boards[key]

    def board_with_target_at(self, base_p_target: np.ndarray | None
                             ) -> tuple[TaskBoard, PathEvaluator]:
        """The board with its target pulley moved to a requested groove centre (base frame)."""
        return self.board_with_offset(self.target_offset(base_p_target))

    def to_base(self, board: TaskBoard, board_p: np.ndarray) -> np.ndarray:
        return np.asarray(board_p) @ board.base_T_board[:3, :3].T + board.base_T_board[:3, 3]

    # --- feasibility -----------------------------------------------------------------------
    def band_violation(self, force: np.ndarray) -> np.ndarray:
        """How far each force lies outside [force.lower, force.upper] (N, 0 inside)."""
        config = self.config
        return np.maximum(np.maximum(config.force.lower - force, force - config.force.upper),
                          0.0)

    def band_text(self) -> str:
        return f'the force band [{self.config.force.lower:g}, {self.config.force.upper:g}] N'

    def check_start_configuration(self, q_start: np.ndarray) -> np.ndarray:
        try:
            q_start = self.kinematics.check_configuration(q_start)
        except ValueError as error:
            raise PlanningError(f'start configuration: {error}') from None
        lower, upper = self.kinematics.lower, self.kinematics.upper
        if np.any(q_start < lower - 1e-6) or np.any(q_start > upper + 1e-6):
            raise PlanningError(f'start configuration {np.round(q_start, 4).tolist()} is '
                                f'outside the planning joint limits')
        return np.clip(q_start, lower, upper)

    def check_goal_force(self, board: TaskBoard, belt: BeltModel, offset: np.ndarray) -> None:
        elongation = float(belt.state(board.base_p_goal).elongation[0])
        force = float(hunt_crossley(self.config).force(elongation))
        if self.band_violation(np.array([force]))[0] <= 0.0:
            return
        where = (f'target pulley {offset[0] * 1000:+.1f}, {offset[1] * 1000:+.1f} mm (board '
                 f'x, y) from the board\'s: the belt held at the goal')
        if force > self.config.force.upper:
            held = f'would pull {force:.1f} N (elongation {elongation * 1000:.1f} mm)'
            limit = f'above force.upper {self.config.force.upper:g} N'
        else:
            held = (f'would pull {force:.2f} N (elongation {elongation * 1000:.1f} mm'
                    + (', slack)' if elongation <= 0.0 else ')'))
            limit = f'below force.lower {self.config.force.lower:g} N'
        raise PlanningError(f'{where} {held}, {limit}: no path can end there in the band',
                            'goal_force')

    def check_start(self, q_start: np.ndarray, evaluator: PathEvaluator,
                    belt: BeltModel) -> None:
        state = evaluator.evaluate(q_start[None, :], False, 0.0)
        if state.min_distance[0] < 0.0:
            raise PlanningError(f'start configuration is in collision ({state.closest_pair[0]}, '
                                f'{state.min_distance[0] * 1000:.1f} mm)', 'start_collision')
        elongation = belt.state(state.positions).elongation[0]
        force = float(hunt_crossley(self.config).force(elongation))
        config = self.config
        if not (config.force.lower - config.tolerances.force <= force
                <= config.force.upper + config.tolerances.force):
            raise PlanningError(f'belt force at the start is {force:.2f} N (elongation '
                                f'{elongation * 1000:.2f} mm), outside {self.band_text()}: '
                                f'the gripper must start holding the belt in tension',
                                'start_force')

    def in_workspace(self, board: TaskBoard, board_p: np.ndarray) -> np.ndarray:
        """Over the plate and above its surface (board frame points (N, 3))."""
        plate = board.plate
        return ((np.abs(board_p[:, 0]) <= 0.5 * plate.size_x)
                & (np.abs(board_p[:, 1]) <= 0.5 * plate.size_y) & (board_p[:, 2] > 0.0))

    def reach(self, board: TaskBoard, evaluator: PathEvaluator, base_R_tool: np.ndarray,
              board_p: np.ndarray, q_before: np.ndarray) -> tuple[np.ndarray | None, str]:
        """The configuration holding the gripper at a board point with the tool as at the
        start, chained from `q_before`, if it is clear of the board; else None and why."""
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = base_R_tool, self.to_base(board, board_p)
        result = self.kinematics.solve_ik(target, q_before, options=CHAINED_IK)
        if not result.success:
            return None, f'out of reach with the tool as at the start ({result.message})'
        state = evaluator.evaluate(result.q[None, :], False, 0.0)
        if state.min_distance[0] < self.config.collision.d_safe:
            return None, (f'puts the robot {state.min_distance[0] * 1000:.1f} mm from the '
                          f'board ({state.closest_pair[0]}), inside collision.d_safe '
                          f'{self.config.collision.d_safe * 1000:g} mm')
        return result.q, ''

    def waypoint_candidates(self, index: int, nominal: np.ndarray, candidates: np.ndarray,
                            board_p: np.ndarray, force: np.ndarray, board: TaskBoard
                            ) -> tuple[str, np.ndarray, np.ndarray]:
        """Waypoint `index`'s label and its candidates (angle, radius, height) where the
        model's belt pulls within the band (`force` at each), over the plate, with their
        board points; the checks that need no kinematics, made for every waypoint first."""
        label = (f'waypoint {index} (seating via point [{nominal[0]:.3f} rad, '
                 f'{nominal[1] * 1000:.1f} mm, {nominal[2] * 1000:.1f} mm])')
        in_band = self.band_violation(force) <= 0.0
        if not np.any(in_band):
            raise PlanningError(f'{label}: the belt model gives {force.min():.2f}-'
                                f'{force.max():.2f} N everywhere in its tolerance box, outside '
                                f'{self.band_text()}', 'via_force')
        usable = in_band & self.in_workspace(board, board_p)
        if not np.any(usable):
            raise PlanningError(f'{label}: its points in the force band lie outside the '
                                f'workspace (over the plate, above its surface), e.g. '
                                f'{np.round(board_p[in_band][0], 4).tolist()} (board frame)',
                                'workspace')
        return label, candidates[usable], board_p[usable]

    def choose_waypoint(self, label: str, candidates: np.ndarray, board_p: np.ndarray,
                        board: TaskBoard, evaluator: PathEvaluator, base_R_tool: np.ndarray,
                        q_before: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The first of a waypoint's usable candidates that is reachable and clear of the
        board, and its configuration."""
        reasons = []
        for candidate in range(min(len(candidates), IK_TRIES)):
            q, reason = self.reach(board, evaluator, base_R_tool, board_p[candidate], q_before)
            if q is not None:
                return candidates[candidate], q
            reasons.append(reason)
        cause = 'reach' if all(r.startswith('out of reach') for r in reasons) else \
            'via_collision'
        raise PlanningError(f'{label}: its {len(reasons)} nearest points in the force band '
                            f'fail; the first {reasons[0]}', cause)

    def check(self, q_start: np.ndarray, base_p_target: np.ndarray | None = None,
              rng: np.random.Generator | None = None) -> CheckedRequest:
        """Every feasibility check, cheapest first; PlanningError (with its cause) for the
        first that fails. `rng` draws the waypoints in their boxes (a batch path); without
        it each is the point of its box nearest its via point that passes."""
        started = time.perf_counter()
        q_start = self.check_start_configuration(q_start)
        offset = self.target_offset(base_p_target)
        board = self.board.with_target_offset(offset) if np.any(offset) else self.board
        belt = BeltModel(board)
        self.check_goal_force(board, belt, offset)
        via = seating_via(board)
        tolerance = via_tolerance(self.config)
        candidates = [grid_candidates(nominal, tolerance) if rng is None
                      else random_candidates(nominal, tolerance, rng, RANDOM_CANDIDATES)
                      for nominal in via[:-1]]
        # One call of the belt model for every candidate of every waypoint.
        board_p = board.board_p_about_target(np.vstack(candidates))
        force = hunt_crossley(self.config).force(belt.state(self.to_base(board, board_p))
                                                .elongation)
        ends = np.cumsum([len(c) for c in candidates])[:-1]
        usable = [self.waypoint_candidates(index, nominal, points, board_points, forces, board)
                  for index, (nominal, points, board_points, forces) in enumerate(zip(
                      via[:-1], candidates, np.split(board_p, ends), np.split(force, ends)))]
        # Only now the collision model, which takes longer to build than the checks above.
        board, evaluator = self.board_with_offset(offset)
        belt = BeltModel(board)
        evaluator.reset()
        self.check_start(q_start, evaluator, belt)
        base_T_start = self.kinematics.frame_pose(q_start)
        base_R_tool = base_T_start[:3, :3]
        chosen, configurations, q = [], [], q_start
        for label, candidates, board_p in usable:
            point, q = self.choose_waypoint(label, candidates, board_p, board, evaluator,
                                            base_R_tool, q)
            chosen.append(point)
            configurations.append(q)
        goal = board.board_p_about_target(via[-1:])[0]
        q, reason = self.reach(board, evaluator, base_R_tool, goal, q)
        if q is None:
            raise PlanningError(f'the goal {np.round(goal, 4).tolist()} (board frame) {reason}',
                                'reach' if reason.startswith('out of reach') else
                                'goal_collision')
        configurations.append(q)
        knots = np.vstack(chosen + [via[-1]]) if chosen else via[-1:]
        board_p_start = ((base_T_start[:3, 3] - board.base_T_board[:3, 3])
                         @ board.base_T_board[:3, :3])
        curve = SeatingCurve(board, board_p_start, knots)
        try:
            steps = curve.timesteps(self.config.path.timesteps)
        except ValueError as error:
            raise PlanningError(f'path.timesteps: {error}') from None
        base_points = self.to_base(board, curve.board_points)
        task = BeltTask(q_start, tuple((int(t), p) for t, p in zip(steps[:-1], base_points[:-1])),
                        board.base_p_goal, board, np.array(chosen).reshape(-1, 3))
        return CheckedRequest(task, evaluator, belt, curve, steps, np.array(configurations),
                              base_R_tool, time.perf_counter() - started)

    # --- solving ---------------------------------------------------------------------------
    def seeds(self, request: CheckedRequest, problem: BeltPathProblem
              ) -> Iterator[tuple[str, np.ndarray]]:
        """Seed paths in the order they are tried, each made only when it is needed."""
        T, board = problem.T, request.task.board
        knots = [0] + [int(t) for t in request.steps]
        configurations = np.vstack([request.task.q_start, request.knot_q])
        points = self.to_base(board, request.curve.points(request.steps, T))
        Q, q, target = [request.task.q_start], request.task.q_start, np.eye(4)
        target[:3, :3] = request.base_R_tool
        knot_of = dict(zip(knots[1:], request.knot_q))
        for t in range(1, T):
            if t in knot_of:
                q = knot_of[t]
            else:
                target[:3, 3] = points[t]
                result = self.kinematics.solve_ik(target, q, options=CHAINED_IK)
                if not result.success:
                    break
                q = result.q
            Q.append(q)
        if len(Q) == T:
            yield 'seating curve IK', np.array(Q)
        yield 'waypoint polyline', problem.polyline(knots, configurations)

    def time_path(self, Q: np.ndarray, speed: float | None = None,
                  base_p_gripper: np.ndarray | None = None) -> JointPath:
        """Uniform timestep: the nominal duration, or longer if a joint would be too fast
        or the gripper faster than `speed` (m/s, the task's)."""
        limits = self.kinematics.config.urdf_limits.velocity * self.config.path.velocity_scale
        step = self.config.path.nominal_duration / (len(Q) - 1)
        step = max(step, float(np.max(np.abs(np.diff(Q, axis=0)) / limits)))
        if speed is not None and base_p_gripper is not None:
            step = max(step, float(np.max(np.linalg.norm(np.diff(base_p_gripper, axis=0),
                                                         axis=1))) / speed)
        return JointPath(np.arange(len(Q)) * step * (1.0 + 1e-9), Q)

    def plan(self, q_start: np.ndarray, base_p_target: np.ndarray | None = None,
             rng: np.random.Generator | None = None) -> Plan:
        """Check, then solve one task; PlanningError for requests that fail a check."""
        started = time.perf_counter()
        request = self.check(q_start, base_p_target, rng)
        task, config = request.task, self.config
        problem = BeltPathProblem(request.evaluator, config, task)
        optimizer = SequentialConvexOptimizer(problem.cost_hessian, problem.lower, problem.upper,
                                              problem.constraints, solver_settings(config))
        attempts: list[Attempt] = []
        for name, seed in self.seeds(request, problem):
            request.evaluator.focus(seed, config.collision.d_check + FOCUS_MARGIN)
            result = optimizer.solve(seed.ravel())
            Q = result.x.reshape(problem.T, problem.dof)
            positions = np.array([self.kinematics.frame_pose(q)[:3, 3] for q in Q])
            path = self.time_path(Q, task.board.seating_motion.speed, positions)
            attempts.append(Attempt(name, result, path, self.verify(path, task,
                                                                    request.evaluator,
                                                                    request.belt)))
            if attempts[-1].passed:
                break
        best = attempts[-1] if attempts[-1].passed else min(attempts, key=Attempt.badness)
        verification, result = best.verification, best.result
        if best.passed:
            message = (f'planned {problem.T} timesteps through {len(task.waypoints)} '
                       f'waypoints over {best.path.duration:.2f} s in '
                       f'{time.perf_counter() - started:.3f} s ({best.seed} seed), belt force '
                       f'{verification.forces[1:].min():.2f}-{verification.forces[1:].max():.2f} N')
        else:
            failures = verification.failures() or [f'optimiser stopped: {result.status}']
            message = (f'no path after {len(attempts)} seed(s) ('
                       + ', '.join(a.seed for a in attempts) + f'); closest ({best.seed}): '
                       + '; '.join(failures))
        Q = best.path.positions
        poses = np.array([self.kinematics.frame_pose(q) for q in Q])
        return Plan(success=best.passed, message=message, path=best.path, gripper_poses=poses,
                    elongation=request.belt.state(poses[:, :3, 3]).elongation,
                    forces=verification.forces, status=result.status,
                    iterations=sum(a.result.iterations for a in attempts),
                    penalty_increases=sum(a.result.penalty_increases for a in attempts),
                    solve_time=sum(a.result.solve_time for a in attempts),
                    worst_violation=verification.violations, waypoints=task.waypoints,
                    via=task.via, seed=best.seed, attempts=len(attempts),
                    check_time=request.check_time, plan_time=time.perf_counter() - started)

    def verify(self, path: JointPath, task: BeltTask, evaluator: PathEvaluator,
               belt: BeltModel) -> Verification:
        return verify_path(path, task, self.kinematics, evaluator.collision_model, belt,
                           self.config)
