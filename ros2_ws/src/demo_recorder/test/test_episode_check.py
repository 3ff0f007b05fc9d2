"""The recorder's bookkeeping (no rclpy): sim-time stamps, publisher counts, the report."""

import json

import pytest
from rosbags.typesys import Stores, get_typestore

from demo_recorder.episode_check import (
    SimClock,
    TopicAccount,
    clock_time_ns,
    describe_report,
    episode_report,
)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def clock_cdr(sec: int, nanosec: int, little_endian: bool = True) -> bytes:
    message = TYPESTORE.types['rosgraph_msgs/msg/Clock'](
        TYPESTORE.types['builtin_interfaces/msg/Time'](sec, nanosec))
    data = bytes(TYPESTORE.serialize_cdr(message, 'rosgraph_msgs/msg/Clock',
                                         little_endian=little_endian))
    return data


def test_clock_messages_decode_in_both_byte_orders_and_garbage_is_refused():
    assert clock_time_ns(clock_cdr(12, 345_000_000)) == 12_345_000_000
    assert clock_time_ns(clock_cdr(12, 345_000_000, little_endian=False)) == 12_345_000_000
    assert clock_time_ns(memoryview(clock_cdr(0, 2_000_000))) == 2_000_000
    with pytest.raises(ValueError, match='not a serialized'):
        clock_time_ns(b'\x00\x01\x00\x00\x01')
    with pytest.raises(ValueError, match='not a serialized'):
        clock_time_ns(b'\x07' * 12)
    bad_nanoseconds = clock_cdr(1, 0)[:8] + (2_000_000_000).to_bytes(4, 'little')
    with pytest.raises(ValueError, match='out of range'):
        clock_time_ns(bad_nanoseconds)


def test_a_message_is_stamped_with_the_sim_time_at_the_instant_it_was_received():
    clock = SimClock(start_ns=5_000)
    assert clock.at(100) == 5_000 and clock.newest_ns is None  # before any /clock
    assert not clock.covers(100)
    for step in range(1, 6):  # /clock k published at wall 1000 k
        clock.add(1000 * step, 2_000_000 * step)
    assert clock.at(999) == 5_000             # received before the first /clock
    assert clock.at(1000) == 2_000_000        # the /clock itself
    assert clock.at(3500) == 6_000_000        # between /clock 3 and 4
    assert clock.at(10 ** 9) == 10_000_000    # after the last
    assert clock.newest_ns == 10_000_000
    # Lookups in any order (a later pass may take an older message of another topic).
    assert [clock.at(t) for t in (4100, 1200, 2999)] == [8_000_000, 2_000_000, 4_000_000]
    # Final only once a /clock published later has been taken: a message received at 5200
    # waits, since /clock 6 (published at 5100, say) may still be on its way.
    assert clock.covers(4999) and not clock.covers(5000) and not clock.covers(5200)
    clock.add(6000, 12_000_000)
    assert clock.covers(5200) and clock.at(5200) == 10_000_000


def test_only_the_latest_clocks_are_kept_and_an_older_message_gets_the_oldest_kept():
    clock = SimClock(start_ns=0, keep=10)
    for step in range(1, 101):
        clock.add(step, step * 10)
    assert clock.at(100) == 1000
    assert clock.at(0) == clock.at(75) == 810   # older than every clock kept (81..100)
    assert len(clock._published) <= 20


def test_the_publishers_count_comes_from_sequence_numbers_and_a_hole_is_a_loss():
    account = TopicAccount()
    account.saw_publishers(1)
    for number in [1, 2, 3, *range(10, 21)]:  # 4..9 never arrived
        account.count(number)
    assert (account.expected, account.received, account.lost) == (20, 14, 6)
    # The publisher restarts: its numbers begin again, a new run.
    for number in (1, 2, 3):
        account.count(number)
    assert (account.runs, account.expected, account.received, account.lost) == (2, 23, 17, 6)
    # Its first message after the stop is number 7: 4, 5 and 6 were the episode's, and lost.
    account.close_at(7)
    assert (account.expected, account.received, account.lost) == (26, 17, 9)
    account.close_at(None)
    assert account.expected == 26


def test_a_count_is_only_claimed_when_it_can_be_known():
    several = TopicAccount()
    several.saw_publishers(2)
    for number in (1, 1, 2, 2):
        several.count(number)
    assert several.expected is None and several.lost == 0
    several.dds_lost = 3  # what DDS itself noticed
    assert several.lost == 3
    unnumbered = TopicAccount()
    unnumbered.saw_publishers(1)
    for number in (None, 2 ** 64 - 1, 0):  # no number, rmw's "unsupported", invalid
        unnumbered.count(number)
    assert unnumbered.expected is None and unnumbered.received == 3
    late = TopicAccount()
    late.saw_publishers(1)
    for number in (5, 6, 7):  # a latched topic: the recorder joined at its 5th message
        late.count(number)
    late.dds_lost = 4  # DDS counts the 4 before, which the publisher no longer kept
    assert late.expected == 3 and late.lost == 0


def test_the_report_says_per_topic_what_is_missing_and_whether_the_episode_is_complete():
    clock_topic, joints = TopicAccount(), TopicAccount()
    for account in (clock_topic, joints):
        account.saw_publishers(1)
    for number in range(1, 101):
        clock_topic.count(number)
        if number not in range(40, 50):
            joints.count(number)
    common = dict(bag='bags/episode_x', error=None, write_seconds=0.01, log_clock='sim',
                  start_ns=2_000_000, end_ns=200_000_000)
    report = episode_report(accounts={'/clock': clock_topic, '/joint_states': joints},
                            written={'/clock': 100, '/joint_states': 90}, drained=True,
                            waiting_for=['/human/wrench'], **common)
    json.dumps(report)  # the stop answer is this, as JSON
    assert report['complete'] is False
    assert report['topics']['/clock'] == {
        'expected': 100, 'received': 100, 'written': 100, 'lost': 0, 'dropped': 0,
        'dds_lost': 0, 'publishers': 1, 'complete': True}
    assert report['topics']['/joint_states']['lost'] == 10
    assert (report['expected'], report['received'], report['written'], report['lost']) == \
        (200, 190, 190, 10)
    assert report['waiting_for_publishers'] == ['/human/wrench']
    assert report['log_time'] == {'clock': 'sim', 'start_ns': 2_000_000, 'end_ns': 200_000_000}
    assert "INCOMPLETE" in describe_report(report) and "'/joint_states': 10" in \
        describe_report(report)

    whole = episode_report(accounts={'/clock': clock_topic}, written={'/clock': 100},
                           drained=True, **common)
    assert whole['complete'] and whole['lost'] == 0 and whole['write_msgs_per_s'] == 10000.0
    # Written short (a write error), or not drained by the stop: not complete either.
    short = episode_report(accounts={'/clock': clock_topic}, written={'/clock': 60},
                           drained=True, **{**common, 'error': 'disk full'})
    assert not short['complete'] and short['dropped'] == 40
    undrained = episode_report(accounts={'/clock': clock_topic}, written={'/clock': 100},
                               drained=False, **common)
    assert not undrained['complete'] and 'did not take everything' in \
        describe_report(undrained)
