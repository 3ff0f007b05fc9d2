"""Config files: the shipped ones load; bad values are refused naming file, key and problem."""

import math

import numpy as np
import pytest
import yaml

from belt_description.config import ConfigError
from belt_description.paths import share_file
from belt_description.robot import load_robot_config
from belt_description.task_board import load_task_board


def shipped(name):
    return yaml.safe_load(share_file('config', name).read_text())


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def assert_refused(tmp_path, name, load, edit, key, problem):
    """Load the shipped file `name` after `edit`; the error must name file, key and problem."""
    data = shipped(name)
    edit(data)
    path = write(tmp_path, name, data)
    with pytest.raises(ConfigError) as raised:
        load(path)
    assert (raised.value.path, raised.value.key) == (str(path), key)
    assert problem in raised.value.problem
    assert str(raised.value).startswith(f'{path}: {key}: ')


def test_shipped_task_board_matches_the_wrs2020_belt_task():
    board = load_task_board()
    assert board.start_pulley.pitch_diameter == pytest.approx(0.060)
    assert board.target_pulley.pitch_diameter == pytest.approx(0.030)
    assert board.center_distance() == pytest.approx(0.130, abs=0.005)
    assert board.belt.loop_length == pytest.approx(0.400)
    assert board.belt.cross_section_diameter == pytest.approx(0.004)
    stretch = board.seated_path_length() / board.belt.loop_length - 1.0
    assert 0.005 < stretch < 0.015  # a seated belt is stretched about 0.9 %


def test_seating_path_runs_from_the_grasp_point_round_the_target_to_the_goal():
    board = load_task_board()
    path = board.board_seating_path()
    assert path[0] == pytest.approx(board.board_p_grasp)
    base_p_end = board.base_T_board[:3, :3] @ path[-1] + board.base_T_board[:3, 3]
    assert base_p_end == pytest.approx(board.base_p_goal, abs=1e-9)
    target = board.target_pulley
    offset = path[1:, :2] - target.board_p_center[:2]
    angles = np.unwrap(np.arctan2(offset[:, 1], offset[:, 0]))
    assert np.max(np.abs(np.diff(angles))) <= math.radians(5.0) + 1e-9
    # Round both sides of the pulley, always outside its flange, never below the groove.
    assert angles.max() > math.radians(40.0) and angles.min() < math.radians(-55.0)
    assert np.linalg.norm(offset, axis=1).min() >= 0.5 * target.flange_diameter + 0.003
    assert path[1:, 2].min() == pytest.approx(target.groove_height)


def test_points_about_the_target_move_with_the_target_pulley():
    board = load_task_board()
    target = board.target_pulley
    # Angle 0 points away from the start pulley (+x on this board), pi/2 to +y.
    points = board.board_p_about_target([[0.0, 0.024, 0.0], [math.pi / 2, 0.03, 0.01]])
    assert points[0] == pytest.approx(target.board_p_center + [0.024, 0.0, target.groove_height])
    assert points[1] == pytest.approx(target.board_p_center + [0.0, 0.03,
                                                               target.groove_height + 0.01])
    # Moved, they keep their radius and height and their angle from the new outward line.
    moved = board.with_target_offset([0.004, -0.002])
    shifted = moved.board_p_about_target([[0.0, 0.024, 0.0], [math.pi / 2, 0.03, 0.01]])
    center = moved.target_pulley.board_p_center
    outward = center[:2] - moved.start_pulley.board_p_center[:2]
    heading = math.atan2(outward[1], outward[0])
    offsets = shifted[:, :2] - center[:2]
    assert np.linalg.norm(offsets, axis=1) == pytest.approx([0.024, 0.03], abs=1e-12)
    assert np.arctan2(offsets[:, 1], offsets[:, 0]) - heading == pytest.approx(
        [0.0, math.pi / 2], abs=1e-12)
    assert shifted[:, 2] == pytest.approx(points[:, 2], abs=1e-12)
    # The seating path's via points are these points.
    via = [[v.angle, v.radius, v.height] for v in moved.seating_motion.via]
    path = moved.board_seating_path()
    for point in moved.board_p_about_target(via):
        assert np.min(np.linalg.norm(path - point, axis=1)) < 1e-12


