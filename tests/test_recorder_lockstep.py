"""Episodes recorded from the running cell (issue 17): nothing lost, log times on sim time,
a replay at the recorded pace, a real-time loss reported.

The sim (fast mode), the controller (use_sim_time, in lockstep with it) and the recorder
run as their own processes (belt_bringup.lockstep_episode). The recorder is loaded on purpose:
its writer thread stalls for a second before every flush (the recorder's test hook
WRITER_STALL_VARIABLE, a slow disk) and only 300 messages may wait for it (`max_queued`), so
the recorder cannot keep up and must hold the lockstep back. Bags are read back with
rosbags and with the mcap library.
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from conftest import wait_until
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from belt_bringup.lockstep_episode import STEP_NS, bag_steps, record_episode
from belt_common.messages import message_class
from belt_common.process_graph import NodeProcess, executable_path
from demo_recorder.recorder import WRITER_STALL_VARIABLE

SECONDS = 6.0  # sim time recorded
LOADED = {'max_queued': 300}
STALLED = {WRITER_STALL_VARIABLE: '1.0'}  # s before each flush
RELIABLE_DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                           reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def episode(tmp_path_factory):
    """One episode of the lockstep cell with the recorder's writer stalling."""
    return record_episode(tmp_path_factory.mktemp('lockstep'), SECONDS, recorder=LOADED,
                          recorder_environment=STALLED,
                          wall_timeout=300.0)


def test_a_stalled_recorder_holds_the_lockstep_and_the_bag_has_every_step(episode):
    report = episode.report
    # The load bit: the sim had to wait for the recorder, more than once.
    assert episode.sim_metrics['recorder_waits'] >= 2, episode.sim_metrics
    assert episode.sim_metrics['recorder_timeouts'] == 0
    assert report['complete'], report
    assert report['lost'] == 0 and report['dropped'] == 0 and report['drained']
    for topic in ('/clock', '/joint_states', '/force_torque_sensor_broadcaster/wrench',
                  '/hybrid_controller/tool_pose'):
        entry = report['topics'][topic]
        assert entry['expected'] == entry['received'] == entry['written'] > 0.9 * SECONDS \
            / (STEP_NS * 1e-9), (topic, entry)

    # Read back with rosbags, step by step: every /clock step, no gap in sim time.
    steps = bag_steps(episode.bag)
    for topic in ('/clock', '/joint_states', '/force_torque_sensor_broadcaster/wrench'):
        entry = steps[topic]
        assert entry['missing_steps'] == [] and entry['largest_gap_s'] == STEP_NS * 1e-9, entry
        assert entry['steps'] == entry['expected_steps'] == report['topics'][topic]['written']
        # The recorder starts when its start request reaches it, some steps after the sim
        # time the client read before asking (a clean-clone CI run: exactly 6.000 s held).
        assert entry['expected_steps'] * STEP_NS * 1e-9 > 0.9 * SECONDS


