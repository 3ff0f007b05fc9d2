"""Tool references from joint paths and poses; the per-cycle safety checks."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from hybrid_controller.reference import ToolReference
from hybrid_controller.safety import SafetyLimits, SafetyMonitor


def test_reference_from_a_joint_path_passes_through_its_poses():
    kinematics = Kinematics()
    home = kinematics.config.home
    path = JointPath(np.array([0.0, 1.0, 3.0]),
                     np.array([home, home + 0.05, home + [0.1, 0.0, -0.05, 0.0, 0.0, 0.1]]))
    reference = ToolReference.from_joint_path(path, kinematics)
    for t, q in zip(path.times, path.positions):
        sample = reference.sample(t)
        pose = kinematics.frame_pose(q)
        assert np.allclose(sample.position, pose[:3, 3], atol=1e-12)
        assert np.allclose(sample.rotation, pose[:3, :3], atol=1e-9)
    middle = reference.sample(2.0)
    expected = 0.5 * (reference.positions[1] + reference.positions[2])
    assert np.allclose(middle.position, expected)
    assert np.allclose(middle.velocity, (reference.positions[2] - reference.positions[1]) / 2.0)
    assert not middle.finished and reference.sample(3.0).finished
    assert np.allclose(reference.sample(10.0).position, reference.positions[-1])
    assert np.allclose(reference.sample(10.0).velocity, 0.0)


def test_reference_slerps_orientation_and_refuses_bad_input():
    rotations = Rotation.from_euler('z', [[0.0], [90.0]], degrees=True).as_matrix()
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[:, :3, :3] = rotations
    reference = ToolReference.from_poses(np.array([5.0, 7.0]), poses)  # times re-based to 0
    halfway = Rotation.from_matrix(reference.sample(1.0).rotation).as_euler('xyz', degrees=True)
    assert halfway[2] == pytest.approx(45.0)
    with pytest.raises(ValueError, match='strictly increase'):
        ToolReference(np.array([0.0, 0.0]), np.zeros((2, 3)), rotations)
    with pytest.raises(ValueError, match='NaN'):
        ToolReference(np.array([0.0, 1.0]), np.full((2, 3), np.nan), rotations)


def test_safety_checks_say_why_they_hold():
    monitor = SafetyMonitor(SafetyLimits())
    q, wrench = np.zeros(6), np.zeros(6)
    assert monitor.check_inputs(1.0, q, 0.995, wrench, 0.995) is None
    assert 'no joint state' in monitor.check_inputs(1.0, None, None, wrench, 0.995)
    assert 'NaN' in monitor.check_inputs(1.0, q * np.nan, 0.995, wrench, 0.995)
    assert 'expected 6' in monitor.check_inputs(1.0, q[:5], 0.995, wrench, 0.995)
    assert '12.0 ms old' in monitor.check_inputs(1.0, q, 0.988, wrench, 0.995)
    assert 'wrench is 20.0 ms old' in monitor.check_inputs(1.0, q, 0.995, wrench, 0.980)
    assert monitor.check_inputs(1.0, q, 0.995, None, None, require_wrench=False) is None
    assert monitor.check_ages(1.0, None, 0.995) == 'no joint state received'
    assert monitor.check_ages(1.0, 0.995, None) == 'no wrench received'
    assert monitor.check_ages(1.0, 0.995, None, require_wrench=False) is None
    assert monitor.check_wrench(np.array([0, 0, 79.0, 0, 0, 0])) is None
    assert 'force z -81.0 N' in monitor.check_wrench(np.array([0, 0, -81.0, 0, 0, 0]))
    assert 'torque y' in monitor.check_wrench(np.array([0, 0, 0, 0, 9.0, 0]))
    assert monitor.check_reference_step(None, np.zeros(3)) is None
    assert monitor.check_reference_step(np.zeros(3), np.array([0.005, 0, 0])) is None
    assert 'jumps 20.0 mm' in monitor.check_reference_step(np.zeros(3), np.array([0.02, 0, 0]))
    with pytest.raises(ValueError):
        SafetyLimits(joint_state_timeout=0.0)
