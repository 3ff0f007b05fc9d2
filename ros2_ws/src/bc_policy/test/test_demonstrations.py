"""Loading demonstrations: the recorder's dataset export and belt_planner batch bags."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bc_policy.demonstrations import (
    Demonstration,
    DemonstrationError,
    load_dataset,
    load_episode,
    read_offline_paths,
    trim_still_ends,
)
from bc_policy.tool_path import ToolPath, align
from belt_common.bags import BagWriter
from belt_planner.batch import BATCH_QOS, TOPICS, PathResult, write_path

JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint')


def episode_arrays(samples=120, rate_hz=100.0, still=10):
    """Arrays as demo_recorder's export writes them: a tool path that stands still for
    `still` samples at each end, its correction, and fields bc_policy does not use."""
    t = np.arange(samples) / rate_hz
    u = np.clip((np.arange(samples) - still) / (samples - 2 * still - 1), 0.0, 1.0)
    offline = np.column_stack([0.7 + 0.08 * u, 0.01 * u, 0.157 - 0.127 * u])
    correction = np.column_stack([np.zeros(samples), np.zeros(samples),
                                  0.006 * np.sin(np.pi * u) ** 2])
    orientation = Rotation.from_euler('xz', np.column_stack([np.full(samples, np.pi), 0.1 * u])
                                      ).as_quat()
    tool = offline + correction
    return {'t': t, 't0_ns': np.int64(1_700_000_000_000_000_000), 'tool_position': tool,
            'tool_orientation': orientation, 'correction': correction,
            'offline_position': tool - correction, 'wrench': np.zeros((samples, 6)),
            'joint_positions': np.zeros((samples, 6)),
            'planned_path_position': offline[::10], 'planned_path_orientation': orientation[::10],
            'target_pulley_position': np.array([0.9, -0.1, 0.05])}


def write_dataset(directory, episodes):
    directory.mkdir(parents=True, exist_ok=True)
    entries = []
    for name, arrays in episodes.items():
        np.savez(directory / f'{name}.npz', **arrays)
        entries.append({'file': f'{name}.npz'})
    (directory / 'index.json').write_text(json.dumps(
        {'format': 'belt_demo_dataset', 'version': 1, 'rate_hz': 100.0, 'episodes': entries,
         'skipped': []}))
    return directory


def test_dataset_episodes_load_with_their_pure_correction(tmp_path):
    arrays = episode_arrays()
    directory = write_dataset(tmp_path / 'dataset', {'episode_a': arrays,
                                                     'episode_b': episode_arrays(80)})
    demonstrations = load_dataset(directory)
    assert [d.name for d in demonstrations] == ['episode_a', 'episode_b']
    first = demonstrations[0]
    np.testing.assert_array_equal(first.corrected.base_p_tool, arrays['tool_position'])
    np.testing.assert_allclose(first.correction, arrays['correction'], atol=1e-15)
    np.testing.assert_array_equal(first.offline.times, first.corrected.times)
    np.testing.assert_array_equal(first.base_p_pulley, [0.9, -0.1, 0.05])
    # Samples 0-10 are at the start (u = 0), 109-119 at the end (u = 1): trimmed but for
    # one still sample at each end.
    trimmed = trim_still_ends(first, radius=0.0005)
    assert len(trimmed.corrected) == 120 - 2 * 11 + 2
    np.testing.assert_allclose(trimmed.corrected.base_p_tool[0], arrays['tool_position'][0])
    np.testing.assert_allclose(trimmed.corrected.base_p_tool[-1], arrays['tool_position'][-1])


def test_an_episode_without_offline_position_has_no_correction(tmp_path):
    arrays = episode_arrays()
    del arrays['offline_position'], arrays['correction'], arrays['target_pulley_position']
    directory = write_dataset(tmp_path / 'dataset', {'uncorrected': arrays})
    demonstration = load_dataset(directory)[0]
    assert demonstration.offline is None and demonstration.base_p_pulley is None
    with pytest.raises(ValueError, match='no offline reference'):
        _ = demonstration.correction


@pytest.mark.parametrize('damage, words', [
    (lambda a: a.pop('tool_position'), ["missing field 'tool_position'", 'episode.npz']),
    (lambda a: a.pop('t'), ["missing field 't'"]),
    (lambda a: a.update(tool_orientation=a['tool_orientation'][:-1]),
     ["field 'tool_orientation' has shape (119, 4), expected (120, 4)"]),
    (lambda a: a.update(offline_position=a['offline_position'][:, :2]),
     ["field 'offline_position' has shape"]),
    (lambda a: a['tool_position'].__setitem__((5, 1), np.nan),
     ["'tool_position' holds NaN"]),
    (lambda a: a['target_pulley_position'].__setitem__(0, np.inf),
     ["'target_pulley_position' holds NaN or infinite"]),
    (lambda a: a.update(t=a['t'][::-1].copy()), ['times must strictly increase']),
])
def test_malformed_episodes_are_refused_naming_file_and_field(tmp_path, damage, words):
    arrays = episode_arrays()
    damage(arrays)
    directory = write_dataset(tmp_path / 'dataset', {'episode': arrays})
    with pytest.raises(DemonstrationError) as error:
        load_dataset(directory)
    for word in words:
        assert word in str(error.value)
    assert 'episode.npz' in str(error.value)


def test_bad_dataset_files_are_refused(tmp_path):
    with pytest.raises(DemonstrationError, match='index.json: dataset index does not exist'):
        load_dataset(tmp_path)
    directory = write_dataset(tmp_path / 'dataset', {'episode': episode_arrays()})
    index = json.loads((directory / 'index.json').read_text())
    (directory / 'index.json').write_text(json.dumps({**index, 'version': 7}))
    with pytest.raises(DemonstrationError, match="'version' is 7"):
        load_dataset(directory)
    (directory / 'index.json').write_text(json.dumps({**index, 'format': 'other'}))
    with pytest.raises(DemonstrationError, match="'format' is 'other'"):
        load_dataset(directory)
    (directory / 'index.json').write_text('{not json')
    with pytest.raises(DemonstrationError, match='not readable JSON'):
        load_dataset(directory)
    (directory / 'index.json').write_text(json.dumps(index))
    episode = directory / 'episode.npz'
    episode.write_bytes(episode.read_bytes()[:300])  # truncated
    with pytest.raises(DemonstrationError, match='episode.npz'):
        load_dataset(directory)
    with pytest.raises(DemonstrationError, match='does not exist'):
        load_episode(directory / 'missing.npz')


def planner_result(index, samples=50):
    times = np.linspace(0.0, 8.0, samples)
    poses = np.tile(np.eye(4), (samples, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler('x', np.pi).as_matrix()
    poses[:, :3, 3] = np.column_stack([0.7 + 0.01 * index + 0.09 * times / 8.0,
                                       np.zeros(samples), 0.157 - 0.127 * times / 8.0])
    return PathResult(index, True, 'ok', times, np.zeros((samples, 6)), poses,
                      np.full(samples, 10.0), 0.1)


def test_offline_paths_are_read_from_a_planner_batch_bag(tmp_path):
    """Written exactly as belt_planner.batch writes batches, read back with rosbags."""
    bag_path = tmp_path / 'batch'
    results = [planner_result(i) for i in range(3)]
    with BagWriter(bag_path) as bag:
        for topic, msgtype in TOPICS.items():
            bag.add_topic(topic, msgtype, BATCH_QOS)
        for result in results:
            write_path(bag, result, JOINTS, 'base_link',
                       1_000_000_000_000 + result.index * 1_000_000)
    paths = read_offline_paths(bag_path)
    assert len(paths) == 3
    for path, result in zip(paths, results):
        np.testing.assert_allclose(path.times, result.times, atol=1e-9)
        np.testing.assert_allclose(path.base_p_tool, result.gripper_poses[:, :3, 3], atol=1e-12)
        np.testing.assert_allclose(path.rotations.as_matrix(), result.gripper_poses[:, :3, :3],
                                   atol=1e-12)


def test_bad_bags_are_refused(tmp_path):
    with pytest.raises(DemonstrationError, match='does not exist'):
        read_offline_paths(tmp_path / 'nothing')
    bag_path = tmp_path / 'other'
    with BagWriter(bag_path) as bag:
        bag.add_topic('/offline/forces', TOPICS['/offline/forces'], BATCH_QOS)
    with pytest.raises(DemonstrationError, match='has no /offline/path topic'):
        read_offline_paths(bag_path)
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9')
    with pytest.raises(DemonstrationError, match='not a readable bag'):
        read_offline_paths(broken)


def test_alignment_by_normalised_time_and_by_arc_length():
    down = np.tile(Rotation.from_euler('x', np.pi).as_quat(), (5, 1))
    # One straight 1 m path walked at constant speed, one slow first then fast.
    even = ToolPath(np.linspace(0, 4, 5), np.column_stack([np.linspace(0, 1, 5), np.zeros((5, 2))]),
                    down)
    uneven = ToolPath(np.linspace(0, 4, 5), np.column_stack([[0, 0.1, 0.2, 0.6, 1.0],
                                                             np.zeros((5, 2))]), down)
    by_time = align(even, uneven, 3, 'normalised_time')
    np.testing.assert_allclose(by_time[0].base_p_tool[:, 0], [0.0, 0.5, 1.0])
    np.testing.assert_allclose(by_time[1].base_p_tool[:, 0], [0.0, 0.2, 1.0])
    by_length = align(even, uneven, 3, 'normalised_arc_length')
    np.testing.assert_allclose(by_length[1].base_p_tool[:, 0], [0.0, 0.5, 1.0])
    # ... stamped when the uneven path passed 0.5 m: 3/4 of the way from t=2 to t=3.
    assert by_length[1].times[1] == pytest.approx(2.75)
    with pytest.raises(ValueError, match='unknown alignment'):
        align(even, uneven, 3, 'index')


def test_demonstration_paths_must_share_their_time_grid():
    down = np.tile(Rotation.from_euler('x', np.pi).as_quat(), (3, 1))
    a = ToolPath([0, 1, 2], np.zeros((3, 3)) + [[0, 0, 0], [1, 0, 0], [2, 0, 0]], down)
    b = ToolPath([0, 1, 3], a.base_p_tool, down)
    with pytest.raises(ValueError, match='share their time grid'):
        Demonstration('x', a, b)
