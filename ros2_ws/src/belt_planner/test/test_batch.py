"""Batch generation: a bag rosbags and mcap read back, identical whatever the worker count."""

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from belt_common.bags import BagError
from belt_description.robot import load_robot_config
from belt_planner.batch import TOPICS, generate_batch
from belt_planner.planner_config import load_planner_params

COUNT = 3


def read_with_rosbags(bag):
    messages = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, timestamp, raw in reader.messages():
            messages.append((connection.topic, timestamp,
                             reader.deserialize(raw, connection.msgtype)))
    return messages


def test_batch_bag_reads_back_and_does_not_depend_on_workers(tmp_path):
    config, home = load_planner_params(), load_robot_config().home
    progress = []
    parallel = generate_batch(config, home, tmp_path / 'parallel', count=COUNT, seed=5,
                              workers=2, progress=lambda *a: progress.append(a))
    serial = generate_batch(config, home, tmp_path / 'serial', count=COUNT, seed=5, workers=1)
    assert parallel.written == serial.written == COUNT and not parallel.failures
    assert [p[0] for p in progress] == list(range(1, COUNT + 1))

    messages = read_with_rosbags(parallel.bag)
    assert len(messages) == 3 * COUNT
    assert {topic for topic, _, _ in messages} == set(TOPICS)
    trajectories = [m for topic, _, m in messages if topic == '/offline/trajectory']
    paths = [m for topic, _, m in messages if topic == '/offline/path']
    forces = [m for topic, _, m in messages if topic == '/offline/forces']
    for trajectory, path, force in zip(trajectories, paths, forces):
        assert len(trajectory.points) == len(path.poses) == len(force.data) == config.path.timesteps
        assert trajectory.header.stamp == path.header.stamp  # tied together
        assert config.force.lower - 0.2 <= min(force.data[1:])
        assert max(force.data) <= config.force.upper + 0.2
    serial_trajectories = [m for topic, _, m in read_with_rosbags(serial.bag)
                           if topic == '/offline/trajectory']
    for a, b in zip(trajectories, serial_trajectories):
        assert np.array_equal([p.positions for p in a.points], [p.positions for p in b.points])

    # The mcap library reads the same messages with the ros2msg schemas embedded.
    mcap_file = next(parallel.bag.glob('*.mcap'))
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = list(reader.iter_decoded_messages())
        summary = reader.get_summary()
    assert len(decoded) == 3 * COUNT
    assert {schema.encoding for schema in summary.schemas.values()} == {'ros2msg'}
    assert {chunk.compression for chunk in summary.chunk_indexes} == {'zstd'}
    assert decoded[0][3].header.stamp.sec == messages[0][2].header.stamp.sec


def test_an_unwritable_output_is_a_clear_error(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    with pytest.raises(BagError, match='cannot create bag'):
        generate_batch(load_planner_params(), load_robot_config().home, blocker / 'bag',
                       count=1, workers=1)


def test_batch_on_a_local_ray_cluster_is_the_batch_of_the_worker_processes(tmp_path):
    config, home = load_planner_params(), load_robot_config().home
    progress = []
    on_ray = generate_batch(config, home, tmp_path / 'ray', count=COUNT, seed=5, workers=2,
                            ray_address='local', progress=lambda *a: progress.append(a))
    serial = generate_batch(config, home, tmp_path / 'serial', count=COUNT, seed=5, workers=1)
    assert on_ray.written == serial.written == COUNT and not on_ray.failures
    assert [p[0] for p in progress] == list(range(1, COUNT + 1))
    for a, b in zip(on_ray.paths, serial.paths):
        assert a.index == b.index
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.forces, b.forces)
    on_ray_paths = [m for topic, _, m in read_with_rosbags(on_ray.bag) if topic == '/offline/path']
    assert len(on_ray_paths) == COUNT
    import ray
    assert not ray.is_initialized()  # the cluster started for the batch is gone with it
