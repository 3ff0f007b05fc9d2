"""BagWriter writes what Jazzy's rosbag2 writes, read back by two independent readers."""

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from belt_common.bags import BagError, BagWriter, parse_qos_profiles, qos_profiles_yaml

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
INFINITE = Duration(nanoseconds=2 ** 63 - 1)
# As `Node.get_publishers_info_by_topic` reports a reliable volatile publisher.
PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE, deadline=INFINITE,
                           lifespan=INFINITE, liveliness=LivelinessPolicy.AUTOMATIC,
                           liveliness_lease_duration=INFINITE)
# What Jazzy's rosbag2 (serialize_rclcpp_qos_vector, yaml-cpp) writes for it.
JAZZY_QOS_TEXT = """- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def vector_cdr(k: int) -> bytes:
    types = TYPESTORE.types
    message = types['geometry_msgs/msg/Vector3Stamped'](
        types['std_msgs/msg/Header'](types['builtin_interfaces/msg/Time'](k, 5), 'base_link'),
        types['geometry_msgs/msg/Vector3'](float(k), 0.0, -1.0))
    return bytes(TYPESTORE.serialize_cdr(message, 'geometry_msgs/msg/Vector3Stamped'))


def test_qos_text_is_what_jazzy_writes():
    assert qos_profiles_yaml([PUBLISHER_QOS]) == JAZZY_QOS_TEXT
    assert qos_profiles_yaml([]) == ''
    two = qos_profiles_yaml([PUBLISHER_QOS, PUBLISHER_QOS])
    assert two == JAZZY_QOS_TEXT + '\n' + JAZZY_QOS_TEXT
    assert len(parse_qos_profiles(two)) == 2
    with pytest.raises(ValueError, match='lacks'):
        parse_qos_profiles('- history: keep_last\n  depth: 3')


def write_bag(path: Path, count: int = 3000) -> None:
    with BagWriter(path, custom_metadata={'episode.operator': 'ana'}) as writer:
        writer.add_topic('/correction', 'geometry_msgs/msg/Vector3Stamped', JAZZY_QOS_TEXT)
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', JAZZY_QOS_TEXT)
        writer.add_metadata('episode', {'episode.path_id': '12'})
        clock = TYPESTORE.types['rosgraph_msgs/msg/Clock']
        for k in range(count):
            stamp = 1_000_000_000 + 2_000_000 * k
            writer.write('/correction', stamp, vector_cdr(k), publish_time_ns=stamp - 7)
            if k % 10 == 0:
                writer.write('/clock', stamp + 1, bytes(TYPESTORE.serialize_cdr(
                    clock(TYPESTORE.types['builtin_interfaces/msg/Time'](k, 0)),
                    'rosgraph_msgs/msg/Clock')))


def test_bag_reads_back_through_rosbags_and_mcap_with_jazzy_metadata(tmp_path):
    bag = tmp_path / 'episode'
    write_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['episode_0.mcap', 'metadata.yaml']
    information = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert list(information) == ['version', 'storage_identifier', 'duration', 'starting_time',
                                 'message_count', 'topics_with_message_count',
                                 'compression_format', 'compression_mode',
                                 'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert information['version'] == 9 and information['storage_identifier'] == 'mcap'
    assert information['message_count'] == 3300
    assert information['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    assert information['duration']['nanoseconds'] == 2_000_000 * 2999
    assert information['files'][0]['message_count'] == 3300
    assert information['custom_data'] == {'episode.operator': 'ana'}
    topics = {entry['topic_metadata']['name']: entry
              for entry in information['topics_with_message_count']}
    assert topics['/correction']['message_count'] == 3000
    assert topics['/correction']['topic_metadata']['offered_qos_profiles'] == \
        yaml.safe_load(JAZZY_QOS_TEXT)
    assert topics['/correction']['topic_metadata']['type_description_hash'] == \
        TYPESTORE.hash_rihs01('geometry_msgs/msg/Vector3Stamped')

    with Reader(bag) as reader:
        assert reader.message_count == 3300
        decoded = [TYPESTORE.deserialize_cdr(data, connection.msgtype)
                   for connection, _, data in reader.messages()
                   if connection.topic == '/correction']
        assert [m.vector.x for m in decoded] == [float(k) for k in range(3000)]
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos['/correction'][0].reliability.name == 'RELIABLE'

    with open(bag / 'episode_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            'geometry_msgs/msg/Vector3Stamped': 'ros2msg', 'rosgraph_msgs/msg/Clock': 'ros2msg'}
        assert all(c.message_encoding == 'cdr' for c in summary.channels.values())
        assert all(c.metadata['offered_qos_profiles'] == JAZZY_QOS_TEXT
                   for c in summary.channels.values())
        assert all(index.compression == 'zstd' for index in summary.chunk_indexes)
        assert all(index.message_index_offsets for index in summary.chunk_indexes)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert records['episode'] == {'episode.path_id': '12'}
        assert yaml.safe_load(records['rosbag2']['serialized_metadata']) == information
        decoded = [(channel.topic, message.log_time, message.publish_time, ros_message)
                   for _, channel, message, ros_message in reader.iter_decoded_messages(
                       log_time_order=True)]
    assert len(decoded) == 3300
    correction = [d for d in decoded if d[0] == '/correction']
    assert [d[3].vector.x for d in correction] == [float(k) for k in range(3000)]
    assert correction[5][2] == correction[5][1] - 7  # publish time kept apart


def test_flush_makes_everything_so_far_readable_without_closing(tmp_path):
    writer = BagWriter(tmp_path / 'open')
    writer.add_topic('/correction', 'geometry_msgs/msg/Vector3Stamped', JAZZY_QOS_TEXT)
    for k in range(100):
        writer.write('/correction', k, vector_cdr(k))
    writer.flush(sync=True)
    snapshot = (tmp_path / 'open' / 'open_0.mcap').read_bytes()  # what a crash would leave
    writer.close()
    from mcap.exceptions import EndOfFile
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    found = 0
    try:
        for record in StreamReader(__import__('io').BytesIO(snapshot)).records:
            found += isinstance(record, Message)
    except EndOfFile:
        pass
    assert found == 100


def test_bad_use_gives_clear_errors(tmp_path):
    (tmp_path / 'file').write_text('')
    with pytest.raises(BagError, match='cannot create bag'):
        BagWriter(tmp_path / 'file' / 'bag')
    with BagWriter(tmp_path / 'bag') as writer:
        with pytest.raises(BagError, match='unknown message type foo_msgs/msg/Bar'):
            writer.add_topic('/foo', 'foo_msgs/msg/Bar')
        with pytest.raises(BagError, match='was not added'):
            writer.write('/nothing', 0, b'')
        writer.add_topic('/a', 'std_msgs/msg/String')
        with pytest.raises(BagError, match='already added'):
            writer.add_topic('/a', 'std_msgs/msg/String')
        for bad_stamp in (-1, 2 ** 63, 1.5, None):
            with pytest.raises(BagError, match='/a: log time .* not an integer'):
                writer.write('/a', bad_stamp, b'\x00\x01\x00\x00\x01\x00\x00\x00\x00')
        writer.write('/a', 7, b'\x00\x01\x00\x00\x01\x00\x00\x00\x00')
        assert writer.counts['/a'] == 1
        with pytest.raises(BagError, match='offered_qos_profiles'):
            writer.add_topic('/b', 'std_msgs/msg/String', 'not: [a list')
    with pytest.raises(BagError, match='exists|cannot create'):
        BagWriter(tmp_path / 'bag')  # never overwrites a bag


def test_write_many_is_write_in_a_batch(tmp_path):
    """A batch writes and counts as one write per message; an unknown topic stops it there."""
    one, many = tmp_path / 'one', tmp_path / 'many'
    messages = [('/correction', 5_000 - 3 * k if k % 7 == 0 else 5_000 + k, vector_cdr(k),
                 k) for k in range(200)]  # out-of-order log times, as several senders give
    with BagWriter(one) as writer:
        writer.add_topic('/correction', 'geometry_msgs/msg/Vector3Stamped', JAZZY_QOS_TEXT)
        for topic, log_time, data, publish_time in messages:
            writer.write(topic, log_time, data, publish_time)
    with BagWriter(many) as writer:
        writer.add_topic('/correction', 'geometry_msgs/msg/Vector3Stamped', JAZZY_QOS_TEXT)
        writer.write_many(messages[:50])
        writer.write_many(messages[50:])
        with pytest.raises(BagError, match='/nothing was not added'):
            writer.write_many([messages[0], ('/nothing', 1, b'', 1), messages[1]])
        assert writer.counts == {'/correction': 201}
    expected = yaml.safe_load((one / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    information = yaml.safe_load((many / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert information['starting_time'] == expected['starting_time'] == {
        'nanoseconds_since_epoch': 5_000 - 3 * 196}
    assert information['duration'] == expected['duration'] == {
        'nanoseconds': 5_000 + 199 - (5_000 - 3 * 196)}
    assert information['message_count'] == 201
    with open(many / 'many_0.mcap', 'rb') as stream:
        read = [(m.log_time, m.publish_time, m.data)
                for _, _, m in make_reader(stream).iter_messages(log_time_order=False)]
    assert read == [(t, p, d) for _, t, d, p in messages + [messages[0]]]
