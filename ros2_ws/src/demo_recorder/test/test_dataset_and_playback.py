"""Dataset export follows its documented resampling rule; replay planning and QoS offers."""

import json
import math

import numpy as np
import pytest
from episode_bags import (
    LATCHED_QOS,
    QOS,
    START_NS,
    TARGET_PULLEY,
    T,
    correction,
    serialize,
    tool_position,
    tool_yaw,
)
from scipy.spatial.transform import Rotation

from belt_common.bags import BagWriter
from demo_recorder.bag_reader import read_bag
from demo_recorder.dataset import DatasetError, episode_arrays, export_dataset, load_episode
from demo_recorder.export_dataset import main as export_main
from demo_recorder.playback import REPLAY_HISTORY_DEPTH, offer_qos, plan_playback

CLOCK_CDR = serialize(T['rosgraph_msgs/msg/Clock'](T['builtin_interfaces/msg/Time'](0, 0)),
                      'rosgraph_msgs/msg/Clock')

def test_episode_arrays_are_aligned_on_the_overlap_grid(episode_bag):
    arrays, entry = episode_arrays(read_bag(episode_bag), rate_hz=100.0)
    # Streams: tool pose and joint states from 0 s, correction/wrench from 1 ms (half a
    # 500 Hz period); all end within the 2 s: the grid starts at 1 ms, never extrapolates.
    t0 = (int(arrays['t0_ns']) - START_NS) * 1e-9
    assert t0 == pytest.approx(0.001, abs=1e-9)
    t = arrays['t'] + t0
    assert np.allclose(np.diff(arrays['t']), 0.01)
    assert t[-1] <= 1.998 + 1e-9 and len(t) == entry['samples'] == 200
    expected_tool = np.array([tool_position(s) for s in t])
    # Linear interpolation of smooth signals sampled at 2 ms: error ~ h^2/8 * |f''| (< 1e-6).
    assert np.max(np.abs(arrays['tool_position'] - expected_tool)) < 1e-6
    assert np.max(np.abs(arrays['correction'] - np.array([correction(s) for s in t]))) < 1e-9
    assert np.allclose(arrays['offline_position'], arrays['tool_position'] - arrays['correction'])
    yaw = Rotation.from_quat(arrays['tool_orientation']).as_euler('xyz')[:, 2]
    assert np.max(np.abs(yaw - np.array([tool_yaw(s) for s in t]))) < 1e-9  # slerp is exact
    assert np.allclose(arrays['wrench'][:, 0], t, atol=1e-9)
    assert np.allclose(arrays['joint_positions'], np.column_stack([t, 2 * t]), atol=1e-9)
    assert entry['joint_names'] == ['b', 'a']
    assert arrays['planned_path_position'].shape == (3, 3)
    assert np.allclose(arrays['planned_path_position'][1], tool_position(1.0))
    np.testing.assert_array_equal(arrays['target_pulley_position'], TARGET_PULLEY)
    assert 'human_wrench' not in arrays and 'human_wrench' not in entry['streams']
    assert entry['streams']['tool_pose']['time_source'] == 'header.stamp'
    assert entry['streams']['tool_pose']['max_gap_s'] == pytest.approx(0.002)
    assert entry['custom_data'] == {'episode.operator': 'scripted'}


def test_export_writes_npz_and_index_and_skips_bad_bags_with_reasons(episode_bag, tmp_path):
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'broken_0.mcap').write_bytes(episode_bag.joinpath('episode_a_0.mcap')
                                           .read_bytes()[:5000])
    index = export_dataset([episode_bag, broken], tmp_path / 'out', rate_hz=50.0)
    assert [e['file'] for e in index['episodes']] == ['episode_a.npz']
    assert 'broken_0.mcap' in index['skipped'][0]['reason']
    assert 'recover_bag' in index['skipped'][0]['reason']
    on_disk = json.loads((tmp_path / 'out' / 'index.json').read_text())
    assert on_disk == json.loads(json.dumps(index))
    episode = load_episode(tmp_path / 'out' / 'episode_a.npz')
    assert episode['tool_position'].shape == (100, 3)
    assert sorted(episode) == on_disk['episodes'][0]['arrays']
    # The command line expands a directory of bags and fails (1) when one is skipped.
    assert export_main([str(tmp_path), '--output', str(tmp_path / 'cli')]) == 1
    assert export_main([str(episode_bag), '--output', str(tmp_path / 'cli2')]) == 0


def test_an_episode_without_tool_pose_is_not_exportable(tmp_path):
    from belt_common.bags import BagWriter
    with BagWriter(tmp_path / 'empty') as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', QOS)
    with pytest.raises(DatasetError, match='no /hybrid_controller/tool_pose'):
        episode_arrays(read_bag(tmp_path / 'empty'))


def test_offered_qos_follows_the_recorded_publishers():
    latched = offer_qos(LATCHED_QOS)
    assert (latched.reliability, latched.durability) == ('reliable', 'transient_local')
    assert latched.depth == REPLAY_HISTORY_DEPTH and latched.deadline_ns == 2 ** 63 - 1
    best_effort = QOS.replace('reliability: reliable', 'reliability: best_effort')
    assert offer_qos(best_effort).reliability == 'best_effort'
    mixed = offer_qos(QOS + '\n' + best_effort)  # publishers disagree: rosbag2's default
    assert (mixed.reliability, mixed.durability) == ('reliable', 'volatile')
    assert offer_qos('').reliability == 'reliable'


def test_playback_plan_selects_topics_offsets_and_scales_time(episode_bag):
    bag = read_bag(episode_bag)
    plan = plan_playback(bag, topics=['/joint_states'], start_offset=0.5, rate=2.0,
                         publish_clock=False)
    assert {m.topic for m in plan.messages} == {'/joint_states'}
    assert len(plan.messages) == 750  # the last 1.5 s at 500 Hz
    assert plan.wall_offset_ns(1) - plan.wall_offset_ns(0) == 1_000_000  # 2 ms / rate 2
    assert plan.bag_time_ns(1_000_000) == plan.origin_ns + 2_000_000
    everything = plan_playback(bag, topics=None, start_offset=0.0, rate=1.0,
                               publish_clock=True)
    assert '/clock' not in {m.topic for m in everything.messages}  # the player's own clock
    assert len(everything.messages) == 4 * 1000 + 2  # and the latched plan and pulley
    with pytest.raises(ValueError, match=r"no topic \['/nope'\]"):
        plan_playback(bag, topics=['/nope'], start_offset=0, rate=1, publish_clock=False)
    with pytest.raises(ValueError, match='past the end'):
        plan_playback(bag, topics=None, start_offset=5.0, rate=1, publish_clock=False)
    with pytest.raises(ValueError, match='rate'):
        plan_playback(bag, topics=None, start_offset=0, rate=0.0, publish_clock=False)
    assert math.isclose(everything.duration_ns * 1e-9, 1.998 + 80e-6, abs_tol=1e-3)


def test_a_bag_whose_log_times_are_all_equal_is_refused_not_played_in_a_burst(tmp_path):
    frozen = tmp_path / 'frozen'
    with BagWriter(frozen) as writer:  # what a recorder whose sim clock never ran wrote
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QOS)
        for _ in range(3):
            writer.write('/clock', 0, CLOCK_CDR, 1_700_000_000_000_000_000)
    with pytest.raises(ValueError, match=r'all 3 messages have the same log time \(0 ns\)'):
        plan_playback(read_bag(frozen), topics=None, start_offset=0, rate=1.0,
                      publish_clock=False)
