"""Offline planning through the seating via points: feasibility checks against hand-computed
cases, waypoints that follow the requested pulley, verified paths, bad input refused."""

import dataclasses
import math

import numpy as np
import pytest

from belt_common.collision import build_collision_model
from belt_common.kinematics import Kinematics
from belt_description.config import ConfigError
from belt_description.task_board import load_task_board
from belt_planner.belt_model import BeltModel
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import (
    checked,
    hunt_crossley,
    load_planner_params,
    via_tolerance,
)
from belt_planner.problem import PlanningError
from belt_planner.seating_waypoints import seating_via
from belt_planner.verification import verify_path

TASKS = 6


@pytest.fixture(scope='module')
def planner():
    return OfflinePlanner(load_planner_params())


def target_at(planner, board_offset_xy):
    """The base-frame groove centre of the target pulley moved in the plate plane."""
    board = planner.board
    return (board.base_T_pulley(board.target)[:3, 3]
            + board.base_T_board[:3, :3] @ np.append(board_offset_xy, 0.0))


def seated_goal_elongation(board, offset_along_centre_line):
    """By hand: the belt's centre line round both pitch circles and out to the gripper at
    the goal (in the groove plane, `goal_radius` beyond the target's axis on the centre
    line), as straight tangents and arcs, minus the rest length. Open belt, large pulley
    radius r1 at the origin, small r2 at distance c, gripper at distance g beyond it."""
    r1, r2 = board.start_pulley.pitch_radius, board.target_pulley.pitch_radius
    c = board.center_distance() + offset_along_centre_line
    g = board.goal_radius
    phi = math.asin((r1 - r2) / c)          # tilt of the tangents between the pulleys
    beta = math.acos(r2 / g)                # where the gripper's tangents touch the small one
    length = (2.0 * math.sqrt(c * c - (r1 - r2) ** 2) + r1 * (math.pi + 2.0 * phi)
              + 2.0 * r2 * (math.pi / 2.0 - phi - beta) + 2.0 * math.sqrt(g * g - r2 * r2))
    return length - board.belt.loop_length


def test_the_model_decides_the_goal_force_as_by_hand(planner):
    board, hc = planner.board, hunt_crossley(planner.config)
    for offset in (-0.004, 0.0, 0.004):
        moved = board.with_target_offset([offset, 0.0])
        elongation = BeltModel(moved).state(moved.base_p_goal).elongation[0]
        assert elongation == pytest.approx(seated_goal_elongation(board, offset), abs=1e-6)
    # Nominal: 13.7 mm, 20.6 N with k = 1500 N/m.
    assert hc.force(seated_goal_elongation(board, 0.0)) == pytest.approx(20.55, abs=0.05)


def test_a_pulley_15_mm_out_is_refused_at_once_with_the_force_it_would_need(planner):
    home = planner.kinematics.config.home
    # The outward direction (away from the large pulley) is board +x on the task board.
    expected = hunt_crossley(planner.config).force(seated_goal_elongation(planner.board, 0.015))
    assert expected == pytest.approx(65.3, abs=0.1) and expected > planner.config.force.upper
    with pytest.raises(PlanningError) as refusal:
        planner.plan(home, target_at(planner, [0.015, 0.0]))
    assert refusal.value.cause == 'goal_force'
    text = str(refusal.value)
    assert f'{expected:.1f} N' in text and 'above force.upper 35 N' in text


def test_a_pulley_11_mm_in_is_refused_as_slack(planner):
    elongation = seated_goal_elongation(planner.board, -0.011)
    assert elongation == pytest.approx(-0.0081, abs=1e-4)   # 8 mm slack
    with pytest.raises(PlanningError) as refusal:
        planner.plan(planner.kinematics.config.home, target_at(planner, [-0.011, 0.0]))
    assert refusal.value.cause == 'goal_force'
    text = str(refusal.value)
    assert f'elongation {elongation * 1000:.1f} mm, slack' in text
    assert 'below force.lower 1 N' in text


def test_a_waypoint_the_belt_cannot_pass_in_tension_is_refused(planner):
    # Pulley 6 mm nearer the large one and 5 mm to +y: the goal is in the band, but at the
    # first waypoint (over the far side) the model's belt is slack everywhere in the
    # tolerance box.
    target = target_at(planner, [-0.006, 0.005])
    with pytest.raises(PlanningError) as refusal:
        planner.plan(planner.kinematics.config.home, target)
    assert refusal.value.cause == 'via_force'
    assert 'waypoint 0' in str(refusal.value) and 'outside the force band [1, 35] N' in str(
        refusal.value)


