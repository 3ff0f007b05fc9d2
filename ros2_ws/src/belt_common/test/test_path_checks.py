"""The shared path checks on joint paths made here by inverse kinematics: a path that keeps
every bound passes; one into the plate, one too fast, one tilted, one past a joint limit
each fail with that kind named."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from belt_common.collision import build_collision_model
from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_common.path_checks import PathBounds, check_path
from belt_description.task_board import load_task_board

BOUNDS = PathBounds(velocity_scale=0.5, speed=0.03, max_tilt=0.1745, clearance=0.003,
                    tilt_tolerance=0.005, clearance_tolerance=0.0005)


@pytest.fixture(scope='module')
def cell():
    kinematics, board = Kinematics(), load_task_board()
    return kinematics, board, build_collision_model(kinematics, board)


def straight_down(kinematics, board, depth: float, duration: float, tilt: float = 0.0):
    """The gripper from home straight down by `depth` (m) in `duration` s, 21 poses, the
    tool turned by `tilt` (rad) about the base x axis on the way."""
    home = kinematics.frame_pose(kinematics.config.home)
    q, positions = kinematics.config.home, []
    for fraction in np.linspace(0.0, 1.0, 21):
        target = home.copy()
        target[:3, 3] -= fraction * depth * board.base_T_board[:3, 2]
        target[:3, :3] = Rotation.from_rotvec([fraction * tilt, 0, 0]).as_matrix() @ home[:3, :3]
        result = kinematics.solve_ik(target, q)
        assert result.success, result.message
        q = result.q
        positions.append(q)
    return JointPath(np.linspace(0.0, duration, 21), np.array(positions))


def test_a_path_within_every_bound_passes(cell):
    kinematics, board, collision = cell
    check = check_path(straight_down(kinematics, board, 0.02, 2.0), kinematics, collision,
                       board.base_T_board[:3, :3], BOUNDS)
    assert check.passed, check.failures()
    assert check.min_distance > 0.01


def test_each_violated_bound_is_named_with_its_size(cell):
    kinematics, board, collision = cell
    home_height = (kinematics.frame_pose(kinematics.config.home)[:3, 3]
                   - board.base_T_board[:3, 3]) @ board.base_T_board[:3, 2]
    # Into the plate: 5 mm below its surface at the end.
    into = check_path(straight_down(kinematics, board, home_height + 0.005, 40.0), kinematics,
                      collision, board.base_T_board[:3, :3], BOUNDS)
    assert not into.passed and into.violations['collision'] > 0.005
    assert any(failure.startswith('collision violated') for failure in into.failures())
    # 20 mm in 0.2 s: 0.1 m/s at the gripper against 0.03 m/s.
    fast = check_path(straight_down(kinematics, board, 0.02, 0.2), kinematics, collision,
                      board.base_T_board[:3, :3], BOUNDS)
    assert fast.violations['speed'] == pytest.approx(0.1 - 0.03, abs=0.01)
    assert [f.split()[0] for f in fast.failures()] in (['speed'], ['velocity', 'speed'])
    # Tilted 0.3 rad by the end against 0.1745.
    tilted = check_path(straight_down(kinematics, board, 0.02, 4.0, tilt=0.3), kinematics,
                        collision, board.base_T_board[:3, :3], BOUNDS)
    assert tilted.violations['orientation'] == pytest.approx(np.sin(0.3) - np.sin(0.1745),
                                                             abs=0.01)
    assert tilted.where['orientation'] == 20
    # Past the elbow's upper limit at the last pose.
    path = straight_down(kinematics, board, 0.02, 2.0)
    beyond = path.positions.copy()
    beyond[-1, 2] = kinematics.upper[2] + 0.01
    over = check_path(JointPath(path.times, beyond), kinematics, collision,
                      board.base_T_board[:3, :3], BOUNDS)
    assert over.violations['joint_limits'] == pytest.approx(0.01, abs=1e-9)
