"""The recorder, player and recovery as real processes over DDS (demo_recorder issue).

A publisher process (bench/rate_publisher.py) plays the robot: six topics at 500 Hz. The
recorder is the installed executable; the test calls its services like any client.
"""

import json
import resource
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from conftest import observer_node, wait_until
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Path as PathMessage
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from std_srvs.srv import Trigger

from belt_common.process_graph import NodeProcess, executable_path
from belt_common.qos import LATCHED_QOS
from belt_common.service_calls import call_service, set_parameters
from demo_recorder.bag_reader import BagReadError, read_bag

ROOT = Path(__file__).resolve().parents[1]
RATE_PUBLISHER = ROOT / 'bench' / 'rate_publisher.py'
SIX_TOPICS = ['/joint_states', '/force_torque_sensor_broadcaster/wrench',
              '/hybrid_controller/tool_pose', '/hybrid_controller/correction', '/human/wrench',
              '/clock']
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def trigger(node, name):
    return call_service(node, Trigger, name, Trigger.Request())


def set_string_parameter(node, name, value, recorder='recorder'):
    assert set_parameters(node, recorder, {name: value})[0].successful


def publish_robot(seconds, rate=500.0, topics=SIX_TOPICS, wait=True):
    """Run the publisher process; returns its report (or the Popen when not waiting)."""
    command = [sys.executable, str(RATE_PUBLISHER), '--rate', str(rate), '--duration',
               str(seconds), '--topics', *topics]
    if not wait:
        return subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    done = subprocess.run(command, capture_output=True, text=True, timeout=seconds + 60)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report['subscribers_matched']
    return report


def spin(node, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)


def bag_messages(bag):
    """(topic, log time, raw bytes) of every message, as rosbags reads them."""
    with Reader(bag) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


@pytest.fixture(scope='module')
def client():
    """The test's own node (one rclpy context for the module)."""
    yield from observer_node('recorder_test_client')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory, client):
    """One episode of 2 s of the six topics plus a latched plan, and its recorder's report."""
    tmp = tmp_path_factory.mktemp('recorded')
    recorder = NodeProcess('demo_recorder', 'recorder', {
        'output_dir': str(tmp / 'bags'), 'episode.path_id': 'offline_007',
        'episode.operator': 'scripted', 'episode.seed': 42}, log_path=tmp / 'recorder.log')
    recorder.start()
    node = client
    try:
        plan = PathMessage()
        plan.header.frame_id = 'base_link'
        plan.poses = [PoseStamped() for _ in range(4)]
        path_publisher = node.create_publisher(PathMessage, '/planner/path', LATCHED_QOS)
        # Three plans before the start, as the experiment publishes a reference per episode:
        # the latched history keeps the last, and DDS counts the two before it as lost to
        # the late subscriber, which must not make the episode incomplete.
        for _ in range(3):
            path_publisher.publish(plan)
        started = trigger(node, '/recorder/start')
        assert started.success, started.message
        sent = publish_robot(2.0)
        spin(node, 0.5)
        set_string_parameter(node, 'episode.outcome', 'success')
        stopped = trigger(node, '/recorder/stop')
        node.destroy_publisher(path_publisher)
        assert stopped.success, stopped.message
    finally:
        assert recorder.stop() == 0, (tmp / 'recorder.log').read_text()
    return {'tmp': tmp, 'sent': sent, 'stopped': stopped.message,
            'bag': next((tmp / 'bags').iterdir())}