def cylindrical(board, base_points):
    """[angle from the outward direction, radius, height above the groove] about the
    board's target pulley, computed here from the board's numbers."""
    board_p = (np.asarray(base_points) - board.base_T_board[:3, 3]) @ board.base_T_board[:3, :3]
    target, start = board.target_pulley, board.start_pulley
    offset = board_p[:, :2] - target.board_p_center[:2]
    outward = target.board_p_center[:2] - start.board_p_center[:2]
    angle = np.arctan2(offset[:, 1], offset[:, 0]) - np.arctan2(outward[1], outward[0])
    return np.column_stack([angle, np.linalg.norm(offset, axis=1),
                            board_p[:, 2] - target.groove_height])


@pytest.mark.parametrize('offset', [(0.0, 0.0), (0.003, 0.0), (0.002, -0.012), (0.0, 0.018)])
def test_waypoints_follow_the_requested_pulley(planner, offset):
    request = planner.check(planner.kinematics.config.home, target_at(planner, offset))
    board = request.task.board
    assert board.target_pulley.board_p_center[:2] == pytest.approx(
        planner.board.target_pulley.board_p_center[:2] + offset, abs=1e-9)
    points = np.array([p for _, p in request.task.waypoints])
    via = seating_via(planner.board)[:-1]   # the task board's, relative to its pulley
    box = via_tolerance(planner.config).half_widths
    assert np.all(np.abs(cylindrical(board, points) - via) <= box + 1e-9)
    # Nearest the via point first: waypoints the belt passes in the band stay on it.
    assert cylindrical(board, points[:4]) == pytest.approx(via[:4], abs=1e-9)
    assert request.task.base_p_goal == pytest.approx(board.base_p_goal)
    steps = [t for t, _ in request.task.waypoints]
    assert steps == sorted(set(steps)) and 0 < steps[0]
    assert steps[-1] < planner.config.path.timesteps - 1


def test_every_path_passes_every_waypoint_and_every_constraint(planner):
    # The checker gets its own kinematics, collision model and belt model.
    kinematics, config = Kinematics(), planner.config
    home = kinematics.config.home
    for index, offset in enumerate([(0.0, 0.0)] * (TASKS - 2) + [(0.003, 0.01), (0.0, -0.016)]):
        board = load_task_board().with_target_offset(offset)
        collision_model, belt = build_collision_model(kinematics, board), BeltModel(board)
        plan = planner.plan(home, target_at(planner, offset),
                            rng=np.random.default_rng([9, index]))
        assert plan.success, f'task {index}: {plan.message}'
        task = dataclasses.replace(planner.check(home, target_at(planner, offset),
                                                 rng=np.random.default_rng([9, index])).task,
                                   board=board)
        check = verify_path(plan.path, task, kinematics, collision_model, belt, config,
                            subdivisions=8)
        assert check.passed, f'task {index}: {check.failures()}'
        assert check.min_distance > 0.0
        forces = check.forces[1:]
        assert config.force.lower - config.tolerances.force <= forces.min()
        assert forces.max() <= config.force.upper + config.tolerances.force
        positions = np.array([kinematics.frame_pose(q)[:3, 3] for q in plan.path.positions])
        for t, point in plan.waypoints:
            assert np.linalg.norm(positions[t] - point) <= math.sqrt(3) * config.tolerances.waypoint
        via = seating_via(board)[:-1]
        reached = cylindrical(board, positions[[t for t, _ in plan.waypoints]])
        slack = via_tolerance(config).half_widths + [0.1, 0.0035, 0.0035]  # + passing tolerance
        assert np.all(np.abs(reached - via) <= slack)
        assert np.linalg.norm(positions[-1] - board.base_p_goal) < 2e-3
        speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.diff(plan.path.times)
        assert speeds.max() <= board.seating_motion.speed * (1 + 1e-6)
        assert plan.path.duration >= config.path.nominal_duration - 1e-9
        assert np.allclose(plan.forces, check.forces)


def test_batch_waypoints_are_drawn_in_their_boxes_reproducibly(planner):
    home = planner.kinematics.config.home
    first = planner.check(home, rng=np.random.default_rng([7, 0])).task.via
    again = planner.check(home, rng=np.random.default_rng([7, 0])).task.via
    other = planner.check(home, rng=np.random.default_rng([7, 1])).task.via
    assert np.array_equal(first, again) and not np.allclose(first, other)
    via, box = seating_via(planner.board)[:-1], via_tolerance(planner.config).half_widths
    belt, config = BeltModel(planner.board), planner.config
    draws = np.array([planner.check(home, rng=np.random.default_rng([7, i])).task.via
                      for i in range(12)])
    assert np.all(np.abs(draws - via) <= box + 1e-12)
    # Spread over the boxes, not stuck at the via points.
    assert np.all(draws.std(axis=0)[:4] > 0.2 * box)
    board_p = planner.board.board_p_about_target(draws.reshape(-1, 3))
    forces = hunt_crossley(config).force(belt.state(planner.to_base(planner.board,
                                                                   board_p)).elongation)
    assert np.all((config.force.lower <= forces) & (forces <= config.force.upper))


