"""The client's argument checks: seeds, poses and sim times, refused with a ValueError that
names the problem (pure, milliseconds)."""

import math

import numpy as np
import pytest

from belt_client.arguments import MAX_SEED, check_pose, check_seed, check_sim_time


@pytest.mark.parametrize('seed', [-1, 0, 7301, MAX_SEED, np.int64(12)])
def test_seeds_in_the_sims_range_are_taken_as_ints(seed):
    assert check_seed(seed) == int(seed) and type(check_seed(seed)) is int


@pytest.mark.parametrize('seed, problem', [
    (-2, 'seed must be in -1..2147483647'),
    (MAX_SEED + 1, 'got 2147483648'),
    (math.nan, 'got nan'),
    (math.inf, 'got inf'),
    (3.0, '(float)'),
    ('3', "got '3' (str)"),
    (True, '(bool)'),
    (None, '(NoneType)'),
])
def test_bad_seeds_are_refused_naming_the_range(seed, problem):
    with pytest.raises(ValueError, match='seed must be') as error:
        check_seed(seed)
    assert problem in str(error.value)


def pose(x=0.765, y=0.0, z=0.03, yaw=0.3) -> np.ndarray:
    transform = np.eye(4)
    transform[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    transform[:3, 3] = [x, y, z]
    return transform


def test_a_rigid_transform_is_taken_as_a_copy():
    goal = pose()
    checked = check_pose(goal.tolist(), 'goal')
    np.testing.assert_array_equal(checked, goal)
    checked[0, 3] = 9.0
    assert goal[0, 3] == 0.765


def with_entry(row: int, column: int, value: float) -> np.ndarray:
    transform = pose()
    transform[row, column] = value
    return transform


@pytest.mark.parametrize('goal, problem', [
    (with_entry(0, 3, math.nan), 'goal has non-finite entries'),
    (with_entry(2, 3, math.inf), 'goal has non-finite entries'),
    (np.eye(3), 'goal must be a 4x4 transform, got shape (3, 3)'),
    ('pulley', "goal must be a 4x4 transform, got 'pulley'"),
    (with_entry(3, 0, 0.1), 'bottom row must be 0 0 0 1'),
    (np.diag([1.01, 1.0, 1.0, 1.0]), 'not a rotation (R^T R off identity by 0.02'),
    (np.diag([1.0, 1.0, -1.0, 1.0]), 'det -1'),
])
def test_bad_goals_are_refused_naming_the_problem(goal, problem):
    with pytest.raises(ValueError) as error:
        check_pose(goal, 'goal')
    assert problem in str(error.value)


def test_a_rotation_off_by_rounding_only_is_taken():
    check_pose(with_entry(0, 0, pose()[0, 0] + 1e-9), 'goal')


@pytest.mark.parametrize('seconds', [-0.002, math.nan, math.inf, '1', None, True])
def test_bad_sim_times_are_refused(seconds):
    with pytest.raises(ValueError, match=r'start_s must be a finite sim time >= 0 s, got '):
        check_sim_time(seconds, 'start_s')


def test_sim_times_are_floats():
    assert check_sim_time(12, 'start_s') == 12.0 and check_sim_time(0.0, 'start_s') == 0.0
