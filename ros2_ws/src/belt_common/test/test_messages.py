"""Path messages keep their poses' times exactly, whatever clock stamped them; times in
float seconds compare with stamps in ns; rotations to and from quaternions as scipy has
them."""

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation

from belt_common.messages import (
    matrix_to_pose,
    path_message,
    pose_times,
    pose_to_matrix,
    quaternion_to_rotation,
    rotation_to_quaternion,
    seconds_to_nanoseconds,
)

WALL_CLOCK_NS = 1_797_726_143_035_581_088  # a wall-clock stamp of 2026 (1.8e9 s)


def test_pose_times_are_the_same_whatever_the_paths_absolute_stamp():
    times = np.array([0.0, 0.1, 0.35, 1.0 / 3.0 + 2.0, 7.547368526])
    poses = np.repeat(np.eye(4)[None], len(times), axis=0)
    on_sim_time = pose_times(path_message(poses, times, 'base_link', 936_000_000))
    on_wall_time = pose_times(path_message(poses, times, 'base_link', WALL_CLOCK_NS))
    np.testing.assert_array_equal(on_sim_time, on_wall_time)
    # Exact to the ns the stamps hold (rounded once, each time from the path's start).
    np.testing.assert_allclose(on_wall_time, times, rtol=0, atol=0.5e-9)
    # In float seconds, the way it was done before, the wall-clock path was 0.1-0.2 us off.
    stamps = WALL_CLOCK_NS * 1e-9 + times
    assert np.max(np.abs((stamps - stamps[0]) - times)) > 1e-8
    assert len(pose_times(path_message(poses[:0], times[:0], 'base_link', 0))) == 0


def test_a_hold_time_summed_in_float_seconds_is_reached_at_its_step_in_ns():
    """An experiment episode once waited 180 s for a sim that had stopped: the hold time
    the client summed (reset + 2 s + release + settle) lies an ulp above the
    step the sim holds at, so in float seconds that step's /clock never reaches it."""
    reset_s = 122320 * 0.002                 # the sim's reset time, as its answer gives it
    hold_s = reset_s + 2.0 + 8.382 + 1.0     # as the cell schedules it
    step_ns = 256_022_000_000                # the sim holds at the first step at or after it
    assert seconds_to_nanoseconds(hold_s) == step_ns
    assert step_ns * 1e-9 < hold_s           # the old comparison: waits for ever
    assert step_ns >= seconds_to_nanoseconds(hold_s)


def test_quaternions_convert_as_scipy_converts_them_any_norm_and_back():
    rng = np.random.default_rng(5)
    for quaternion in rng.normal(size=(200, 4)) * rng.uniform(0.01, 100.0, size=(200, 1)):
        rotation = quaternion_to_rotation(quaternion)
        np.testing.assert_allclose(rotation, Rotation.from_quat(quaternion).as_matrix(),
                                   atol=1e-14)
        back = rotation_to_quaternion(rotation)
        assert np.linalg.norm(back) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(quaternion_to_rotation(back), rotation, atol=1e-14)
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_euler('xyz', [0.3, -1.2, 2.9]).as_matrix()
    transform[:3, 3] = [0.61, -0.24, 0.375]
    np.testing.assert_allclose(pose_to_matrix(matrix_to_pose(transform)), transform,
                               atol=1e-15)


@pytest.mark.parametrize('quaternion', [(0.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0),
                                        (np.inf, 0.0, 0.0, 1.0)])
def test_a_pose_whose_quaternion_has_no_direction_is_refused(quaternion):
    pose = Pose()
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = (float(v) for v in quaternion)
    with pytest.raises(ValueError, match='cannot be normalized'):
        pose_to_matrix(pose)