def test_every_message_reads_back_through_rosbags_and_mcap_with_jazzy_metadata(recorded):
    bag, sent = recorded['bag'], recorded['sent']['sent_per_topic']
    assert sent == 1000
    expected = {topic: sent for topic in SIX_TOPICS} | {'/planner/path': 1}
    report = json.loads(recorded['stopped'])
    assert report['complete'] and report['lost'] == report['dropped'] == 0, report
    assert {t: e['expected'] for t, e in report['topics'].items()} == expected
    assert report['log_time']['clock'] == 'system'

    by_rosbags = {}
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, _, data in reader.messages():
            TYPESTORE.deserialize_cdr(data, connection.msgtype)  # decodes with its schema
            by_rosbags[connection.topic] = by_rosbags.get(connection.topic, 0) + 1
    assert by_rosbags == expected
    assert types['/hybrid_controller/tool_pose'] == 'geometry_msgs/msg/PoseStamped'
    assert types['/planner/path'] == 'nav_msgs/msg/Path'

    by_mcap, log_times, joint_positions = {}, [], []
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=True):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert schema.name == types[channel.topic]
            by_mcap[channel.topic] = by_mcap.get(channel.topic, 0) + 1
            log_times.append(message.log_time)
            if channel.topic == '/joint_states':
                joint_positions.append(decoded.position[0])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert by_mcap == expected
    # The publisher's sine, in order: every sample, none repeated.
    assert np.allclose(joint_positions, [0.1 * np.sin(k * 0.002) for k in range(sent)])
    latched = yaml.safe_load(channels['/planner/path'].metadata['offered_qos_profiles'])
    assert latched[0]['durability'] == 'transient_local' and latched[0]['history'] == 'unknown'
    assert records['episode']['episode.path_id'] == 'offline_007'
    assert records['episode_end']['episode.outcome'] == 'success'

    information = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert set(information) == {'version', 'storage_identifier', 'duration', 'starting_time',
                                'message_count', 'topics_with_message_count',
                                'compression_format', 'compression_mode',
                                'relative_file_paths', 'files', 'custom_data', 'ros_distro'}
    assert information['version'] == 9 and information['message_count'] == 6 * sent + 1
    assert {t['topic_metadata']['name']: t['message_count']
            for t in information['topics_with_message_count']} == expected
    assert information['starting_time']['nanoseconds_since_epoch'] == min(log_times)
    assert information['duration']['nanoseconds'] == max(log_times) - min(log_times)
    assert information['files'][0]['message_count'] == 6 * sent + 1
    assert information['relative_file_paths'] == [f'{bag.name}_0.mcap']
    assert information['custom_data'] == {
        'episode.path_id': 'offline_007', 'episode.operator': 'scripted',
        'episode.seed': '42', 'episode.outcome': 'success', 'episode.notes': ''}
    for topic in information['topics_with_message_count']:
        assert topic['topic_metadata']['type_description_hash'].startswith('RIHS01_')


def test_record_replay_record_keeps_count_order_and_timing(recorded, client, tmp_path):
    node, bag = client, recorded['bag']
    recorder = NodeProcess('demo_recorder', 'recorder', {'output_dir': str(tmp_path)},
                           log_path=tmp_path / 'recorder.log').start()
    try:
        started = trigger(node, '/recorder/start')
        assert started.success, started.message
        player = subprocess.run([str(executable_path('demo_recorder', 'player')),
                                 '--ros-args', '-p', f'bag:={bag}',
                                 '-p', 'wait_for_subscribers:=15.0'],
                                capture_output=True, text=True, timeout=60)
        assert player.returncode == 0, player.stderr
        spin(node, 0.5)
        stopped = trigger(node, '/recorder/stop')
        assert stopped.success, stopped.message
    finally:
        assert recorder.stop() == 0
    replayed_bag = next(path for path in tmp_path.iterdir() if path.is_dir())
    original, replayed = bag_messages(bag), bag_messages(replayed_bag)
    assert len(replayed) == len(original)
    for topic in SIX_TOPICS + ['/planner/path']:
        first = [(t, data) for name, t, data in original if name == topic]
        second = [(t, data) for name, t, data in replayed if name == topic]
        assert [d for _, d in second] == [d for _, d in first], topic  # same bytes, same order
        if len(first) > 1:
            gap_errors = np.abs(np.diff([t for t, _ in second]) - np.diff([t for t, _ in first]))
            assert statistics.median(gap_errors) < 1e6, (topic, statistics.median(gap_errors))


def start_recorder(name, log_path, *arguments, **popen):
    """The installed recorder under its own node name: a SIGKILLed node's services linger
    in DDS discovery for a while, so no later test must call a /recorder that is dead."""
    return subprocess.Popen([str(executable_path('demo_recorder', 'recorder')), '--ros-args',
                             '-r', f'__node:={name}', *arguments],
                            stdout=open(log_path, 'w'), stderr=subprocess.STDOUT, **popen)


