"""Kinematics of the URDF against an independent DH implementation, finite differences and IK."""

import numpy as np
import pinocchio as pin
import pytest

from belt_common.kinematics import IkOptions, Kinematics

# Universal Robots' published UR10e DH parameters (standard convention).
DH_D = [0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655]
DH_A = [0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0]
DH_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]

# The UR ROS description's fixed frames around the DH chain: the chain starts at
# base_link_inertia = base_link rotated pi about z, and tool0 coincides with the DH flange
# frame (wrist_3_link -> flange -> tool0 composes to the identity).
BASE_LINK_T_DH_BASE = np.diag([-1.0, -1.0, 1.0, 1.0])
DH_FLANGE_T_TOOL0 = np.eye(4)


def dh_forward(q):
    transform = np.eye(4)
    for theta, d, a, alpha in zip(q, DH_D, DH_A, DH_ALPHA):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        transform = transform @ np.array([[ct, -st * ca, st * sa, a * ct],
                                          [st, ct * ca, -ct * sa, a * st],
                                          [0.0, sa, ca, d],
                                          [0.0, 0.0, 0.0, 1.0]])
    return BASE_LINK_T_DH_BASE @ transform @ DH_FLANGE_T_TOOL0


@pytest.fixture(scope='module')
def kinematics():
    return Kinematics()


def random_configurations(kinematics, count, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(kinematics.lower, kinematics.upper, size=(count, kinematics.dof))


def test_forward_kinematics_matches_dh_at_1000_configurations(kinematics):
    worst_position, worst_rotation = 0.0, 0.0
    for q in random_configurations(kinematics, 1000, seed=1):
        urdf = kinematics.frame_pose(q, 'tool0')
        dh = dh_forward(q)
        worst_position = max(worst_position, np.max(np.abs(urdf[:3, 3] - dh[:3, 3])))
        angle = np.linalg.norm(pin.log3(urdf[:3, :3].T @ dh[:3, :3]))
        worst_rotation = max(worst_rotation, angle)
    assert worst_position < 1e-9
    assert worst_rotation < 1e-9


def test_gripper_frame_is_150_mm_along_tool_z(kinematics):
    q = random_configurations(kinematics, 1, seed=2)[0]
    tool0 = kinematics.frame_pose(q, 'tool0')
    gripper = kinematics.frame_pose(q, 'gripper_tcp')
    np.testing.assert_allclose(gripper[:3, 3], tool0[:3, 3] + 0.15 * tool0[:3, 2], atol=1e-12)
    np.testing.assert_allclose(gripper[:3, :3], tool0[:3, :3], atol=1e-12)


@pytest.mark.parametrize('frame', ['tool0', 'gripper_tcp', 'wrist_2_link'])
def test_jacobian_matches_central_differences(kinematics, frame):
    step = 1e-6
    for q in random_configurations(kinematics, 20, seed=3):
        jacobian = kinematics.frame_jacobian(q, frame)
        numeric = np.zeros_like(jacobian)
        for joint in range(kinematics.dof):
            dq = np.zeros(kinematics.dof)
            dq[joint] = step
            plus, minus = kinematics.frame_pose(q + dq, frame), kinematics.frame_pose(q - dq, frame)
            numeric[:3, joint] = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
            rotation_rate = (plus[:3, :3] - minus[:3, :3]) / (2 * step) @ kinematics.frame_pose(
                q, frame)[:3, :3].T
            numeric[3:, joint] = [rotation_rate[2, 1], rotation_rate[0, 2], rotation_rate[1, 0]]
        np.testing.assert_allclose(jacobian, numeric, atol=1e-7)
        pose, same_jacobian = kinematics.frame_pose_and_jacobian(q, frame)
        np.testing.assert_array_equal(pose, kinematics.frame_pose(q, frame))
        np.testing.assert_array_equal(same_jacobian, jacobian)


def test_ik_converges_from_random_seeds_for_reachable_targets(kinematics):
    targets = random_configurations(kinematics, 100, seed=4)
    seeds = random_configurations(kinematics, 100, seed=5)
    single_attempt_successes = 0
    for q_target, q_seed in zip(targets, seeds):
        target = kinematics.frame_pose(q_target)
        single = kinematics.solve_ik(target, q_seed)
        single_attempt_successes += single.success
        result = kinematics.solve_ik(target, q_seed, options=IkOptions(restarts=10, seed=7))
        assert result.success, result.message
        reached = kinematics.frame_pose(result.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-6
        assert result.position_error <= 1e-6 and result.rotation_error <= 1e-6
        assert np.all(result.q >= kinematics.lower) and np.all(result.q <= kinematics.upper)
    # DLS from a uniformly random seed stalls against a joint limit in about half the
    # cases (52 of these 100); the random restarts are what make IK dependable.
    assert single_attempt_successes >= 40


def test_ik_reports_failure_for_unreachable_targets(kinematics):
    reach = 0.6127 + 0.57155 + 0.11985 + 0.15 + 0.2  # generous bound on the arm's reach
    for direction in np.eye(3):
        target = np.eye(4)
        target[:3, 3] = direction * (reach + 0.3)
        result = kinematics.solve_ik(target, kinematics.config.home,
                                     options=IkOptions(restarts=3))
        assert not result.success
        assert result.position_error > 0.2
        assert 'no convergence' in result.message


def test_position_only_ik_ignores_orientation(kinematics):
    target = kinematics.frame_pose(kinematics.config.home)
    target[:3, 3] += [0.05, -0.05, 0.05]
    target[:3, :3] = np.eye(3)  # unreachable together with that position near the board
    result = kinematics.solve_ik(target, kinematics.config.home,
                                 options=IkOptions(position_only=True))
    assert result.success
    assert np.linalg.norm(kinematics.frame_pose(result.q)[:3, 3] - target[:3, 3]) <= 1e-6


@pytest.mark.parametrize('bad', [np.full(6, np.nan), np.zeros(5)])
def test_kinematics_rejects_bad_joint_vectors(kinematics, bad):
    with pytest.raises(ValueError):
        kinematics.frame_pose(bad)
