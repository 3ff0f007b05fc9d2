"""Offline planning on a fixed seeded task set, checked independently; bad input refused."""

import dataclasses

import numpy as np
import pytest

from belt_common.collision import build_collision_model
from belt_common.kinematics import Kinematics
from belt_description.config import ConfigError, load_node_settings
from belt_description.task_board import load_task_board
from belt_planner.belt_model import BeltModel
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import NODE, PACKAGE, SETTINGS, build_config, load_planner_config
from belt_planner.problem import PlanningError
from belt_planner.verification import verify_path

TASKS = 20


@pytest.fixture(scope='module')
def planner():
    return OfflinePlanner(load_planner_config())


def test_every_task_of_the_seeded_set_satisfies_every_constraint(planner):
    # The checker gets its own kinematics, collision model and belt model.
    kinematics, board = Kinematics(), load_task_board()
    collision_model, belt = build_collision_model(kinematics, board), BeltModel(board)
    config = planner.config
    for seed in range(TASKS):
        waypoints = planner.random_waypoints(np.random.default_rng(seed))
        plan = planner.plan(kinematics.config.home, waypoints=waypoints)
        assert plan.success, f'task {seed}: {plan.message}'
        check = verify_path(plan.path, kinematics.config.home, plan.waypoints, board.base_p_goal,
                            kinematics, collision_model, belt, config, subdivisions=8)
        assert check.passed, f'task {seed}: {check.failures()}'
        assert check.min_distance > 0.0
        forces = check.forces[1:]
        assert forces.min() >= config.force_lower - config.tolerances.force
        assert forces.max() <= config.force_upper + config.tolerances.force
        end = kinematics.frame_pose(plan.path.positions[-1])[:3, 3]
        assert np.linalg.norm(end - board.base_p_goal) < 2e-3
        assert plan.path.duration >= config.nominal_duration - 1e-9
        assert np.allclose(plan.forces, check.forces)


def test_waypoints_and_paths_are_reproducible(planner):
    first = planner.random_waypoints(np.random.default_rng(7))
    again = planner.random_waypoints(np.random.default_rng(7))
    other = planner.random_waypoints(np.random.default_rng(8))
    assert all(np.array_equal(a.board_xyz, b.board_xyz) for a, b in zip(first, again))
    assert not np.allclose(first[0].board_xyz, other[0].board_xyz)
    home = planner.kinematics.config.home
    assert np.array_equal(planner.plan(home, waypoints=first).path.positions,
                          planner.plan(home, waypoints=again).path.positions)


def test_random_waypoints_sit_inside_the_force_band(planner):
    belt, config = BeltModel(planner.board), planner.config
    for seed in range(10):
        for waypoint in planner.random_waypoints(np.random.default_rng(seed)):
            elongation = belt.state(planner.to_base(waypoint.board_xyz)).elongation[0]
            force = config.hunt_crossley.force(elongation)
            assert config.force_lower < force < config.force_upper


@pytest.mark.parametrize('change, words', [
    (lambda q: q * np.nan, 'finite'),
    (lambda q: q + [0.0, 0.0, 4.0, 0.0, 0.0, 0.0], 'outside the planning joint limits'),
    (lambda q: q[:5], 'shape'),
])
def test_bad_start_configurations_are_refused(planner, change, words):
    with pytest.raises(PlanningError, match=words):
        planner.plan(change(planner.kinematics.config.home.copy()))


def test_a_slack_start_is_refused(planner):
    kinematics = planner.kinematics
    target = kinematics.frame_pose(kinematics.config.home)
    # Toward the large pulley at the same height (the start is over the small one): slack.
    target[:3, 3] -= 0.03 * planner.board.base_T_board[:3, 0]
    q = kinematics.solve_ik(target, kinematics.config.home).q
    with pytest.raises(PlanningError, match='outside the band'):
        planner.plan(q)


def test_a_target_pulley_far_from_the_board_is_refused(planner):
    target = planner.board.base_T_pulley(planner.board.target)[:3, 3] + [0.05, 0.0, 0.0]
    with pytest.raises(PlanningError, match='from the task board'):
        planner.plan(planner.kinematics.config.home, target)


def test_a_failed_solve_is_never_a_success(planner):
    # Force band too narrow for the goal's stretch: the optimiser must say it failed.
    config = dataclasses.replace(planner.config, force_upper=5.0)
    narrow = OfflinePlanner(config, planner.kinematics, planner.board)
    plan = narrow.plan(planner.kinematics.config.home)
    assert not plan.success
    assert plan.worst_violation['force'] > config.tolerances.force or \
        plan.worst_violation['goal'] > config.tolerances.goal
    assert 'force' in plan.message or 'goal' in plan.message


def test_settings_are_validated():
    values = load_node_settings(PACKAGE, NODE, SETTINGS)
    with pytest.raises(ConfigError, match='exceeds force.upper'):
        build_config({**values, 'force.lower': 50.0})
    with pytest.raises(ConfigError, match='path.timesteps: must be >= 3'):
        build_config({**values, 'path.timesteps': 1})
    with pytest.raises(ConfigError, match='must hold 3 numbers for each of the 2 fractions'):
        build_config({**values, 'waypoints.board_xyz': [0.08, 0.0, 0.08]})
    with pytest.raises(ConfigError, match=r"force.middle: is not a parameter of planner "
                                          r"\(closest: 'force.lower'\)"):
        load_planner_config(overrides={'force.middle': 3.0})