def test_sigkill_mid_episode_keeps_earlier_episodes_and_the_interrupted_one_recovers(
        tmp_path, client):
    recorder = start_recorder('recorder_killed', tmp_path / 'recorder.log',
                              '-p', f'output_dir:={tmp_path / "bags"}', '-p', 'flush_period:=0.2',
                              '-p', 'episode.operator:=scripted')
    node = client
    robot = None
    try:
        assert trigger(node, '/recorder_killed/start').success
        publish_robot(1.0, topics=SIX_TOPICS[:3])
        spin(node, 0.3)
        assert trigger(node, '/recorder_killed/stop').success
        assert trigger(node, '/recorder_killed/start').success
        robot = publish_robot(20.0, topics=SIX_TOPICS[:3], wait=False)
        second = max((tmp_path / 'bags').iterdir())
        mcap = second / f'{second.name}_0.mcap'
        # Kill once the episode has flushed data (the robot needs a moment to match).
        assert wait_until(lambda: mcap.stat().st_size > 30_000, 40.0)
        spin(node, 0.5)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        if robot is not None:
            robot.terminate()
            robot.wait(timeout=10)
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    assert recorder.returncode == -signal.SIGKILL
    first = min((tmp_path / 'bags').iterdir())
    intact = read_bag(first)
    assert {t: i.message_count for t, i in intact.topics.items()} == {
        topic: 500 for topic in SIX_TOPICS[:3]}
    assert not (second / 'metadata.yaml').exists()
    with pytest.raises(BagReadError, match='recover_bag'):
        read_bag(second)
    recover = subprocess.run([str(executable_path('demo_recorder', 'recover_bag')),
                              str(second)], capture_output=True, text=True, timeout=60)
    assert recover.returncode == 0, recover.stderr
    recovered = read_bag(second)
    counts = [recovered.topics[topic].message_count for topic in SIX_TOPICS[:3]]
    assert min(counts) > 200  # at least 0.4 s of 500 Hz data before the kill was flushed
    assert max(counts) - min(counts) <= 5  # the topics were cut at the same instant
    custom = recovered.custom_data()
    assert custom['episode.recovered'] == 'true'
    assert custom['episode.operator'] == 'scripted'
    with Reader(second) as reader:  # the independent reader agrees
        assert reader.message_count == recovered.message_count


def _limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))  # a 'full disk'


def test_unwritable_or_full_output_is_a_clear_error_and_the_node_stays_up(tmp_path, client):
    (tmp_path / 'a_file').write_text('')
    # Python ignores SIGXFSZ, so writing past the limit raises EFBIG as a full disk would.
    recorder = start_recorder('recorder_full', tmp_path / 'recorder.log',
                              '-p', f'output_dir:={tmp_path / "a_file" / "x"}',
                              preexec_fn=_limit_file_size)
    node = client
    try:
        refused = trigger(node, '/recorder_full/start')
        assert not refused.success
        assert 'cannot record into' in refused.message and 'a_file' in refused.message
        set_string_parameter(node, 'output_dir', str(tmp_path / 'bags'), 'recorder_full')
        assert trigger(node, '/recorder_full/start').success
        publish_robot(3.0, topics=SIX_TOPICS)  # about 450 kB: past the limit
        stopped = trigger(node, '/recorder_full/stop')
        assert not stopped.success
        report = json.loads(stopped.message)
        assert 'File too large' in report['error'] and report['dropped'] > 0
        assert not report['complete']
        assert recorder.poll() is None  # still up
        assert trigger(node, '/recorder_full/stop').message == 'no episode is being recorded'
    finally:
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=10) == 0
    bag = next((tmp_path / 'bags').iterdir())
    salvage = read_bag(bag, allow_damaged=True)
    assert salvage.message_count > 0  # what was flushed before the disk filled is readable


def test_player_refuses_a_damaged_bag_naming_it(tmp_path, recorded):
    broken = tmp_path / 'broken'
    broken.mkdir()
    source = next(recorded['bag'].glob('*.mcap')).read_bytes()
    (broken / 'broken_0.mcap').write_bytes(source[:len(source) // 2])
    player = subprocess.run([str(executable_path('demo_recorder', 'player')), '--ros-args',
                             '-p', f'bag:={broken}'], capture_output=True, text=True,
                            timeout=30)
    assert player.returncode == 2
    assert 'broken_0.mcap' in player.stderr and 'recover_bag' in player.stderr
    assert 'Traceback' not in player.stderr
