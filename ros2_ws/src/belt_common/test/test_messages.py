"""Path messages keep their poses' times exactly, whatever clock stamped them."""

import numpy as np

from belt_common.messages import path_message, pose_times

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