def test_shipped_robot_config_lists_the_driver_joints():
    config = load_robot_config()
    assert config.joint_names == ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
                                  'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint')
    assert config.urdf_limits.velocity == pytest.approx([math.radians(120)] * 2
                                                        + [math.radians(180)] * 4)
    assert list(config.urdf_limits.effort) == [330, 330, 150, 56, 56, 56]
    assert config.planning_limits.upper[2] == pytest.approx(math.pi)


@pytest.mark.parametrize('edit, key, problem', [
    (lambda d: d['pulleys']['small'].update(pitch_diameter=-0.03),
     'pulleys.small.pitch_diameter', 'must be positive'),
    (lambda d: d['pulleys']['large'].update(flange_diameter=float('nan')),
     'pulleys.large.flange_diameter', 'must be finite'),
    (lambda d: d['belt'].pop('loop_length'), 'belt.loop_length', 'is missing'),
    (lambda d: d['belt'].update(loop_length='long'), 'belt.loop_length', 'must be a number'),
    (lambda d: d['belt'].update(loop_length=0.5), 'belt.loop_length', 'in tension'),
    (lambda d: d['task'].update(target='medium'), 'task.target', "unknown value 'medium'"),
    (lambda d: d['board']['plate'].update(thikness=0.01), 'board.plate.thikness',
     'unknown key'),
    (lambda d: d['pulleys']['small'].update(center_xy=[-0.03, 0.0]),
     'pulleys.small.center_xy', 'flanges overlap'),
    (lambda d: d['task']['seating_motion']['via'].pop(), 'task.seating_motion.via',
     'must end at the goal'),
    (lambda d: d['task']['seating_motion']['via'][1].__setitem__(1, 0.015),
     'task.seating_motion.via[1]', "outside the small pulley's flange"),
    (lambda d: d['task']['seating_motion']['via'][2].__setitem__(2, 'low'),
     'task.seating_motion.via[2][2]', 'must be a number'),
    (lambda d: d['task']['seating_motion'].update(speed=0.0), 'task.seating_motion.speed',
     'must be positive'),
])
def test_bad_task_board_is_refused(tmp_path, edit, key, problem):
    assert_refused(tmp_path, 'task_board.yaml', load_task_board, edit, key, problem)


@pytest.mark.parametrize('edit, key, problem', [
    (lambda d: d['joint_names'].__setitem__(2, 'elbow'), 'joint_names',
     "unknown joint name 'elbow'"),
    (lambda d: d['home'].update(wrist_4_joint=0.0), 'home.wrist_4_joint',
     "unknown joint name 'wrist_4_joint'"),
    (lambda d: d['home'].update(elbow_joint=float('nan')), 'home.elbow_joint', 'must be finite'),
    (lambda d: d['home'].update(elbow_joint=4.0), 'home.elbow_joint', 'must be <='),
    (lambda d: d['home'].pop('wrist_3_joint'), 'home.wrist_3_joint', 'is missing'),
    (lambda d: d.update(gripper_frame='finger'), 'gripper_frame', "unknown value 'finger'"),
    (lambda d: d['planning_position_limits'].update(elbow_joint=[1.0, -1.0]),
     'planning_position_limits.elbow_joint', 'must be below'),
])
def test_bad_robot_config_is_refused(tmp_path, edit, key, problem):
    assert_refused(tmp_path, 'robot.yaml', load_robot_config, edit, key, problem)


def test_missing_and_malformed_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match='does not exist'):
        load_task_board(tmp_path / 'absent.yaml')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('board: [unclosed\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_task_board(broken)
    scalar = tmp_path / 'scalar.yaml'
    scalar.write_text('42\n')
    with pytest.raises(ConfigError, match='mapping at the top level'):
        load_robot_config(scalar)