def test_log_times_follow_the_sim_clock_and_metadata_spans_the_messages(episode):
    log_times, lags = [], {}
    with open(next(episode.bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            log_times.append(message.log_time)
            if channel.topic == '/clock':
                stamp = decoded.clock.sec * 10**9 + decoded.clock.nanosec
            elif channel.topic in ('/joint_states', '/force_torque_sensor_broadcaster/wrench'):
                stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
            else:
                continue
            lags.setdefault(channel.topic, []).append(message.log_time - stamp)
    # Log time = the sim time at reception: never before the state's own step, for most
    # messages that very step (the sim publishes /clock first), a few steps later for those
    # the recorder's middleware received late on this loaded machine (or that DDS resent).
    assert set(lags) == {'/clock', '/joint_states', '/force_torque_sensor_broadcaster/wrench'}
    for topic, lag in lags.items():
        lag = np.array(lag)
        assert lag.min() >= 0, topic
        assert np.median(lag) == 0, (topic, np.mean(lag == 0))
        assert np.percentile(lag, 99) <= 100 * STEP_NS, (topic, np.percentile(lag, 99))
    information = yaml.safe_load((episode.bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    start, duration = (information['starting_time']['nanoseconds_since_epoch'],
                       information['duration']['nanoseconds'])
    assert start == min(log_times) > 0 and start + duration == max(log_times)
    assert duration * 1e-9 > SECONDS
    assert episode.report['log_time'] == {'clock': 'sim', 'start_ns': start,
                                          'end_ns': start + duration}


def test_a_lockstep_bag_replays_every_message_at_the_recorded_pace(episode, tmp_path):
    recorded = {}  # topic -> [(log time, bytes)], read with the mcap library
    with open(next(episode.bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream)
        types = {channel.topic: schemas.name for channel, schemas in (
            (c, reader.get_summary().schemas[c.schema_id])
            for c in reader.get_summary().channels.values())}
        for _, channel, message in reader.iter_messages(log_time_order=True):
            recorded.setdefault(channel.topic, []).append((message.log_time, message.data))
    rclpy.init()
    node = rclpy.create_node('replay_listener')
    arrivals = {topic: [] for topic in recorded}  # (middleware reception stamp, bytes)
    for topic in recorded:
        node.create_subscription(
            message_class(types[topic]), topic, lambda data, info, topic=topic:
            arrivals[topic].append((info['received_timestamp'], bytes(data))),
            RELIABLE_DEEP, raw=True)
    player = subprocess.Popen(
        [str(executable_path('demo_recorder', 'player')), '--ros-args', '-p',
         f'bag:={episode.bag}', '-p', 'rate:=1.0', '-p', 'wait_for_subscribers:=15.0'],
        stdout=open(tmp_path / 'player.log', 'w'), stderr=subprocess.STDOUT)
    try:
        assert wait_until(lambda: player.poll() is not None, SECONDS + 60.0, node)
        total = sum(len(messages) for messages in recorded.values())
        wait_until(lambda: sum(len(a) for a in arrivals.values()) >= total, 10.0, node)
    finally:
        if player.poll() is None:
            player.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    assert player.returncode == 0, (tmp_path / 'player.log').read_text()
    for topic, messages in recorded.items():  # every message, byte for byte, in order
        assert [data for _, data in arrivals[topic]] == [data for _, data in messages], topic
    # At the recorded pace: the joint states arrive spread as their log times are.
    log_s = (np.array([t for t, _ in recorded['/joint_states']])
             - recorded['/joint_states'][0][0]) * 1e-9
    arrived_s = (np.array([t for t, _ in arrivals['/joint_states']])
                 - arrivals['/joint_states'][0][0]) * 1e-9
    assert abs(arrived_s[-1] / log_s[-1] - 1.0) < 0.1, (arrived_s[-1], log_s[-1])
    pace = np.polyfit(log_s, arrived_s, 1)[0]
    assert abs(pace - 1.0) < 0.1, pace
    assert np.median(np.abs(arrived_s - log_s)) < 0.1 * log_s[-1]


def test_in_real_time_a_loss_is_counted_and_reported_never_silent(tmp_path):
    """In real time the sim does not wait: a recorder whose writer stalls 2 s before every
    flush, with 100 messages allowed to wait for it, stops taking, its subscription queues
    (200 here) overflow and DDS replaces the oldest samples without telling anyone (the
    silent kind of loss). The sequence numbers show it, in the stop answer and on
    /diagnostics."""
    sim = NodeProcess('sim_bridge', 'sim', {'time_mode': 'real_time', 'with_belt': False},
                      log_path=tmp_path / 'sim.log').start()
    recorder = NodeProcess('demo_recorder', 'recorder', {
        'output_dir': str(tmp_path / 'bags'), 'topics': '[/joint_states,/clock]',
        'queue_depth': 200, 'max_queued': 100},
        log_path=tmp_path / 'recorder.log', environment={WRITER_STALL_VARIABLE: '2.0'}).start()
    rclpy.init()
    node = rclpy.create_node('loss_observer')
    statuses, seen = [], {}  # seen: DDS sequence number -> stamp, as a second subscriber got
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
        s for s in m.status if s.name == 'recorder'), 10)

    def on_joint_state(data, info):
        stamp = deserialize_message(data, JointState).header.stamp
        seen[info['publication_sequence_number']] = stamp.sec * 10**9 + stamp.nanosec

    node.create_subscription(JointState, '/joint_states', on_joint_state, RELIABLE_DEEP,
                             raw=True)

    def trigger(name):
        client = node.create_client(Trigger, name)
        assert client.wait_for_service(timeout_sec=30.0), name
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
        return future.result()

    try:
        assert wait_until(lambda: node.count_publishers('/joint_states') > 0, 30.0, node)
        assert trigger('/recorder/start').success
        assert wait_until(lambda: any(s.level == s.WARN and 'LOST' in s.message
                                      for s in statuses), 15.0, node), \
            [s.message for s in statuses]
        stopped = trigger('/recorder/stop')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = recorder.stop(), sim.stop()
    assert codes == (0, 0)
    assert stopped.success  # the bag is written; what it lacks is in the answer
    report = json.loads(stopped.message)
    assert not report['complete'] and report['log_time']['clock'] == 'system'
    assert report['lost'] > 0, report
    for topic in ('/joint_states', '/clock'):
        entry = report['topics'][topic]
        assert entry['lost'] == entry['expected'] - entry['received'], report
        assert entry['written'] == entry['received']
    # The bag itself lacks what the answer says. The second subscriber's sequence numbers
    # tell which joint states were published over the bag's span; the ones it got and the
    # bag lacks are provably lost, and the answer's count is between those and those plus
    # the ones the second subscriber missed itself (it shares the loaded machine).
    with open(next(Path(report['bag']).glob('*.mcap')), 'rb') as stream:
        in_bag = {
            decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
            for _, channel, _, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
            if channel.topic == '/joint_states'}
    by_stamp = {stamp: number for number, stamp in seen.items()}
    numbers = [by_stamp[stamp] for stamp in in_bag if stamp in by_stamp]
    span = range(min(numbers), max(numbers) + 1)
    provably_lost = sum(1 for n in span if n in seen and seen[n] not in in_bag)
    unseen = sum(1 for n in span if n not in seen)
    lost = report['topics']['/joint_states']['lost']
    assert provably_lost > 100, (provably_lost, unseen, lost)
    assert provably_lost <= lost <= provably_lost + unseen, (provably_lost, unseen, lost)