@pytest.mark.parametrize('change, words', [
    (lambda q: q * np.nan, 'finite'),
    (lambda q: q + [0.0, 0.0, 4.0, 0.0, 0.0, 0.0], 'outside the planning joint limits'),
    (lambda q: q[:5], 'shape'),
])
def test_bad_start_configurations_are_refused(planner, change, words):
    with pytest.raises(PlanningError, match=words) as refusal:
        planner.plan(change(planner.kinematics.config.home.copy()))
    assert refusal.value.cause == 'request'


def test_a_slack_start_is_refused(planner):
    kinematics = planner.kinematics
    target = kinematics.frame_pose(kinematics.config.home)
    # Toward the large pulley at the same height (the start is over the small one): slack.
    target[:3, 3] -= 0.03 * planner.board.base_T_board[:3, 0]
    q = kinematics.solve_ik(target, kinematics.config.home).q
    with pytest.raises(PlanningError, match='outside the force band') as refusal:
        planner.plan(q)
    assert refusal.value.cause == 'start_force'


def test_a_target_pulley_far_from_the_board_is_refused(planner):
    target = planner.board.base_T_pulley(planner.board.target)[:3, 3] + [0.05, 0.0, 0.0]
    with pytest.raises(PlanningError, match='from the task board') as refusal:
        planner.plan(planner.kinematics.config.home, target)
    assert refusal.value.cause == 'target_region'


def test_a_failed_solve_is_never_a_success_and_says_what_it_missed(planner):
    # With force.lower 2.4 N the seeds dip below the band between waypoints; a solver
    # allowed one QP and no penalty raise cannot lift them, the full one can.
    banded = planner.config.replace({'force.lower': 2.4})
    starved = banded.replace({'solver.max_iterations': 1, 'solver.max_penalty_increases': 0})
    home = planner.kinematics.config.home
    plan = OfflinePlanner(starved, planner.kinematics, planner.board).plan(home)
    assert not plan.success
    assert plan.attempts == 2 and 'seating curve IK, waypoint polyline' in plan.message
    assert plan.worst_violation['force'] > starved.tolerances.force
    assert f'force violated by {plan.worst_violation["force"]:.4g} N at timestep' in plan.message
    assert OfflinePlanner(banded, planner.kinematics, planner.board).plan(home).success


def test_settings_are_validated():
    params = load_planner_params()
    with pytest.raises(ConfigError, match='exceeds force.upper'):
        checked(params.replace({'force.lower': 50.0}))
    with pytest.raises(ConfigError, match='collision.d_check: must exceed collision.d_safe'):
        checked(params.replace({'collision.d_check': 0.001, 'collision.d_safe': 0.002}))
    with pytest.raises(ConfigError, match='path.timesteps: must be >= 3'):
        params.replace({'path.timesteps': 1})
    with pytest.raises(ConfigError, match='waypoints.radius_tolerance'):
        params.replace({'waypoints.radius_tolerance': -0.001})
    with pytest.raises(ConfigError, match=r"force.middle: is not a parameter of planner "
                                          r"\(closest: 'force.lower'\)"):
        load_planner_params(overrides={'force.middle': 3.0})


def test_too_few_timesteps_for_the_waypoints_are_refused(planner):
    config = planner.config.replace({'path.timesteps': 6})
    with pytest.raises(PlanningError, match='need more than 6 timesteps'):
        OfflinePlanner(config, planner.kinematics, planner.board).plan(
            planner.kinematics.config.home)


def test_the_verifier_refuses_a_path_that_misses_the_seating_via_points(planner):
    # A nominal path judged against a board whose target pulley sits 8 mm to the side: its
    # waypoints are then outside the boxes of that board's seating via points.
    kinematics, config = Kinematics(), planner.config
    home = kinematics.config.home
    plan = planner.plan(home)
    task = planner.check(home).task
    for offset, passes in (((0.0, 0.0), True), ((0.0, 0.008), False)):
        board = load_task_board().with_target_offset(offset)
        check = verify_path(plan.path, dataclasses.replace(task, board=board), kinematics,
                            build_collision_model(kinematics, board), BeltModel(board), config)
        assert check.passed == passes, check.failures()
        if not passes:
            assert check.violations['via_box'] > 2e-3 and 'via_box violated by' in ' '.join(
                check.failures())
